//! Coordination transport: the agents' messages over MAVLink 2 between companion computers.
//!
//! Layers, bottom up:
//! - [`dialect`]: the COORD_* messages (plus common.xml) generated from `mavlink/coordination.xml`;
//! - [`wire`]: datagrams to checked frames and back, with MAVLink 2 signing;
//! - [`chunk`]: large documents split into numbered chunks and reassembled;
//! - [`payload`]: the agents' envelopes (`taems::gpgp::Envelope`) as dialect messages;
//! - [`link`]: [`PeerLink`], the sans-IO peer link (discovery, acknowledgement,
//!   retransmission, ordering, peer loss);
//! - [`driver`]: [`CoordinationLink`], a tokio task running a `PeerLink` on a UDP socket;
//! - [`session`]: [`AgentSession`], a `taems` agent driven over a `CoordinationLink`;
//! - [`cli`]: the `companion run` options and [`start_link`];
//! - [`signing_key`]: the `--signing-key FILE` format;
//! - [`vehicle_state`]: the vehicles' states streamed beside the agents' messages, and
//!   each peer's newest one, fresh or stale.
//!
//! Stage barriers are the agents' own (`taems` Barrier messages); this layer only carries them.

pub mod chunk;
pub mod cli;
pub mod dialect;
pub mod driver;
pub mod link;
pub mod payload;
pub mod round_trip;
pub mod session;
pub mod signing_key;
pub mod vehicle_state;
pub mod wire;

pub use cli::{CoordinationArgs, StartError, start_link};
pub use driver::{CoordinationLink, DriverError, StatePublisher};
pub use link::{DEFAULT_COMPONENT_ID, LinkConfig, LinkError, LinkEvent, LinkStats, LossReason, PeerId, PeerLink, Transmit};
pub use payload::CodecError;
pub use session::{AgentSession, SessionError};
pub use signing_key::{SigningKeyError, load_signing_key};
pub use vehicle_state::{PeerState, PeerStates, STALE_AFTER, VehicleState, watch_peer};

#[cfg(test)]
mod link_tests;
