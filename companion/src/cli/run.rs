//! `companion run`: connect to the vehicle (and any other links), identify as its
//! onboard computer, record a tlog, route between links, and keep going until
//! interrupted. [`Companion`] is the run loop's state (vehicle handle + links);
//! coordination and the mission hook into it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use mavlink::dialects::ardupilotmega::MavMessage;
use world::Scenario;
use world::scenario::Override;

use crate::link::{Hub, HubBuilder, LinkAddress, LinkId};
use crate::primitives::{Executor, SafetyPolicy};
use crate::vehicle::{CoreConfig, LinkState, Telemetry, Vehicle};

/// The SITL's first vehicle port; vehicle i listens on BASE + 10 i.
pub const SITL_BASE_PORT: u16 = 5760;

/// Options shared by every subcommand that talks to a vehicle.
#[derive(Debug, Clone, Args)]
pub struct VehicleArgs {
    /// The vehicle's name in the scenario (e.g. uav, ugv).
    #[arg(long)]
    pub vehicle: String,
    /// Scenario file (default: the built-in valve_yard).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Override a scenario key, e.g. --set uav.max_speed=3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<Override>,
    /// The autopilot link (default: udpout:127.0.0.1:<5760 + 10 * vehicle index>, the SITL's port).
    #[arg(long)]
    pub connect: Option<LinkAddress>,
    /// SITL base port used for the default --connect.
    #[arg(long, default_value_t = SITL_BASE_PORT)]
    pub base_port: u16,
    /// More links (a GCS, a peer companion...), repeatable.
    #[arg(long = "link", value_name = "ADDR")]
    pub links: Vec<LinkAddress>,
    /// Route MAVLink between all links (so a GCS can watch the vehicle through us).
    #[arg(long)]
    pub forward: bool,
    /// Record every frame in and out to this .tlog file.
    #[arg(long)]
    pub tlog: Option<PathBuf>,
    /// The vehicle's MAVLink system id (default: its scenario index + 1, as the SITL numbers them).
    #[arg(long)]
    pub sysid: Option<u8>,
    /// Seconds to wait for the autopilot's heartbeat.
    #[arg(long, default_value_t = 30.0)]
    pub connect_timeout: f64,
}

/// `companion run` arguments.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Log a telemetry summary this often (seconds; 0 = never).
    #[arg(long, default_value_t = 5.0)]
    pub status_every: f64,
    #[command(flatten)]
    pub coordination: crate::coordination::CoordinationArgs,
    #[command(flatten)]
    pub mission: MissionArgs,
}

/// Taking part in a mission (on with `--peers` or `--goal`).
#[derive(Debug, Clone, Args)]
pub struct MissionArgs {
    /// Start the mission with this goal (`valve`): this agent broadcasts it. Without it the
    /// companion joins when a peer broadcasts the goal.
    #[arg(long, value_name = "GOAL")]
    pub goal: Option<String>,
    /// TÆMS mission file (default: the built-in valve mission).
    #[arg(long = "mission-file", value_name = "FILE")]
    pub mission_file: Option<PathBuf>,
    /// Design-to-Criteria criteria file (default: the cheapest plan).
    #[arg(long, value_name = "FILE")]
    pub criteria: Option<PathBuf>,
    /// Write this vehicle's mission report (schedules, track, phases, energy) as JSON.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Print mission progress as JSON lines on stdout.
    #[arg(long)]
    pub progress_json: bool,
    /// Give up on the mission after this many wall seconds.
    #[arg(long, value_name = "S", default_value_t = 900.0)]
    pub mission_timeout: f64,
    /// Where the UGV's autopilot is, for the UAV to follow its deck when landing on it
    /// (e.g. udpout:127.0.0.1:5770 against the SITL). Without it the UAV lands where the
    /// plan has the UGV.
    #[arg(long, value_name = "ADDR")]
    pub deck_from: Option<LinkAddress>,
}

