//! Issue #12, defect 1, over real loopback sockets: `serocs run` against the embedded simulated
//! controller whose joint range is tighter than the URDF (`sim.joint_range_scale`, a
//! controller with user soft limits). The controller answers FAILURE to the first point out of
//! its range and disconnects; serocs must latch (`fault_latched`) after that one attempt —
//! not reconnect and stream again, 20 times in 16 s, as it did — name the kind, log it once,
//! and hold. Needs no peer (no ROS master, LCM off).

use std::process::Command;

use serocs_tests::{serocs_binary, workspace_root};

#[test]
fn a_controller_failure_latches_once_names_its_kind_and_holds() {
    let out = Command::new(serocs_binary())
        .current_dir(workspace_root())
        .args(["run", "--duration", "8", "--quiet"])
        .args(["--set", "sim.joint_range_scale=0.05"])
        .args(["--set", "lcm.enabled=false"])
        .args(["--set", "ros.enabled=false"])
        .env("RUST_LOG", "warn")
        .env_remove("ROS_MASTER_URI")
        .output()
        .expect("serocs runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "serocs run failed:\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("link faults by kind [controller FAILURE×1]"),
        "one FAILURE, named, and no other link fault:\n{stdout}"
    );
    assert!(
        stdout.contains("now LATCHED (controller FAILURE): reset_fault to resume"),
        "latched at the end of the run:\n{stdout}"
    );
    assert!(
        stdout.contains("\"fault_latched×1\""),
        "fault_latched raised once:\n{stdout}"
    );
    let logged = stderr
        .lines()
        .filter(|l| l.contains("FANUC link fault (controller FAILURE)"))
        .collect::<Vec<_>>();
    assert_eq!(
        logged.len(),
        1,
        "the rejection is logged once, with its reason:\n{stderr}"
    );
    assert!(
        logged[0].contains("controller rejected sequence"),
        "{}",
        logged[0]
    );
}
