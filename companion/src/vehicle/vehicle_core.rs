//! The vehicle core, without I/O: identity (our heartbeat), finding the autopilot,
//! link loss and recovery, telemetry, the vehicle's frame in the world (asking for
//! its EKF origin, `placement.rs`), stream requests, the setpoint stream,
//! parameters and the command engine, all over one clock passed in (wall time).
//!
//! Call order as for every core here: `handle_message` / `handle_timeout` /
//! the request methods, then drain `poll_transmit` and `poll_event`; sleep until
//! `poll_timeout`.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavlink::MavHeader;
// REQUEST_DATA_STREAM is deprecated in MAVLink but is what ArduPilot's stream groups answer to.
#[allow(deprecated)]
use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavCmd, MavDataStream, MavFrame, MavMessage, MavModeFlag, MavParamType, MavState,
    MavType, PARAM_SET_DATA, PositionTargetTypemask, REQUEST_DATA_STREAM_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::Vector3;
use world::frame::{self, GeoOrigin};

use super::command::{Command, CommandConfig, CommandEngine, CommandEvent, CommandOutcome, CommandTarget, CommandToken};
use super::placement::{GPS_GLOBAL_ORIGIN_ID, ORIGIN_REQUEST_PERIOD, Placement};
use super::stack::{FlightStack, stack_for};
use super::telemetry::{AutopilotInfo, LinkState, StatusText, StatusTextAssembler, Telemetry};

/// MAV_COMP_ID_ONBOARD_COMPUTER.
pub const ONBOARD_COMPUTER_COMPONENT: u8 = 191;

/// How the core behaves.
#[derive(Debug, Clone)]
pub struct CoreConfig {
    /// The vehicle's system id (we share it). `None`: take it from the first autopilot heard.
    pub system_id: Option<u8>,
    pub component_id: u8,
    pub heartbeat_period: Duration,
    /// No autopilot heartbeat for this long = link lost.
    pub link_timeout: Duration,
    /// How often the current setpoint is sent again.
    pub setpoint_period: Duration,
    /// Telemetry rate asked for (REQUEST_DATA_STREAM, Hz).
    pub stream_rate_hz: u16,
    /// Treat a rover autopilot as holonomic (our SITL's UGV).
    pub holonomic_ugv: bool,
    /// The scenario's geodetic origin: the autopilot's EKF origin is placed relative to it.
    pub world_origin: GeoOrigin,
    pub command: CommandConfig,
}

impl Default for CoreConfig {
    fn default() -> Self {
        CoreConfig {
            system_id: None,
            component_id: ONBOARD_COMPUTER_COMPONENT,
            heartbeat_period: Duration::from_secs(1),
            link_timeout: Duration::from_secs(3),
            setpoint_period: Duration::from_millis(100),
            stream_rate_hz: 10,
            holonomic_ugv: false,
            world_origin: GeoOrigin::default(),
            command: CommandConfig::default(),
        }
    }
}

/// A guided-mode target in the scenario's ENU frame (positions are sent
/// through the vehicle's local frame, so none go out while it is unknown).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Go to and hold a position (z ignored by ground vehicles).
    Position { position_m: Vector3<f64> },
    /// Move at a velocity (must be refreshed; autopilots stop after ~3 s without).
    Velocity { velocity_m_s: Vector3<f64> },
    /// Stay where the vehicle is, wherever that is when each target goes out: a
    /// UGV that the UAV lifts and sets down elsewhere then holds there, instead of
    /// driving back to the last point it was sent to.
    HoldHere,
}

/// Identifies one parameter write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ParamToken(u64);

/// What the core reports.
#[derive(Debug, Clone, PartialEq)]
pub enum CoreEvent {
    /// The autopilot was found (first time) or came back.
    LinkUp(AutopilotInfo),
    LinkLost,
    TelemetryChanged,
    StatusText(StatusText),
    Command(CommandEvent),
    /// A parameter write finished: the value the vehicle echoed, or None if it never did.
    ParamSet { token: ParamToken, name: String, value: Option<f32> },
}

