//! The input path under arbitrary bytes (the stable twin of the fuzz target
//! in sitl/fuzz): decoder → autopilot → physics → encoder never panics, and
//! valid frames hidden in garbage still get through.

// GCS-style requests (REQUEST_DATA_STREAM, REQUEST_AUTOPILOT_CAPABILITIES) are
// deprecated but what tools still send, so the tests send them too.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use proptest::prelude::*;
use sitl::autopilot::{Outgoing, PeerId};
use sitl::serve::{FrameDecoder, encode, encode_unknown_command_ack};
use sitl::{SimOptions, Simulation};

fn feed(sim: &mut Simulation, bytes: &[u8], chunk: usize) -> usize {
    let mut decoder = FrameDecoder::new();
    let mut acks = 0;
    for part in bytes.chunks(chunk.max(1)) {
        decoder.push(part);
        while let Some(inbound) = decoder.next_frame() {
            sim.handle_inbound(0, PeerId(1), inbound);
        }
        sim.step();
        while let Some((v, t)) = sim.poll_transmit() {
            let header = MavHeader { system_id: v as u32 + 1, component_id: 1, sequence: 0 };
            let bytes = match t.payload {
                Outgoing::Message(MavMessage::COMMAND_ACK(ref a)) => {
                    acks += 1;
                    encode(header, &MavMessage::COMMAND_ACK(a.clone()))
                }
                Outgoing::Message(m) => encode(header, &m),
                Outgoing::UnknownCommandAck { command, result, target_system, target_component } => {
                    acks += 1;
                    encode_unknown_command_ack(header, command, result, target_system, target_component)
                }
            };
            assert!(bytes.len() >= 12);
        }
    }
    acks
}

fn command(cmd: MavCmd) -> Vec<u8> {
    let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { command: cmd, target_system: 1, target_component: 1, ..Default::default() });
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(MavHeader { system_id: 255, component_id: 190, sequence: 0 }, &msg);
    raw.raw_bytes().to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000), chunk in 1usize..600) {
        let mut sim = Simulation::new(world::Scenario::builtin(), SimOptions { copter_stream_hz: 20.0, ..SimOptions::default() });
        feed(&mut sim, &bytes, chunk);
    }

    #[test]
    fn a_command_between_garbage_is_still_answered(pre in proptest::collection::vec(any::<u8>(), 0..400), chunk in 1usize..300) {
        let mut sim = Simulation::new(world::Scenario::builtin(), SimOptions::default());
        let mut bytes: Vec<u8> = pre.into_iter().filter(|&b| b != 0xFD && b != 0xFE).collect();
        bytes.extend(command(MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES));
        bytes.extend([0xFD, 0x09, 0x00]);
        prop_assert_eq!(feed(&mut sim, &bytes, chunk), 1);
    }
}
