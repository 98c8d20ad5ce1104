//! `sitl`: the simulated autopilots of a scenario's vehicles, served over
//! MAVLink on loopback. See `sitl --help`.

mod net;

use std::collections::HashMap;
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Parser;
use mavlink::MavHeader;
use tokio::sync::mpsc;

use net::NetEvent;
use sitl::autopilot::{Destination, Outgoing};
use sitl::physics::{PhysicsOptions, STEP_US};
use sitl::serve::{FrameDecoder, PeerAddr, PeerTable, encode, encode_unknown_command_ack};
use sitl::boot::{BootError, ParamError, ParamSetting, apply_boot_offsets};
use sitl::faults::{FaultError, FaultSchedule, FaultSpec};
use sitl::{BootOffset, BootTimes, SimOptions, Simulation};
use world::scenario::Override;
use world::Scenario;

const ABOUT: &str = "Simulated ArduPilot Copter and holonomic Rover autopilots over MAVLink, with the valve mission's physics";

const LONG_ABOUT: &str = "\
Simulated ArduPilot Copter and holonomic Rover autopilots over MAVLink, with the valve mission's physics.

Every vehicle of the scenario (in file order, from 0) is MAVLink 2 system i+1, component 1,
served on 127.0.0.1 at port BASE+10*i, both UDP and TCP (valve_yard: uav 5760, ugv 5770).
Any number of clients at once: each one that sends a valid frame gets every stream, silent
ones are forgotten after --peer-timeout. It speaks like ArduPilot Copter (QUADROTOR) and
Rover (GROUND_ROVER): custom modes by ArduPilot number, arming with pre-arm checks and force
(param2 21196), GUIDED setpoints with ArduPilot's type_mask rules (3 s velocity timeout),
COMMAND_ACK for every command (UNSUPPORTED when unknown), streams via REQUEST_DATA_STREAM /
SET_MESSAGE_INTERVAL, parameters, an FTP NAK, TIMESYNC, STATUSTEXT; the mission protocol (seq 0 =
home; no fence or rally) and AUTO (Copter 3, Rover 10), MISSION_START, DO_REPOSITION, CONDITION_YAW.

Frames, as a real ArduPilot's: each vehicle's EKF origin is where it boots (its scenario
start, moved by --boot-offset), not the scenario's origin. LOCAL_POSITION_NED, the local
frames of SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED and BODY_NED from the EKF origin,
LOCAL_OFFSET_NED and BODY_OFFSET_NED from the vehicle) and POSITION_TARGET_LOCAL_NED are NED
from that origin, so a vehicle reports (0, 0, 0) where it boots and two vehicles have two
local frames. GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION's lat/lon and
SET_POSITION_TARGET_GLOBAL_INT are geodetic: the true place, from the scenario's origin.
GPS_GLOBAL_ORIGIN (49) gives the EKF origin: sent when it is set, once more 3 s later (or
when arming becomes possible, if later), and on MAV_CMD_REQUEST_MESSAGE param1=49 (ACCEPTED,
then the message; nothing while the origin is not set). HOME_POSITION is the boot point until
arming moves it (sent with the origin, on arming, on request and in the EXTRA3 stream).

Boot: no GPS fix at first. Until the fix (--fix-delay, default 1 s simulated) GLOBAL_POSITION_INT
streams with lat = lon = alt = 0 and GPS_RAW_INT with fix_type 1 (NO_FIX); until the EKF
origin is set there is no LOCAL_POSITION_NED; until the estimate is good, arming fails
(FAILED, STATUSTEXT \"Arm: Need Position Estimate\"; a pre-arm check, skipped by force or
ARMING_CHECK=0). STATUSTEXT \"EKF3 IMU0 origin set\", then \"EKF3 IMU0 is using GPS\".
With the default all three come together; --ardupilot-boot-times imitates ArduPilot's SITL:
fix at 10 s, origin at 20 s, arming possible at 40 s. All timestamps are simulated time.

