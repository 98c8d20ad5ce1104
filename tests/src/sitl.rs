//! Starting the real `sitl` binary for a test, and running the Python
//! clients against it, every wait bounded, every process killed on drop.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::{binary, python, workspace_root};

/// A running `sitl`, killed when dropped (also when the test fails).
pub struct Sitl {
    child: Child,
    /// Port of vehicle 0 (the UAV in valve_yard); vehicle i is base + 10 i.
    pub base_port: u16,
    pub speedup: f64,
    /// Where the SITL writes its summary JSON when it stops.
    pub summary: PathBuf,
    lines: mpsc::Receiver<String>,
}

impl Sitl {
    /// Starts `sitl --base-port base_port --speedup speedup extra...` and waits
    /// (at most 30 s) until it says it is ready. Unless `extra` names one, the
    /// summary goes to a scratch directory of its own.
    pub fn start(base_port: u16, speedup: f64, extra: &[&str]) -> Sitl {
        let mut cmd = Command::new(binary("sitl"));
        cmd.args(["--base-port", &base_port.to_string(), "--speedup", &speedup.to_string()]).args(extra);
        let summary = match extra.iter().position(|a| *a == "--summary") {
            Some(i) => PathBuf::from(extra.get(i + 1).expect("--summary takes a file")),
            None => {
                let summary = scratch_dir(&format!("sitl-{base_port}")).join("summary.json");
                cmd.arg("--summary").arg(&summary);
                summary
            }
        };
        cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("sitl starts");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut sitl = Sitl { child, base_port, speedup, summary, lines };
        sitl.wait_line("sitl: ready", Duration::from_secs(30));
        sitl
    }

    /// Waits for a stdout line containing `part`; panics after `timeout`.
    pub fn wait_line(&mut self, part: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) if l.contains(part) => return l,
                Ok(_) => {}
                Err(_) => panic!("sitl never printed {part:?} within {timeout:?}"),
            }
        }
    }

    /// The UDP (and TCP) port of vehicle `index` (scenario order).
    pub fn port(&self, index: usize) -> u16 {
        self.base_port + 10 * index as u16
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Whether the process is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// Freezes (SIGSTOP) or thaws (SIGCONT) the SITL: the autopilots go silent.
    pub fn pause(&self, paused: bool) {
        let sig = if paused { "-STOP" } else { "-CONT" };
        let ok = signal(&self.child, sig);
        assert!(ok, "kill {sig} failed");
    }

    /// Sends SIGTERM (after a SIGCONT, in case it is paused) and waits (at most
    /// `timeout`) for a clean exit.
    pub fn terminate(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        signal(&self.child, "-CONT");
        signal(&self.child, "-TERM");
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// Stops the SITL (bounded wait) and reads its summary JSON.
    pub fn stop_and_summarise(mut self) -> serde_json::Value {
        self.terminate(Duration::from_secs(5));
        let text = std::fs::read_to_string(&self.summary).unwrap_or_else(|e| panic!("no SITL summary at {}: {e}", self.summary.display()));
        serde_json::from_str(&text).expect("the summary is JSON")
    }
}

/// Sends `sig` (`-TERM`, `-STOP`, ...) to `child`; whether `kill` succeeded.
fn signal(child: &Child, sig: &str) -> bool {
    Command::new("kill").args([sig, &child.id().to_string()]).status().is_ok_and(|s| s.success())
}

impl Drop for Sitl {
    fn drop(&mut self) {
        signal(&self.child, "-CONT");
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `tests/python/<script>` with the UAV and UGV ports and the speed-up
/// (plus `extra`), killing it after `timeout`. Panics with its output unless
/// it exits 0 and prints "OK".
pub fn run_python(script: &str, sitl: &Sitl, extra: &[&str], timeout: Duration) -> Output {
    let dir = workspace_root().join("tests/python");
    let mut child = Command::new(python())
        .arg(dir.join(script))
        .args([sitl.port(0).to_string(), sitl.port(1).to_string(), sitl.speedup.to_string()])
        .args(extra)
        .current_dir(&dir)
        .env("MAVLINK20", "1")
        .env("PYTHONUNBUFFERED", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(50)),
            _ => {
                let _ = child.kill();
                break;
            }
        }
    }
    let out = child.wait_with_output().expect("python output");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stdout.lines().any(|l| l.trim() == "OK"),
        "{script} failed ({:?}):\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        out.status
    );
    out
}

/// A fresh scratch directory for a test (under the target directory).
pub fn scratch_dir(name: &str) -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    let base = exe.parent().and_then(Path::parent).expect("target/<profile>").join("mission-tests-scratch").join(name);
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("scratch dir");
    base
}
