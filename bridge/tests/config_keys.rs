//! Every key docs/serocs.toml documents is read: set to another valid value, it changes what
//! `serocs run` is started with — the cell configuration, the controller link, the human
//! feed, LCM, the ROS node, the recording, the fault drills or the loop — as the
//! configuration's builders make them (`RunConfig::cell_config` and `config::settings`). A
//! key that parses but that nothing reads fails here, and so does a documented key this test
//! has no alternative value for: a new key needs one, which is the point.

use std::path::Path;

use serocs_bridge::config::RunConfig;
use serocs_control::motion::JointVector;

const DOC: &str = include_str!("../../docs/serocs.toml");

/// Everything `serocs run` is started with, as text (several parts have no `PartialEq`; the
/// `Debug` form shows every field).
fn effective(c: &RunConfig) -> Vec<(&'static str, String)> {
    let q0 = JointVector::from([0.0, 0.1, 0.2, 0.0, -0.3, 0.0]);
    let motion = "127.0.0.1:40000".parse().unwrap();
    let state = "127.0.0.1:40002".parse().unwrap();
    let link = c.controller_link(q0).unwrap();
    let sim_client = link.client_for(motion, state);
    let no_env = |_: &str| None::<String>;
    vec![
        ("cell", format!("{:?}", c.cell_config(c.predictor.kind))),
        ("models", format!("{:?}", c.model_source())),
        ("robot", format!("{:?}", c.robot_urdf())),
        ("task", format!("{:?}", c.task_file())),
        ("trajectory", format!("{:?}", c.trajectory_following())),
        ("controller", format!("{link:?} {sim_client:?}")),
        ("human feed", format!("{:?}", c.human_feed().unwrap())),
        ("lcm", format!("{:?}", c.lcm_telemetry().unwrap())),
        ("ros", format!("{:?}", c.ros_settings::<&str>(&[], no_env))),
        ("record", format!("{:?}", c.recording())),
        ("drills", format!("{:?}", c.faults.injections().unwrap())),
        ("loop", format!("{:?}", c.loop_settings())),
    ]
}

/// The leaf key paths of a TOML table: `ssa.d_min`, `ssa.radii.wrist` (arrays are values).
fn leaf_keys(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaf_keys(&path, t, out),
            _ => out.push(path),
        }
    }
}

/// Another valid value for `key`, and the overrides under which the key matters (what the
/// documentation says: the controller's address is read in mode `fanuc`, a recording's
/// settings when recording, …).
fn alternative(key: &str, dirs: &Dirs) -> Option<(Vec<String>, String)> {
    let csv = |v: &str| {
        (
            vec![
                "human.source=csv".to_string(),
                format!("human.csv={}", dirs.a),
            ],
            v.to_string(),
        )
    };
    let plain = |v: &str| (Vec::new(), v.to_string());
    let with = |ctx: &[&str], v: &str| (ctx.iter().map(|s| s.to_string()).collect(), v.to_string());
    Some(match key {
        "controller.mode" => plain("fanuc"),
        "robot.urdf" => plain(&format!("\"{}\"", dirs.urdf)),
        "predictor.train_at_start" => plain("true"),
        "task.file" => plain(&format!("\"{}\"", dirs.task)),
        "task.source" => plain("\"ros\""),
        "task.goal_tolerance_rad" => with(&["task.source=\"ros\""], "0.02"),
        "task.path_tolerance_rad" => with(&["task.source=\"ros\""], "0.3"),
        "task.path_timeout_s" => with(&["task.source=\"ros\""], "4.0"),
        "task.goal_time_tolerance_s" => with(&["task.source=\"ros\""], "2.0"),
        "controller.address" => with(&["controller.mode=fanuc"], "10.0.0.5"),
        "controller.motion_port" => with(&["controller.mode=fanuc"], "12000"),
        "controller.state_port" => with(&["controller.mode=fanuc"], "12002"),
        "controller.endianness" => plain("little"),
        "controller.j23_coupling" => plain("0.0"),
        "controller.speed_override" => plain("0.2"),
        "controller.resume" => plain("\"operator\""),
        "sim.joint_range_scale" => plain("0.5"),
        "sim.speed_override" => plain("0.2"),
        "human.source" => plain("ros"),
        "human.topic" => plain("/vision/wrist"),
        "human.frame" => plain("world"),
        "human.channel" => with(&["human.source=lcm"], "\"LAB_WRIST\""),
        "human.csv" => csv(&dirs.b),
        "human.placement" => csv("identity"),
        "human.anchor" => csv("[0.9, -0.2, 0.1]"),
        "human.frame_rate_hz" => csv("30.0"),
        "human.motions" => plain("[3, 2]"),
        "human.seed" => plain("7"),
        "human.workspace_min" => plain("[-1.0, -1.5, -1.0]"),
        "human.workspace_max" => plain("[2.0, 1.5, 2.0]"),
        "human.max_speed_mps" => plain("2.5"),
        "human.jump_tolerance_m" => plain("0.03"),
        "human.max_clock_lead_s" => with(&["human.source=lcm"], "0.1"),
        "predictor.kind" => plain("lr-rls"),
        "predictor.model" => plain(&dirs.model),
        "predictor.past" => plain("4"),
        "predictor.future" => plain("2"),
        "predictor.lambda1" => plain("0.99"),
        "predictor.lambda2" => plain("0.0"),
        "ssa.d_min" => plain("0.2"),
        "ssa.k_phi" => plain("0.4"),
        "ssa.eta" => plain("0.5"),
        "ssa.q_weights" => plain("[1.0, 1.0, 2.0, 1.0, 1.0, 1.0]"),
        "ssa.radii.wrist" | "cfs.radii.wrist" => plain("0.1"),
        "ssa.radii.forearm" | "cfs.radii.forearm" => plain("0.06"),
        "ssa.velocity_scale" => plain("0.8"),
        "ssa.retreat_scale" => plain("0.3"),
        "ssa.d_stop" => plain("0.02"),
        "ssa.resume_after_s" => plain("2.5"),
        "cfs.horizon" => plain("30"),
        "cfs.dt" => plain("0.05"),
        "cfs.w_goal" => plain("2.0"),
        "cfs.w_terminal" => plain("5.0"),
        "cfs.w_vel" => plain("0.1"),
        "cfs.w_acc" => plain("0.01"),
        "cfs.velocity_scale" => plain("0.5"),
        "cfs.static_clearance" => plain("0.03"),
        "cfs.human_clearance" => plain("0.25"),
        "cfs.separation_speed" => plain("0.2"),
        "cfs.tolerance" => plain("0.002"),
        "cfs.cost_tolerance" => plain("0.002"),
        "cfs.max_iterations" => plain("12"),
        "replan.distance" => plain("0.4"),
        "replan.interval" => plain("0.6"),
        "replan.in_tick" => plain("true"),
        "rates.control_hz" => plain("250.0"),
        "rates.human_hz" => plain("30.0"),
        "lcm.enabled" => plain("false"),
        "lcm.url" => plain("\"udpm://239.255.76.67:7668?ttl=1\""),
        "lcm.channel_prefix" => plain("CELL2_"),
        "lcm.log_path" => plain("run.lcmlog"),
        "ros.diagnostics_hz" => plain("5.0"),
        "ros.enabled" => plain("false"),
        "ros.master_uri" => plain("\"http://10.0.0.2:11311\""),
        "ros.node_name" => plain("serocs_arm"),
        "ros.namespace" => plain("/lab"),
        "ros.tf_links" => plain("robot_state_publisher"),
        "record.enabled" => plain("true"),
        "record.path" => with(&["record.enabled=true"], "other.mcap"),
        "record.chunk_size_kib" => with(&["record.enabled=true"], "512"),
        "record.flush_interval_s" => with(&["record.enabled=true"], "0.5"),
        "record.queue_capacity" => with(&["record.enabled=true"], "100"),
        "record.compress" => with(&["record.enabled=true"], "false"),
        "faults.human_stale_after_s" => plain("0.3"),
        "faults.human_lost_after_s" => plain("1.5"),
        "faults.state_stale_after_s" => plain("0.2"),
        "faults.inject" => plain("[\"estop@1+1\"]"),
        "run.duration_s" => plain("10.0"),
        "run.status_line" => plain("false"),
        "run.realtime_priority" => plain("0"),
        _ => return None,
    })
}

