//! The lab's trajectories under the safety layer (issue #14, item 3), against Debian's
//! python3-actionlib SimpleActionClient (tests/scripts/trajectory_client.py, control_msgs
//! classes generated with genpy from the definitions serocs vendors) and a real rosmaster:
//! `serocs run` with `task.source = "ros"` and the wrist published by the client. A goal
//! succeeds with the human far away, also with its joints in another order; malformed goals
//! (wrong joint names, non-monotonic times, NaN) are rejected with their error codes; a
//! cancel holds the arm; with the human's hand where the trajectory ends the arm stops short
//! of it and the goal is aborted for `path_timeout` with a reason that names the human.

mod ros1_support;

use ros1_support::*;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serocs_control::robot::RobotModel;
use serocs_control::workcell::Workcell;
use serocs_tests::{drain, serocs_binary, workspace_root};

/// Kills the child on drop (a failed assertion must not leave serocs running).
struct Reaper(Child);

impl Drop for Reaper {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

// actionlib_msgs/GoalStatus and control_msgs/FollowJointTrajectoryResult codes.
const PREEMPTED: &str = "2";
const SUCCEEDED: &str = "3";
const ABORTED: &str = "4";
const REJECTED: &str = "5";

/// Runs `serocs run` following ROS trajectories and the client's `scenario`; returns the
/// client's `CASE` lines as (name, state, code, text) and its whole output.
fn scenario(master: &Master, name: &str, env: &[(&str, String)]) -> (Vec<[String; 4]>, String) {
    let mut serocs = Reaper(
        Command::new(serocs_binary())
            .current_dir(workspace_root())
            .args(["run", "--duration", "50", "--quiet"])
            .args(["--set", "lcm.enabled=false"])
            .args(["--set", "task.source=\"ros\""])
            .args(["--set", "task.path_timeout_s=3.0"])
            .args(["--set", "human.source=\"ros\""])
            .args(["--set", &format!("ros.master_uri={}", master.uri())])
            .env("ROS_MASTER_URI", master.uri())
            .env("ROS_IP", "127.0.0.1")
            .env("ROS_HOME", master.home.path())
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serocs starts"),
    );
    let (stdout, stderr) = (drain(serocs.0.stdout.take()), drain(serocs.0.stderr.take()));
    let out_dir = tempfile::tempdir().expect("a temporary directory");
    let msg_dir = workspace_root().join("ros1_msgs/msg");
    let mut cmd = master.command("/usr/bin/python3");
    cmd.arg(script("trajectory_client.py"))
        .arg(&msg_dir)
        .arg(out_dir.path())
        .arg(name);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = run_bounded(cmd, Duration::from_secs(120));
    let client = text(&out);
    drop(serocs);
    let logs = format!(
        "client:\n{client}\nserocs stdout:\n{}\nserocs stderr:\n{}",
        stdout.join().unwrap_or_default(),
        stderr.join().unwrap_or_default()
    );
    assert!(out.status.success(), "the client failed:\n{logs}");
    let cases = client
        .lines()
        .filter_map(|l| l.strip_prefix("CASE "))
        .map(|l| {
            let mut w = l.splitn(4, ' ').map(str::to_string);
            std::array::from_fn(|_| w.next().unwrap_or_default())
        })
        .collect();
    (cases, logs)
}

fn case<'a>(cases: &'a [[String; 4]], name: &str, logs: &str) -> &'a [String; 4] {
    cases
        .iter()
        .find(|c| c[0] == name)
        .unwrap_or_else(|| panic!("no case {name}:\n{logs}"))
}

#[test]
fn goals_succeed_are_rejected_when_malformed_and_a_cancel_holds() {
    let Some(master) = Master::start() else {
        return;
    };
    let (cases, logs) = scenario(&master, "free", &[]);
    for name in ["succeeds", "reordered"] {
        let c = case(&cases, name, &logs);
        assert_eq!(
            (c[1].as_str(), c[2].as_str()),
            (SUCCEEDED, "0"),
            "{name}: {c:?}\n{logs}"
        );
    }
    for (name, code, words) in [
        ("wrong_joints", "-2", "joint_names"),
        ("non_monotonic", "-1", "increase"),
        ("nan", "-1", "finite"),
    ] {
        let c = case(&cases, name, &logs);
        assert_eq!(
            (c[1].as_str(), c[2].as_str()),
            (REJECTED, code),
            "{name}: {c:?}\n{logs}"
        );
        assert!(c[3].contains(words), "{name}: the text says why: {c:?}");
    }
    let c = case(&cases, "cancelled", &logs);
    assert_eq!(c[1], PREEMPTED, "{c:?}\n{logs}");
    let held: f64 = logs
        .lines()
        .find_map(|l| l.strip_prefix("HELD "))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no HELD line:\n{logs}"));
    assert!(
        held < 1e-3,
        "after the cancel the arm holds: moved {held} rad in 1 s"
    );
}

#[test]
fn a_human_in_the_way_stops_the_arm_and_the_goal_aborts_naming_the_human() {
    let Some(master) = Master::start() else {
        return;
    };
    // The arm reaches for the disk, where the human's hand is.
    let model = RobotModel::lrmate200id7l();
    let disk = Workcell::experiment(&model).expect("workcell").task.disk;
    let joined = |v: &[f64]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let env = [
        ("SEROCS_TEST_TARGET", joined(disk.q.as_slice())),
        ("SEROCS_TEST_WRIST", joined(disk.flange_position.as_slice())),
    ];
    let (cases, logs) = scenario(&master, "blocked", &env);
    let c = case(&cases, "blocked", &logs);
    assert_eq!(
        (c[1].as_str(), c[2].as_str()),
        (ABORTED, "-4"),
        "{c:?}\n{logs}"
    );
    assert!(c[3].contains("human"), "the reason names the human: {c:?}");
}
