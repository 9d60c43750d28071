//! `record::replay` against recordings made by `record::Recorder`: every message comes back
//! with its bytes, topic, schema and md5, paced at the speed factor on a simulated clock; a
//! file cut anywhere replays exactly the chunks that are complete before the cut.

mod record_support;

use std::cell::Cell;
use std::path::Path;
use std::rc::Rc;
use std::time::Duration;

use record_support::*;
use serocs_bridge::record::{
    RecordItem, Recorder, RecorderOptions, ReplayClock, ReplayError, ReplayOptions, SimClock, Wake,
    replay,
};

const T0: u64 = 1_765_000_000_000_000_000;
const STEP: u64 = 8_000_000; // 125 Hz

fn items() -> Vec<RecordItem> {
    let wrist = point_stamped_topic("/human/wrist");
    let joint_states = joint_state_topic("/joint_states");
    let status = string_topic("/serocs/status");
    let mut v = Vec::new();
    for i in 0..200u64 {
        let t = T0 + i * STEP;
        v.push(item(
            &joint_states,
            t,
            ser_joint_state(i as u32, t, &JOINTS, &joints(i), &joints(i)),
        ));
        if i % 6 == 0 {
            v.push(item(
                &wrist,
                t + 1,
                ser_point_stamped(i as u32, t, "base_link", point(i)),
            ));
        }
        if i % 50 == 0 {
            v.push(item(&status, t + 2, ser_string(&format!("at {i}"))));
        }
    }
    v
}

fn record(path: &Path, items: &[RecordItem]) {
    let options = RecorderOptions {
        chunk_size: 4 * 1024,
        ..RecorderOptions::default()
    };
    let r = Recorder::start(path, &options).unwrap();
    for it in items {
        r.push(it.clone());
    }
    let report = r.finish().unwrap();
    assert_eq!(report.writer.messages, items.len() as u64);
}

struct Got {
    topic: String,
    schema: String,
    md5: Option<String>,
    latching: bool,
    data: Vec<u8>,
    log_time: u64,
}

fn replay_all(
    path: &Path,
    speed: f64,
    clock: &mut SimClock,
) -> (Vec<Got>, serocs_bridge::record::ReplayReport) {
    let mut got = Vec::new();
    let options = ReplayOptions {
        speed,
        ..ReplayOptions::default()
    };
    let report = replay(path, &options, clock, |m| {
        got.push(Got {
            topic: m.topic.to_string(),
            schema: m.schema_name.to_string(),
            md5: m.md5sum.map(str::to_string),
            latching: m.latching,
            data: m.data.to_vec(),
            log_time: m.log_time_ns,
        });
        Ok::<(), std::io::Error>(())
    })
    .unwrap();
    (got, report)
}

#[test]
fn replay_returns_every_message_with_its_type() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let items = items();
    record(&path, &items);
    let (got, report) = replay_all(&path, f64::INFINITY, &mut SimClock::default());
    assert_eq!(report.messages, items.len() as u64);
    assert_eq!(report.truncated, None);
    assert_eq!(report.log_time_range, Some((T0, T0 + 199 * STEP)));
    assert_eq!(got.len(), items.len());
    for (g, it) in got.iter().zip(&items) {
        assert_eq!(g.topic, it.topic.topic);
        assert_eq!(g.schema, it.topic.type_name);
        assert_eq!(g.md5.as_deref(), Some(it.topic.md5sum.as_str()));
        assert_eq!(g.latching, it.topic.latching);
        assert_eq!(g.data, it.data);
        assert_eq!(g.log_time, it.log_time_ns);
    }
}

/// A simulated clock the sink can read too: `sleep_until` jumps to the deadline.
#[derive(Clone)]
struct SharedClock(Rc<Cell<Duration>>);

impl ReplayClock for SharedClock {
    fn now(&mut self) -> Duration {
        self.0.get()
    }
    fn sleep_until(&mut self, deadline: Duration) -> Wake {
        self.0.set(self.0.get().max(deadline));
        Wake::Deadline
    }
}

