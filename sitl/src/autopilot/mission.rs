//! The mission protocol as ArduPilot answers it, without IO: uploads (MISSION_COUNT, then
//! the vehicle asks for every item with MISSION_REQUEST, re-asking after a second of
//! silence), downloads (MISSION_REQUEST_LIST, MISSION_REQUEST_INT / MISSION_REQUEST),
//! MISSION_CLEAR_ALL and the current item. Seq 0 is home, as in ArduPilot: a download
//! reports the vehicle's home there whatever was uploaded. Fences and rally points are
//! not stored: their lists are empty and a non-empty upload is answered UNSUPPORTED.
//!
//! Each `handle_*` takes the time and returns what to send ([`Out`]); [`Missions::poll`]
//! drives the retries and the upload timeout.

// MISSION_ITEM and MISSION_REQUEST are deprecated, but ArduPilot and GCS tools still use them.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::*;
use world::frame::Geodetic;

use crate::serve::PeerId;

/// Re-ask for the awaited item after this long without it (ArduPilot: 1 s).
pub const REQUEST_RETRY_US: u64 = 1_000_000;
/// An upload without any item for this long is cancelled (ArduPilot: 8 s).
pub const UPLOAD_TIMEOUT_US: u64 = 8_000_000;
/// The most items a mission may hold (home included).
pub const MAX_ITEMS: u16 = 724;

/// Who sent a protocol message: the peer it came through and its MAVLink ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Client {
    pub peer: PeerId,
    pub system: u8,
    pub component: u8,
}

/// What the engine asks the autopilot to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    /// Send this to that peer.
    Send(PeerId, MavMessage),
    /// A new mission was stored (the upload completed).
    Received,
    /// The mission was cleared.
    Cleared,
}

#[derive(Debug, Clone, PartialEq)]
struct Upload {
    from: Client,
    count: u16,
    items: Vec<MISSION_ITEM_INT_DATA>,
    requested_us: u64,
    received_us: u64,
    /// Ask with MISSION_REQUEST_INT (a client refused MISSION_REQUEST).
    int: bool,
}

/// One vehicle's mission and the transfer in progress.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Missions {
    items: Vec<MISSION_ITEM_INT_DATA>,
    current: u16,
    upload: Option<Upload>,
}

/// Whether a frame number carries latitude and longitude in x and y.
pub fn is_global_frame(frame: MavFrame) -> bool {
    matches!(frame as u8, 0 | 3 | 5 | 6 | 10 | 11)
}

/// One of MISSION_ITEM / MISSION_ITEM_INT made from the other: every field the same
/// but x and y, given.
macro_rules! item_with_xy {
    ($ty:ident, $m:expr, $x:expr, $y:expr) => {
        $ty {
            param1: $m.param1,
            param2: $m.param2,
            param3: $m.param3,
            param4: $m.param4,
            x: $x,
            y: $y,
            z: $m.z,
            seq: $m.seq,
            command: $m.command,
            target_system: $m.target_system,
            target_component: $m.target_component,
            frame: $m.frame,
            current: $m.current,
            autocontinue: $m.autocontinue,
            mission_type: $m.mission_type,
        }
    };
}

/// A MISSION_ITEM (float degrees) as the MISSION_ITEM_INT it stands for.
pub fn item_from_float(m: &MISSION_ITEM_DATA) -> MISSION_ITEM_INT_DATA {
    let (x, y) = if is_global_frame(m.frame) {
        ((m.x as f64 * 1e7).round() as i32, (m.y as f64 * 1e7).round() as i32)
    } else {
        (m.x as i32, m.y as i32)
    };
    item_with_xy!(MISSION_ITEM_INT_DATA, m, x, y)
}

fn item_to_float(m: &MISSION_ITEM_INT_DATA) -> MISSION_ITEM_DATA {
    let (x, y) = if is_global_frame(m.frame) { ((m.x as f64 * 1e-7) as f32, (m.y as f64 * 1e-7) as f32) } else { (m.x as f32, m.y as f32) };
    item_with_xy!(MISSION_ITEM_DATA, m, x, y)
}

fn ack(to: Client, result: MavMissionResult, mission_type: MavMissionType) -> Out {
    Out::Send(
        to.peer,
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: to.system,
            target_component: to.component,
            mavtype: result,
            mission_type,
            opaque_id: 0,
        }),
    )
}

fn waypoints(mission_type: MavMissionType) -> bool {
    mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION
}

impl Missions {
    /// Items stored, home included (0 = no mission).
    pub fn count(&self) -> u16 {
        self.items.len() as u16
    }

