//! The tokio driver: one UDP socket carrying a [`PeerLink`], run in its own task.
//!
//! [`CoordinationLink`] is the handle the mission code holds: it sends payloads, receives
//! [`LinkEvent`]s and reads the counters; [`StatePublisher`] streams the vehicle's state and
//! [`CoordinationLink::peer_states`] watches the peers'. Dropping the handle (or calling
//! [`CoordinationLink::shutdown`]) stops the task.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::net::UdpSocket;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;

use super::link::{LinkConfig, LinkError, LinkEvent, LinkStats, PeerId, PeerLink};
use super::vehicle_state::{PeerStates, VehicleState};
use taems::gpgp::Envelope;
use crate::link::{Direction, TlogError, TlogWriter};

/// Largest datagram read.
const MAX_DATAGRAM: usize = 65_536;

/// Why the driver could not start or a request could not be served.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The socket could not be bound.
    #[error("cannot bind the coordination socket to {addr}")]
    Bind {
        /// Requested address.
        addr: SocketAddr,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The link refused the request.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The driver task has stopped.
    #[error("the coordination link task has stopped")]
    Stopped,
    /// Waiting for a condition took too long.
    #[error("timed out after {0:?} waiting for {1}")]
    Timeout(Duration, &'static str),
    /// A tlog capture file could not be created.
    #[error(transparent)]
    Capture(#[from] TlogError),
}

enum Request {
    Send(Target, Envelope, oneshot::Sender<Result<usize, LinkError>>),
    Peers(oneshot::Sender<Vec<(PeerId, String)>>),
    Unacknowledged(oneshot::Sender<usize>),
    PublishState(VehicleState),
}

enum Target {
    Peer(PeerId),
    Agent(String),
    All,
}

/// Handle to a running coordination link.
pub struct CoordinationLink {
    id: PeerId,
    local_addr: SocketAddr,
    requests: mpsc::UnboundedSender<Request>,
    events: mpsc::UnboundedReceiver<LinkEvent>,
    stats: watch::Receiver<LinkStats>,
    peer_states: watch::Receiver<PeerStates>,
    task: Option<JoinHandle<()>>,
}

/// Streams this vehicle's state to the peers of a running link (cheap to clone).
#[derive(Debug, Clone)]
pub struct StatePublisher {
    requests: mpsc::UnboundedSender<Request>,
}

impl StatePublisher {
    /// Sends `state` once to every connected peer, unacknowledged; fails only once the link has stopped.
    pub fn publish(&self, state: VehicleState) -> Result<(), DriverError> {
        self.requests.send(Request::PublishState(state)).map_err(|_| DriverError::Stopped)
    }
}

impl CoordinationLink {
    /// Binds `bind` (use 127.0.0.1:0 for any free port) and starts the link.
    pub async fn bind(bind: SocketAddr, config: LinkConfig) -> Result<Self, DriverError> {
        Self::bind_with_capture(bind, config, None).await
    }

    /// As [`CoordinationLink::bind`], also appending every datagram sent and received to a
    /// .tlog file (see [`crate::tlog`]), so the traffic can be decoded with pymavlink.
    pub async fn bind_with_capture(bind: SocketAddr, config: LinkConfig, capture: Option<PathBuf>) -> Result<Self, DriverError> {
        let socket = UdpSocket::bind(bind).await.map_err(|source| DriverError::Bind { addr: bind, source })?;
        let local_addr = socket.local_addr().map_err(|source| DriverError::Bind { addr: bind, source })?;
        let capture = capture.map(|path| TlogWriter::create(&path)).transpose()?;
        let id = config.id;
        let link = PeerLink::new(config, Instant::now());
        let (req_tx, req_rx) = mpsc::unbounded_channel();
        let (ev_tx, ev_rx) = mpsc::unbounded_channel();
        let (stats_tx, stats_rx) = watch::channel(LinkStats::default());
        let (states_tx, states_rx) = watch::channel(PeerStates::new());
        let channels = Channels { events: ev_tx, stats: stats_tx, peer_states: states_tx };
        let task = tokio::spawn(drive(Arc::new(socket), link, req_rx, channels, capture));
        Ok(Self { id, local_addr, requests: req_tx, events: ev_rx, stats: stats_rx, peer_states: states_rx, task: Some(task) })
    }

    /// Our identity on the link.
    pub fn id(&self) -> PeerId {
        self.id
    }

    /// The address the socket is bound to.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The latest counters.
    pub fn stats(&self) -> LinkStats {
        *self.stats.borrow()
    }

    /// A handle streaming this vehicle's state to the peers.
    pub fn state_publisher(&self) -> StatePublisher {
        StatePublisher { requests: self.requests.clone() }
    }

    /// The newest state of each peer agent with its arrival time; the watch ends when the link stops.
    pub fn peer_states(&self) -> watch::Receiver<PeerStates> {
        self.peer_states.clone()
    }

    async fn request<T>(&self, make: impl FnOnce(oneshot::Sender<T>) -> Request) -> Result<T, DriverError> {
        let (tx, rx) = oneshot::channel();
        self.requests.send(make(tx)).map_err(|_| DriverError::Stopped)?;
        rx.await.map_err(|_| DriverError::Stopped)
    }

    /// Queues `envelope` for reliable delivery to `to`.
    pub async fn send(&self, to: PeerId, envelope: Envelope) -> Result<(), DriverError> {
        self.request(|tx| Request::Send(Target::Peer(to), envelope, tx)).await??;
        Ok(())
    }

    /// Queues `envelope` for the peer running `agent` (what a taems `Transmit` names).
    pub async fn send_to_agent(&self, agent: &str, envelope: Envelope) -> Result<(), DriverError> {
        self.request(|tx| Request::Send(Target::Agent(agent.to_string()), envelope, tx)).await??;
        Ok(())
    }

    /// Queues `envelope` for every connected peer; returns how many.
    pub async fn broadcast(&self, envelope: Envelope) -> Result<usize, DriverError> {
        Ok(self.request(|tx| Request::Send(Target::All, envelope, tx)).await??)
    }

    /// Connected peers and their agent names.
    pub async fn peers(&self) -> Result<Vec<(PeerId, String)>, DriverError> {
        self.request(Request::Peers).await
    }

    /// The next event; `None` once the link task has stopped.
    pub async fn next_event(&mut self) -> Option<LinkEvent> {
        self.events.recv().await
    }

    /// Waits until peers running all of `agents` are up, returning the events that
    /// arrived meanwhile other than those PeerUp events (so nothing is lost).
    pub async fn wait_for_agents(&mut self, agents: &[&str], timeout: Duration) -> Result<Vec<LinkEvent>, DriverError> {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut other = Vec::new();
        loop {
            let up = self.peers().await?;
            if agents.iter().all(|a| up.iter().any(|(_, name)| name == a)) {
                return Ok(other);
            }
            match tokio::time::timeout_at(deadline, self.events.recv()).await {
                Err(_) => return Err(DriverError::Timeout(timeout, "the peers' agents")),
                Ok(None) => return Err(DriverError::Stopped),
                Ok(Some(LinkEvent::PeerUp { .. })) => {}
                Ok(Some(e)) => other.push(e),
            }
        }
    }

    /// Waits until everything sent has been acknowledged (or the peers are gone).
    pub async fn flush(&self, timeout: Duration) -> Result<(), DriverError> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            if self.request(Request::Unacknowledged).await? == 0 {
                return Ok(());
            }
            if tokio::time::Instant::now() >= deadline {
                return Err(DriverError::Timeout(timeout, "acknowledgements"));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Stops the link task.
    pub async fn shutdown(mut self) {
        if let Some(task) = self.task.take() {
            task.abort();
            let _ = task.await;
        }
    }
}

impl Drop for CoordinationLink {
    fn drop(&mut self) {
        if let Some(task) = &self.task {
            task.abort();
        }
    }
}

/// Where the driver task reports.
struct Channels {
    events: mpsc::UnboundedSender<LinkEvent>,
    stats: watch::Sender<LinkStats>,
    peer_states: watch::Sender<PeerStates>,
}

async fn drive(
    socket: Arc<UdpSocket>,
    mut link: PeerLink,
    mut requests: mpsc::UnboundedReceiver<Request>,
    channels: Channels,
    mut capture: Option<TlogWriter>,
) {
    let Channels { events, stats, peer_states } = channels;
    let mut buf = vec![0u8; MAX_DATAGRAM];
    loop {
        while let Some(t) = link.poll_transmit() {
            record(&mut capture, Direction::Out, &t.contents);
            if let Err(e) = socket.send_to(&t.contents, t.destination).await {
                tracing::debug!(destination = %t.destination, error = %e, "coordination send failed");
            }
        }
        while let Some(e) = link.poll_event() {
            // Nobody listening is not an error: the link keeps acknowledging.
            let _ = events.send(e);
        }
        stats.send_replace(link.stats());
        if link.take_states_changed() {
            peer_states.send_replace(link.peer_states().clone());
        }
        let wake = link.poll_timeout().unwrap_or_else(|| Instant::now() + Duration::from_secs(1));
        tokio::select! {
            received = socket.recv_from(&mut buf) => match received {
                Ok((n, from)) => {
                    record(&mut capture, Direction::In(0), &buf[..n]);
                    link.handle_datagram(Instant::now(), from, &buf[..n]);
                }
                Err(e) => tracing::debug!(error = %e, "coordination receive failed"),
            },
            request = requests.recv() => match request {
                None => return,
                Some(r) => serve(&mut link, r),
            },
            _ = tokio::time::sleep_until(tokio::time::Instant::from_std(wake)) => link.handle_timeout(Instant::now()),
        }
    }
}

fn serve(link: &mut PeerLink, request: Request) {
    let now = Instant::now();
    match request {
        Request::Send(target, envelope, reply) => {
            let result = match target {
                Target::Peer(p) => link.send(now, p, &envelope).map(|()| 1),
                Target::Agent(a) => link.send_to_agent(now, &a, &envelope).map(|()| 1),
                Target::All => link.broadcast(now, &envelope),
            };
            let _ = reply.send(result);
        }
        Request::Peers(reply) => {
            let _ = reply.send(link.peers());
        }
        Request::Unacknowledged(reply) => {
            let n = link.peers().iter().map(|(p, _)| link.unacknowledged(*p)).sum();
            let _ = reply.send(n);
        }
        Request::PublishState(state) => {
            link.publish_state(&state);
        }
    }
}

fn record(capture: &mut Option<TlogWriter>, direction: Direction, frame: &[u8]) {
    let Some(writer) = capture else { return };
    if let Err(e) = writer.record(direction, frame) {
        tracing::warn!(error = %e, "capture write failed; capture stopped");
        *capture = None;
    }
}