/// The caller asked for something that needs the autopilot, which is not there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NotReady {
    #[error("no autopilot heartbeat yet")]
    NoAutopilot,
    #[error("the link to the autopilot is lost")]
    LinkLost,
}

struct ParamWrite {
    token: ParamToken,
    name: String,
    value: f32,
    attempts: u32,
    deadline: Instant,
}

const PARAM_RETRY: Duration = Duration::from_millis(800);
const PARAM_ATTEMPTS: u32 = 8;
/// Ask for streams again while position telemetry stays missing this long.
const STREAM_RETRY: Duration = Duration::from_secs(2);

/// Messages whose rate we set explicitly (ArduPilot's groups miss some, e.g. EXTENDED_SYS_STATE).
const MESSAGE_RATES_HZ: &[(u32, f32)] = &[
    (32, 20.0),  // LOCAL_POSITION_NED
    (245, 4.0),  // EXTENDED_SYS_STATE
    (30, 10.0),  // ATTITUDE
    (33, 5.0),   // GLOBAL_POSITION_INT
    (147, 1.0),  // BATTERY_STATUS
];

/// The sans-IO vehicle core.
pub struct VehicleCore {
    config: CoreConfig,
    system_id: Option<u8>,
    sequence: u8,
    autopilot: Option<AutopilotInfo>,
    stack: Option<Arc<dyn FlightStack>>,
    last_heartbeat: Option<Instant>,
    next_heartbeat: Instant,
    telemetry: Telemetry,
    texts: StatusTextAssembler,
    commands: CommandEngine,
    setpoint: Option<Setpoint>,
    next_setpoint: Option<Instant>,
    streams_requested_at: Option<Instant>,
    placement: Placement,
    /// The pending MAV_CMD_REQUEST_MESSAGE for GPS_GLOBAL_ORIGIN, and when to ask next.
    origin_request: Option<CommandToken>,
    next_origin_request: Instant,
    params: Vec<ParamWrite>,
    next_param_token: u64,
    transmit: VecDeque<MavMessage>,
    events: VecDeque<CoreEvent>,
}

impl VehicleCore {
    pub fn new(config: CoreConfig, now: Instant) -> Self {
        let mut commands = CommandEngine::new(config.command);
        if let Some(s) = config.system_id {
            commands.set_own_ids(s, config.component_id);
        }
        VehicleCore {
            system_id: config.system_id,
            placement: Placement::new(config.world_origin),
            config,
            sequence: 0,
            autopilot: None,
            stack: None,
            last_heartbeat: None,
            next_heartbeat: now,
            telemetry: Telemetry::default(),
            texts: StatusTextAssembler::default(),
            commands,
            setpoint: None,
            next_setpoint: None,
            streams_requested_at: None,
            origin_request: None,
            next_origin_request: now,
            params: Vec::new(),
            next_param_token: 1,
            transmit: VecDeque::new(),
            events: VecDeque::new(),
        }
    }

    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    pub fn stack(&self) -> Option<Arc<dyn FlightStack>> {
        self.stack.clone()
    }

    pub fn autopilot(&self) -> Option<AutopilotInfo> {
        self.autopilot
    }

    pub fn setpoint(&self) -> Option<Setpoint> {
        self.setpoint
    }

    fn link_up(&self) -> bool {
        self.telemetry.link == LinkState::Up
    }

    fn target(&self) -> Result<CommandTarget, NotReady> {
        match (self.autopilot, self.telemetry.link) {
            (Some(a), LinkState::Up) => Ok(CommandTarget { system_id: a.system_id, component_id: a.component_id }),
            (Some(_), _) => Err(NotReady::LinkLost),
            (None, _) => Err(NotReady::NoAutopilot),
        }
    }

