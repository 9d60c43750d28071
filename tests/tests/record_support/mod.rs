//! Shared by the tests/tests/record_*.rs tests: three ROS 1 message types serialised by hand
//! from the wire rules (little-endian, u32-length strings and arrays, Header = seq, stamp,
//! frame_id), their md5sums from genmsg (shared notes ros1.md §10) and full definitions, and
//! the Python MCAP reader used as the independent oracle.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use serocs_bridge::record::{RecordItem, TopicInfo};

/// 80 `=`: the separator of genmsg full text.
fn sep() -> String {
    "=".repeat(80)
}

pub(crate) const HEADER_DEF: &str = "uint32 seq\ntime stamp\nstring frame_id\n";

pub(crate) fn string_topic(topic: &str) -> Arc<TopicInfo> {
    let mut t = TopicInfo::new(
        topic,
        "std_msgs/String",
        "992ce8a1687cec8c8bd883ec73ca41d1",
        "string data\n",
    );
    t.callerid = "/serocs".into();
    Arc::new(t)
}

pub(crate) fn point_stamped_topic(topic: &str) -> Arc<TopicInfo> {
    let def = format!(
        "Header header\nPoint point\n\n{s}\nMSG: std_msgs/Header\n{HEADER_DEF}\n{s}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
        s = sep()
    );
    let mut t = TopicInfo::new(
        topic,
        "geometry_msgs/PointStamped",
        "c63aecb41bfdfd6b7e1fac37c7cbe7bf",
        def,
    );
    t.callerid = "/serocs".into();
    t.latching = true;
    Arc::new(t)
}

pub(crate) fn joint_state_topic(topic: &str) -> Arc<TopicInfo> {
    let def = format!(
        "Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\n{s}\nMSG: std_msgs/Header\n{HEADER_DEF}",
        s = sep()
    );
    let mut t = TopicInfo::new(
        topic,
        "sensor_msgs/JointState",
        "3066dcd76a6cfaef579bd0f34173e9fd",
        def,
    );
    t.callerid = "/serocs".into();
    Arc::new(t)
}

fn put_string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

fn put_header(out: &mut Vec<u8>, seq: u32, stamp_ns: u64, frame: &str) {
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&((stamp_ns / 1_000_000_000) as u32).to_le_bytes());
    out.extend_from_slice(&((stamp_ns % 1_000_000_000) as u32).to_le_bytes());
    put_string(out, frame);
}

