//! Reading a recording back at recorded speed (or faster).
//!
//! [`replay`] streams the file (memory bounded by its largest chunk), and for each message
//! waits until `start + (log_time − first_log_time) / speed` on a [`ReplayClock`], then hands a
//! [`ReplayMessage`] to the sink. The pacing arithmetic is the pure [`Pacer`]; the clock is a
//! trait so tests run on simulated time and `serocs replay` on [`SystemClock`], which can be
//! interrupted by a [`Shutdown`].
//!
//! A file cut short by a crash replays up to its last complete chunk; the report says where and
//! why it ended ([`ReplayReport::truncated`]). The file is read by [`super::scan`], which checks
//! every length against the file size and [`MAX_RECORD_BYTES`] before it allocates, so a
//! hostile file is refused or skipped, never a crash.

use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::scan::{McapScan, ScanEnd, ScanError, ScanOptions, ScanStats};
use super::writer::MD5SUM_KEY;
use crate::shutdown::Shutdown;

pub use super::scan::MAX_RECORD_BYTES;

/// One message handed to the replay sink. Borrowed: copy what you keep.
#[derive(Debug, Clone, Copy)]
pub struct ReplayMessage<'a> {
    /// The topic (channel) name.
    pub topic: &'a str,
    /// The schema name, e.g. `sensor_msgs/JointState` (empty for a schemaless channel).
    pub schema_name: &'a str,
    /// The schema encoding (`ros1msg` for serocs recordings).
    pub schema_encoding: &'a str,
    /// The schema data: for `ros1msg`, the full message definition.
    pub definition: &'a [u8],
    /// The channel's message encoding (`ros1`).
    pub message_encoding: &'a str,
    /// The ROS md5sum, when the recorder stored it (channel metadata `md5sum`).
    pub md5sum: Option<&'a str>,
    /// The publishing node (`callerid` metadata), if any.
    pub callerid: Option<&'a str>,
    /// Whether the channel was latched (`latching` metadata `"true"`).
    pub latching: bool,
    /// All the channel's metadata (including the keys above).
    pub metadata: &'a std::collections::BTreeMap<String, String>,
    /// The serialised message.
    pub data: &'a [u8],
    /// Recorded log time, ns since the epoch.
    pub log_time_ns: u64,
    /// Recorded publish time, ns.
    pub publish_time_ns: u64,
    /// Per-channel sequence number.
    pub sequence: u32,
}

/// Whether a clock wait ended at its deadline or was interrupted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The deadline was reached.
    Deadline,
    /// Someone asked to stop (e.g. Ctrl-C): the replay ends.
    Stop,
}

/// The time source of a replay. `now` is monotonic from an arbitrary origin.
pub trait ReplayClock {
    /// The current time.
    fn now(&mut self) -> Duration;
    /// Waits until `now() >= deadline` (or returns [`Wake::Stop`] early).
    fn sleep_until(&mut self, deadline: Duration) -> Wake;
}

/// The OS monotonic clock, optionally interrupted by a [`Shutdown`].
#[derive(Debug)]
pub struct SystemClock {
    origin: Instant,
    stop: Option<Shutdown>,
}

impl SystemClock {
    /// A clock whose waits end early once `stop` is requested (if given).
    pub fn new(stop: Option<Shutdown>) -> Self {
        Self {
            origin: Instant::now(),
            stop,
        }
    }
}

impl ReplayClock for SystemClock {
    fn now(&mut self) -> Duration {
        self.origin.elapsed()
    }

    fn sleep_until(&mut self, deadline: Duration) -> Wake {
        loop {
            let now = self.origin.elapsed();
            if now >= deadline {
                return Wake::Deadline;
            }
            match &self.stop {
                Some(s) => {
                    if s.wait_timeout(deadline - now) {
                        return Wake::Stop;
                    }
                }
                None => std::thread::sleep(deadline - now),
            }
        }
    }
}

/// A clock that only moves when waited on: `sleep_until` jumps to the deadline. For tests and
/// for converting recordings as fast as possible with exact pacing arithmetic.
#[derive(Debug, Default, Clone)]
pub struct SimClock {
    /// Current time.
    pub now: Duration,
    /// Every deadline waited for, in order.
    pub sleeps: Vec<Duration>,
}

impl ReplayClock for SimClock {
    fn now(&mut self) -> Duration {
        self.now
    }

    fn sleep_until(&mut self, deadline: Duration) -> Wake {
        self.sleeps.push(deadline);
        self.now = self.now.max(deadline);
        Wake::Deadline
    }
}

/// Pure pacing arithmetic: maps log times to clock deadlines at a speed factor.
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    speed: f64,
    origin: Option<(u64, Duration)>,
}

impl Pacer {
    /// `speed` > 0: 1 = recorded speed, 2 = twice as fast; `f64::INFINITY` = no waiting.
    pub fn new(speed: f64) -> Self {
        Self {
            speed,
            origin: None,
        }
    }

