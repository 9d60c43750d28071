//! The synchronous MCAP writer on the `ros1` profile.
//!
//! One schema (`ros1msg`, the full definition) and one channel (`ros1`, with `callerid`,
//! `latching` and `md5sum` metadata) are registered the first time a topic is seen; later
//! messages only look the topic up (no allocation). The chunk size bounds the writer's buffer;
//! the per-topic table is bounded by [`RecorderOptions::max_topics`].

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use mcap::records::MessageHeader;

use super::topic::RecordItem;

/// The MCAP profile, message encoding and schema encoding of the ROS 1 profile.
pub const PROFILE: &str = "ros1";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "ros1";
/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros1msg";
/// Channel metadata key holding the ROS md5sum (a serocs convention; ROS tools ignore it).
pub const MD5SUM_KEY: &str = "md5sum";

/// How the recorder writes. The defaults are what `serocs run` uses.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Target uncompressed chunk size, bytes: a chunk is closed once it exceeds this (so the
    /// largest chunk is this plus one message). Bounds the reader's memory. Default 4 MiB, more
    /// than one [`flush_interval`](Self::flush_interval) of the full stream at 250 Hz
    /// (≈ 2.4 MB/s uncompressed), so chunks are closed by the interval, about one a second: the
    /// writer keeps every chunk's index (≈ 0.7 kB) in memory until the summary, and 256 KiB
    /// chunks closed ten a second made that ≈ 25 MB an hour (docs/performance.md, "Soak").
    pub chunk_size: u64,
    /// The worker closes the current chunk at least this often, so after a hard kill the file
    /// is readable up to at most this long before the kill. Default 1 s.
    pub flush_interval: Duration,
    /// Most distinct topics one recording accepts (each costs a schema, a channel and a table
    /// entry). Messages of further topics are rejected and counted. Default 256.
    pub max_topics: usize,
    /// Capacity of the drop-oldest queue in front of the worker thread, messages. Default 8192
    /// (≈ 8 s of all topics at 125 Hz; a stalled disk beyond that drops the oldest).
    pub queue_capacity: usize,
    /// Compress chunks with lz4 (default true: about 10× smaller files for well under 1 % of
    /// a core, see docs/recording.md); false writes uncompressed chunks.
    pub compress: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            chunk_size: 4 * 1024 * 1024,
            flush_interval: Duration::from_secs(1),
            max_topics: 256,
            queue_capacity: 8192,
            compress: true,
        }
    }
}

/// What went wrong while recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created.
    #[error("cannot create recording {path}: {source}")]
    Create {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed (usually an I/O error: disk full, file removed…).
    #[error("writing MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A recording thread could not be started or failed outside the writer.
    #[error("recording thread: {0}")]
    Io(#[from] std::io::Error),
    /// A topic description is unusable on the ros1 profile.
    #[error("topic {topic}: {reason}")]
    BadTopic {
        /// The topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// A topic was first recorded with one type and now offered with another.
    #[error(
        "topic {topic}: recorded as {recorded} ({recorded_md5}), now offered as {offered} ({offered_md5})"
    )]
    TypeConflict {
        /// The topic.
        topic: String,
        /// The type it was registered with.
        recorded: String,
        /// Its md5sum.
        recorded_md5: String,
        /// The type now offered.
        offered: String,
        /// Its md5sum.
        offered_md5: String,
    },
    /// More than [`RecorderOptions::max_topics`] topics.
    #[error("topic {topic}: the recording already holds {max} topics (max_topics)")]
    TooManyTopics {
        /// The topic refused.
        topic: String,
        /// The limit.
        max: usize,
    },
    /// The worker thread panicked.
    #[error("the recorder thread panicked")]
    WorkerPanicked,
}

/// Counters of one writer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriterStats {
    /// Messages written.
    pub messages: u64,
    /// Payload bytes written (serialised messages, without MCAP framing).
    pub payload_bytes: u64,
    /// Topics (= channels = schemas, deduplicated by the writer) registered.
    pub topics: usize,
    /// Messages refused (bad topic, type conflict, too many topics).
    pub rejected: u64,
    /// Explicit chunk flushes done.
    pub flushes: u64,
}

struct Channel {
    id: u16,
    type_name: String,
    md5sum: String,
    sequence: u32,
}

/// An MCAP writer on the ros1 profile. Call [`finish`](Self::finish): dropping it also writes
/// the summary but cannot report errors.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: HashMap<String, Channel>,
    max_topics: usize,
    stats: WriterStats,
}

impl McapRecorder<BufWriter<File>> {
    /// Creates (truncates) `path` and writes the MCAP header.
    pub fn create(path: &Path, options: &RecorderOptions) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        Self::new(BufWriter::with_capacity(64 * 1024, file), options)
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Starts an MCAP stream on `w` (profile `ros1`, chunked, lz4 unless
    /// [`RecorderOptions::compress`] is false).
    pub fn new(w: W, options: &RecorderOptions) -> Result<Self, RecordError> {
        let writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("serocs-", env!("CARGO_PKG_VERSION")))
            .compression(options.compress.then_some(mcap::Compression::Lz4))
            .use_chunks(true)
            .chunk_size(Some(options.chunk_size.max(1)))
            .create(w)?;
        Ok(Self {
            writer,
            channels: HashMap::new(),
            max_topics: options.max_topics,
            stats: WriterStats::default(),
        })
    }