/// A running companion: the scenario, the links and the vehicle.
pub struct Companion {
    pub scenario: Scenario,
    pub vehicle_name: String,
    pub hub: Hub,
    /// The autopilot's link.
    pub vehicle_link: LinkId,
    /// The `--link` links, in order.
    pub extra_links: Vec<LinkId>,
    pub vehicle: Vehicle,
    pub executor: Executor,
}

impl Companion {
    /// Loads the scenario, opens the links and starts the vehicle driver (must run inside tokio).
    pub fn start(args: &VehicleArgs) -> anyhow::Result<Companion> {
        let scenario = Scenario::load_or_builtin(args.scenario.as_deref(), &args.overrides).map_err(|e| super::BadInput(e.to_string()))?;
        let Some(index) = scenario.vehicle_index(&args.vehicle) else {
            let names: Vec<&str> = scenario.vehicles.iter().map(|v| v.name.as_str()).collect();
            return Err(super::BadInput(format!("no vehicle {:?} in scenario {:?} (it has: {})", args.vehicle, scenario.name, names.join(", "))).into());
        };
        let kind = scenario.vehicles[index].kind;
        let port = args.base_port as usize + 10 * index;
        let Ok(port) = u16::try_from(port) else { bail!("port {port} for vehicle {index} is out of range") };
        let connect = args.connect.clone().unwrap_or(LinkAddress::UdpOut { host: "127.0.0.1".into(), port });
        let mut hub = HubBuilder::new();
        let vehicle_link = hub.link(connect.clone());
        let extra_links = args.links.iter().map(|a| hub.link(a.clone())).collect();
        hub.forward(args.forward).tlog(args.tlog.clone());
        let hub = hub.start::<MavMessage>().context("starting the links")?;
        let sysid = args.sysid.unwrap_or(index as u8 + 1);
        let config = CoreConfig {
            system_id: Some(sysid),
            // Our SITL's UGV is holonomic (an extension of ArduPilot Rover).
            holonomic_ugv: kind == world::VehicleKind::Ugv,
            ..CoreConfig::default()
        };
        let vehicle = Vehicle::spawn(&hub, vehicle_link, config);
        tracing::info!(vehicle = %args.vehicle, sysid, %connect, "companion started");
        let executor = Executor::new(vehicle.clone(), SafetyPolicy::default());
        Ok(Companion { scenario, vehicle_name: args.vehicle.clone(), hub, vehicle_link, extra_links, vehicle, executor })
    }

    /// Waits for the autopilot, with a clear error when it does not answer.
    pub async fn wait_connected(&self, timeout_s: f64) -> anyhow::Result<()> {
        let addr = &self.hub.addresses()[self.vehicle_link];
        self.vehicle
            .wait_connected(Duration::from_secs_f64(timeout_s))
            .await
            .with_context(|| format!("no autopilot on {addr} (is the SITL or the vehicle running?)"))?;
        Ok(())
    }

