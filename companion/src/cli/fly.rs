//! `companion fly`: plan a path with the world's planner to a point and execute
//! it (take off first and optionally land for the UAV; drive for the UGV).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::Vector3;
use world::{PlanOptions, RobotKind, VehicleKind, World};

use super::run::VehicleArgs;
use crate::primitives::{Primitive, PrimitiveHandle};
use crate::runtime::summary;
use crate::vehicle::LandedState;

/// `companion fly` arguments.
#[derive(Debug, Clone, Args)]
pub struct FlyArgs {
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    /// Goal, local ENU metres: X,Y,Z (Z ignored for the UGV).
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub to: Vector3<f64>,
    /// Take-off altitude for the UAV if it is on the ground (default: the goal's height, at least 1.5 m).
    #[arg(long)]
    pub altitude: Option<f64>,
    /// Land at the goal (UAV).
    #[arg(long)]
    pub land: bool,
    /// Planner name (default: the world's default planner).
    #[arg(long)]
    pub planner: Option<String>,
    /// Planner seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Extra clearance from obstacles, metres.
    #[arg(long, default_value_t = 0.2)]
    pub clearance: f64,
}

/// Parses `X,Y,Z`.
pub fn parse_point(s: &str) -> Result<Vector3<f64>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z in metres, got {s:?}"));
    }
    let mut v = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p.parse::<f64>().map_err(|_| format!("{p:?} in {s:?} is not a number"))?;
        if !v[i].is_finite() {
            return Err(format!("{p:?} in {s:?} is not finite"));
        }
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// Plans from `from` to `to` for `kind`.
pub fn plan(world: &World, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>, args: &FlyArgs) -> anyhow::Result<Vec<Vector3<f64>>> {
    let options = PlanOptions {
        planner: args.planner.clone(),
        seed: args.seed,
        clearance_m: args.clearance,
        budget: Duration::from_millis(500),
        ..PlanOptions::default()
    };
    let path = world::plan_path(world, kind, from, to, &options)
        .with_context(|| format!("planning from ({:.2}, {:.2}, {:.2}) to ({:.2}, {:.2}, {:.2})", from.x, from.y, from.z, to.x, to.y, to.z))?;
    tracing::info!(planner = %path.planner, length_m = path.length_m, waypoints = path.waypoints.len(), ms = path.planning_ms, "path planned");
    Ok(path.waypoints)
}

/// Runs a primitive and logs its progress.
async fn run_logged(handle: PrimitiveHandle, name: &str) -> anyhow::Result<()> {
    let mut progress = handle.progress();
    let logger = tokio::spawn(async move {
        let mut last = -10.0;
        while progress.changed().await.is_ok() {
            let p = progress.borrow().clone();
            if p.percent - last >= 10.0 || p.percent >= 100.0 {
                tracing::info!(percent = p.percent.round(), phase = p.phase, "progress");
                last = p.percent;
            }
        }
    });
    let r = handle.finish().await;
    logger.abort();
    let report = r.with_context(|| format!("{name} failed"))?;
    tracing::info!(duration_s = report.duration_s, "{name} done");
    Ok(())
}

async fn fly_async(args: FlyArgs) -> anyhow::Result<()> {
    let companion = args.vehicle.start_companion()?;
    let here = args.vehicle.connect(&companion).await?;
    let scenario = &companion.scenario;
    let me = scenario.vehicle(&companion.vehicle_name).context("vehicle vanished from the scenario")?;
    let world = World::new(scenario);
    let vehicle = &companion.vehicle;
    let t = vehicle.snapshot();
    let ex = &companion.executor;
    match me.kind {
        VehicleKind::Multicopter => {
            let mut start = here;
            if t.landed != LandedState::InAir && here.z < 0.3 {
                let altitude_m = args.altitude.unwrap_or(args.to.z.max(1.5));
                start = Vector3::new(here.x, here.y, altitude_m);
                if !world.point_valid(world.robot(RobotKind::Uav)?, start, args.clearance) {
                    bail!("cannot take off here to {altitude_m:.1} m: something is above the UAV");
                }
                run_logged(ex.start(Primitive::TakeOff { altitude_m }), "take-off").await?;
                start = vehicle.snapshot().position_m().unwrap_or(start);
            }
            let path = plan(&world, RobotKind::Uav, start, args.to, &args)?;
            run_logged(ex.start(Primitive::FlyPath { path }), "flying the path").await?;
            if args.land {
                run_logged(ex.start(Primitive::Land), "landing").await?;
            }
        }
        VehicleKind::Ugv => {
            let goal = Vector3::new(args.to.x, args.to.y, 0.0);
            let path = plan(&world, RobotKind::Ugv, Vector3::new(here.x, here.y, 0.0), goal, &args)?;
            run_logged(ex.start(Primitive::DrivePath { path }), "driving the path").await?;
            // Stay put at the goal.
            vehicle.action().hold().await.context("holding at the goal")?;
        }
    }
    let t = vehicle.snapshot();
    let end = t.position_m().unwrap_or_default();
    let miss = if me.kind == VehicleKind::Ugv { (end.xy() - args.to.xy()).norm() } else { (end - args.to).norm() };
    println!("{}", summary(&t));
    println!("reached within {miss:.2} m of ({:.2}, {:.2}, {:.2})", args.to.x, args.to.y, args.to.z);
    // Give the hub a moment to send the last frames and flush the tlog.
    tokio::time::sleep(Duration::from_millis(100)).await;
    Ok(())
}

/// Entry point of `companion fly`.
pub fn main(args: FlyArgs) -> ExitCode {
    super::run_async_main(fly_async(args))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_parse_and_bad_ones_say_why() {
        assert_eq!(parse_point("1,2.5,-3").unwrap(), Vector3::new(1.0, 2.5, -3.0));
        assert!(parse_point("1,2").unwrap_err().contains("X,Y,Z"));
        assert!(parse_point("1,x,3").unwrap_err().contains("not a number"));
        assert!(parse_point("1,inf,3").is_err());
    }
}
