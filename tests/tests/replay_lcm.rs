//! `serocs replay` republishes the recorded LCM telemetry on LCM: telemetry recorded through
//! the same topics as `serocs run` (ROS 1 form in the MCAP) is replayed by the real binary, and
//! a real LCM subscriber (PyPI lcm 1.5.3 with lcm-gen's Python types) receives, on the original
//! channels and in order, exactly the LCM bytes the live publisher would have sent; its own
//! decoder reads the fields back. Loopback multicast, TTL 0.

mod lcm_support;
mod record_support;

use std::io::{BufRead as _, BufReader, Read as _};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use serocs_bridge::lcm::Batch;

const N: u64 = 20;
const T0: u64 = 1_765_000_000_000_000_000;

const PY_SUBSCRIBER: &str = r#"
import json, select, sys, time, lcm
from serocs import *
url, expect = sys.argv[1], int(sys.argv[2])
types = {"SEROCS_HUMAN": human_observation_t, "SEROCS_HUMAN_FILTERED": human_state_t,
         "SEROCS_PREDICTION": prediction_t, "SEROCS_ROBOT_STATE": robot_state_t,
         "SEROCS_ROBOT_COMMAND": robot_command_t, "SEROCS_PLAN": plan_t, "SEROCS_SAFETY": safety_t,
         "SEROCS_TIMING": timing_t, "SEROCS_FAULTS": faults_t, "SEROCS_LINK": link_health_t}
got = []
def handler(ch, data):
    m = types[ch].decode(data)
    f = {"utime": m.utime, "tick": m.tick}
    if ch == "SEROCS_PLAN":
        f.update(n_points=m.n_points, q_last=m.q[-1][-1], flange_z=m.flange[-1].z)
    elif ch == "SEROCS_ROBOT_STATE":
        f.update(joint=m.joint_names[5], q3=m.q[3])
    elif ch == "SEROCS_FAULTS":
        f.update(name2=m.names[2], active=m.active)
    elif ch == "SEROCS_HUMAN":
        f.update(wrist_x=m.wrist.x, action=m.action)
    got.append({"ch": ch, "hex": data.hex(), "fields": f})
lc = lcm.LCM(url)
lc.subscribe("SEROCS_.*", handler)
print("READY", flush=True)
end = time.time() + 60
while time.time() < end and len(got) < expect:
    if select.select([lc.fileno()], [], [], 0.1)[0]:
        lc.handle()
for g in got:
    print(json.dumps(g))
"#;

#[test]
fn replay_publishes_the_recorded_lcm_telemetry() {
    let Some(python) = lcm_support::python() else {
        return;
    };
    let serocs = serocs_tests::serocs_binary();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("lcm.mcap");
    let records = record_support::record_lcm_telemetry(&file, N, T0);
    let py = lcm_support::gen_python(dir.path());
    let url = lcm_support::url(7698);
    let mut sub = lcm_support::Reaper(lcm_support::spawn_python(
        &python,
        &py,
        PY_SUBSCRIBER,
        &[&url, &(10 * N).to_string()],
    ));
    let mut out = BufReader::new(sub.0.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "READY", "python subscriber did not start");

    let mut replay = lcm_support::Reaper(
        Command::new(serocs)
            .args(["replay", "--no-ros", "--speed", "1", "--lcm-url", &url])
            .arg(&file)
            .env("RUST_LOG", "warn")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("serocs replay starts"),
    );
    let end = Instant::now() + Duration::from_secs(60);
    while replay.0.try_wait().unwrap().is_none() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut said = String::new();
    replay
        .0
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut said)
        .unwrap();
    assert!(
        said.contains(&format!(
            "replayed {} messages from {} ({} on LCM, 0 skipped",
            10 * N,
            file.display(),
            10 * N
        )),
        "{said}"
    );

    let mut text = String::new();
    out.read_to_string(&mut text).unwrap();
    let got: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // What the live publisher would have sent: the same records through the LCM encoder.
    let mut want: Vec<(String, String)> = Vec::new();
    for m in &records {
        let mut batch = Batch::default();
        m.encode_into(&mut batch).unwrap();
        for (ch, bytes) in batch.iter() {
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            want.push((ch.to_string(), hex));
        }
    }
    assert_eq!(
        got.len(),
        want.len(),
        "received {} of {}",
        got.len(),
        want.len()
    );
    for (g, (ch, hex)) in got.iter().zip(&want) {
        assert_eq!(g["ch"], ch.as_str());
        assert_eq!(g["hex"], hex.as_str(), "{ch}: bytes differ");
    }
    // The subscriber's own decoder reads the recorded values.
    let of = |ch: &'static str| got.iter().filter(move |g| g["ch"] == ch);
    for (g, m) in of("SEROCS_PLAN").zip(&records) {
        let f = &g["fields"];
        assert_eq!(f["utime"], json!(m.plan.utime));
        assert_eq!(f["n_points"], json!(16));
        assert_eq!(f["q_last"], json!(m.plan.q[15][5]));
        assert_eq!(f["flange_z"], json!(m.plan.flange[15].z));
    }
    for (g, m) in of("SEROCS_ROBOT_STATE").zip(&records) {
        assert_eq!(g["fields"]["joint"], "joint_6");
        assert_eq!(g["fields"]["q3"], json!(m.robot_state.q[3]));
    }
    for (g, m) in of("SEROCS_FAULTS").zip(&records) {
        assert_eq!(g["fields"]["name2"], json!(m.faults.names[2]));
        assert_eq!(g["fields"]["active"], json!(m.faults.active));
    }
    for (g, m) in of("SEROCS_HUMAN").zip(&records) {
        assert_eq!(g["fields"]["wrist_x"], json!(m.human.wrist.x));
        assert_eq!(g["fields"]["action"], json!(m.human.action));
    }
    assert_eq!(of("SEROCS_TIMING").count() as u64, N);
}
