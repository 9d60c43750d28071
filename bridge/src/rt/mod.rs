//! Real-time helpers for the control thread: a drift-free periodic schedule at absolute
//! deadlines, latency statistics, and per-thread CPU accounting.
//!
//! The schedule is sans-IO ([`Schedule`] takes `now` and says how long to wait); [`Ticker`] is
//! the thin layer that reads the monotonic clock and sleeps (parks, so an event such as a fresh
//! controller state can start a tick between deadlines).

pub mod cpu;
pub mod realtime;
pub mod stats;

use std::time::{Duration, Instant};

/// What the schedule says about one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Tick index since start (skipped ticks are counted, so index × period is the schedule time).
    pub index: u64,
    /// Scheduled start of this tick, seconds since the schedule started.
    pub scheduled: f64,
    /// How late the tick started against its deadline, seconds (≥ 0).
    pub jitter: f64,
    /// Ticks skipped because the previous one overran (their deadlines had passed).
    pub skipped: u64,
    /// What started the tick.
    pub trigger: Trigger,
}

/// What started a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trigger {
    /// Its deadline came.
    Deadline,
    /// An event between deadlines (a fresh controller state): the tick runs at once so the
    /// state's command leaves without waiting up to a period; the deadlines stay where they were.
    Event,
}

/// Periodic absolute deadlines: tick k is due at `k · period` after start. A late tick does not
/// shift the later ones (no drift); a tick that overruns by whole periods skips the missed
/// deadlines instead of running a burst to catch up, and counts them.
#[derive(Debug, Clone)]
pub struct Schedule {
    period: f64,
    next: u64,
    misses: u64,
}

impl Schedule {
    /// A schedule with the given period in seconds (must be > 0).
    pub fn new(period: f64) -> Self {
        assert!(period > 0.0, "period must be positive");
        Self {
            period,
            next: 0,
            misses: 0,
        }
    }

    /// The period, seconds.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Deadline misses so far (ticks that started more than one period late, or were skipped).
    pub fn misses(&self) -> u64 {
        self.misses
    }

    /// How long to wait from `now` (seconds since start) until the next tick is due; zero when
    /// it is due already.
    pub fn wait(&self, now: f64) -> f64 {
        (self.next as f64 * self.period - now).max(0.0)
    }

    /// Starts the next tick at `now` (call when [`wait`](Self::wait) reached zero).
    pub fn begin(&mut self, now: f64) -> Tick {
        let due = self.next as f64 * self.period;
        let late = (now - due).max(0.0);
        // Deadlines that passed entirely while we were late are skipped.
        let skipped = (late / self.period).floor() as u64;
        if skipped > 0 {
            self.misses += skipped;
        }
        let index = self.next + skipped;
        let scheduled = index as f64 * self.period;
        self.next = index + 1;
        Tick {
            index,
            scheduled,
            jitter: now - scheduled,
            skipped,
            trigger: Trigger::Deadline,
        }
    }

    /// Starts an extra tick at `now` for an event between deadlines. It does not move the
    /// schedule: the next deadline tick is still due at its time. Its index is the last
    /// deadline tick's, its `scheduled` time is `now` and its jitter zero.
    pub fn begin_event(&mut self, now: f64) -> Tick {
        Tick {
            index: self.next.saturating_sub(1),
            scheduled: now,
            jitter: 0.0,
            skipped: 0,
            trigger: Trigger::Event,
        }
    }
}

/// A [`Schedule`] on the monotonic clock. The last 200 µs before a deadline are spun rather than
/// slept, since Linux wakes a sleeping thread 50–100 µs late on a busy machine.
#[derive(Debug)]
pub struct Ticker {
    start: Instant,
    schedule: Schedule,
}

/// Spin instead of sleeping for this long before a deadline.
const SPIN: f64 = 200e-6;

impl Ticker {
    /// A ticker whose tick 0 is due now.
    pub fn new(period: Duration) -> Self {
        Self {
            start: Instant::now(),
            schedule: Schedule::new(period.as_secs_f64()),
        }
    }

