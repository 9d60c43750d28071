//! Live interop on loopback multicast with TTL 0, each test on its own port: a real LCM
//! subscriber (PyPI lcm 1.5.3) decodes what serocs publishes, including a fragmented message;
//! serocs decodes what a real LCM publisher sends; Debian's lcm-logger records serocs' traffic
//! and serocs reads that log; lcm-logplayer replays a log serocs wrote.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serocs_bridge::lcm::telemetry::channel;
use serocs_bridge::lcm::types::LcmType;
use serocs_bridge::lcm::types::serocs::{HumanInput, Plan};
use serocs_bridge::lcm::{
    EventLogReader, EventLogWriter, HumanInputSubscriber, Lcm, LcmReceiver, LcmSender, LcmUrl,
    PublisherConfig, TelemetryPublisher,
};
use serocs_control::telemetry::{Telemetry, fault};

mod lcm_support;
use lcm_support::*;

/// A plan long enough to need 4 LC03 fragments (3000 points, about 216 kB).
const BIG: usize = 3000;
const BIG_CHANNEL: &str = "SEROCS_BIG_PLAN";

fn joint_names() -> Vec<String> {
    (1..=6).map(|i| format!("joint_{i}")).collect()
}

fn record() -> Telemetry {
    let mut t = Telemetry::empty("lr-rls");
    t.t = 2.5;
    t.tick = 312;
    t.record = 312;
    t.human.tracked = true;
    t.human.wrist_raw.x = 0.81;
    t.prediction.valid = true;
    t.prediction.horizon = 8;
    t.prediction.points[7].x = 0.66;
    t.robot.q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
    t.plan.len = 64;
    t.plan.q[63][2] = 1.25;
    t.faults.update(fault::HUMAN_STALE);
    t
}

