//! The async edge: one tokio task per link, owning its socket or device.
//!
//! Each task feeds received bytes to a [`FrameDecoder`] and reports whole frames
//! (and I/O trouble) as [`LinkEvent`]s; it writes the frames it is handed.
//! Parse and CRC failures are counted and skipped; I/O errors are reported and,
//! for connecting transports, followed by a reconnect with back-off.

use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mavlink::Message;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;

use super::address::LinkAddress;
use super::frame::{DecodeStats, FrameDecoder, RawFrame};
use super::router::LinkId;

/// A UDP server forgets a peer it has not heard from for this long.
const UDP_PEER_TIMEOUT: Duration = Duration::from_secs(30);
const RECONNECT_MIN: Duration = Duration::from_millis(200);
const RECONNECT_MAX: Duration = Duration::from_secs(5);

/// What a link task reports.
#[derive(Debug, Clone)]
pub enum LinkEvent {
    /// A whole frame arrived.
    Frame { link: LinkId, frame: RawFrame },
    /// The transport is usable (bound, connected, opened).
    Up { link: LinkId, detail: String },
    /// An I/O error; connecting transports retry after it.
    IoError { link: LinkId, error: String },
}

/// Counters of one link, updated by its task.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub frames_in: AtomicU64,
    pub frames_out: AtomicU64,
    pub bad_crc: AtomicU64,
    pub garbage_bytes: AtomicU64,
    pub unknown_id: AtomicU64,
    pub io_errors: AtomicU64,
    /// Frames dropped because the link was not connected or its queue was full.
    pub dropped_out: AtomicU64,
}

/// A copy of a link's counters.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct LinkStatsSnapshot {
    pub frames_in: u64,
    pub frames_out: u64,
    pub bad_crc: u64,
    pub garbage_bytes: u64,
    pub unknown_id: u64,
    pub io_errors: u64,
    pub dropped_out: u64,
}

impl LinkStats {
    pub fn snapshot(&self) -> LinkStatsSnapshot {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LinkStatsSnapshot {
            frames_in: l(&self.frames_in),
            frames_out: l(&self.frames_out),
            bad_crc: l(&self.bad_crc),
            garbage_bytes: l(&self.garbage_bytes),
            unknown_id: l(&self.unknown_id),
            io_errors: l(&self.io_errors),
            dropped_out: l(&self.dropped_out),
        }
    }

    /// Adds what a decoder counted since `before`.
    fn add_decode(&self, before: DecodeStats, after: DecodeStats) {
        self.frames_in.fetch_add(after.frames - before.frames, Ordering::Relaxed);
        self.bad_crc.fetch_add(after.bad_crc - before.bad_crc, Ordering::Relaxed);
        self.garbage_bytes.fetch_add(after.garbage_bytes - before.garbage_bytes, Ordering::Relaxed);
        self.unknown_id.fetch_add(after.unknown_id - before.unknown_id, Ordering::Relaxed);
    }
}

/// The pieces a link task works with.
pub(crate) struct LinkTask {
    pub(crate) id: LinkId,
    pub(crate) address: LinkAddress,
    pub(crate) events: mpsc::Sender<LinkEvent>,
    pub(crate) outgoing: mpsc::Receiver<RawFrame>,
    pub(crate) stats: Arc<LinkStats>,
}

/// Decodes `bytes` and reports each frame; false if the receiver is gone.
async fn deliver<M: Message>(task: &LinkTask, decoder: &mut FrameDecoder, bytes: &[u8]) -> bool {
    let before = decoder.stats();
    decoder.push(bytes);
    let mut frames = Vec::new();
    while let Some(frame) = decoder.next_frame::<M>() {
        frames.push(frame);
    }
    task.stats.add_decode(before, decoder.stats());
    for frame in frames {
        if task.events.send(LinkEvent::Frame { link: task.id, frame }).await.is_err() {
            return false;
        }
    }
    true
}

async fn report(task: &LinkTask, event: LinkEvent) -> bool {
    if let LinkEvent::IoError { error, .. } = &event {
        task.stats.io_errors.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(link = task.id, address = %task.address, %error, "link I/O error");
    }
    task.events.send(event).await.is_ok()
}

async fn resolve(host: &str, port: u16) -> io::Result<SocketAddr> {
    tokio::net::lookup_host((host, port))
        .await?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, format!("{host} does not resolve")))
}

