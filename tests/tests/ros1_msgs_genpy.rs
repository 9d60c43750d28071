//! Every message type of serocs-ros1-msgs against Debian's genpy classes: the md5sum and the
//! full `message_definition` must be byte-identical (rosbag and rospy compare them); for a
//! service (std_srvs/Trigger) the service md5sum that `rosservice call` sends.

mod ros1_support;

use ros1_support::*;

fn types() -> Vec<(&'static str, &'static str, &'static str)> {
    fn t<M: RosMessage>() -> (&'static str, &'static str, &'static str) {
        (M::TYPE, M::MD5SUM, M::DEFINITION)
    }
    use msgs::*;
    vec![
        t::<std_msgs::Header>(),
        t::<std_msgs::String>(),
        t::<std_msgs::ColorRGBA>(),
        t::<std_msgs::Int32>(),
        t::<std_msgs::Float64>(),
        t::<geometry_msgs::Point>(),
        t::<geometry_msgs::Vector3>(),
        t::<geometry_msgs::Quaternion>(),
        t::<geometry_msgs::Pose>(),
        t::<geometry_msgs::Transform>(),
        t::<geometry_msgs::TransformStamped>(),
        t::<geometry_msgs::PointStamped>(),
        t::<sensor_msgs::JointState>(),
        t::<tf2_msgs::TFMessage>(),
        t::<visualization_msgs::Marker>(),
        t::<visualization_msgs::MarkerArray>(),
        t::<diagnostic_msgs::DiagnosticArray>(),
        t::<diagnostic_msgs::DiagnosticStatus>(),
        t::<diagnostic_msgs::KeyValue>(),
        t::<rosgraph_msgs::Log>(),
        t::<rosgraph_msgs::Clock>(),
        t::<std_srvs::TriggerRequest>(),
        t::<std_srvs::TriggerResponse>(),
        // A service has no message_definition of its own: the script prints "" for it.
        (std_srvs::Trigger::TYPE, std_srvs::Trigger::MD5SUM, ""),
    ]
}

/// Minimal JSON string-value extraction for the script's flat objects.
fn json_field(line: &str, key: &str) -> String {
    let start = line.find(&format!("\"{key}\": \"")).expect("key present") + key.len() + 5;
    let mut out = String::new();
    let mut chars = line[start..].chars();
    while let Some(c) = chars.next() {
        match c {
            '"' => break,
            '\\' => match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some('u') => {
                    let hex: String = chars.by_ref().take(4).collect();
                    out.push(char::from_u32(u32::from_str_radix(&hex, 16).unwrap()).unwrap());
                }
                Some(other) => out.push(other),
                None => break,
            },
            c => out.push(c),
        }
    }
    out
}

#[test]
fn md5sums_and_full_definitions_match_genpy() {
    let Some(python) = serocs_tests::require_peer(PYTHON) else {
        return;
    };
    if serocs_tests::require_peer("/usr/lib/python3/dist-packages/genpy/__init__.py").is_none() {
        return;
    }
    let types = types();
    let mut cmd = std::process::Command::new(python);
    cmd.arg(script("ros1_genpy_defs.py"))
        .args(types.iter().map(|t| t.0));
    let out = text(&run_bounded(cmd, std::time::Duration::from_secs(30)));
    for (ty, md5, def) in types {
        let line = out
            .lines()
            .find(|l| l.contains(&format!("\"type\": \"{ty}\"")))
            .unwrap_or_else(|| panic!("genpy has no {ty}: {out}"));
        assert_eq!(json_field(line, "md5"), md5, "md5sum of {ty}");
        assert_eq!(
            json_field(line, "full_text"),
            def,
            "message_definition of {ty}"
        );
    }
}

/// industrial_msgs (RobotStatus on `/robot_status`) has no Debian package, so no genpy class:
/// Debian's genmsg parses serocs' full definition instead, computes the md5sum (which must be
/// serocs') and rebuilds the full text (which must be byte-identical).
#[test]
fn industrial_msgs_match_genmsg_of_their_definition() {
    use std::io::Write as _;
    let Some(python) = serocs_tests::require_peer(PYTHON) else {
        return;
    };
    if serocs_tests::require_peer("/usr/lib/python3/dist-packages/genmsg/__init__.py").is_none() {
        return;
    }
    fn t<M: msgs::RosMessage>() -> (&'static str, &'static str, &'static str) {
        (M::TYPE, M::MD5SUM, M::DEFINITION)
    }
    use msgs::industrial_msgs::*;
    let types = [t::<TriState>(), t::<RobotMode>(), t::<RobotStatus>()];
    let mut child = std::process::Command::new(python)
        .arg(script("ros1_genmsg_of_definition.py"))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python starts");
    let mut input = String::new();
    for (ty, _, def) in types {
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
    let printed = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{printed}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (ty, md5, def) in types {
        let line = printed
            .lines()
            .find(|l| l.contains(&format!("\"type\": \"{ty}\"")))
            .unwrap_or_else(|| panic!("genmsg has no {ty}: {printed}"));
        assert_eq!(json_field(line, "md5"), md5, "md5sum of {ty}");
        assert_eq!(json_field(line, "full_text"), def, "full text of {ty}");
    }
}
