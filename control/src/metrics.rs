//! Safety and efficiency metrics of the closed-loop study, exactly as §IV-E of the paper.
//!
//! - **Safety** (eq. 11): `Safety = (1/n) Σ_i min Dist(H_i, R_i)`, the mean over frames of the
//!   minimum human–robot distance. Higher is safer.
//! - **Efficiency** (eq. 12): `Efficiency = D_RT / ((1/n) Σ_i Dist(R_i, T))`, where `D_RT` is the
//!   mean robot–target distance of a human-free run of the same task. Higher is more efficient;
//!   1 means "as close to the target as without a human".
//! - **Prediction error** (§IV-E.1): the average distance between predicted and true future
//!   positions over the M predicted steps, averaged over frames.
//!
//! Frames are the cell's ticks, which are uniformly spaced in time, so every mean below is also a
//! time average and runs at different control rates stay comparable.
//!
//! Besides the paper's metrics the accumulator reports what a safety engineer asks next: the
//! minimum distance over the trial, the share of time below `d_min`, the safety-controller
//! intervention rate, the number of replans and the task completion time.
//!
//! Only finite distances are scored: a frame without one (no human in view, +∞, or a
//! non-finite glitch) adds to the frame count and the efficiency but not to eq. 11, the
//! minimum or the share below `d_min`, so one bad value cannot poison the mean. The distance
//! is the one to the *measured* human; the safety controller's stale-tracking margin is kept
//! apart ([`TrialMetrics::max_margin`], [`TrialMetrics::min_distance_with_margin`]), since a
//! margin is what the controller assumed, not where the human was.

/// Running sums over the frames of one trial. Push one frame per tick with [`push`](Self::push).
#[derive(Debug, Clone, Default)]
pub struct TrialAccumulator {
    frames: u64,
    distance_frames: u64,
    sum_min_distance: f64,
    min_distance: f64,
    max_margin: f64,
    min_with_margin: f64,
    sum_target_distance: f64,
    frames_below_dmin: u64,
    interventions: u64,
    sum_prediction_error: f64,
    sum_sq_prediction_error: f64,
    scored_predictions: u64,
    frames_protective_stop: u64,
    at_min: Option<RobotAtMinimum>,
}

/// What one tick contributes to the metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Minimum distance between the human and the robot surfaces this frame, metres
    /// (`min Dist(H_i, R_i)` of eq. 11), against the measured (or true) human, without any
    /// margin. Use `f64::INFINITY` in human-free runs; a non-finite value is not scored.
    pub min_distance: f64,
    /// The margin the safety controller added around the human this frame (stale tracking,
    /// a distrusted prediction), m, ≥ 0; reported apart from the distance.
    pub margin: f64,
    /// Distance from the robot (flange) to the current task target, metres (`Dist(R_i, T)`).
    pub target_distance: f64,
    /// Whether the safety controller changed the command this frame.
    pub intervened: bool,
    /// Error of a prediction scored this frame (mean over its M steps), metres.
    pub prediction_error: Option<f64>,
    /// What the robot was doing this frame (who moved, when the distance is the trial's
    /// smallest).
    pub robot: RobotAtMinimum,
}

/// What the robot was doing in one frame: recorded for the frame of the trial's smallest
/// distance, so a minimum below zero (contact) says who moved — the robot, commanded to move
/// at that moment, or the human, walking into an arm that was held.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotAtMinimum {
    /// Time of the frame, s (session or trial time).
    pub t: f64,
    /// Largest commanded joint speed, rad/s (0 while held).
    pub commanded_speed: f64,
    /// Largest measured joint speed, rad/s (an arm told to stop still brakes for a moment).
    pub measured_speed: f64,
    /// The arm was held (no motion commanded): a hold for any fault, an operator stop.
    pub held: bool,
    /// The arm was held by the protective stop ([`crate::telemetry::fault::PROTECTIVE_STOP`]).
    pub protective_stop: bool,
}

impl RobotAtMinimum {
    /// Who moved, in words: whether the robot was commanded to move at the minimum.
    pub fn explanation(&self) -> String {
        let why = if self.protective_stop {
            "held by the protective stop"
        } else {
            "held"
        };
        if self.held || self.commanded_speed == 0.0 {
            format!(
                "at t = {:.2} s the robot was {why} (commanded speed 0, measured {:.3} rad/s): \
                 the human moved into it",
                self.t, self.measured_speed
            )
        } else {
            format!(
                "at t = {:.2} s the robot was commanded to move at up to {:.3} rad/s (measured \
                 {:.3} rad/s): the robot moved towards the human",
                self.t, self.commanded_speed, self.measured_speed
            )
        }
    }
}