    /// A message from `header`'s system and component.
    pub fn handle_message(&mut self, now: Instant, header: MavHeader, msg: &MavMessage) {
        let from_sys = header.system_id as u8;
        let from_comp = header.component_id;
        if Some(from_sys) == self.system_id && from_comp == self.config.component_id {
            return; // our own frame echoed back
        }
        if let MavMessage::HEARTBEAT(h) = msg {
            self.handle_heartbeat(now, from_sys, from_comp, h);
        }
        let Some(ap) = self.autopilot else { return };
        if from_sys != ap.system_id {
            return;
        }
        match msg {
            MavMessage::COMMAND_ACK(ack) if from_comp == ap.component_id => self.commands.handle_ack(now, from_sys, ack),
            MavMessage::STATUSTEXT(s) => {
                if let Some(text) = self.texts.push(s.severity, &s.text[..], s.id) {
                    tracing::info!(severity = ?text.severity, text = %text.text, "vehicle says");
                    self.commands.handle_status_text(now, text.severity, &text.text);
                    self.events.push_back(CoreEvent::StatusText(text));
                }
            }
            MavMessage::PARAM_VALUE(p) => {
                let name = p.param_id.to_str().unwrap_or("").trim_end_matches('\0').to_string();
                if let Some(i) = self.params.iter().position(|w| w.name == name) {
                    let w = self.params.remove(i);
                    self.events.push_back(CoreEvent::ParamSet { token: w.token, name, value: Some(p.param_value) });
                }
            }
            _ => {}
        }
        if from_comp == ap.component_id {
            let stack = self.stack.clone();
            let mut changed = self.telemetry.apply(msg, |n| stack.as_ref().and_then(|s| s.mode_name(n)));
            if let Some(f) = self.placement.handle(msg, &self.telemetry) {
                self.telemetry.set_frame(f);
                changed = true;
            }
            if changed {
                self.events.push_back(CoreEvent::TelemetryChanged);
            }
        }
        self.drain_commands();
    }

    fn handle_heartbeat(&mut self, now: Instant, sys: u8, comp: u8, h: &HEARTBEAT_DATA) {
        // The autopilot is whoever sends a heartbeat with a real autopilot field (any compid),
        // not a GCS or another onboard computer.
        if h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID
            || matches!(h.mavtype, MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER)
        {
            return;
        }
        if let Some(want) = self.system_id
            && sys != want
        {
            return;
        }
        if let Some(ap) = self.autopilot
            && (ap.system_id, ap.component_id) != (sys, comp)
        {
            return;
        }
        let info = AutopilotInfo { system_id: sys, component_id: comp, autopilot: h.autopilot, vehicle_type: h.mavtype };
        if self.autopilot.is_none() {
            self.system_id = Some(sys);
            self.commands.set_own_ids(sys, self.config.component_id);
            self.stack = stack_for(h.autopilot, h.mavtype, self.config.holonomic_ugv).map(Arc::from);
            match &self.stack {
                Some(s) => tracing::info!(system = sys, component = comp, stack = s.name(), "autopilot found"),
                None => tracing::warn!(system = sys, component = comp, autopilot = ?h.autopilot, vehicle = ?h.mavtype,
                    "autopilot found but no adapter fits it; telemetry only"),
            }
            self.autopilot = Some(info);
            self.telemetry.autopilot = Some(info);
        }
        self.last_heartbeat = Some(now);
        if self.telemetry.link != LinkState::Up {
            if self.telemetry.link == LinkState::Lost {
                tracing::info!("autopilot heartbeat is back: link recovered");
            }
            self.telemetry.link = LinkState::Up;
            self.events.push_back(CoreEvent::LinkUp(info));
            self.events.push_back(CoreEvent::TelemetryChanged);
            // Say hello at once (ArduPilot streams only to links that talk) and ask for telemetry.
            self.queue_heartbeat(now);
            self.request_streams(now);
        }
    }

