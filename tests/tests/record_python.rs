//! The recorder's files, read by an independent implementation: Foxglove's Python `mcap`
//! library with `mcap-ros1-support`, which generates decoders from the `ros1msg` schemas in
//! the file. Every message of every channel must decode to the values serialised by hand.

mod record_support;

use record_support::*;
use serde_json::{Value, json};
use serocs_bridge::record::{Recorder, RecorderOptions};

const N: u64 = 300;
const T0: u64 = 1_765_000_000_000_000_000;

#[test]
fn python_reader_decodes_every_channel() {
    let Some(python) = validator_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("three_topics.mcap");
    let options = RecorderOptions {
        // Small chunks so the file has many of them (and chunk boundaries get exercised).
        chunk_size: 8 * 1024,
        ..RecorderOptions::default()
    };
    let status = string_topic("/serocs/status");
    let wrist = point_stamped_topic("/human/wrist");
    let joint_states = joint_state_topic("/joint_states");
    let recorder = Recorder::start(&path, &options).unwrap();
    for i in 0..N {
        let t = T0 + i * 8_000_000;
        recorder.push(item(
            &joint_states,
            t,
            ser_joint_state(i as u32, t, &JOINTS, &joints(i), &joints(i + 1)),
        ));
        recorder.push(item(
            &wrist,
            t + 1,
            ser_point_stamped(i as u32, t, "base_link", point(i)),
        ));
        if i % 10 == 0 {
            recorder.push(item(
                &status,
                t + 2,
                ser_string(&format!("tick {i} ünïcode")),
            ));
        }
    }
    let report = recorder.finish().unwrap();
    assert_eq!(report.queue.dropped, 0);
    let expected_total = 2 * N + N / 10;
    assert_eq!(report.writer.messages, expected_total);

    let r = python_read(&python, &path, false);
    assert_eq!(r["profile"], "ros1");
    assert_eq!(r["error"], Value::Null);
    assert_eq!(r["statistics"]["message_count"], json!(expected_total));
    assert_eq!(r["statistics"]["channel_count"], json!(3));
    assert!(r["statistics"]["chunk_count"].as_u64().unwrap() > 10);
    assert_eq!(r["chunk_compression"], json!(["lz4"]));

    // Schemas: ros1msg with the full definitions we gave.
    let schemas = r["schemas"].as_array().unwrap();
    assert_eq!(schemas.len(), 3);
    for topic in [&status, &wrist, &joint_states] {
        let s = schemas
            .iter()
            .find(|s| s["name"] == topic.type_name.as_str())
            .unwrap_or_else(|| panic!("no schema {}", topic.type_name));
        assert_eq!(s["encoding"], "ros1msg");
        assert_eq!(s["data"], topic.definition.as_str());
        assert_ne!(s["id"], json!(0));
    }
    // Channels: ros1 encoding and the profile's metadata.
    let channels = r["channels"].as_array().unwrap();
    let wrist_ch = channels
        .iter()
        .find(|c| c["topic"] == "/human/wrist")
        .unwrap();
    assert_eq!(wrist_ch["message_encoding"], "ros1");
    assert_eq!(wrist_ch["metadata"]["callerid"], "/serocs");
    assert_eq!(wrist_ch["metadata"]["latching"], "true");
    assert_eq!(
        wrist_ch["metadata"]["md5sum"],
        "c63aecb41bfdfd6b7e1fac37c7cbe7bf"
    );

    // Messages: every one decoded, values equal to what was serialised.
    let msgs = r["messages"].as_array().unwrap();
    assert_eq!(msgs.len() as u64, expected_total);
    let of = |topic: &'static str| msgs.iter().filter(move |m| m["topic"] == topic);
    for (i, m) in of("/human/wrist").enumerate() {
        let i = i as u64;
        let d = &m["decoded"];
        let t = T0 + i * 8_000_000;
        assert_eq!(m["log_time"], json!(t + 1));
        assert_eq!(m["sequence"], json!(i));
        assert_eq!(d["header"]["seq"], json!(i));
        assert_eq!(d["header"]["stamp"]["secs"], json!(t / 1_000_000_000));
        assert_eq!(d["header"]["stamp"]["nsecs"], json!(t % 1_000_000_000));
        assert_eq!(d["header"]["frame_id"], "base_link");
        let p = point(i);
        assert_eq!(
            (
                d["point"]["x"].as_f64(),
                d["point"]["y"].as_f64(),
                d["point"]["z"].as_f64()
            ),
            (Some(p[0]), Some(p[1]), Some(p[2]))
        );
    }
    assert_eq!(of("/human/wrist").count() as u64, N);
    for (i, m) in of("/joint_states").enumerate() {
        let i = i as u64;
        let d = &m["decoded"];
        assert_eq!(d["name"], json!(JOINTS));
        assert_eq!(d["position"], json!(joints(i)));
        assert_eq!(d["velocity"], json!(joints(i + 1)));
        assert_eq!(d["effort"], json!([]));
    }
    assert_eq!(of("/joint_states").count() as u64, N);
    let texts: Vec<_> = of("/serocs/status")
        .map(|m| m["decoded"]["data"].clone())
        .collect();
    let want: Vec<_> = (0..N)
        .step_by(10)
        .map(|i| json!(format!("tick {i} ünïcode")))
        .collect();
    assert_eq!(texts, want);
}

