//! `serocs run` end to end: the real binary against the embedded simulated controller, with a
//! real rosmaster and a real LCM subscriber (PyPI lcm, decoding with lcm-gen's Python types)
//! attached; the MCAP it writes is validated by an independent reader (PyPI mcap +
//! mcap-ros1-support) that decodes every channel.
//!
//! The run is a fault drill: every fault of issue #8 is injected once (`--inject`: link drop,
//! e-stop, human lost, tracker glitch, missed deadline, LCM down) and the rosmaster is stopped
//! and restarted mid-run (ROS down). From the telemetry the subscriber heard it checks that each
//! fault bit rose inside its window, that the robot held (zero commanded velocity, no motion)
//! while the link, the e-stop or the human was lost, that it resumed afterwards, that the
//! setpoint never led the arm by more than the cell allows, and that the session summary and
//! the fault counters count the drills.

mod lcm_support;
mod record_support;
mod ros1_support;

use std::io::{BufRead as _, BufReader, Read as _};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serocs_control::telemetry::fault::{
    DEADLINE_MISSED, ESTOP, HUMAN_LOST, HUMAN_STALE, LCM_DOWN, LINK_LOST, NAMES,
    PREDICTION_INVALID, ROS_DOWN,
};
use serocs_tests::{serocs_binary, workspace_root};

/// Session seconds of the drills (`KIND@T+DUR`) and of the ROS master outage.
const DRILLS: [&str; 6] = [
    "link-drop@2.5+0.5",
    "estop@4.5+1",
    "human-lost@7+1.5",
    "tracker-glitch@10",
    "deadline-miss@11+0.1",
    "lcm-down@12+1",
];
const ROS_DOWN_AT: f64 = 14.0;
const RUN_S: f64 = 18.0;

const HOLDING: u32 = LINK_LOST | ESTOP | HUMAN_LOST;

/// The python subscriber: decodes the faults, command, state and timing of every tick with
/// lcm-gen's types and writes one line per message to a file; counts every SEROCS_ channel on
/// stdout. Runs until its stdin closes (the test closes it once serocs has exited), then
/// handles what is still queued; at most 280 s.
const SUBSCRIBER: &str = r#"
import select, sys, time, lcm
from serocs import faults_t, human_observation_t, robot_command_t, robot_state_t, timing_t
url, out = sys.argv[1], sys.argv[2]
counts, rows, last = {}, [], [None]
j = lambda v: ",".join(repr(float(x)) for x in v)
def on(ch, data):
    counts[ch] = counts.get(ch, 0) + 1
    last[0] = time.time()
    if ch == "SEROCS_FAULTS":
        m = faults_t.decode(data)
        rows.append("F %d %d %d %s" % (m.tick, m.utime, m.active, ",".join(str(x) for x in m.raised)))
    elif ch == "SEROCS_ROBOT_COMMAND":
        m = robot_command_t.decode(data)
        rows.append("C %d %d %s %s" % (m.tick, m.utime, j(m.q), j(m.qd)))
    elif ch == "SEROCS_ROBOT_STATE":
        m = robot_state_t.decode(data)
        rows.append("S %d %d %s" % (m.tick, m.utime, j(m.q)))
    elif ch == "SEROCS_HUMAN":
        m = human_observation_t.decode(data)
        by = dict(zip(m.reasons, m.rejected_by_reason))
        rows.append("H %d %d %d %d" % (m.tick, m.utime, by.get("non_finite", 0),
                    by.get("out_of_bounds", 0) + by.get("too_fast", 0)))
    elif ch == "SEROCS_TIMING":
        m = timing_t.decode(data)
        rows.append("T %d %d %r %d %r" % (m.tick, m.utime, m.jitter, m.deadline_misses, m.t_cell))
lc = lcm.LCM(url)
lc.subscribe("SEROCS_.*", on)
end = time.time() + 280.0
while time.time() < end:
    lc.handle_timeout(100)
    ready, _, _ = select.select([sys.stdin], [], [], 0)
    if ready and not sys.stdin.read(1):
        break
while lc.handle_timeout(200) > 0:
    pass
with open(out, "w") as f:
    f.write("\n".join(rows) + "\n")
for k in sorted(counts):
    print(k, counts[k])
"#;

