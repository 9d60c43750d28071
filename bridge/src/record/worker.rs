//! The recording thread: a [`McapRecorder`] behind a drop-oldest queue.
//!
//! Producers call [`Recorder::push`] (never blocks, never touches the disk). The thread writes
//! what it pops, closes a chunk at least every [`RecorderOptions::flush_interval`], and on
//! [`Recorder::finish`] drains what is queued and writes the summary.
//!
//! If the disk fails (disk full, I/O error, file size limit), the thread raises
//! [`Recorder::failed`] on that very write (an atomic the control loop reads every tick, for
//! the `record_failed` fault), logs one ERROR line, closes the queue (further pushes are
//! dropped and counted), and cuts the file back to the end of its last complete chunk, so it
//! stays readable; [`RecordReport::failed`] then carries the error. A failed recording is not
//! an error of the run: recording is not safety-relevant (docs/faults.md).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::topic::RecordItem;
use super::writer::{McapRecorder, RecordError, RecorderOptions, WriterStats};
use crate::queue::{DropOldest, QueueStats};

/// What a finished recording did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordReport {
    /// The file.
    pub path: PathBuf,
    /// The writer's counters (messages, bytes, topics, rejects, flushes).
    pub writer: WriterStats,
    /// The queue's counters: `dropped` is what the disk could not keep up with (plus anything
    /// pushed after finishing began, or after a write error).
    pub queue: QueueStats,
    /// Set when a write error stopped the recording: the error, and where the file now ends.
    pub failed: Option<String>,
}

/// What the recording thread tells the others about a write error: a flag cheap enough for
/// the control loop to read every tick, and the error text for the summary.
#[derive(Debug, Default)]
struct Health {
    failed: AtomicBool,
    error: Mutex<Option<String>>,
}

impl Health {
    fn fail(&self, error: String) {
        if let Ok(mut e) = self.error.lock() {
            e.get_or_insert(error);
        }
        self.failed.store(true, Ordering::Release);
    }

    fn error(&self) -> Option<String> {
        self.error.lock().ok().and_then(|e| e.clone())
    }
}

/// A running recording. Dropping it without [`finish`](Self::finish) still finishes the file
/// (errors are then only logged).
pub struct Recorder {
    path: PathBuf,
    queue: DropOldest<RecordItem>,
    health: Arc<Health>,
    thread: Option<JoinHandle<Result<WriterStats, RecordError>>>,
}

impl Recorder {
    /// Creates `path` (errors, e.g. a missing folder, are reported here, before anything
    /// runs) and starts the thread `serocs-record`.
    pub fn start(path: &Path, options: &RecorderOptions) -> Result<Self, RecordError> {
        let writer = McapRecorder::create(path, options)?;
        Self::start_with(path, writer, options)
    }

    /// Starts the thread on an already created writer.
    pub fn start_with(
        path: &Path,
        writer: McapRecorder<BufWriter<File>>,
        options: &RecorderOptions,
    ) -> Result<Self, RecordError> {
        let queue = DropOldest::new(options.queue_capacity);
        let consumer = queue.clone();
        let interval = options.flush_interval.max(Duration::from_millis(1));
        let health = Arc::new(Health::default());
        let (file, h) = (path.to_path_buf(), Arc::clone(&health));
        let thread = std::thread::Builder::new()
            .name("serocs-record".into())
            .spawn(move || run(writer, consumer, interval, &file, &h))
            .map_err(|source| RecordError::Create {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            queue,
            health,
            thread: Some(thread),
        })
    }

    /// Whether a write error has stopped the recording (one atomic load: the control loop
    /// reads it every tick for the `record_failed` fault).
    pub fn failed(&self) -> bool {
        self.health.failed.load(Ordering::Acquire)
    }

    /// A handle that answers [`failed`](Self::failed) from another thread.
    pub fn failure_flag(&self) -> FailureFlag {
        FailureFlag(Arc::clone(&self.health))
    }

    /// Queues a message for the file. Never blocks; when the queue is full the oldest queued
    /// message is dropped (and counted).
    pub fn push(&self, item: RecordItem) {
        self.queue.push(item);
    }

    /// A producer handle to the queue, for threads that cannot borrow the recorder.
    pub fn sender(&self) -> DropOldest<RecordItem> {
        self.queue.clone()
    }

    /// The queue's counters now (for telemetry).
    pub fn queue_stats(&self) -> QueueStats {
        self.queue.stats()
    }

