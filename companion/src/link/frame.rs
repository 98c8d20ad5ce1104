//! MAVLink framing without I/O: bytes in, whole raw frames out.
//!
//! The decoder accepts MAVLink 1 and 2 from any byte stream or datagrams,
//! verifies the CRC of every message the dialect knows, re-synchronises after
//! garbage, and counts what it skipped. Frames of message ids the dialect does
//! not know cannot be CRC-checked; they come out marked unverified so a router
//! can still pass them on unmodified.

use std::sync::Arc;

use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const V1_HEADER_LEN: usize = 6;
const V2_HEADER_LEN: usize = 10;
const CRC_LEN: usize = 2;
const SIGNATURE_LEN: usize = 13;
const IFLAG_SIGNED: u8 = 0x01;
/// The largest frame: v2 header, 255 payload bytes, CRC and signature.
pub const MAX_FRAME_LEN: usize = V2_HEADER_LEN + 255 + CRC_LEN + SIGNATURE_LEN;

/// The CRC_EXTRA of a message id if the dialect `M` knows it.
pub fn known_crc_extra<M: Message>(msg_id: u32) -> Option<u8> {
    let extra = M::extra_crc(msg_id);
    // Generated dialects answer 0 for ids they do not know; a real 0 is rare, so check.
    if extra == 0 && M::default_message_from_id(msg_id).is_none() { None } else { Some(extra) }
}

/// One whole MAVLink frame exactly as it was on the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    bytes: Arc<[u8]>,
    version: MavlinkVersion,
    /// Whether the CRC was checked against the dialect (false for unknown ids).
    crc_verified: bool,
}

impl RawFrame {
    /// The frame's bytes, header to signature.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
    pub fn version(&self) -> MavlinkVersion {
        self.version
    }
    /// True when the CRC was verified with the decoding dialect's CRC_EXTRA.
    pub fn crc_verified(&self) -> bool {
        self.crc_verified
    }
    fn header_len(&self) -> usize {
        match self.version {
            MavlinkVersion::V1 => V1_HEADER_LEN,
            MavlinkVersion::V2 => V2_HEADER_LEN,
        }
    }
    pub fn payload(&self) -> &[u8] {
        let len = self.bytes[1] as usize;
        &self.bytes[self.header_len()..self.header_len() + len]
    }
    pub fn sequence(&self) -> u8 {
        match self.version {
            MavlinkVersion::V1 => self.bytes[2],
            MavlinkVersion::V2 => self.bytes[4],
        }
    }
    pub fn system_id(&self) -> u8 {
        match self.version {
            MavlinkVersion::V1 => self.bytes[3],
            MavlinkVersion::V2 => self.bytes[5],
        }
    }
    pub fn component_id(&self) -> u8 {
        match self.version {
            MavlinkVersion::V1 => self.bytes[4],
            MavlinkVersion::V2 => self.bytes[6],
        }
    }
    pub fn message_id(&self) -> u32 {
        match self.version {
            MavlinkVersion::V1 => self.bytes[5] as u32,
            MavlinkVersion::V2 => u32::from_le_bytes([self.bytes[7], self.bytes[8], self.bytes[9], 0]),
        }
    }
    pub fn header(&self) -> MavHeader {
        MavHeader { system_id: self.system_id() as u32, component_id: self.component_id(), sequence: self.sequence() }
    }

    /// Serialises `msg` as a MAVLink 2 frame (unsigned).
    pub fn encode_v2<M: Message>(header: MavHeader, msg: &M) -> RawFrame {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message(header, msg);
        RawFrame { bytes: Arc::from(raw.raw_bytes()), version: MavlinkVersion::V2, crc_verified: true }
    }

    /// Builds a frame from bytes that must hold exactly one frame with a valid
    /// CRC for the dialect `M` (used by tests and the tlog reader).
    pub fn from_bytes<M: Message>(bytes: &[u8]) -> Option<RawFrame> {
        let mut d = FrameDecoder::new();
        d.push(bytes);
        match d.next_frame::<M>() {
            Some(f) if f.bytes.len() == bytes.len() => Some(f),
            _ => None,
        }
    }

