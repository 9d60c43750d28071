//! The ROS 1 form of every serocs LCM type against Debian's genmsg: genmsg parses the full
//! definition serocs puts in the MCAP schema, computes the md5sum (which must be the one serocs
//! records in the channel metadata) and rebuilds the full text (which must be byte-identical).

use std::io::Write as _;
use std::process::{Command, Stdio};

use serocs_bridge::lcm::types::Ros1Message;
use serocs_bridge::lcm::types::serocs::*;

const PYTHON: &str = "/usr/bin/python3";

fn types() -> Vec<(&'static str, &'static str, &'static str)> {
    fn t<M: Ros1Message>() -> (&'static str, &'static str, &'static str) {
        (M::ROS1_TYPE, M::ROS1_MD5SUM, M::ROS1_DEFINITION)
    }
    vec![
        t::<Vec3>(),
        t::<HumanObservation>(),
        t::<HumanState>(),
        t::<Prediction>(),
        t::<RobotState>(),
        t::<RobotCommand>(),
        t::<Plan>(),
        t::<Safety>(),
        t::<Timing>(),
        t::<Faults>(),
        t::<LinkHealth>(),
        t::<HumanInput>(),
        t::<serocs_bridge::lcm::types::serocs::Command>(),
        t::<CommandReply>(),
    ]
}

#[test]
fn md5sums_and_full_definitions_match_genmsg() {
    let Some(python) = serocs_tests::require_peer(PYTHON) else {
        return;
    };
    if serocs_tests::require_peer("/usr/lib/python3/dist-packages/genmsg/__init__.py").is_none() {
        return;
    }
    let script = serocs_tests::workspace_root().join("tests/scripts/ros1_genmsg_of_definition.py");
    let mut child = Command::new(python)
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let mut input = String::new();
    for (ty, _, def) in types() {
        input.push_str(&serde_json::json!({"type": ty, "definition": def}).to_string());
        input.push('\n');
    }
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "genmsg refused a definition:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), types().len());
    for ((ty, md5, def), got) in types().into_iter().zip(&lines) {
        assert_eq!(got["type"], ty);
        assert_eq!(got["md5"], md5, "{ty}: md5sum");
        assert_eq!(got["full_text"], def, "{ty}: full text");
    }
}
