//! [`Vehicle`]: the cloneable handle on one vehicle's driver task. The capability
//! modules (action, setpoints, gripper, streams) add their accessors to it.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot, watch};

use crate::link::{Hub, LinkId};

use super::command::{Command, CommandOutcome};
use super::driver::{self, Channels, Request};
use super::error::VehicleError;
use super::stack::FlightStack;
use super::telemetry::{LinkState, StatusText, Telemetry};
use super::vehicle_core::{CoreConfig, Setpoint, VehicleCore};

/// A handle on one vehicle (autopilot) reached through a hub link.
#[derive(Clone)]
pub struct Vehicle {
    requests: mpsc::Sender<Request>,
    telemetry: watch::Receiver<Telemetry>,
    status: broadcast::Sender<StatusText>,
    stack: watch::Receiver<Option<Arc<dyn FlightStack>>>,
}

impl Vehicle {
    /// Starts the driver for the autopilot on `link` of `hub`.
    pub fn spawn(hub: &Hub, link: LinkId, config: CoreConfig) -> Vehicle {
        let core = VehicleCore::new(config, std::time::Instant::now());
        let inbound = hub.subscribe(Some(vec![link]));
        let (req_tx, req_rx) = mpsc::channel(256);
        let (tel_tx, tel_rx) = watch::channel(Telemetry::default());
        let (status_tx, _) = broadcast::channel(64);
        let (stack_tx, stack_rx) = watch::channel(None);
        let channels = Channels { telemetry: tel_tx, status: status_tx.clone(), stack: stack_tx };
        tokio::spawn(driver::run(core, hub.clone(), link, inbound, req_rx, channels));
        Vehicle { requests: req_tx, telemetry: tel_rx, status: status_tx, stack: stack_rx }
    }

    /// The newest telemetry snapshot.
    pub fn snapshot(&self) -> Telemetry {
        self.telemetry.borrow().clone()
    }

    /// A receiver that wakes on every telemetry change.
    pub fn telemetry(&self) -> watch::Receiver<Telemetry> {
        self.telemetry.clone()
    }

    /// STATUSTEXTs from the vehicle, from now on.
    pub fn status_texts(&self) -> broadcast::Receiver<StatusText> {
        self.status.subscribe()
    }

    /// The flight-stack adapter, once the autopilot has been found.
    pub fn stack(&self) -> Option<Arc<dyn FlightStack>> {
        self.stack.borrow().clone()
    }

    /// Waits until the autopilot is found and its adapter known, up to `timeout`.
    pub async fn wait_connected(&self, timeout: Duration) -> Result<Arc<dyn FlightStack>, VehicleError> {
        let mut tel = self.telemetry();
        let wait = async {
            loop {
                if tel.borrow().link == LinkState::Up {
                    if let Some(s) = self.stack() {
                        return Ok(s);
                    }
                    if let Some(ap) = tel.borrow().autopilot {
                        return Err(VehicleError::Unsupported(format!(
                            "no flight-stack adapter for autopilot {:?} type {:?}",
                            ap.autopilot, ap.vehicle_type
                        )));
                    }
                }
                if tel.changed().await.is_err() {
                    return Err(VehicleError::Closed);
                }
            }
        };
        tokio::time::timeout(timeout, wait)
            .await
            .map_err(|_| VehicleError::Timeout { what: "autopilot heartbeat".into(), after_s: timeout.as_secs_f64() })?
    }

    /// Waits until `pred` holds for the telemetry, up to `timeout` (wall time).
    pub async fn wait_for(
        &self,
        what: &str,
        timeout: Duration,
        mut pred: impl FnMut(&Telemetry) -> bool,
    ) -> Result<Telemetry, VehicleError> {
        let mut tel = self.telemetry();
        let wait = async {
            loop {
                {
                    let t = tel.borrow_and_update();
                    if pred(&t) {
                        return Ok(t.clone());
                    }
                    if t.link == LinkState::Lost {
                        return Err(VehicleError::LinkLost);
                    }
                }
                if tel.changed().await.is_err() {
                    return Err(VehicleError::Closed);
                }
            }
        };
        tokio::time::timeout(timeout, wait)
            .await
            .map_err(|_| VehicleError::Timeout { what: what.to_string(), after_s: timeout.as_secs_f64() })?
    }

    async fn request<T>(&self, make: impl FnOnce(oneshot::Sender<T>) -> Request) -> Result<T, VehicleError> {
        let (tx, rx) = oneshot::channel();
        self.requests.send(make(tx)).await.map_err(|_| VehicleError::Closed)?;
        rx.await.map_err(|_| VehicleError::Closed)
    }

    /// Sends a command and waits for its outcome (retries and timeouts included).
    pub async fn command(&self, command: Command) -> Result<CommandOutcome, VehicleError> {
        Ok(self.request(|reply| Request::Command { command, reply }).await??)
    }

    /// Sends a command; anything but ACCEPTED is an error carrying the vehicle's words.
    pub async fn command_accepted(&self, what: &str, command: Command) -> Result<(), VehicleError> {
        match self.command(command).await? {
            CommandOutcome::Accepted { .. } => Ok(()),
            CommandOutcome::LinkLost => Err(VehicleError::LinkLost),
            outcome => Err(VehicleError::Refused { what: what.to_string(), outcome }),
        }
    }

    /// Writes a parameter and returns the value the vehicle echoed.
    pub async fn set_param(&self, name: &str, value: f32) -> Result<f32, VehicleError> {
        let name = name.to_string();
        let echoed = self.request(|reply| Request::Param { name: name.clone(), value, reply }).await??;
        echoed.ok_or(VehicleError::Timeout { what: format!("PARAM_VALUE for {name}"), after_s: 6.4 })
    }

    pub(crate) async fn set_setpoint(&self, setpoint: Option<Setpoint>) -> Result<(), VehicleError> {
        Ok(self.request(|reply| Request::Setpoint { setpoint, reply }).await??)
    }

    pub(crate) async fn message_rate(&self, message_id: u32, hz: f32) -> Result<CommandOutcome, VehicleError> {
        Ok(self.request(|reply| Request::MessageRate { message_id, hz, reply }).await??)
    }

    pub(crate) async fn request_streams(&self) -> Result<(), VehicleError> {
        self.requests.send(Request::RequestStreams).await.map_err(|_| VehicleError::Closed)
    }
}
