//! Crash and signal safety of recordings, with a real child process.
//!
//! The child is this test binary re-run on one `#[ignore]`d test (`child_*`) with the output
//! path in an environment variable, so no extra binary is needed.
//!
//! * SIGKILL mid-recording: the file must be readable, by the Python reader and by the crate's
//!   recovery path (`record::replay`), exactly up to the last complete chunk.
//! * SIGTERM: the child's [`Shutdown`] flag stops its loop, the recorder drains its queue and
//!   finishes the file, which must then be a complete MCAP (summary, footer, CRCs).

mod record_support;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use record_support::*;
use serocs_bridge::record::{
    McapRecorder, Recorder, RecorderOptions, ReplayOptions, SimClock, replay,
};
use serocs_bridge::shutdown::Shutdown;

const CHILD_PATH: &str = "SEROCS_RECORD_CHILD_PATH";
/// Messages per chunk in the SIGKILL child (it flushes after every this many).
const PER_CHUNK: u64 = 40;
/// Payload size, of random letters so lz4 cannot shrink it much: 30 × 8 KiB of a chunk is
/// far more than the 64 KiB file buffer even compressed, so a partial chunk does reach the
/// file when the kill lands mid-chunk (the test checks it).
const PAYLOAD: usize = 8192;
/// After this many messages of the chunk that follows KILL_CHUNKS complete ones, the child
/// prints `midchunk <flushed so far>` and pauses, so the kill lands there.
const MID_CHUNK: u64 = 30;
/// Complete chunks before the kill.
const KILL_CHUNKS: u64 = 5;
/// The child stops by itself after this many messages (bounded loop).
const CHILD_MAX: u64 = 200_000;

/// Message `i`: its number, then letters from a xorshift generator seeded by `i`.
fn payload(i: u64) -> String {
    let mut s = format!("message {i} ");
    let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    while s.len() < PAYLOAD {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        s.push(char::from(
            b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_"[(x % 64) as usize],
        ));
    }
    s
}

fn spawn_child(test: &str, path: &Path) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args([
            test,
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_PATH, path)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// Reads the child's stdout up to the first line containing `marker`; returns the words after
/// `flushed` / `midchunk` of every line read (libtest prints `test <name> ... ` without a
/// newline before the child's first line, so lines are searched, not prefix-matched).
fn read_until(child: &mut Child, marker: &str) -> Vec<Vec<String>> {
    let stdout = child.stdout.take().unwrap();
    let mut out = Vec::new();
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        for key in ["flushed ", "midchunk "] {
            if let Some((_, rest)) = line.split_once(key) {
                let mut words = vec![key.trim().to_string()];
                words.extend(rest.split_whitespace().map(str::to_string));
                out.push(words);
            }
        }
        if line.contains(marker) {
            return out;
        }
    }
    panic!("child ended before `{marker}`: {out:?}");
}

fn child_path() -> PathBuf {
    PathBuf::from(
        std::env::var_os(CHILD_PATH).expect("run only as the child of the record_crash tests"),
    )
}

/// Child of `sigkill_leaves_file_readable_up_to_last_complete_chunk`: writes synchronously
/// (lz4, as recorded for real), closing a chunk every PER_CHUNK messages and then printing
/// `flushed <count> size <file bytes>`; after MID_CHUNK messages of chunk KILL_CHUNKS + 1 it
/// prints `midchunk <count flushed>` and pauses there.
#[test]
#[ignore = "child process of the SIGKILL test"]
fn child_sigkill_writer() {
    let path = child_path();
    let topic = string_topic("/serocs/status");
    let options = RecorderOptions {
        // Only the explicit flushes close chunks.
        chunk_size: 64 * 1024 * 1024,
        ..RecorderOptions::default()
    };
    let mut w = McapRecorder::create(&path, &options).unwrap();
    for i in 0..CHILD_MAX {
        w.write(&item(&topic, 1_000_000 * (i + 1), ser_string(&payload(i))))
            .unwrap();
        if (i + 1) % PER_CHUNK == 0 {
            w.flush().unwrap();
            let size = std::fs::metadata(&path).unwrap().len();
            println!("flushed {} size {size}", i + 1);
        } else if i + 1 == KILL_CHUNKS * PER_CHUNK + MID_CHUNK {
            println!("midchunk {}", i + 1 - MID_CHUNK);
            // Long enough for the parent to kill us here even on a loaded machine.
            std::thread::sleep(Duration::from_secs(10));
        }
    }
    w.finish().unwrap();
}