    /// Seconds since the ticker started.
    pub fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The instant the ticker started.
    pub fn start(&self) -> Instant {
        self.start
    }

    /// Blocks until the next deadline and starts that tick.
    pub fn wait_next(&mut self) -> Tick {
        self.wait_next_or(|| false)
    }

    /// Blocks until the next deadline or until `event()` turns true, whichever is first, and
    /// starts that tick. The thread parks between checks, so whoever makes `event()` true
    /// should [`unpark`](std::thread::Thread::unpark) it (the FANUC client's state thread does,
    /// see `FanucClient::wake_on_state`); without a wake the event is still seen within a
    /// spin or park slice. An event less than the spin window (200 µs) before a deadline is
    /// left to that deadline's tick, which comes sooner than a wake-up would.
    pub fn wait_next_or(&mut self, mut event: impl FnMut() -> bool) -> Tick {
        loop {
            let now = self.now();
            let wait = self.schedule.wait(now);
            if wait <= 0.0 {
                break;
            }
            if wait > SPIN {
                if event() {
                    return self.schedule.begin_event(now);
                }
                std::thread::park_timeout(Duration::from_secs_f64(wait - SPIN));
            } else {
                std::hint::spin_loop();
            }
        }
        let now = self.now();
        self.schedule.begin(now)
    }

    /// Deadline misses so far.
    pub fn misses(&self) -> u64 {
        self.schedule.misses()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_time_ticks_have_no_drift() {
        let mut s = Schedule::new(0.004);
        for k in 0..1000u64 {
            let due = k as f64 * 0.004;
            assert!(s.wait(due - 0.001) > 0.0);
            let t = s.begin(due + 0.0001);
            assert_eq!(t.index, k);
            assert!((t.jitter - 0.0001).abs() < 1e-9);
        }
        assert_eq!(s.misses(), 0);
    }

    #[test]
    fn overrun_skips_passed_deadlines_and_counts_them() {
        let mut s = Schedule::new(0.01);
        s.begin(0.0);
        // Tick 1 is due at 0.01 but we only get there at 0.035: ticks 1 and 2 are gone.
        let t = s.begin(0.035);
        assert_eq!((t.index, t.skipped), (3, 2));
        assert!((t.jitter - 0.005).abs() < 1e-9);
        assert_eq!(s.misses(), 2);
        assert!((s.wait(0.035) - 0.005).abs() < 1e-9);
    }

    #[test]
    fn event_ticks_do_not_move_the_deadlines() {
        let mut s = Schedule::new(0.004);
        s.begin(0.0);
        let e = s.begin_event(0.0013);
        assert_eq!((e.index, e.trigger, e.jitter), (0, Trigger::Event, 0.0));
        assert_eq!(e.scheduled, 0.0013);
        assert!((s.wait(0.0013) - 0.0027).abs() < 1e-12);
        let t = s.begin(0.004);
        assert_eq!((t.index, t.trigger), (1, Trigger::Deadline));
        assert_eq!(s.misses(), 0);
    }

    #[test]
    fn ticker_wakes_for_an_event_between_deadlines() {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, Ordering};
        let mut ticker = Ticker::new(Duration::from_secs(2));
        assert_eq!(ticker.wait_next().trigger, Trigger::Deadline);
        let flag = Arc::new(AtomicBool::new(false));
        let waker = {
            let flag = Arc::clone(&flag);
            let me = std::thread::current();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(5));
                flag.store(true, Ordering::Release);
                me.unpark();
            })
        };
        let t = ticker.wait_next_or(|| flag.load(Ordering::Acquire));
        waker.join().unwrap();
        // Woken by the event, not by the deadline 2 s after the start.
        assert_eq!((t.index, t.trigger), (0, Trigger::Event));
        assert!(t.scheduled < 2.0 - SPIN, "{t:?}");
    }
}