/// The metrics of one trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialMetrics {
    /// Frames accumulated.
    pub frames: u64,
    /// Frames with a finite distance: those eq. 11, the minimum and the share below `d_min`
    /// are taken over.
    pub distance_frames: u64,
    /// Eq. 11: mean over the frames with a finite distance of the minimum human–robot
    /// distance, metres (+∞ when no frame had one).
    pub safety: f64,
    /// Mean over frames of the robot–target distance, metres (the denominator of eq. 12).
    pub mean_target_distance: f64,
    /// Eq. 12, when a human-free reference `D_RT` was given.
    pub efficiency: Option<f64>,
    /// Mean prediction error over scored frames, metres (`None` without predictions).
    pub prediction_error: Option<f64>,
    /// Standard deviation of the prediction error over the scored frames, metres (the band of
    /// the paper's Fig. 4).
    pub prediction_error_std: Option<f64>,
    /// Smallest human–robot distance of the trial, metres.
    pub min_distance: f64,
    /// Largest margin the safety controller added around the human, m (0 when tracking was
    /// never stale and the prediction never distrusted).
    pub max_margin: f64,
    /// Smallest `distance − margin` of the trial, m: what the safety controller kept from
    /// its worst-case human. Below [`min_distance`](Self::min_distance) only while a margin
    /// was in force; negative means the worst case overlapped the arm, not contact.
    pub min_distance_with_margin: f64,
    /// Share of the frames with a finite distance that were below `d_min`, in [0, 1].
    pub share_below_dmin: f64,
    /// Share of frames in which the safety controller intervened, in [0, 1].
    pub intervention_rate: f64,
    /// Share of frames in a protective stop, in [0, 1] (times the trial's duration: the time
    /// in protective stop).
    pub share_protective_stop: f64,
    /// What the robot was doing in the frame of [`min_distance`](Self::min_distance) (`None`
    /// without frames).
    pub at_min_distance: Option<RobotAtMinimum>,
}

impl TrialAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self {
            min_distance: f64::INFINITY,
            min_with_margin: f64::INFINITY,
            ..Self::default()
        }
    }

    /// Adds one frame. `d_min` is the safety distance the share-below figure is taken against.
    pub fn push(&mut self, frame: Frame, d_min: f64) {
        self.frames += 1;
        let d = frame.min_distance;
        if d.is_finite() {
            self.distance_frames += 1;
            self.sum_min_distance += d;
            if d < self.min_distance || self.at_min.is_none() {
                self.at_min = Some(frame.robot);
            }
            self.min_distance = self.min_distance.min(d);
            if d < d_min {
                self.frames_below_dmin += 1;
            }
            let margin = if frame.margin.is_finite() {
                frame.margin.max(0.0)
            } else {
                0.0
            };
            self.max_margin = self.max_margin.max(margin);
            self.min_with_margin = self.min_with_margin.min(d - margin);
        }
        if frame.robot.protective_stop {
            self.frames_protective_stop += 1;
        }
        self.sum_target_distance += frame.target_distance;
        if frame.intervened {
            self.interventions += 1;
        }
        if let Some(e) = frame.prediction_error.filter(|e| e.is_finite()) {
            self.sum_prediction_error += e;
            self.sum_sq_prediction_error += e * e;
            self.scored_predictions += 1;
        }
    }

    /// The metrics so far. `d_rt` is the mean robot–target distance of the human-free run of the
    /// same task (eq. 12's `D_RT`), when known.
    pub fn finish(&self, d_rt: Option<f64>) -> TrialMetrics {
        let n = self.frames.max(1) as f64;
        let n_d = self.distance_frames.max(1) as f64;
        let mean_target_distance = self.sum_target_distance / n;
        TrialMetrics {
            frames: self.frames,
            distance_frames: self.distance_frames,
            safety: if self.distance_frames == 0 {
                f64::INFINITY
            } else {
                self.sum_min_distance / n_d
            },
            mean_target_distance,
            efficiency: d_rt.map(|d| efficiency(d, mean_target_distance)),
            prediction_error: (self.scored_predictions > 0)
                .then(|| self.sum_prediction_error / self.scored_predictions as f64),
            prediction_error_std: (self.scored_predictions > 0).then(|| {
                let n = self.scored_predictions as f64;
                let mean = self.sum_prediction_error / n;
                (self.sum_sq_prediction_error / n - mean * mean)
                    .max(0.0)
                    .sqrt()
            }),
            min_distance: self.min_distance,
            max_margin: self.max_margin,
            min_distance_with_margin: self.min_with_margin,
            share_below_dmin: self.frames_below_dmin as f64 / n_d,
            intervention_rate: self.interventions as f64 / n,
            share_protective_stop: self.frames_protective_stop as f64 / n,
            at_min_distance: self.at_min,
        }
    }
}

/// Eq. 12: `D_RT / mean_target_distance`. A run that sits on its target the whole time
/// (denominator 0) is as efficient as can be measured: it returns `f64::INFINITY` only when the
/// reference is positive, and 1 when both are 0.
pub fn efficiency(d_rt: f64, mean_target_distance: f64) -> f64 {
    if mean_target_distance > 0.0 {
        d_rt / mean_target_distance
    } else if d_rt > 0.0 {
        f64::INFINITY
    } else {
        1.0
    }
}

/// Mean and variance of a set of per-trial values, as the paper's tables report them.
///
/// The variance is the unbiased sample variance (divides by n − 1), the usual choice for a
/// table of independent trials; with one value it is 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanVar {
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample variance (n − 1).
    pub variance: f64,
    /// Number of values.
    pub n: usize,
}

