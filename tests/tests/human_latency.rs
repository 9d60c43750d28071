//! The age of the human the robot reacts to, measured end to end with real trackers: python
//! lcm publishing `human_input_t` at 250 Hz and 1 kHz, and a rospy node publishing
//! `geometry_msgs/PointStamped` at 250 Hz, each stamping the real capture time, into the real
//! `serocs run` binary; a python lcm subscriber reads `human_observation_t` back.
//!
//! The tracker encodes each sample's capture time in the wrist's `y` (a slow 5 mm/s drift), so
//! the subscriber knows, independently of serocs, when the sample serocs reports was captured:
//! the *true* age at receipt of the telemetry. The defect this catches: a 250 Hz tracker was
//! consumed 64 samples behind (256 ms) while `age` said fresh. Checked: serocs' reported age
//! p99 ≤ one control period + a transport allowance (20 ms for LCM, 40 ms for ROS), the true
//! age p99 ≤ that plus one tracker period, and the two agree within 10 ms (p99). The measured
//! figures are in docs/performance.md.

mod lcm_support;
mod ros1_support;

use std::io::Read as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serocs_tests::{serocs_binary, workspace_root};

const CONTROL_PERIOD_S: f64 = 1.0 / 125.0;
/// Transport allowance on a loaded 2-core machine for LCM (UDP in, UDP out, scheduling).
const LCM_TRANSPORT_S: f64 = 0.020;
/// The same for ROS: rospy's own publisher thread and TCPROS in, plus the node's bridge
/// thread, which takes wrist points between telemetry frames (up to 10 ms later), then LCM
/// out. Measured p99 9–37 ms under load (docs/performance.md); the old defect was 256 ms.
const ROS_TRANSPORT_S: f64 = 0.040;
const RUN_S: f64 = 8.0;
/// The first seconds (start-up, start grace) are left out.
const SETTLE_S: f64 = 2.0;
/// The wrist's drift along y, m/s (the capture time's code).
const DRIFT: f64 = 0.005;

/// Listens to SEROCS_HUMAN for `seconds`, printing `receive_unix age y observations
/// rejected` per tracked record; with `rate > 0` also publishes human_input_t at `rate` Hz.
const LCM_SCRIPT: &str = r#"
import sys, time, threading, lcm
from serocs import human_input_t, human_observation_t, vec3_t
url, rate, seconds, t0, drift = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
rows = []
def on(ch, data):
    now = time.time()
    m = human_observation_t.decode(data)
    if m.tracked:
        rows.append("%r %r %r %d %d %s" % (now, m.age, m.wrist.y, m.observations, m.rejected, m.source))
rx = lcm.LCM(url)
rx.subscribe("SEROCS_HUMAN", on)
def publish():
    tx = lcm.LCM(url)
    period, k, start = 1.0 / rate, 0, time.time()
    while time.time() < start + seconds:
        due = start + k * period
        wait = due - time.time()
        if wait > 0:
            time.sleep(wait)
        tc = time.time()
        m = human_input_t()
        m.utime = int(tc * 1e6)
        w = vec3_t(); w.x = 1.0; w.y = -0.3 + drift * (tc - t0); w.z = 0.3
        m.wrist = w; m.has_elbow = False; m.elbow = vec3_t(); m.action = 0
        tx.publish("SEROCS_HUMAN_INPUT", m.encode())
        k += 1
if rate > 0:
    threading.Thread(target=publish, daemon=True).start()
end = time.time() + seconds
while time.time() < end:
    rx.handle_timeout(50)
print("\n".join(rows))
"#;

/// A rospy wrist tracker: PointStamped in base_link at `rate` Hz, stamped with the capture
/// time, the capture time also in `y`.
const ROSPY_SCRIPT: &str = r#"
import sys, time, rospy
from geometry_msgs.msg import PointStamped
rate, seconds, t0, drift = float(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
rospy.init_node("wrist_tracker", anonymous=True, disable_signals=True)
pub = rospy.Publisher("/human/right_wrist", PointStamped, queue_size=100, tcp_nodelay=True)
period, k, start = 1.0 / rate, 0, time.time()
while time.time() < start + seconds:
    due = start + k * period
    wait = due - time.time()
    if wait > 0:
        time.sleep(wait)
    tc = time.time()
    m = PointStamped()
    m.header.stamp = rospy.Time.from_sec(tc)
    m.header.frame_id = "base_link"
    m.point.x = 1.0; m.point.y = -0.3 + drift * (tc - t0); m.point.z = 0.3
    pub.publish(m)
    k += 1
"#;

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * q).round() as usize]
}

struct Ages {
    reported: Vec<f64>,
    truth: Vec<f64>,
    rejected: u64,
    source: String,
    /// serocs' own log (warnings and up), shown when a check fails.
    log: String,
}

