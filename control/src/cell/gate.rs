//! The plausibility gate in front of the predictor, and the resampling of the accepted
//! observations onto the predictor's own sample period.
//!
//! Why a gate: one absurd but finite sample (a tracker that reports 1e6 m for a lost joint)
//! used to enter the predictor's window and its online adaptation, and the prediction stayed
//! diverged for the rest of the session. Every observation is checked here first, in this
//! order, and the first failed check is its [`RejectReason`]:
//!
//! | check | reason |
//! |---|---|
//! | time, wrist and elbow finite | `non_finite` |
//! | captured no later than the tick time plus [`FUTURE_TOLERANCE_S`] | `future` |
//! | captured no earlier than the tick time minus `human_stale_after` | `stale` |
//! | captured after the newest accepted observation | `out_of_order` |
//! | wrist and elbow inside `[human_workspace_min, human_workspace_max]` | `out_of_bounds` |
//! | distance from the newest accepted wrist ≤ `human_max_speed · Δt + human_jump_tolerance` | `too_fast` |
//!
//! The jump tolerance is the tracker noise between two samples (at 1 kHz, 1.5 cm of noise is
//! 15 m/s over one millisecond): without it a fast tracker would trip the speed check on noise
//! alone. A wrong sample that passed the bounds but not the speed check does not capture the
//! gate: the speed allowance grows with the time since the last accepted sample, so a person
//! who truly is elsewhere is accepted again after at most `distance / human_max_speed`
//! (meanwhile tracking goes stale and then lost, and the robot slows and stops).
//!
//! Why a resampler: the predictor's models work on a fixed step (`predict.sample_period`,
//! 50 ms for the paper's 20 Hz Kinect) and count every sample as one step. A 250 Hz tracker fed
//! sample by sample would make each 4 ms step look like 50 ms. [`Resampler`] hands the
//! predictor one sample per period: a sample that lands within a quarter period of the due
//! time of a slow tracker (at or below the model rate) is used as it is; for a faster tracker
//! the two samples around the due time are interpolated linearly to it.

use nalgebra::Vector3;

use crate::telemetry::RejectReason;

use super::HumanObservation;

/// How far a capture time may lie after the tick time before the sample counts as coming
/// from the future, s: the rounding of stamps (ROS nanoseconds, LCM microseconds) and of the
/// driver's clock conversion. The driver corrects a tracker clock that runs ahead (bounded,
/// `human.max_clock_lead_s` of `serocs run`) before the samples get here.
pub const FUTURE_TOLERANCE_S: f64 = 0.002;

/// The limits of the gate (from [`super::CellConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct GateLimits {
    /// Workspace box corners, `base_link`, m.
    pub(super) min: Vector3<f64>,
    pub(super) max: Vector3<f64>,
    /// The human's largest plausible wrist speed, m/s.
    pub(super) max_speed: f64,
    /// Noise allowance on top of `max_speed · Δt`, m.
    pub(super) jump_tolerance: f64,
    /// Older samples are stale, s.
    pub(super) stale_after: f64,
}

/// The first check `obs` fails at tick time `now`, given the newest accepted observation.
pub(super) fn check(
    obs: &HumanObservation,
    now: f64,
    newest: Option<&HumanObservation>,
    limits: &GateLimits,
) -> Result<(), RejectReason> {
    let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
    if !obs.t_capture.is_finite() || !finite(&obs.wrist) || !obs.elbow.is_none_or(|e| finite(&e)) {
        return Err(RejectReason::NonFinite);
    }
    if obs.t_capture > now + FUTURE_TOLERANCE_S {
        return Err(RejectReason::Future);
    }
    if now - obs.t_capture > limits.stale_after {
        return Err(RejectReason::Stale);
    }
    if newest.is_some_and(|n| obs.t_capture <= n.t_capture) {
        return Err(RejectReason::OutOfOrder);
    }
    let inside = |p: &Vector3<f64>| {
        p.iter()
            .zip(limits.min.iter().zip(limits.max.iter()))
            .all(|(v, (lo, hi))| lo <= v && v <= hi)
    };
    if !inside(&obs.wrist) || !obs.elbow.is_none_or(|e| inside(&e)) {
        return Err(RejectReason::OutOfBounds);
    }
    if let Some(n) = newest {
        let dt = obs.t_capture - n.t_capture;
        if (obs.wrist - n.wrist).norm() > limits.max_speed * dt + limits.jump_tolerance {
            return Err(RejectReason::TooFast);
        }
    }
    Ok(())
}

