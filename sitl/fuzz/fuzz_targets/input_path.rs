//! The SITL's whole input path: bytes → frame decoder → autopilot → physics
//! → encoder. The first byte picks the vehicle and how the rest is chunked
//! (datagrams vs a TCP stream). Nothing may panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sitl::autopilot::{Outgoing, PeerId};
use sitl::serve::{FrameDecoder, encode, encode_unknown_command_ack};
use sitl::{SimOptions, Simulation};

fuzz_target!(|data: &[u8]| {
    let Some((&control, rest)) = data.split_first() else { return };
    let mut sim = Simulation::new(world::Scenario::builtin(), SimOptions { copter_stream_hz: 50.0, ..SimOptions::default() });
    let vehicle = (control & 1) as usize;
    let chunk = 1 + (control >> 1) as usize;
    let mut decoder = FrameDecoder::new();
    for part in rest.chunks(chunk) {
        decoder.push(part);
        while let Some(inbound) = decoder.next_frame() {
            sim.handle_inbound(vehicle, PeerId(1), inbound);
        }
        sim.step();
        while let Some((v, t)) = sim.poll_transmit() {
            let header = mavlink::MavHeader { system_id: v as u32 + 1, component_id: 1, sequence: 0 };
            let _ = match t.payload {
                Outgoing::Message(m) => encode(header, &m),
                Outgoing::UnknownCommandAck { command, result, target_system, target_component } => {
                    encode_unknown_command_ack(header, command, result, target_system, target_component)
                }
            };
        }
    }
});
