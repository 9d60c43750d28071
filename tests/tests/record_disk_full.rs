//! A full disk under `serocs run --record` (issue #17 item 3): the recording sits on a real
//! 512 KiB tmpfs, mounted in a private mount namespace of the child (`unshare -m`, root only),
//! so the disk fills a few seconds into an eight-second run (the full stream is ~185 kB/s with
//! lz4; a smaller disk would fail on the very first chunk). Checked against the LCM
//! telemetry the same run logs to an ordinary disk (`lcm.log_path`): the `record_failed` bit
//! rises within two ticks of the failed write and stays up; `serocs run` exits 0 with the fault
//! and the error in its summary; and the recording, copied off the tmpfs before the namespace
//! goes, is readable by `serocs replay --check` up to where it stopped, ending exactly after a
//! complete chunk, nothing skipped.

mod lcm_support;

use std::path::Path;
use std::process::{Command, Output, Stdio};

use serocs_bridge::lcm::EventLogReader;
use serocs_bridge::lcm::types::LcmType as _;
use serocs_bridge::lcm::types::serocs::Faults;
use serocs_control::telemetry::fault::RECORD_FAILED;
use serocs_tests::serocs_binary;

/// The child's script: mount the tmpfs, run, copy the recording out, keep the run's status.
const SCRIPT: &str = r#"
mount -t tmpfs -o size=512k serocs-disk-full "$1" || exit 97
"$2" run --duration 8 --quiet --record "$1/run.mcap" --set ros.enabled=false \
    --set "lcm.url=$4" --set "lcm.log_path=$3/run.lcmlog"
rc=$?
cp "$1/run.mcap" "$3/run.mcap"
exit $rc
"#;

fn run_on_small_disk(dir: &Path, url: &str) -> Option<Output> {
    let mnt = dir.join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    let out = Command::new("unshare")
        .args(["-m", "sh", "-c", SCRIPT, "sh"])
        .arg(&mnt)
        .arg(serocs_binary())
        .arg(dir)
        .arg(url)
        .env("RUST_LOG", "warn")
        .env_remove("LCM_DEFAULT_URL")
        .stdin(Stdio::null())
        .output()
        .expect("unshare runs");
    // 97: the script's mount failed; `unshare:` on stderr: no private mount namespace.
    let why = String::from_utf8_lossy(&out.stderr).into_owned();
    if out.status.code() == Some(97) || why.starts_with("unshare:") {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: cannot mount a tmpfs in a private mount namespace (needs root): {why}"
        );
        eprintln!("SKIPPED: cannot mount a tmpfs (needs root): {why}");
        return None;
    }
    Some(out)
}

/// The Unix time the recorder reports for its failed write, seconds.
fn failed_at(stderr: &str) -> f64 {
    let line = stderr
        .lines()
        .find(|l| l.contains("ERROR") && l.contains("record_failed"))
        .unwrap_or_else(|| panic!("no record_failed ERROR line in:\n{stderr}"));
    let after = line.split(" stopped at ").nth(1).expect("stopped at");
    after.split(' ').next().unwrap().parse().expect("a time")
}

#[test]
fn a_full_disk_raises_record_failed_and_leaves_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let url = lcm_support::url(20_000 + (std::process::id() % 20_000) as u16);
    let Some(out) = run_on_small_disk(dir.path(), &url) else {
        return;
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "serocs run exits 0 on a full disk: {:?}\n{stdout}\n{stderr}",
        out.status
    );
    assert!(stdout.contains("record_failed×1"), "summary: {stdout}");
    assert!(
        stdout.contains("recording FAILED") && stdout.contains("No space left on device"),
        "summary: {stdout}"
    );
    // Exactly one line for the failure, whatever was pushed afterwards.
    assert_eq!(stderr.matches("record_failed").count(), 1, "{stderr}");
    let at_us = (failed_at(&stderr) * 1e6) as i64;

    // The telemetry of every tick, as the run logged it on LCM.
    let mut ticks: Vec<(i64, i64, bool)> = Vec::new();
    for e in EventLogReader::open(dir.path().join("run.lcmlog")).unwrap() {
        let e = e.unwrap();
        if e.channel == "SEROCS_FAULTS" {
            let f = Faults::decode(&e.data).unwrap();
            ticks.push((f.tick, f.utime, f.active as u32 & RECORD_FAILED != 0));
            assert_eq!(f.names.last().map(String::as_str), Some("record_failed"));
        }
    }
    ticks.sort();
    let first = ticks
        .iter()
        .position(|t| t.2)
        .expect("record_failed raised in the telemetry");
    assert!(
        first > 0,
        "raised on the very first tick: the disk filled too early"
    );
    assert!(
        ticks[first..].iter().all(|t| t.2),
        "record_failed stays up once raised"
    );
    let late: Vec<_> = ticks[..first].iter().filter(|t| t.1 >= at_us).collect();
    assert!(
        late.len() <= 2,
        "{} ticks after the failed write (at {at_us} µs) without the fault: {late:?}",
        late.len()
    );
    assert!(
        ticks.len() - first > 125,
        "control carried on after the failure: {} ticks after it",
        ticks.len() - first
    );

    // The file: cut back to its last complete chunk, readable to there.
    let copy = dir.path().join("run.mcap");
    let len = std::fs::metadata(&copy).unwrap().len();
    let check = Command::new(serocs_binary())
        .args(["replay", "--check"])
        .arg(&copy)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "replay --check: {report}");
    assert!(report.contains("truncated at t = "), "{report}");
    assert!(
        report.contains(&format!("(byte {len}): the file ends without a footer")),
        "the file ends after a complete record ({len} bytes): {report}"
    );
    assert!(report.contains("records skipped: none"), "{report}");
    let messages: u64 = report
        .split(" messages on ")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("message count in {report}"));
    assert!(messages > 100, "{report}");
}
