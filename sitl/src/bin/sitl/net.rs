//! The sockets: per vehicle a UDP server and a TCP server on the same port
//! number, and one UDP socket per `--out` target. Small tokio tasks move
//! bytes between the sockets and the main loop; they never parse.

use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::{Context, Result};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::mpsc;

use sitl::serve::PeerAddr;

/// Input from the network for the main loop.
pub enum NetEvent {
    Bytes { vehicle: usize, from: PeerAddr, bytes: Vec<u8>, datagram: bool },
    TcpOpened { vehicle: usize, conn: u64, writer: mpsc::Sender<Vec<u8>> },
    TcpClosed { vehicle: usize, conn: u64 },
}

/// The sending side of one vehicle's sockets.
pub struct VehicleSockets {
    pub udp: Arc<UdpSocket>,
    /// One socket per `--out` target, with the target.
    pub outs: Vec<(Arc<UdpSocket>, SocketAddr)>,
    pub udp_addr: SocketAddr,
    pub tcp_addr: SocketAddr,
}

/// Bounded queues: under a flood, input is dropped rather than memory grown
/// or the simulation stalled.
pub const INPUT_QUEUE: usize = 8192;
const TCP_WRITE_QUEUE: usize = 4096;

pub async fn bind_vehicle(vehicle: usize, port: u16, outs: &[SocketAddr], tx: mpsc::Sender<NetEvent>, conn_ids: Arc<std::sync::atomic::AtomicU64>) -> Result<VehicleSockets> {
    let addr: SocketAddr = ([127, 0, 0, 1], port).into();
    let udp = Arc::new(UdpSocket::bind(addr).await.with_context(|| format!("binding UDP {addr}"))?);
    let listener = TcpListener::bind(addr).await.with_context(|| format!("binding TCP {addr}"))?;
    let udp_addr = udp.local_addr()?;
    let tcp_addr = listener.local_addr()?;
    spawn_udp_reader(vehicle, udp.clone(), None, tx.clone());
    let mut out_socks = Vec::new();
    for &target in outs {
        let local: SocketAddr = if target.ip().is_loopback() { ([127, 0, 0, 1], 0).into() } else { ([0, 0, 0, 0], 0).into() };
        let s = Arc::new(UdpSocket::bind(local).await.with_context(|| format!("binding a socket for --out {target}"))?);
        spawn_udp_reader(vehicle, s.clone(), Some(target), tx.clone());
        out_socks.push((s, target));
    }
    tokio::spawn(accept_loop(vehicle, listener, tx, conn_ids));
    Ok(VehicleSockets { udp, outs: out_socks, udp_addr, tcp_addr })
}

/// Datagrams from the server port (any client) or from an `--out` target.
fn spawn_udp_reader(vehicle: usize, socket: Arc<UdpSocket>, out: Option<SocketAddr>, tx: mpsc::Sender<NetEvent>) {
    tokio::spawn(async move {
        let mut buf = vec![0u8; 65_536];
        loop {
            match socket.recv_from(&mut buf).await {
                Ok((n, from)) => {
                    let from = match out {
                        Some(target) if from == target => PeerAddr::Out(target),
                        // Only the target answers on an --out socket.
                        Some(_) => continue,
                        None => PeerAddr::Udp(from),
                    };
                    let _ = tx.try_send(NetEvent::Bytes { vehicle, from, bytes: buf[..n].to_vec(), datagram: true });
                }
                // ICMP port-unreachable from a closed client shows up here: keep serving.
                Err(e) => tracing::debug!("udp receive: {e}"),
            }
            if tx.is_closed() {
                return;
            }
        }
    });
}

async fn accept_loop(vehicle: usize, listener: TcpListener, tx: mpsc::Sender<NetEvent>, conn_ids: Arc<std::sync::atomic::AtomicU64>) {
    loop {
        let (stream, peer) = match listener.accept().await {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!("tcp accept: {e}");
                tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        let conn = conn_ids.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        tracing::info!(vehicle, conn, %peer, "tcp client connected");
        let (mut rd, mut wr) = stream.into_split();
        let (wtx, mut wrx) = mpsc::channel::<Vec<u8>>(TCP_WRITE_QUEUE);
        if tx.send(NetEvent::TcpOpened { vehicle, conn, writer: wtx }).await.is_err() {
            return;
        }
        tokio::spawn(async move {
            while let Some(bytes) = wrx.recv().await {
                if wr.write_all(&bytes).await.is_err() {
                    break;
                }
            }
        });
        let tx = tx.clone();
        tokio::spawn(async move {
            let mut buf = vec![0u8; 16_384];
            loop {
                match rd.read(&mut buf).await {
                    Ok(0) | Err(_) => break,
                    Ok(n) => {
                        // A stream must not lose bytes mid-frame: wait for room.
                        let ev = NetEvent::Bytes { vehicle, from: PeerAddr::Tcp(conn), bytes: buf[..n].to_vec(), datagram: false };
                        if tx.send(ev).await.is_err() {
                            return;
                        }
                    }
                }
            }
            let _ = tx.send(NetEvent::TcpClosed { vehicle, conn }).await;
        });
    }
}

/// Writes one frame to a peer without waiting: a full socket buffer or
/// queue drops the frame (telemetry is periodic; the next one follows).
pub fn send_to(sockets: &VehicleSockets, tcp: &std::collections::HashMap<u64, mpsc::Sender<Vec<u8>>>, to: PeerAddr, bytes: Vec<u8>) {
    match to {
        PeerAddr::Udp(addr) => {
            let _ = sockets.udp.try_send_to(&bytes, addr);
        }
        PeerAddr::Out(addr) => {
            if let Some((s, _)) = sockets.outs.iter().find(|(_, t)| *t == addr) {
                let _ = s.try_send_to(&bytes, addr);
            }
        }
        PeerAddr::Tcp(conn) => {
            if let Some(w) = tcp.get(&conn) {
                let _ = w.try_send(bytes);
            }
        }
    }
}
