//! MAVLink frames in and out: a sans-IO decoder fed with bytes from any
//! transport (datagrams or stream chunks) and a MAVLink 2 encoder.
//!
//! The decoder accepts MAVLink 1 and 2, skips garbage and frames with bad
//! CRCs (the crate's frame reader re-synchronises on the next start byte), and
//! never panics. COMMAND_LONG / COMMAND_INT whose command number the dialect
//! does not know still come out, as [`Inbound::UnknownCommand`], so they can be
//! answered UNSUPPORTED instead of being dropped.

use std::collections::VecDeque;
use std::io::{self, Read};

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};

/// Bytes waiting for the decoder; reading past the end says "would block",
/// which leaves a partial frame buffered inside the reader.
#[derive(Default)]
struct ByteQueue(VecDeque<u8>);

impl Read for ByteQueue {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.0.is_empty() {
            return Err(io::ErrorKind::WouldBlock.into());
        }
        let n = self.0.read(buf)?;
        Ok(n)
    }
}

/// A decoded input frame.
#[derive(Debug, Clone)]
pub enum Inbound {
    Message { header: MavHeader, msg: MavMessage, version: MavlinkVersion },
    /// A command the dialect has no number for: answer UNSUPPORTED.
    UnknownCommand { header: MavHeader, command: u16, target_system: u8, target_component: u8 },
}

/// Most bytes held before old input is dropped (a flood must not grow memory).
const MAX_BUFFERED_BYTES: usize = 1 << 16;

/// Incremental decoder for one stream or one datagram source.
pub struct FrameDecoder {
    reader: mavlink::MavlinkReader<ByteQueue>,
    /// Frames with a valid CRC that the dialect could not decode.
    pub undecodable: u64,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        FrameDecoder { reader: mavlink::MavlinkReader::new(ByteQueue::default()), undecodable: 0 }
    }
}

impl FrameDecoder {
    pub fn new() -> FrameDecoder {
        FrameDecoder::default()
    }

    /// A decoder sized for one datagram (a few frames), cheap to make per datagram.
    pub fn for_datagram(len: usize) -> FrameDecoder {
        FrameDecoder { reader: mavlink::MavlinkReader::with_capacity(len, ByteQueue::default()), undecodable: 0 }
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        let q = &mut self.reader.get_mut().0;
        q.extend(bytes);
        if q.len() > MAX_BUFFERED_BYTES {
            let excess = q.len() - MAX_BUFFERED_BYTES;
            q.drain(..excess);
        }
    }

    /// The next complete frame, if the bytes so far hold one.
    pub fn next_frame(&mut self) -> Option<Inbound> {
        loop {
            let raw = match self.reader.read_any_raw_message::<MavMessage>() {
                Ok(raw) => raw,
                Err(MessageReadError::Io(_)) => return None,
                Err(MessageReadError::Parse(_)) => continue,
            };
            if let Some(inbound) = self.decode(&raw) {
                return Some(inbound);
            }
            self.undecodable += 1;
        }
    }

    fn decode(&self, raw: &MAVLinkMessageRaw) -> Option<Inbound> {
        let header = MavHeader { system_id: raw.system_id(), component_id: raw.component_id(), sequence: raw.sequence() };
        let version = raw.version();
        let (id, payload) = (raw.message_id(), raw.payload());
        match MavMessage::parse(version, id, payload) {
            Ok(msg) => Some(Inbound::Message { header, msg, version }),
            Err(_) => unknown_command(header, id, payload),
        }
    }
}

/// COMMAND_LONG (76) and COMMAND_INT (75) both carry the command number at
/// payload bytes 28..30 and the target ids right after; MAVLink 2 may have
/// trimmed trailing zeros, which read as zero.
fn unknown_command(header: MavHeader, id: u32, payload: &[u8]) -> Option<Inbound> {
    if id != 75 && id != 76 {
        return None;
    }
    let byte = |i: usize| payload.get(i).copied().unwrap_or(0);
    Some(Inbound::UnknownCommand {
        header,
        command: u16::from_le_bytes([byte(28), byte(29)]),
        target_system: byte(30),
        target_component: byte(31),
    })
}

/// Serialises a message as a MAVLink 2 frame.
pub fn encode(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(header, msg);
    raw.raw_bytes().to_vec()
}