fn put_f64s(out: &mut Vec<u8>, v: &[f64]) {
    out.extend_from_slice(&(v.len() as u32).to_le_bytes());
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

pub(crate) fn ser_string(s: &str) -> Vec<u8> {
    let mut out = Vec::new();
    put_string(&mut out, s);
    out
}

pub(crate) fn ser_point_stamped(seq: u32, stamp_ns: u64, frame: &str, p: [f64; 3]) -> Vec<u8> {
    let mut out = Vec::new();
    put_header(&mut out, seq, stamp_ns, frame);
    for x in p {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

pub(crate) fn ser_joint_state(
    seq: u32,
    stamp_ns: u64,
    names: &[&str],
    q: &[f64],
    qd: &[f64],
) -> Vec<u8> {
    let mut out = Vec::new();
    put_header(&mut out, seq, stamp_ns, "");
    out.extend_from_slice(&(names.len() as u32).to_le_bytes());
    for n in names {
        put_string(&mut out, n);
    }
    put_f64s(&mut out, q);
    put_f64s(&mut out, qd);
    put_f64s(&mut out, &[]);
    out
}

pub(crate) fn item(topic: &Arc<TopicInfo>, t_ns: u64, data: Vec<u8>) -> RecordItem {
    RecordItem {
        topic: Arc::clone(topic),
        log_time_ns: t_ns,
        publish_time_ns: t_ns,
        data,
    }
}

pub(crate) const JOINTS: [&str; 6] = [
    "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
];

/// The i-th test point (exact in binary so JSON round-trips compare exactly).
pub(crate) fn point(i: u64) -> [f64; 3] {
    [i as f64 * 0.5, -(i as f64) * 0.25, 0.125 + i as f64]
}

/// The i-th joint vector.
pub(crate) fn joints(i: u64) -> Vec<f64> {
    (0..6).map(|j| (i * 6 + j) as f64 / 64.0).collect()
}

/// Python in the validator venv (installed by scripts/install/30-mcap.sh), or `None` to skip.
pub(crate) fn validator_python() -> Option<PathBuf> {
    let py = serocs_tests::workspace_root().join(".peers/mcap/bin/python");
    serocs_tests::require_peer(py.to_str().expect("utf-8 path"))
}

/// Runs tests/scripts/mcap_validate.py on `file` and parses its JSON report. Panics (with the
/// reader's stderr) when the reader rejects the file.
pub(crate) fn python_read(python: &Path, file: &Path, truncated: bool) -> serde_json::Value {
    let script = serocs_tests::workspace_root().join("tests/scripts/mcap_validate.py");
    let mut cmd = Command::new(python);
    cmd.arg(script).arg(file);
    if truncated {
        cmd.arg("--truncated");
    }
    let out = cmd.output().expect("run the python MCAP reader");
    assert!(
        out.status.success(),
        "python MCAP reader rejected {}:\n{}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("reader prints JSON")
}

/// The i-th telemetry record of the LCM-in-MCAP tests: every message group filled with values
/// exact in binary and in decimal (so Python's repr and Rust's Display print them alike).
pub(crate) fn telemetry_messages(i: u64) -> serocs_bridge::lcm::TelemetryMessages {
    use serocs_bridge::lcm::PublisherStats;
    use serocs_control::telemetry::{Telemetry, fault};
    let f = i as f64;
    let mut t = Telemetry::empty("semi-adaptive");
    t.t = 2.0 + f * 0.125;
    t.tick = 250 + i;
    t.human.tracked = true;
    t.human.wrist_raw = nalgebra::Vector3::new(0.75 + f / 64.0, -0.25, 0.375);
    t.human.action = (i % 4) as u32;
    t.prediction.horizon = 3;
    t.prediction.valid = true;
    t.prediction.points[2] = nalgebra::Vector3::new(0.5, 0.25 * f, 0.125);
    t.robot.q = [0.5, -0.25, 0.125, f / 8.0, 0.0, 1.5];
    t.plan.len = 16;
    t.plan.q[15][5] = 1.25 + f;
    t.plan.flange[15] = nalgebra::Vector3::new(0.5, 0.375, 0.0625 * f);
    t.plan.revision = i / 4;
    t.safety.min_distance = 0.5 - f / 128.0;
    if i.is_multiple_of(3) {
        t.faults.update(fault::HUMAN_STALE);
    }
    let stats = PublisherStats {
        messages: 7 * i,
        ..PublisherStats::default()
    };
    serocs_bridge::lcm::TelemetryMessages::from_telemetry(&t, &JOINTS.map(String::from), &stats)
}

/// Records `n` telemetry records' LCM messages (10 ms apart from `t0_ns`) into `path` through
/// the same topics as `serocs run`. Returns each record's messages.
pub(crate) fn record_lcm_telemetry(
    path: &Path,
    n: u64,
    t0_ns: u64,
) -> Vec<serocs_bridge::lcm::TelemetryMessages> {
    use serocs_bridge::lcm::mcap::TelemetryTopics;
    use serocs_bridge::record::{Recorder, RecorderOptions};
    let topics = TelemetryTopics::new("/serocs");
    let recorder = Recorder::start(path, &RecorderOptions::default()).unwrap();
    let records: Vec<_> = (0..n).map(telemetry_messages).collect();
    for (i, m) in records.iter().enumerate() {
        for item in topics.items(m, t0_ns + i as u64 * 10_000_000).unwrap() {
            recorder.push(item);
        }
    }
    let report = recorder.finish().unwrap();
    assert_eq!(report.writer.messages, 10 * n);
    assert_eq!(report.queue.dropped, 0);
    records
}