/// Held by each test for its whole run, trackers included: these are latency measurements
/// of 1–3 ms, and three trackers plus three serocs processes on two cores measure the
/// machine, not serocs.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `serocs run` for [`RUN_S`] with `sets`, while the python LCM script listens (and
/// tracks at `lcm_rate` Hz when > 0); returns the ages after [`SETTLE_S`].
fn measure(
    url: &str,
    pydir: &Path,
    lcm_rate: f64,
    sets: &[String],
    env: &[(&str, String)],
    t0: f64,
) -> Ages {
    let python = lcm_support::python().expect("checked by the caller");
    // Built (when needed) before the tracker starts its fixed-length run.
    let serocs = serocs_binary();
    let listen = (RUN_S + 6.0).to_string();
    let mut script = lcm_support::Reaper(lcm_support::spawn_python(
        &python,
        pydir,
        LCM_SCRIPT,
        &[
            url,
            &lcm_rate.to_string(),
            &listen,
            &t0.to_string(),
            &DRIFT.to_string(),
        ],
    ));
    std::thread::sleep(Duration::from_millis(300));
    let mut cmd = Command::new(serocs);
    cmd.current_dir(workspace_root())
        .args(["run", "--duration", &RUN_S.to_string(), "--quiet"])
        .args(["--set", &format!("lcm.url={url}")])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for s in sets {
        cmd.args(["--set", s]);
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("serocs runs");
    let summary = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "serocs run failed:\n{summary}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut text = String::new();
    script
        .0
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    let mut script_err = String::new();
    let _ = script
        .0
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut script_err);
    let _ = script.0.wait();
    let mut ages = Ages {
        reported: Vec::new(),
        truth: Vec::new(),
        rejected: 0,
        source: String::new(),
        log: String::from_utf8_lossy(&out.stderr).to_string(),
    };
    let mut first: Option<f64> = None;
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 6 {
            continue;
        }
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        let received = num(0);
        let start = *first.get_or_insert(received);
        if received - start < SETTLE_S {
            continue;
        }
        let captured = t0 + (num(2) + 0.3) / DRIFT;
        ages.reported.push(num(1));
        ages.truth.push(received - captured);
        ages.rejected = f[4].parse().unwrap();
        ages.source = f[5].to_string();
    }
    assert!(
        ages.reported.len() > 300,
        "only {} human records heard after the first {SETTLE_S} s:\n{summary}\npython: {script_err}\nserocs: {}",
        ages.reported.len(),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        summary.contains("human ("),
        "the summary counts the human input:\n{summary}"
    );
    ages
}

fn check(what: &str, tracker_period: f64, transport: f64, mut ages: Ages) {
    let bound = CONTROL_PERIOD_S + transport;
    let diffs: Vec<f64> = ages
        .truth
        .iter()
        .zip(&ages.reported)
        .map(|(t, r)| (t - r).abs())
        .collect();
    let mut diffs = diffs;
    let (r50, r99) = (
        quantile(&mut ages.reported, 0.5),
        quantile(&mut ages.reported, 0.99),
    );
    let (t50, t99) = (
        quantile(&mut ages.truth, 0.5),
        quantile(&mut ages.truth, 0.99),
    );
    let d99 = quantile(&mut diffs, 0.99);
    eprintln!(
        "{what}: reported age p50 {:.1} ms p99 {:.1} ms; true age at telemetry receipt p50 {:.1} ms p99 {:.1} ms; |true − reported| p99 {:.1} ms; {} records; {} rejected",
        r50 * 1e3,
        r99 * 1e3,
        t50 * 1e3,
        t99 * 1e3,
        d99 * 1e3,
        ages.reported.len(),
        ages.rejected
    );
    assert!(r99 <= bound, "{what}: reported age p99 {r99} s > {bound} s");
    assert!(
        t99 <= bound + tracker_period,
        "{what}: true age p99 {t99} s > {} s",
        bound + tracker_period
    );
    assert!(
        d99 <= 0.010,
        "{what}: reported age off the truth by {d99} s (p99)"
    );
    assert_eq!(
        ages.rejected, 0,
        "{what}: a plausible tracker is not rejected; serocs logged:\n{}",
        ages.log
    );
}

fn lcm_tracker(rate: f64, port_offset: u16) {
    let _serial = one_at_a_time();
    if lcm_support::python().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let pydir = lcm_support::gen_python(dir.path());
    let url = lcm_support::url(21_000 + port_offset + (std::process::id() % 9_000) as u16);
    let t0 = unix_now();
    let ages = measure(
        &url,
        &pydir,
        rate,
        &["human.source=lcm".into(), "ros.enabled=false".into()],
        &[],
        t0,
    );
    assert_eq!(ages.source, "lcm");
    check(
        &format!("LCM tracker at {rate} Hz"),
        1.0 / rate,
        LCM_TRANSPORT_S,
        ages,
    );
}

#[test]
fn lcm_tracker_at_250_hz_is_consumed_fresh() {
    lcm_tracker(250.0, 0);
}

#[test]
fn lcm_tracker_at_1_khz_is_consumed_fresh() {
    lcm_tracker(1000.0, 10_000);
}

#[test]
fn rospy_tracker_at_250_hz_is_consumed_fresh() {
    let _serial = one_at_a_time();
    let Some(master) = ros1_support::Master::start() else {
        return;
    };
    if lcm_support::python().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let pydir = lcm_support::gen_python(dir.path());
    let url = lcm_support::url(41_000 + (std::process::id() % 9_000) as u16);
    // Built before the tracker starts its fixed-length run.
    serocs_binary();
    let t0 = unix_now();
    let seconds = (RUN_S + 6.0).to_string();
    let mut tracker = master.command(ros1_support::PYTHON);
    tracker
        .args(["-c", ROSPY_SCRIPT])
        .args(["250", &seconds, &t0.to_string(), &DRIFT.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let _tracker = lcm_support::Reaper(tracker.spawn().expect("rospy tracker starts"));
    let ages = measure(
        &url,
        &pydir,
        0.0,
        &[
            "human.source=ros".into(),
            format!("ros.master_uri={}", master.uri()),
        ],
        &[
            ("ROS_MASTER_URI", master.uri()),
            ("ROS_IP", "127.0.0.1".into()),
            ("ROS_HOME", master.home.path().display().to_string()),
        ],
        t0,
    );
    assert_eq!(ages.source, "ros");
    check(
        "rospy tracker at 250 Hz",
        1.0 / 250.0,
        ROS_TRANSPORT_S,
        ages,
    );
}