fn wait_for_file(path: &std::path::Path) {
    let end = Instant::now() + Duration::from_secs(10);
    while !path.exists() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn rust_to_rust_fragmented_on_loopback_multicast() {
    let url = LcmUrl::parse(&url(7681)).unwrap();
    let mut lcm = Lcm::new(&url).unwrap();
    let big = plan(BIG).encode().unwrap();
    assert!(big.len() > 65_499 * 3);
    let mut got = None;
    for _ in 0..20 {
        assert_eq!(lcm.publish(BIG_CHANNEL, &big).unwrap(), 4);
        if let Some(m) = lcm.recv_timeout(Duration::from_millis(200)).unwrap() {
            got = Some(m);
            break;
        }
    }
    let m = got.expect("own fragmented message never arrived");
    assert_eq!(m.channel, BIG_CHANNEL);
    assert_eq!(Plan::decode(&m.payload).unwrap(), plan(BIG));
    assert_eq!(m.sender.port(), lcm.sender.local_addr().unwrap().port());
    assert_eq!(lcm.receiver.stats().reassembly.completed, 1);
}

#[test]
fn self_test_and_garbage_datagrams_are_counted_and_skipped() {
    let url = LcmUrl::parse(&url(7687)).unwrap();
    let mut lcm = Lcm::new(&url).unwrap();
    let raw = std::net::UdpSocket::bind("0.0.0.0:0").unwrap();
    raw.set_multicast_ttl_v4(0).unwrap();
    let mut got = None;
    for _ in 0..20 {
        lcm.publish("LCM_SELF_TEST", b"lcm self test").unwrap();
        raw.send_to(b"LC02\0\0\0\x01no-nul-terminator", url.group)
            .unwrap();
        raw.send_to(b"XXXXjunk", url.group).unwrap();
        lcm.publish("REAL", b"payload").unwrap();
        if let Some(m) = lcm.recv_timeout(Duration::from_millis(200)).unwrap() {
            got = Some(m);
            break;
        }
    }
    let m = got.expect("nothing arrived");
    assert_eq!(
        (m.channel.as_str(), m.payload.as_slice()),
        ("REAL", b"payload".as_slice())
    );
    let stats = lcm.receiver.stats();
    assert!(stats.self_test >= 1 && stats.malformed >= 2, "{stats:?}");
}

const PY_SUBSCRIBER: &str = r#"
import sys, select, time, lcm
from serocs import *
url, expect = sys.argv[1], set(sys.argv[2].split(","))
types = {"SEROCS_HUMAN": human_observation_t, "SEROCS_HUMAN_FILTERED": human_state_t,
         "SEROCS_PREDICTION": prediction_t, "SEROCS_ROBOT_STATE": robot_state_t,
         "SEROCS_ROBOT_COMMAND": robot_command_t, "SEROCS_PLAN": plan_t, "SEROCS_SAFETY": safety_t,
         "SEROCS_TIMING": timing_t, "SEROCS_FAULTS": faults_t, "SEROCS_LINK": link_health_t,
         "SEROCS_BIG_PLAN": plan_t}
seen = {}
def handler(ch, data):
    seen[ch] = types[ch].decode(data)
lc = lcm.LCM(url)
lc.subscribe("SEROCS_.*", handler)
print("READY", flush=True)
end = time.time() + 20
while time.time() < end and not expect <= set(seen):
    if select.select([lc.fileno()], [], [], 0.1)[0]:
        lc.handle()
for ch in sorted(seen):
    m = seen[ch]
    if ch == "SEROCS_BIG_PLAN":
        print(ch, m.n_points, m.q[-1][5], m.flange[-1].x)
    elif ch == "SEROCS_PLAN":
        print(ch, m.n_points, m.q[63][2], m.utime)
    elif ch == "SEROCS_ROBOT_STATE":
        print(ch, m.joint_names[5], m.q[2], m.tick)
    elif ch == "SEROCS_PREDICTION":
        print(ch, m.predictor, m.horizon, m.points[7].x)
    elif ch == "SEROCS_FAULTS":
        print(ch, m.active, m.names[2], m.raised[2])
    elif ch == "SEROCS_HUMAN":
        print(ch, m.tracked, m.wrist.x)
    else:
        print(ch, m.utime)
"#;

#[test]
fn python_lcm_decodes_what_serocs_publishes() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let py = gen_python(dir.path());
    let u = url(7682);
    let mut expect: Vec<&str> = channel::PUBLISHED.to_vec();
    expect.push(BIG_CHANNEL);
    let mut child = Reaper(spawn_python(
        &python,
        &py,
        PY_SUBSCRIBER,
        &[&u, &expect.join(",")],
    ));
    let mut out = BufReader::new(child.0.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "READY", "python subscriber did not start");

    let lcm_url = LcmUrl::parse(&u).unwrap();
    let publisher = TelemetryPublisher::spawn_telemetry(&lcm_url, 16, &joint_names()).unwrap();
    let mut sender = LcmSender::new(&lcm_url).unwrap();
    let big = plan(BIG).encode().unwrap();
    let end = Instant::now() + Duration::from_secs(20);
    while child.0.try_wait().unwrap().is_none() && Instant::now() < end {
        publisher.offer(&record());
        sender.publish(BIG_CHANNEL, &big).unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let stats = publisher.shutdown().unwrap();
    assert_eq!(stats.errors, 0);
    let mut text = String::new();
    out.read_to_string(&mut text).unwrap();
    let mut err = String::new();
    child
        .0
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let lines: Vec<&str> = text.lines().collect();
    for ch in &expect {
        assert!(
            lines.iter().any(|l| l.starts_with(&format!("{ch} "))),
            "{ch} not received: {text}\n{err}"
        );
    }
    let has = |l: &str| assert!(lines.contains(&l), "missing {l:?} in {text}");
    has("SEROCS_BIG_PLAN 3000 2999.5 2.999");
    has("SEROCS_PLAN 64 1.25 2500000");
    has("SEROCS_ROBOT_STATE joint_6 0.3 312");
    has("SEROCS_PREDICTION lr-rls 8 0.66");
    has("SEROCS_FAULTS 4 human_stale 1");
    has("SEROCS_HUMAN True 0.81");
}

const PY_PUBLISHER: &str = r#"
import sys, time, lcm
from serocs import *
url = sys.argv[1]
lc = lcm.LCM(url)
h = human_input_t(); h.utime = 1765000000250000; h.wrist.x = 0.9; h.wrist.y = -0.2; h.wrist.z = 0.35
h.has_elbow = True; h.elbow.x = 1.1; h.elbow.y = -0.2; h.elbow.z = 0.45; h.action = 3
big = make_plan(3000)
for _ in range(300):
    lc.publish("SEROCS_HUMAN_INPUT", h.encode())
    lc.publish("SEROCS_BIG_PLAN", big.encode())
    time.sleep(0.05)
"#;

#[test]
fn serocs_decodes_what_python_lcm_publishes() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let py = gen_python(dir.path());
    let u = url(7683);
    let mut rx = LcmReceiver::new(&LcmUrl::parse(&u).unwrap()).unwrap();
    let script = format!("{PY_PLAN}\n{PY_PUBLISHER}");
    let _child = Reaper(spawn_python(&python, &py, &script, &[&u]));
    let (mut input, mut big) = (None, None);
    let end = Instant::now() + Duration::from_secs(20);
    while (input.is_none() || big.is_none()) && Instant::now() < end {
        let Some(m) = rx.recv_timeout(Duration::from_millis(200)).unwrap() else {
            continue;
        };
        match m.channel.as_str() {
            channel::HUMAN_INPUT => input = Some(HumanInput::decode(&m.payload).unwrap()),
            BIG_CHANNEL => big = Some(Plan::decode(&m.payload).unwrap()),
            other => panic!("unexpected channel {other}"),
        }
    }
    let input = input.expect("no human input from python");
    assert_eq!((input.wrist.x, input.wrist.y, input.action), (0.9, -0.2, 3));
    assert!(input.has_elbow && input.elbow.z == 0.45);
    assert_eq!(big.expect("no fragmented plan from python"), plan(BIG));
    let stats = rx.stats();
    assert_eq!(stats.malformed, 0);
    assert!(stats.reassembly.completed >= 1);
}

