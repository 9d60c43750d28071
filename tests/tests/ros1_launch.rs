//! The shipped catkin package `ros/serocs` under Debian's roslaunch: `roslaunch --nodes` lists
//! the node, and a real `roslaunch` (on its own master port) starts `serocs run` in a
//! namespace, with a remap and `~` private parameters from a YAML file, as a lab's launch file
//! would include it, with the lab's URDF as `robot_description` (which serocs then reads:
//! `robot.urdf = "param"`). `rostopic list` shows the namespaced and remapped topics, serocs reports
//! the parameters it took, `/robot_status` (industrial_msgs/RobotStatus, a type Debian has no
//! package for) decodes with genpy from serocs' own definition with genmsg's md5sum, and a
//! SIGINT to roslaunch ends serocs cleanly with its summary.

mod ros1_support;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ros1_support::*;
use serocs_tests::{drain, serocs_binary, workspace_root};

const ROSLAUNCH: &str = "/usr/bin/roslaunch";

fn shipped_launch() -> PathBuf {
    workspace_root().join("ros/serocs/launch/serocs.launch")
}

/// roslaunch finds the package's executable through ROS_PACKAGE_PATH (a catkin workspace
/// puts its source space there).
fn with_package_path(c: &mut Command) -> &mut Command {
    c.env("ROS_PACKAGE_PATH", workspace_root().join("ros"))
}

#[test]
fn roslaunch_lists_the_shipped_node() {
    let Some(roslaunch) = serocs_tests::require_peer(ROSLAUNCH) else {
        return;
    };
    let home = tempfile::tempdir().unwrap();
    let mut c = Command::new(roslaunch);
    with_package_path(&mut c)
        .env("ROS_HOME", home.path())
        .arg("--nodes")
        .arg(shipped_launch());
    let out = run_bounded(c, Duration::from_secs(60));
    let nodes = text(&out);
    assert!(out.status.success(), "{nodes}");
    assert_eq!(nodes.lines().collect::<Vec<_>>(), ["/serocs"], "{nodes}");

    // The executable it starts is the package's wrapper, with the binary named by serocs_bin.
    let mut c = Command::new(ROSLAUNCH);
    with_package_path(&mut c)
        .env("ROS_HOME", home.path())
        .args(["--args", "/serocs"])
        .arg(shipped_launch())
        .arg("serocs_bin:=/opt/serocs/bin/serocs");
    let out = run_bounded(c, Duration::from_secs(60));
    let command = text(&out);
    assert!(out.status.success(), "{command}");
    assert!(
        command.contains("SEROCS_BIN=\"/opt/serocs/bin/serocs\"")
            && command.contains("ros/serocs/scripts/serocs_node __name:=serocs"),
        "{command}"
    );
}