    /// Decodes the message with dialect `M`, checking the CRC if the decoder
    /// could not (the frame may have come through a router using another dialect).
    pub fn decode<M: Message>(&self) -> Result<M, DecodeError> {
        let id = self.message_id();
        let extra = known_crc_extra::<M>(id).ok_or(DecodeError::UnknownMessage(id))?;
        if !self.crc_verified && !crc_matches(&self.bytes, self.header_len(), self.payload().len(), extra) {
            return Err(DecodeError::BadCrc(id));
        }
        M::parse(self.version, id, self.payload()).map_err(|e| DecodeError::Invalid { id, reason: e.to_string() })
    }
}

/// Why a frame's payload did not decode into a message.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum DecodeError {
    #[error("message id {0} is not in the dialect")]
    UnknownMessage(u32),
    #[error("bad CRC on message id {0}")]
    BadCrc(u32),
    #[error("message id {id} does not parse: {reason}")]
    Invalid { id: u32, reason: String },
}

/// What the decoder skipped, for the link's counters.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct DecodeStats {
    /// Frames that parsed and passed their CRC (or had an unknown id).
    pub frames: u64,
    /// Frames with a known id whose CRC was wrong.
    pub bad_crc: u64,
    /// Bytes thrown away while looking for a start byte or after a bad frame.
    pub garbage_bytes: u64,
    /// Frames with an id the dialect does not know (passed on unverified).
    pub unknown_id: u64,
}

fn crc_matches(bytes: &[u8], header_len: usize, payload_len: usize, extra: u8) -> bool {
    let end = header_len + payload_len;
    let crc = mavlink::calculate_crc(&bytes[1..end], extra);
    let got = u16::from_le_bytes([bytes[end], bytes[end + 1]]);
    crc == got
}

/// A sans-IO MAVLink frame decoder: `push` bytes, then call `next_frame` until `None`.
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    start: usize,
    stats: DecodeStats,
}

