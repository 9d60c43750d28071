//! Receives the human's wrist and action label from an external tracker on
//! [`channel::HUMAN_INPUT`] and hands them to the control loop through a bounded queue, which
//! the loop polls without blocking.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serocs_lcm_types::LcmType;
use serocs_lcm_types::serocs::HumanInput;

use super::telemetry::{HumanSample, channel};
use super::transport::{LcmReceiver, ReceiveStats};
use super::url::LcmUrl;
use crate::queue::{DropOldest, QueueStats};

/// Counters of the subscriber.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// Samples accepted.
    pub samples: u64,
    /// Messages on the input channel that failed to decode (wrong fingerprint, truncated, …)
    /// or held non-finite coordinates.
    pub rejected: u64,
    /// Messages on other channels, ignored.
    pub other_channels: u64,
    /// The queue to the control loop (drops when the loop polls too rarely).
    pub queue: QueueStats,
    /// Transport counters (malformed datagrams, self-test, reassembly) at the last update.
    pub transport: ReceiveStats,
}

#[derive(Default)]
struct Counters {
    samples: AtomicU64,
    rejected: AtomicU64,
    other: AtomicU64,
    transport: std::sync::Mutex<ReceiveStats>,
}

/// A thread receiving `serocs.human_input_t` samples.
pub struct HumanInputSubscriber {
    queue: DropOldest<HumanSample>,
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl HumanInputSubscriber {
    /// Joins `url`'s group and starts the thread, listening on [`channel::HUMAN_INPUT`].
    /// `capacity` bounds the samples waiting for the loop; `origin_utime` is the Unix time in
    /// µs of cell time 0 (see [`HumanSample`]).
    pub fn spawn(url: &LcmUrl, capacity: usize, origin_utime: i64) -> io::Result<Self> {
        Self::spawn_on(url, channel::HUMAN_INPUT, capacity, origin_utime)
    }

    /// [`spawn`](Self::spawn) listening on `input_channel` (`human.channel` of the
    /// configuration) instead of [`channel::HUMAN_INPUT`].
    pub fn spawn_on(
        url: &LcmUrl,
        input_channel: &str,
        capacity: usize,
        origin_utime: i64,
    ) -> io::Result<Self> {
        let input_channel = input_channel.to_string();
        let mut rx = LcmReceiver::new(url)?;
        let queue = DropOldest::new(capacity);
        let counters = Arc::new(Counters::default());
        let stop = Arc::new(AtomicBool::new(false));
        let (q, c, s) = (queue.clone(), Arc::clone(&counters), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("lcm-human-input".into())
            .spawn(move || {
                while !s.load(Ordering::Relaxed) {
                    let got = rx.recv_timeout(Duration::from_millis(50));
                    if let Ok(mut t) = c.transport.lock() {
                        *t = rx.stats();
                    }
                    let Ok(Some(msg)) = got else { continue };
                    if msg.channel != input_channel {
                        c.other.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    match HumanInput::decode(&msg.payload)
                        .ok()
                        .and_then(|m| HumanSample::from_message(&m, origin_utime).ok())
                    {
                        Some(sample) => {
                            c.samples.fetch_add(1, Ordering::Relaxed);
                            q.push(sample);
                        }
                        None => {
                            c.rejected.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            })?;
        Ok(Self {
            queue,
            counters,
            stop,
            thread: Some(thread),
        })
    }

    /// The oldest waiting sample, without blocking.
    pub fn try_recv(&self) -> Option<HumanSample> {
        self.queue.try_pop()
    }

    /// The oldest waiting sample, waiting at most `timeout` (for tools and tests, not the loop).
    pub fn recv_timeout(&self, timeout: Duration) -> Option<HumanSample> {
        self.queue.pop_timeout(timeout)
    }

    /// The counters.
    pub fn stats(&self) -> SubscriberStats {
        SubscriberStats {
            samples: self.counters.samples.load(Ordering::Relaxed),
            rejected: self.counters.rejected.load(Ordering::Relaxed),
            other_channels: self.counters.other.load(Ordering::Relaxed),
            queue: self.queue.stats(),
            transport: self
                .counters
                .transport
                .lock()
                .map(|t| *t)
                .unwrap_or_default(),
        }
    }
}

impl Drop for HumanInputSubscriber {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
