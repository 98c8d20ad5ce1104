//! Any bytes, in any chunking, through the frame decoder and the message parser:
//! never a panic, and every frame that comes out re-decodes from its own bytes.
#![no_main]

use companion::link::{FrameDecoder, RawFrame};
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::ardupilotmega::MavMessage;

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, rest)) = data.split_first() else { return };
    let chunk = (chunk as usize).max(1);
    let mut decoder = FrameDecoder::new();
    for part in rest.chunks(chunk) {
        decoder.push(part);
        while let Some(frame) = decoder.next_frame::<MavMessage>() {
            let _ = frame.decode::<MavMessage>();
            if frame.crc_verified() {
                assert!(RawFrame::from_bytes::<MavMessage>(frame.bytes()).is_some());
            }
        }
    }
});
