//! One world frame against the real SITL, whose vehicles boot (and set their EKF
//! origins) where `--boot-offset` puts them: `companion run` places the UAV in the
//! scenario from its GPS_GLOBAL_ORIGIN and refuses, in one line naming both
//! positions, a vehicle that stands too far from its scenario start.

use std::io::Read;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use mission_tests::binary;
use mission_tests::sitl::Sitl;
use nalgebra::Vector3;

/// The UAV's start in the valve yard.
const UAV_START: Vector3<f64> = Vector3::new(3.0, 5.5, 0.0);

/// Runs `companion run --vehicle uav --base-port PORT --duration 5`, killed after `timeout`.
fn companion_run(port: u16, timeout: Duration) -> Output {
    let mut child = Command::new(binary("companion"))
        .args(["run", "--vehicle", "uav", "--base-port", &port.to_string(), "--duration", "5"])
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("companion starts");
    // Drain the pipes on threads so a chatty child never blocks on a full pipe.
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = pipe.read_to_end(&mut buf);
            buf
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("stdout")));
    let err = drain(Box::new(child.stderr.take().expect("stderr")));
    let deadline = Instant::now() + timeout;
    let status = loop {
        if let Some(status) = child.try_wait().expect("companion status") {
            break status;
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let status = child.wait().expect("killed companion");
            let stderr = String::from_utf8_lossy(&err.join().unwrap_or_default()).into_owned();
            panic!("companion run did not finish within {timeout:?} ({status:?}):\n{stderr}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    Output { status, stdout: out.join().unwrap_or_default(), stderr: err.join().unwrap_or_default() }
}

/// Every `(x, y, z)` in `line`.
fn points(line: &str) -> Vec<Vector3<f64>> {
    line.split('(')
        .skip(1)
        .filter_map(|rest| {
            let inner = rest.split(')').next()?;
            let v: Vec<f64> = inner.split(',').map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().ok()?;
            (v.len() == 3).then(|| Vector3::new(v[0], v[1], v[2]))
        })
        .collect()
}

fn near(p: &Vector3<f64>, q: Vector3<f64>) -> bool {
    (p - q).norm() < 0.5
}

#[test]
fn a_uav_booted_20_m_east_of_its_start_is_refused_in_one_line_naming_both_positions() {
    let sitl = Sitl::start(17200, 5.0, &["--boot-offset", "uav=20,0"]);
    let out = companion_run(sitl.base_port, Duration::from_secs(90));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "companion run should refuse:\n{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "one error line:\n{stderr}");
    let named = points(errors[0]);
    assert!(named.iter().any(|p| near(p, Vector3::new(23.0, 5.5, 0.0))), "where it stands: {}", errors[0]);
    assert!(named.iter().any(|p| near(p, UAV_START)), "where the scenario starts it: {}", errors[0]);
}

#[test]
fn a_uav_booted_2_m_east_of_its_start_runs_and_says_where_it_stands() {
    let sitl = Sitl::start(17300, 5.0, &["--boot-offset", "uav=2,0"]);
    let out = companion_run(sitl.base_port, Duration::from_secs(90));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "companion run should run:\n{stderr}");
    let line = stderr.lines().find(|l| l.contains("uav stands at")).unwrap_or_else(|| panic!("no position logged:\n{stderr}"));
    let at = points(line.split("stands at").nth(1).unwrap_or_default());
    assert!(at.first().is_some_and(|p| near(p, Vector3::new(5.0, 5.5, 0.0))), "{line}");
}