    /// The deadline for a message logged at `log_time_ns`, given the clock reads `now`. The
    /// first message anchors the timeline (deadline = `now`). A log time earlier than the first
    /// one (files are in arrival order, not strictly sorted) is due at once.
    pub fn deadline(&mut self, log_time_ns: u64, now: Duration) -> Duration {
        let (t0, w0) = *self.origin.get_or_insert((log_time_ns, now));
        if !self.speed.is_finite() {
            return now;
        }
        let dt_ns = log_time_ns.saturating_sub(t0) as f64 / self.speed;
        w0 + Duration::from_nanos(dt_ns.min(u64::MAX as f64) as u64)
    }
}

/// How to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Speed factor, > 0 (1 = recorded speed). `f64::INFINITY` replays as fast as the sink
    /// takes it.
    pub speed: f64,
    /// Only these topics (all when empty).
    pub topics: Vec<String>,
    /// Largest record accepted, bytes (a corrupt length cannot make the reader allocate
    /// more). Default [`MAX_RECORD_BYTES`].
    pub max_record_bytes: usize,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            speed: 1.0,
            topics: Vec::new(),
            max_record_bytes: MAX_RECORD_BYTES,
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayReport {
    /// Messages handed to the sink.
    pub messages: u64,
    /// Messages skipped by the topic filter.
    pub skipped: u64,
    /// First and last log time handed to the sink, ns.
    pub log_time_range: Option<(u64, u64)>,
    /// Whether the replay was stopped by the clock ([`Wake::Stop`]).
    pub stopped: bool,
    /// Set when the file ended early or was damaged: what the reader reported after the last
    /// good message (a crash-cut recording ends this way after its last complete chunk).
    pub truncated: Option<String>,
    /// What the reader saw: records by kind, records skipped and why.
    pub records: ScanStats,
}

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError<E: std::error::Error + 'static> {
    /// The file could not be opened.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic (or cannot be read at all).
    #[error("{path} is not a readable MCAP file: {source}")]
    NotMcap {
        /// The path.
        path: PathBuf,
        /// The reader's complaint.
        source: ScanError,
    },
    /// A bad speed factor.
    #[error("replay speed must be > 0, got {0}")]
    BadSpeed(f64),
    /// The sink refused a message; the replay stopped there.
    #[error("replay sink failed on {topic}: {source}")]
    Sink {
        /// The topic of the message.
        topic: String,
        /// The sink's error.
        source: E,
    },
}