#[test]
fn replay_paces_by_log_time_at_the_speed_factor() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let items = items();
    record(&path, &items);
    for speed in [1.0, 4.0, 0.5] {
        let start = Duration::from_secs(7);
        let mut clock = SharedClock(Rc::new(Cell::new(start)));
        let seen = clock.clone();
        let mut delivered = Vec::new();
        let options = ReplayOptions {
            speed,
            ..ReplayOptions::default()
        };
        replay(&path, &options, &mut clock, |m| {
            delivered.push((m.log_time_ns, seen.0.get()));
            Ok::<(), std::io::Error>(())
        })
        .unwrap();
        assert_eq!(delivered.len(), items.len());
        // Each message is handed over exactly when it is due: start + (log_time − T0) / speed.
        for (log_time, at) in delivered {
            let due = start + Duration::from_nanos(((log_time - T0) as f64 / speed) as u64);
            assert_eq!(at, due, "speed {speed}, log time {log_time}");
        }
    }
}

#[test]
fn topic_filter_and_sink_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let items = items();
    record(&path, &items);
    let options = ReplayOptions {
        speed: f64::INFINITY,
        topics: vec!["/human/wrist".into()],
        ..ReplayOptions::default()
    };
    let mut n = 0;
    let report = replay(&path, &options, &mut SimClock::default(), |m| {
        assert_eq!(m.topic, "/human/wrist");
        n += 1;
        Ok::<(), std::io::Error>(())
    })
    .unwrap();
    let wrist = items
        .iter()
        .filter(|i| i.topic.topic == "/human/wrist")
        .count();
    assert_eq!((n, report.messages as usize), (wrist, wrist));
    assert_eq!(report.skipped as usize, items.len() - wrist);

    let err = replay(
        &path,
        &ReplayOptions::default(),
        &mut SimClock::default(),
        |_| Err(std::io::Error::other("socket gone")),
    )
    .unwrap_err();
    assert!(
        matches!(err, ReplayError::Sink { ref topic, .. } if topic == "/joint_states"),
        "{err}"
    );
    let bad = ReplayOptions {
        speed: 0.0,
        ..ReplayOptions::default()
    };
    let err = replay(&path, &bad, &mut SimClock::default(), |_| {
        Ok::<(), std::io::Error>(())
    });
    assert!(matches!(err, Err(ReplayError::BadSpeed(_))));
    let not_mcap = dir.path().join("not.mcap");
    std::fs::write(&not_mcap, b"this is not an mcap file at all").unwrap();
    let err = replay(
        &not_mcap,
        &ReplayOptions::default(),
        &mut SimClock::default(),
        |_| Ok::<(), std::io::Error>(()),
    );
    assert!(matches!(err, Err(ReplayError::NotMcap { .. })));
}

/// Cuts a finished recording at the end of every chunk and in the middle of every chunk: the
/// replay must return exactly the messages of the chunks complete before the cut.
#[test]
fn a_cut_file_replays_its_complete_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let items = items();
    record(&path, &items);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks = &summary.chunk_indexes;
    assert!(chunks.len() > 5);
    let cut_path = dir.path().join("cut.mcap");
    for (k, c) in chunks.iter().enumerate() {
        let end = (c.chunk_start_offset + c.chunk_length) as usize;
        let mid = (c.chunk_start_offset + c.chunk_length / 2) as usize;
        // Messages are written in log-time order, so the complete chunks hold exactly the
        // messages logged up to the last complete chunk's end time.
        let upto = |last: Option<usize>| {
            last.map_or(0, |j| {
                items
                    .iter()
                    .filter(|i| i.log_time_ns <= chunks[j].message_end_time)
                    .count()
            })
        };
        for (cut, complete) in [(end, Some(k)), (mid, k.checked_sub(1))] {
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let (got, report) = replay_all(&cut_path, f64::INFINITY, &mut SimClock::default());
            assert!(report.truncated.is_some(), "cut at {cut}");
            assert_eq!(got.len(), upto(complete), "cut at {cut} (chunk {k})");
            for (g, it) in got.iter().zip(&items) {
                assert_eq!(g.data, it.data);
            }
        }
    }
}
