//! The companion's runtime on one vehicle: the scenario, the hub of MAVLink links,
//! the vehicle handle and the primitive executor. The subcommands (`run`, `fly`)
//! build one from their arguments; the mission runs on top of it.

use std::path::PathBuf;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::Vector3;
use world::{Scenario, VehicleKind};

use crate::link::{Hub, HubBuilder, HubError, LinkAddress, LinkId};
use crate::primitives::{DeckSource, Executor, SafetyPolicy};
use crate::vehicle::{CoreConfig, LinkState, Telemetry, Vehicle, VehicleError};

/// The SITL's first vehicle port; vehicle i listens on BASE + 10 i.
pub const SITL_BASE_PORT: u16 = 5760;

/// What a [`Companion`] is started with.
#[derive(Debug, Clone)]
pub struct CompanionConfig {
    pub scenario: Scenario,
    /// The vehicle's name in the scenario.
    pub vehicle: String,
    /// The autopilot link; `None`: the SITL's port for this vehicle on 127.0.0.1.
    pub connect: Option<LinkAddress>,
    /// SITL base port used when `connect` is `None`.
    pub base_port: u16,
    /// More links (a GCS, a peer companion, another vehicle's autopilot...).
    pub links: Vec<LinkAddress>,
    /// Route MAVLink between all links.
    pub forward: bool,
    /// Record every frame in and out to this tlog.
    pub tlog: Option<PathBuf>,
    /// The vehicle's MAVLink system id (default: its scenario index + 1).
    pub sysid: Option<u8>,
}

/// Why a [`Companion`] could not start or reach its autopilot.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("no vehicle {vehicle:?} in scenario {scenario:?} (it has: {names})")]
    NoVehicle { vehicle: String, scenario: String, names: String },
    #[error("port {port} for vehicle {index} is out of range")]
    PortOutOfRange { port: usize, index: usize },
    #[error("starting the links")]
    Links(#[source] HubError),
    #[error("no autopilot on {address} (is the SITL or the vehicle running?)")]
    NoAutopilot { address: String, #[source] source: VehicleError },
    #[error("{vehicle} reports no position within {after_s:.0} s: {why}")]
    NoPosition { vehicle: String, after_s: f64, why: &'static str },
    #[error(
        "{vehicle} stands at {} but the scenario starts it at {} (scenario coordinates): {distance_m:.2} m apart, \
         more than the {max_m:.2} m allowed (--max-start-error); check the scenario, where the vehicle is, and its EKF origin",
        fmt_point(*at), fmt_point(*start)
    )]
    FarFromStart { vehicle: String, at: Vector3<f64>, start: Vector3<f64>, distance_m: f64, max_m: f64 },
}

/// A point as `(x, y, z)` in metres, two decimals.
pub fn fmt_point(p: Vector3<f64>) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

/// A running companion: the scenario, the links and the vehicle.
pub struct Companion {
    pub scenario: Scenario,
    pub vehicle_name: String,
    /// The vehicle's MAVLink system id.
    pub sysid: u8,
    pub hub: Hub,
    /// The autopilot's link.
    pub vehicle_link: LinkId,
    /// The extra links, in the order given.
    pub extra_links: Vec<LinkId>,
    pub vehicle: Vehicle,
    pub executor: Executor,
}

impl Companion {
    /// Opens the links and starts the vehicle driver (must run inside tokio).
    pub fn start(config: CompanionConfig) -> Result<Companion, RuntimeError> {
        let CompanionConfig { scenario, vehicle: vehicle_name, connect, base_port, links, forward, tlog, sysid } = config;
        let Some(index) = scenario.vehicle_index(&vehicle_name) else {
            let names: Vec<&str> = scenario.vehicles.iter().map(|v| v.name.as_str()).collect();
            return Err(RuntimeError::NoVehicle { vehicle: vehicle_name, scenario: scenario.name.clone(), names: names.join(", ") });
        };
        let kind = scenario.vehicles[index].kind;
        let port = base_port as usize + 10 * index;
        let Ok(port) = u16::try_from(port) else { return Err(RuntimeError::PortOutOfRange { port, index }) };
        let connect = connect.unwrap_or(LinkAddress::UdpOut { host: "127.0.0.1".into(), port });
        let mut hub = HubBuilder::new();
        let vehicle_link = hub.link(connect.clone());
        let extra_links = links.into_iter().map(|a| hub.link(a)).collect();
        hub.forward(forward).tlog(tlog);
        let hub = hub.start::<MavMessage>().map_err(RuntimeError::Links)?;
        let sysid = sysid.unwrap_or(index as u8 + 1);
        let core = CoreConfig {
            system_id: Some(sysid),
            world_origin: scenario.origin,
            // Our SITL's UGV is holonomic (an extension of ArduPilot Rover).
            holonomic_ugv: kind == VehicleKind::Ugv,
            ..CoreConfig::default()
        };
        let vehicle = Vehicle::spawn(&hub, vehicle_link, core);
        tracing::info!(vehicle = %vehicle_name, sysid, %connect, "companion started");
        let executor = Executor::new(vehicle.clone(), SafetyPolicy::default());
        Ok(Companion { scenario, vehicle_name, sysid, hub, vehicle_link, extra_links, vehicle, executor })
    }

    /// Waits for the autopilot, with a clear error when it does not answer.
    pub async fn wait_connected(&self, timeout_s: f64) -> Result<(), RuntimeError> {
        let address = self.hub.addresses()[self.vehicle_link].to_string();
        match self.vehicle.wait_connected(Duration::from_secs_f64(timeout_s)).await {
            Ok(_) => Ok(()),
            Err(source) => Err(RuntimeError::NoAutopilot { address, source }),
        }
    }