#[test]
fn sigkill_leaves_file_readable_up_to_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let mut child = spawn_child("child_sigkill_writer", &path);
    // KILL_CHUNKS chunks complete, the next one partly in the file.
    let lines = read_until(&mut child, "midchunk");
    child.kill().unwrap(); // SIGKILL on Unix: no cleanup runs in the child.
    child.wait().unwrap();
    let last = lines.last().unwrap();
    let flushed: u64 = last[1].parse().unwrap();
    assert_eq!(
        (last[0].as_str(), flushed),
        ("midchunk", KILL_CHUNKS * PER_CHUNK)
    );
    let flushed_size: u64 = lines[lines.len() - 2][3].parse().unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(
        size > flushed_size + 16 * 1024,
        "partial chunk not in the file ({size} bytes, {flushed_size} at the last flush)"
    );

    // The crate's recovery path: a linear read that tolerates a missing end.
    let mut got = Vec::new();
    let report = replay(
        &path,
        &ReplayOptions {
            speed: f64::INFINITY,
            ..ReplayOptions::default()
        },
        &mut SimClock::default(),
        |m| {
            got.push((m.log_time_ns, m.data.to_vec()));
            Ok::<(), std::io::Error>(())
        },
    )
    .unwrap();
    let n = got.len() as u64;
    assert!(report.truncated.is_some(), "a killed file has no footer");
    // The child was paused mid-chunk when killed: exactly the complete chunks are readable.
    assert_eq!(
        n, flushed,
        "readable prefix must end at the last complete chunk"
    );
    for (i, (t, data)) in got.iter().enumerate() {
        let i = i as u64;
        assert_eq!(*t, 1_000_000 * (i + 1));
        assert_eq!(*data, ser_string(&payload(i)));
    }

    // The independent reader agrees message for message.
    let Some(python) = validator_python() else {
        return;
    };
    let r = python_read(&python, &path, true);
    assert_eq!(r["profile"], "ros1");
    let msgs = r["messages"].as_array().unwrap();
    assert_eq!(
        msgs.len() as u64,
        n,
        "python reader stopped at: {}",
        r["error"]
    );
    for (i, m) in msgs.iter().enumerate() {
        assert_eq!(m["decoded"]["data"], payload(i as u64).as_str());
    }
}

/// Child of `sigterm_finishes_the_file`: records through the queue and thread until the
/// shutdown flag is raised by SIGTERM, then finishes.
#[test]
#[ignore = "child process of the SIGTERM test"]
fn child_sigterm_recorder() {
    let path = child_path();
    let shutdown = Shutdown::new();
    let _signals = shutdown.install_signal_handlers().unwrap();
    let topic = point_stamped_topic("/human/wrist");
    let recorder = Recorder::start(&path, &RecorderOptions::default()).unwrap();
    let mut i = 0u64;
    while !shutdown.is_requested() && i < CHILD_MAX {
        recorder.push(item(
            &topic,
            1_000 * (i + 1),
            ser_point_stamped(i as u32, 1_000 * (i + 1), "base_link", point(i)),
        ));
        i += 1;
        if i == 100 {
            println!("recording");
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    let report = recorder.finish().unwrap();
    println!("pushed {i}");
    println!("written {}", report.writer.messages);
    assert_eq!(report.queue.dropped, 0);
    assert_eq!(report.writer.messages, i);
}

#[test]
fn sigterm_finishes_the_file() {
    let Some(python) = validator_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("terminated.mcap");
    let mut child = spawn_child("child_sigterm_recorder", &path);
    let stdout = child.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines().map(|l| l.unwrap());
    assert!(
        lines.any(|l| l.ends_with("recording")),
        "child did not start recording"
    );
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let written: u64 = lines
        .find_map(|l| {
            l.split_once("written ")
                .map(|(_, n)| n.trim().parse().unwrap())
        })
        .expect("child reports what it wrote");
    assert!(
        child.wait().unwrap().success(),
        "child failed after SIGTERM"
    );
    assert!(written >= 100);

    // A complete file: summary, footer and CRCs, every message decodes.
    let r = python_read(&python, &path, false);
    assert_eq!(r["statistics"]["message_count"], serde_json::json!(written));
    let msgs = r["messages"].as_array().unwrap();
    assert_eq!(msgs.len() as u64, written);
    for (i, m) in msgs.iter().enumerate() {
        assert_eq!(m["decoded"]["header"]["seq"], serde_json::json!(i));
        assert_eq!(
            m["decoded"]["point"]["z"].as_f64(),
            Some(point(i as u64)[2])
        );
    }
}