#[test]
fn roslaunch_starts_serocs_with_private_parameters_a_namespace_and_a_remap() {
    let Some(_) = serocs_tests::require_peer(ROSLAUNCH) else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let serocs = serocs_binary();
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("params.yaml");
    std::fs::write(
        &params,
        "ssa:\n  d_min: 0.23\nros:\n  diagnostics_hz: 4\n  tf_links: robot_state_publisher\n",
    )
    .unwrap();
    let launch = dir.path().join("lab.launch");
    std::fs::write(
        &launch,
        format!(
            r#"<launch>
  <group ns="lab">
    <remap from="joint_states" to="arm/joint_states"/>
    <include file="{shipped}">
      <arg name="serocs_bin" value="{serocs}"/>
      <arg name="params" value="{params}"/>
      <arg name="urdf" value="{urdf}"/>
      <arg name="args" value="--duration 120 --quiet --set lcm.enabled=false"/>
    </include>
  </group>
</launch>
"#,
            shipped = shipped_launch().display(),
            serocs = serocs.display(),
            params = params.display(),
            urdf = workspace_root()
                .join("control/urdf/lrmate200id7l.urdf")
                .display(),
        ),
    )
    .unwrap();

    let mut c = master.command(ROSLAUNCH);
    with_package_path(&mut c)
        .args(["-p", &master.port.to_string()])
        .arg(&launch)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut roslaunch = c.spawn().expect("roslaunch starts");
    let stdout = drain(roslaunch.stdout.take());
    let stderr = drain(roslaunch.stderr.take());

    // Bounded: the node registers within a minute or the test fails.
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut topics = String::new();
    while Instant::now() < deadline {
        topics = master.run("/usr/bin/rostopic", &["list"], Duration::from_secs(20));
        if topics.contains("/lab/serocs/command") && topics.contains("/lab/robot_status") {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    let listed: Vec<&str> = topics.lines().collect();
    for want in [
        "/lab/arm/joint_states",
        "/lab/serocs/command",
        "/lab/robot_status",
        "/lab/serocs/human_markers",
    ] {
        assert!(listed.contains(&want), "{want} missing: {topics}");
    }
    assert!(
        !listed.contains(&"/joint_states") && !listed.contains(&"/lab/joint_states"),
        "the remap moved joint_states: {topics}"
    );

    // /robot_status as a stock subscriber sees it, decoded from serocs' own definition.
    let mut py = master.command(PYTHON);
    py.arg(script("ros1_anymsg_fields.py"))
        .args(["/lab/robot_status", "2", "30"]);
    let out = run_bounded(py, Duration::from_secs(60));
    let status = text(&out);
    assert!(out.status.success(), "no /robot_status: {status}");
    for line in status.lines().filter(|l| l.starts_with('{')) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["type"], "industrial_msgs/RobotStatus", "{line}");
        assert_eq!(v["md5_header"], v["md5_genmsg"], "{line}");
        let f = &v["fields"];
        // The embedded simulator: link up, no e-stop, drives on, motion possible, no error.
        assert_eq!(f["mode"]["val"], -1, "{line}");
        assert_eq!(f["e_stopped"]["val"], 0, "{line}");
        assert_eq!(f["drives_powered"]["val"], 1, "{line}");
        assert_eq!(f["motion_possible"]["val"], 1, "{line}");
        assert_eq!(f["in_error"]["val"], 0, "{line}");
        assert_eq!(f["error_code"], 0, "{line}");
        assert!(f["header"]["stamp"].as_f64().unwrap() > 1.0e9, "{line}");
    }

    // The parameter server holds what roslaunch loaded; serocs says what it took.
    let d_min = master.run(
        "/usr/bin/rosparam",
        &["get", "/lab/serocs/ssa/d_min"],
        Duration::from_secs(20),
    );
    assert_eq!(d_min.trim(), "0.23");

    // roslaunch's shutdown (SIGINT) ends serocs like Ctrl-C: robot stopped, summary printed.
    let _ = Command::new("kill")
        .args(["-INT", &roslaunch.id().to_string()])
        .status();
    let end = Instant::now() + Duration::from_secs(40);
    let mut status = None;
    while Instant::now() < end {
        if let Some(s) = roslaunch.try_wait().unwrap() {
            status = Some(s);
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    if status.is_none() {
        terminate(&mut roslaunch);
    }
    // Reaped in every case (terminate waits; an exited child returns its status at once).
    let _ = roslaunch.wait();
    let out = format!("{}{}", stdout.join().unwrap(), stderr.join().unwrap());
    assert!(status.is_some(), "roslaunch did not end on SIGINT: {out}");
    assert!(
        out.contains(
            "serocs run: ROS parameters: robot.urdf=\"param\" ros.diagnostics_hz=4.0 ros.tf_links=\"robot_state_publisher\" ssa.d_min=0.23"
        ),
        "{out}"
    );
    assert!(out.contains("shutdown requested by signal"), "{out}");
    assert!(out.contains("session: "), "no summary: {out}");
    assert!(!out.contains("process has died"), "{out}");
}
