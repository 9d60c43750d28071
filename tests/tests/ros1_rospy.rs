//! serocs' telemetry topics against rospy and tf2: a rospy subscriber receives every message
//! type (with md5 checks and deserialisation by Debian's genpy classes), the Python tf2
//! listener looks the tool frame up through latched /tf_static plus /tf, and `rostopic pub`
//! reaches serocs' human input.

mod ros1_support;

use msgs::Time;
use ros1_support::*;
use serocs_bridge::ros1::human_input::HumanInput;
use serocs_bridge::ros1::telemetry::{TelemetryConfig, TelemetryPublisher};
use serocs_bridge::ros1::tf::{FrameTransform, Isometry3, Translation3, UnitQuaternion, Vector3};
use serocs_control::telemetry::Telemetry;
use std::time::{Duration, Instant};

fn telemetry(i: u32) -> Telemetry {
    let mut t = Telemetry::empty("lr");
    t.tick = u64::from(i);
    // The session time of a 50 Hz publisher: /diagnostics follows it at its own rate.
    t.t = 0.02 * f64::from(i);
    // A new controller state every record, so joint_states and the robot's /tf go out each.
    t.robot.state_seq = u64::from(i) + 1;
    t.robot.q = [0.01 * f64::from(i), 0.2, 0.3, 0.0, -0.5, 0.0];
    t.human.tracked = true;
    t.human.wrist_raw = Vector3::new(0.8, -0.1, 0.3);
    t.human.wrist_filtered = Some(Vector3::new(0.8, -0.1, 0.3));
    t.prediction.valid = true;
    t.prediction.horizon = 4;
    for k in 0..4 {
        t.prediction.points[k] = Vector3::new(0.8 - 0.02 * k as f64, -0.1, 0.3);
        t.prediction.std_dev[k] = 0.01 * (k + 1) as f64;
    }
    t.plan.len = 5;
    for k in 0..5 {
        t.plan.flange[k] = Vector3::new(0.5, 0.05 * k as f64, 0.25);
    }
    t
}

/// A stand-in kinematic chain for TF: base_link → link_1 → tool0 (the real FK lives in
/// control; the bridge only forwards transforms).
fn links(i: u32) -> Vec<FrameTransform> {
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.001 * f64::from(i));
    vec![
        FrameTransform::new(
            "base_link",
            "link_1",
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.33), yaw),
        ),
        FrameTransform::new("link_1", "tool0", Isometry3::translation(0.4, 0.0, 0.2)),
    ]
}