Mission extensions (on top of ArduPilot):
  * Holonomic UGV: SET_POSITION_TARGET_LOCAL_NED in GUIDED (Rover mode 15) takes full vx/vy
    (it strafes, keeping its heading) and position targets.
  * Land on the UGV: land (NAV_LAND / LAND mode, or a GUIDED target at the deck) over its
    deck; the UAV then rides with it (EXTENDED_SYS_STATE ON_GROUND). Auto-disarm after
    landing follows DISARM_DELAY (default 10 s like ArduPilot; 0 = never).
  * Perch: MAV_CMD_DO_GRIPPER (211) param2=1 while landed on the deck grips the UGV (after
    perch_duration); a take-off then lifts it (its mass added, energy per metre becomes
    energy_per_m_carrying); the UGV reports its carried position and ignores its setpoints.
    Descend until its wheels touch (the UAV then counts as landed); DO_GRIPPER param2=0
    releases it (only with the UGV on the ground, else FAILED + STATUSTEXT).
  * Valve: DO_GRIPPER param2=1 while hovering with the body's centre (the reported position
    plus the vehicle's radius up) within 0.3 m of a valve's grip_point grips that valve (the
    nearest; after grip_duration). MAV_CMD_USER_1 (31010) turns it: param1 = degrees (positive =
    left), param2 = duration s (0 = the scenario's turn_duration); ACCEPTED when started,
    FAILED + STATUSTEXT if not gripped. STATUSTEXT \"Valve turned to N deg\" when done (with
    \" (NAME)\" after it when the scenario has several valves).
  * Telemetry: NAMED_VALUE_FLOAT \"energy\" (scenario units drawn so far) at 2 Hz from every
    vehicle; from the UAV also \"valve_deg\" (2 Hz and on change; the valve it grips or last
    gripped, else the first) and \"grip\" (0 open, 1 moving, 2 holding the UGV, 3 holding a valve). BATTERY_STATUS.energy_consumed =
    round(energy) hJ (times SIM_BATT_DRAIN while set: see Battery).
  * Positions are the point a vehicle stands on (0 m up on the ground, as ArduPilot reports).
  * Crash: touching an obstacle (a sphere of the vehicle's radius around the body's centre,
    one radius above a copter's position) crashes the vehicle:
    STATUSTEXT CRITICAL \"Crash: hit <obstacle>\", it stops and disarms.

Energy: the paper's model by default: energy per metre moved (flying, carrying, driving),
plus the fixed manipulation costs (perch, release, grip, turn) when each completes.
--hover-energy-per-s adds a per-second term while a multicopter is airborne (off by default).

Time: real time by default; --speedup N runs N times faster; --lockstep steps as fast as the
host allows. Physics steps at 400 Hz; the same --seed gives the same run for the same inputs.

Battery: each vehicle's scenario battery_energy (default 2000 scenario energy units) is
BATT_CAPACITY mAh (5000): BATTERY_STATUS and SYS_STATUS report the charge left (%), the mAh
consumed (energy drawn / battery_energy x BATT_CAPACITY, x SIM_BATT_DRAIN while that is set),
a 3S voltage sagging from 12.6 V to 9.9 V and the current. energy_consumed = round(energy the
battery gave) hJ: the vehicle's energy (as before), times SIM_BATT_DRAIN while that is set.

Failsafes, as ArduPilot's, with its parameter names and defaults (all off but Copter's
low-voltage warning at BATT_LOW_VOLT 10.5 V, and the EKF failsafe): battery (BATT_LOW_MAH,
BATT_CRT_MAH, BATT_LOW_VOLT, BATT_CRT_VOLT, BATT_LOW_TIMER -> BATT_FS_LOW_ACT, BATT_FS_CRT_ACT),
GCS (FS_GCS_ENABLE: no HEARTBEAT from MAV_GCS_SYSID for FS_GCS_TIMEOUT s), EKF (FS_EKF_ACTION:
Copter Land, Rover Hold, once the estimate has stopped aiding for 1 s). During a failsafe
HEARTBEAT's system_status is CRITICAL.

