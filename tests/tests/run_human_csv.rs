//! `serocs run` with `human.source = "csv"`: the real binary replays a recorded trajectory
//! file through the simulated tracker for a few seconds, with no ROS and no LCM, and the
//! session summary shows a tracked human (eq. 11 is averaged over frames with a human, so a
//! finite safety figure means the recording reached the cell). A missing file is refused with
//! an error naming the key.

use std::process::Command;
use std::time::{Duration, Instant};

use serocs_tests::{serocs_binary, workspace_root};

/// Runs `serocs` with `args`, killing it after `timeout`; returns (success, stdout, stderr).
fn run(args: &[&str], timeout: Duration) -> (bool, String, String) {
    let mut child = Command::new(serocs_binary())
        .current_dir(workspace_root())
        .args(args)
        .env("RUST_LOG", "warn")
        .env_remove("RUST_BACKTRACE")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("serocs starts");
    let end = Instant::now() + timeout;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().expect("output");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn serocs_run_replays_a_csv_human() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("walk.csv");
    // Two trials of a wrist sweeping 0.3 m across the shared zone, 20 Hz, 2 s each.
    let mut text = String::from("t,x,y,z,action,trial,subject\n");
    for trial in 1..=2 {
        for i in 0..=40 {
            let t = i as f64 * 0.05;
            let s = t / 2.0;
            text.push_str(&format!(
                "{t},{},{},{},{},{trial},s01\n",
                0.9 - 0.1 * s,
                -0.15 + 0.3 * s,
                0.15,
                trial
            ));
        }
    }
    std::fs::write(&csv, text).unwrap();
    let csv_set = format!("human.csv={}", csv.display());
    let common = [
        "run",
        "--quiet",
        "--predictor",
        "none",
        "--set",
        "lcm.enabled=false",
        "--set",
        "ros.enabled=false",
        "--set",
        "human.source=csv",
    ];
    let mut args = common.to_vec();
    args.extend(["--duration", "3", "--set", &csv_set]);
    let (ok, stdout, stderr) = run(&args, Duration::from_secs(240));
    assert!(ok, "serocs run failed:\n{stdout}\n{stderr}");
    assert!(
        stderr.contains("human: 2 recorded trajectories from"),
        "{stderr}"
    );
    let safety = stdout
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("safety (eq. 11, mean min distance to the measured human): ")
        })
        .unwrap_or_else(|| panic!("no safety line:\n{stdout}"));
    let metres: f64 = safety
        .split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN);
    assert!(
        metres.is_finite() && metres > 0.0 && metres < 2.0,
        "the recorded human was never tracked: {stdout}"
    );

    let missing = format!("human.csv={}", dir.path().join("none.csv").display());
    let mut args = common.to_vec();
    args.extend(["--duration", "1", "--set", &missing]);
    let (ok, _, stderr) = run(&args, Duration::from_secs(60));
    assert!(!ok);
    assert!(
        stderr.contains("human.csv: no CSV file or human_assembly directory at"),
        "{stderr}"
    );
}
