//! serocs' log on `/rosout` (wiki.ros.org/rosout): a [`tracing_subscriber::Layer`] that turns
//! every log event at INFO and above into a `rosgraph_msgs/Log` record — level mapped
//! (TRACE/DEBUG → DEBUG, INFO → INFO, WARN → WARN, ERROR → ERROR), `msg` with the event's
//! fields (the `held_back` count of [`throttled!`](crate::throttled) among them), `file`,
//! `function` (the module path) and `line` — so a lab sees serocs' faults and warnings in
//! `rqt_console`, `rostopic echo /rosout` and `/rosout_agg` next to its other nodes.
//!
//! The thread that logs may be the control loop: it must never wait for the network. The
//! layer formats the record and pushes it into one bounded drop-oldest queue
//! ([`QUEUE_CAPACITY`]; a push never blocks, the records dropped are counted, see
//! [`dropped`]); a forwarder thread ([`RosoutForwarder`]) publishes them through the node.
//! While no forwarder runs (every command but `serocs run` with its node), the layer does
//! nothing at all.

use super::node::Node;
use crate::queue::DropOldest;
use serocs_ros1_msgs::rosgraph_msgs::Log;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::Duration;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::Context;

/// Log records waiting for the forwarder; more drop the oldest.
pub const QUEUE_CAPACITY: usize = 256;

/// One log line on its way to `/rosout`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogRecord {
    /// `rosgraph_msgs/Log` level ([`Log::INFO`], [`Log::WARN`], …).
    pub level: i8,
    /// The message followed by the event's other fields as `key=value`.
    pub msg: String,
    /// Source file of the call site.
    pub file: String,
    /// Module path of the call site (the closest to a function name `tracing` knows).
    pub function: String,
    /// Line of the call site.
    pub line: u32,
}

struct Sink {
    queue: DropOldest<LogRecord>,
    attached: AtomicBool,
}

fn sink() -> &'static Sink {
    static SINK: OnceLock<Sink> = OnceLock::new();
    SINK.get_or_init(|| Sink {
        queue: DropOldest::new(QUEUE_CAPACITY),
        attached: AtomicBool::new(false),
    })
}

/// Records dropped because the forwarder fell behind (since the process started).
pub fn dropped() -> u64 {
    sink().queue.stats().dropped
}

/// The `rosgraph_msgs/Log` level of a `tracing` level.
pub fn ros_level(level: &Level) -> i8 {
    match *level {
        Level::ERROR => Log::ERROR,
        Level::WARN => Log::WARN,
        Level::INFO => Log::INFO,
        _ => Log::DEBUG,
    }
}

/// Collects an event's message and fields into one line.
#[derive(Default)]
struct Line {
    message: String,
    fields: String,
}

impl Visit for Line {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message.push_str(value);
        } else {
            let _ = write!(self.fields, " {}={value}", field.name());
        }
    }

    fn record_u64(&mut self, field: &Field, value: u64) {
        // A throttled line that held nothing back says so by omission.
        if field.name() == "held_back" && value == 0 {
            return;
        }
        let _ = write!(self.fields, " {}={value}", field.name());
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.message, "{value:?}");
        } else {
            let _ = write!(self.fields, " {}={value:?}", field.name());
        }
    }
}

/// Turns an event into the record `/rosout` gets (pure; the layer's whole mapping).
pub fn record_of(event: &Event<'_>) -> LogRecord {
    let meta = event.metadata();
    let mut line = Line::default();
    event.record(&mut line);
    LogRecord {
        level: ros_level(meta.level()),
        msg: line.message + &line.fields,
        file: meta.file().unwrap_or_default().to_string(),
        function: meta.module_path().unwrap_or(meta.target()).to_string(),
        line: meta.line().unwrap_or(0),
    }
}

/// The layer: install it once in the global subscriber; it forwards only while a
/// [`RosoutForwarder`] runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct RosoutLayer;

impl<S: Subscriber> tracing_subscriber::Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let sink = sink();
        if *event.metadata().level() > Level::INFO || !sink.attached.load(Ordering::Relaxed) {
            return;
        }
        sink.queue.push(record_of(event));
    }
}

/// The thread that publishes the queued records through a node. One at a time per process;
/// dropping it stops the thread (records still queued then are published first, bounded).
pub struct RosoutForwarder {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for RosoutForwarder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RosoutForwarder")
    }
}

impl RosoutForwarder {
    /// Starts forwarding serocs' log to `/rosout` through `node`.
    pub fn start(node: Arc<Node>) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let queue = sink().queue.clone();
        sink().attached.store(true, Ordering::Relaxed);
        let thread = std::thread::Builder::new()
            .name("ros1-rosout".into())
            .spawn(move || {
                while !s.load(Ordering::Relaxed) {
                    if let Some(r) = queue.pop_timeout(Duration::from_millis(50)) {
                        node.log_record(&r);
                    }
                }
                // What was logged while stopping (the stop itself), without waiting.
                while let Some(r) = queue.try_pop() {
                    node.log_record(&r);
                }
            })
            .inspect_err(|_| sink().attached.store(false, Ordering::Relaxed))?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for RosoutForwarder {
    fn drop(&mut self) {
        sink().attached.store(false, Ordering::Relaxed);
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use tracing_subscriber::layer::SubscriberExt as _;

    /// A layer that keeps the records it maps (the same mapping as [`RosoutLayer`]).
    struct Capture(Arc<Mutex<Vec<LogRecord>>>);

    impl<S: Subscriber> tracing_subscriber::Layer<S> for Capture {
        fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
            self.0.lock().unwrap().push(record_of(event));
        }
    }

    #[test]
    fn levels_message_fields_and_call_site_are_mapped() {
        let got = Arc::new(Mutex::new(Vec::new()));
        let subscriber = tracing_subscriber::registry().with(Capture(Arc::clone(&got)));
        tracing::subscriber::with_default(subscriber, || {
            tracing::warn!(
                caller = "/rosnode",
                "shutdown requested: {}",
                "user request"
            );
            tracing::error!("link lost");
            tracing::info!(n = 3, "plain");
            for _ in 0..3 {
                crate::throttled!(WARN, "rejected sample");
            }
        });
        let got = got.lock().unwrap();
        assert_eq!(got.len(), 4, "{got:?}");
        assert_eq!(got[0].level, Log::WARN);
        assert_eq!(
            got[0].msg,
            "shutdown requested: user request caller=/rosnode"
        );
        assert!(got[0].file.ends_with("rosout.rs"), "{}", got[0].file);
        assert_eq!(got[0].function, module_path!());
        assert!(got[0].line > 0);
        assert_eq!(got[1].level, Log::ERROR);
        assert_eq!(got[2].level, Log::INFO);
        assert_eq!(got[2].msg, "plain n=3");
        // The first throttled line held nothing back (the other two are held back).
        assert_eq!(got[3].msg, "rejected sample");
        assert_eq!(ros_level(&Level::DEBUG), Log::DEBUG);
        assert_eq!(ros_level(&Level::TRACE), Log::DEBUG);
    }

    #[test]
    fn a_held_back_count_is_kept() {
        let got = Arc::new(Mutex::new(Vec::new()));
        let subscriber = tracing_subscriber::registry().with(Capture(Arc::clone(&got)));
        tracing::subscriber::with_default(subscriber, || {
            tracing::warn!(held_back = 41u64, "human input rejected");
        });
        assert_eq!(
            got.lock().unwrap()[0].msg,
            "human input rejected held_back=41"
        );
    }
}