#[test]
fn rospy_receives_every_message_type_and_tf2_finds_the_tool_frame() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs");
    let world = vec![FrameTransform::new(
        "world",
        "base_link",
        Isometry3::translation(0.1, 0.2, 0.0),
    )];
    let mut telemetry_pub = TelemetryPublisher::new(
        &node,
        TelemetryConfig::default(),
        &world,
        Duration::from_millis(100),
    )
    .unwrap();
    wait_registered(&node);
    // Publish from a thread at 50 Hz, as the bridge would.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let node = std::sync::Arc::new(node);
    let node2 = node.clone();
    let publisher = std::thread::spawn(move || {
        let mut i = 0;
        while !stop2.load(std::sync::atomic::Ordering::Relaxed) && i < 5000 {
            telemetry_pub.publish(node2.now(), &telemetry(i), &links(i), true);
            if i % 10 == 0 {
                node2.log(msgs::rosgraph_msgs::Log::INFO, "serocs test log line");
            }
            i += 1;
            std::thread::sleep(Duration::from_millis(20));
        }
    });

    let mut cmd = master.command(PYTHON);
    cmd.arg(script("ros1_receive_all.py")).arg("20").args([
        "/joint_states=sensor_msgs/JointState",
        "/tf=tf2_msgs/TFMessage",
        "/tf_static=tf2_msgs/TFMessage",
        "/serocs/human_markers=visualization_msgs/MarkerArray",
        "/serocs/prediction_markers=visualization_msgs/MarkerArray",
        "/serocs/plan_markers=visualization_msgs/MarkerArray",
        "/diagnostics=diagnostic_msgs/DiagnosticArray",
        "/rosout=rosgraph_msgs/Log",
    ]);
    let out = text(&run_bounded(cmd, Duration::from_secs(40)));
    let line = |topic: &str| {
        out.lines()
            .find(|l| l.contains(&format!("\"topic\": \"{topic}\"")))
            .unwrap_or_else(|| panic!("no line for {topic}: {out}"))
            .to_string()
    };
    for topic in [
        "/joint_states",
        "/tf",
        "/tf_static",
        "/diagnostics",
        "/rosout",
    ] {
        assert!(
            !line(topic).contains("missing"),
            "{topic} not received: {out}"
        );
    }
    assert!(
        line("/joint_states").contains("\"name\": [\"joint_1\", \"joint_2\""),
        "{out}"
    );
    // The robot's links (at the state's time) and the human (at the tick's) are two messages.
    assert!(
        line("/tf").contains("\"children\": [\"link_1\", \"tool0\"]")
            || line("/tf").contains("\"children\": [\"human_right_wrist\""),
        "{out}"
    );
    assert!(
        line("/tf_static").contains("\"children\": [\"base_link\"], \"parents\": [\"world\"]"),
        "{out}"
    );
    assert!(line("/diagnostics").contains("serocs: safety"), "{out}");
    assert!(line("/rosout").contains("serocs test log line"), "{out}");
    // Prediction: DELETEALL (SPHERE type, action 3) then 4 spheres (2) and a line strip (4).
    assert!(
        line("/serocs/prediction_markers").contains("\"types\": [2, 2, 2, 2, 2, 4]"),
        "{out}"
    );
    assert!(
        line("/serocs/plan_markers").contains("\"types\": [2, 4, 7]"),
        "{out}"
    );
    assert!(
        line("/serocs/human_markers").contains("serocs_human"),
        "{out}"
    );

    // The tool frame through the Python tf2 listener: world → base_link (latched static,
    // long published already) → link_1 → tool0 (/tf).
    let mut cmd = master.command(PYTHON);
    cmd.arg(script("ros1_tf2_lookup.py"))
        .args(["world", "tool0", "10"]);
    let out = text(&run_bounded(cmd, Duration::from_secs(30)));
    let ok = out
        .lines()
        .find(|l| l.starts_with("OK "))
        .unwrap_or_else(|| panic!("tf2: {out}"));
    let v: Vec<f64> = ok[3..]
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    // tool0 = world→base_link (0.1, 0.2, 0) ∘ Rz(yaw)·(0, 0, 0.33) ∘ (0.4, 0, 0.2); the yaw
    // is whatever tick tf2 used, read back from its quaternion (a rotation about z only).
    let yaw = 2.0 * v[5].atan2(v[6]);
    assert!(v[3].abs() < 1e-6 && v[4].abs() < 1e-6, "{ok}");
    let want = [0.1 + 0.4 * yaw.cos(), 0.2 + 0.4 * yaw.sin(), 0.53];
    for (got, want) in v[..3].iter().zip(want) {
        assert!((got - want).abs() < 1e-5, "{ok}: expected {want}");
    }

    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    publisher.join().unwrap();
}

