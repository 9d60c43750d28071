//! A publisher thread between the control loop and LCM: the loop offers records to a bounded
//! [`DropOldest`] queue and never waits; the thread maps each record to LCM messages, sends them,
//! and optionally appends them to an `.lcmlog`. When the thread falls behind, the oldest records
//! are dropped and counted.

use std::io;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serocs_lcm_types::{EncodeError, LcmType};

use super::eventlog::EventLogWriter;
use super::transport::LcmSender;
use super::url::LcmUrl;
use crate::queue::{DropOldest, QueueStats};

/// The encoded messages of one record, with buffers reused from record to record.
#[derive(Debug, Default)]
pub struct Batch {
    items: Vec<(&'static str, Vec<u8>)>,
    used: usize,
}

impl Batch {
    /// Empties the batch, keeping its buffers.
    pub fn clear(&mut self) {
        self.used = 0;
    }

    /// Encodes `msg` for `channel` into the next buffer.
    pub fn push<M: LcmType>(&mut self, channel: &'static str, msg: &M) -> Result<(), EncodeError> {
        if self.used == self.items.len() {
            self.items.push((channel, Vec::new()));
        }
        let slot = &mut self.items[self.used];
        slot.0 = channel;
        slot.1.clear();
        msg.encode_into(&mut slot.1)?;
        self.used += 1;
        Ok(())
    }

    /// The `(channel, message bytes)` pairs pushed since the last [`clear`](Self::clear).
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &[u8])> {
        self.items[..self.used]
            .iter()
            .map(|(c, b)| (*c, b.as_slice()))
    }

    /// Messages in the batch.
    pub fn len(&self) -> usize {
        self.used
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.used == 0
    }
}

/// Where a publisher sends.
#[derive(Debug, Clone, Default)]
pub struct PublisherConfig {
    /// LCM network to publish on; `None` only logs.
    pub url: Option<LcmUrl>,
    /// Records the queue holds before dropping the oldest (at least 1).
    pub capacity: usize,
    /// `.lcmlog` to append every message to, as lcm-logger would.
    pub log_path: Option<PathBuf>,
}

/// Counters of a publisher, readable from any thread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublisherStats {
    /// The queue between the control loop and the thread (offered, dropped, waiting).
    pub queue: QueueStats,
    /// Records mapped and sent.
    pub records: u64,
    /// LCM messages sent.
    pub messages: u64,
    /// Datagrams sent (more than messages when some were fragmented).
    pub datagrams: u64,
    /// Messages that failed to encode or send, or to be logged.
    pub errors: u64,
}

#[derive(Default)]
struct Counters {
    records: AtomicU64,
    messages: AtomicU64,
    datagrams: AtomicU64,
    errors: AtomicU64,
}

/// Reads a publisher's counters from another thread ([`LcmPublisher::stats_handle`]).
pub struct PublisherStatsHandle<T> {
    queue: DropOldest<T>,
    counters: Arc<Counters>,
}

impl<T> Clone for PublisherStatsHandle<T> {
    fn clone(&self) -> Self {
        Self {
            queue: self.queue.clone(),
            counters: Arc::clone(&self.counters),
        }
    }
}

impl<T> std::fmt::Debug for PublisherStatsHandle<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PublisherStatsHandle({:?})", self.get())
    }
}

impl<T> PublisherStatsHandle<T> {
    /// The counters now.
    pub fn get(&self) -> PublisherStats {
        snapshot(&self.queue, &self.counters)
    }
}

/// A running publisher thread for records of type `T`.
pub struct LcmPublisher<T: Send + 'static> {
    queue: DropOldest<T>,
    counters: Arc<Counters>,
    thread: Option<JoinHandle<io::Result<()>>>,
}

/// Maps one record to its messages. Gets the publisher's counters so they can be published too.
pub type Mapper<T> =
    Box<dyn FnMut(&T, &PublisherStats, &mut Batch) -> Result<(), EncodeError> + Send>;

fn now_us() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
}