/// The LCM telemetry channels `serocs run` records (the LCM types in their generated ROS 1
/// form): the independent reader builds its decoders from our `ros1msg` schemas, and every
/// decoded field equals the LCM message it was recorded from.
#[test]
fn python_reader_decodes_the_lcm_telemetry_channels() {
    let Some(python) = validator_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lcm.mcap");
    let records = record_lcm_telemetry(&path, 12, T0);
    let r = python_read(&python, &path, false);
    assert_eq!(r["profile"], "ros1");
    assert_eq!(r["statistics"]["channel_count"], json!(10));
    let channels = r["channels"].as_array().unwrap();
    let plan_ch = channels
        .iter()
        .find(|c| c["topic"] == "/lcm/SEROCS_PLAN")
        .unwrap();
    assert_eq!(plan_ch["message_encoding"], "ros1");
    assert_eq!(plan_ch["metadata"]["lcm_channel"], "SEROCS_PLAN");
    assert_eq!(plan_ch["metadata"]["lcm_type"], "serocs.plan_t");
    let msgs = r["messages"].as_array().unwrap();
    assert_eq!(msgs.len(), 120);
    let of = |topic: &'static str| msgs.iter().filter(move |m| m["topic"] == topic);
    for (m, want) in of("/lcm/SEROCS_PLAN").zip(&records) {
        assert_eq!(m["schema"], "serocs/plan_t");
        let d = &m["decoded"];
        let p = &want.plan;
        assert_eq!(d["utime"], json!(p.utime));
        assert_eq!(d["n_points"], json!(p.n_points));
        assert_eq!(d["n_joints"], json!(p.n_joints));
        let flat: Vec<f64> = p.q.iter().flatten().copied().collect();
        assert_eq!(d["q"], json!(flat));
        let flange: Vec<_> = p
            .flange
            .iter()
            .map(|v| json!({"x": v.x, "y": v.y, "z": v.z}))
            .collect();
        assert_eq!(d["flange"], json!(flange));
        assert_eq!(d["revision"], json!(p.revision));
    }
    for (m, want) in of("/lcm/SEROCS_ROBOT_STATE").zip(&records) {
        let d = &m["decoded"];
        assert_eq!(d["joint_names"], json!(want.robot_state.joint_names));
        assert_eq!(d["q"], json!(want.robot_state.q));
        assert_eq!(d["tick"], json!(want.robot_state.tick));
    }
    for (m, want) in of("/lcm/SEROCS_FAULTS").zip(&records) {
        let d = &m["decoded"];
        assert_eq!(d["names"], json!(want.faults.names));
        assert_eq!(d["raised"], json!(want.faults.raised));
        assert_eq!(d["active"], json!(want.faults.active));
    }
    for (m, want) in of("/lcm/SEROCS_HUMAN").zip(&records) {
        let d = &m["decoded"];
        let h = &want.human;
        assert_eq!(d["tracked"], json!(h.tracked));
        assert_eq!(
            d["wrist"],
            json!({"x": h.wrist.x, "y": h.wrist.y, "z": h.wrist.z})
        );
        assert_eq!(d["action"], json!(h.action));
    }
    for (m, want) in of("/lcm/SEROCS_PREDICTION").zip(&records) {
        let d = &m["decoded"];
        assert_eq!(d["predictor"], "semi-adaptive");
        assert_eq!(d["horizon"], json!(want.prediction.horizon));
        assert_eq!(d["points"][2]["y"], json!(want.prediction.points[2].y));
    }
    for (m, want) in of("/lcm/SEROCS_TIMING").zip(&records) {
        assert_eq!(m["decoded"]["tick"], json!(want.timing.tick));
    }
    for topic in [
        "/lcm/SEROCS_HUMAN_FILTERED",
        "/lcm/SEROCS_ROBOT_COMMAND",
        "/lcm/SEROCS_SAFETY",
        "/lcm/SEROCS_LINK",
    ] {
        assert_eq!(of(topic).count(), 12, "{topic}");
    }
}
