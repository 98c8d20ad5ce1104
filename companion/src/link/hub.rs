//! The hub: several links at once, the tlog, and MAVLink routing between links.
//!
//! Link tasks report frames to the hub task; the hub records them, forwards
//! them (when asked) by the routing rules, and hands them to subscribers.
//! Whatever this program sends goes through the hub too, so it is recorded.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use mavlink::{MavHeader, Message};
use tokio::sync::{mpsc, watch};

use super::address::LinkAddress;
use super::frame::RawFrame;
use super::router::{LinkId, Router, Target};
use super::transport::{LinkEvent, LinkStats, LinkStatsSnapshot, LinkTask, run_link};
use super::tlog::{Direction, TlogError, TlogWriter};

const LINK_QUEUE: usize = 512;
const SUBSCRIBER_QUEUE: usize = 2048;

/// Where a frame this program sends should go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destination {
    /// One link.
    Link(LinkId),
    /// Every link.
    All,
    /// By the routing table (addressed frames to where the target was seen).
    Routed(Target),
}

/// A frame received on a link.
#[derive(Debug, Clone)]
pub struct Inbound {
    pub link: LinkId,
    pub frame: RawFrame,
}

/// The state of one link as the hub saw it last.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkStatus {
    Starting,
    Up(String),
    /// The last I/O error (the link keeps trying).
    Error(String),
    /// The link could not start at all.
    Failed(String),
}

/// Why the hub could not start.
#[derive(Debug, thiserror::Error)]
pub enum HubError {
    #[error(transparent)]
    Tlog(#[from] TlogError),
    #[error("no links configured")]
    NoLinks,
}

/// Collects links and options, then starts the hub.
#[derive(Debug, Default)]
pub struct HubBuilder {
    links: Vec<LinkAddress>,
    forward: bool,
    tlog: Option<PathBuf>,
}

impl HubBuilder {
    pub fn new() -> Self {
        HubBuilder::default()
    }
    /// Adds a link and returns its id (ids count from 0 in the order added).
    pub fn link(&mut self, address: LinkAddress) -> LinkId {
        self.links.push(address);
        self.links.len() - 1
    }
    /// Route frames between links (a GCS can watch the vehicle through us).
    pub fn forward(&mut self, on: bool) -> &mut Self {
        self.forward = on;
        self
    }
    /// Record every frame in and out to this file.
    pub fn tlog(&mut self, path: Option<PathBuf>) -> &mut Self {
        self.tlog = path;
        self
    }

    /// Spawns the link tasks and the hub task. `M` is the dialect used to read
    /// routing targets and check CRCs; frames of other dialects pass unverified.
    pub fn start<M: Message + Send + 'static>(self) -> Result<Hub, HubError> {
        if self.links.is_empty() {
            return Err(HubError::NoLinks);
        }
        let tlog = self.tlog.as_deref().map(TlogWriter::create).transpose()?;
        let (event_tx, event_rx) = mpsc::channel(4096);
        let (out_tx, out_rx) = mpsc::channel(4096);
        let (sub_tx, sub_rx) = mpsc::unbounded_channel();
        let mut link_senders = Vec::new();
        let mut stats = Vec::new();
        let mut status_txs = Vec::new();
        let mut status_rxs = Vec::new();
        for (id, address) in self.links.iter().enumerate() {
            let (tx, rx) = mpsc::channel(LINK_QUEUE);
            let s = Arc::new(LinkStats::default());
            let (status_tx, status_rx) = watch::channel(LinkStatus::Starting);
            let status_tx = Arc::new(status_tx);
            status_txs.push(status_tx.clone());
            status_rxs.push(status_rx);
            let task = LinkTask { id, address: address.clone(), events: event_tx.clone(), outgoing: rx, stats: s.clone() };
            let address = address.clone();
            tokio::spawn(async move {
                if let Err(e) = run_link::<M>(task).await {
                    tracing::error!(link = id, %address, error = %e, "link failed to start");
                    let _ = status_tx.send(LinkStatus::Failed(format!("{address}: {e}")));
                }
            });
            link_senders.push(tx);
            stats.push(s);
        }
        let core = HubTask::<M> {
            links: link_senders,
            stats: stats.clone(),
            router: Router::new(),
            forward: self.forward,
            tlog,
            subscribers: Vec::new(),
            status: status_txs,
            _dialect: std::marker::PhantomData,
        };
        tokio::spawn(core.run(event_rx, out_rx, sub_rx));
        Ok(Hub { addresses: self.links, out: out_tx, subscribe: sub_tx, stats, status: status_rxs })
    }
}

struct Subscriber {
    links: Option<Vec<LinkId>>,
    tx: mpsc::Sender<Inbound>,
}

struct Outbound {
    destination: Destination,
    frame: RawFrame,
}

type SubscribeRequest = (Option<Vec<LinkId>>, mpsc::Sender<Inbound>);

/// A handle on the running hub; cheap to clone.
#[derive(Clone)]
pub struct Hub {
    addresses: Vec<LinkAddress>,
    out: mpsc::Sender<Outbound>,
    subscribe: mpsc::UnboundedSender<SubscribeRequest>,
    stats: Vec<Arc<LinkStats>>,
    status: Vec<watch::Receiver<LinkStatus>>,
}

