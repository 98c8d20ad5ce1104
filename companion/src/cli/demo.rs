//! `companion demo`: the main job. The SITL and one companion per vehicle as
//! separate processes over loopback MAVLink; they coordinate, fly the plan, and
//! the demo writes the summary and the plots.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use world::scenario::Override;
use world::Scenario;

use crate::fleet;
use crate::mission::{self, demo, geometry, plan};

/// `companion demo` arguments.
#[derive(Debug, Clone, Args)]
pub struct DemoArgs {
    /// Scenario file (default: the built-in valve_yard). A fleet (anything but one UAV, one
    /// UGV and one valve, e.g. world/scenarios/fleet_yard.toml) is planned as a fleet and
    /// every valve is turned.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Override a scenario key, e.g. --set uav.energy_per_m_carrying=20 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<Override>,
    /// Folder for summary.json, the plots (trajectories.svg, map.svg, schedule.svg),
    /// replay.html, one .tlog per vehicle, the logs, and for a fleet the generated
    /// mission every companion ran (mission.toml).
    #[arg(long, value_name = "DIR", default_value = "demo-out")]
    pub out: PathBuf,
    /// Simulated seconds per wall second.
    #[arg(long, value_name = "N", default_value_t = 10.0)]
    pub speedup: f64,
    /// The SITL's first vehicle port (vehicle i on BASE + 10 i).
    #[arg(long, value_name = "PORT", default_value_t = 5760)]
    pub base_port: u16,
    /// The first companion's coordination port (companion i on PORT + i).
    #[arg(long, value_name = "PORT", default_value_t = 14600)]
    pub coord_port: u16,
    /// Give up after this many wall seconds.
    #[arg(long, value_name = "S", default_value_t = 600.0)]
    pub timeout: f64,
    /// The sitl binary (default: the one beside this program).
    #[arg(long, value_name = "FILE")]
    pub sitl: Option<PathBuf>,
    /// A fault for the SITL to inject mid-mission (repeatable), in its `--fault` syntax:
    /// KIND:VEHICLE@T[+DURATION][=VALUE], T in simulated seconds since the SITL started, e.g.
    /// drive:ugv@60 (the UGV's drive fails), grip:uav@0 (the gripper refuses), battery:uav@30=3
    /// (drains 3x faster), gps:uav@40+10 (no GPS for 10 s), link:ugv@50+8 (the companion's
    /// link to its autopilot drops for 8 s). See `sitl --help`. Faults, replans and the
    /// outcome are printed as they happen and written to summary.json.
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<String>,
    /// An autopilot parameter the SITL boots with (repeatable), e.g. BATT_FS_LOW_ACT=2.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Kill a vehicle's companion process (SIGKILL) at a simulated time, e.g. ugv@60
    /// (repeatable): the others go on without it where they can.
    #[arg(long = "kill-companion", value_name = "VEHICLE@T", value_parser = parse_kill)]
    pub kills: Vec<(String, f64)>,
}

/// `VEHICLE@T` of --kill-companion.
fn parse_kill(s: &str) -> Result<(String, f64), String> {
    let (name, t) = s.split_once('@').ok_or_else(|| format!("{s:?}: expected VEHICLE@SECONDS, e.g. ugv@60"))?;
    let t: f64 = t.parse().map_err(|_| format!("{s:?}: {t:?} is not a number of seconds"))?;
    if name.is_empty() || !(t >= 0.0 && t.is_finite()) {
        return Err(format!("{s:?}: expected VEHICLE@SECONDS with SECONDS >= 0"));
    }
    Ok((name.to_string(), t))
}

/// A fleet's plan (printed as `companion plan` prints it), as the demo's plan for the
/// pictures, and its generated mission.
fn plan_fleet(scenario: &Scenario, criteria: &taems::dtc::Criteria) -> anyhow::Result<(plan::MissionPlan, String)> {
    let r = fleet::plan::plan_fleet(scenario, criteria, &geometry::default_plan_options(), fleet::plan::DEFAULT_SEARCH_TIME)?;
    print!("{}", fleet::plan::to_text(&r));
    let p = plan::MissionPlan { report: r.agreed, paths: r.paths, impossible: Vec::new() };
    Ok((p, r.mission))
}