/// Runs the link until the hub goes away. Returns an error only if the link
/// cannot start at all (bad address, port in use).
pub(crate) async fn run_link<M: Message + Send + 'static>(mut task: LinkTask) -> io::Result<()> {
    match task.address.clone() {
        LinkAddress::UdpIn { host, port } => {
            let socket = UdpSocket::bind(resolve(&host, port).await?).await?;
            run_udp::<M>(&mut task, socket, None).await
        }
        LinkAddress::UdpOut { host, port } => {
            let remote = resolve(&host, port).await?;
            let local: SocketAddr = if remote.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }.parse().expect("literal");
            let socket = UdpSocket::bind(local).await?;
            run_udp::<M>(&mut task, socket, Some(remote)).await
        }
        LinkAddress::TcpIn { host, port } => {
            let listener = TcpListener::bind(resolve(&host, port).await?).await?;
            run_tcp_server::<M>(&mut task, listener).await
        }
        LinkAddress::TcpOut { host, port } => {
            run_reconnecting::<M, _, _>(&mut task, || {
                let host = host.clone();
                async move {
                    let addr = resolve(&host, port).await?;
                    let stream = TcpStream::connect(addr).await?;
                    stream.set_nodelay(true)?;
                    Ok(stream)
                }
            })
            .await
        }
        LinkAddress::Serial { device, baud } => {
            run_reconnecting::<M, _, _>(&mut task, || {
                use tokio_serial::SerialPortBuilderExt;
                let opened = tokio_serial::new(device.clone(), baud).open_native_async().map_err(io::Error::from);
                std::future::ready(opened)
            })
            .await
        }
    }
}

async fn run_udp<M: Message>(task: &mut LinkTask, socket: UdpSocket, remote: Option<SocketAddr>) -> io::Result<()> {
    let local = socket.local_addr()?;
    if !report(task, LinkEvent::Up { link: task.id, detail: format!("UDP bound to {local}") }).await {
        return Ok(());
    }
    // A server answers every peer heard recently; a client talks to its remote.
    let mut peers: Vec<(SocketAddr, Instant)> = Vec::new();
    let mut decoder = FrameDecoder::new();
    let mut buf = vec![0u8; 65_536];
    loop {
        tokio::select! {
            received = socket.recv_from(&mut buf) => match received {
                Ok((n, from)) => {
                    if remote.is_none() {
                        let now = Instant::now();
                        match peers.iter_mut().find(|(a, _)| *a == from) {
                            Some(p) => p.1 = now,
                            None => {
                                tracing::info!(link = task.id, peer = %from, "new UDP peer");
                                peers.push((from, now));
                            }
                        }
                    }
                    if !deliver::<M>(task, &mut decoder, &buf[..n]).await {
                        return Ok(());
                    }
                    // A datagram carries whole frames: a tail is garbage, not the start of the next one.
                    let before = decoder.stats();
                    let late = decoder.finish_datagram::<M>();
                    task.stats.add_decode(before, decoder.stats());
                    for frame in late {
                        if task.events.send(LinkEvent::Frame { link: task.id, frame }).await.is_err() {
                            return Ok(());
                        }
                    }
                }
                Err(e) => {
                    // ICMP "port unreachable" and friends: report, keep going.
                    if !report(task, LinkEvent::IoError { link: task.id, error: e.to_string() }).await {
                        return Ok(());
                    }
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            },
            frame = task.outgoing.recv() => {
                let Some(frame) = frame else { return Ok(()) };
                let targets: Vec<SocketAddr> = match remote {
                    Some(r) => vec![r],
                    None => {
                        let now = Instant::now();
                        peers.retain(|(_, seen)| now.duration_since(*seen) < UDP_PEER_TIMEOUT);
                        peers.iter().map(|(a, _)| *a).collect()
                    }
                };
                if targets.is_empty() {
                    task.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                }
                for to in targets {
                    match socket.send_to(frame.bytes(), to).await {
                        Ok(_) => { task.stats.frames_out.fetch_add(1, Ordering::Relaxed); }
                        Err(e) => {
                            if !report(task, LinkEvent::IoError { link: task.id, error: format!("send to {to}: {e}") }).await {
                                return Ok(());
                            }
                        }
                    }
                }
            }
        }
    }
}

async fn run_tcp_server<M: Message + Send + 'static>(task: &mut LinkTask, listener: TcpListener) -> io::Result<()> {
    let local = listener.local_addr()?;
    if !report(task, LinkEvent::Up { link: task.id, detail: format!("TCP listening on {local}") }).await {
        return Ok(());
    }
    let mut clients: Vec<(SocketAddr, tokio::net::tcp::OwnedWriteHalf)> = Vec::new();
    // Readers tell the writer side when their client closed.
    let (closed_tx, mut closed_rx) = mpsc::channel::<SocketAddr>(16);
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    tracing::info!(link = task.id, %peer, "TCP client connected");
                    let _ = stream.set_nodelay(true);
                    let (mut read, write) = stream.into_split();
                    clients.push((peer, write));
                    let events = task.events.clone();
                    let stats = task.stats.clone();
                    let id = task.id;
                    let closed = closed_tx.clone();
                    tokio::spawn(async move {
                        let mut decoder = FrameDecoder::new();
                        let mut buf = vec![0u8; 4096];
                        loop {
                            match read.read(&mut buf).await {
                                Ok(0) => break,
                                Ok(n) => {
                                    let before = decoder.stats();
                                    decoder.push(&buf[..n]);
                                    while let Some(frame) = decoder.next_frame::<M>() {
                                        if events.send(LinkEvent::Frame { link: id, frame }).await.is_err() {
                                            return;
                                        }
                                    }
                                    stats.add_decode(before, decoder.stats());
                                }
                                Err(e) => {
                                    stats.io_errors.fetch_add(1, Ordering::Relaxed);
                                    let _ = events.send(LinkEvent::IoError { link: id, error: format!("client {peer}: {e}") }).await;
                                    break;
                                }
                            }
                        }
                        let _ = closed.send(peer).await;
                    });
                }
                Err(e) => {
                    if !report(task, LinkEvent::IoError { link: task.id, error: format!("accept: {e}") }).await {
                        return Ok(());
                    }
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
            Some(peer) = closed_rx.recv() => {
                tracing::info!(link = task.id, %peer, "TCP client gone");
                clients.retain(|(p, _)| *p != peer);
            }
            frame = task.outgoing.recv() => {
                let Some(frame) = frame else { return Ok(()) };
                if clients.is_empty() {
                    task.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                }
                let mut failed = Vec::new();
                for (peer, write) in clients.iter_mut() {
                    match write.write_all(frame.bytes()).await {
                        Ok(()) => { task.stats.frames_out.fetch_add(1, Ordering::Relaxed); }
                        Err(_) => failed.push(*peer),
                    }
                }
                clients.retain(|(p, _)| !failed.contains(p));
            }
        }
    }
}

