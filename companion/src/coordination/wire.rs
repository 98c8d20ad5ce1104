//! Frames on the wire: parsing datagrams into dialect messages (checking signatures) and
//! serialising messages (signing them when a key is set).

use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkReader, MavlinkVersion, Message, SigningConfig, SigningData};

use super::dialect::MavMessage;

/// The signing link id we stamp on outgoing frames.
const SIGNING_LINK_ID: u8 = 0;
/// Most frames taken from one datagram (a UDP datagram holds at most a few hundred).
const MAX_FRAMES_PER_DATAGRAM: usize = 512;

/// Signing of the coordination link: outgoing frames signed, incoming ones required to be
/// signed with the same key.
pub struct Signing {
    data: SigningData,
}

impl std::fmt::Debug for Signing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Signing { .. }")
    }
}

impl Signing {
    /// Signing with this 32-byte secret key; unsigned incoming frames are refused.
    pub fn new(secret_key: [u8; 32]) -> Self {
        Self { data: SigningData::from_config(SigningConfig::new(secret_key, SIGNING_LINK_ID, true, false)) }
    }
}

/// A frame that passed CRC and signature checks.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// Sender ids and sequence.
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
    /// Whether it carried a valid signature.
    pub signed: bool,
}

/// What happened to one frame of a datagram.
#[derive(Debug, Clone)]
pub enum FrameOutcome {
    /// Accepted.
    Accepted(Decoded),
    /// Refused because signing is on and the frame is unsigned (MAVLink 1 frames included).
    Unsigned {
        /// Sender's system id.
        system_id: u32,
        /// Message id.
        message_id: u32,
    },
    /// Refused because its signature is wrong or replayed.
    BadSignature {
        /// Sender's system id.
        system_id: u32,
        /// Message id.
        message_id: u32,
    },
    /// The CRC matched but the payload would not decode (e.g. an enum value out of range).
    Undecodable {
        /// Message id.
        message_id: u32,
    },
}

/// Splits a datagram into frames and checks each. Garbage between frames and frames of
/// unknown message ids are skipped by the reader.
pub fn decode_datagram(bytes: &[u8], signing: Option<&Signing>) -> Vec<FrameOutcome> {
    let mut reader = MavlinkReader::new(bytes);
    let mut out = Vec::new();
    for _ in 0..MAX_FRAMES_PER_DATAGRAM {
        let Ok(raw) = reader.read_any_raw_message::<MavMessage>() else { break };
        out.push(check_frame(raw, signing));
    }
    out
}

fn check_frame(raw: MAVLinkMessageRaw, signing: Option<&Signing>) -> FrameOutcome {
    let (version, system_id, message_id) = (raw.version(), raw.system_id(), raw.message_id());
    let signed = match (&raw, signing) {
        (_, None) => matches!(&raw, MAVLinkMessageRaw::V2(v2) if v2.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED != 0),
        (MAVLinkMessageRaw::V1(_), Some(_)) => return FrameOutcome::Unsigned { system_id, message_id },
        (MAVLinkMessageRaw::V2(v2), Some(s)) => {
            if v2.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED == 0 {
                return FrameOutcome::Unsigned { system_id, message_id };
            }
            if !s.data.verify_signature(v2) {
                return FrameOutcome::BadSignature { system_id, message_id };
            }
            true
        }
    };
    let header = MavHeader { system_id, component_id: raw.component_id(), sequence: raw.sequence() };
    match MavMessage::parse(version, message_id, raw.payload()) {
        Ok(message) => FrameOutcome::Accepted(Decoded { header, message, signed }),
        Err(_) => FrameOutcome::Undecodable { message_id },
    }
}

/// Serialises `message` as one MAVLink 2 frame, signed when `signing` is set.
pub fn encode_frame(header: MavHeader, message: &MavMessage, signing: Option<&Signing>) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    match signing {
        Some(s) => {
            raw.serialize_message_for_signing(header, message);
            s.data.sign_message(&mut raw);
        }
        None => raw.serialize_message(header, message),
    }
    raw.raw_bytes().to_vec()
}

/// The MAVLink version frames are sent with.
pub const WIRE_VERSION: MavlinkVersion = MavlinkVersion::V2;