Faults: parameters a GCS can set (PARAM_SET) or --param sets at boot, or --fault schedules:
  SIM_ENGINE_FAIL=1 (Rover)   the drive fails: it brakes and cannot move (SIM_ENGINE_MUL = the
                              share of drive left, default 0); SYS_STATUS MOTOR_OUTPUTS unhealthy
  SIM_GRIP_FAIL=1 (Copter)    MAV_CMD_DO_GRIPPER grab FAILED, \"Gripper: failed to grab\"
  SIM_BATT_DRAIN=X            the battery drains X times as fast (default 1)
  SIM_GPS1_ENABLE=0           GPS lost: GPS_RAW_INT repeats its last fix for 4 s, then NO_GPS with
                              no satellites; SYS_STATUS GPS unhealthy; the estimate holds 7 s, then
                              \"EKF3 IMU0 stopped aiding\" and, 1 s later, the EKF failsafe
  SIM_LINK_DROP=S             nothing in or out on this vehicle's endpoints for S s (<0: forever)
SIM_GRIP_FAIL, SIM_BATT_DRAIN and SIM_LINK_DROP are ours; the others are ArduPilot SITL's.
--fault KIND:VEHICLE@START[+DURATION][=VALUE] (simulated seconds from start; without DURATION
the fault stays): drive (UGV; VALUE = SIM_ENGINE_MUL), grip (UAV), battery (VALUE = drain,
required), gps, link (DURATION required). Each start and end is logged and in the summary.

On SIGINT/SIGTERM (or after --duration) it exits cleanly and, with --summary FILE, writes
{\"sim_time_s\", \"vehicles\": {name: {\"energy\", \"distance_m\", \"crashed\", \"position\", \"speed_m_s\",
 \"in_contact\"}},
 \"collisions\", \"valve_deg\", \"valve_turned\" (the first valve), \"valves\": [{\"name\", \"angle_deg\",
 \"turned\", \"turned_by\"}] (every valve), \"faults\": [{\"kind\", \"vehicle\", \"start_s\",
 \"end_s\" (null while it lasts), \"value\"}]}.

Examples:
  sitl                                   # valve_yard in real time: uav on 5760, ugv on 5770
  sitl --speedup 10 --out 127.0.0.1:14550
  mavproxy.py --master tcp:127.0.0.1:5760
  sitl --scenario my_yard.toml --set uav.energy_per_m_carrying=20 --lockstep --summary run.json
  sitl --boot-offset uav=20,0 --ardupilot-boot-times   # the UAV boots 20 m east, slowly
  sitl --lockstep --fault drive:ugv@60 --fault gps:uav@40+10 --fault link:ugv@50+8
  sitl --param uav.BATT_LOW_MAH=1500 --param uav.BATT_FS_LOW_ACT=2 --fault battery:uav@30=3
  sitl --fault grip:uav@0 --fault drive:ugv@20+15=0.5   # no grip; the UGV at half drive for 15 s";

#[derive(Debug, Parser)]
#[command(name = "sitl", version, about = ABOUT, long_about = LONG_ABOUT)]
struct Cli {
    /// Scenario file (TOML, local ENU). Default: the built-in valve_yard.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Override a scenario key, e.g. --set uav.energy_per_m_carrying=20 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<Override>,
    /// Run N times faster than real time.
    #[arg(long, value_name = "N", default_value_t = 1.0, conflicts_with = "lockstep")]
    speedup: f64,
    /// Step as fast as the host allows (timestamps stay simulated).
    #[arg(long)]
    lockstep: bool,
    /// Seed of the simulated sensor noise.
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
    /// Also push every vehicle's traffic to this UDP listener (a GCS) and take its commands (repeatable).
    #[arg(long = "out", value_name = "HOST:PORT")]
    out: Vec<String>,
    /// Port of vehicle 0; vehicle i uses BASE+10*i (UDP and TCP).
    #[arg(long, value_name = "N", default_value_t = 5760)]
    base_port: u16,
    /// Write the run's summary (JSON) here on exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Forget a client silent for this many (wall) seconds.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    peer_timeout: f64,
    /// Stream every telemetry message at this rate from boot (default: Copter 0 = heartbeat
    /// only until asked, Rover 1 Hz, as ArduPilot).
    #[arg(long, value_name = "HZ")]
    stream_rate: Option<f64>,
    /// Energy per second a multicopter draws while airborne, on top of the per-metre model.
    #[arg(long, value_name = "E", default_value_t = 0.0)]
    hover_energy_per_s: f64,
    /// Stop after this many simulated seconds.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Boot vehicle NAME DX m east and DY m north of its scenario start (repeatable): it stands
    /// there and its EKF origin, the zero of its LOCAL_POSITION_NED, is there.
    #[arg(long = "boot-offset", value_name = "NAME=DX,DY")]
    boot_offset: Vec<BootOffset>,
    /// Simulated seconds from boot to the GPS fix, the EKF origin and a position estimate
    /// good enough to arm.
    #[arg(long, value_name = "S", default_value_t = BootTimes::DEFAULT_FIX_DELAY_S, value_parser = seconds, conflicts_with = "ardupilot_boot_times")]
    fix_delay: f64,
    /// Boot as slowly as ArduPilot's SITL: GPS fix at 10 s, EKF origin at 20 s, arming possible
    /// at 40 s (simulated).
    #[arg(long)]
    ardupilot_boot_times: bool,
    /// Set a parameter at boot, as ArduPilot SITL's defaults file (repeatable): NAME=VALUE on
    /// every vehicle that has NAME, VEHICLE.NAME=VALUE on one, e.g. uav.BATT_FS_LOW_ACT=2.
    #[arg(long = "param", value_name = "[VEHICLE.]NAME=VALUE")]
    param: Vec<ParamSetting>,
    /// Inject a fault in simulated time (repeatable): KIND:VEHICLE@START[+DURATION][=VALUE],
    /// KIND drive, grip, battery, gps or link, e.g. drive:ugv@60, battery:uav@30=3,
    /// gps:uav@40+10, link:ugv@50+8.
    #[arg(long = "fault", value_name = "SPEC")]
    fault: Vec<FaultSpec>,
}

/// A non-negative, finite number of seconds.
fn seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v >= 0.0 && v.is_finite() => Ok(v),
        _ => Err("expected a non-negative number of seconds".into()),
    }
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("sitl: cannot start the runtime: {e}");
            std::process::exit(1);
        }
    };
    if let Err(e) = rt.block_on(run(cli)) {
        eprintln!("sitl: {e:#}");
        // A bad scenario file or --set is the user's input: 2, as for bad flags.
        let bad_input = e
            .chain()
            .any(|c| c.is::<world::ScenarioError>() || c.is::<BootError>() || c.is::<ParamError>() || c.is::<FaultError>());
        std::process::exit(if bad_input { 2 } else { 1 });
    }
}

