//! Receives the human's wrist and action label from an external tracker on
//! [`channel::HUMAN_INPUT`] and hands them to the control loop through a bounded queue, which
//! the loop polls without blocking. Each sample keeps the instant it was received, so the loop
//! can place the tracker's `utime` on its own clock (`crate::human_clock`), and every refused
//! message is counted by reason and logged at most once per reason per second.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serocs_control::telemetry::RejectReason;
use serocs_lcm_types::serocs::HumanInput;
use serocs_lcm_types::{DecodeError, LcmType};

use crate::log_limit::Throttles;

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
    /// or held non-finite coordinates (the sum of the three counts below).
    pub rejected: u64,
    /// Messages on the input channel that did not decode as `human_input_t` (truncated,
    /// negative length, bytes left over), plus datagrams on the group that did not parse as
    /// LCM at all (their channel is unknown, so they may have been meant for another).
    pub malformed: u64,
    /// Messages on the input channel with another type's fingerprint (a tracker built against
    /// another version of `human_input_t`).
    pub fingerprint: u64,
    /// Messages whose wrist or elbow holds NaN or infinity.
    pub non_finite: u64,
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
    malformed: AtomicU64,
    fingerprint: AtomicU64,
    non_finite: AtomicU64,
    other: AtomicU64,
    transport: std::sync::Mutex<ReceiveStats>,
}

/// A sample with when it was received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivedSample {
    /// The sample.
    pub sample: HumanSample,
    /// When the subscriber thread decoded it.
    pub received: Instant,
    /// This machine's Unix time at `received` minus the sample's `utime`, s: its age then,
    /// as far as the tracker's clock agrees with ours (`crate::human_clock`).
    pub age_at_receipt: f64,
}

/// A thread receiving `serocs.human_input_t` samples.
pub struct HumanInputSubscriber {
    queue: DropOldest<ReceivedSample>,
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
                let mut throttles = Throttles::<{ RejectReason::COUNT }>::default();
                let mut malformed_seen = 0;
                while !s.load(Ordering::Relaxed) {
                    let got = rx.recv_timeout(Duration::from_millis(50));
                    // Both clocks are read together, before anything that may be preempted:
                    // the capture time is `received − (now_us − utime)`, so a delay between
                    // the two reads shifts it earlier by that delay; at 1 kHz a 1 ms shift
                    // put a sample before its predecessor (rejected as out of order).
                    let received = Instant::now();
                    let now_us = std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(0, |d| d.as_micros() as i64);
                    let transport = rx.stats();
                    if let Ok(mut t) = c.transport.lock() {
                        *t = transport;
                    }
                    if transport.malformed > malformed_seen {
                        let n = transport.malformed - malformed_seen;
                        malformed_seen = transport.malformed;
                        c.malformed.fetch_add(n, Ordering::Relaxed);
                        c.rejected.fetch_add(n, Ordering::Relaxed);
                        warn_rejected(&mut throttles, RejectReason::Malformed, || {
                            format!("{n} datagram(s) on the group do not parse as LCM")
                        });
                    }
                    let Ok(Some(msg)) = got else { continue };
                    if msg.channel != input_channel {
                        c.other.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    let decoded = HumanInput::decode(&msg.payload);
                    let refused = match &decoded {
                        Ok(m) => match HumanSample::from_message(m, origin_utime) {
                            Ok(sample) => {
                                c.samples.fetch_add(1, Ordering::Relaxed);
                                q.push(ReceivedSample {
                                    sample,
                                    received,
                                    age_at_receipt: now_us.saturating_sub(m.utime) as f64 * 1e-6,
                                });
                                continue;
                            }
                            Err(e) => (RejectReason::NonFinite, e.to_string()),
                        },
                        Err(e @ DecodeError::WrongFingerprint { .. }) => {
                            (RejectReason::Fingerprint, e.to_string())
                        }
                        Err(e) => (RejectReason::Malformed, e.to_string()),
                    };
                    let counter = match refused.0 {
                        RejectReason::Fingerprint => &c.fingerprint,
                        RejectReason::NonFinite => &c.non_finite,
                        _ => &c.malformed,
                    };
                    counter.fetch_add(1, Ordering::Relaxed);
                    c.rejected.fetch_add(1, Ordering::Relaxed);
                    warn_rejected(&mut throttles, refused.0, || {
                        format!(
                            "{} on {input_channel}: {}",
                            HumanInput::TYPE_NAME,
                            refused.1
                        )
                    });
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
        self.try_recv_received().map(|r| r.sample)
    }

    /// The oldest waiting sample with when it was received, without blocking.
    pub fn try_recv_received(&self) -> Option<ReceivedSample> {
        self.queue.try_pop()
    }

    /// The oldest waiting sample, waiting at most `timeout` (for tools and tests, not the loop).
    pub fn recv_timeout(&self, timeout: Duration) -> Option<HumanSample> {
        self.queue.pop_timeout(timeout).map(|r| r.sample)
    }

    /// The counters.
    pub fn stats(&self) -> SubscriberStats {
        SubscriberStats {
            samples: self.counters.samples.load(Ordering::Relaxed),
            rejected: self.counters.rejected.load(Ordering::Relaxed),
            malformed: self.counters.malformed.load(Ordering::Relaxed),
            fingerprint: self.counters.fingerprint.load(Ordering::Relaxed),
            non_finite: self.counters.non_finite.load(Ordering::Relaxed),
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

impl SubscriberStats {
    /// The refusals by [`RejectReason`] (index [`RejectReason::index`]), for the telemetry.
    pub fn rejected_by_reason(&self) -> [u64; RejectReason::COUNT] {
        let mut r = [0; RejectReason::COUNT];
        r[RejectReason::Malformed.index()] = self.malformed;
        r[RejectReason::Fingerprint.index()] = self.fingerprint;
        r[RejectReason::NonFinite.index()] = self.non_finite;
        r
    }
}

/// One warning per reason per second (with the count held back since the last).
fn warn_rejected(
    throttles: &mut Throttles<{ RejectReason::COUNT }>,
    reason: RejectReason,
    what: impl FnOnce() -> String,
) {
    if let Some(held_back) = throttles.check(reason.index(), Instant::now()) {
        tracing::warn!(
            reason = reason.name(),
            held_back,
            "human input rejected: {}",
            what()
        );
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
