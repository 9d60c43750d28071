//! A publisher thread between the control loop and LCM: the loop offers records to a bounded
//! [`DropOldest`] queue and never waits; the thread maps each record to LCM messages, sends them,
//! and optionally appends them to an `.lcmlog`. When the thread falls behind, the oldest records
//! are dropped and counted.
//!
//! Health: when the socket refuses datagrams (network down, no multicast route, a firewall) the
//! thread counts each failure, logs the first one of an outage, and raises a shared flag the
//! control tick reads without blocking ([`LcmPublisher::is_down`]); the flag clears, with a log
//! line, as soon as a whole record is sent again. Control never waits for LCM.

use std::io;
use std::net::SocketAddrV4;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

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

struct Counters {
    records: AtomicU64,
    messages: AtomicU64,
    datagrams: AtomicU64,
    errors: AtomicU64,
    /// Set while sends fail; cleared by the first record sent whole.
    down: AtomicBool,
    /// Fault drill: until this many nanoseconds after `epoch`, datagrams go to a destination
    /// the kernel refuses (0 = no drill).
    refuse_until_ns: AtomicU64,
    epoch: Instant,
}

impl Counters {
    fn new() -> Self {
        Self {
            records: AtomicU64::new(0),
            messages: AtomicU64::new(0),
            datagrams: AtomicU64::new(0),
            errors: AtomicU64::new(0),
            down: AtomicBool::new(false),
            refuse_until_ns: AtomicU64::new(0),
            epoch: Instant::now(),
        }
    }

    fn drill_active(&self) -> bool {
        let until = self.refuse_until_ns.load(Ordering::Acquire);
        until != 0 && (self.epoch.elapsed().as_nanos() as u64) < until
    }
}

