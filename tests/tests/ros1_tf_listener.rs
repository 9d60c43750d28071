//! serocs' TF listener against the real tf publishers: a rospy tracker publishes the wrist in
//! `camera_link`, and the lab relates `camera_link` to `base_link` with tf2_ros'
//! `static_transform_publisher` (latched `/tf_static`, started before serocs) or tf's
//! (yaw-pitch-roll, republished on a period). serocs must hand the control loop the wrist in
//! `base_link` within 1 mm, and with no transform it must reject and count the points
//! instead of using them in the wrong frame.

mod ros1_support;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use ros1_support::*;
use serocs_bridge::queue::DropOldest;
use serocs_bridge::ros1::bridge_thread::HumanSample;
use serocs_bridge::ros1::tf_listener::TfListenerStats;
use serocs_bridge::ros1::{Ros1Bridge, Ros1BridgeConfig};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// The tracker's wrist, in `camera_link`.
const WRIST_IN_CAMERA: [f64; 3] = [0.1, -0.2, 1.5];

fn bridge(master: &Master) -> Ros1Bridge {
    let cfg = Ros1BridgeConfig::new(NodeOptions::loopback(&master.uri(), "serocs_tf"));
    assert!(cfg.tf.is_some(), "the TF listener runs by default");
    let bridge = Ros1Bridge::start(cfg).unwrap();
    wait_registered(bridge.node());
    bridge
}

/// The rospy tracker publishing the wrist in `camera_link` at 50 Hz.
fn tracker(master: &Master) -> Child {
    tracker_at(master, WRIST_IN_CAMERA)
}

