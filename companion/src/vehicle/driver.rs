//! The tokio task that owns one [`VehicleCore`] and talks to the hub.

use std::collections::HashMap;
use std::time::Instant;

use mavlink::dialects::ardupilotmega::MavMessage;
use tokio::sync::{broadcast, mpsc, oneshot, watch};

use super::command::{Command, CommandEvent, CommandOutcome, CommandToken};
use super::vehicle_core::{CoreEvent, NotReady, ParamToken, Setpoint, VehicleCore};
use super::stack::FlightStack;
use super::telemetry::{StatusText, Telemetry};
use crate::link::{Destination, Hub, Inbound, LinkId};

/// What the handle asks the driver to do.
pub(crate) enum Request {
    Command { command: Command, reply: oneshot::Sender<Result<CommandOutcome, NotReady>> },
    Setpoint { setpoint: Option<Setpoint>, reply: oneshot::Sender<Result<(), NotReady>> },
    Param { name: String, value: f32, reply: oneshot::Sender<Result<Option<f32>, NotReady>> },
    MessageRate { message_id: u32, hz: f32, reply: oneshot::Sender<Result<CommandOutcome, NotReady>> },
    RequestStreams,
}

pub(crate) struct Channels {
    pub(crate) telemetry: watch::Sender<Telemetry>,
    pub(crate) status: broadcast::Sender<StatusText>,
    pub(crate) stack: watch::Sender<Option<std::sync::Arc<dyn FlightStack>>>,
}

pub(crate) async fn run(
    mut core: VehicleCore,
    hub: Hub,
    link: LinkId,
    mut inbound: mpsc::Receiver<Inbound>,
    mut requests: mpsc::Receiver<Request>,
    channels: Channels,
) {
    let mut waiting_commands: HashMap<CommandToken, oneshot::Sender<Result<CommandOutcome, NotReady>>> = HashMap::new();
    let mut waiting_params: HashMap<ParamToken, oneshot::Sender<Result<Option<f32>, NotReady>>> = HashMap::new();
    let mut decode_errors: u64 = 0;
    loop {
        let wake = tokio::time::Instant::from_std(core.poll_timeout());
        tokio::select! {
            biased;
            frame = inbound.recv() => {
                let Some(Inbound { frame, .. }) = frame else { break };
                match frame.decode::<MavMessage>() {
                    Ok(msg) => core.handle_message(Instant::now(), frame.header(), &msg),
                    Err(e) => {
                        decode_errors += 1;
                        tracing::debug!(error = %e, decode_errors, "frame on the vehicle link skipped");
                    }
                }
            }
            req = requests.recv() => {
                let Some(req) = req else { break };
                let now = Instant::now();
                match req {
                    Request::Command { command, reply } => match core.submit_command(now, command) {
                        Ok(t) => { waiting_commands.insert(t, reply); }
                        Err(e) => { let _ = reply.send(Err(e)); }
                    },
                    Request::MessageRate { message_id, hz, reply } => match core.set_message_rate(now, message_id, hz) {
                        Ok(t) => { waiting_commands.insert(t, reply); }
                        Err(e) => { let _ = reply.send(Err(e)); }
                    },
                    Request::Setpoint { setpoint, reply } => { let _ = reply.send(core.set_setpoint(now, setpoint)); }
                    Request::Param { name, value, reply } => match core.set_param(now, &name, value) {
                        Ok(t) => { waiting_params.insert(t, reply); }
                        Err(e) => { let _ = reply.send(Err(e)); }
                    },
                    Request::RequestStreams => core.request_streams(now),
                }
            }
            _ = tokio::time::sleep_until(wake) => core.handle_timeout(Instant::now()),
        }
        // A caller that stopped waiting (its future was dropped) cancels its command.
        let now = Instant::now();
        let abandoned: Vec<CommandToken> = waiting_commands.iter().filter(|(_, r)| r.is_closed()).map(|(t, _)| *t).collect();
        for t in abandoned {
            waiting_commands.remove(&t);
            core.cancel_command(now, t);
        }
        let mut telemetry_changed = false;
        while let Some(event) = core.poll_event() {
            match event {
                CoreEvent::TelemetryChanged => telemetry_changed = true,
                CoreEvent::StatusText(t) => { let _ = channels.status.send(t); }
                CoreEvent::Command(CommandEvent::Finished { token, outcome }) => {
                    if let Some(reply) = waiting_commands.remove(&token) {
                        let _ = reply.send(Ok(outcome));
                    }
                }
                CoreEvent::Command(CommandEvent::Progress { .. }) => {}
                CoreEvent::ParamSet { token, value, .. } => {
                    if let Some(reply) = waiting_params.remove(&token) {
                        let _ = reply.send(Ok(value));
                    }
                }
                CoreEvent::LinkUp(_) => {
                    if channels.stack.borrow().is_none() && core.stack().is_some() {
                        let _ = channels.stack.send(core.stack());
                    }
                }
                CoreEvent::LinkLost => {}
            }
        }
        while let Some((header, msg)) = core.poll_transmit() {
            let dest = match msg {
                // Everyone may see who we are; the rest is for the vehicle.
                MavMessage::HEARTBEAT(_) => Destination::All,
                _ => Destination::Link(link),
            };
            if hub.send(dest, header, &msg).await.is_err() {
                return;
            }
        }
        if telemetry_changed {
            channels.telemetry.send_replace(core.telemetry().clone());
        }
    }
    tracing::debug!("vehicle driver stopped");
}
