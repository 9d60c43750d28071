//! Smoke test of `docs/rviz/serocs.rviz` in stock rviz 1.14 under Xvfb: rviz loads the config,
//! subscribes to every serocs display topic (as `rostopic info` reports) and stays up while
//! serocs publishes. Pixels are not checked: without a window manager rviz 1.14 ignores the
//! config's window geometry and its render panel is squeezed to nothing by the dock.

mod ros1_support;

use ros1_support::*;
use serocs_bridge::ros1::Value;
use serocs_bridge::ros1::telemetry::{TelemetryConfig, TelemetryPublisher};
use serocs_bridge::ros1::tf::{FrameTransform, Isometry3, Translation3, UnitQuaternion, Vector3};
use serocs_control::telemetry::Telemetry;
use std::process::Stdio;
use std::time::{Duration, Instant};

const URDF: &str = r#"<robot name="smoke">
  <link name="base_link"><visual><geometry><cylinder radius="0.08" length="0.33"/></geometry></visual></link>
  <link name="link_1"><visual><geometry><box size="0.4 0.06 0.06"/></geometry></visual></link>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute"><parent link="base_link"/><child link="link_1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="joint_2" type="revolute"><parent link="link_1"/><child link="tool0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"#;

fn telemetry() -> Telemetry {
    let mut t = Telemetry::empty("lr");
    t.human.tracked = true;
    t.human.wrist_raw = Vector3::new(0.8, -0.1, 0.3);
    t.human.wrist_filtered = Some(Vector3::new(0.78, -0.1, 0.3));
    t.prediction.valid = true;
    t.prediction.horizon = 8;
    for k in 0..8 {
        t.prediction.points[k] = Vector3::new(0.75 - 0.03 * k as f64, -0.1 + 0.02 * k as f64, 0.3);
        t.prediction.std_dev[k] = 0.01 * (k + 1) as f64;
    }
    t.plan.len = 20;
    for k in 0..20 {
        t.plan.flange[k] = Vector3::new(0.5, -0.38 + 0.04 * k as f64, 0.2);
    }
    t
}

#[test]
fn stock_rviz_opens_the_serocs_config() {
    let Some(rviz) = serocs_tests::require_peer("/usr/bin/rviz") else {
        return;
    };
    let Some(xvfb) = serocs_tests::require_peer("/usr/bin/Xvfb") else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_rviz");
    node.set_param_if_absent("/robot_description", Value::str(URDF))
        .unwrap();
    let mut telemetry_pub = TelemetryPublisher::new(
        &node,
        TelemetryConfig::default(),
        &[],
        std::time::Duration::from_millis(500),
    )
    .unwrap();
    wait_registered(&node);
    let node = std::sync::Arc::new(node);
    let n2 = node.clone();
    let _t = Ticker::start(Duration::from_millis(33), move |i| {
        let links = [
            FrameTransform::new(
                "base_link",
                "link_1",
                Isometry3::translation(0.0, 0.0, 0.33),
            ),
            FrameTransform::new(
                "link_1",
                "tool0",
                Isometry3::from_parts(
                    Translation3::new(0.4, 0.0, 0.0),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.01 * f64::from(i % 100)),
                ),
            ),
        ];
        let mut t = telemetry();
        // A new controller state each time, so the robot's link frames go out each time.
        t.robot.state_seq = u64::from(i) + 1;
        t.t = 0.033 * f64::from(i);
        telemetry_pub.publish(n2.now(), &t, &links, true);
    });

    let display = (0..50)
        .map(|k| 90 + (std::process::id() as usize + k) % 400)
        .find(|d| !std::path::Path::new(&format!("/tmp/.X{d}-lock")).exists())
        .expect("a free X display");
    let display = format!(":{display}");
    let mut x = std::process::Command::new(xvfb);
    x.args([
        display.as_str(),
        "-screen",
        "0",
        "1280x1024x24",
        "-nolisten",
        "tcp",
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    let mut xserver = x.spawn().unwrap();
    std::thread::sleep(Duration::from_secs(1));
    let config = serocs_tests::workspace_root().join("docs/rviz/serocs.rviz");
    let mut r = master.command(rviz.to_str().unwrap());
    r.args(["-d", config.to_str().unwrap()])
        .env("DISPLAY", &display)
        .env("LIBGL_ALWAYS_SOFTWARE", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut viewer = r.spawn().unwrap();

    // rviz subscribes to every display topic of the config.
    let deadline = Instant::now() + Duration::from_secs(60);
    let topics = [
        "/serocs/human_markers",
        "/serocs/prediction_markers",
        "/serocs/plan_markers",
        "/tf",
        "/tf_static",
    ];
    let mut missing: Vec<&str> = topics.to_vec();
    while !missing.is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(500));
        missing.retain(|t| {
            !master
                .run("/usr/bin/rostopic", &["info", t], Duration::from_secs(10))
                .contains("/rviz")
        });
    }
    // Let it run a few more seconds with everything flowing.
    std::thread::sleep(Duration::from_secs(3));
    let alive = viewer.try_wait().unwrap().is_none();
    terminate(&mut viewer);
    terminate(&mut xserver);
    assert!(missing.is_empty(), "rviz did not subscribe to {missing:?}");
    assert!(alive, "rviz exited");
}