/// Hands the predictor one observation per sample period (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Resampler {
    period: f64,
    /// Time of the last observation handed to the predictor.
    fed: Option<f64>,
    /// The last accepted observation, handed on or not.
    prev: Option<HumanObservation>,
}

impl Resampler {
    /// A resampler onto `period` (s, > 0).
    pub(super) fn new(period: f64) -> Self {
        Self {
            period,
            fed: None,
            prev: None,
        }
    }

    /// Forgets the grid (the predictor's window restarted).
    pub(super) fn reset(&mut self) {
        self.fed = None;
        self.prev = None;
    }

    /// Takes the next accepted observation (capture times increasing); returns the one the
    /// predictor is to see now, if any.
    pub(super) fn push(&mut self, obs: &HumanObservation) -> Option<HumanObservation> {
        let prev = self.prev.replace(*obs);
        let Some(fed) = self.fed else {
            self.fed = Some(obs.t_capture);
            return Some(*obs);
        };
        let p = self.period;
        let due = fed + p;
        let t = obs.t_capture;
        let out = if t < due - 0.25 * p {
            None
        } else if t < due {
            // Early by less than a quarter period: a slow tracker's jitter (feed it now), or a
            // fast tracker whose next sample will straddle the due time (wait for it).
            let slow = prev.is_none_or(|q| t - q.t_capture > 0.5 * p);
            slow.then_some(*obs)
        } else {
            match prev {
                // A fast tracker: interpolate the pair around the due time onto it.
                Some(q) if q.t_capture < due && t - q.t_capture <= p => {
                    let f = (due - q.t_capture) / (t - q.t_capture);
                    let lerp = |a: Vector3<f64>, b: Vector3<f64>| a + (b - a) * f;
                    Some(HumanObservation {
                        t_capture: due,
                        wrist: lerp(q.wrist, obs.wrist),
                        elbow: match (q.elbow, obs.elbow) {
                            (Some(a), Some(b)) => Some(lerp(a, b)),
                            _ => obs.elbow,
                        },
                        action: obs.action,
                    })
                }
                // A slow tracker's late frame, or a gap: as it is.
                _ => Some(*obs),
            }
        };
        if let Some(o) = &out {
            self.fed = Some(o.t_capture);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(t: f64, wrist: [f64; 3]) -> HumanObservation {
        HumanObservation {
            t_capture: t,
            wrist: Vector3::from(wrist),
            elbow: None,
            action: 1,
        }
    }

    fn limits() -> GateLimits {
        GateLimits {
            min: Vector3::new(-2.0, -2.0, -1.5),
            max: Vector3::new(3.0, 2.0, 2.5),
            max_speed: 3.0,
            jump_tolerance: 0.05,
            stale_after: 0.25,
        }
    }

    #[test]
    fn each_check_names_its_reason() {
        let l = limits();
        let last = obs(1.0, [0.9, -0.2, 0.1]);
        let now = 1.02;
        let c = |o: HumanObservation| check(&o, now, Some(&last), &l);
        assert_eq!(c(obs(1.01, [0.92, -0.2, 0.1])), Ok(()));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(c(obs(1.01, [bad, 0.0, 0.0])), Err(RejectReason::NonFinite));
            assert_eq!(c(obs(bad, [0.9, -0.2, 0.1])), Err(RejectReason::NonFinite));
        }
        let mut e = obs(1.01, [0.9, -0.2, 0.1]);
        e.elbow = Some(Vector3::new(0.0, f64::NAN, 0.0));
        assert_eq!(c(e), Err(RejectReason::NonFinite));
        e.elbow = Some(Vector3::new(0.0, 9.0, 0.0));
        assert_eq!(c(e), Err(RejectReason::OutOfBounds));
        assert_eq!(c(obs(1.03, [0.9, -0.2, 0.1])), Err(RejectReason::Future));
        assert_eq!(c(obs(1.021, [0.9, -0.2, 0.1])), Ok(()), "stamp rounding");
        assert_eq!(c(obs(0.7, [0.9, -0.2, 0.1])), Err(RejectReason::Stale));
        assert_eq!(c(obs(1.0, [0.9, -0.2, 0.1])), Err(RejectReason::OutOfOrder));
        for far in [1e6, 1e300, -1e6] {
            assert_eq!(
                c(obs(1.01, [far, 0.0, 0.0])),
                Err(RejectReason::OutOfBounds)
            );
        }
        // A 9 m jump inside a (large) box is too fast; 3 m/s over 10 ms plus the noise is not.
        let wide = GateLimits {
            min: Vector3::repeat(-20.0),
            max: Vector3::repeat(20.0),
            ..l
        };
        let jump = obs(1.01, [9.9, -0.2, 0.1]);
        assert_eq!(
            check(&jump, now, Some(&last), &wide),
            Err(RejectReason::TooFast)
        );
        assert_eq!(c(obs(1.01, [0.9 + 0.079, -0.2, 0.1])), Ok(()));
        assert_eq!(
            c(obs(1.01, [0.9 + 0.081, -0.2, 0.1])),
            Err(RejectReason::TooFast)
        );
        // The first sample has nothing to be too fast against.
        assert_eq!(check(&jump, now, None, &wide), Ok(()));
    }

    #[test]
    fn a_wrong_anchor_lets_the_true_position_in_after_distance_over_speed() {
        let l = limits();
        let wrong = obs(0.0, [2.9, 1.9, 2.4]);
        let truth = [0.0, -1.0, 0.0];
        let d = (Vector3::from(truth) - wrong.wrist).norm();
        let soon = d / l.max_speed - 0.1;
        assert_eq!(
            check(&obs(soon, truth), soon, Some(&wrong), &l),
            Err(RejectReason::TooFast)
        );
        let later = d / l.max_speed;
        assert_eq!(check(&obs(later, truth), later, Some(&wrong), &l), Ok(()));
    }

    fn run(rate_hz: f64, jitter: impl Fn(usize) -> f64, seconds: f64) -> Vec<HumanObservation> {
        let mut r = Resampler::new(0.05);
        let n = (seconds * rate_hz) as usize;
        // The wrist moves along x at 1 m/s: the fed position tells the fed time.
        (0..n)
            .filter_map(|i| {
                let t = i as f64 / rate_hz + jitter(i);
                r.push(&obs(t, [t, 0.0, 0.0]))
            })
            .collect()
    }

    fn assert_grid(fed: &[HumanObservation], step: f64, tol: f64) {
        for w in fed.windows(2) {
            let dt = w[1].t_capture - w[0].t_capture;
            assert!((dt - step).abs() <= tol, "step {dt} at {}", w[1].t_capture);
            assert!((w[1].wrist.x - w[1].t_capture).abs() < 1e-9, "interpolated");
        }
    }

    #[test]
    fn fast_trackers_are_resampled_onto_the_model_period() {
        for rate in [250.0, 1000.0, 240.0, 125.0, 30.0] {
            let fed = run(rate, |_| 0.0, 2.0);
            assert!(
                (fed.len() as i64 - 40).abs() <= 1,
                "{rate} Hz: {} samples fed in 2 s",
                fed.len()
            );
            assert_grid(&fed, 0.05, 1e-9);
        }
    }

    #[test]
    fn a_tracker_at_the_model_rate_is_fed_every_sample_despite_jitter() {
        let j = |i: usize| if i.is_multiple_of(2) { 0.004 } else { -0.004 };
        let fed = run(20.0, j, 2.0);
        assert_eq!(fed.len(), 40);
        assert_grid(&fed, 0.05, 0.0081);
        // A gap (missed frames) is handed on as it is, for the predictor to restart on.
        let mut r = Resampler::new(0.05);
        assert!(r.push(&obs(0.0, [0.0; 3])).is_some());
        let late = r.push(&obs(0.2, [0.2, 0.0, 0.0])).unwrap();
        assert_eq!(late.t_capture, 0.2);
        r.reset();
        assert_eq!(r.push(&obs(0.21, [0.0; 3])).unwrap().t_capture, 0.21);
    }
}