/// Where the fault drill sends: port 0 of the group. Linux refuses a UDP datagram to port 0
/// with `EINVAL` on every machine, routed or loopback-only, so the real send path fails.
fn refused_destination(group: SocketAddrV4) -> SocketAddrV4 {
    SocketAddrV4::new(*group.ip(), 0)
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
        let counters = Arc::new(Counters::new());
        let group = config.url.map(|u| u.group);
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
                    if let (Some(s), Some(group)) = (sender.as_mut(), group) {
                        let to = if c.drill_active() {
                            refused_destination(group)
                        } else {
                            group
                        };
                        s.set_destination(to);
                    }
                    let mut failed = None;
                    for (channel, bytes) in batch.iter() {
                        let mut ok = true;
                        if let Some(s) = sender.as_mut() {
                            match s.publish(channel, bytes) {
                                Ok(n) => {
                                    c.datagrams.fetch_add(n as u64, Ordering::Relaxed);
                                }
                                Err(e) => {
                                    c.errors.fetch_add(1, Ordering::Relaxed);
                                    failed.get_or_insert(e);
                                    ok = false;
                                }
                            }
                        }
                        // The log is the session's own record, not a copy of the wire: a
                        // network outage must not leave a hole in it.
                        if let Some(l) = log.as_mut()
                            && l.write_event(stamp, channel, bytes).is_err()
                        {
                            c.errors.fetch_add(1, Ordering::Relaxed);
                            ok = false;
                        }
                        if ok {
                            c.messages.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    match failed {
                        Some(e) => {
                            if !c.down.swap(true, Ordering::AcqRel) {
                                tracing::warn!(
                                    "LCM down: {e} (control continues; counting failures)"
                                );
                            }
                        }
                        None => {
                            if c.down.swap(false, Ordering::AcqRel) {
                                tracing::info!(
                                    "LCM up again ({} send errors so far)",
                                    c.errors.load(Ordering::Relaxed)
                                );
                            }
                        }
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

    /// Whether the last record failed to send (LCM down). Never blocks: one atomic load, so
    /// the control tick can read it every period.
    pub fn is_down(&self) -> bool {
        self.counters.down.load(Ordering::Acquire)
    }

    /// Fault drill: for `duration` from now every datagram is sent to port 0 of the group,
    /// which the kernel refuses (`EINVAL`), so the publisher fails through its real send path
    /// and recovers by itself afterwards. Never blocks.
    pub fn refuse_sends_for(&self, duration: Duration) {
        let until = self.counters.epoch.elapsed() + duration;
        let ns = u64::try_from(until.as_nanos()).unwrap_or(u64::MAX).max(1);
        self.counters.refuse_until_ns.store(ns, Ordering::Release);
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
    use crate::lcm::transport::LcmReceiver;
    use serocs_lcm_types::serocs::Vec3;
    use std::net::Ipv4Addr;

    fn vec3_publisher(url: Option<LcmUrl>) -> LcmPublisher<f64> {
        let config = PublisherConfig {
            url,
            capacity: 4,
            log_path: None,
        };
        LcmPublisher::spawn(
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
        .unwrap()
    }

    /// Offers records every 10 ms until `done` holds, at most 500 times.
    fn offer_until(
        p: &LcmPublisher<f64>,
        mut done: impl FnMut(&LcmPublisher<f64>) -> bool,
    ) -> bool {
        for i in 0..500 {
            p.offer(&f64::from(i));
            std::thread::sleep(Duration::from_millis(10));
            if done(p) {
                return true;
            }
        }
        false
    }

    #[test]
    fn a_destination_the_kernel_refuses_marks_lcm_down() {
        // Port 0 is refused by Linux with EINVAL: every send fails for real.
        let url = LcmUrl {
            group: SocketAddrV4::new(Ipv4Addr::new(239, 255, 76, 67), 0),
            ttl: 0,
            recv_buf_size: None,
        };
        let p = vec3_publisher(Some(url));
        assert!(!p.is_down());
        assert!(offer_until(&p, |p| p.is_down()), "never marked down");
        let stats = p.shutdown().unwrap();
        assert!(stats.errors > 0);
        assert_eq!(stats.messages, 0);
    }

    #[test]
    fn refused_sends_raise_down_and_it_clears_when_sends_succeed_again() {
        let url = LcmUrl {
            // A port of this process's own: TTL 0 multicast is shared by the whole host.
            group: SocketAddrV4::new(
                Ipv4Addr::new(239, 255, 76, 67),
                20_000 + (std::process::id() % 20_000) as u16,
            ),
            ttl: 0,
            recv_buf_size: None,
        };
        let mut rx = LcmReceiver::new(&url).unwrap();
        let p = vec3_publisher(Some(url));
        // Healthy: a real receiver hears it.
        assert!(offer_until(&p, |_| rx
            .recv_timeout(Duration::from_millis(1))
            .unwrap()
            .is_some_and(|m| m.channel == "X")));
        assert!(!p.is_down());
        let errors_before = p.stats().errors;
        p.refuse_sends_for(Duration::from_millis(300));
        assert!(offer_until(&p, |p| p.is_down()), "never marked down");
        assert!(p.stats().errors > errors_before);
        // After the outage the publisher recovers by itself and the receiver hears it again.
        assert!(offer_until(&p, |p| !p.is_down()), "never recovered");
        while rx.recv_timeout(Duration::from_millis(1)).unwrap().is_some() {}
        assert!(offer_until(&p, |_| rx
            .recv_timeout(Duration::from_millis(1))
            .unwrap()
            .is_some()));
        p.shutdown().unwrap();
    }

    /// A publisher of each offered `f64` as a `Vec3 { x, 0, 0 }` on channel `X`.
    fn x_publisher(config: PublisherConfig) -> LcmPublisher<f64> {
        LcmPublisher::spawn(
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
        .unwrap()
    }

    #[test]
    fn the_log_keeps_every_message_while_the_network_refuses_sends() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("down.lcmlog");
        let config = PublisherConfig {
            // Port 0 is refused by Linux with EINVAL: every send fails for real.
            url: Some(LcmUrl {
                group: SocketAddrV4::new(Ipv4Addr::new(239, 255, 76, 67), 0),
                ttl: 0,
                recv_buf_size: None,
            }),
            capacity: 64,
            log_path: Some(path.clone()),
        };
        let publisher = x_publisher(config);
        for i in 0..20 {
            publisher.offer(&f64::from(i));
        }
        let stats = publisher.shutdown().unwrap();
        assert_eq!(stats.queue.dropped, 0);
        assert!(stats.errors >= 20, "the sends did fail: {stats:?}");
        let logged: Vec<f64> = EventLogReader::open(&path)
            .unwrap()
            .map(|e| Vec3::decode(&e.unwrap().data).unwrap().x)
            .collect();
        assert_eq!(logged, (0..20).map(f64::from).collect::<Vec<_>>());
    }

    #[test]
    fn logs_every_offered_record_and_counts_drops() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.lcmlog");
        let config = PublisherConfig {
            url: None,
            capacity: 4,
            log_path: Some(path.clone()),
        };
        let publisher = x_publisher(config);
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
