//! The recording thread: a [`McapRecorder`] behind a drop-oldest queue.
//!
//! Producers call [`Recorder::push`] (never blocks, never touches the disk). The thread writes
//! what it pops, closes a chunk at least every [`RecorderOptions::flush_interval`], and on
//! [`Recorder::finish`] drains what is queued and writes the summary. If the disk fails, the
//! thread closes the queue (further pushes are dropped and counted) and `finish` reports the
//! error.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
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
    /// pushed after finishing began).
    pub queue: QueueStats,
}

/// A running recording. Dropping it without [`finish`](Self::finish) still finishes the file
/// (errors are then only logged).
pub struct Recorder {
    path: PathBuf,
    queue: DropOldest<RecordItem>,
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
        let thread = std::thread::Builder::new()
            .name("serocs-record".into())
            .spawn(move || run(writer, consumer, interval))
            .map_err(|source| RecordError::Create {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            queue,
            thread: Some(thread),
        })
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

fn run(
    mut writer: McapRecorder<BufWriter<File>>,
    queue: DropOldest<RecordItem>,
    interval: Duration,
) -> Result<WriterStats, RecordError> {
    let mut next_flush = Instant::now() + interval;
    let mut unflushed = false;
    let mut warned_rejects = 0u64;
    loop {
        let now = Instant::now();
        if now >= next_flush {
            if unflushed {
                if let Err(e) = writer.flush() {
                    queue.close();
                    return Err(e);
                }
                unflushed = false;
            }
            next_flush = now + interval;
        }
        match queue.pop_timeout(next_flush.saturating_duration_since(now)) {
            Some(item) => match writer.write(&item) {
                Ok(()) => unflushed = true,
                Err(RecordError::Mcap(e)) => {
                    queue.close();
                    return Err(RecordError::Mcap(e));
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