    /// Waits (up to `timeout_s`) for the vehicle's position in the scenario's frame,
    /// which needs its EKF origin, then checks it against the vehicle's scenario start:
    /// farther than `max_error_m` is an error naming both. Returns the position.
    pub async fn check_start_position(&self, timeout_s: f64, max_error_m: f64) -> Result<Vector3<f64>, RuntimeError> {
        let vehicle = self.vehicle_name.clone();
        let t = match self.vehicle.wait_for("the vehicle's position", Duration::from_secs_f64(timeout_s), |t| t.local.is_some()).await {
            Ok(t) => t,
            Err(source @ (VehicleError::LinkLost | VehicleError::Closed)) => {
                let address = self.hub.addresses()[self.vehicle_link].to_string();
                return Err(RuntimeError::NoAutopilot { address, source });
            }
            Err(_) => {
                let t = self.vehicle.snapshot();
                let why = match (t.local_ned.is_some(), t.frame.is_some()) {
                    (true, false) => "it sends local positions but not its EKF origin (GPS_GLOBAL_ORIGIN), so where they start is unknown",
                    (false, true) => "it told its EKF origin but sends no LOCAL_POSITION_NED",
                    _ => "no LOCAL_POSITION_NED and no EKF origin (GPS_GLOBAL_ORIGIN) yet: has it a GPS fix?",
                };
                return Err(RuntimeError::NoPosition { vehicle, after_s: timeout_s, why });
            }
        };
        let at = t.position_m().unwrap_or_default();
        let start = self.scenario.vehicle(&self.vehicle_name).map(|v| v.start).unwrap_or_default();
        let distance_m = (at - start).norm();
        if distance_m > max_error_m || !distance_m.is_finite() {
            return Err(RuntimeError::FarFromStart { vehicle, at, start, distance_m, max_m: max_error_m });
        }
        let origin = t.frame.map(|f| fmt_point(f.origin_enu)).unwrap_or_default();
        tracing::info!(
            distance_m,
            "{vehicle} stands at {} in scenario coordinates ({distance_m:.2} m from its start {}; its EKF origin is at {origin})",
            fmt_point(at),
            fmt_point(start)
        );
        Ok(at)
    }

    /// The UGV's deck top (ENU), read from the telemetry of the UGV's autopilot on `link`.
    pub fn deck_from(&self, link: LinkId) -> Option<DeckSource> {
        let ugv = self.scenario.first_of_kind(VehicleKind::Ugv)?.clone();
        let index = self.scenario.vehicle_index(&ugv.name)?;
        let core = CoreConfig {
            system_id: Some(index as u8 + 1),
            holonomic_ugv: true,
            world_origin: self.scenario.origin,
            ..CoreConfig::default()
        };
        let watcher = Vehicle::spawn(&self.hub, link, core);
        let (tx, rx) = tokio::sync::watch::channel(None);
        let mut tel = watcher.telemetry();
        tokio::spawn(async move {
            let _keep = watcher;
            while tel.changed().await.is_ok() {
                let p = tel.borrow_and_update().position_m();
                let _ = tx.send(p.map(|p| Vector3::new(p.x, p.y, p.z + ugv.deck_height_m)));
            }
        });
        Some(rx)
    }

    /// Runs until `shutdown` resolves, logging link changes and, every
    /// `status_every_s`, a telemetry summary. Fails when the vehicle driver stops.
    pub async fn run_until(&self, shutdown: impl std::future::Future<Output = ()>, status_every_s: f64) -> Result<(), VehicleError> {
        let mut tel = self.vehicle.telemetry();
        let mut texts = self.vehicle.status_texts();
        let mut last_link = tel.borrow().link;
        let period = Duration::from_secs_f64(if status_every_s > 0.0 { status_every_s } else { 3600.0 });
        let mut tick = tokio::time::interval(period);
        tokio::pin!(shutdown);
        loop {
            tokio::select! {
                _ = &mut shutdown => return Ok(()),
                changed = tel.changed() => {
                    if changed.is_err() { return Err(VehicleError::Closed); }
                    let link = tel.borrow().link;
                    if link != last_link {
                        match link {
                            LinkState::Up => tracing::info!("autopilot link up"),
                            LinkState::Lost => tracing::warn!("autopilot link LOST"),
                            LinkState::Connecting => {}
                        }
                        last_link = link;
                    }
                }
                text = texts.recv() => {
                    if let Ok(t) = text { tracing::info!(severity = ?t.severity, "vehicle: {}", t.text); }
                }
                _ = tick.tick(), if status_every_s > 0.0 => {
                    tracing::info!("{}", summary(&self.vehicle.snapshot()));
                    for (i, a) in self.hub.addresses().iter().enumerate() {
                        if let Some(s) = self.hub.stats(i) {
                            tracing::debug!(link = i, %a, ?s, "link counters");
                        }
                    }
                }
            }
        }
    }
}

/// One line about the vehicle's state.
pub fn summary(t: &Telemetry) -> String {
    let pos = t.position_m().map(fmt_point).unwrap_or_else(|| "unknown".into());
    format!(
        "link {:?}, mode {}, {}, {:?}, position {pos} m, energy {}, valve {}",
        t.link,
        t.mode.unwrap_or("?"),
        if t.armed { "armed" } else { "disarmed" },
        t.landed,
        t.energy.map(|e| format!("{e:.1}")).unwrap_or_else(|| "?".into()),
        t.valve_deg.map(|v| format!("{v:.1} deg")).unwrap_or_else(|| "?".into()),
    )
}
