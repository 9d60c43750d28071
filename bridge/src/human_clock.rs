//! From a tracker's clock to the session clock: the capture time of a received human sample.
//!
//! A tracker stamps each sample with its own clock: ROS `header.stamp` (ROS time: Unix time,
//! or `/clock` under `use_sim_time`), LCM `human_input_t.utime` (Unix µs). serocs knows the
//! Unix time of its session's start, so `capture − start` is the capture time on the session
//! clock — when both machines' clocks agree. They agree to a millisecond with NTP or PTP, but
//! a tracker PC without either can be off by seconds, so [`TrackerClock`] also estimates the
//! offset between the two clocks from the samples themselves:
//!
//! * `d = receive − capture` (both on the session clock) is the transport latency plus the
//!   clocks' offset. Its minimum over the last [`OFFSET_WINDOW_S`] (a running minimum in
//!   [`OFFSET_BUCKETS`] fixed buckets, so old samples leave the estimate and nothing
//!   allocates) is the offset plus the smallest latency seen.
//! * A negative minimum is impossible for agreeing clocks (a sample received before it was
//!   captured): the tracker's clock runs ahead, by at least `−min d`. That lead is subtracted
//!   from every capture time, but at most `max_lead` (`human.max_clock_lead_s`): a tracker
//!   further ahead is not silently trusted; its samples stay in the future and the session
//!   rejects them as `future`, counted, until its clock is fixed.
//! * A positive minimum cannot be told apart from real latency, so it is *not* corrected: a
//!   tracker whose clock lags shows a larger age (the conservative side: the stale margin
//!   grows, and beyond `human_stale_after` the samples are rejected as `stale`).

/// Length of the window of the running minimum, s.
pub const OFFSET_WINDOW_S: f64 = 2.0;
/// Buckets of the running minimum (each `OFFSET_WINDOW_S / OFFSET_BUCKETS` long).
pub const OFFSET_BUCKETS: usize = 8;

/// The clock offset estimator and capture-time mapping of one tracker (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerClock {
    max_lead: f64,
    /// Minimum of `receive − capture` per bucket, with the bucket's index.
    buckets: [(i64, f64); OFFSET_BUCKETS],
}

impl TrackerClock {
    /// A clock that corrects a tracker lead of at most `max_lead` s (≥ 0).
    pub fn new(max_lead: f64) -> Self {
        Self {
            max_lead: max_lead.max(0.0),
            buckets: [(i64::MIN, f64::INFINITY); OFFSET_BUCKETS],
        }
    }

    /// The session-clock capture time of a sample the tracker stamped `capture` (already
    /// converted to the session clock by the start's Unix time) and serocs received at
    /// `receive` (session clock). Non-finite input is passed through for the gate to reject.
    pub fn map(&mut self, capture: f64, receive: f64) -> f64 {
        if !(capture.is_finite() && receive.is_finite()) {
            return capture;
        }
        let width = OFFSET_WINDOW_S / OFFSET_BUCKETS as f64;
        let index = (receive / width).floor() as i64;
        let slot = &mut self.buckets[index.rem_euclid(OFFSET_BUCKETS as i64) as usize];
        let d = receive - capture;
        if slot.0 != index {
            *slot = (index, d);
        } else {
            slot.1 = slot.1.min(d);
        }
        capture - self.lead(index)
    }

    /// The tracker's estimated clock lead being corrected, s, in `[0, max_lead]`, as of the
    /// last [`map`](Self::map).
    pub fn correction(&self) -> f64 {
        let newest = self.buckets.iter().map(|b| b.0).max().unwrap_or(i64::MIN);
        self.lead(newest)
    }

    fn lead(&self, newest: i64) -> f64 {
        let min = self
            .buckets
            .iter()
            .filter(|(i, _)| *i != i64::MIN && newest - *i < OFFSET_BUCKETS as i64)
            .map(|b| b.1)
            .fold(f64::INFINITY, f64::min);
        if min.is_finite() {
            (-min).clamp(0.0, self.max_lead)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agreeing_clocks_are_not_corrected_and_latency_stays_in_the_age() {
        let mut c = TrackerClock::new(0.05);
        for k in 0..1000 {
            let capture = k as f64 * 0.004;
            let receive = capture + 0.003 + 0.002 * ((k % 7) as f64 / 7.0);
            assert_eq!(c.map(capture, receive), capture);
        }
        assert_eq!(c.correction(), 0.0);
    }

    #[test]
    fn a_tracker_clock_ahead_is_corrected_within_the_bound() {
        let mut c = TrackerClock::new(0.05);
        // 30 ms ahead, 2–4 ms transport: every mapped capture precedes its receipt.
        for k in 0..500 {
            let true_capture = k as f64 * 0.004;
            let receive = true_capture + 0.002 + 0.002 * ((k % 5) as f64 / 5.0);
            let mapped = c.map(true_capture + 0.030, receive);
            assert!(
                mapped <= receive + 1e-12,
                "sample {k}: {mapped} after {receive}"
            );
            if k > 10 {
                assert!((mapped - true_capture).abs() <= 0.0025, "sample {k}");
            }
        }
        assert!((c.correction() - 0.028).abs() < 1e-9, "{}", c.correction());
        // 2 s ahead: corrected by 50 ms only; the samples stay in the future for the gate.
        let mut c = TrackerClock::new(0.05);
        let mapped = c.map(12.0, 10.0);
        assert!((mapped - 11.95).abs() < 1e-12);
        assert!(mapped > 10.0 + serocs_control::cell::FUTURE_TOLERANCE_S);
    }

    #[test]
    fn the_estimate_forgets_a_lead_after_the_window() {
        let mut c = TrackerClock::new(0.05);
        c.map(1.02, 1.0); // 20 ms ahead once (e.g. before an NTP step)
        assert!((c.correction() - 0.02).abs() < 1e-12);
        let mut t = 1.0;
        while t < 1.0 + OFFSET_WINDOW_S + 0.3 {
            t += 0.01;
            c.map(t - 0.002, t);
        }
        assert_eq!(c.correction(), 0.0);
        assert!(c.map(f64::NAN, t).is_nan(), "passed through for the gate");
    }
}
