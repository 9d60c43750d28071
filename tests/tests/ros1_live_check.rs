//! `serocs run` against a real rosmaster, checked the way a lab's tools see it (issue #13):
//! `robot_description` is written again when the master restarts (its parameter server starts
//! empty), and a `rosbag record` of every published topic over a 10 s run, read back with the
//! rosbag Python module, holds only finite numbers, stamps that never go backwards (per child
//! frame on `/tf`), an increasing `/tf` seq, `/diagnostics` at `ros.diagnostics_hz` and one
//! `/joint_states` per new controller state (not the same state re-stamped every tick).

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

/// `serocs run` on `master` for `seconds`, LCM off, with extra `--set`s.
fn serocs_run(master: &Master, seconds: u32, sets: &[&str]) -> Reaper {
    let mut cmd = Command::new(serocs_binary());
    cmd.current_dir(workspace_root())
        .args(["run", "--duration", &seconds.to_string(), "--quiet"])
        .args(["--set", "lcm.enabled=false"])
        .args(["--set", &format!("ros.master_uri={}", master.uri())]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    Reaper(
        cmd.env("ROS_MASTER_URI", master.uri())
            .env("ROS_IP", "127.0.0.1")
            .env("ROS_HOME", master.home.path())
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serocs starts"),
    )
}

/// `/robot_description` as the master holds it (rospy's `get_param`, so the text is not
/// YAML-escaped as `rosparam get` prints it); empty when unset or the master does not answer.
fn robot_description(master: &Master) -> String {
    let mut py = master.command(PYTHON);
    py.arg("-c").arg(
        "import rospy, sys\ntry:\n    sys.stdout.write(rospy.get_param('/robot_description'))\nexcept KeyError:\n    pass",
    );
    String::from_utf8_lossy(&run_bounded(py, Duration::from_secs(10)).stdout).into_owned()
}

/// Polls until `rosparam get /robot_description` contains `what` (bounded).
fn wait_description(master: &Master, what: &str, within: Duration) -> Result<(), String> {
    let deadline = Instant::now() + within;
    loop {
        let got = robot_description(master);
        if got.contains(what) {
            return Ok(());
        }
        if Instant::now() > deadline {
            return Err(got);
        }
        std::thread::sleep(Duration::from_millis(300));
    }
}

/// The robot element of serocs' embedded LR Mate 200iD/7L URDF.
const URDF_MARK: &str = "<robot name=\"fanuc_lrmate200id7l\"";

#[test]
fn robot_description_is_written_again_after_a_master_restart() {
    let Some(mut master) = Master::start() else {
        return;
    };
    let mut child = serocs_run(&master, 40, &[]);
    let (out, err) = (drain(child.0.stdout.take()), drain(child.0.stderr.take()));
    // Generous: the machine may be loaded.
    wait_description(&master, URDF_MARK, Duration::from_secs(30))
        .unwrap_or_else(|got| panic!("robot_description not set at start: {got:?}"));
    assert!(
        robot_description(&master).contains("<link name=\"link_6\""),
        "the URDF lacks link_6"
    );

    // The master dies and a new one comes up on the same port: its parameter server is empty
    // until serocs registers again.
    let port = master.port;
    master.stop();
    let _old = master;
    let master = Master::start_with("/usr/bin/rosmaster".into(), port);
    if let Err(got) = wait_description(&master, URDF_MARK, Duration::from_secs(15)) {
        drop(child);
        panic!(
            "robot_description not written again after the master restarted: {got:?}\nserocs stderr:\n{}",
            err.join().unwrap_or_default()
        );
    }

    // The lab's own value, set after that, is left alone: serocs offers its URDF on
    // registration only, not on every probe of the master.
    let lab = "<robot name=\"lab_cell\"><link name=\"lab_base\"/></robot>";
    let set = master.run(
        "/usr/bin/rosparam",
        &["set", "/robot_description", lab],
        Duration::from_secs(10),
    );
    assert!(
        robot_description(&master).contains("lab_base"),
        "rosparam set failed: {set}"
    );
    std::thread::sleep(Duration::from_secs(2));
    let got = robot_description(&master);
    assert!(
        got.contains("lab_base") && !got.contains("fanuc_lrmate200id7l"),
        "the lab's robot_description was overwritten: {got}"
    );
    assert!(
        child.0.try_wait().unwrap().is_none(),
        "serocs ended early: {}",
        out.join().unwrap_or_default()
    );
}

/// Every topic `serocs run` publishes (default node name `serocs`).
const TOPICS: [&str; 8] = [
    "/joint_states",
    "/serocs/command",
    "/tf",
    "/tf_static",
    "/diagnostics",
    "/serocs/human_markers",
    "/serocs/prediction_markers",
    "/serocs/plan_markers",
];

/// The measurements of `tests/scripts/ros1_bag_check.py` for one topic.
#[derive(Debug, Default)]
struct TopicStats {
    count: u64,
    span: f64,
    distinct: u64,
    repeated: u64,
}

#[test]
fn every_published_ros_message_is_finite_monotonic_and_at_its_rate() {
    let Some(master) = Master::start() else {
        return;
    };
    // Built before the bag starts, so the recording covers the whole run.
    serocs_binary();
    let bag = master.home.path().join("live.bag");
    let mut record = master.command("/usr/bin/rosbag");
    record
        .arg("record")
        .arg("-O")
        .arg(&bag)
        .args(TOPICS)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut recorder = Reaper(record.spawn().expect("rosbag record starts"));
    std::thread::sleep(Duration::from_secs(2));

    const HZ: f64 = 5.0;
    let mut child = serocs_run(&master, 10, &[&format!("ros.diagnostics_hz={HZ}")]);
    let (out, err) = (drain(child.0.stdout.take()), drain(child.0.stderr.take()));
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "serocs run --duration 10 did not end"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
    assert!(status.success(), "serocs failed: {out}\n{err}");
    // SIGINT: rosbag closes the bag (renames .bag.active) and exits.
    let _ = Command::new("kill")
        .args(["-INT", &recorder.0.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(20);
    while recorder.0.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "rosbag record did not stop");
        std::thread::sleep(Duration::from_millis(100));
    }
    // rosbag's Python wrapper forwards SIGINT to its recorder and exits at once; the recorder
    // closes the bag (renames live.bag.active) after, later under load: wait for it, bounded.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !bag.exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(bag.exists(), "no bag at {}", bag.display());

    let mut py = master.command(PYTHON);
    py.arg(script("ros1_bag_check.py")).arg(&bag);
    let report = text(&run_bounded(py, Duration::from_secs(50)));
    let json: serde_json::Value = report
        .lines()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no report from the bag check: {report}"));
    let topic = |name: &str| -> TopicStats {
        let t = &json["topics"][name];
        let f = |k: &str| t[k].as_f64().unwrap_or(0.0);
        TopicStats {
            count: t["count"].as_u64().unwrap_or(0),
            span: f("last") - f("first"),
            distinct: t["distinct"].as_u64().unwrap_or(0),
            repeated: t["repeated"].as_u64().unwrap_or(0),
        }
    };
    for name in TOPICS {
        assert!(topic(name).count > 0, "nothing recorded on {name}: {json}");
    }
    assert_eq!(
        json["nonfinite"].as_array().map(Vec::len),
        Some(0),
        "non-finite fields: {}",
        json["nonfinite"]
    );
    assert_eq!(
        json["backwards_count"].as_u64(),
        Some(0),
        "stamps went backwards: {}",
        json["backwards"]
    );
    assert_eq!(
        json["tf_seq_not_increasing"].as_u64(),
        Some(0),
        "/tf header.seq did not increase"
    );
    assert_eq!(
        topic("/tf_static").count,
        1,
        "/tf_static is one latched message"
    );

    // /diagnostics at ros.diagnostics_hz, not the control rate.
    let diag = topic("/diagnostics");
    let expected = HZ * diag.span + 1.0;
    assert!(
        diag.span > 8.0 && (diag.count as f64 - expected).abs() <= 0.2 * expected + 2.0,
        "/diagnostics: {} messages over {:.2} s at {HZ} Hz",
        diag.count,
        diag.span
    );

    // /joint_states once per new controller state (about every 24 ms), the setpoint on
    // ~command at the control rate (125 Hz).
    let joints = topic("/joint_states");
    let command = topic("/serocs/command");
    let per_s = |t: &TopicStats| t.count as f64 / t.span.max(1e-9);
    eprintln!(
        "/joint_states: {} messages, {} distinct positions, {} repeated under a new stamp, {:.1}/s; /serocs/command {:.1}/s",
        joints.count,
        joints.distinct,
        joints.repeated,
        per_s(&joints),
        per_s(&command)
    );
    assert!(
        joints.span > 8.0,
        "/joint_states spans {:.2} s",
        joints.span
    );
    assert!(
        (30.0..=50.0).contains(&per_s(&joints)),
        "/joint_states at {:.1}/s: not once per controller state (~41.7/s)",
        per_s(&joints)
    );
    // A held arm legitimately reports the same position in new states, so a bound and not
    // zero; the defect repeated two of every three messages.
    assert!(
        joints.repeated * 4 <= joints.count,
        "/joint_states: {} of {} messages repeat the previous position under a new stamp ({} distinct)",
        joints.repeated,
        joints.count,
        joints.distinct
    );
    assert!(
        per_s(&command) > 100.0,
        "/serocs/command at {:.1}/s, not the control rate",
        per_s(&command)
    );
}
