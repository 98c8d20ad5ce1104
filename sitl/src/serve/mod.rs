//! Serving MAVLink: the frame codec and the peer table. The sockets
//! themselves (UDP and TCP servers, `--out` targets) live in the binary.

pub mod codec;
pub mod peers;

pub use codec::{FrameDecoder, Inbound, encode, encode_unknown_command_ack};
pub use peers::{PeerAddr, PeerId, PeerTable};
