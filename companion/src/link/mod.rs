//! MAVLink links: addresses, framing, transports, routing, tlog recording and the hub
//! that ties them together.
//!
//! Everything here is generic over the dialect (`M: mavlink::Message`) where that
//! costs nothing, so the vehicle side (ardupilotmega) and the peer links (the
//! coordination dialect) share one implementation.

mod address;
mod frame;
mod hub;
mod router;
mod tlog;
mod transport;

pub use address::{ACCEPTED_FORMS, AddressError, DEFAULT_BAUD, LinkAddress};
pub use frame::{DecodeError, DecodeStats, FrameDecoder, MAX_FRAME_LEN, RawFrame, known_crc_extra};
pub use hub::{Destination, Hub, HubBuilder, HubClosed, HubError, Inbound, LinkStatus};
pub use router::{LinkId, Router, Target};
pub use tlog::{Direction, TlogError, TlogRecord, TlogWriter, read_tlog};
pub use transport::{LinkStats, LinkStatsSnapshot};