#[test]
fn late_subscriber_gets_the_latched_tf_static() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_static");
    let mut tf = serocs_bridge::ros1::tf::TfBroadcaster::new(&node).unwrap();
    let stamp = Time { sec: 100, nsec: 0 };
    tf.send_static(
        stamp,
        &[FrameTransform::new(
            "world",
            "base_link",
            Isometry3::translation(1.0, 2.0, 3.0),
        )],
    );
    tf.send_static(
        stamp,
        &[FrameTransform::new(
            "world",
            "camera",
            Isometry3::translation(0.0, 0.0, 2.0),
        )],
    );
    wait_registered(&node);
    std::thread::sleep(Duration::from_millis(500));
    // Published once, long before this subscriber exists: only latching delivers it.
    let out = master.run(
        "/usr/bin/rostopic",
        &["echo", "-n", "1", "/tf_static"],
        Duration::from_secs(20),
    );
    assert!(
        out.contains("child_frame_id: \"base_link\"") && out.contains("child_frame_id: \"camera\""),
        "{out}"
    );
    assert!(out.contains("x: 1.0") && out.contains("z: 3.0"), "{out}");
    let mut cmd = master.command(PYTHON);
    cmd.arg(script("ros1_tf2_lookup.py"))
        .args(["world", "camera", "10"]);
    let out = text(&run_bounded(cmd, Duration::from_secs(30)));
    assert!(
        out.contains("OK 0.000000 0.000000 2.000000 0.000000 0.000000 0.000000 1.000000"),
        "{out}"
    );
    // Both subscribers exited; their connections must be released although nothing more is
    // ever published on /tf_static (the per-topic connection limit would fill up otherwise).
    let handle = node
        .advertise::<msgs::tf2_msgs::TFMessage>("/tf_static", true)
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while handle.subscriber_count() > 0 {
        assert!(Instant::now() < deadline, "closed subscribers still held");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn rostopic_pub_reaches_the_human_input() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_input");
    let mut input =
        HumanInput::new(&node, "human/right_wrist", "human/action", "base_link").unwrap();
    wait_registered(&node);
    let mut pub_wrist = master.command("/usr/bin/rostopic");
    pub_wrist.args([
        "pub",
        "-r",
        "10",
        "/human/right_wrist",
        "geometry_msgs/PointStamped",
        "{header: {frame_id: base_link}, point: {x: 0.75, y: -0.2, z: 0.35}}",
    ]);
    let mut wrist_child = pub_wrist
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut pub_action = master.command("/usr/bin/rostopic");
    pub_action.args([
        "pub",
        "-r",
        "10",
        "/human/action",
        "std_msgs/Int32",
        "data: 2",
    ]);
    let mut action_child = pub_action
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut wrist = None;
    let mut action = None;
    while Instant::now() < deadline && (wrist.is_none() || action.is_none()) {
        wrist = wrist.or(input.poll_wrist());
        action = action.or(input.poll_action());
        std::thread::sleep(Duration::from_millis(20));
    }
    terminate(&mut wrist_child);
    terminate(&mut action_child);
    let wrist = wrist.expect("a wrist observation from rostopic pub");
    assert_eq!(wrist.position, Vector3::new(0.75, -0.2, 0.35));
    assert_eq!(action, Some(2));
    assert_eq!(input.rejected(), 0);
}

#[test]
fn bridge_thread_publishes_pushed_telemetry_and_forwards_the_human() {
    use serocs_bridge::ros1::bridge_thread::MAX_LINK_FRAMES;
    use serocs_bridge::ros1::{Ros1Bridge, Ros1BridgeConfig, TelemetryFrame};
    let Some(master) = Master::start() else {
        return;
    };
    let mut cfg = Ros1BridgeConfig::new(NodeOptions::loopback(&master.uri(), "serocs_bridge"));
    cfg.link_frames = vec![
        ("base_link".into(), "link_1".into()),
        ("link_1".into(), "tool0".into()),
    ];
    cfg.robot_description = Some("<robot name=\"smoke\"/>".into());
    let bridge = Ros1Bridge::start(cfg).unwrap();
    wait_registered(bridge.node());
    let sender = bridge.telemetry_sender();
    let _t = Ticker::start(Duration::from_millis(20), move |i| {
        let mut link_poses = [Isometry3::identity(); MAX_LINK_FRAMES];
        link_poses[0] = Isometry3::translation(0.0, 0.0, 0.33);
        link_poses[1] = Isometry3::translation(0.4, 0.0, 0.2);
        sender.push(TelemetryFrame {
            telemetry: telemetry(i),
            link_poses,
            link_count: 2,
        });
    });
    let mut cmd = master.command(PYTHON);
    cmd.arg(script("ros1_tf2_lookup.py"))
        .args(["base_link", "tool0", "10"]);
    let out = text(&run_bounded(cmd, Duration::from_secs(30)));
    assert!(
        out.contains("OK 0.400000 0.000000 0.530000 0.000000 0.000000 0.000000 1.000000"),
        "{out}"
    );

    let mut pub_wrist = master.command("/usr/bin/rostopic");
    pub_wrist
        .args([
            "pub",
            "-r",
            "10",
            "/human/right_wrist",
            "geometry_msgs/PointStamped",
            "{header: {frame_id: base_link}, point: {x: 0.6, y: 0.1, z: 0.2}}",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    let mut child = pub_wrist.spawn().unwrap();
    let human = bridge.human_receiver();
    let sample = human.pop_timeout(Duration::from_secs(20));
    terminate(&mut child);
    assert_eq!(
        sample.expect("a human sample").wrist,
        Vector3::new(0.6, 0.1, 0.2)
    );
    let desc = master.run(
        "/usr/bin/rosparam",
        &["get", "/robot_description"],
        Duration::from_secs(10),
    );
    assert!(desc.contains("smoke"), "{desc}");
    bridge.shutdown();
}