    pub fn item(&self, seq: u16) -> Option<&MISSION_ITEM_INT_DATA> {
        self.items.get(seq as usize)
    }

    /// The current item (the one AUTO flies or will fly).
    pub fn current(&self) -> u16 {
        self.current
    }

    /// Makes `seq` current; false (nothing changes) if there is no such item.
    pub fn set_current(&mut self, seq: u16) -> bool {
        if seq >= self.count() {
            return false;
        }
        self.current = seq;
        true
    }

    pub fn uploading(&self) -> bool {
        self.upload.is_some()
    }

    /// MISSION_COUNT: an upload of `count` items starts (or restarts, from the same client).
    pub fn handle_count(&mut self, now_us: u64, from: Client, count: u16, mission_type: MavMissionType) -> Vec<Out> {
        use MavMissionResult::*;
        if !waypoints(mission_type) {
            let result = if count == 0 { MAV_MISSION_ACCEPTED } else { MAV_MISSION_UNSUPPORTED };
            return vec![ack(from, result, mission_type)];
        }
        if self.upload.as_ref().is_some_and(|u| u.from.system != from.system || u.from.component != from.component) {
            return vec![ack(from, MAV_MISSION_DENIED, mission_type)];
        }
        if count > MAX_ITEMS {
            return vec![ack(from, MAV_MISSION_NO_SPACE, mission_type)];
        }
        if count == 0 {
            self.upload = None;
            self.items.clear();
            self.current = 0;
            return vec![ack(from, MAV_MISSION_ACCEPTED, mission_type), Out::Received];
        }
        let upload = Upload { from, count, items: Vec::with_capacity(count as usize), requested_us: now_us, received_us: now_us, int: false };
        self.upload = Some(upload);
        self.request_next(now_us).into_iter().collect()
    }

