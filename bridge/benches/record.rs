//! Cost of recording one 125 Hz control tick (a JointState, a PointStamped and a 5 KiB
//! telemetry-sized message), on both sides of the queue:
//!
//! * `push_tick` — what the control loop pays: three `DropOldest` pushes of `RecordItem`s
//!   (Arc clone + payload copy); baseline `push_u64_x3`, three pushes of a `u64`.
//! * `mcap_write_tick` — what the recording thread pays per tick in `McapRecorder::write`
//!   (into a writer that discards bytes, so the disk is not measured); baseline
//!   `memcpy_tick`, copying the same payload bytes once.
//!
//! Run: `cargo bench -p serocs-bridge --bench record -- --warm-up-time 1 --measurement-time 3`

// criterion_group! expands to an undocumented pub fn.
#![allow(missing_docs)]

use std::hint::black_box;
use std::io::{Seek, SeekFrom, Write};
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use serocs_bridge::queue::DropOldest;
use serocs_bridge::record::{McapRecorder, RecordItem, RecorderOptions, TopicInfo};

/// A `Write + Seek` that keeps only the position: measures the MCAP writer's CPU alone.
struct Discard {
    pos: u64,
    len: u64,
}

impl Write for Discard {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.pos += buf.len() as u64;
        self.len = self.len.max(self.pos);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Discard {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.pos = match to {
            SeekFrom::Start(p) => p,
            SeekFrom::End(d) => (self.len as i64 + d) as u64,
            SeekFrom::Current(d) => (self.pos as i64 + d) as u64,
        };
        Ok(self.pos)
    }
}

fn topic(name: &str, ty: &str, md5: &str) -> Arc<TopicInfo> {
    Arc::new(TopicInfo::new(
        name,
        ty,
        md5,
        format!("# {ty}\nuint8[] data\n"),
    ))
}

fn tick_items() -> Vec<RecordItem> {
    let js = topic(
        "/joint_states",
        "sensor_msgs/JointState",
        "3066dcd76a6cfaef579bd0f34173e9fd",
    );
    let wrist = topic(
        "/human/wrist",
        "geometry_msgs/PointStamped",
        "c63aecb41bfdfd6b7e1fac37c7cbe7bf",
    );
    let tel = topic(
        "/serocs/telemetry",
        "serocs_msgs/Telemetry",
        "0123456789abcdef0123456789abcdef",
    );
    let item = |t: &Arc<TopicInfo>, n: usize| RecordItem {
        topic: Arc::clone(t),
        log_time_ns: 1,
        publish_time_ns: 1,
        data: (0..n).map(|i| (i * 31 % 251) as u8).collect(),
    };
    vec![item(&js, 330), item(&wrist, 61), item(&tel, 5 * 1024)]
}

fn bench(c: &mut Criterion) {
    let items = tick_items();
    let mut g = c.benchmark_group("record");

    let q_items: DropOldest<RecordItem> = DropOldest::new(1024);
    g.bench_function("push_tick", |b| {
        b.iter(|| {
            for it in &items {
                q_items.push(black_box(it.clone()));
            }
            // Keep the queue from saturating so push takes its usual path.
            while q_items.try_pop().is_some() {}
        })
    });
    let q_u64: DropOldest<u64> = DropOldest::new(1024);
    g.bench_function("push_u64_x3", |b| {
        b.iter(|| {
            for i in 0..3u64 {
                q_u64.push(black_box(i));
            }
            while q_u64.try_pop().is_some() {}
        })
    });

    let mut w = McapRecorder::new(Discard { pos: 0, len: 0 }, &RecorderOptions::default()).unwrap();
    g.bench_function("mcap_write_tick", |b| {
        b.iter(|| {
            for it in &items {
                w.write(black_box(it)).unwrap();
            }
        })
    });
    let mut sink = Vec::with_capacity(8 * 1024);
    g.bench_function("memcpy_tick", |b| {
        b.iter(|| {
            sink.clear();
            for it in &items {
                sink.extend_from_slice(black_box(&it.data));
            }
            black_box(&sink);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