impl<T: Send + 'static> LcmPublisher<T> {
    /// Opens the socket and log, then starts the thread. The queue's storage is allocated here.
    pub fn spawn(config: PublisherConfig, mut map: Mapper<T>) -> io::Result<Self> {
        let mut sender = config.url.as_ref().map(LcmSender::new).transpose()?;
        let mut log = config
            .log_path
            .as_ref()
            .map(EventLogWriter::create)
            .transpose()?;
        let queue = DropOldest::new(config.capacity);
        let counters = Arc::new(Counters::default());
        let (q, c) = (queue.clone(), Arc::clone(&counters));
        let thread = std::thread::Builder::new()
            .name("lcm-publisher".into())
            .spawn(move || {
                let mut batch = Batch::default();
                loop {
                    let Some(record) = q.pop_timeout(Duration::from_millis(200)) else {
                        if q.is_closed() {
                            break;
                        }
                        continue;
                    };
                    let stats = snapshot(&q, &c);
                    batch.clear();
                    if map(&record, &stats, &mut batch).is_err() {
                        c.errors.fetch_add(1, Ordering::Relaxed);
                    }
                    let stamp = now_us();
                    for (channel, bytes) in batch.iter() {
                        if let Some(s) = sender.as_mut() {
                            match s.publish(channel, bytes) {
                                Ok(n) => {
                                    c.datagrams.fetch_add(n as u64, Ordering::Relaxed);
                                }
                                Err(_) => {
                                    c.errors.fetch_add(1, Ordering::Relaxed);
                                    continue;
                                }
                            }
                        }
                        if let Some(l) = log.as_mut()
                            && l.write_event(stamp, channel, bytes).is_err()
                        {
                            c.errors.fetch_add(1, Ordering::Relaxed);
                            continue;
                        }
                        c.messages.fetch_add(1, Ordering::Relaxed);
                    }
                    c.records.fetch_add(1, Ordering::Relaxed);
                }
                if let Some(mut l) = log {
                    l.flush()?;
                }
                Ok(())
            })?;
        Ok(Self {
            queue,
            counters,
            thread: Some(thread),
        })
    }

    /// Hands a record to the thread. Never blocks; when the queue is full the oldest record is
    /// dropped (counted in [`PublisherStats::queue`]).
    pub fn offer_owned(&self, record: T) {
        self.queue.push(record);
    }

    /// The counters.
    pub fn stats(&self) -> PublisherStats {
        snapshot(&self.queue, &self.counters)
    }

    /// A handle another thread can read the counters through (the session recorder records
    /// them in `timing_t` as the publisher does).
    pub fn stats_handle(&self) -> PublisherStatsHandle<T> {
        PublisherStatsHandle {
            queue: self.queue.clone(),
            counters: Arc::clone(&self.counters),
        }
    }

    /// Stops taking records, sends what is queued, flushes the log and joins the thread.
    pub fn shutdown(mut self) -> io::Result<PublisherStats> {
        self.stop()?;
        Ok(self.stats())
    }

    fn stop(&mut self) -> io::Result<()> {
        self.queue.close();
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(io::Error::other("LCM publisher thread panicked")),
            None => Ok(()),
        }
    }
}

impl<T: Clone + Send + 'static> LcmPublisher<T> {
    /// Copies a record into the queue (no allocation for plain-data records). Never blocks.
    pub fn offer(&self, record: &T) {
        self.queue.push(record.clone());
    }
}

impl<T: Send + 'static> Drop for LcmPublisher<T> {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

fn snapshot<T>(q: &DropOldest<T>, c: &Counters) -> PublisherStats {
    PublisherStats {
        queue: q.stats(),
        records: c.records.load(Ordering::Relaxed),
        messages: c.messages.load(Ordering::Relaxed),
        datagrams: c.datagrams.load(Ordering::Relaxed),
        errors: c.errors.load(Ordering::Relaxed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lcm::eventlog::EventLogReader;
    use serocs_lcm_types::serocs::Vec3;

    #[test]
    fn logs_every_offered_record_and_counts_drops() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.lcmlog");
        let config = PublisherConfig {
            url: None,
            capacity: 4,
            log_path: Some(path.clone()),
        };
        let publisher: LcmPublisher<f64> = LcmPublisher::spawn(
            config,
            Box::new(|x: &f64, _: &PublisherStats, b: &mut Batch| {
                b.push(
                    "X",
                    &Vec3 {
                        x: *x,
                        y: 0.0,
                        z: 0.0,
                    },
                )
            }),
        )
        .unwrap();
        for i in 0..1000 {
            publisher.offer(&f64::from(i));
        }
        let stats = publisher.shutdown().unwrap();
        assert_eq!(stats.queue.pushed, 1000);
        assert_eq!(stats.records + stats.queue.dropped, 1000);
        let events: Vec<_> = EventLogReader::open(&path)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(events.len() as u64, stats.messages);
        assert_eq!(stats.messages, stats.records);
        // The newest record always survives drop-oldest.
        let last = Vec3::decode(&events.last().unwrap().data).unwrap();
        assert_eq!(last.x, 999.0);
    }
}