impl MeanVar {
    /// Mean and sample variance of `values` (NaN for an empty set).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                variance: f64::NAN,
                n,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let variance = if n > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Self { mean, variance, n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(d: f64, t: f64, intervened: bool, e: Option<f64>) -> Frame {
        Frame {
            min_distance: d,
            margin: 0.0,
            target_distance: t,
            intervened,
            prediction_error: e,
            robot: RobotAtMinimum::default(),
        }
    }

    #[test]
    fn hand_computed_trial() {
        // Four frames: distances 0.5, 0.2, 0.1, 0.4 → safety 0.3, min 0.1;
        // target distances 0.2, 0.4, 0.6, 0.8 → mean 0.5; D_RT 0.25 → efficiency 0.5;
        // below d_min = 0.25: frames 2 and 3 → 0.5; interventions 1 of 4 → 0.25;
        // prediction errors 0.1 and 0.3 (two scored) → 0.2.
        let mut acc = TrialAccumulator::new();
        acc.push(frame(0.5, 0.2, false, None), 0.25);
        acc.push(frame(0.2, 0.4, true, Some(0.1)), 0.25);
        acc.push(frame(0.1, 0.6, false, Some(0.3)), 0.25);
        acc.push(frame(0.4, 0.8, false, Some(f64::NAN)), 0.25);
        let m = acc.finish(Some(0.25));
        assert_eq!(m.frames, 4);
        assert!((m.safety - 0.3).abs() < 1e-12);
        assert!((m.mean_target_distance - 0.5).abs() < 1e-12);
        assert!((m.efficiency.unwrap() - 0.5).abs() < 1e-12);
        assert!((m.prediction_error.unwrap() - 0.2).abs() < 1e-12);
        assert!((m.prediction_error_std.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(m.min_distance, 0.1);
        assert_eq!(m.share_below_dmin, 0.5);
        assert_eq!(m.intervention_rate, 0.25);
        assert_eq!(m.share_protective_stop, 0.0);
    }

    #[test]
    fn the_minimum_says_who_moved() {
        let at = |t: f64, commanded: f64, stop: bool| RobotAtMinimum {
            t,
            commanded_speed: commanded,
            measured_speed: commanded,
            held: stop,
            protective_stop: stop,
        };
        let mut acc = TrialAccumulator::new();
        let mut f = frame(0.3, 0.0, false, None);
        f.robot = at(1.0, 0.8, false);
        acc.push(f, 0.15);
        f.min_distance = -0.1;
        f.robot = at(2.0, 0.0, true);
        acc.push(f, 0.15);
        f.min_distance = 0.0;
        f.robot = at(3.0, 0.0, true);
        acc.push(f, 0.15);
        let m = acc.finish(None);
        let why = m.at_min_distance.unwrap();
        assert_eq!(why.t, 2.0);
        assert!(
            why.explanation().contains("held by the protective stop")
                && why.explanation().contains("the human moved into it"),
            "{}",
            why.explanation()
        );
        assert!((m.share_protective_stop - 2.0 / 3.0).abs() < 1e-12);
        assert!(
            at(1.0, 0.8, false)
                .explanation()
                .contains("the robot moved")
        );
    }

    #[test]
    fn efficiency_of_human_free_run_is_one() {
        assert_eq!(efficiency(0.37, 0.37), 1.0);
        assert_eq!(efficiency(0.0, 0.0), 1.0);
        assert_eq!(efficiency(0.2, 0.0), f64::INFINITY);
    }

    #[test]
    fn mean_and_sample_variance() {
        let mv = MeanVar::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(mv.mean, 2.5);
        assert!((mv.variance - 5.0 / 3.0).abs() < 1e-12);
        assert_eq!(MeanVar::of(&[7.0]).variance, 0.0);
        assert!(MeanVar::of(&[]).mean.is_nan());
    }

    #[test]
    fn a_glitch_is_not_scored_and_the_margin_is_apart() {
        let mut acc = TrialAccumulator::new();
        let mut f = frame(0.5, 0.2, false, None);
        acc.push(f, 0.15);
        f.min_distance = f64::NAN;
        acc.push(f, 0.15);
        f.min_distance = 0.3;
        f.margin = 0.8;
        acc.push(f, 0.15);
        let m = acc.finish(None);
        assert_eq!((m.frames, m.distance_frames), (3, 2));
        assert!((m.safety - 0.4).abs() < 1e-12, "{}", m.safety);
        assert_eq!(m.min_distance, 0.3);
        assert_eq!(m.max_margin, 0.8);
        assert!((m.min_distance_with_margin - (-0.5)).abs() < 1e-12);
        // A human-free trial: no finite distance, no share below d_min.
        let mut free = TrialAccumulator::new();
        free.push(frame(f64::INFINITY, 0.1, false, None), 0.15);
        let m = free.finish(None);
        assert_eq!(
            (m.safety, m.min_distance, m.share_below_dmin),
            (f64::INFINITY, f64::INFINITY, 0.0)
        );
    }
}
