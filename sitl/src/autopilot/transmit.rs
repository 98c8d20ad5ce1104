//! What an autopilot sends and to whom: the [`Transmit`]s its state machine
//! queues and the serving layer encodes.

use mavlink::dialects::ardupilotmega::MavMessage;

use crate::serve::PeerId;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destination {
    /// Every live peer (streams, events, parameter changes).
    All,
    /// The peer that asked (acks, replies).
    Peer(PeerId),
}

#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    Message(MavMessage),
    /// COMMAND_ACK for a command number the dialect cannot name.
    UnknownCommandAck { command: u16, result: u8, target_system: u8, target_component: u8 },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Transmit {
    pub to: Destination,
    pub payload: Outgoing,
}