    /// Writes one message, registering its topic on first sight. A refused message (bad topic,
    /// type conflict, too many topics) is counted in [`WriterStats::rejected`] and reported;
    /// the file stays usable. An [`RecordError::Mcap`] error means the file is broken.
    pub fn write(&mut self, item: &RecordItem) -> Result<(), RecordError> {
        let info = &*item.topic;
        let channel = match self.channels.get_mut(info.topic.as_str()) {
            Some(c) => {
                if c.type_name != info.type_name || c.md5sum != info.md5sum {
                    self.stats.rejected += 1;
                    return Err(RecordError::TypeConflict {
                        topic: info.topic.clone(),
                        recorded: c.type_name.clone(),
                        recorded_md5: c.md5sum.clone(),
                        offered: info.type_name.clone(),
                        offered_md5: info.md5sum.clone(),
                    });
                }
                c
            }
            None => {
                if let Err(reason) = self.register(item) {
                    self.stats.rejected += 1;
                    return Err(reason);
                }
                self.channels
                    .get_mut(info.topic.as_str())
                    .expect("just registered")
            }
        };
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: item.log_time_ns,
            publish_time: item.publish_time_ns,
        };
        channel.sequence = channel.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(&header, &item.data)?;
        self.stats.messages += 1;
        self.stats.payload_bytes += item.data.len() as u64;
        Ok(())
    }

    fn register(&mut self, item: &RecordItem) -> Result<(), RecordError> {
        let info = &*item.topic;
        info.validate().map_err(|reason| RecordError::BadTopic {
            topic: info.topic.clone(),
            reason,
        })?;
        if self.channels.len() >= self.max_topics {
            return Err(RecordError::TooManyTopics {
                topic: info.topic.clone(),
                max: self.max_topics,
            });
        }
        // add_schema never returns id 0 (which readers take as "no schema").
        let schema_id =
            self.writer
                .add_schema(&info.type_name, SCHEMA_ENCODING, info.definition.as_bytes())?;
        let mut metadata = BTreeMap::from([
            ("callerid".to_string(), info.callerid.clone()),
            ("latching".to_string(), info.latching.to_string()),
            (MD5SUM_KEY.to_string(), info.md5sum.clone()),
        ]);
        metadata.extend(info.metadata.iter().map(|(k, v)| (k.clone(), v.clone())));
        let id = self
            .writer
            .add_channel(schema_id, &info.topic, MESSAGE_ENCODING, &metadata)?;
        self.channels.insert(
            info.topic.clone(),
            Channel {
                id,
                type_name: info.type_name.clone(),
                md5sum: info.md5sum.clone(),
                sequence: 0,
            },
        );
        self.stats.topics = self.channels.len();
        Ok(())
    }

    /// Closes the current chunk and flushes it to the OS, so a crash after this point leaves
    /// everything written so far readable.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush()?;
        self.stats.flushes += 1;
        Ok(())
    }

    /// The counters so far.
    pub fn stats(&self) -> WriterStats {
        self.stats
    }

    /// Writes the summary (indexes, statistics) and footer, and flushes.
    pub fn finish(self) -> Result<WriterStats, RecordError> {
        self.finish_into_inner().map(|(_, stats)| stats)
    }

    /// [`finish`](Self::finish), handing back the underlying writer (e.g. an in-memory buffer).
    pub fn finish_into_inner(mut self) -> Result<(W, WriterStats), RecordError> {
        self.writer.finish()?;
        let mut inner = self.writer.into_inner();
        inner.flush().map_err(mcap::McapError::Io)?;
        Ok((inner, self.stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::topic::TopicInfo;
    use std::io::Cursor;
    use std::sync::Arc;

    fn string_topic(name: &str) -> Arc<TopicInfo> {
        Arc::new(TopicInfo::new(
            name,
            "std_msgs/String",
            "992ce8a1687cec8c8bd883ec73ca41d1",
            "string data\n",
        ))
    }

    /// ROS 1 serialisation of std_msgs/String: u32 length + bytes.
    fn ros_string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    fn item(topic: &Arc<TopicInfo>, t: u64, s: &str) -> RecordItem {
        RecordItem {
            topic: Arc::clone(topic),
            log_time_ns: t,
            publish_time_ns: t,
            data: ros_string(s),
        }
    }

    fn record(items: &[RecordItem], options: &RecorderOptions) -> (Vec<u8>, WriterStats) {
        let mut r = McapRecorder::new(Cursor::new(Vec::new()), options).unwrap();
        for it in items {
            let _ = r.write(it);
        }
        let (cursor, stats) = r.finish_into_inner().unwrap();
        (cursor.into_inner(), stats)
    }

    #[test]
    fn writes_ros1_profile_channels_and_messages() {
        let a = string_topic("/a");
        let b = string_topic("/b");
        let items = [item(&a, 10, "x"), item(&b, 20, "yy"), item(&a, 30, "zzz")];
        let (bytes, stats) = record(&items, &RecorderOptions::default());
        assert_eq!(stats.messages, 3);
        assert_eq!(stats.topics, 2);

        // Read back with the crate's own reader (the Python reader is the independent oracle
        // in tests/tests/record_python.rs).
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(msgs.len(), 3);
        assert_eq!(msgs[1].channel.topic, "/b");
        assert_eq!(msgs[1].channel.message_encoding, "ros1");
        assert_eq!(msgs[1].data.as_ref(), b"\x02\0\0\0yy");
        let schema = msgs[1].channel.schema.as_ref().unwrap();
        assert_ne!(schema.id, 0);
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            ("std_msgs/String", "ros1msg")
        );
        assert_eq!(schema.data.as_ref(), b"string data\n");
        assert_eq!(
            msgs[1].channel.metadata.get("md5sum").map(String::as_str),
            Some("992ce8a1687cec8c8bd883ec73ca41d1")
        );
        // Per-channel sequence numbers.
        assert_eq!(
            msgs.iter().map(|m| m.sequence).collect::<Vec<_>>(),
            vec![0, 0, 1]
        );
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 3);
    }

    #[test]
    fn type_conflict_and_bad_topic_are_rejected_not_fatal() {
        let a = string_topic("/a");
        let mut other = (*a).clone();
        other.type_name = "std_msgs/Float64".into();
        other.md5sum = "fdb28210bfa9d7c91146260178d9a584".into();
        other.definition = "float64 data\n".into();
        let other = Arc::new(other);
        let bad = string_topic("relative");
        let items = [
            item(&a, 1, "x"),
            item(&other, 2, "y"),
            item(&bad, 3, "z"),
            item(&a, 4, "w"),
        ];
        let (bytes, stats) = record(&items, &RecorderOptions::default());
        assert_eq!((stats.messages, stats.rejected, stats.topics), (2, 2, 1));
        let n = mcap::MessageStream::new(&bytes).unwrap().count();
        assert_eq!(n, 2);
    }

    #[test]
    fn topic_table_is_bounded() {
        let options = RecorderOptions {
            max_topics: 2,
            ..RecorderOptions::default()
        };
        let topics: Vec<_> = (0..4).map(|i| string_topic(&format!("/t{i}"))).collect();
        let items: Vec<_> = topics.iter().map(|t| item(t, 1, "x")).collect();
        let (_, stats) = record(&items, &options);
        assert_eq!((stats.messages, stats.rejected, stats.topics), (2, 2, 2));
    }

    #[test]
    fn chunks_are_lz4_unless_disabled() {
        let a = string_topic("/a");
        let items: Vec<_> = (0..100).map(|i| item(&a, i, "same text again")).collect();
        for (compress, name) in [(true, "lz4"), (false, "")] {
            let options = RecorderOptions {
                compress,
                ..RecorderOptions::default()
            };
            let (bytes, _) = record(&items, &options);
            let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
            assert!(summary.chunk_indexes.iter().all(|c| c.compression == name));
            assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 100);
        }
    }

    #[test]
    fn chunks_stay_near_the_chunk_size() {
        let options = RecorderOptions {
            chunk_size: 4096,
            compress: false,
            ..RecorderOptions::default()
        };
        let a = string_topic("/a");
        let payload = "p".repeat(100);
        let items: Vec<_> = (0..1000).map(|i| item(&a, i, &payload)).collect();
        let (bytes, _) = record(&items, &options);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 20);
        for c in &summary.chunk_indexes {
            // A chunk closes once it exceeds the target: at most one message (~140 B framed)
            // beyond it.
            assert!(c.uncompressed_size <= 4096 + 200, "{}", c.uncompressed_size);
        }
    }

    /// The writer keeps every chunk's index in memory until the summary, so the chunk rate is
    /// the recording's memory growth: with the default options a 250 Hz `serocs run` stream
    /// (measured: 3 800 messages, 2.44 MB uncompressed per second, docs/performance.md "Soak")
    /// must close chunks only at the worker's once-a-second flush, not on size.
    #[test]
    fn default_chunks_close_once_per_flush_at_250_hz() {
        const SECONDS: usize = 3;
        const MESSAGES_PER_S: usize = 3800;
        const BYTES_PER_S: usize = 2_440_000;
        let options = RecorderOptions::default();
        let a = string_topic("/a");
        let payload = "p".repeat(BYTES_PER_S / MESSAGES_PER_S);
        let mut r = McapRecorder::new(Cursor::new(Vec::new()), &options).unwrap();
        for s in 0..SECONDS {
            for i in 0..MESSAGES_PER_S {
                let t = (s * MESSAGES_PER_S + i) as u64;
                r.write(&item(&a, t, &payload)).unwrap();
            }
            r.flush().unwrap();
        }
        let (cursor, _) = r.finish_into_inner().unwrap();
        let bytes = cursor.into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.chunk_indexes.len(), SECONDS);
    }
}