/// One tick as heard on LCM (the parts that arrived).
#[derive(Debug, Default, Clone)]
struct Tick {
    t: f64,
    active: Option<u32>,
    raised: Vec<u64>,
    q_cmd: Option<[f64; 6]>,
    qd_cmd: Option<[f64; 6]>,
    q: Option<[f64; 6]>,
    misses: Option<u64>,
    /// Human observations rejected as non-finite, and as out of bounds or too fast.
    rejected: Option<(u64, u64)>,
}

fn joints(s: &str) -> [f64; 6] {
    let v: Vec<f64> = s.split(',').map(|x| x.parse().unwrap()).collect();
    v.try_into().expect("6 joints")
}

fn parse_ticks(text: &str) -> Vec<Tick> {
    // `utime` is Unix time of the tick; the session's own clock is timing_t's `t_cell`. One
    // timing row gives the session's Unix origin, which places every row on session time.
    let origin_us = text
        .lines()
        .map(|l| l.split(' ').collect::<Vec<_>>())
        .find(|f| f[0] == "T" && f.len() > 5)
        .map(|f| f[2].parse::<f64>().unwrap() - f[5].parse::<f64>().unwrap() * 1e6)
        .expect("at least one SEROCS_TIMING message");
    let mut by_tick: std::collections::BTreeMap<u64, Tick> = Default::default();
    for line in text.lines().filter(|l| !l.is_empty()) {
        let f: Vec<&str> = line.split(' ').collect();
        let tick = by_tick.entry(f[1].parse().unwrap()).or_default();
        tick.t = (f[2].parse::<f64>().unwrap() - origin_us) * 1e-6;
        match f[0] {
            "F" => {
                tick.active = Some(f[3].parse().unwrap());
                tick.raised = f[4].split(',').map(|x| x.parse().unwrap()).collect();
            }
            "C" => {
                tick.q_cmd = Some(joints(f[3]));
                tick.qd_cmd = Some(joints(f[4]));
            }
            "S" => tick.q = Some(joints(f[3])),
            "T" => tick.misses = Some(f[4].parse().unwrap()),
            "H" => tick.rejected = Some((f[3].parse().unwrap(), f[4].parse().unwrap())),
            other => panic!("unknown row {other}"),
        }
    }
    by_tick.into_values().collect()
}

fn in_window(ticks: &[Tick], from: f64, to: f64) -> impl Iterator<Item = &Tick> {
    ticks.iter().filter(move |k| k.t >= from && k.t < to)
}

/// Longest run of consecutive heard ticks in `[from, to)` with `bit` active, in seconds.
fn longest_active(ticks: &[Tick], bit: u32, from: f64, to: f64) -> f64 {
    let (mut best, mut since) = (0.0f64, None::<f64>);
    for k in in_window(ticks, from, to).filter(|k| k.active.is_some()) {
        if k.active.unwrap() & bit != 0 {
            let s = *since.get_or_insert(k.t);
            best = best.max(k.t - s);
        } else {
            since = None;
        }
    }
    best
}

/// The faults counter of `bit` at the last heard tick before `t`.
fn raised_before(ticks: &[Tick], bit: u32, t: f64) -> u64 {
    ticks
        .iter()
        .rev()
        .find(|k| k.t < t && !k.raised.is_empty())
        .map_or(0, |k| k.raised[bit.trailing_zeros() as usize])
}

fn max_abs(v: &[f64; 6]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Largest per-joint spread of the measured joints over `[from, to)`.
fn q_spread(ticks: &[Tick], from: f64, to: f64) -> f64 {
    let qs: Vec<[f64; 6]> = in_window(ticks, from, to).filter_map(|k| k.q).collect();
    (0..6)
        .map(|j| {
            let (lo, hi) = qs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                    (lo.min(q[j]), hi.max(q[j]))
                });
            if qs.is_empty() { 0.0 } else { hi - lo }
        })
        .fold(0.0, f64::max)
}

/// First and last heard tick in `[from, to)` with `bit` active.
fn active_span(ticks: &[Tick], bit: u32, from: f64, to: f64) -> Option<(f64, f64)> {
    let times: Vec<f64> = in_window(ticks, from, to)
        .filter(|k| k.active.is_some_and(|a| a & bit != 0))
        .map(|k| k.t)
        .collect();
    Some((*times.first()?, *times.last()?))
}