/// Connects with `connect`, runs the byte stream until it fails, reconnects with back-off.
async fn run_reconnecting<M, S, F>(task: &mut LinkTask, connect: impl Fn() -> F) -> io::Result<()>
where
    M: Message,
    S: AsyncRead + AsyncWrite + Unpin,
    F: std::future::Future<Output = io::Result<S>>,
{
    let mut backoff = RECONNECT_MIN;
    loop {
        // Keep draining outgoing frames while we wait, so senders never block on a dead link.
        let connected = tokio::select! {
            c = connect() => c,
            frame = task.outgoing.recv() => {
                if frame.is_none() { return Ok(()); }
                task.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                continue;
            }
        };
        match connected {
            Ok(stream) => {
                backoff = RECONNECT_MIN;
                if !report(task, LinkEvent::Up { link: task.id, detail: format!("connected to {}", task.address) }).await {
                    return Ok(());
                }
                match run_stream::<M, S>(task, stream).await {
                    StreamEnd::HubGone => return Ok(()),
                    StreamEnd::Failed(e) => {
                        if !report(task, LinkEvent::IoError { link: task.id, error: e.to_string() }).await {
                            return Ok(());
                        }
                    }
                }
            }
            Err(e) => {
                if !report(task, LinkEvent::IoError { link: task.id, error: format!("connect {}: {e}", task.address) }).await {
                    return Ok(());
                }
            }
        }
        let wait = tokio::time::sleep(backoff);
        tokio::pin!(wait);
        loop {
            tokio::select! {
                _ = &mut wait => break,
                frame = task.outgoing.recv() => {
                    if frame.is_none() { return Ok(()); }
                    task.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        backoff = (backoff * 2).min(RECONNECT_MAX);
    }
}

enum StreamEnd {
    HubGone,
    Failed(io::Error),
}

async fn run_stream<M: Message, S: AsyncRead + AsyncWrite + Unpin>(task: &mut LinkTask, stream: S) -> StreamEnd {
    let (mut read, mut write) = tokio::io::split(stream);
    let mut decoder = FrameDecoder::new();
    let mut buf = vec![0u8; 4096];
    loop {
        tokio::select! {
            r = read.read(&mut buf) => match r {
                Ok(0) => return StreamEnd::Failed(io::Error::new(io::ErrorKind::UnexpectedEof, "peer closed the connection")),
                Ok(n) => if !deliver::<M>(task, &mut decoder, &buf[..n]).await { return StreamEnd::HubGone },
                Err(e) => return StreamEnd::Failed(e),
            },
            frame = task.outgoing.recv() => {
                let Some(frame) = frame else { return StreamEnd::HubGone };
                if let Err(e) = write.write_all(frame.bytes()).await {
                    return StreamEnd::Failed(e);
                }
                task.stats.frames_out.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}
