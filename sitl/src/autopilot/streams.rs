//! Telemetry rates: per message an interval, set by REQUEST_DATA_STREAM
//! groups (ArduPilot's SRx_ groups), SET_MESSAGE_INTERVAL, or the defaults.

use std::collections::BTreeMap;

pub mod id {
    pub const HEARTBEAT: u32 = 0;
    pub const SYS_STATUS: u32 = 1;
    pub const SYSTEM_TIME: u32 = 2;
    pub const GPS_RAW_INT: u32 = 24;
    pub const ATTITUDE: u32 = 30;
    pub const GPS_GLOBAL_ORIGIN: u32 = 49;
    pub const LOCAL_POSITION_NED: u32 = 32;
    pub const GLOBAL_POSITION_INT: u32 = 33;
    pub const VFR_HUD: u32 = 74;
    pub const POSITION_TARGET_LOCAL_NED: u32 = 85;
    pub const AUTOPILOT_VERSION: u32 = 148;
    pub const BATTERY_STATUS: u32 = 147;
    pub const HOME_POSITION: u32 = 242;
    pub const EXTENDED_SYS_STATE: u32 = 245;
}

/// Messages that can be streamed (HEARTBEAT is always 1 Hz).
pub const STREAMABLE: &[u32] = &[
    id::SYS_STATUS,
    id::SYSTEM_TIME,
    id::GPS_RAW_INT,
    id::ATTITUDE,
    id::LOCAL_POSITION_NED,
    id::GLOBAL_POSITION_INT,
    id::VFR_HUD,
    id::POSITION_TARGET_LOCAL_NED,
    id::BATTERY_STATUS,
    id::HOME_POSITION,
    id::EXTENDED_SYS_STATE,
];

/// Messages MAV_CMD_REQUEST_MESSAGE sends once: the streamable ones and a few
/// sent only on events (GPS_GLOBAL_ORIGIN once the EKF origin is set).
pub fn is_requestable(msg: u32) -> bool {
    matches!(msg, id::HEARTBEAT | id::AUTOPILOT_VERSION | id::GPS_GLOBAL_ORIGIN) || Streams::is_streamable(msg)
}

/// MAV_DATA_STREAM groups (ArduPilot's assignment of messages to them).
pub fn group(stream_id: u8) -> &'static [u32] {
    match stream_id {
        0 => STREAMABLE,
        2 => &[id::SYS_STATUS, id::GPS_RAW_INT, id::POSITION_TARGET_LOCAL_NED, id::EXTENDED_SYS_STATE],
        6 => &[id::GLOBAL_POSITION_INT, id::LOCAL_POSITION_NED],
        10 => &[id::ATTITUDE],
        11 => &[id::VFR_HUD],
        12 => &[id::SYSTEM_TIME, id::BATTERY_STATUS, id::HOME_POSITION],
        _ => &[],
    }
}

/// The SR0_ parameter that mirrors a group's rate.
pub fn group_param(stream_id: u8) -> Option<&'static str> {
    match stream_id {
        1 => Some("SR0_RAW_SENS"),
        2 => Some("SR0_EXT_STAT"),
        3 => Some("SR0_RC_CHAN"),
        6 => Some("SR0_POSITION"),
        10 => Some("SR0_EXTRA1"),
        11 => Some("SR0_EXTRA2"),
        12 => Some("SR0_EXTRA3"),
        _ => None,
    }
}

/// The rate SET_MESSAGE_INTERVAL with interval 0 ("default") selects.
pub fn default_interval_us(msg: u32) -> i64 {
    match msg {
        id::ATTITUDE => 100_000,
        id::LOCAL_POSITION_NED | id::GLOBAL_POSITION_INT | id::VFR_HUD => 250_000,
        _ => 1_000_000,
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Stream {
    interval_us: u64,
    next_due_us: u64,
}

/// The schedule of one vehicle's streams.
#[derive(Debug, Clone, Default)]
pub struct Streams {
    streams: BTreeMap<u32, Stream>,
}

impl Streams {
    /// Every streamable message at `hz` (0 = none), as at boot.
    pub fn with_rate(hz: f64) -> Streams {
        let mut s = Streams::default();
        for &m in STREAMABLE {
            s.set_rate_hz(m, hz, 0);
        }
        s
    }

    pub fn is_streamable(msg: u32) -> bool {
        STREAMABLE.contains(&msg)
    }

    /// Sets one message's rate; 0 Hz stops it.
    pub fn set_rate_hz(&mut self, msg: u32, hz: f64, now_us: u64) {
        if hz > 0.0 && hz.is_finite() {
            self.set_interval_us(msg, (1e6 / hz.min(400.0)) as u64, now_us);
        } else {
            self.streams.remove(&msg);
        }
    }

    pub fn set_interval_us(&mut self, msg: u32, interval_us: u64, now_us: u64) {
        let interval_us = interval_us.max(2_500);
        self.streams.insert(msg, Stream { interval_us, next_due_us: now_us });
    }

    pub fn stop(&mut self, msg: u32) {
        self.streams.remove(&msg);
    }

    /// The interval as MESSAGE_INTERVAL reports it: -1 when not streamed.
    pub fn interval_us(&self, msg: u32) -> i64 {
        self.streams.get(&msg).map_or(-1, |s| s.interval_us as i64)
    }

    /// Messages due at `now_us`, each rescheduled one interval on (without
    /// drifting, and without bursts after a pause).
    pub fn due(&mut self, now_us: u64, out: &mut Vec<u32>) {
        for (&msg, s) in self.streams.iter_mut() {
            if now_us >= s.next_due_us {
                out.push(msg);
                s.next_due_us += s.interval_us;
                if s.next_due_us <= now_us {
                    s.next_due_us = now_us + s.interval_us;
                }
            }
        }
    }

    /// The earliest time a stream is due.
    pub fn next_due_us(&self) -> Option<u64> {
        self.streams.values().map(|s| s.next_due_us).min()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_four_hertz_stream_fires_four_times_a_second() {
        let mut s = Streams::default();
        s.set_rate_hz(id::ATTITUDE, 4.0, 0);
        let mut n = 0;
        let mut out = Vec::new();
        for t in (0..1_000_000).step_by(2_500) {
            out.clear();
            s.due(t, &mut out);
            n += out.len();
        }
        assert_eq!(n, 4);
        assert_eq!(s.interval_us(id::ATTITUDE), 250_000);
        s.set_rate_hz(id::ATTITUDE, 0.0, 0);
        assert_eq!(s.interval_us(id::ATTITUDE), -1);
    }
}
