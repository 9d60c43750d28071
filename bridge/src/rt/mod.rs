//! Real-time helpers for the control thread: a drift-free periodic schedule at absolute
//! deadlines, latency statistics, and per-thread CPU accounting.
//!
//! The schedule is sans-IO ([`Schedule`] takes `now` and says how long to wait); [`Ticker`] is
//! the thin layer that reads the monotonic clock and sleeps.

pub mod cpu;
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
        loop {
            let wait = self.schedule.wait(self.now());
            if wait <= 0.0 {
                break;
            }
            if wait > SPIN {
                std::thread::sleep(Duration::from_secs_f64(wait - SPIN));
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
}
