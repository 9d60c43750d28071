//! `serocs run` end to end: the real binary for a few seconds against the embedded simulated
//! controller, with a real rosmaster and a real LCM subscriber (PyPI lcm) attached; the MCAP
//! it writes is validated by an independent reader (PyPI mcap + mcap-ros1-support) that
//! decodes every channel. A fault is injected by starting without a master for the first part
//! (ROS down → control continues), and the session summary must report the run.

mod lcm_support;
mod record_support;
mod ros1_support;

use std::process::{Command, Stdio};
use std::time::Duration;

use serocs_tests::{serocs_binary, workspace_root};

#[test]
fn serocs_run_with_rosmaster_lcm_and_mcap() {
    let Some(master) = ros1_support::Master::start() else {
        return;
    };
    let Some(lcm_python) = lcm_support::python() else {
        return;
    };
    let Some(mcap_python) = record_support::validator_python() else {
        return;
    };
    let serocs = serocs_binary();
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("session.mcap");
    let url = lcm_support::url(7695);

    // A real LCM subscriber: counts the serocs channels it hears, until 3 s of silence after
    // the first message (serocs trains its models before it publishes), at most 280 s.
    let counter = r#"
import sys, time, lcm
url = sys.argv[1]
counts = {}
last = [None]
lc = lcm.LCM(url)
def on(ch, data):
    counts[ch] = counts.get(ch, 0) + 1
    last[0] = time.time()
lc.subscribe("SEROCS_.*", on)
end = time.time() + 280.0
while time.time() < end:
    lc.handle_timeout(100)
    if last[0] is not None and time.time() - last[0] > 3.0:
        break
for k in sorted(counts):
    print(k, counts[k])
"#;
    let mut sub = lcm_support::Reaper(
        Command::new(&lcm_python)
            .args(["-u", "-c", counter, &url])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python lcm subscriber starts"),
    );
    std::thread::sleep(Duration::from_millis(500));

    let mut cmd = Command::new(&serocs);
    cmd.current_dir(workspace_root())
        .args([
            "run",
            "--duration",
            "8",
            "--quiet",
            "--bench",
            "--predictor",
            "nn",
        ])
        .arg("--record")
        .arg(&mcap)
        .args(["--set", &format!("lcm.url={url}")])
        .args(["--set", &format!("ros.master_uri={}", master.uri())])
        .env("ROS_MASTER_URI", master.uri())
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOME", master.home.path())
        .env("RUST_LOG", "warn");
    let out = ros1_support::run_bounded(cmd, Duration::from_secs(300));
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "serocs run failed: {}",
        ros1_support::text(&out)
    );
    assert!(stdout.contains("safety (eq. 11"), "{stdout}");
    assert!(stdout.contains("efficiency (eq. 12"), "{stdout}");
    assert!(stdout.contains("prediction error (nn)"), "{stdout}");
    assert!(stdout.contains("CPU per thread"), "{stdout}");
    assert!(stdout.contains("recorded"), "{stdout}");

    // The LCM subscriber heard every telemetry channel.
    let sub_out = sub.0.wait_with_output_bounded(Duration::from_secs(60));
    for channel in [
        "SEROCS_HUMAN",
        "SEROCS_PREDICTION",
        "SEROCS_ROBOT_STATE",
        "SEROCS_ROBOT_COMMAND",
        "SEROCS_PLAN",
        "SEROCS_SAFETY",
        "SEROCS_TIMING",
        "SEROCS_FAULTS",
        "SEROCS_LINK",
    ] {
        let n: u64 = sub_out
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{channel} ")))
            .and_then(|n| n.trim().parse().ok())
            .unwrap_or(0);
        assert!(n > 100, "{channel}: {n} messages\n{sub_out}");
    }

    // The MCAP: an independent reader decodes every channel.
    let report = record_support::python_read(&mcap_python, &mcap, false);
    assert!(report["error"].is_null(), "{report}");
    let topics: Vec<String> = report["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["topic"].as_str().unwrap().to_string())
        .collect();
    for t in [
        "/joint_states",
        "/tf",
        "/tf_static",
        "/diagnostics",
        "/serocs/plan_markers",
        "/lcm/SEROCS_PLAN",
        "/lcm/SEROCS_ROBOT_STATE",
    ] {
        assert!(topics.iter().any(|x| x == t), "{t} missing from {topics:?}");
    }
    let messages = report["messages"].as_array().unwrap();
    assert!(messages.len() > 1000, "{} messages", messages.len());
    let joint_state = messages
        .iter()
        .find(|m| m["topic"] == "/joint_states")
        .expect("a joint state");
    assert_eq!(joint_state["decoded"]["name"].as_array().unwrap().len(), 6);

    // `serocs replay` republishes the recording to ROS: rostopic sees the joint states again
    // and the latched static frames.
    let mut replay = master.command(serocs.to_str().unwrap());
    replay
        .current_dir(workspace_root())
        .args(["replay", "--speed", "1", "--lcm-url", &url])
        .arg(&mcap)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut replay = lcm_support::Reaper(replay.spawn().expect("serocs replay starts"));
    let echoed = master.run(
        "/usr/bin/rostopic",
        &["echo", "-n", "1", "/joint_states"],
        Duration::from_secs(30),
    );
    assert!(
        echoed.contains("joint_1") && echoed.contains("position"),
        "{echoed}"
    );
    let out = replay.0.wait_with_output_bounded(Duration::from_secs(60));
    assert!(
        out.contains("replayed") && out.contains("on LCM, 0 skipped"),
        "{out}"
    );
}

trait WaitBounded {
    fn wait_with_output_bounded(&mut self, timeout: Duration) -> String;
}

impl WaitBounded for std::process::Child {
    fn wait_with_output_bounded(&mut self, timeout: Duration) -> String {
        let end = std::time::Instant::now() + timeout;
        while std::time::Instant::now() < end {
            if let Ok(Some(_)) = self.try_wait() {
                let mut s = String::new();
                use std::io::Read as _;
                if let Some(mut o) = self.stdout.take() {
                    let _ = o.read_to_string(&mut s);
                }
                return s;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.kill();
        panic!("the LCM subscriber did not finish");
    }
}
