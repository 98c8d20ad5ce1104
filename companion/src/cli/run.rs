//! `companion run`: connect to the vehicle (and any other links), identify as its
//! onboard computer, record a tlog, route between links, and keep going until
//! interrupted; with `--peers` or `--goal`, take part in the mission. The work is
//! done by [`crate::runtime`] and [`crate::mission`]; this file maps arguments to them.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::Vector3;
use world::Scenario;
use world::scenario::Override;

use crate::link::LinkAddress;
use crate::{fleet, mission};
use crate::runtime::{Companion, CompanionConfig, RuntimeError, SITL_BASE_PORT, summary};

/// The goal of a fleet's mission: every valve of the scenario turned.
pub const FLEET_GOAL: &str = "valves";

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
    /// The autopilot link: tcp:HOST:PORT (connect, like tcpout:), tcpin:HOST:PORT (listen),
    /// udp:HOST:PORT or udpin:HOST:PORT (listen), udpout:HOST:PORT (send to), or a serial port
    /// as /dev/ttyACM0[:BAUD], /dev/ttyACM0,BAUD, serial:DEVICE:BAUD or COM3[:BAUD] (baud 115200
    /// by default). Default: udpout:127.0.0.1:<5760 + 10 * vehicle index>, the SITL's port.
    #[arg(long, value_name = "ADDR")]
    pub connect: Option<LinkAddress>,
    /// SITL base port used for the default --connect.
    #[arg(long, default_value_t = SITL_BASE_PORT)]
    pub base_port: u16,
    /// More links (a GCS, a peer companion...), in the forms of --connect; repeatable.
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
    /// Seconds to wait for the autopilot's heartbeat, and then as long for its position
    /// (which needs its EKF origin, GPS_GLOBAL_ORIGIN).
    #[arg(long, default_value_t = 30.0)]
    pub connect_timeout: f64,
    /// Refuse to start when the vehicle stands farther than this from its scenario start (metres).
    #[arg(long, value_name = "M", default_value_t = 5.0)]
    pub max_start_error: f64,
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
    /// Start the mission with this goal: this agent broadcasts it. The paper's mission
    /// (one UAV, one UGV, one valve) has the goal `valve`; a fleet's (any other scenario,
    /// or a mission file from `companion plan --emit-mission`) has `valves`, every valve
    /// turned. Without it the companion joins when a peer broadcasts the goal.
    #[arg(long, value_name = "GOAL")]
    pub goal: Option<String>,
    /// TÆMS mission file (default: the built-in valve mission, or for a fleet scenario the
    /// mission `companion plan --emit-mission` would write; give every companion the same file).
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
    /// (e.g. udpout:127.0.0.1:5770 against the SITL; the forms of --connect). Without it the UAV follows
    /// the deck by the state the UGV's companion publishes on the coordination link.
    #[arg(long, value_name = "ADDR")]
    pub deck_from: Option<LinkAddress>,
}

impl VehicleArgs {
    /// Waits for the autopilot, then for its position, and refuses a vehicle that is
    /// farther than `--max-start-error` from its scenario start. Returns the position.
    pub async fn connect(&self, companion: &Companion) -> anyhow::Result<Vector3<f64>> {
        companion.wait_connected(self.connect_timeout).await?;
        Ok(companion.check_start_position(self.connect_timeout, self.max_start_error).await?)
    }

    /// Loads the scenario and starts the companion runtime: a bad scenario or an
    /// unknown vehicle name is the user's input (exit 2).
    pub fn start_companion(&self) -> anyhow::Result<Companion> {
        self.start_companion_on(self.load_scenario()?)
    }

    /// The scenario (a bad one is the user's input).
    pub fn load_scenario(&self) -> anyhow::Result<Scenario> {
        Ok(Scenario::load_or_builtin(self.scenario.as_deref(), &self.overrides).map_err(|e| super::BadInput(e.to_string()))?)
    }

    /// Starts the companion runtime on `scenario`: an unknown vehicle name is the user's input.
    pub fn start_companion_on(&self, scenario: Scenario) -> anyhow::Result<Companion> {
        if self.max_start_error.is_nan() || self.max_start_error < 0.0 {
            return Err(super::BadInput(format!("--max-start-error must be a distance in metres, 0 or more (got {})", self.max_start_error)).into());
        }
        let config = CompanionConfig {
            scenario,
            vehicle: self.vehicle.clone(),
            connect: self.connect.clone(),
            base_port: self.base_port,
            links: self.links.clone(),
            forward: self.forward,
            tlog: self.tlog.clone(),
            sysid: self.sysid,
        };
        match Companion::start(config) {
            Ok(c) => Ok(c),
            Err(e @ RuntimeError::NoVehicle { .. }) => Err(super::BadInput(e.to_string()).into()),
            Err(e) => Err(e.into()),
        }
    }
}