#[test]
fn human_input_subscriber_yields_python_tracker_samples() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let py = gen_python(dir.path());
    let u = url(7684);
    let origin = 1_765_000_000_000_000;
    let sub = HumanInputSubscriber::spawn(&LcmUrl::parse(&u).unwrap(), 8, origin).unwrap();
    let script = format!("{PY_PLAN}\n{PY_PUBLISHER}");
    let _child = Reaper(spawn_python(&python, &py, &script, &[&u]));
    let s = sub
        .recv_timeout(Duration::from_secs(20))
        .expect("no sample from the python tracker");
    assert_eq!(s.t, 0.25);
    assert_eq!((s.wrist.x, s.wrist.y, s.wrist.z), (0.9, -0.2, 0.35));
    assert_eq!(s.action, Some(3));
    assert_eq!(s.elbow.map(|e| e.x), Some(1.1));
    let stats = sub.stats();
    assert_eq!(stats.rejected, 0);
    assert!(stats.samples >= 1);
}

fn kill_int(child: &std::process::Child) {
    // lcm-logger flushes and closes its log on SIGINT.
    let _ = Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status();
}

#[test]
fn lcm_logger_records_serocs_and_serocs_reads_the_log() {
    let Some(logger) = serocs_tests::require_peer("lcm-logger") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("serocs.lcmlog");
    let u = url(7685);
    let mut child = Reaper(
        Command::new(logger)
            .arg(format!("--lcm-url={u}"))
            .arg("-f")
            .arg(&log)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    wait_for_file(&log);
    std::thread::sleep(Duration::from_millis(300));
    let lcm_url = LcmUrl::parse(&u).unwrap();
    let publisher = TelemetryPublisher::spawn_telemetry(&lcm_url, 16, &joint_names()).unwrap();
    let mut sender = LcmSender::new(&lcm_url).unwrap();
    let big = plan(BIG).encode().unwrap();
    // UDP on a loaded machine may drop a 216 kB burst when the kernel caps the logger's receive
    // buffer (net.core.rmem_max), so publish until the log (flushed every 100 ms) holds ten of
    // everything, bounded at 400 rounds (20 s).
    let logged_enough = || {
        let Ok(reader) = EventLogReader::open(&log) else {
            return false;
        };
        let events: Vec<_> = reader.filter_map(Result::ok).collect();
        let n = |ch: &str| events.iter().filter(|e| e.channel == ch).count();
        n(BIG_CHANNEL) >= 10 && channel::PUBLISHED.iter().all(|ch| n(ch) >= 10)
    };
    for round in 0..400 {
        publisher.offer(&record());
        sender.publish(BIG_CHANNEL, &big).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        if round >= 20 && round % 10 == 0 && logged_enough() {
            break;
        }
    }
    publisher.shutdown().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    kill_int(&child.0);
    let status = child.0.wait().unwrap();
    let mut err = String::new();
    child
        .0
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let mut reader = EventLogReader::open(&log).unwrap();
    let events: Vec<_> = reader.by_ref().map(Result::unwrap).collect();
    assert_eq!(
        reader.skipped_bytes(),
        0,
        "lcm-logger's log must parse cleanly"
    );
    let count = |ch: &str| events.iter().filter(|e| e.channel == ch).count();
    assert!(
        count(BIG_CHANNEL) >= 10,
        "{} fragmented plans logged ({status}, {err})",
        count(BIG_CHANNEL)
    );
    for ch in channel::PUBLISHED {
        assert!(count(ch) >= 10, "{ch}: {} events", count(ch));
    }
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e.number, i as i64);
    }
    let last_big = events
        .iter()
        .rev()
        .find(|e| e.channel == BIG_CHANNEL)
        .unwrap();
    assert_eq!(Plan::decode(&last_big.data).unwrap(), plan(BIG));
    let p = events.iter().find(|e| e.channel == channel::PLAN).unwrap();
    assert_eq!(Plan::decode(&p.data).unwrap().q[63][2], 1.25);
}