    /// The request for the next awaited item, if an upload is open.
    fn request_next(&mut self, now_us: u64) -> Option<Out> {
        let u = self.upload.as_mut()?;
        u.requested_us = now_us;
        let seq = u.items.len() as u16;
        let (system, component) = (u.from.system, u.from.component);
        let mission_type = MavMissionType::MAV_MISSION_TYPE_MISSION;
        let msg = if u.int {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA { seq, target_system: system, target_component: component, mission_type })
        } else {
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA { seq, target_system: system, target_component: component, mission_type })
        };
        Some(Out::Send(u.from.peer, msg))
    }

    /// MISSION_ITEM_INT (or a MISSION_ITEM through [`item_from_float`]) during an upload.
    pub fn handle_item(&mut self, now_us: u64, from: Client, item: MISSION_ITEM_INT_DATA) -> Vec<Out> {
        use MavMissionResult::*;
        let mission_type = item.mission_type;
        let Some(u) = self.upload.as_mut() else {
            // A repeat of the last item: our final ACK was lost, repeat it.
            let last = self.items.len().checked_sub(1);
            let result = if waypoints(mission_type) && last == Some(item.seq as usize) { MAV_MISSION_ACCEPTED } else { MAV_MISSION_ERROR };
            return vec![ack(from, result, mission_type)];
        };
        if !waypoints(mission_type) {
            return vec![ack(from, MAV_MISSION_UNSUPPORTED, mission_type)];
        }
        if item.seq as usize != u.items.len() {
            // ArduPilot keeps the upload open and asks again after its timeout.
            return vec![ack(from, MAV_MISSION_INVALID_SEQUENCE, mission_type)];
        }
        if u.from.system != from.system || u.from.component != from.component {
            return vec![ack(from, MAV_MISSION_DENIED, mission_type)];
        }
        u.items.push(item);
        u.received_us = now_us;
        if u.items.len() < u.count as usize {
            return self.request_next(now_us).into_iter().collect();
        }
        let done = self.upload.take().map(|u| u.items).unwrap_or_default();
        self.items = done;
        self.current = 0;
        vec![ack(from, MAV_MISSION_ACCEPTED, mission_type), Out::Received]
    }

    /// A MISSION_ACK from the client: a refused MISSION_REQUEST (MAVSDK's way of asking
    /// for MISSION_REQUEST_INT) is asked again as _INT; a cancel ends the upload.
    pub fn handle_ack(&mut self, now_us: u64, from: Client, result: MavMissionResult) -> Vec<Out> {
        let Some(u) = self.upload.as_mut() else { return Vec::new() };
        if u.from.system != from.system || u.from.component != from.component {
            return Vec::new();
        }
        match result {
            MavMissionResult::MAV_MISSION_UNSUPPORTED if !u.int => {
                u.int = true;
                self.request_next(now_us).into_iter().collect()
            }
            MavMissionResult::MAV_MISSION_OPERATION_CANCELLED => {
                self.upload = None;
                Vec::new()
            }
            _ => Vec::new(),
        }
    }

    /// MISSION_REQUEST_LIST: the count (home included; 0 = no mission, no fence, no rally).
    pub fn handle_request_list(&self, from: Client, mission_type: MavMissionType) -> Vec<Out> {
        if self.upload.is_some() {
            return vec![ack(from, MavMissionResult::MAV_MISSION_DENIED, mission_type)];
        }
        let count = match mission_type {
            MavMissionType::MAV_MISSION_TYPE_MISSION => self.count(),
            MavMissionType::MAV_MISSION_TYPE_ALL => return vec![ack(from, MavMissionResult::MAV_MISSION_UNSUPPORTED, mission_type)],
            _ => 0,
        };
        let msg = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: from.system,
            target_component: from.component,
            mission_type,
            opaque_id: 0,
        });
        vec![Out::Send(from.peer, msg)]
    }

    /// MISSION_REQUEST_INT (`int`) or MISSION_REQUEST: item `seq` as MISSION_ITEM_INT or
    /// MISSION_ITEM, with home (`home`, AMSL) at seq 0.
    pub fn handle_request(&self, from: Client, seq: u16, mission_type: MavMissionType, int: bool, home: Geodetic) -> Vec<Out> {
        use MavMissionResult::*;
        if self.upload.is_some() {
            return vec![ack(from, MAV_MISSION_DENIED, mission_type)];
        }
        let stored = if waypoints(mission_type) { self.items.get(seq as usize) } else { None };
        let Some(stored) = stored else { return vec![ack(from, MAV_MISSION_INVALID_SEQUENCE, mission_type)] };
        let mut item = stored.clone();
        if seq == 0 {
            item = MISSION_ITEM_INT_DATA {
                x: (home.lat_deg * 1e7).round() as i32,
                y: (home.lon_deg * 1e7).round() as i32,
                z: home.alt_m as f32,
                frame: MavFrame::MAV_FRAME_GLOBAL,
                command: MavCmd::MAV_CMD_NAV_WAYPOINT,
                param1: 0.0,
                param2: 0.0,
                param3: 0.0,
                param4: 0.0,
                autocontinue: 1,
                ..item
            };
        }
        item.seq = seq;
        item.current = u8::from(seq == self.current);
        item.target_system = from.system;
        item.target_component = from.component;
        item.mission_type = mission_type;
        let msg = if int { MavMessage::MISSION_ITEM_INT(item) } else { MavMessage::MISSION_ITEM(item_to_float(&item)) };
        vec![Out::Send(from.peer, msg)]
    }

    /// MISSION_CLEAR_ALL (fence and rally have nothing to clear; ALL clears the mission).
    pub fn handle_clear_all(&mut self, from: Client, mission_type: MavMissionType) -> Vec<Out> {
        if self.upload.is_some() {
            return vec![ack(from, MavMissionResult::MAV_MISSION_ERROR, mission_type)];
        }
        let mut out = vec![ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, mission_type)];
        if matches!(mission_type, MavMissionType::MAV_MISSION_TYPE_MISSION | MavMissionType::MAV_MISSION_TYPE_ALL) {
            self.items.clear();
            self.current = 0;
            out.push(Out::Cleared);
        }
        out
    }

    /// Retries and the upload timeout, due at `now_us`.
    pub fn poll(&mut self, now_us: u64) -> Vec<Out> {
        let Some(u) = self.upload.as_ref() else { return Vec::new() };
        if now_us.saturating_sub(u.received_us) > UPLOAD_TIMEOUT_US {
            let from = u.from;
            self.upload = None;
            return vec![ack(from, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED, MavMissionType::MAV_MISSION_TYPE_MISSION)];
        }
        if now_us.saturating_sub(u.requested_us) >= REQUEST_RETRY_US {
            return self.request_next(now_us).into_iter().collect();
        }
        Vec::new()
    }

    /// When [`Missions::poll`] next has something to do.
    pub fn next_due_us(&self) -> Option<u64> {
        self.upload.as_ref().map(|u| (u.requested_us + REQUEST_RETRY_US).min(u.received_us + UPLOAD_TIMEOUT_US + 1))
    }

    /// MISSION_CURRENT as ArduPilot reports it: total excludes home.
    pub fn mission_current(&self, state: MissionState, in_auto: bool) -> MavMessage {
        let state = if self.count() <= 1 { MissionState::MISSION_STATE_NO_MISSION } else { state };
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: self.current,
            total: self.count().saturating_sub(1),
            mission_state: state,
            mission_mode: u8::from(in_auto),
            mission_id: 0,
            fence_id: 0,
            rally_points_id: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GCS: Client = Client { peer: PeerId(1), system: 255, component: 190 };
    const OTHER: Client = Client { peer: PeerId(2), system: 245, component: 190 };
    const MISSION: MavMissionType = MavMissionType::MAV_MISSION_TYPE_MISSION;

    fn item(seq: u16) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            seq,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            x: 458_005_494 + seq as i32 * 100,
            y: 159_712_386,
            z: 5.0,
            autocontinue: 1,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }
    }

    fn home() -> Geodetic {
        Geodetic { lat_deg: 45.8, lon_deg: 15.9, alt_m: 120.0 }
    }

    /// The (message, seq) of a request, if `out` is one.
    fn requested(out: &[Out]) -> Option<(&'static str, u16)> {
        out.iter().find_map(|o| match o {
            Out::Send(_, MavMessage::MISSION_REQUEST(r)) => Some(("MISSION_REQUEST", r.seq)),
            Out::Send(_, MavMessage::MISSION_REQUEST_INT(r)) => Some(("MISSION_REQUEST_INT", r.seq)),
            _ => None,
        })
    }

    fn acked(out: &[Out]) -> Option<MavMissionResult> {
        out.iter().find_map(|o| match o {
            Out::Send(_, MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
            _ => None,
        })
    }

    fn upload(m: &mut Missions, n: u16) {
        m.handle_count(0, GCS, n, MISSION);
        for s in 0..n {
            m.handle_item(s as u64, GCS, item(s));
        }
    }

    #[test]
    fn upload_asks_each_item_with_mission_request_and_acks_at_the_end() {
        let mut m = Missions::default();
        let out = m.handle_count(0, GCS, 3, MISSION);
        assert_eq!(requested(&out), Some(("MISSION_REQUEST", 0)));
        match &out[0] {
            Out::Send(peer, MavMessage::MISSION_REQUEST(r)) => assert_eq!((*peer, r.target_system, r.target_component), (GCS.peer, 255, 190)),
            other => panic!("{other:?}"),
        }
        assert_eq!(requested(&m.handle_item(10, GCS, item(0))), Some(("MISSION_REQUEST", 1)));
        assert_eq!(requested(&m.handle_item(20, GCS, item(1))), Some(("MISSION_REQUEST", 2)));
        let out = m.handle_item(30, GCS, item(2));
        assert_eq!(acked(&out), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
        assert!(out.contains(&Out::Received));
        assert_eq!(m.count(), 3);
        assert!(!m.uploading());
    }

    #[test]
    fn a_wrong_item_number_is_invalid_sequence_and_the_upload_goes_on_after_a_retry() {
        let mut m = Missions::default();
        m.handle_count(0, GCS, 3, MISSION);
        m.handle_item(10, GCS, item(0));
        let out = m.handle_item(20, GCS, item(2));
        assert_eq!(acked(&out), Some(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE));
        assert!(m.uploading());
        assert!(m.poll(500_000).is_empty(), "no retry before a second");
        assert_eq!(requested(&m.poll(1_100_000)), Some(("MISSION_REQUEST", 1)));
        m.handle_item(1_200_000, GCS, item(1));
        assert_eq!(acked(&m.handle_item(1_300_000, GCS, item(2))), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
        assert_eq!(m.count(), 3);
    }

    #[test]
    fn a_silent_upload_is_cancelled_and_the_old_mission_kept() {
        let mut m = Missions::default();
        upload(&mut m, 2);
        m.handle_count(100, GCS, 4, MISSION);
        let mut retries = 0;
        let mut t = 100;
        while m.uploading() {
            t += 250_000;
            let out = m.poll(t);
            retries += usize::from(requested(&out).is_some());
            if let Some(r) = acked(&out) {
                assert_eq!(r, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
            }
        }
        assert!((7..=9).contains(&retries), "{retries} retries");
        assert!(t > UPLOAD_TIMEOUT_US && t < UPLOAD_TIMEOUT_US + 500_000);
        assert_eq!(m.count(), 2, "an unfinished upload changes nothing");
    }

    #[test]
    fn a_refused_mission_request_switches_to_request_int_and_mission_item_is_accepted() {
        let mut m = Missions::default();
        m.handle_count(0, GCS, 2, MISSION);
        let out = m.handle_ack(5, GCS, MavMissionResult::MAV_MISSION_UNSUPPORTED);
        assert_eq!(requested(&out), Some(("MISSION_REQUEST_INT", 0)));
        let float = MISSION_ITEM_DATA { seq: 0, x: 45.8, y: 15.9, frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, ..Default::default() };
        assert_eq!(requested(&m.handle_item(6, GCS, item_from_float(&float))), Some(("MISSION_REQUEST_INT", 1)));
        m.handle_item(7, GCS, item(1));
        // Single-precision degrees: good to about 4e-6 deg (half a metre).
        let i = m.item(0).unwrap();
        assert!((i.x - 458_000_000).abs() < 50 && (i.y - 159_000_000).abs() < 50, "{} {}", i.x, i.y);
    }

    #[test]
    fn another_client_is_denied_while_an_upload_is_open() {
        let mut m = Missions::default();
        m.handle_count(0, GCS, 2, MISSION);
        assert_eq!(acked(&m.handle_count(1, OTHER, 2, MISSION)), Some(MavMissionResult::MAV_MISSION_DENIED));
        assert_eq!(acked(&m.handle_item(2, OTHER, item(0))), Some(MavMissionResult::MAV_MISSION_DENIED));
        assert_eq!(acked(&m.handle_request_list(OTHER, MISSION)), Some(MavMissionResult::MAV_MISSION_DENIED));
        // The uploader may start over.
        assert_eq!(requested(&m.handle_count(3, GCS, 2, MISSION)), Some(("MISSION_REQUEST", 0)));
    }

    #[test]
    fn download_reports_home_at_seq_0_as_int_or_float() {
        let mut m = Missions::default();
        upload(&mut m, 3);
        let count = m.handle_request_list(GCS, MISSION);
        assert!(matches!(&count[0], Out::Send(_, MavMessage::MISSION_COUNT(c)) if c.count == 3 && c.target_system == 255));
        match &m.handle_request(GCS, 0, MISSION, true, home())[0] {
            Out::Send(_, MavMessage::MISSION_ITEM_INT(i)) => {
                assert_eq!((i.seq, i.x, i.y, i.frame as u8, i.current), (0, 458_000_000, 159_000_000, 0, 1));
                assert!((i.z - 120.0).abs() < 1e-3);
            }
            other => panic!("{other:?}"),
        }
        match &m.handle_request(GCS, 2, MISSION, false, home())[0] {
            Out::Send(_, MavMessage::MISSION_ITEM(i)) => {
                assert_eq!((i.seq, i.target_component), (2, 190));
                assert!((i.x as f64 - 45.8005694).abs() < 1e-5, "{}", i.x);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(acked(&m.handle_request(GCS, 3, MISSION, true, home())), Some(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE));
    }

    #[test]
    fn fence_and_rally_are_empty_and_uploads_of_them_unsupported() {
        let mut m = Missions::default();
        for t in [MavMissionType::MAV_MISSION_TYPE_FENCE, MavMissionType::MAV_MISSION_TYPE_RALLY] {
            assert!(matches!(&m.handle_request_list(GCS, t)[0], Out::Send(_, MavMessage::MISSION_COUNT(c)) if c.count == 0 && c.mission_type == t));
            assert_eq!(acked(&m.handle_count(0, GCS, 3, t)), Some(MavMissionResult::MAV_MISSION_UNSUPPORTED));
            assert_eq!(acked(&m.handle_count(0, GCS, 0, t)), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
            assert_eq!(acked(&m.handle_clear_all(GCS, t)), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
        }
        assert!(!m.uploading());
    }

    #[test]
    fn clear_all_set_current_and_a_repeated_last_item() {
        let mut m = Missions::default();
        upload(&mut m, 3);
        // The final ACK was lost: the client sends the last item again.
        assert_eq!(acked(&m.handle_item(40, GCS, item(2))), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
        assert!(m.set_current(2));
        assert!(!m.set_current(3));
        assert_eq!(m.current(), 2);
        match m.mission_current(MissionState::MISSION_STATE_ACTIVE, true) {
            MavMessage::MISSION_CURRENT(c) => assert_eq!((c.seq, c.total, c.mission_state, c.mission_mode), (2, 2, MissionState::MISSION_STATE_ACTIVE, 1)),
            other => panic!("{other:?}"),
        }
        let out = m.handle_clear_all(GCS, MavMissionType::MAV_MISSION_TYPE_ALL);
        assert!(out.contains(&Out::Cleared));
        assert_eq!((m.count(), m.current()), (0, 0));
        match m.mission_current(MissionState::MISSION_STATE_ACTIVE, false) {
            MavMessage::MISSION_CURRENT(c) => assert_eq!((c.total, c.mission_state), (0, MissionState::MISSION_STATE_NO_MISSION)),
            other => panic!("{other:?}"),
        }
    }
}
