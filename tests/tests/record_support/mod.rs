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