/// The rospy tracker publishing `wrist` in `camera_link` at 50 Hz.
fn tracker_at(master: &Master, wrist: [f64; 3]) -> Child {
    let [x, y, z] = wrist.map(|v| v.to_string());
    let mut c = master.command(PYTHON);
    c.arg(script("ros1_wrist_pub.py"))
        .args(["/human/right_wrist", "camera_link", &x, &y, &z, "50"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c.spawn().expect("the rospy tracker starts")
}

/// Waits until `topic` has a publisher on the master (bounded).
fn wait_published(master: &Master, topic: &str) {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let out = master.run(
            "/usr/bin/rostopic",
            &["list", "-p"],
            Duration::from_secs(10),
        );
        if out.lines().any(|l| l.trim() == topic) {
            return;
        }
        assert!(Instant::now() < deadline, "no publisher of {topic}: {out}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The TF listener's counters once `done` holds for them (at most 5 s later).
fn settled_stats(bridge: &Ros1Bridge, done: impl Fn(&TfListenerStats) -> bool) -> TfListenerStats {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let stats = bridge.tf_stats().expect("the TF listener runs");
        if done(&stats) || Instant::now() > deadline {
            return stats;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn first_sample(human: &DropOldest<HumanSample>, within: Duration) -> Option<HumanSample> {
    human.pop_timeout(within)
}

fn expected(t: &Isometry3<f64>) -> Vector3<f64> {
    t.transform_point(&Point3::from(Vector3::from(WRIST_IN_CAMERA)))
        .coords
}

fn assert_within_1mm(got: Vector3<f64>, want: Vector3<f64>) {
    assert!(
        (got - want).norm() < 1e-3,
        "wrist {got:?} in base_link, expected {want:?} ({} m off)",
        (got - want).norm()
    );
}

/// A camera pose that exercises every axis of the rotation.
fn camera_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.5, -0.3, 1.2),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    )
}

/// tf2_ros' static_transform_publisher `x y z qx qy qz qw base_link camera_link`.
fn tf2_static_publisher(master: &Master, exe: &std::path::Path, pose: &Isometry3<f64>) -> Child {
    let v = pose.translation.vector;
    let q = pose.rotation.coords;
    let args: Vec<String> = [v.x, v.y, v.z, q[0], q[1], q[2], q[3]]
        .iter()
        .map(|x| format!("{x:.12}"))
        .chain(["base_link".into(), "camera_link".into()])
        .collect();
    let mut c = master.command(exe.to_str().unwrap());
    c.args(&args).stdout(Stdio::null()).stderr(Stdio::null());
    c.spawn().expect("static_transform_publisher starts")
}

#[test]
fn a_static_transform_latched_before_serocs_started_maps_the_camera_wrist() {
    let Some(stp) = serocs_tests::require_peer("/usr/lib/tf2_ros/static_transform_publisher")
    else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let pose = camera_pose();
    let mut stp = tf2_static_publisher(&master, &stp, &pose);
    // The transform is published (once, latched) before serocs exists.
    wait_published(&master, "/tf_static");
    let bridge = bridge(&master);
    let mut tracker = tracker(&master);
    let sample = first_sample(&bridge.human_receiver(), Duration::from_secs(30));
    // The counters are the bridge thread's snapshot after its pass: give it that pass.
    let stats = settled_stats(&bridge, |s| s.points_transformed >= 1);
    terminate(&mut tracker);
    terminate(&mut stp);
    let sample = sample.unwrap_or_else(|| panic!("no wrist sample; TF listener {stats:?}"));
    assert_within_1mm(sample.wrist, expected(&pose));
    assert!(stats.buffer.stored >= 1, "{stats:?}");
    assert!(stats.points_transformed >= 1, "{stats:?}");
    assert_eq!(stats.buffer.rejected_total(), 0, "{stats:?}");
    bridge.shutdown();
}

#[test]
fn tf_static_transform_publisher_with_yaw_pitch_roll_maps_the_camera_wrist() {
    let Some(stp) = serocs_tests::require_peer("/usr/lib/tf/static_transform_publisher") else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let (yaw, pitch, roll) = (0.7, 0.25, -0.4);
    // tf's `yaw pitch roll` is R = Rz(yaw) · Ry(pitch) · Rx(roll), nalgebra's Euler order.
    let pose = Isometry3::from_parts(
        Translation3::new(0.2, 0.4, 0.9),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    );
    let bridge = bridge(&master);
    let mut c = master.command(stp.to_str().unwrap());
    c.args([
        "0.2",
        "0.4",
        "0.9",
        &yaw.to_string(),
        &pitch.to_string(),
        &roll.to_string(),
        "base_link",
        "camera_link",
        "100",
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    let mut stp = c.spawn().expect("tf's static_transform_publisher starts");
    let mut tracker = tracker(&master);
    let human = bridge.human_receiver();
    // Several samples in a row, so the lookups hit the republished (and re-stamped) history,
    // not only the first transform.
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    while got.len() < 20 && Instant::now() < deadline {
        if let Some(s) = human.pop_timeout(Duration::from_millis(200)) {
            got.push(s);
        }
    }
    let stats = bridge.tf_stats();
    terminate(&mut tracker);
    terminate(&mut stp);
    assert!(
        got.len() >= 20,
        "{} samples; TF listener {stats:?}",
        got.len()
    );
    for s in &got {
        assert_within_1mm(s.wrist, expected(&pose));
    }
    bridge.shutdown();
}

#[test]
fn without_a_transform_points_are_rejected_and_counted_until_one_appears() {
    let Some(stp) = serocs_tests::require_peer("/usr/lib/tf2_ros/static_transform_publisher")
    else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let bridge = bridge(&master);
    let human = bridge.human_receiver();
    let mut tracker = tracker(&master);
    // No transform of camera_link exists: nothing may reach the control loop, and every
    // point is counted as unresolved.
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(s) = human.pop_timeout(Duration::from_millis(100)) {
            panic!("a wrist in camera_link reached the loop with no transform: {s:?}");
        }
        let unresolved = bridge.tf_stats().map_or(0, |s| s.points_unresolved);
        if unresolved >= 10 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the tracker's points were not counted: {:?}",
            bridge.tf_stats()
        );
    }
    let before = bridge.tf_stats().expect("the TF listener runs");
    assert_eq!(before.points_transformed, 0, "{before:?}");
    // The lab starts its static transform: the same stream is now used, transformed.
    let pose = camera_pose();
    let mut stp = tf2_static_publisher(&master, &stp, &pose);
    let sample = first_sample(&human, Duration::from_secs(30));
    let after = bridge.tf_stats();
    terminate(&mut tracker);
    terminate(&mut stp);
    let sample = sample.unwrap_or_else(|| panic!("no sample once the transform exists: {after:?}"));
    assert_within_1mm(sample.wrist, expected(&pose));
    bridge.shutdown();
}

#[test]
fn serocs_run_sees_the_camera_wrist_in_base_link() {
    use serocs_bridge::ros1::msgs::tf2_msgs::TFMessage;
    let Some(stp) = serocs_tests::require_peer("/usr/lib/tf2_ros/static_transform_publisher")
    else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let serocs = serocs_tests::serocs_binary();
    // A wrist 0.9 m in front of the robot, as the camera sees it.
    let pose = camera_pose();
    let want = Vector3::new(0.9, 0.3, 0.4);
    let in_camera = pose.inverse().transform_point(&Point3::from(want)).coords;
    let mut stp = tf2_static_publisher(&master, &stp, &pose);
    let mut tracker = tracker_at(&master, [in_camera.x, in_camera.y, in_camera.z]);
    let mut run = master.command(serocs.to_str().unwrap());
    run.current_dir(serocs_tests::workspace_root())
        .args(["run", "--duration", "20", "--quiet"])
        .args(["--set", "human.source=ros", "--set", "lcm.enabled=false"])
        .args(["--set", &format!("ros.master_uri={}", master.uri())])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut run = run.spawn().expect("serocs run starts");
    // serocs publishes the observed wrist as the `human_right_wrist` frame in base_link.
    let probe = master.node("tf_probe");
    let tf = probe.subscribe::<TFMessage>("/tf", 64).unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut seen = None;
    while seen.is_none() && Instant::now() < deadline {
        let Some(msg) = tf.recv_timeout(Duration::from_millis(200)) else {
            continue;
        };
        seen = msg
            .transforms
            .iter()
            .find(|t| t.child_frame_id == "human_right_wrist")
            .map(|t| {
                assert_eq!(t.header.frame_id, "base_link");
                let v = &t.transform.translation;
                Vector3::new(v.x, v.y, v.z)
            });
    }
    terminate(&mut tracker);
    terminate(&mut stp);
    terminate(&mut run);
    let stderr = run
        .wait_with_output()
        .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
        .unwrap_or_default();
    let got = seen.unwrap_or_else(|| panic!("no human_right_wrist on /tf; serocs said:\n{stderr}"));
    assert_within_1mm(got, want);
}
