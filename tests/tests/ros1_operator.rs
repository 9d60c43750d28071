//! The operator interface of `serocs run` against the real ROS tools (issue #12): the services
//! `~stop`, `~resume`, `~reset_fault` called with `rosservice call` hold and release the robot
//! (fault `operator_stop` on /diagnostics, /joint_states frozen then moving), the operator
//! stop reaches `/rosout` as a WARN with its call site, and `rosnode kill /serocs` ends a
//! 60 s run within seconds with the session summary, like Ctrl-C.

mod ros1_support;

use ros1_support::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serocs_tests::{drain, serocs_binary, workspace_root};

/// Kills the child on drop (a failed assertion must not leave serocs running).
struct Reaper(Child);

impl Drop for Reaper {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The joint positions of one /joint_states message.
fn joint_positions(master: &Master) -> Vec<f64> {
    let out = master.run(
        "/usr/bin/rostopic",
        &["echo", "-n", "1", "/joint_states"],
        Duration::from_secs(20),
    );
    let line = out
        .lines()
        .find_map(|l| l.trim().strip_prefix("position: "))
        .unwrap_or_else(|| panic!("no position in {out}"));
    line.trim_matches(|c| c == '[' || c == ']')
        .split(',')
        .map(|v| v.trim().parse().expect("a number"))
        .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The `active` faults of one /diagnostics message.
fn active_faults(master: &Master) -> String {
    let out = master.run(
        "/usr/bin/rostopic",
        &["echo", "-n", "1", "/diagnostics"],
        Duration::from_secs(20),
    );
    let mut lines = out.lines();
    while let Some(l) = lines.next() {
        if l.trim() == "key: \"active\"" {
            let v = lines.next().unwrap_or_default().trim();
            return v
                .trim_start_matches("value: ")
                .trim_matches('"')
                .to_string();
        }
    }
    panic!("no active faults in {out}");
}

fn call(master: &Master, service: &str) -> String {
    master.run(
        "/usr/bin/rosservice",
        &["call", service],
        Duration::from_secs(20),
    )
}

/// Waits until the robot moves (bounded): returns the largest joint change seen in 1 s.
fn wait_moving(master: &Master, within: Duration) -> f64 {
    let deadline = Instant::now() + within;
    loop {
        let a = joint_positions(master);
        std::thread::sleep(Duration::from_secs(1));
        let moved = max_diff(&a, &joint_positions(master));
        if moved > 1e-3 || Instant::now() > deadline {
            return moved;
        }
    }
}

#[test]
fn operator_services_rosout_and_rosnode_kill_against_serocs_run() {
    let Some(master) = Master::start() else {
        return;
    };
    let serocs = serocs_binary();
    let mut child = Reaper(
        Command::new(&serocs)
            .current_dir(workspace_root())
            .args(["run", "--duration", "60", "--quiet"])
            .args(["--set", "lcm.enabled=false"])
            .args(["--set", &format!("ros.master_uri={}", master.uri())])
            .env("ROS_MASTER_URI", master.uri())
            .env("ROS_IP", "127.0.0.1")
            .env("ROS_HOME", master.home.path())
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serocs starts"),
    );
    let (stdout, stderr) = (drain(child.0.stdout.take()), drain(child.0.stderr.take()));
    // The services are registered once the node is up.
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let out = master.run("/usr/bin/rosservice", &["list"], Duration::from_secs(20));
        if ["/serocs/stop", "/serocs/resume", "/serocs/reset_fault"]
            .iter()
            .all(|s| out.contains(s))
        {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "serocs services never listed: {out}"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    let out = master.run(
        "/usr/bin/rosservice",
        &["type", "/serocs/stop"],
        Duration::from_secs(20),
    );
    assert_eq!(out.trim(), "std_srvs/Trigger");
    let moved = wait_moving(&master, Duration::from_secs(30));
    assert!(
        moved > 1e-3,
        "the robot never moved before the stop: {moved}"
    );

    // /rosout, heard while the operator stops the robot.
    let echo = {
        let mut c = master.command("/usr/bin/rostopic");
        c.args(["echo", "/rosout"]);
        std::thread::spawn(move || text(&run_bounded(c, Duration::from_secs(10))))
    };
    std::thread::sleep(Duration::from_secs(3));

    let out = call(&master, "/serocs/stop");
    assert!(
        out.contains("success: True") && out.contains("stopped"),
        "{out}"
    );
    std::thread::sleep(Duration::from_millis(500));
    let faults = active_faults(&master);
    assert!(faults.contains("operator_stop"), "active: {faults}");
    let held = joint_positions(&master);
    std::thread::sleep(Duration::from_secs(1));
    let still = max_diff(&held, &joint_positions(&master));
    assert!(
        still < 1e-4,
        "the robot moved {still} rad during an operator stop"
    );

    let out = call(&master, "/serocs/reset_fault");
    assert!(
        out.contains("success: False") && out.contains("message: \""),
        "reset_fault with nothing latched: {out}"
    );
    assert!(active_faults(&master).contains("operator_stop"));

    let rosout = echo.join().unwrap();
    let warning = rosout
        .split("---")
        .find(|m| m.contains("operator stop"))
        .unwrap_or_else(|| panic!("no operator stop on /rosout: {rosout}"));
    assert!(
        warning.contains("level: 4")
            && warning.contains("name: \"/serocs\"")
            && warning.contains("file: \"bridge/src/operator.rs\"")
            && warning.contains("function: \"serocs_bridge::operator\""),
        "{warning}"
    );

    let out = call(&master, "/serocs/resume");
    assert!(
        out.contains("success: True") && out.contains("resumed"),
        "{out}"
    );
    let moved = wait_moving(&master, Duration::from_secs(30));
    assert!(
        moved > 1e-3,
        "the robot did not move again after resume: {moved}"
    );
    assert!(!active_faults(&master).contains("operator_stop"));
    let out = call(&master, "/serocs/resume");
    assert!(out.contains("success: False"), "a second resume: {out}");

    // rosnode kill ends the run like Ctrl-C: a clean summary within seconds.
    let killed = Instant::now();
    let out = master.run(
        "/usr/bin/rosnode",
        &["kill", "/serocs"],
        Duration::from_secs(20),
    );
    assert!(out.contains("killed"), "{out}");
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(10),
            "serocs run still running 10 s after rosnode kill"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    eprintln!(
        "serocs exited {:.2} s after rosnode kill",
        killed.elapsed().as_secs_f64()
    );
    let stdout = stdout.join().unwrap();
    let stderr = stderr.join().unwrap();
    assert!(status.success(), "{status}: {stderr}");
    assert!(
        stdout.contains("session:") && stdout.contains("operator_stop×1"),
        "{stdout}"
    );
    assert!(
        stderr.contains("ROS shutdown requested (user request)") && stderr.contains("/rosnode"),
        "{stderr}"
    );
    // It left the master: no node, no services.
    let out = master.run("/usr/bin/rosservice", &["list"], Duration::from_secs(20));
    assert!(!out.contains("/serocs/"), "{out}");
}
