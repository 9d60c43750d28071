//! `serocs run`'s LCM output as a lab's LCM code sees it (issue #13), on loopback multicast
//! with TTL 0: a python lcm subscriber (lcm-gen's Python types) over a live run finds no NaN or
//! infinity in any field, `utime` within 1 s of its own Unix clock and `tick` stepping by
//! exactly one per message on every channel; and the `.lcmlog` that `lcm.log_path` writes is
//! replayed by Debian's `lcm-logplayer` to the same subscriber, every published channel
//! present with every logged message, `utime` increasing and `tick` stepping by one.

mod lcm_support;

use std::io::{BufRead as _, BufReader, Read as _};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serocs_bridge::lcm::EventLogReader;
use serocs_bridge::lcm::telemetry::channel;
use serocs_tests::{serocs_binary, workspace_root};

/// A port of this test's own (TTL 0 multicast is shared by every process on the host, and
/// copies of this test in other checkouts must not be heard).
fn own_url(salt: u32) -> String {
    lcm_support::url(20_000 + ((std::process::id() + salt) % 20_000) as u16)
}

/// `serocs run` for `seconds`, ROS off, publishing on `url`, with extra `--set`s.
fn serocs_run(seconds: u32, url: &str, sets: &[String]) -> lcm_support::Reaper {
    let mut cmd = Command::new(serocs_binary());
    cmd.current_dir(workspace_root())
        .args(["run", "--duration", &seconds.to_string(), "--quiet"])
        .args(["--set", &format!("lcm.url={url}")])
        .args(["--set", "ros.enabled=false"]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    lcm_support::Reaper(
        cmd.env("RUST_LOG", "warn")
            .env_remove("LCM_DEFAULT_URL")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serocs starts"),
    )
}

/// A running `tests/scripts/lcm_check.py`: its process and its stdout (read on a thread, the
/// report arrives at the end).
struct Check {
    child: lcm_support::Reaper,
    stdout: std::sync::mpsc::Receiver<String>,
}

/// Starts `tests/scripts/lcm_check.py` on `url` and waits until it has subscribed.
fn start_check(python: &Path, pydir: &Path, url: &str, seconds: f64, idle: f64) -> Check {
    let mut child = lcm_support::Reaper(
        Command::new(python)
            .arg("-u")
            .arg(workspace_root().join("tests/scripts/lcm_check.py"))
            .args([url, &seconds.to_string(), &idle.to_string()])
            .env("PYTHONPATH", pydir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python lcm starts"),
    );
    let mut out = BufReader::new(child.0.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    assert_eq!(first.trim(), "ready", "the LCM check did not start");
    let (tx, stdout) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut rest = String::new();
        let _ = out.read_to_string(&mut rest);
        let _ = tx.send(rest);
    });
    Check { child, stdout }
}

/// Waits (bounded) for the check's JSON report.
fn report(mut check: Check) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(60);
    while check.child.0.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = check.child.0.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut err = String::new();
    if let Some(mut e) = check.child.0.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    let out = check
        .stdout
        .recv_timeout(Duration::from_secs(10))
        .unwrap_or_default();
    out.lines()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no report from the LCM check:\n{out}\n{err}"))
}

/// Waits (bounded) for serocs to end by itself; returns its stdout and stderr.
fn wait_serocs(mut child: lcm_support::Reaper, within: Duration) -> (String, String) {
    let deadline = Instant::now() + within;
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "serocs run did not end in {within:?}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut out = String::new();
    let mut err = String::new();
    if let Some(mut o) = child.0.stdout.take() {
        let _ = o.read_to_string(&mut out);
    }
    if let Some(mut e) = child.0.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    assert!(status.success(), "serocs run failed: {out}\n{err}");
    (out, err)
}

/// The assertions both tests share: every published channel heard, decoded, with no
/// non-finite field and `tick` stepping by exactly one.
fn assert_channels(json: &serde_json::Value, what: &str) {
    assert_eq!(
        json["nonfinite"].as_array().map(Vec::len),
        Some(0),
        "{what}: non-finite fields: {}",
        json["nonfinite"]
    );
    assert_eq!(
        json["undecodable"].as_array().map(Vec::len),
        Some(0),
        "{what}: channels no serocs type decodes: {}",
        json["undecodable"]
    );
    for name in channel::PUBLISHED {
        let c = &json["channels"][name];
        assert!(
            c["count"].as_u64().unwrap_or(0) > 10,
            "{what}: {name} missing or nearly silent: {json}"
        );
        assert_eq!(c["has_tick"], true, "{what}: {name} has no tick");
        assert_eq!(c["has_utime"], true, "{what}: {name} has no utime");
        assert_eq!(
            c["tick_steps"].as_array().map(Vec::len),
            Some(0),
            "{what}: {name}: tick steps other than +1: {}",
            c["tick_steps"]
        );
        assert_eq!(
            c["utime_not_increasing"].as_u64(),
            Some(0),
            "{what}: {name}: utime did not increase"
        );
    }
}

#[test]
fn live_lcm_fields_are_finite_unix_timed_and_tick_by_one() {
    let Some(python) = lcm_support::python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let pydir = lcm_support::gen_python(dir.path());
    let url = own_url(131);
    serocs_binary();
    let check = start_check(&python, &pydir, &url, 3.0, 5.0);
    let serocs = serocs_run(30, &url, &[]);
    let json = report(check);
    drop(serocs);
    assert_channels(&json, "live");
    for name in channel::PUBLISHED {
        let offset = json["channels"][name]["max_utime_offset_s"]
            .as_f64()
            .unwrap_or(f64::INFINITY);
        assert!(
            offset < 1.0,
            "{name}: utime {offset:.3} s from the subscriber's Unix clock (not Unix µs?)"
        );
    }
}

#[test]
fn lcm_logplayer_replays_the_lcmlog_of_serocs_run() {
    let Some(player) = serocs_tests::require_peer("/usr/bin/lcm-logplayer") else {
        return;
    };
    let Some(python) = lcm_support::python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let pydir = lcm_support::gen_python(dir.path());
    let log = dir.path().join("run.lcmlog");
    let _ = wait_serocs(
        serocs_run(
            3,
            &own_url(257),
            &[format!("lcm.log_path={}", log.display())],
        ),
        Duration::from_secs(60),
    );

    // What the log holds, per channel, read by serocs' own reader.
    let mut logged = std::collections::BTreeMap::<String, u64>::new();
    for e in EventLogReader::open(&log).unwrap() {
        *logged.entry(e.unwrap().channel).or_default() += 1;
    }
    for name in channel::PUBLISHED {
        assert!(
            logged.get(name).copied().unwrap_or(0) >= 125,
            "{name}: {:?} events in a 3 s log at 125 Hz: {logged:?}",
            logged.get(name)
        );
    }

    // Replayed in real time on a port of its own; the check stops 2 s after the last message.
    let replay_url = own_url(389);
    let check = start_check(&python, &pydir, &replay_url, 30.0, 2.0);
    let _player = lcm_support::Reaper(
        Command::new(player)
            .arg(format!("--lcm-url={replay_url}"))
            .arg(&log)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("lcm-logplayer starts"),
    );
    let json = report(check);
    assert_channels(&json, "replayed");
    for (name, n) in &logged {
        assert_eq!(
            json["channels"][name]["count"].as_u64(),
            Some(*n),
            "{name}: {n} logged, not all replayed"
        );
    }
}