/// Entry point of `companion demo`: 0 when every valve was turned without a
/// collision, 2 on bad input (nothing is written then), 1 otherwise.
pub fn main(args: DemoArgs) -> ExitCode {
    super::init_tracing_or("error");
    let prepared = (|| -> anyhow::Result<_> {
        let scenario = Scenario::load_or_builtin(args.scenario.as_deref(), &args.overrides)?;
        let criteria = mission::load_criteria(None)?;
        if fleet::is_fleet(&scenario) {
            let (p, mission) = plan_fleet(&scenario, &criteria)?;
            return Ok((scenario, p, Some((mission, super::run::FLEET_GOAL.to_string()))));
        }
        let tree = mission::load_mission(None)?;
        let p = plan::plan(&scenario, &tree, &criteria, &geometry::default_plan_options())?;
        Ok((scenario, p, None))
    })();
    let (scenario, p, fleet_mission) = match prepared {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if !(args.speedup > 0.0 && args.speedup.is_finite()) {
        eprintln!("error: --speedup must be a positive number");
        return ExitCode::from(2);
    }
    if fleet_mission.is_none() {
        println!("plan: {} (planned cost {:.1}, {:.1} s)", plan::describe_alternative(&p.report.alternative), p.report.cost, p.report.duration);
    }
    let cfg = demo::DemoConfig {
        scenario: args.scenario.clone(),
        overrides: args.overrides.clone(),
        out: args.out.clone(),
        speedup: args.speedup,
        base_port: args.base_port,
        coord_port: args.coord_port,
        timeout_s: args.timeout,
        sitl: args.sitl.clone(),
        faults: args.faults.clone(),
        params: args.params.clone(),
        kills: args.kills.clone(),
        mission: fleet_mission,
    };
    if let Some((name, _)) = args.kills.iter().find(|(n, _)| scenario.vehicle(n).is_none()) {
        eprintln!("error: --kill-companion {name}: no vehicle of that name in the scenario");
        return ExitCode::from(2);
    }
    match demo::run_demo(&cfg, &scenario, &p) {
        Ok(s) => {
            println!("chosen plan: {}", plan::describe_alternative(&s.alternative));
            if s.final_alternative != s.alternative {
                println!("after replanning: {}", plan::describe_alternative(&s.final_alternative));
            }
            println!("planned cost {:.1}; measured energy {}", s.planned_cost, s.measured_energy.iter().map(|(v, e)| format!("{v} {e:.1}")).collect::<Vec<_>>().join(", "));
            let measured: f64 = s.measured_energy.values().sum();
            println!("planned vs measured energy: {:.1} vs {:.1} ({:+.1}%)", s.planned_cost, measured, 100.0 * (measured - s.planned_cost) / s.planned_cost.max(1e-9));
            println!("mission time {:.1} s (planned {:.1} s), wall {:.1} s", s.mission_time_s, s.planned_duration_s, s.wall_time_s);
            if s.valves.len() > 1 {
                for v in &s.valves {
                    let by = v.turned_by.as_ref().map(|b| format!(" by {b}")).unwrap_or_default();
                    println!("valve {}: {}{by} ({:.0} deg)", v.name, if v.turned { "turned" } else { "NOT turned" }, v.angle_deg);
                }
                println!("every valve turned: {}; collisions: {}", if s.valve_turned { "yes" } else { "NO" }, s.collisions);
            } else {
                println!("valve turned: {} ({:.0} deg); collisions: {}", if s.valve_turned { "yes" } else { "NO" }, s.valve_deg, s.collisions);
            }
            if !s.faults.injected.is_empty() || !s.replans.is_empty() {
                println!("faults injected {}, detected {}, replans {}; outcome: {}", s.faults.injected.len(), s.faults.detected.len(), s.replans.len(), s.outcome);
            }
            for (v, how) in s.companions.iter().filter(|(_, h)| *h != "completed") {
                println!("{v}'s companion: {how}");
            }
            println!("wrote {}", args.out.display());
            if s.valve_turned && s.collisions == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
