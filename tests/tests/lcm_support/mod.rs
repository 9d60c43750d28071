//! Shared helpers of the LCM interop tests: where the real peers are, lcm-gen runs, and the
//! sample messages the byte-exact tests build in both Rust and Python.

#![allow(dead_code, unreachable_pub)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

use serocs_bridge::lcm::types::LcmType;
use serocs_bridge::lcm::types::serocs::*;
use serocs_tests::{require_peer, workspace_root};

/// The venv python with PyPI `lcm` 1.5.3 (`scripts/install/20-lcm.sh`), or `None` to skip.
pub fn python() -> Option<PathBuf> {
    require_peer(workspace_root().join(".peers/lcm/bin/python").to_str()?)
}

/// The `.lcm` files of the serocs types.
pub fn lcm_files() -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(workspace_root().join("lcm_types/lcm"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    v.sort();
    v
}

/// Runs a command, panicking with its output when it fails.
pub fn run(cmd: &mut Command) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("running {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Generates the Python modules of the serocs types with lcm-gen 1.5.3 into `dir`.
pub fn gen_python(dir: &Path) -> PathBuf {
    let lcm_gen = workspace_root().join(".peers/lcm/bin/lcm-gen");
    let py = dir.join("py");
    run(Command::new(lcm_gen)
        .arg("-p")
        .arg("--ppath")
        .arg(&py)
        .args(lcm_files()));
    py
}

/// Starts a Python script with the generated modules on its path.
pub fn spawn_python(python: &Path, pydir: &Path, script: &str, args: &[&str]) -> Child {
    Command::new(python)
        .arg("-u")
        .arg("-c")
        .arg(script)
        .args(args)
        .env("PYTHONPATH", pydir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting python")
}

/// Kills and reaps a child this test started.
pub struct Reaper(pub Child);

impl Drop for Reaper {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A plan of `n` six-joint points with values anyone can recompute: q[i][j] = i + j/10,
/// flange[i] = (i/1000, i*-0.001, 0.5).
pub fn plan(n: usize) -> Plan {
    Plan {
        utime: 1_000_000,
        tick: 125,
        revision: 7,
        t0: 1.0,
        dt: 0.008,
        n_points: n as i32,
        n_joints: 6,
        q: (0..n)
            .map(|i| (0..6).map(|j| i as f64 + j as f64 / 10.0).collect())
            .collect(),
        flange: (0..n)
            .map(|i| Vec3 {
                x: i as f64 / 1000.0,
                y: i as f64 * -0.001,
                z: 0.5,
            })
            .collect(),
        converged: true,
        iterations: 12,
        cost: 3.25,
        replanned: false,
        replans: 4,
        t_cell: 1.5,
    }
}

/// The same plan as a Python expression over the generated module (for `plan(n)`).
pub const PY_PLAN: &str = r#"
def make_plan(n):
    from serocs import plan_t, vec3_t
    m = plan_t()
    m.utime = 1000000; m.tick = 125; m.revision = 7; m.t0 = 1.0; m.dt = 0.008
    m.n_points = n; m.n_joints = 6
    m.q = [[i + j / 10.0 for j in range(6)] for i in range(n)]
    m.flange = []
    for i in range(n):
        v = vec3_t(); v.x = i / 1000.0; v.y = i * -0.001; v.z = 0.5
        m.flange.append(v)
    m.converged = True; m.iterations = 12; m.cost = 3.25; m.replanned = False; m.replans = 4
    m.t_cell = 1.5
    return m
"#;

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3 { x, y, z }
}

/// One message of every serocs type with distinctive values, encoded by serocs.
pub fn samples() -> Vec<(&'static str, Vec<u8>)> {
    let human = HumanObservation {
        utime: 12_345_678,
        tick: 1543,
        tracked: true,
        wrist: v(0.8, -0.1, 0.3),
        has_elbow: true,
        elbow: v(1.0, -0.12, 0.41),
        action: 2,
        age: 0.061,
        observations: 247,
        rejected: 3,
        capture_t: 12.284678,
        source: "lcm".into(),
        n_reasons: 2,
        reasons: vec!["fingerprint".into(), "too_fast".into()],
        rejected_by_reason: vec![2, 1],
    };
    let state = HumanState {
        utime: -5,
        tick: 9,
        filtered: true,
        wrist: v(0.75, 0.05, 0.25),
        velocity: v(-0.2, 0.0, 0.1),
        margin: 0.02,
    };
    let pred = Prediction {
        utime: 3,
        tick: 4,
        predictor: "semi-adaptive".into(),
        valid: true,
        step: 0.05,
        horizon: 3,
        points: vec![v(0.7, 0.1, 0.3), v(0.69, 0.11, 0.31), v(0.68, 0.12, 0.32)],
        has_uncertainty: true,
        std_dev: vec![0.01, 0.02, 0.04],
        has_realised_error: false,
        realised_error: 0.0,
    };
    let robot = RobotState {
        utime: 8,
        tick: 1,
        n_joints: 6,
        joint_names: (1..=6).map(|i| format!("joint_{i}")).collect(),
        q: vec![0.1, -0.2, 0.3, -0.4, 0.5, -0.6],
        qd: vec![0.0, 0.01, 0.02, 0.03, 0.04, 0.05],
        state_age: 0.004,
        flange: v(0.5, 0.38, 0.16),
        target_distance: 0.123,
        task_phase: 2,
        task_cycles: 1,
    };
    let cmd = RobotCommand {
        utime: 8,
        tick: 1,
        n_joints: 2,
        q: vec![1.5, -1.5],
        qd: vec![0.25, -0.25],
    };
    let safety = Safety {
        utime: 77,
        tick: 78,
        phi_max: -0.5,
        min_distance: 0.31,
        active_constraints: 2,
        intervened: true,
        fallback: false,
        closest_robot: v(0.6, 0.0, 0.3),
        closest_human: v(0.9, 0.0, 0.3),
        closest_link: 5,
        interventions: 40,
        closest_link_name: "link_5".into(),
    };
    let timing = Timing {
        utime: 1,
        tick: 2,
        period: 0.008,
        compute: 0.0013,
        jitter: 0.00002,
        deadline_misses: 1,
        lcm_dropped: 17,
        lcm_send_errors: 0,
        t_cell: 12.345678,
        tick_count: 3,
    };
    let faults = Faults {
        utime: 10,
        tick: 11,
        active: 0b100,
        n_kinds: 3,
        names: vec!["link_lost".into(), "estop".into(), "human_stale".into()],
        raised: vec![0, 1, 5],
    };
    let link = LinkHealth {
        utime: 20,
        tick: 21,
        connected: true,
        state_age: 0.002,
        point_in_flight: true,
        points_acked: 1000,
        ack_timeouts: 2,
        points_rejected: 1,
        reconnects: 0,
        motion_possible: true,
        fault_kind: 1,
        fault_name: "controller FAILURE".into(),
        fault_since: 4.5,
    };
    let input = HumanInput {
        utime: 1_765_000_000_000_000,
        wrist: v(0.8, 0.0, 0.3),
        has_elbow: false,
        elbow: v(0.0, 0.0, 0.0),
        action: HumanInput::ACTION_UNKNOWN,
    };
    let command = serocs_bridge::lcm::types::serocs::Command {
        utime: 1_765_000_000_000_001,
        request_id: 7,
        command: "stop".into(),
        sender: "cell-a console".into(),
    };
    let reply = CommandReply {
        utime: 1_765_000_000_004_000,
        request_id: 7,
        command: "stop".into(),
        accepted: true,
        message: "stopped: the robot holds until resume".into(),
    };
    vec![
        ("vec3_t", v(1.0, 2.0, 3.0).encode().unwrap()),
        ("human_observation_t", human.encode().unwrap()),
        ("human_state_t", state.encode().unwrap()),
        ("prediction_t", pred.encode().unwrap()),
        ("robot_state_t", robot.encode().unwrap()),
        ("robot_command_t", cmd.encode().unwrap()),
        ("plan_t", plan(3).encode().unwrap()),
        ("safety_t", safety.encode().unwrap()),
        ("timing_t", timing.encode().unwrap()),
        ("faults_t", faults.encode().unwrap()),
        ("link_health_t", link.encode().unwrap()),
        ("human_input_t", input.encode().unwrap()),
        ("command_t", command.encode().unwrap()),
        ("command_reply_t", reply.encode().unwrap()),
    ]
}

/// The same messages built by lcm-gen's Python code; prints `name hex` per type.
pub const PY_SAMPLES: &str = r#"
from serocs import *
def v(x, y, z):
    m = vec3_t(); m.x = x; m.y = y; m.z = z; return m
out = {}
out['vec3_t'] = v(1.0, 2.0, 3.0)
m = human_observation_t(); m.utime = 12345678; m.tick = 1543; m.tracked = True
m.wrist = v(0.8, -0.1, 0.3); m.has_elbow = True; m.elbow = v(1.0, -0.12, 0.41); m.action = 2
m.age = 0.061; m.observations = 247; m.rejected = 3; m.capture_t = 12.284678; m.source = "lcm"
m.n_reasons = 2; m.reasons = ["fingerprint", "too_fast"]; m.rejected_by_reason = [2, 1]
out['human_observation_t'] = m
m = human_state_t(); m.utime = -5; m.tick = 9; m.filtered = True; m.wrist = v(0.75, 0.05, 0.25)
m.velocity = v(-0.2, 0.0, 0.1); m.margin = 0.02; out['human_state_t'] = m
m = prediction_t(); m.utime = 3; m.tick = 4; m.predictor = "semi-adaptive"; m.valid = True; m.step = 0.05
m.horizon = 3; m.points = [v(0.7, 0.1, 0.3), v(0.69, 0.11, 0.31), v(0.68, 0.12, 0.32)]
m.has_uncertainty = True; m.std_dev = [0.01, 0.02, 0.04]; m.has_realised_error = False; m.realised_error = 0.0
out['prediction_t'] = m
m = robot_state_t(); m.utime = 8; m.tick = 1; m.n_joints = 6; m.joint_names = ["joint_%d" % i for i in range(1, 7)]
m.q = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6]; m.qd = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]; m.state_age = 0.004
m.flange = v(0.5, 0.38, 0.16); m.target_distance = 0.123; m.task_phase = 2; m.task_cycles = 1
out['robot_state_t'] = m
m = robot_command_t(); m.utime = 8; m.tick = 1; m.n_joints = 2; m.q = [1.5, -1.5]; m.qd = [0.25, -0.25]
out['robot_command_t'] = m
out['plan_t'] = make_plan(3)
m = safety_t(); m.utime = 77; m.tick = 78; m.phi_max = -0.5; m.min_distance = 0.31; m.active_constraints = 2
m.intervened = True; m.fallback = False; m.closest_robot = v(0.6, 0.0, 0.3); m.closest_human = v(0.9, 0.0, 0.3)
m.closest_link = 5; m.interventions = 40; m.closest_link_name = "link_5"; out['safety_t'] = m
m = timing_t(); m.utime = 1; m.tick = 2; m.period = 0.008; m.compute = 0.0013; m.jitter = 0.00002
m.deadline_misses = 1; m.lcm_dropped = 17; m.lcm_send_errors = 0; m.t_cell = 12.345678; m.tick_count = 3
out['timing_t'] = m
m = faults_t(); m.utime = 10; m.tick = 11; m.active = 4; m.n_kinds = 3
m.names = ["link_lost", "estop", "human_stale"]; m.raised = [0, 1, 5]; out['faults_t'] = m
m = link_health_t(); m.utime = 20; m.tick = 21; m.connected = True; m.state_age = 0.002; m.point_in_flight = True
m.points_acked = 1000; m.ack_timeouts = 2; m.points_rejected = 1; m.reconnects = 0; m.motion_possible = True
m.fault_kind = 1; m.fault_name = "controller FAILURE"; m.fault_since = 4.5
out['link_health_t'] = m
m = human_input_t(); m.utime = 1765000000000000; m.wrist = v(0.8, 0.0, 0.3); m.has_elbow = False
m.elbow = v(0.0, 0.0, 0.0); m.action = human_input_t.ACTION_UNKNOWN; out['human_input_t'] = m
m = command_t(); m.utime = 1765000000000001; m.request_id = 7; m.command = "stop"
m.sender = "cell-a console"; out['command_t'] = m
m = command_reply_t(); m.utime = 1765000000004000; m.request_id = 7; m.command = "stop"
m.accepted = True; m.message = "stopped: the robot holds until resume"; out['command_reply_t'] = m
for k, m in out.items():
    print(k, m.encode().hex())
"#;

/// A multicast URL on its own port so parallel tests do not hear each other.
pub fn url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304")
}