/// Asserts the robot moves again in `[from, to)`: a tick with no holding fault and a
/// non-zero commanded velocity, and measurable motion of the arm.
fn assert_resumed(ticks: &[Tick], what: &str, from: f64, to: f64) {
    let moving = in_window(ticks, from, to).any(|k| {
        k.active.is_some_and(|a| a & HOLDING == 0) && k.qd_cmd.is_some_and(|qd| max_abs(&qd) > 1e-3)
    });
    assert!(moving, "{what}: no commanded motion in [{from}, {to})");
    let spread = q_spread(ticks, from, to);
    assert!(
        spread > 1e-3,
        "{what}: the arm did not move in [{from}, {to}): {spread}"
    );
}

#[test]
fn serocs_run_fault_drill_with_rosmaster_lcm_and_mcap() {
    let Some(mut master) = ros1_support::Master::start() else {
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
    let rows_path = dir.path().join("ticks.txt");
    // A port of this run's own: copies of this test in other checkouts on the machine must
    // not be heard (TTL 0 multicast is shared by every process on the host).
    let url = lcm_support::url(20_000 + (std::process::id() % 20_000) as u16);
    let pydir = lcm_support::gen_python(dir.path());

    let mut sub = lcm_support::Reaper(
        Command::new(&lcm_python)
            .arg("-u")
            .arg("-c")
            .arg(SUBSCRIBER)
            .args([url.as_str(), rows_path.to_str().unwrap()])
            .env("PYTHONPATH", &pydir)
            .stdin(Stdio::piped())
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
            &RUN_S.to_string(),
            "--quiet",
            "--bench",
        ])
        .args(["--predictor", "nn"])
        .arg("--record")
        .arg(&mcap)
        .args(["--set", &format!("lcm.url={url}")])
        .args(["--set", &format!("ros.master_uri={}", master.uri())])
        .env("ROS_MASTER_URI", master.uri())
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOME", master.home.path())
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for d in DRILLS {
        cmd.args(["--inject", d]);
    }
    let spawned = Instant::now();
    let mut child = lcm_support::Reaper(cmd.spawn().expect("serocs starts"));
    let stdout = {
        let mut out = child.0.stdout.take().unwrap();
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        })
    };
    let (started_tx, started_rx) = mpsc::channel();
    let stderr = {
        let err = child.0.stderr.take().unwrap();
        std::thread::spawn(move || {
            let mut all = String::new();
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                // Printed as the control loop's clock starts.
                if line.starts_with("serocs run:") {
                    let _ = started_tx.send(Instant::now());
                }
                all.push_str(&line);
                all.push('\n');
            }
            all
        })
    };
    let started = started_rx
        .recv_timeout(Duration::from_secs(240))
        .expect("serocs started its control loop within 240 s");
    eprintln!(
        "serocs start-up (process start to the control loop): {:.1} s",
        (started - spawned).as_secs_f64()
    );

    // ROS down: the master stops mid-run and comes back on the same port.
    let until = started + Duration::from_secs_f64(ROS_DOWN_AT);
    std::thread::sleep(until.saturating_duration_since(Instant::now()));
    let port = master.port;
    master.stop();
    let _first_master = master;
    let master = ros1_support::Master::start_with("/usr/bin/rosmaster".into(), port);

    let end = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "serocs run did not finish");
        std::thread::sleep(Duration::from_millis(100));
    };
    let stdout = stdout.join().unwrap();
    let stderr = stderr.join().unwrap();
    eprintln!(
        "serocs run finished {:.1} s after spawning",
        spawned.elapsed().as_secs_f64()
    );
    assert!(
        status.success(),
        "serocs run failed: {status}\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("safety (eq. 11"), "{stdout}");
    assert!(stdout.contains("efficiency (eq. 12"), "{stdout}");
    assert!(stdout.contains("prediction error (nn)"), "{stdout}");
    assert!(stdout.contains("CPU per thread"), "{stdout}");
    assert!(stdout.contains("recorded"), "{stdout}");
    // Every drill was logged and is listed in the summary.
    for d in DRILLS {
        assert!(
            stdout.contains(&format!("fault drill {d}: injected at")),
            "{d} missing from the summary:\n{stdout}"
        );
        assert!(
            stderr.contains(&format!("fault drill {d}: injected at t =")),
            "{d} not logged:\n{stderr}"
        );
    }
    assert!(stderr.contains("LCM down: "), "{stderr}");

    // The LCM subscriber heard every telemetry channel.
    drop(sub.0.stdin.take());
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
    let ticks = parse_ticks(&std::fs::read_to_string(&rows_path).unwrap());
    assert!(
        ticks.len() > 1000,
        "{} ticks heard, t {:?} … {:?}\n{sub_out}\n{stderr}",
        ticks.len(),
        ticks.first().map(|k| k.t),
        ticks.last().map(|k| k.t)
    );
    let report = FaultReport::new(&ticks, &stdout);

    // While the link, the e-stop or the human is lost the command is a hold: zero velocity.
    for k in ticks
        .iter()
        .filter(|k| k.active.is_some_and(|a| a & HOLDING != 0))
    {
        if let Some(qd) = k.qd_cmd {
            assert_eq!(max_abs(&qd), 0.0, "moving while held at t {}: {k:?}", k.t);
        }
    }
    // Whatever happens, the setpoint never leads the measured arm by more than the cell's
    // max_setpoint_lead (0.15 rad) — also on the tick after the stall.
    for k in &ticks {
        if let (Some(q), Some(qc)) = (k.q, k.q_cmd) {
            let lead = (0..6).map(|j| (qc[j] - q[j]).abs()).fold(0.0, f64::max);
            assert!(lead <= 0.15 + 1e-9, "setpoint lead {lead} at t {}", k.t);
        }
    }

    // link-drop@2.5+0.5: link lost, held, reconnected, resumed.
    report.raised_in(LINK_LOST, 2.5, 3.0 + 1.5, 0.3);
    assert_resumed(&ticks, "after the link drop", 3.0, 4.5);
    // estop@4.5+1: held with the arm still, resumed after the release.
    let (on, off) = report.raised_in(ESTOP, 4.5, 5.5 + 0.6, 0.5);
    let spread = q_spread(&ticks, on + 0.1, off);
    assert!(spread < 2e-3, "the arm moved {spread} rad under e-stop");
    assert_resumed(&ticks, "after the e-stop", off, 7.0);
    // human-lost@7+1.5: stale after 0.25 s (last position, growing margin), then lost after
    // 1 s: stopped, resumed when tracking returns.
    report.raised_in(HUMAN_STALE, 7.0, 8.1, 0.5);
    let (on, off) = report.raised_in(HUMAN_LOST, 7.0 + 0.9, 8.5 + 0.3, 0.3);
    let spread = q_spread(&ticks, on + 0.4, off);
    assert!(
        spread < 2e-3,
        "the arm moved {spread} rad with the human lost"
    );
    assert_resumed(&ticks, "after tracking returned", off, 10.0);
    // tracker-glitch@10: the NaN and the three jumps are rejected by the plausibility gate,
    // counted by reason, so the prediction is never poisoned (it was distrusted before the
    // gate existed).
    let rejected = |from: f64, to: f64| {
        let seen: Vec<(u64, u64)> = in_window(&ticks, from, to)
            .filter_map(|t| t.rejected)
            .collect();
        (seen.first().copied(), seen.last().copied())
    };
    let (Some(before), Some(after)) = rejected(9.5, 11.0) else {
        panic!("no human_observation_t heard around the tracker glitch");
    };
    assert!(
        after.0 > before.0 && after.1 >= before.1 + 3,
        "tracker glitch: rejections (non_finite, out_of_bounds + too_fast) went from {before:?} to {after:?}"
    );
    assert_eq!(
        raised_before(&ticks, PREDICTION_INVALID, 11.0)
            - raised_before(&ticks, PREDICTION_INVALID, 9.9),
        0,
        "the glitch reached the predictor"
    );
    // deadline-miss@11+0.1: the scheduler skipped ≥ 10 deadlines at once, and it was flagged.
    report.raised_in(DEADLINE_MISSED, 11.0, 11.5, 0.0);
    let timing: Vec<(f64, u64)> = in_window(&ticks, 10.5, 11.6)
        .filter_map(|k| Some((k.t, k.misses?)))
        .collect();
    let jump = timing
        .windows(2)
        .map(|w| w[1].1 - w[0].1)
        .max()
        .unwrap_or(0);
    assert!(
        jump >= 10,
        "no stall of 0.1 s in the miss counter: {timing:?}"
    );
    // lcm-down@12+1: nothing heard during the outage, the counter rose by the time it came
    // back (the bit itself travels on the MCAP, below).
    let heard = in_window(&ticks, 12.1, 12.9).count();
    assert_eq!(heard, 0, "LCM telemetry heard while LCM was down");
    assert!(
        raised_before(&ticks, LCM_DOWN, RUN_S + 1.0) > raised_before(&ticks, LCM_DOWN, 12.0),
        "lcm_down not counted"
    );
    // ROS down at 14 s: raised, and cleared again once the new master answers.
    let (_, off) = report.raised_in(ROS_DOWN, ROS_DOWN_AT, RUN_S, 0.2);
    assert!(
        off < RUN_S - 0.2,
        "ROS still down at the end (the master restarted)"
    );

    // The MCAP: an independent reader checks every CRC and decodes every message; the
    // recorded /diagnostics carry the faults, LCM down included (the recorder does not depend
    // on LCM).
    let read_at = Instant::now();
    let out = Command::new(&mcap_python)
        .arg(workspace_root().join("tests/scripts/mcap_session_summary.py"))
        .arg(&mcap)
        .output()
        .expect("run the python MCAP reader");
    assert!(
        out.status.success(),
        "the python MCAP reader rejected the recording:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("MCAP read in {:.1} s", read_at.elapsed().as_secs_f64());
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let topics = summary["topics"].as_object().unwrap();
    for t in [
        "/joint_states",
        "/tf",
        "/tf_static",
        "/diagnostics",
        "/serocs/plan_markers",
        "/lcm/SEROCS_PLAN",
        "/lcm/SEROCS_ROBOT_STATE",
    ] {
        assert!(topics.contains_key(t), "{t} missing from {topics:?}");
    }
    let messages: u64 = topics.values().map(|n| n.as_u64().unwrap()).sum();
    assert!(messages > 1000, "{messages} messages");
    assert_eq!(summary["joint_names"].as_array().unwrap().len(), 6);
    let recorded_active: Vec<&str> = summary["fault_actives"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    // (prediction_invalid is not among them: the tracker glitch is rejected before the
    // predictor now.)
    for name in ["link_lost", "estop", "human_lost", "lcm_down", "ros_down"] {
        assert!(
            recorded_active
                .iter()
                .any(|a| a.split(',').any(|x| x == name)),
            "{name} never active in the recorded /diagnostics: {recorded_active:?}"
        );
    }

    // `serocs replay` republishes the recording to ROS (on the restarted master): rostopic
    // sees the joint states again and the latched static frames.
    let mut replay = master.command(serocs.to_str().unwrap());
    replay
        .current_dir(workspace_root())
        .args(["replay", "--speed", "2", "--lcm-url", &url])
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
    let out = replay.0.wait_with_output_bounded(Duration::from_secs(90));
    assert!(
        out.contains("replayed") && out.contains("on LCM, 0 skipped"),
        "{out}"
    );
}

/// The fault counters as heard on LCM and as printed in the session summary.
struct FaultReport<'a> {
    ticks: &'a [Tick],
    summary: std::collections::BTreeMap<String, u64>,
}

impl<'a> FaultReport<'a> {
    fn new(ticks: &'a [Tick], stdout: &str) -> Self {
        // `faults raised ["link_lost×2", …]`
        let line = stdout
            .lines()
            .find(|l| l.contains("faults raised"))
            .expect("the summary lists the faults raised");
        let list = line.split("faults raised").nth(1).unwrap();
        let summary = list
            .split('"')
            .filter_map(|item| item.split_once('×'))
            .map(|(name, n)| (name.to_string(), n.parse().unwrap()))
            .collect();
        Self { ticks, summary }
    }

    /// Asserts `bit` rose inside `[from, to)` and stayed on for at least `min_s` there; that
    /// the fault counter and the session summary counted it. Returns the first and last tick
    /// it was seen active in the window.
    fn raised_in(&self, bit: u32, from: f64, to: f64, min_s: f64) -> (f64, f64) {
        let name = NAMES[bit.trailing_zeros() as usize];
        let span = active_span(self.ticks, bit, from, to)
            .unwrap_or_else(|| panic!("{name} never active in [{from}, {to})"));
        let longest = longest_active(self.ticks, bit, from, to);
        assert!(
            longest >= min_s,
            "{name} active only {longest} s in [{from}, {to})"
        );
        let before = raised_before(self.ticks, bit, span.0);
        let after = raised_before(self.ticks, bit, span.1 + 1e-6);
        assert!(
            after > before,
            "{name}: counter {before} → {after} over {span:?}"
        );
        let printed = self.summary.get(name).copied().unwrap_or(0);
        assert!(
            printed >= after,
            "{name}: the summary says {printed}, LCM heard {after}"
        );
        span
    }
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