/// The hub task is gone (the program is shutting down).
#[derive(Debug, thiserror::Error, Clone, Copy, PartialEq, Eq)]
#[error("the link hub has stopped")]
pub struct HubClosed;

impl Hub {
    /// Frames received on `links` (None = every link), in arrival order.
    pub fn subscribe(&self, links: Option<Vec<LinkId>>) -> mpsc::Receiver<Inbound> {
        let (tx, rx) = mpsc::channel(SUBSCRIBER_QUEUE);
        let _ = self.subscribe.send((links, tx));
        rx
    }

    /// Sends an already-encoded frame.
    pub async fn send_frame(&self, destination: Destination, frame: RawFrame) -> Result<(), HubClosed> {
        self.out.send(Outbound { destination, frame }).await.map_err(|_| HubClosed)
    }

    /// Encodes `msg` as MAVLink 2 and sends it.
    pub async fn send<M: Message>(&self, destination: Destination, header: MavHeader, msg: &M) -> Result<(), HubClosed> {
        self.send_frame(destination, RawFrame::encode_v2(header, msg)).await
    }

    /// The configured addresses, by link id.
    pub fn addresses(&self) -> &[LinkAddress] {
        &self.addresses
    }

    pub fn stats(&self, link: LinkId) -> Option<LinkStatsSnapshot> {
        self.stats.get(link).map(|s| s.snapshot())
    }

    pub fn status(&self, link: LinkId) -> Option<watch::Receiver<LinkStatus>> {
        self.status.get(link).cloned()
    }
}

struct HubTask<M> {
    links: Vec<mpsc::Sender<RawFrame>>,
    stats: Vec<Arc<LinkStats>>,
    router: Router,
    forward: bool,
    tlog: Option<TlogWriter>,
    subscribers: Vec<Subscriber>,
    status: Vec<Arc<watch::Sender<LinkStatus>>>,
    _dialect: std::marker::PhantomData<fn() -> M>,
}

impl<M: Message> HubTask<M> {
    async fn run(
        mut self,
        mut events: mpsc::Receiver<LinkEvent>,
        mut out: mpsc::Receiver<Outbound>,
        mut subscribe: mpsc::UnboundedReceiver<SubscribeRequest>,
    ) {
        let all: Vec<LinkId> = (0..self.links.len()).collect();
        loop {
            tokio::select! {
                biased;
                Some((links, tx)) = subscribe.recv() => self.subscribers.push(Subscriber { links, tx }),
                event = events.recv() => match event {
                    Some(LinkEvent::Frame { link, frame }) => self.inbound(link, frame, &all),
                    Some(LinkEvent::Up { link, detail }) => {
                        tracing::info!(link, %detail, "link up");
                        let _ = self.status[link].send(LinkStatus::Up(detail));
                    }
                    Some(LinkEvent::IoError { link, error }) => {
                        let _ = self.status[link].send(LinkStatus::Error(error));
                    }
                    None => return,
                },
                msg = out.recv() => match msg {
                    Some(o) => self.outbound(o, &all),
                    None => return,
                },
            }
        }
    }

    fn record(&mut self, direction: Direction, frame: &RawFrame) {
        if let Some(t) = &mut self.tlog {
            if let Err(e) = t.record(direction, frame.bytes()) {
                tracing::error!(error = %e, "tlog write failed; recording stops");
                self.tlog = None;
            }
        }
    }

    fn send_to(&self, link: LinkId, frame: &RawFrame) {
        if self.links[link].try_send(frame.clone()).is_err() {
            self.stats[link].dropped_out.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn inbound(&mut self, link: LinkId, frame: RawFrame, all: &[LinkId]) {
        self.record(Direction::In(link), &frame);
        self.router.learn(link, frame.system_id(), frame.component_id());
        if self.forward && all.len() > 1 {
            let target = match frame.decode::<M>() {
                Ok(msg) => Target::of(&msg),
                // Unknown ids go everywhere (the routing guide); bad ones nowhere.
                Err(super::frame::DecodeError::UnknownMessage(_)) => Target::Broadcast,
                Err(_) => return self.deliver(link, frame),
            };
            for dest in self.router.destinations(Some(link), target, all) {
                self.send_to(dest, &frame);
            }
        }
        self.deliver(link, frame);
    }

    fn deliver(&mut self, link: LinkId, frame: RawFrame) {
        self.subscribers.retain(|s| !s.tx.is_closed());
        for s in &self.subscribers {
            if s.links.as_ref().is_none_or(|l| l.contains(&link)) {
                if s.tx.try_send(Inbound { link, frame: frame.clone() }).is_err() {
                    tracing::warn!(link, "a subscriber is not keeping up; frame dropped for it");
                }
            }
        }
    }

    fn outbound(&mut self, o: Outbound, all: &[LinkId]) {
        self.record(Direction::Out, &o.frame);
        let dests = match o.destination {
            Destination::Link(l) if l < self.links.len() => vec![l],
            Destination::Link(_) => Vec::new(),
            Destination::All => all.to_vec(),
            Destination::Routed(target) => self.router.destinations(None, target, all),
        };
        for d in dests {
            self.send_to(d, &o.frame);
        }
    }
}