/// A COMMAND_ACK for a command number the dialect cannot name, built by hand
/// (the typed message only holds known commands).
pub fn encode_unknown_command_ack(header: MavHeader, command: u16, result: u8, target_system: u8, target_component: u8) -> Vec<u8> {
    use mavlink::dialects::ardupilotmega::{COMMAND_ACK_DATA, MavCmd, MavResult};
    // Serialise a known command, then patch the command field and the CRC.
    let placeholder = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        result: MavResult::MAV_RESULT_ACCEPTED,
        progress: 0,
        result_param2: 0,
        target_system,
        target_component,
    });
    let mut payload = [0u8; 10];
    payload[0..2].copy_from_slice(&command.to_le_bytes());
    payload[2] = result;
    payload[8] = target_system;
    payload[9] = target_component;
    // MAVLink 2 trims trailing zero bytes of the payload (keeping at least one).
    let len = payload.iter().rposition(|&b| b != 0).map_or(1, |p| p + 1);
    let mut frame = Vec::with_capacity(12 + len);
    frame.extend_from_slice(&[mavlink::MAV_STX_V2, len as u8, 0, 0, header.sequence, header.system_id as u8, header.component_id]);
    frame.extend_from_slice(&77u32.to_le_bytes()[..3]);
    frame.extend_from_slice(&payload[..len]);
    let crc = mavlink::calculate_crc(&frame[1..], MavMessage::extra_crc(placeholder.message_id()));
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::*;

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn header() -> MavHeader {
        MavHeader { system_id: 255, component_id: 190, sequence: 7 }
    }

    #[test]
    fn decodes_at_every_chunk_size_with_garbage_between() {
        let frame = encode(header(), &heartbeat());
        let mut stream = vec![0xFD, 0x01, 0x02];
        stream.extend(&frame);
        stream.extend([0x55; 17]);
        stream.extend(&frame);
        for chunk in 1..stream.len() {
            let mut d = FrameDecoder::new();
            let mut got = 0;
            for part in stream.chunks(chunk) {
                d.push(part);
                while let Some(i) = d.next_frame() {
                    assert!(matches!(i, Inbound::Message { msg: MavMessage::HEARTBEAT(_), .. }));
                    got += 1;
                }
            }
            assert_eq!(got, 2, "chunk size {chunk}");
        }
    }

    #[test]
    fn a_bad_crc_is_skipped_and_the_next_frame_still_decodes() {
        let mut bad = encode(header(), &heartbeat());
        let n = bad.len();
        bad[n - 1] ^= 0xFF;
        let mut d = FrameDecoder::new();
        d.push(&bad);
        d.push(&encode(header(), &heartbeat()));
        assert!(d.next_frame().is_some());
        assert!(d.next_frame().is_none());
    }

    #[test]
    fn mavlink1_frames_are_accepted() {
        let mut buf = Vec::new();
        mavlink::write_v1_msg(&mut buf, header(), &heartbeat()).unwrap();
        let mut d = FrameDecoder::new();
        d.push(&buf);
        assert!(matches!(d.next_frame(), Some(Inbound::Message { version: MavlinkVersion::V1, .. })));
    }

    #[test]
    fn an_unknown_command_number_comes_out_and_its_ack_decodes() {
        let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_DO_GRIPPER,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        });
        let mut frame = encode(header(), &cmd);
        // Patch command 211 to 54321 and fix the CRC.
        let len = frame[1] as usize;
        frame[10 + 28..10 + 30].copy_from_slice(&54321u16.to_le_bytes());
        let crc = mavlink::calculate_crc(&frame[1..10 + len], MavMessage::extra_crc(76));
        frame[10 + len..10 + len + 2].copy_from_slice(&crc.to_le_bytes());
        let mut d = FrameDecoder::new();
        d.push(&frame);
        match d.next_frame() {
            Some(Inbound::UnknownCommand { command, target_system, .. }) => {
                assert_eq!((command, target_system), (54321, 1));
            }
            other => panic!("{other:?}"),
        }
        let ack = encode_unknown_command_ack(MavHeader { system_id: 1, component_id: 1, sequence: 0 }, 54321, 3, 255, 190);
        let mut d = FrameDecoder::new();
        d.push(&ack);
        // Our own dialect cannot name it either; the raw fields must survive.
        match d.next_frame() {
            Some(Inbound::Message { msg: MavMessage::COMMAND_ACK(_), .. }) => panic!("54321 is not a known command"),
            None => assert_eq!(d.undecodable, 1),
            Some(other) => panic!("{other:?}"),
        }
        assert_eq!(u16::from_le_bytes([ack[10], ack[11]]), 54321);
        assert_eq!(ack[12], 3);
    }
}
