//! MCAP recording and replay on the `ros1` profile.
//!
//! What goes in: messages already serialised in ROS 1 wire format, each with the topic's type
//! name, md5sum and full message definition ([`TopicInfo`]). The file follows the MCAP `ros1`
//! profile (message encoding `ros1`, schema encoding `ros1msg` holding the full definition), so
//! Foxglove, Lichtblick and the MCAP libraries decode every channel.
//!
//! * [`writer::McapRecorder`] is the synchronous writer over any `Write + Seek` (channels and
//!   schemas registered once per topic, bounded chunks, counted rejects).
//! * [`worker::Recorder`] runs it on its own thread behind a
//!   [`DropOldest`](crate::queue::DropOldest) queue: producers (the control loop, the ROS
//!   publishers) never wait on the disk, and what the disk cannot absorb is dropped and counted.
//!   It finishes chunks every `flush_interval`, so a hard kill loses at most that much.
//! * [`scan`] is the bounded linear reader under replay: every length is checked against the
//!   file and a 64 MiB limit before it is used (mcap 0.26's own readers are not safe on hostile
//!   files, see docs/recording.md).
//! * [`replay`] reads a recording back, pacing messages by their log times on an injectable
//!   clock, and hands each to a sink.
//!
//! See docs/recording.md for the file layout, the limits and the crash-safety guarantees.

pub mod replay;
pub mod scan;
pub mod topic;
pub mod worker;
pub mod writer;

pub use replay::{
    Pacer, ReplayClock, ReplayError, ReplayMessage, ReplayOptions, ReplayReport, SimClock,
    SystemClock, Wake, replay, replay_from,
};
pub use scan::{CheckReport, McapScan, ScanEnd, ScanError, ScanOptions, ScanStats, SkipKind};
pub use topic::{RecordItem, TopicInfo};
pub use worker::{FailureFlag, RecordReport, Recorder};
pub use writer::{McapRecorder, RecordError, RecorderOptions, WriterStats};