fn resolve_outs(outs: &[String]) -> Result<Vec<SocketAddr>> {
    outs.iter()
        .map(|o| {
            o.to_socket_addrs()
                .with_context(|| format!("--out {o}: expected HOST:PORT"))?
                .find(|a| a.is_ipv4())
                .with_context(|| format!("--out {o}: no IPv4 address"))
        })
        .collect()
}

/// Per vehicle: its sockets, peers and TCP writers.
struct Link {
    sockets: net::VehicleSockets,
    peers: PeerTable,
    tcp: HashMap<u64, mpsc::Sender<Vec<u8>>>,
    decoders: HashMap<u64, FrameDecoder>,
    /// A link fault holds everything back (the peers are kept meanwhile).
    down: bool,
}

async fn run(cli: Cli) -> Result<()> {
    if !(cli.speedup > 0.0 && cli.speedup.is_finite()) {
        bail!("--speedup must be a positive number");
    }
    if !(cli.peer_timeout > 0.0 && cli.peer_timeout.is_finite()) {
        bail!("--peer-timeout must be positive");
    }
    let mut scenario = Scenario::load_or_builtin(cli.scenario.as_deref(), &cli.set).context("loading the scenario")?;
    apply_boot_offsets(&mut scenario, &cli.boot_offset)?;
    let n = scenario.vehicles.len();
    let last_port = cli.base_port as usize + 10 * n.saturating_sub(1);
    if last_port > u16::MAX as usize {
        bail!("--base-port {} leaves no room for {n} vehicles", cli.base_port);
    }
    let outs = resolve_outs(&cli.out)?;
    let boot = if cli.ardupilot_boot_times { BootTimes::ardupilot() } else { BootTimes::after(cli.fix_delay) };
    let mut options =
        SimOptions { seed: cli.seed, physics: PhysicsOptions { hover_energy_per_s: cli.hover_energy_per_s }, boot, ..SimOptions::default() };
    if let Some(hz) = cli.stream_rate {
        options.copter_stream_hz = hz;
        options.rover_stream_hz = hz;
    }
    let faults = FaultSchedule::new(&cli.fault, &scenario)?;
    let mut sim = Simulation::new(scenario, options);
    sim.apply_params(&cli.param)?;
    sim.set_faults(faults);

    let (tx, mut rx) = mpsc::channel::<NetEvent>(net::INPUT_QUEUE);
    let conn_ids = Arc::new(AtomicU64::new(1));
    let mut links = Vec::with_capacity(n);
    for i in 0..n {
        let port = cli.base_port + 10 * i as u16;
        let sockets = net::bind_vehicle(i, port, &outs, tx.clone(), conn_ids.clone()).await?;
        let mut peers = PeerTable::new(Duration::from_secs_f64(cli.peer_timeout));
        for &o in &outs {
            peers.touch(PeerAddr::Out(o), Instant::now());
        }
        links.push(Link { sockets, peers, tcp: HashMap::new(), decoders: HashMap::new(), down: false });
    }
    drop(tx);

    let pacing = if cli.lockstep { "lockstep".to_string() } else { format!("speedup {}x", cli.speedup) };
    println!("sitl: scenario {}, {} vehicles, {pacing}, seed {}", sim.world.scenario.name, n, cli.seed);
    for (i, l) in links.iter().enumerate() {
        let v = &sim.world.scenario.vehicles[i];
        println!("sitl: {} ({}): system {} component 1: udp {} tcp {}", v.name, v.kind, i + 1, l.sockets.udp_addr, l.sockets.tcp_addr);
    }
    for o in &cli.boot_offset {
        if let Some(v) = sim.world.scenario.vehicle(&o.vehicle) {
            let p = v.start;
            println!("sitl: {} boots {} m east, {} m north of its scenario start, at ({}, {}, {})", v.name, o.east_m, o.north_m, p.x, p.y, p.z);
        }
    }
    println!(
        "sitl: boot: GPS fix at {} s, EKF origin at {} s, arming possible at {} s (simulated)",
        boot.fix_s, boot.origin_s, boot.armable_s
    );
    for o in &outs {
        println!("sitl: pushing every vehicle to udp {o}");
    }
    for f in &cli.fault {
        println!("sitl: fault {}", f.text);
    }
    println!("sitl: ready");

    let stop = Arc::new(AtomicBool::new(false));
    spawn_signal_watch(stop.clone());
    let duration_us = cli.duration.map(|s| (s.max(0.0) * 1e6) as u64);
    let started = Instant::now();
    let mut last_expire = Instant::now();
    loop {
        // 1. Input, bounded per iteration so a flood cannot starve the simulation.
        for _ in 0..4096 {
            match rx.try_recv() {
                Ok(ev) => handle_net(&mut sim, &mut links, ev),
                Err(_) => break,
            }
        }
        // 2. Time.
        let target_us = if cli.lockstep {
            sim.now_us() + 20 * STEP_US
        } else {
            let wall_us = started.elapsed().as_secs_f64() * 1e6 * cli.speedup;
            // Never more than 0.25 simulated s per iteration: stay responsive when behind.
            (wall_us as u64).min(sim.now_us() + 100 * STEP_US)
        };
        let target_us = duration_us.map_or(target_us, |d| target_us.min(d));
        while sim.now_us() + STEP_US <= target_us {
            sim.step();
            flush(&mut sim, &mut links);
        }
        flush(&mut sim, &mut links);
        // 3. Housekeeping.
        update_link_faults(&sim, &mut links);
        if last_expire.elapsed() >= Duration::from_secs(1) {
            last_expire = Instant::now();
            for l in links.iter_mut().filter(|l| !l.down) {
                for gone in l.peers.expire(last_expire) {
                    if let PeerAddr::Tcp(c) = gone {
                        l.tcp.remove(&c);
                        l.decoders.remove(&c);
                    }
                }
            }
        }
        if stop.load(Ordering::Relaxed) || duration_us.is_some_and(|d| sim.now_us() + STEP_US > d) {
            break;
        }
        // 4. Wait for the next step's wall time, or for input.
        let next_us = sim.now_us() + STEP_US;
        let due = started + Duration::from_secs_f64(next_us as f64 * 1e-6 / cli.speedup);
        if cli.lockstep || due <= Instant::now() {
            // Behind (or no pacing): let the socket tasks run before stepping on,
            // or input would starve while the simulation catches up.
            tokio::task::yield_now().await;
        } else {
            tokio::select! {
                _ = tokio::time::sleep_until(due.into()) => {}
                ev = rx.recv() => if let Some(ev) = ev { handle_net(&mut sim, &mut links, ev) },
            }
        }
    }
    let summary = sim.summary();
    if let Some(path) = &cli.summary {
        let json = serde_json::to_string_pretty(&summary).context("encoding the summary")?;
        std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    println!("sitl: stopped at {:.1} s simulated, {} collision(s)", summary.sim_time_s, summary.collisions);
    Ok(())
}

fn spawn_signal_watch(stop: Arc<AtomicBool>) {
    tokio::spawn(async move {
        #[cfg(unix)]
        {
            let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(t) => t,
                Err(e) => {
                    tracing::warn!("cannot watch SIGTERM: {e}");
                    let _ = tokio::signal::ctrl_c().await;
                    stop.store(true, Ordering::Relaxed);
                    return;
                }
            };
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        }
        #[cfg(not(unix))]
        let _ = tokio::signal::ctrl_c().await;
        stop.store(true, Ordering::Relaxed);
    });
}