/// Paths the alternatives need to exist (`human.csv`, `predictor.model` are checked).
struct Dirs {
    a: String,
    b: String,
    model: String,
    urdf: String,
    task: String,
}

fn config(flags: &[String]) -> RunConfig {
    RunConfig::from_sources(None::<&Path>, flags)
        .unwrap_or_else(|e| panic!("{flags:?} should be valid: {e}"))
}

#[test]
fn every_documented_key_changes_what_serocs_run_is_started_with() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    std::fs::create_dir(&a).unwrap();
    std::fs::create_dir(&b).unwrap();
    let model = tmp.path().join("models.json");
    std::fs::write(&model, "{}").unwrap();
    let urdf = tmp.path().join("lab.urdf");
    std::fs::write(&urdf, serocs_control::robot::LRMATE200ID7L_URDF).unwrap();
    let task = tmp.path().join("lab-task.toml");
    std::fs::write(&task, serocs_control::task::FETCH_TOML).unwrap();
    let dirs = Dirs {
        task: task.display().to_string(),
        urdf: urdf.display().to_string(),
        a: a.display().to_string(),
        b: b.display().to_string(),
        model: model.display().to_string(),
    };

    let doc: toml::Table = toml::from_str(DOC).unwrap();
    let mut keys = Vec::new();
    leaf_keys("", &doc, &mut keys);
    assert!(
        keys.len() > 60,
        "parsed {} keys from docs/serocs.toml",
        keys.len()
    );
    let mut unread = Vec::new();
    for key in &keys {
        let Some((context, value)) = alternative(key, &dirs) else {
            panic!("docs/serocs.toml documents `{key}`: give it an alternative value here");
        };
        let base = config(&context);
        let mut flags = context.clone();
        flags.push(format!("{key}={value}"));
        let changed = config(&flags);
        assert_ne!(
            base, changed,
            "{key}={value} did not change the configuration"
        );
        let (before, after) = (effective(&base), effective(&changed));
        let parts: Vec<_> = before
            .iter()
            .zip(&after)
            .filter(|(b, a)| b.1 != a.1)
            .map(|(b, _)| b.0)
            .collect();
        if parts.is_empty() {
            unread.push(format!("{key}={value} (with {context:?})"));
        }
    }
    assert!(
        unread.is_empty(),
        "documented but not read by serocs run:\n{}",
        unread.join("\n")
    );
}

#[test]
fn the_annotated_file_is_the_default_and_valid() {
    assert_eq!(
        RunConfig::parse(DOC, "docs/serocs.toml").unwrap(),
        RunConfig::default()
    );
    RunConfig::default().validate().unwrap();
}