async fn run_async(args: RunArgs) -> anyhow::Result<()> {
    let mut vehicle_args = args.vehicle.clone();
    let deck_link = args.mission.deck_from.clone();
    if let Some(d) = &deck_link {
        vehicle_args.links.push(d.clone());
    }
    let scenario = vehicle_args.load_scenario()?;
    // A fixed coordination port joins the mission too: such a companion waits
    // for its peers' heartbeats (through a router, say) instead of naming them.
    let joins = !args.coordination.peers.is_empty() || args.mission.goal.is_some() || args.coordination.bind.port() != 0;
    // The mission is the user's input: refused before anything starts.
    let mission = if joins { Some(prepare_mission(&scenario, &args)?) } else { None };
    let companion = vehicle_args.start_companion_on(scenario)?;
    vehicle_args.connect(&companion).await?;
    tracing::info!("{}", summary(&companion.vehicle.snapshot()));
    if let Some(mission) = mission {
        let outcome = run_mission(&companion, &args, mission).await;
        // Let the hub flush the tlog.
        tokio::time::sleep(Duration::from_millis(100)).await;
        return outcome;
    }
    let stop = async {
        match args.duration {
            Some(s) => {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs_f64(s)) => {}
                    _ = super::interrupted() => {}
                }
            }
            None => super::interrupted().await,
        }
    };
    companion.run_until(stop, args.status_every).await?;
    // Let the hub flush the tlog.
    tokio::time::sleep(Duration::from_millis(50)).await;
    Ok(())
}

/// A fleet's mission generated here, as `companion plan --emit-mission` would write it.
fn generated_fleet_mission(scenario: &Scenario) -> anyhow::Result<taems::Tree> {
    let bad = |e: &dyn std::fmt::Display| anyhow::Error::from(super::BadInput(e.to_string()));
    let generated = fleet::plan::fleet_mission(scenario, &mission::geometry::default_plan_options(), fleet::plan::DEFAULT_SEARCH_TIME).map_err(|e| bad(&e))?;
    if !generated.proven {
        tracing::warn!("the fleet plan was not proven least within the search time, so another companion may generate another mission: give every companion the same --mission-file (companion plan --emit-mission FILE)");
    }
    tracing::info!(energy = generated.energy, "generated the fleet mission");
    taems::format::parse_toml("the generated fleet mission", &generated.toml).map_err(|e| bad(&e))
}

/// The mission a companion takes part in, checked: its tree, whether it is a fleet's, its criteria.
struct Mission {
    tree: taems::Tree,
    is_fleet: bool,
    criteria: taems::dtc::Criteria,
}

/// The mission this companion takes part in: the given file, a fleet's generated mission
/// (a scenario with other than one UAV, one UGV and one valve), or the paper's; refused
/// (before anything is generated) for a goal it does not have.
fn prepare_mission(scenario: &Scenario, args: &RunArgs) -> anyhow::Result<Mission> {
    let generate = args.mission.mission_file.is_none() && fleet::is_fleet(scenario);
    let given = if generate { None } else { Some(mission::load_mission(args.mission.mission_file.as_deref()).map_err(|e| super::BadInput(e.to_string()))?) };
    let is_fleet = given.as_ref().is_none_or(|t| t.label(t.root) == fleet::tree::ROOT);
    let known = if is_fleet { FLEET_GOAL } else { "valve" };
    if let Some(goal) = args.mission.goal.as_deref().filter(|g| *g != known) {
        return Err(super::BadInput(format!("unknown goal {goal:?}: this mission's goal is `{known}`")).into());
    }
    let criteria = mission::load_criteria(args.mission.criteria.as_deref()).map_err(|e| super::BadInput(e.to_string()))?;
    let tree = match given {
        Some(t) => t,
        None => generated_fleet_mission(scenario)?,
    };
    Ok(Mission { tree, is_fleet, criteria })
}

/// The mission part of `companion run`: coordinate over the peer link, then fly.
async fn run_mission(companion: &Companion, args: &RunArgs, mission: Mission) -> anyhow::Result<()> {
    let Mission { tree, is_fleet, criteria } = mission;
    let link = crate::coordination::start_link(&args.coordination, &companion.vehicle_name, companion.sysid).await.context("starting the coordination link")?;
    // `--deck-from` is the last extra link (run_async appends it).
    let deck = args.mission.deck_from.as_ref().and_then(|_| companion.deck_from(*companion.extra_links.last()?));
    let options = mission::run::MissionRunOptions {
        initiator: args.mission.goal.is_some(),
        report: args.mission.report.clone(),
        progress_json: args.mission.progress_json,
        timeout_s: args.mission.mission_timeout,
    };
    let stop = super::interrupted();
    let run = async {
        if is_fleet {
            if deck.is_some() {
                tracing::warn!("--deck-from is for the paper's mission: a fleet's UAV follows each job's UGV by the state its companion publishes");
            }
            fleet::execute::run_fleet_mission(companion, link, tree, criteria, options).await
        } else {
            mission::run::run_mission(companion, link, tree, criteria, deck, options).await
        }
    };
    tokio::select! {
        r = run => {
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

/// Entry point of `companion run`.
pub fn main(args: RunArgs) -> ExitCode {
    super::run_async_main(run_async(args))
}