impl FrameDecoder {
    pub fn new() -> Self {
        FrameDecoder { buf: Vec::with_capacity(2 * MAX_FRAME_LEN), start: 0, stats: DecodeStats::default() }
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        } else if self.start > MAX_FRAME_LEN {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Counts so far.
    pub fn stats(&self) -> DecodeStats {
        self.stats
    }

    /// Bytes kept waiting for the rest of a frame.
    pub fn pending_len(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Drops a partial frame (e.g. at the end of a datagram that will not continue).
    pub fn discard_pending(&mut self) {
        self.stats.garbage_bytes += self.pending_len() as u64;
        self.start = self.buf.len();
    }

    /// At the end of a datagram nothing more will come: a start byte still waiting
    /// for its frame was garbage, so look for whole frames behind it.
    pub fn finish_datagram<M: Message>(&mut self) -> Vec<RawFrame> {
        let mut out = Vec::new();
        while self.pending_len() > 0 {
            self.skip(1);
            while let Some(f) = self.next_frame::<M>() {
                out.push(f);
            }
        }
        out
    }

    fn skip(&mut self, n: usize) {
        self.start += n;
        self.stats.garbage_bytes += n as u64;
    }

    /// The next whole frame, checked with dialect `M`; `None` when more bytes are needed.
    pub fn next_frame<M: Message>(&mut self) -> Option<RawFrame> {
        loop {
            let avail = &self.buf[self.start..];
            let Some(stx_at) = avail.iter().position(|b| *b == STX_V1 || *b == STX_V2) else {
                let n = avail.len();
                self.skip(n);
                return None;
            };
            if stx_at > 0 {
                self.skip(stx_at);
                continue;
            }
            let (version, header_len) =
                if avail[0] == STX_V2 { (MavlinkVersion::V2, V2_HEADER_LEN) } else { (MavlinkVersion::V1, V1_HEADER_LEN) };
            if avail.len() < header_len {
                return None;
            }
            let payload_len = avail[1] as usize;
            let mut total = header_len + payload_len + CRC_LEN;
            let msg_id = match version {
                MavlinkVersion::V1 => avail[5] as u32,
                MavlinkVersion::V2 => {
                    let iflags = avail[2];
                    if iflags & !IFLAG_SIGNED != 0 {
                        // Unknown incompatibility flags: not a frame we may handle.
                        self.skip(1);
                        continue;
                    }
                    if iflags & IFLAG_SIGNED != 0 {
                        total += SIGNATURE_LEN;
                    }
                    u32::from_le_bytes([avail[7], avail[8], avail[9], 0])
                }
            };
            if avail.len() < total {
                return None;
            }
            let crc_verified = match known_crc_extra::<M>(msg_id) {
                Some(extra) => {
                    if !crc_matches(avail, header_len, payload_len, extra) {
                        self.stats.bad_crc += 1;
                        self.skip(1);
                        continue;
                    }
                    true
                }
                None => {
                    // No CRC to check: accept only if the next byte could start a frame (or
                    // nothing follows), so a bogus header inside garbage cannot swallow a real frame.
                    if avail.len() > total && avail[total] != STX_V1 && avail[total] != STX_V2 {
                        self.skip(1);
                        continue;
                    }
                    self.stats.unknown_id += 1;
                    false
                }
            };
            let frame = RawFrame { bytes: Arc::from(&avail[..total]), version, crc_verified };
            self.start += total;
            self.stats.frames += 1;
            return Some(frame);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega as apm;

    fn heartbeat() -> apm::MavMessage {
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: apm::MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    fn header() -> MavHeader {
        MavHeader { system_id: 1, component_id: 1, sequence: 7 }
    }

    fn v1_bytes(msg: &apm::MavMessage) -> Vec<u8> {
        let mut out = Vec::new();
        mavlink::write_versioned_msg(&mut out, MavlinkVersion::V1, header(), msg).unwrap();
        out
    }

    #[test]
    fn decodes_v1_and_v2_at_every_chunk_size() {
        let msg = heartbeat();
        let mut stream = RawFrame::encode_v2(header(), &msg).bytes().to_vec();
        stream.extend(v1_bytes(&msg));
        for chunk in 1..=stream.len() {
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            for part in stream.chunks(chunk) {
                d.push(part);
                while let Some(f) = d.next_frame::<apm::MavMessage>() {
                    got.push(f);
                }
            }
            assert_eq!(got.len(), 2, "chunk size {chunk}");
            assert_eq!(got[0].version(), MavlinkVersion::V2);
            assert_eq!(got[1].version(), MavlinkVersion::V1);
            for f in &got {
                assert_eq!(f.decode::<apm::MavMessage>().unwrap(), msg);
                assert_eq!((f.system_id(), f.component_id(), f.sequence(), f.message_id()), (1, 1, 7, 0));
            }
            assert_eq!(d.stats().garbage_bytes, 0);
        }
    }

    #[test]
    fn skips_garbage_and_bad_crc_then_resynchronises() {
        let msg = heartbeat();
        let good = RawFrame::encode_v2(header(), &msg).bytes().to_vec();
        let mut corrupt = good.clone();
        let last = corrupt.len() - 1;
        corrupt[last] ^= 0xFF;
        let mut stream = vec![0x00, 0x13, 0x37];
        stream.extend(&corrupt);
        stream.extend(&good[..5]); // truncated frame...
        stream.extend(&good); // ...followed by a whole one
        let mut d = FrameDecoder::new();
        d.push(&stream);
        let mut got = Vec::new();
        while let Some(f) = d.next_frame::<apm::MavMessage>() {
            got.push(f);
        }
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].bytes(), &good[..]);
        let s = d.stats();
        assert!(s.bad_crc >= 1, "{s:?}");
        assert!(s.garbage_bytes >= 3, "{s:?}");
    }

    #[test]
    fn unknown_ids_pass_unverified_and_decode_refuses_them() {
        // A v2 frame with message id 0xABCDE, which no dialect uses.
        let mut bytes = vec![STX_V2, 2, 0, 0, 1, 9, 9, 0xDE, 0xBC, 0x0A, 0x11, 0x22];
        let crc = mavlink::calculate_crc(&bytes[1..], 0);
        bytes.extend(crc.to_le_bytes());
        let mut d = FrameDecoder::new();
        d.push(&bytes);
        let f = d.next_frame::<apm::MavMessage>().unwrap();
        assert!(!f.crc_verified());
        assert_eq!(f.message_id(), 0xABCDE);
        assert_eq!(f.decode::<apm::MavMessage>(), Err(DecodeError::UnknownMessage(0xABCDE)));
        assert_eq!(d.stats().unknown_id, 1);
    }

    #[test]
    fn random_bytes_never_panic() {
        let mut state = 0x1234_5678_u64;
        let mut d = FrameDecoder::new();
        for _ in 0..2000 {
            let mut chunk = [0u8; 97];
            for b in &mut chunk {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *b = (state >> 56) as u8;
            }
            d.push(&chunk);
            while let Some(f) = d.next_frame::<apm::MavMessage>() {
                let _ = f.decode::<apm::MavMessage>();
            }
        }
        assert!(d.stats().garbage_bytes > 0);
    }
}