#[test]
fn lcm_logplayer_replays_a_log_serocs_wrote() {
    let Some(player) = serocs_tests::require_peer("lcm-logplayer") else {
        return;
    };
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("written.lcmlog");
    let msgs = samples();
    let big = plan(BIG).encode().unwrap();
    let mut w = EventLogWriter::create(&log).unwrap();
    let t0 = 1_765_000_000_000_000i64;
    for (i, (name, bytes)) in msgs.iter().enumerate() {
        w.write_event(
            t0 + i as i64 * 10_000,
            &format!("SEROCS_TEST_{name}"),
            bytes,
        )
        .unwrap();
    }
    w.write_event(t0 + 200_000, BIG_CHANNEL, &big).unwrap();
    w.flush().unwrap();
    drop(w);

    // An independent reader first: PyPI lcm's EventLog.
    let script = "import sys, lcm\nfor e in lcm.EventLog(sys.argv[1], 'r'):\n    print(e.eventnum, e.timestamp, e.channel, len(e.data))";
    let out = run(Command::new(&python).arg("-c").arg(script).arg(&log));
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), msgs.len() + 1, "{text}");
    assert_eq!(
        text.lines().last().unwrap(),
        format!(
            "{} {} {BIG_CHANNEL} {}",
            msgs.len(),
            t0 + 200_000,
            big.len()
        )
    );

    let u = url(7686);
    let mut rx = LcmReceiver::new(&LcmUrl::parse(&u).unwrap()).unwrap();
    let _child = Reaper(
        Command::new(player)
            .arg(format!("--lcm-url={u}"))
            .arg(&log)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut got = std::collections::BTreeMap::new();
    let end = Instant::now() + Duration::from_secs(15);
    while got.len() < msgs.len() + 1 && Instant::now() < end {
        if let Some(m) = rx.recv_timeout(Duration::from_millis(200)).unwrap() {
            got.insert(m.channel, m.payload);
        }
    }
    for (name, bytes) in &msgs {
        assert_eq!(
            got.get(&format!("SEROCS_TEST_{name}")),
            Some(bytes),
            "{name} not replayed intact"
        );
    }
    assert_eq!(got.get(BIG_CHANNEL), Some(&big));
}

#[test]
fn telemetry_publisher_logs_lcm_directly() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.lcmlog");
    let config = PublisherConfig {
        url: None,
        capacity: 4,
        log_path: Some(log.clone()),
    };
    let publisher = TelemetryPublisher::spawn_telemetry_with(config, &joint_names()).unwrap();
    publisher.offer(&record());
    let stats = publisher.shutdown().unwrap();
    assert_eq!(stats.messages, channel::PUBLISHED.len() as u64);
    let chans: Vec<String> = EventLogReader::open(&log)
        .unwrap()
        .map(|e| e.unwrap().channel)
        .collect();
    assert_eq!(chans, channel::PUBLISHED);
}