/// A link that comes back keeps its peers: their silence was the fault's.
fn update_link_faults(sim: &Simulation, links: &mut [Link]) {
    for (i, l) in links.iter_mut().enumerate() {
        let down = !sim.link_up(i);
        if l.down && !down {
            l.peers.refresh_all(Instant::now());
        }
        l.down = down;
    }
}

fn handle_net(sim: &mut Simulation, links: &mut [Link], ev: NetEvent) {
    match ev {
        NetEvent::TcpOpened { vehicle, conn, writer } => {
            if let Some(l) = links.get_mut(vehicle) {
                l.tcp.insert(conn, writer);
                l.decoders.insert(conn, FrameDecoder::new());
            }
        }
        NetEvent::TcpClosed { vehicle, conn } => {
            if let Some(l) = links.get_mut(vehicle) {
                l.tcp.remove(&conn);
                l.decoders.remove(&conn);
                l.peers.remove(PeerAddr::Tcp(conn));
            }
        }
        NetEvent::Bytes { vehicle, from, bytes, datagram } => {
            // A dropped link: whatever arrives is lost.
            if !sim.link_up(vehicle) {
                return;
            }
            let Some(l) = links.get_mut(vehicle) else { return };
            let mut one_off;
            let decoder = match (datagram, from) {
                (false, PeerAddr::Tcp(conn)) => match l.decoders.get_mut(&conn) {
                    Some(d) => d,
                    None => return,
                },
                _ => {
                    one_off = FrameDecoder::for_datagram(bytes.len());
                    &mut one_off
                }
            };
            decoder.push(&bytes);
            let now = Instant::now();
            while let Some(inbound) = decoder.next_frame() {
                let (peer, new) = l.peers.touch(from, now);
                if new {
                    sim.handle_new_peer(vehicle, peer);
                }
                sim.handle_inbound(vehicle, peer, inbound);
            }
        }
    }
}

/// Encodes and sends everything the autopilots queued.
fn flush(sim: &mut Simulation, links: &mut [Link]) {
    while let Some((vehicle, t)) = sim.poll_transmit() {
        let Some(l) = links.get_mut(vehicle) else { continue };
        if l.peers.is_empty() || !sim.link_up(vehicle) {
            continue;
        }
        let sysid = sim.autopilots[vehicle].sysid as u32;
        let targets: Vec<(PeerAddr, u8)> = match t.to {
            Destination::All => l.peers.each_for_send().collect(),
            Destination::Peer(p) => l.peers.one_for_send(p).into_iter().collect(),
        };
        for (addr, sequence) in targets {
            let header = MavHeader { system_id: sysid, component_id: 1, sequence };
            let bytes = match &t.payload {
                Outgoing::Message(m) => encode(header, m),
                Outgoing::UnknownCommandAck { command, result, target_system, target_component } => {
                    encode_unknown_command_ack(header, *command, *result, *target_system, *target_component)
                }
            };
            net::send_to(&l.sockets, &l.tcp, addr, bytes);
        }
    }
}