    /// Runs until `shutdown` resolves, logging link changes and, every
    /// `status_every_s`, a telemetry summary.
    pub async fn run_until(&self, shutdown: impl std::future::Future<Output = ()>, status_every_s: f64) -> anyhow::Result<()> {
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
                    if changed.is_err() { bail!("the vehicle driver stopped"); }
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
                    let t = self.vehicle.snapshot();
                    tracing::info!("{}", summary(&t));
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
    let pos = t.position_m().map(|p| format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)).unwrap_or_else(|| "unknown".into());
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

/// Resolves on Ctrl-C or SIGTERM.
pub async fn interrupted() {
    #[cfg(unix)]
    {
        let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(s) => s,
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                return;
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

async fn run_async(args: RunArgs) -> anyhow::Result<()> {
    let mut vehicle_args = args.vehicle.clone();
    let deck_link = args.mission.deck_from.clone();
    if let Some(d) = &deck_link {
        vehicle_args.links.push(d.clone());
    }
    let companion = Companion::start(&vehicle_args)?;
    companion.wait_connected(args.vehicle.connect_timeout).await?;
    tracing::info!("{}", summary(&companion.vehicle.snapshot()));
    // A fixed coordination port joins the mission too: such a companion waits
    // for its peers' heartbeats (through a router, say) instead of naming them.
    if !args.coordination.peers.is_empty() || args.mission.goal.is_some() || args.coordination.bind.port() != 0 {
        let outcome = run_mission(&companion, &args).await;
        // Let the hub flush the tlog.
        tokio::time::sleep(Duration::from_millis(100)).await;
        return outcome;
    }
    let stop = async {
        match args.duration {
            Some(s) => {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs_f64(s)) => {}
                    _ = interrupted() => {}
                }
            }
            None => interrupted().await,
        }
    };
    companion.run_until(stop, args.status_every).await?;
    // Let the hub flush the tlog.
    tokio::time::sleep(Duration::from_millis(50)).await;
    Ok(())
}

/// The mission part of `companion run`: coordinate over the peer link, then fly.
async fn run_mission(companion: &Companion, args: &RunArgs) -> anyhow::Result<()> {
    use crate::mission;
    if let Some(goal) = &args.mission.goal {
        if goal != "valve" {
            return Err(super::BadInput(format!("unknown goal {goal:?}: this companion knows the `valve` mission")).into());
        }
    }
    let tree = mission::load_mission(args.mission.mission_file.as_deref()).map_err(|e| super::BadInput(e.to_string()))?;
    let criteria = mission::load_criteria(args.mission.criteria.as_deref()).map_err(|e| super::BadInput(e.to_string()))?;
    let sysid = args.vehicle.sysid.unwrap_or(companion.scenario.vehicle_index(&companion.vehicle_name).unwrap_or(0) as u8 + 1);
    let link = crate::coordination::start_link(&args.coordination, &companion.vehicle_name, sysid).await.context("starting the coordination link")?;
    let deck = deck_source(companion, args);
    let options = mission::run::MissionRunOptions {
        initiator: args.mission.goal.is_some(),
        report: args.mission.report.clone(),
        progress_json: args.mission.progress_json,
        timeout_s: args.mission.mission_timeout,
    };
    let stop = interrupted();
    tokio::select! {
        r = mission::run::run_mission(companion, link, tree, criteria, deck, options) => {
            let report = r?;
            tracing::info!(completed = report.completed, energy = ?report.measured_energy, "mission part done");
            Ok(())
        }
        _ = stop => {
            let _ = companion.vehicle.action().hold().await;
            bail!("interrupted; the vehicle holds")
        }
    }
}

/// The UGV's deck top (ENU), from the `--deck-from` link's telemetry.
fn deck_source(companion: &Companion, args: &RunArgs) -> Option<crate::primitives::DeckSource> {
    args.mission.deck_from.as_ref()?;
    let link = *companion.extra_links.last()?;
    let ugv = companion.scenario.first_of_kind(world::VehicleKind::Ugv)?.clone();
    let index = companion.scenario.vehicle_index(&ugv.name)?;
    let watcher = Vehicle::spawn(&companion.hub, link, CoreConfig { system_id: Some(index as u8 + 1), holonomic_ugv: true, ..CoreConfig::default() });
    let (tx, rx) = tokio::sync::watch::channel(None);
    let mut tel = watcher.telemetry();
    tokio::spawn(async move {
        let _keep = watcher;
        while tel.changed().await.is_ok() {
            let p = tel.borrow_and_update().position_m();
            let _ = tx.send(p.map(|p| nalgebra::Vector3::new(p.x, p.y, p.z + ugv.deck_height_m)));
        }
    });
    Some(rx)
}

/// Entry point of `companion run`.
pub fn main(args: RunArgs) -> ExitCode {
    super::run_async_main(run_async(args))
}
