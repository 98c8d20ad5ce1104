//! The companion against the real SITL over loopback UDP: flying, driving, the
//! deck ride and carry, the valve, a lossy link, link loss and refusals.
//! Every outcome is checked from the autopilot's telemetry and the SITL's summary.

use std::time::Duration;

use companion::primitives::{Executor, Primitive, PrimitiveError};
use companion::vehicle::{LandedState, LinkState, Telemetry, Vehicle, VehicleError};
use companion::runtime::Companion;
use mission_tests::companion_support::{LossyRelay, connected};
use mission_tests::sitl::Sitl;
use nalgebra::Vector3;
use tokio::sync::watch;
use world::{Obstacle, PlanOptions, RobotKind, Scenario, Shape, World};

/// Every test is bounded in wall time.
const TEST_BUDGET: Duration = Duration::from_secs(240);

fn plan(kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>) -> Vec<Vector3<f64>> {
    plan_in(&Scenario::builtin(), kind, from, to)
}

fn plan_in(scenario: &Scenario, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>) -> Vec<Vector3<f64>> {
    let world = World::new(scenario);
    let opts = PlanOptions { clearance_m: 0.2, ..PlanOptions::default() };
    world::plan_path(&world, kind, from, to, &opts).expect("a path exists").waypoints
}

fn straight_line_blocked(kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>) -> bool {
    let world = World::new(&Scenario::builtin());
    !world.segment_valid(world.robot(kind).expect("robot"), from, to, 0.0)
}

fn pos(v: &Vehicle) -> Vector3<f64> {
    v.snapshot().position_m().expect("position")
}

fn horizontal(a: Vector3<f64>, b: Vector3<f64>) -> f64 {
    (a.xy() - b.xy()).norm()
}

async fn run(ex: &Executor, p: Primitive) {
    let name = p.name();
    if let Err(e) = ex.run(p).await {
        panic!("{name} failed: {e}");
    }
}

fn assert_no_crash(summary: &serde_json::Value) {
    assert_eq!(summary["collisions"], 0, "summary: {summary}");
    for (name, v) in summary["vehicles"].as_object().expect("vehicles") {
        assert_eq!(v["crashed"], false, "{name} crashed: {summary}");
    }
}

