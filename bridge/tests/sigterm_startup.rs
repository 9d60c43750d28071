//! Issue #17, defect 5: SIGTERM during start-up. `serocs run` must end promptly, with a plain
//! message, whether the signal comes while start-up blocks on an input (a CSV that never
//! arrives: a named pipe nobody writes) or while the predictor trains in the background
//! (`predictor.train_at_start`). Every wait here is bounded; a run that does not end within
//! its bound fails the test (it is killed, not waited for).

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Far beyond an orderly stop (which takes a few seconds at most), far below a training.
const EXIT_BOUND: Duration = Duration::from_secs(30);

/// Starts `serocs run args…` quietly with LCM and ROS off; stderr lines come on the channel.
fn start(args: &[&str], dir: &std::path::Path) -> (Child, mpsc::Receiver<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_serocs"))
        .arg("run")
        .args([
            "--quiet",
            "--set",
            "ros.enabled=false",
            "--set",
            "lcm.enabled=false",
        ])
        .args(["--set", "run.realtime_priority=0"])
        .args(args)
        .current_dir(dir)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx)
}

/// Lines until one contains `what`, within `bound`.
fn wait_for(rx: &mpsc::Receiver<String>, what: &str, bound: Duration) -> Vec<String> {
    let deadline = Instant::now() + bound;
    let mut seen = Vec::new();
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(l) => {
                let done = l.contains(what);
                seen.push(l);
                if done {
                    return seen;
                }
            }
            Err(_) => break,
        }
    }
    panic!(
        "`{what}` not seen within {bound:?}; stderr so far:\n{}",
        seen.join("\n")
    );
}

/// Sends SIGTERM and waits (bounded) for the exit; returns the exit code and the rest of
/// stderr.
fn terminate(mut child: Child, rx: &mpsc::Receiver<String>) -> (Option<i32>, String) {
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let deadline = Instant::now() + EXIT_BOUND;
    let code = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s.code();
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("serocs run did not end within {EXIT_BOUND:?} of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    // The reader thread ends with the pipe.
    let mut rest = Vec::new();
    while let Ok(l) = rx.recv_timeout(Duration::from_secs(5)) {
        rest.push(l);
    }
    (code, rest.join("\n"))
}

#[test]
fn sigterm_while_start_up_blocks_on_an_input_ends_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("never.csv");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success(), "mkfifo");
    let csv = format!("human.csv={}", fifo.display());
    let (child, rx) = start(&["--set", "human.source=csv", "--set", &csv], dir.path());
    // Start-up blocks opening the pipe; give it time to get there (nothing else to wait on:
    // no line is printed before the loop).
    std::thread::sleep(Duration::from_secs(2));
    let (code, stderr) = terminate(child, &rx);
    assert!(
        stderr.contains("serocs run: stopped by signal 15 during start-up"),
        "{stderr}"
    );
    assert_eq!(code, Some(128 + 15), "{stderr}");
}

#[test]
fn sigterm_while_the_models_train_ends_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (child, rx) = start(&["--set", "predictor.train_at_start=true"], dir.path());
    // The banner comes when the loop starts; the training then runs for many seconds.
    wait_for(&rx, "serocs run: predictor", Duration::from_secs(60));
    let (code, stderr) = terminate(child, &rx);
    assert!(
        stderr.contains(
            "serocs run: stopped by signal 15 during start-up (the predictor models were not ready)"
        ),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(code, Some(0), "an orderly stop: {stderr}");
}