    /// Asks the autopilot for its telemetry streams (legacy groups and per-message intervals).
    #[allow(deprecated)]
    pub fn request_streams(&mut self, now: Instant) {
        let Ok(target) = self.target() else { return };
        self.streams_requested_at = Some(now);
        self.transmit.push_back(MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
            req_message_rate: self.config.stream_rate_hz,
            target_system: target.system_id,
            target_component: target.component_id,
            req_stream_id: MavDataStream::MAV_DATA_STREAM_ALL,
            start_stop: 1,
        }));
        for (id, hz) in MESSAGE_RATES_HZ {
            let _ = self.set_message_rate(now, *id, *hz);
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL for one message id (`hz` <= 0 stops it).
    pub fn set_message_rate(&mut self, now: Instant, message_id: u32, hz: f32) -> Result<CommandToken, NotReady> {
        let interval_us = if hz > 0.0 { 1e6 / hz } else { -1.0 };
        self.submit_command(
            now,
            Command::long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [message_id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0]),
        )
    }

    /// Sends a command to the autopilot.
    pub fn submit_command(&mut self, now: Instant, command: Command) -> Result<CommandToken, NotReady> {
        let target = self.target()?;
        let t = self.commands.submit(now, target, command);
        self.drain_commands();
        Ok(t)
    }

    pub fn cancel_command(&mut self, now: Instant, token: CommandToken) {
        self.commands.cancel(now, token);
        self.drain_commands();
    }

    /// Sets (or clears) the streamed guided target; the first copy goes out at once.
    pub fn set_setpoint(&mut self, now: Instant, setpoint: Option<Setpoint>) -> Result<(), NotReady> {
        if setpoint.is_some() {
            self.target()?;
        }
        self.setpoint = setpoint;
        self.next_setpoint = setpoint.map(|_| now);
        self.send_setpoint_if_due(now);
        Ok(())
    }

    /// Writes a parameter; done when the vehicle echoes it in PARAM_VALUE.
    pub fn set_param(&mut self, now: Instant, name: &str, value: f32) -> Result<ParamToken, NotReady> {
        self.target()?;
        let token = ParamToken(self.next_param_token);
        self.next_param_token += 1;
        self.params.retain(|w| w.name != name);
        let mut w = ParamWrite { token, name: name.to_string(), value, attempts: 0, deadline: now };
        self.send_param(now, &mut w);
        self.params.push(w);
        Ok(token)
    }

    fn send_param(&mut self, now: Instant, w: &mut ParamWrite) {
        let Ok(target) = self.target() else { return };
        w.attempts += 1;
        w.deadline = now + PARAM_RETRY;
        self.transmit.push_back(MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: w.value,
            target_system: target.system_id,
            target_component: target.component_id,
            param_id: w.name.as_str().into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }

    /// The target for `sp`; none for a position while the vehicle's frame (or, for
    /// [`Setpoint::HoldHere`], its position) is unknown.
    fn setpoint_message(&self, sp: Setpoint, target: CommandTarget, stack: &dyn FlightStack) -> Option<MavMessage> {
        let (mask, p, v) = match sp {
            Setpoint::Position { position_m } => (stack.position_mask(), Some(position_m), Vector3::zeros()),
            Setpoint::Velocity { velocity_m_s } => (stack.velocity_mask(), None, velocity_m_s),
            Setpoint::HoldHere => (stack.position_mask(), Some(self.telemetry.position_m()?), Vector3::zeros()),
        };
        let [x, y, z] = match p {
            Some(p) => self.telemetry.world_to_local_ned(p)?,
            None => [0.0; 3],
        };
        // Velocities only swap axes.
        let [vx, vy, vz] = frame::enu_to_ned_f32(v);
        Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: self.telemetry.time_boot_ms.unwrap_or(0),
            x,
            y,
            z,
            vx,
            vy,
            vz,
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: 0.0,
            yaw_rate: 0.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(mask),
            target_system: target.system_id,
            target_component: target.component_id,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        }))
    }

    fn send_setpoint_if_due(&mut self, now: Instant) {
        let (Some(sp), Some(due)) = (self.setpoint, self.next_setpoint) else { return };
        if due > now {
            return;
        }
        let (Ok(target), Some(stack)) = (self.target(), self.stack.clone()) else { return };
        if let Some(msg) = self.setpoint_message(sp, target, stack.as_ref()) {
            self.transmit.push_back(msg);
        }
        self.next_setpoint = Some(now + self.config.setpoint_period);
    }

    fn queue_heartbeat(&mut self, now: Instant) {
        if self.system_id.is_none() {
            return;
        }
        self.transmit.push_back(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
        self.next_heartbeat = now + self.config.heartbeat_period;
    }

    /// Timers: our heartbeat, link loss, retries, the setpoint stream.
    pub fn handle_timeout(&mut self, now: Instant) {
        if now >= self.next_heartbeat {
            self.queue_heartbeat(now);
            if self.system_id.is_none() {
                self.next_heartbeat = now + self.config.heartbeat_period;
            }
        }
        if self.link_up()
            && self.last_heartbeat.is_some_and(|t| now.duration_since(t) >= self.config.link_timeout)
        {
            tracing::warn!(timeout_s = self.config.link_timeout.as_secs_f64(), "no autopilot heartbeat: link lost; commanding stops");
            self.telemetry.link = LinkState::Lost;
            self.setpoint = None;
            self.next_setpoint = None;
            self.commands.fail_all(CommandOutcome::LinkLost);
            for w in self.params.drain(..) {
                self.events.push_back(CoreEvent::ParamSet { token: w.token, name: w.name, value: None });
            }
            self.events.push_back(CoreEvent::LinkLost);
            self.events.push_back(CoreEvent::TelemetryChanged);
        }
        self.commands.handle_timeout(now);
        let mut i = 0;
        while i < self.params.len() {
            if self.params[i].deadline <= now {
                let mut w = self.params.remove(i);
                if w.attempts >= PARAM_ATTEMPTS {
                    self.events.push_back(CoreEvent::ParamSet { token: w.token, name: w.name, value: None });
                    continue;
                }
                self.send_param(now, &mut w);
                self.params.insert(i, w);
            }
            i += 1;
        }
        if self.link_up()
            && self.telemetry.local_ned.is_none()
            && self.streams_requested_at.is_some_and(|t| now.duration_since(t) >= STREAM_RETRY)
        {
            self.request_streams(now);
        }
        self.request_origin_if_due(now);
        self.send_setpoint_if_due(now);
        self.drain_commands();
    }

    /// Whether GPS_GLOBAL_ORIGIN is still to be asked for (the frame is unknown, no request pending).
    fn origin_wanted(&self) -> bool {
        self.link_up() && self.telemetry.frame.is_none() && self.origin_request.is_none()
    }

    /// Asks for GPS_GLOBAL_ORIGIN (MAV_CMD_REQUEST_MESSAGE 49) every second until it comes.
    fn request_origin_if_due(&mut self, now: Instant) {
        if !self.origin_wanted() || now < self.next_origin_request {
            return;
        }
        let ask = Command::long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [GPS_GLOBAL_ORIGIN_ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        if let Ok(token) = self.submit_command(now, ask) {
            self.origin_request = Some(token);
            self.next_origin_request = now + ORIGIN_REQUEST_PERIOD;
        }
    }

    /// Cross-check warnings about the vehicle's frame so far (HOME_POSITION or
    /// GLOBAL_POSITION_INT disagreeing with it by more than a few metres).
    pub fn frame_warnings(&self) -> u32 {
        self.placement.warnings
    }

    fn drain_commands(&mut self) {
        while let Some(m) = self.commands.poll_transmit() {
            self.transmit.push_back(m);
        }
        while let Some(e) = self.commands.poll_event() {
            if let CommandEvent::Finished { token, outcome } = &e
                && self.origin_request == Some(*token)
            {
                tracing::debug!(%outcome, "request for GPS_GLOBAL_ORIGIN answered");
                self.origin_request = None;
            }
            self.events.push_back(CoreEvent::Command(e));
        }
    }

    /// The next time `handle_timeout` has work.
    pub fn poll_timeout(&self) -> Instant {
        let mut t = self.next_heartbeat;
        if let Some(c) = self.commands.poll_timeout() {
            t = t.min(c);
        }
        if let Some(s) = self.next_setpoint {
            t = t.min(s);
        }
        if self.link_up()
            && let Some(h) = self.last_heartbeat
        {
            t = t.min(h + self.config.link_timeout);
        }
        if let Some(p) = self.params.iter().map(|w| w.deadline).min() {
            t = t.min(p);
        }
        if self.origin_wanted() {
            t = t.min(self.next_origin_request);
        }
        if self.link_up()
            && self.telemetry.local_ned.is_none()
            && let Some(r) = self.streams_requested_at
        {
            t = t.min(r + STREAM_RETRY);
        }
        t
    }

    /// The next message to send, with our header.
    pub fn poll_transmit(&mut self) -> Option<(MavHeader, MavMessage)> {
        let msg = self.transmit.pop_front()?;
        let header = MavHeader {
            system_id: self.system_id.unwrap_or(0) as u32,
            component_id: self.config.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        Some((header, msg))
    }

    pub fn poll_event(&mut self) -> Option<CoreEvent> {
        self.events.pop_front()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega as apm;

    pub(crate) fn ap_heartbeat(mode: u32, armed: bool) -> MavMessage {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: base,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    pub(crate) fn hdr(sys: u8, comp: u8) -> MavHeader {
        MavHeader { system_id: sys as u32, component_id: comp, sequence: 0 }
    }

    /// Runs the core's timers from `start` until `end`, handing what it sent after each step to `each`.
    pub(crate) fn run_clock(core: &mut VehicleCore, start: Instant, end: Instant, mut each: impl FnMut(&mut VehicleCore, Instant, &[MavMessage])) {
        let mut now = start;
        while now < end {
            now = core.poll_timeout().min(end);
            core.handle_timeout(now);
            let (tx, _) = drain(core);
            each(core, now, &tx);
        }
    }

    pub(crate) fn drain(core: &mut VehicleCore) -> (Vec<MavMessage>, Vec<CoreEvent>) {
        let tx = std::iter::from_fn(|| core.poll_transmit()).map(|(_, m)| m).collect();
        let ev = std::iter::from_fn(|| core.poll_event()).collect();
        (tx, ev)
    }

    #[test]
    #[allow(deprecated)]
    fn heartbeats_identify_us_and_find_the_autopilot_at_any_component() {
        let t0 = Instant::now();
        let mut core = VehicleCore::new(CoreConfig { system_id: Some(2), ..CoreConfig::default() }, t0);
        core.handle_timeout(t0);
        let (tx, _) = drain(&mut core);
        match &tx[..] {
            [MavMessage::HEARTBEAT(h)] => {
                assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
                assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
            }
            other => panic!("{other:?}"),
        }
        // A GCS heartbeat and another system's autopilot are not ours.
        let gcs = MavMessage::HEARTBEAT(HEARTBEAT_DATA { mavtype: MavType::MAV_TYPE_GCS, ..HEARTBEAT_DATA::default() });
        core.handle_message(t0, hdr(255, 190), &gcs);
        core.handle_message(t0, hdr(1, 1), &ap_heartbeat(4, false));
        assert!(core.autopilot().is_none());
        core.handle_message(t0, hdr(2, 7), &ap_heartbeat(4, false));
        let (tx, ev) = drain(&mut core);
        assert_eq!(core.autopilot().unwrap().component_id, 7);
        assert!(ev.iter().any(|e| matches!(e, CoreEvent::LinkUp(_))));
        assert!(tx.iter().any(|m| matches!(m, MavMessage::REQUEST_DATA_STREAM(r) if r.target_system == 2 && r.target_component == 7)));
        assert_eq!(core.telemetry().mode, Some("GUIDED"));
        let (h, _) = {
            core.handle_timeout(t0 + Duration::from_secs(1));
            core.poll_transmit().unwrap()
        };
        assert_eq!((h.system_id, h.component_id), (2, ONBOARD_COMPUTER_COMPONENT));
    }

    #[test]
    fn link_loss_after_three_seconds_stops_commanding_and_recovers() {
        let t0 = Instant::now();
        let mut core = VehicleCore::new(CoreConfig { system_id: Some(1), ..CoreConfig::default() }, t0);
        core.handle_message(t0, hdr(1, 1), &ap_heartbeat(4, true));
        core.handle_message(t0, hdr(1, 1), &crate::vehicle::placement::tests::origin_at(&GeoOrigin::default(), Vector3::zeros()));
        core.set_setpoint(t0, Some(Setpoint::Position { position_m: Vector3::new(1.0, 2.0, 3.0) })).unwrap();
        let (tx, _) = drain(&mut core);
        let sp = tx.iter().find_map(|m| match m {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => Some(s.clone()),
            _ => None,
        });
        let sp = sp.expect("setpoint sent at once");
        assert_eq!((sp.x, sp.y, sp.z), (2.0, 1.0, -3.0), "ENU (1,2,3) is NED (2,1,-3)");
        assert_eq!(sp.type_mask.bits(), 3576);
        let cmd = core.submit_command(t0, Command::long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7])).unwrap();
        // The setpoint keeps streaming at 10 Hz while the link is up.
        let mut setpoints = 0;
        run_clock(&mut core, t0, t0 + Duration::from_millis(2_950), |_, _, tx| {
            setpoints += tx.iter().filter(|m| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_))).count();
        });
        assert!((28..=31).contains(&setpoints), "{setpoints} setpoints in 2.95 s");
        core.handle_timeout(t0 + Duration::from_secs(3));
        let (_, ev) = drain(&mut core);
        assert!(ev.contains(&CoreEvent::LinkLost));
        assert!(ev.contains(&CoreEvent::Command(CommandEvent::Finished { token: cmd, outcome: CommandOutcome::LinkLost })));
        assert_eq!(core.telemetry().link, LinkState::Lost);
        core.handle_timeout(t0 + Duration::from_secs(5));
        let (tx, _) = drain(&mut core);
        assert!(tx.iter().all(|m| matches!(m, MavMessage::HEARTBEAT(_))), "only our heartbeat while lost: {tx:?}");
        assert_eq!(core.submit_command(t0, Command::long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])), Err(NotReady::LinkLost));
        core.handle_message(t0 + Duration::from_secs(8), hdr(1, 1), &ap_heartbeat(4, true));
        let (_, ev) = drain(&mut core);
        assert!(ev.iter().any(|e| matches!(e, CoreEvent::LinkUp(_))));
        assert_eq!(core.telemetry().link, LinkState::Up);
    }

    #[test]
    fn refusal_text_and_param_echo_reach_the_caller() {
        let t0 = Instant::now();
        let mut core = VehicleCore::new(CoreConfig { system_id: Some(1), ..CoreConfig::default() }, t0);
        core.handle_message(t0, hdr(1, 1), &ap_heartbeat(0, false));
        drain(&mut core);
        let tok = core.submit_command(t0, Command::long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
        let text = MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
            severity: apm::MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "PreArm: Need Position Estimate".into(),
            id: 0,
            chunk_seq: 0,
        });
        core.handle_message(t0, hdr(1, 1), &text);
        let ack = MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            result: apm::MavResult::MAV_RESULT_FAILED,
            ..Default::default()
        });
        core.handle_message(t0, hdr(1, 1), &ack);
        let (_, ev) = drain(&mut core);
        assert!(ev.iter().any(|e| matches!(e, CoreEvent::Command(CommandEvent::Finished { token, outcome: CommandOutcome::Rejected { reason: Some(r), .. } })
            if *token == tok && r == "PreArm: Need Position Estimate")), "{ev:?}");
        let p = core.set_param(t0, "DISARM_DELAY", 0.0).unwrap();
        let (tx, _) = drain(&mut core);
        assert!(tx.iter().any(|m| matches!(m, MavMessage::PARAM_SET(s) if s.param_id.to_str().unwrap().starts_with("DISARM_DELAY"))));
        let echo = MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
            param_value: 0.0,
            param_count: 1,
            param_index: 0,
            param_id: "DISARM_DELAY".into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        core.handle_message(t0, hdr(1, 1), &echo);
        let (_, ev) = drain(&mut core);
        assert!(ev.contains(&CoreEvent::ParamSet { token: p, name: "DISARM_DELAY".into(), value: Some(0.0) }));
    }
}