/// Take off, fly a planned path around crates_a, land: checked from telemetry.
async fn fly_around_and_land(c: &Companion) {
    let goal = Vector3::new(12.0, 10.0, 2.0);
    run(&c.executor, Primitive::TakeOff { altitude_m: 2.0 }).await;
    let start = pos(&c.vehicle);
    assert!((start.z - 2.0).abs() < 0.35, "took off to {start:?}");
    assert!(straight_line_blocked(RobotKind::Uav, start, goal), "the test path must need planning");
    let path = plan(RobotKind::Uav, start, goal);
    run(&c.executor, Primitive::FlyPath { path }).await;
    let here = pos(&c.vehicle);
    assert!((here - goal).norm() < 0.5, "ended at {here:?}, goal {goal:?}");
    run(&c.executor, Primitive::Land).await;
    let t = c.vehicle.snapshot();
    assert_eq!(t.landed, LandedState::OnGround);
    let p = t.position_m().unwrap();
    assert!(horizontal(p, goal) < 0.6 && p.z < 0.15, "landed at {p:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uav_flies_a_planned_path_around_obstacles_and_lands_and_the_tlog_decodes() {
    tokio::time::timeout(TEST_BUDGET, async {
        let sitl = Sitl::start(16000, 10.0, &[]);
        let dir = std::env::temp_dir().join(format!("companion-tlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tlog = dir.join("fly.tlog");
        {
            let c = connected(sitl.port(0), "uav", 1, Some(&tlog)).await;
            fly_around_and_land(&c).await;
            assert!(c.vehicle.snapshot().energy.unwrap_or(0.0) > 0.0, "energy is reported");
            tokio::time::sleep(Duration::from_millis(700)).await; // the hub flushes the tlog
        }
        let summary = sitl.stop_and_summarise();
        assert_no_crash(&summary);
        // pymavlink reads our tlog: our heartbeats and setpoints, the autopilot's telemetry.
        let dump = mission_tests::workspace_root().join(".venv/bin/mavlogdump.py");
        let out = std::process::Command::new(mission_tests::python())
            .arg(&dump)
            .args(["--types", "HEARTBEAT,SET_POSITION_TARGET_LOCAL_NED,LOCAL_POSITION_NED"])
            .arg(&tlog)
            .output()
            .expect("mavlogdump runs");
        assert!(out.status.success(), "mavlogdump failed: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("ONBOARD_CONTROLLER") || text.contains("type : 18"), "our heartbeat is in the log");
        assert!(text.matches("SET_POSITION_TARGET_LOCAL_NED").count() > 20, "setpoints are in the log");
        assert!(text.matches("LOCAL_POSITION_NED").count() > 50, "telemetry is in the log");
        std::fs::remove_dir_all(&dir).ok();
    })
    .await
    .expect("bounded");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ugv_drives_a_planned_path() {
    tokio::time::timeout(TEST_BUDGET, async {
        let sitl = Sitl::start(16100, 10.0, &[]);
        let c = connected(sitl.port(1), "ugv", 2, None).await;
        let start = pos(&c.vehicle);
        let goal = Vector3::new(10.0, 20.0, 0.0);
        assert!(straight_line_blocked(RobotKind::Ugv, Vector3::new(start.x, start.y, 0.0), goal));
        // The UAV stays parked beside the UGV's start, in its way: a body the SITL
        // collides with, so the path goes around it.
        let mut yard = Scenario::builtin();
        let uav = yard.vehicles.iter().find(|v| v.name == "uav").expect("the uav").clone();
        let up = Vector3::z() * (2.0 * uav.radius);
        yard.obstacles.push(Obstacle { name: "parked uav".into(), shape: Shape::Cylinder { from: uav.start, to: uav.start + up, radius: uav.radius }, hidden: false });
        let path = plan_in(&yard, RobotKind::Ugv, Vector3::new(start.x, start.y, 0.0), goal);
        run(&c.executor, Primitive::DrivePath { path }).await;
        let here = pos(&c.vehicle);
        // It parks on the path's end (the next motion was planned from there).
        assert!(horizontal(here, goal) < 0.1, "ended at {here:?}");
        c.vehicle.action().hold().await.unwrap();
        drop(c);
        assert_no_crash(&sitl.stop_and_summarise());
    })
    .await
    .expect("bounded");
}

/// The top of the UGV's deck, from the UGV's own telemetry.
fn deck_source(ugv: &Vehicle, deck_height_m: f64) -> watch::Receiver<Option<Vector3<f64>>> {
    let (tx, rx) = watch::channel(ugv.snapshot().position_m().map(|p| Vector3::new(p.x, p.y, deck_height_m)));
    let mut tel = ugv.telemetry();
    tokio::spawn(async move {
        while tel.changed().await.is_ok() {
            let p = tel.borrow().position_m();
            if tx.send(p.map(|p| Vector3::new(p.x, p.y, p.z + deck_height_m))).is_err() {
                return;
            }
        }
    });
    rx
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uav_lands_on_the_moved_ugv_rides_perches_lifts_it_over_the_pipeline_and_releases() {
    tokio::time::timeout(TEST_BUDGET, async {
        let scenario = Scenario::builtin();
        let ugv_spec = scenario.vehicle("ugv").unwrap().clone();
        let uav_spec = scenario.vehicle("uav").unwrap().clone();
        let sitl = Sitl::start(16200, 10.0, &[]);
        let uav = connected(sitl.port(0), "uav", 1, None).await;
        let ugv = connected(sitl.port(1), "ugv", 2, None).await;
        // The UGV moves away from where the UAV last saw it.
        let moved = Vector3::new(6.0, 4.5, 0.0);
        run(&ugv.executor, Primitive::DrivePath { path: plan(RobotKind::Ugv, pos(&ugv.vehicle), moved) }).await;
        ugv.vehicle.action().hold().await.unwrap();
        run(&uav.executor, Primitive::TakeOff { altitude_m: 2.0 }).await;
        let deck = deck_source(&ugv.vehicle, ugv_spec.deck_height_m);
        run(&uav.executor, Primitive::LandOnDeck { deck: deck.clone(), ugv_radius_m: ugv_spec.radius }).await;
        let (a, g) = (pos(&uav.vehicle), pos(&ugv.vehicle));
        assert!(horizontal(a, g) < ugv_spec.radius && (a.z - ugv_spec.deck_height_m).abs() < 0.2, "on the deck: uav {a:?} ugv {g:?}");
        // Ride: the UGV drives towards the pipeline with the UAV on its deck.
        let ride_to = Vector3::new(12.0, 5.0, 0.0);
        run(&ugv.executor, Primitive::DrivePath { path: plan(RobotKind::Ugv, pos(&ugv.vehicle), ride_to) }).await;
        ugv.vehicle.action().hold().await.unwrap();
        let (a, g) = (pos(&uav.vehicle), pos(&ugv.vehicle));
        assert!(horizontal(g, ride_to) < 0.5, "the UGV drove: {g:?}");
        assert!(horizontal(a, g) < ugv_spec.radius, "the UAV rode along: uav {a:?} ugv {g:?}");
        assert!(uav.vehicle.snapshot().armed, "DISARM_DELAY 0 keeps the UAV armed on the deck");
        // Perch, then the UGV's companion stops commanding it.
        run(&uav.executor, Primitive::Perch { settle_s: uav_spec.manipulation.perch_duration_s + 0.5 }).await;
        ugv.vehicle.setpoints().stop().await.unwrap();
        run(&uav.executor, Primitive::TakeOffFromDeck { altitude_m: 2.5 }).await;
        let g = pos(&ugv.vehicle);
        assert!(g.z > 1.0, "the UGV is lifted: {g:?}");
        // Over the pipeline (x = 15) and down on the far side.
        let far = Vector3::new(18.0, 5.0, 2.5);
        let path = plan(RobotKind::UavCarryingUgv, pos(&uav.vehicle), far);
        run(&uav.executor, Primitive::Carry { path }).await;
        run(&uav.executor, Primitive::SetDownAndRelease { settle_s: uav_spec.manipulation.release_duration_s + 0.5 }).await;
        let g = pos(&ugv.vehicle);
        assert!(g.x > 15.5 && horizontal(g, far) < 0.8 && g.z.abs() < 0.1, "the UGV stands beyond the pipeline: {g:?}");
        ugv.vehicle.action().hold().await.unwrap();
        drop((uav, ugv));
        assert_no_crash(&sitl.stop_and_summarise());
    })
    .await
    .expect("bounded");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uav_grips_and_turns_the_valve_and_a_refusal_speaks_the_vehicles_words() {
    tokio::time::timeout(TEST_BUDGET, async {
        let scenario = Scenario::builtin();
        let uav_spec = scenario.vehicle("uav").unwrap().clone();
        let sitl = Sitl::start(16300, 20.0, &[]);
        let c = connected(sitl.port(0), "uav", 1, None).await;
        run(&c.executor, Primitive::TakeOff { altitude_m: 2.0 }).await;
        // Turning before gripping is refused, and the refusal carries the SITL's STATUSTEXT.
        let mut texts = c.vehicle.status_texts();
        let err = c.executor.run(Primitive::TurnValve { degrees: 90.0, duration_s: 0.0 }).await.unwrap_err();
        let PrimitiveError::Vehicle(v @ VehicleError::Refused { .. }) = &err else { panic!("expected a refusal, got {err}") };
        let reason = v.vehicle_reason().expect("the vehicle said why").to_string();
        let mut said = Vec::new();
        while let Ok(t) = texts.try_recv() {
            said.push(t.text);
        }
        assert!(said.contains(&reason), "the reason {reason:?} is what the vehicle said: {said:?}");
        // Planners move the UAV's centre; the autopilot's position is one radius lower.
        let up = nalgebra::Vector3::z() * uav_spec.radius;
        let grip = scenario.valve().grip_point - up;
        let path = plan(RobotKind::Uav, pos(&c.vehicle) + up, scenario.valve().grip_point).into_iter().map(|p| p - up).collect();
        run(&c.executor, Primitive::FlyPath { path }).await;
        run(&c.executor, Primitive::GripValve { grip_point: grip, settle_s: uav_spec.manipulation.grip_duration_s + 0.5 }).await;
        run(&c.executor, Primitive::TurnValve { degrees: 90.0, duration_s: 0.0 }).await;
        let t: Telemetry = c.vehicle.snapshot();
        assert!((t.valve_deg.unwrap() - 90.0).abs() < 3.0, "valve at {:?}", t.valve_deg);
        run(&c.executor, Primitive::Release).await;
        drop(c);
        let summary = sitl.stop_and_summarise();
        assert_no_crash(&summary);
        assert_eq!(summary["valve_turned"], true, "{summary}");
        assert!((summary["valve_deg"].as_f64().unwrap() - 90.0).abs() < 3.0, "{summary}");
    })
    .await
    .expect("bounded");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_link_dropping_a_fifth_of_the_frames_both_ways_still_flies_and_drives() {
    tokio::time::timeout(TEST_BUDGET, async {
        let sitl = Sitl::start(16400, 10.0, &[]);
        let uav_relay = LossyRelay::start(16450, sitl.port(0), 0.2, 7).await;
        let ugv_relay = LossyRelay::start(16451, sitl.port(1), 0.2, 11).await;
        let uav = connected(uav_relay.port, "uav", 1, None).await;
        let ugv = connected(ugv_relay.port, "ugv", 2, None).await;
        let (fly, drive) = tokio::join!(fly_around_and_land(&uav), async {
            let goal = Vector3::new(10.0, 20.0, 0.0);
            let path = plan(RobotKind::Ugv, pos(&ugv.vehicle), goal);
            run(&ugv.executor, Primitive::DrivePath { path }).await;
            assert!(horizontal(pos(&ugv.vehicle), goal) < 0.5);
            ugv.vehicle.action().hold().await.unwrap();
        });
        let _ = (fly, drive);
        drop((uav, ugv, uav_relay, ugv_relay));
        assert_no_crash(&sitl.stop_and_summarise());
    })
    .await
    .expect("bounded");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn link_loss_is_reported_stops_commanding_and_recovers() {
    tokio::time::timeout(TEST_BUDGET, async {
        let sitl = Sitl::start(16500, 5.0, &[]);
        let relay = LossyRelay::start(16550, sitl.port(1), 0.0, 1).await;
        let c = connected(relay.port, "ugv", 2, None).await;
        // A setpoint stream is running (GUIDED, armed, holding).
        c.vehicle.action().set_offboard_mode().await.unwrap();
        c.vehicle.action().arm().await.unwrap();
        c.vehicle.action().hold().await.unwrap();
        sitl.pause(true);
        let lost_at = std::time::Instant::now();
        c.vehicle.wait_for("link lost", Duration::from_secs(5), |t| t.link == LinkState::Lost).await.unwrap();
        let t = c.vehicle.snapshot();
        assert_eq!(t.link, LinkState::Lost, "reported lost");
        let waited = lost_at.elapsed();
        assert!(waited >= Duration::from_millis(2500) && waited < Duration::from_millis(4500), "lost after {waited:?}");
        // While lost the companion sends nothing but its heartbeat.
        relay.counting.store(true, std::sync::atomic::Ordering::Relaxed);
        let refused = c.vehicle.action().set_mode("HOLD").await.unwrap_err();
        assert!(matches!(refused, VehicleError::NotReady(_)), "{refused}");
        tokio::time::sleep(Duration::from_secs(5).saturating_sub(lost_at.elapsed())).await;
        relay.counting.store(false, std::sync::atomic::Ordering::Relaxed);
        assert_eq!(relay.commands_seen.load(std::sync::atomic::Ordering::Relaxed), 0, "commanding stopped");
        sitl.pause(false);
        // (Vehicle::wait_for gives up on a lost link, so watch the telemetry directly.)
        let mut tel = c.vehicle.telemetry();
        tokio::time::timeout(Duration::from_secs(10), tel.wait_for(|t| t.link == LinkState::Up))
            .await
            .expect("the link comes back")
            .map(|_| ())
            .unwrap();
        c.vehicle.action().hold().await.expect("commands work again after recovery");
        drop(c);
        assert_no_crash(&sitl.stop_and_summarise());
    })
    .await
    .expect("bounded");
}