/// Replays `path` into `sink` at `options.speed` on `clock`. See the module docs.
pub fn replay<C, F, E>(
    path: &Path,
    options: &ReplayOptions,
    clock: &mut C,
    sink: F,
) -> Result<ReplayReport, ReplayError<E>>
where
    C: ReplayClock,
    F: FnMut(&ReplayMessage<'_>) -> Result<(), E>,
    E: std::error::Error + 'static,
{
    let file = File::open(path).map_err(|source| ReplayError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    replay_from(
        BufReader::with_capacity(256 * 1024, file),
        path,
        options,
        clock,
        sink,
    )
}

/// [`replay`] from any seekable source (`origin` names it in errors). Hostile input is
/// refused with an error, never a panic (fuzzed: fuzz/fuzz_targets/record_replay.rs).
pub fn replay_from<R, C, F, E>(
    mut source: R,
    origin: &Path,
    options: &ReplayOptions,
    clock: &mut C,
    mut sink: F,
) -> Result<ReplayReport, ReplayError<E>>
where
    R: Read + Seek,
    C: ReplayClock,
    F: FnMut(&ReplayMessage<'_>) -> Result<(), E>,
    E: std::error::Error + 'static,
{
    let path = origin;
    if options.speed.is_nan() || options.speed <= 0.0 {
        return Err(ReplayError::BadSpeed(options.speed));
    }
    let scan_options = ScanOptions {
        max_record_bytes: options.max_record_bytes,
    };
    let mut reader = McapScan::new(&mut source, scan_options).map_err(|source| match source {
        ScanError::Io(source) => ReplayError::Open {
            path: path.to_path_buf(),
            source,
        },
        source => ReplayError::NotMcap {
            path: path.to_path_buf(),
            source,
        },
    })?;
    let mut pacer = Pacer::new(options.speed);
    let mut report = ReplayReport::default();
    while let Some(message) = reader.next_message() {
        let channel = message.channel;
        if !options.topics.is_empty() && !options.topics.iter().any(|t| *t == channel.topic) {
            report.skipped += 1;
            continue;
        }
        let deadline = pacer.deadline(message.log_time, clock.now());
        if clock.now() < deadline && clock.sleep_until(deadline) == Wake::Stop {
            report.stopped = true;
            break;
        }
        let schema = channel.schema.as_deref();
        let meta = |k: &str| channel.metadata.get(k).map(String::as_str);
        let m = ReplayMessage {
            topic: &channel.topic,
            schema_name: schema.map_or("", |s| s.name.as_str()),
            schema_encoding: schema.map_or("", |s| s.encoding.as_str()),
            definition: schema.map_or(&[][..], |s| s.data.as_ref()),
            message_encoding: &channel.message_encoding,
            md5sum: meta(MD5SUM_KEY),
            callerid: meta("callerid"),
            latching: meta("latching") == Some("true"),
            metadata: &channel.metadata,
            data: message.data,
            log_time_ns: message.log_time,
            publish_time_ns: message.publish_time,
            sequence: message.sequence,
        };
        sink(&m).map_err(|source| ReplayError::Sink {
            topic: channel.topic.clone(),
            source,
        })?;
        report.messages += 1;
        report.log_time_range = Some(match report.log_time_range {
            None => (message.log_time, message.log_time),
            Some((a, b)) => (a.min(message.log_time), b.max(message.log_time)),
        });
    }
    if !report.stopped
        && let Some(ScanEnd::Truncated { reason, .. }) = reader.end()
    {
        report.truncated = Some(reason.clone());
    }
    report.records = reader.stats().clone();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacer_maps_log_times_at_speed() {
        let mut p = Pacer::new(2.0);
        let w0 = Duration::from_secs(100);
        assert_eq!(p.deadline(5_000_000_000, w0), w0);
        // 1 s of log time at 2x is 0.5 s of clock, whatever the clock reads now.
        assert_eq!(
            p.deadline(6_000_000_000, Duration::from_secs(999)),
            w0 + Duration::from_millis(500)
        );
        // Earlier than the anchor: due at the anchor.
        assert_eq!(p.deadline(4_000_000_000, w0), w0);
    }

    #[test]
    fn infinite_speed_never_waits() {
        let mut p = Pacer::new(f64::INFINITY);
        assert_eq!(p.deadline(0, Duration::ZERO), Duration::ZERO);
        let now = Duration::from_millis(3);
        assert_eq!(p.deadline(10_000_000_000, now), now);
    }

    #[test]
    fn system_clock_wait_is_cut_short_by_shutdown() {
        let stop = Shutdown::new();
        let mut clock = SystemClock::new(Some(stop.clone()));
        stop.trigger(crate::shutdown::ShutdownReason::Requested);
        let deadline = clock.now() + Duration::from_secs(3600);
        assert_eq!(clock.sleep_until(deadline), Wake::Stop);
    }

    fn small_recording() -> Vec<u8> {
        use crate::record::{McapRecorder, RecordItem, RecorderOptions, TopicInfo};
        let topic = std::sync::Arc::new(TopicInfo::new(
            "/chatter",
            "std_msgs/String",
            "992ce8a1687cec8c8bd883ec73ca41d1",
            "string data\n",
        ));
        let options = RecorderOptions {
            chunk_size: 64,
            ..RecorderOptions::default()
        };
        let mut w = McapRecorder::new(std::io::Cursor::new(Vec::new()), &options).unwrap();
        for i in 0..20u64 {
            let text = format!("hello {i}");
            let mut data = (text.len() as u32).to_le_bytes().to_vec();
            data.extend_from_slice(text.as_bytes());
            w.write(&RecordItem {
                topic: std::sync::Arc::clone(&topic),
                log_time_ns: i * 1000,
                publish_time_ns: i * 1000,
                data,
            })
            .unwrap();
        }
        w.finish_into_inner().unwrap().0.into_inner()
    }

    fn replay_bytes(bytes: &[u8]) -> Result<ReplayReport, ReplayError<std::io::Error>> {
        let options = ReplayOptions {
            speed: f64::INFINITY,
            // Corrupt lengths would otherwise make each case allocate up to 64 MiB.
            max_record_bytes: 64 * 1024,
            ..ReplayOptions::default()
        };
        replay_from(
            std::io::Cursor::new(bytes),
            Path::new("mem.mcap"),
            &options,
            &mut SimClock::default(),
            |_| Ok(()),
        )
    }

    #[test]
    fn a_finished_recording_replays_whole() {
        let report = replay_bytes(&small_recording()).unwrap();
        assert_eq!((report.messages, report.truncated), (20, None));
    }

    /// Single-byte corruptions spread over a valid file (every 7th byte, three patterns in
    /// turn; the fuzz target covers the rest) give a result or an error, never a panic, and
    /// never more messages than were written.
    #[test]
    fn corrupted_bytes_never_panic() {
        let good = small_recording();
        for i in (0..good.len()).step_by(7) {
            let mut bad = good.clone();
            bad[i] ^= [0x01u8, 0x80, 0xff][i % 3];
            if let Ok(report) = replay_bytes(&bad) {
                assert!(report.messages <= 20, "byte {i}");
            }
        }
        assert!(matches!(
            replay_bytes(b""),
            Err(ReplayError::NotMcap { .. })
        ));
    }

    #[test]
    fn system_clock_reaches_its_deadline() {
        let mut clock = SystemClock::new(None);
        let deadline = clock.now() + Duration::from_millis(5);
        assert_eq!(clock.sleep_until(deadline), Wake::Deadline);
        assert!(clock.now() >= deadline);
    }
}