    /// Stops accepting messages, writes everything already queued, then the summary and
    /// footer. Blocks until the file is complete.
    pub fn finish(mut self) -> Result<RecordReport, RecordError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<RecordReport, RecordError> {
        self.queue.close();
        let result = match self.thread.take() {
            Some(t) => t.join().map_err(|_| RecordError::WorkerPanicked)?,
            None => Err(RecordError::WorkerPanicked),
        };
        let writer = result?;
        Ok(RecordReport {
            path: self.path.clone(),
            writer,
            queue: self.queue.stats(),
            failed: self.health.error(),
        })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.thread.is_some()
            && let Err(e) = self.finish_inner()
        {
            tracing::error!(path = %self.path.display(), error = %e, "recording not finished cleanly");
        }
    }
}

/// Answers whether a recording has failed, from any thread (see [`Recorder::failed`]).
#[derive(Debug, Clone)]
pub struct FailureFlag(Arc<Health>);

impl FailureFlag {
    /// Whether a write error has stopped the recording.
    pub fn failed(&self) -> bool {
        self.0.failed.load(Ordering::Acquire)
    }
}

/// The file's length now: after a successful flush, the end of its last complete chunk.
fn file_len(path: &Path) -> Option<u64> {
    std::fs::metadata(path).ok().map(|m| m.len())
}

fn run(
    mut writer: McapRecorder<BufWriter<File>>,
    queue: DropOldest<RecordItem>,
    interval: Duration,
    path: &Path,
    health: &Health,
) -> Result<WriterStats, RecordError> {
    // Header on disk first, so even a failure on the first chunk leaves an MCAP file.
    let mut complete = match writer.flush() {
        Ok(()) => file_len(path),
        Err(e) => return Ok(stop_on_error(writer, &queue, path, health, None, e)),
    };
    let mut next_flush = Instant::now() + interval;
    let mut unflushed = false;
    let mut warned_rejects = 0u64;
    loop {
        let now = Instant::now();
        if now >= next_flush {
            if unflushed {
                if let Err(e) = writer.flush() {
                    return Ok(stop_on_error(writer, &queue, path, health, complete, e));
                }
                complete = file_len(path);
                unflushed = false;
            }
            next_flush = now + interval;
        }
        match queue.pop_timeout(next_flush.saturating_duration_since(now)) {
            Some(item) => match writer.write(&item) {
                Ok(()) => unflushed = true,
                Err(e @ RecordError::Mcap(_)) => {
                    return Ok(stop_on_error(writer, &queue, path, health, complete, e));
                }
                Err(refused) => {
                    // Log the first few refusals; all are counted in the stats.
                    if warned_rejects < 8 {
                        tracing::warn!(error = %refused, "message not recorded");
                        warned_rejects += 1;
                    }
                }
            },
            None if queue.is_closed() => break,
            None => {}
        }
    }
    // Closed and drained: the file gets its summary.
    writer.finish()
}

/// A write failed: raise the flag at once, stop taking messages, cut the file back to its last
/// complete chunk (`complete`, its length after the last successful flush) and say so once.
fn stop_on_error(
    writer: McapRecorder<BufWriter<File>>,
    queue: &DropOldest<RecordItem>,
    path: &Path,
    health: &Health,
    complete: Option<u64>,
    error: RecordError,
) -> WriterStats {
    let stats = writer.stats();
    // The whole chain: mcap's own message hides the OS error ("No space left on device").
    let mut error_text = error.to_string();
    let mut cause = std::error::Error::source(&error);
    while let Some(c) = cause {
        error_text = format!("{error_text}: {c}");
        cause = c.source();
    }
    let error = error_text;
    health.fail(error.clone());
    let at = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    queue.close();
    // Dropping the mcap writer tries to finish the file (and fails again on a full disk); the
    // cut below removes whatever it or the failed write left after the last complete chunk.
    drop(writer);
    let cut = complete.map(|len| {
        std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|f| f.set_len(len))
            .map(|()| len)
    });
    let ends = match cut {
        Some(Ok(len)) => format!("the file ends at its last complete chunk (byte {len})"),
        Some(Err(e)) => format!("the file could not be cut back to its last complete chunk: {e}"),
        None => "nothing could be written".to_string(),
    };
    tracing::error!(
        "recording {} stopped at {at:.6} s Unix time: {error}; {ends}; {} messages were \
         accepted; control continues (fault record_failed)",
        path.display(),
        stats.messages,
    );
    if let Ok(mut e) = health.error.lock() {
        *e = Some(format!("{error}; {ends}"));
    }
    stats
}
