//! Measurement behind the "no chunk compression" decision (docs/recording.md): records 60 s of
//! a stand-in for the real stream (JointState at 125 Hz, the wrist at 20 Hz, a fixed-size
//! telemetry message shaped like `serocs_control::telemetry::Telemetry` at 125 Hz) and asks
//! the Python libraries how much lz4 and zstd would shrink its chunks.
//!
//! `cargo test -p serocs-tests --test record_compression -- --ignored --nocapture`

mod record_support;

use std::process::Command;
use std::sync::Arc;

use record_support::*;
use serocs_bridge::record::{Recorder, RecorderOptions, TopicInfo};

/// A telemetry-shaped message: 64-point plan (30 used, refreshed every 0.5 s), 8-step
/// prediction, robot q/qd/q_cmd/qd_cmd, human and safety scalars, counters. Serialised as a
/// flat `float64[]` (the real mapping is the ROS bridge's).
fn telemetry(i: u64) -> Vec<u8> {
    let t = i as f64 / 125.0;
    let mut v: Vec<f64> = vec![t, i as f64];
    let wave = |k: usize, t: f64| (0.3 * (k as f64 + 1.0) * t).sin() * 0.8;
    // human: raw, filtered, velocity, margin, age
    for k in 0..3 {
        v.push(0.7 + 0.2 * wave(k, (i / 6) as f64 / 20.0));
    }
    for k in 0..3 {
        v.push(0.7 + 0.2 * wave(k, t));
    }
    for k in 0..3 {
        v.push(0.1 * wave(k + 3, t));
    }
    v.extend([0.0, (i % 6) as f64 / 125.0]);
    // prediction: 8 points + std dev
    for s in 0..8 {
        for k in 0..3 {
            v.push(0.7 + 0.2 * wave(k, t + s as f64 * 0.05));
        }
    }
    v.extend((0..8).map(|s| 0.01 * (s + 1) as f64));
    // robot q, qd, q_cmd, qd_cmd
    for block in 0..4 {
        for j in 0..6 {
            v.push(wave(j + block, t));
        }
    }
    // plan: 30 used points of 6 joints + 3 flange coordinates, the rest zero
    let plan_t = (t * 2.0).floor() / 2.0;
    for p in 0..64 {
        for j in 0..9 {
            v.push(if p < 30 {
                wave(j, plan_t + p as f64 * 0.1)
            } else {
                0.0
            });
        }
    }
    // safety and timing scalars
    v.extend([
        0.02 * wave(1, t),
        0.35 + 0.1 * wave(2, t),
        0.0,
        0.0,
        0.0004,
        0.0,
    ]);
    ser_f64_array(&v)
}

fn ser_f64_array(v: &[f64]) -> Vec<u8> {
    let mut out = (v.len() as u32).to_le_bytes().to_vec();
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

#[test]
#[ignore = "measurement for docs/recording.md, not a check"]
fn chunk_compression_ratio() {
    let Some(python) = validator_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sample.mcap");
    let js = joint_state_topic("/joint_states");
    let wrist = point_stamped_topic("/human/wrist");
    let tel = Arc::new(TopicInfo::new(
        "/serocs/telemetry",
        "serocs_msgs/TelemetryStandIn",
        "0123456789abcdef0123456789abcdef",
        "float64[] data\n",
    ));
    let options = RecorderOptions {
        queue_capacity: 1 << 16,
        compress: false,
        ..RecorderOptions::default()
    };
    let r = Recorder::start(&path, &options).unwrap();
    let t0 = 1_765_000_000_000_000_000u64;
    for i in 0..125 * 60u64 {
        let t = t0 + i * 8_000_000;
        let q: Vec<f64> = (0..6)
            .map(|j| ((j + 1) as f64 * 0.3 * i as f64 / 125.0).sin())
            .collect();
        r.push(item(&js, t, ser_joint_state(i as u32, t, &JOINTS, &q, &q)));
        if i % 6 == 0 {
            r.push(item(
                &wrist,
                t,
                ser_point_stamped(i as u32, t, "base_link", point(i)),
            ));
        }
        r.push(item(&tel, t, telemetry(i)));
        if i % 1000 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
    let report = r.finish().unwrap();
    assert_eq!(report.queue.dropped, 0);
    let size = std::fs::metadata(&path).unwrap().len();
    println!(
        "file {size} bytes for 60 s, {} messages",
        report.writer.messages
    );
    let script = serocs_tests::workspace_root().join("tests/scripts/mcap_chunk_compression.py");
    let out = Command::new(python)
        .arg(script)
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{}", String::from_utf8_lossy(&out.stdout));
}
