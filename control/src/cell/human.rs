//! The cell's human side: which observations are accepted (the plausibility gate,
//! [`super::gate`]), the filtered wrist and its velocity, whether tracking is stale or lost,
//! whether the prediction may be used, and the current and predicted human states the safety
//! controller and the planner see (with the stale-tracking and uncertainty margins).
//!
//! ## Tracker latency
//! Every observation carries its capture time, and everything here is placed in time by it,
//! not by the tick that received it: the age is `now − t_capture`; the prediction made on a
//! sample starts at that sample's capture time, its points lie at `t_capture + (i+1)·step`,
//! and the safety controller sees each at `time_ahead = at − now` (a point whose time has
//! already passed is the prediction of where the human is now, at `time_ahead ≈ 0`). The
//! current state is the newest observation moved on by its filtered velocity over its age
//! (at most `human_stale_after` of it: beyond that the stale margin grows instead), so a
//! tracker 60 ms behind is not taken for a human standing 60 ms in the past.
//!
//! ## Start grace
//! Until the first observation arrives, but at most `human_lost_after` after the cell's first
//! step, the arm holds (a cell that has never seen the human cannot keep its distance from
//! it) without raising `human_lost`: a tracker needs a moment to deliver its first sample, and
//! a fault at every start would teach operators to ignore it. After the grace without a
//! sample, `human_lost` is raised as before.

use nalgebra::Vector3;

use crate::predict::PredictorKind;
use crate::ssa::{HumanState, MAX_HUMAN_STATES};
use crate::telemetry::{MAX_PREDICTION_STEPS, RejectReason, fault};

use super::gate::{self, GateLimits};
use super::{Cell, HumanObservation, STALE_STOP_TIME};
use crate::robot::JointVector;

/// The human as the safety controller and the planner see it this tick.
pub(super) struct HumanView {
    /// Faults of the human side (stale, lost, prediction invalid).
    pub(super) faults: u32,
    /// Margin added around the human, m.
    pub(super) margin: f64,
    /// Tracking is lost: the robot stops.
    pub(super) lost: bool,
    /// The current state, then the predicted ones; `len` are valid.
    pub(super) states: [HumanState; MAX_HUMAN_STATES],
    /// The same states with their absolute times, for the planner.
    pub(super) occupancy: [(f64, HumanState); MAX_HUMAN_STATES],
    /// Valid entries.
    pub(super) len: usize,
}

impl Cell {
    /// The human side of the tick at `t` (see [`HumanView`]).
    pub(super) fn human_view(&self, t: f64) -> HumanView {
        let mut faults = 0;
        let age = self
            .last_obs
            .map(|o| t - o.t_capture)
            .unwrap_or(f64::INFINITY);
        let mut margin = 0.0;
        let mut human_lost = false;
        let in_grace = self.last_obs.is_none()
            && self
                .started_at
                .is_some_and(|s| t - s <= self.cfg.human_lost_after);
        if self.cfg.require_human && in_grace {
            // Start grace (module docs): hold, but no fault yet.
            human_lost = true;
        } else if self.cfg.require_human || self.last_obs.is_some() {
            if age > self.cfg.human_lost_after {
                faults |= fault::HUMAN_LOST;
                human_lost = self.cfg.require_human || self.last_obs.is_some();
            } else if age > self.cfg.human_stale_after {
                faults |= fault::HUMAN_STALE;
                margin += self.cfg.human_speed_bound * (age - self.cfg.human_stale_after);
            }
        }

        // Prediction validity.
        let mut humans = [HumanState::wrist_at(Vector3::zeros()); MAX_HUMAN_STATES];
        let mut n_humans = 0;
        let mut occupancy = [(0.0, HumanState::wrist_at(Vector3::zeros())); MAX_HUMAN_STATES];
        let prediction_ok = self.prediction_usable();
        if self.cfg.predictor != PredictorKind::NoPrediction
            && !prediction_ok
            && self.last_obs.is_some()
            && self.predictor.prediction().is_some()
        {
            faults |= fault::PREDICTION_INVALID;
            margin += self.cfg.invalid_prediction_margin;
        }
        if let Some(obs) = self.last_obs {
            let moved = self.latency_shift(t);
            let current = HumanState {
                wrist: obs.wrist + moved,
                wrist_velocity: self.velocity,
                elbow: obs.elbow.map(|e| e + moved),
                elbow_velocity: self.velocity,
                margin,
                time_ahead: 0.0,
            };
            humans[0] = current;
            occupancy[0] = (t, current);
            n_humans = 1;
            if prediction_ok && let Some(p) = self.predictor.prediction() {
                let step = self.cfg.predict.sample_period;
                let mut prev = obs.wrist;
                for i in 0..p.horizon.min(MAX_HUMAN_STATES - 1) {
                    let at = p.t + (i + 1) as f64 * step;
                    let sigma = if p.has_uncertainty { p.std_dev[i] } else { 0.0 };
                    let state = HumanState {
                        wrist: p.points[i],
                        wrist_velocity: (p.points[i] - prev) / step,
                        elbow: None,
                        elbow_velocity: Vector3::zeros(),
                        margin: margin + self.cfg.uncertainty_sigmas * sigma,
                        time_ahead: (at - t).max(1e-6),
                    };
                    prev = p.points[i];
                    humans[n_humans] = state;
                    occupancy[n_humans] = (at, state);
                    n_humans += 1;
                }
            }
        }

        HumanView {
            faults,
            margin,
            lost: human_lost,
            states: humans,
            occupancy,
            len: n_humans,
        }
    }

    /// The stale-tracking speed bound (docs/faults.md, "Stale tracking: the speed bound"):
    /// the factor in [0, 1] that scales the command `u` at the measured joints `q` so the arm,
    /// told to stop at any later tick, is at rest before the human's worst-case envelope
    /// reaches it. The envelope is the newest accepted observation grown at
    /// `human_max_speed` since its capture; its gap to the arm is `g = d − v_h·age`. Within
    /// [`STALE_STOP_TIME`] plus one step `dt` the arm's fastest surface point covers at most
    /// `v_r·(T + dt)` and the envelope `v_h·(T + dt)`, so the bound is
    /// `v_r ≤ g / (T + dt) − v_h`, and 0 (stop) once that is not positive. `v_r` is bounded
    /// from the joint speeds: `Σ_j |u_j|·ρ_j`, `ρ_j` the farthest capsule surface driven by
    /// joint `j` from its axis origin. Allocates nothing.
    pub(super) fn stale_speed_scale(
        &mut self,
        t: f64,
        q: &JointVector,
        u: &JointVector,
        dt: f64,
    ) -> f64 {
        let Some(obs) = self.last_obs else {
            return 0.0;
        };
        self.model.forward_kinematics(q, &mut self.poses);
        let d = crate::study::true_distance(&self.poses, obs.wrist, obs.elbow, &self.cfg.ssa.radii);
        let v_h = self.cfg.human_max_speed;
        let gap = d - v_h * (t - obs.t_capture).max(0.0);
        let allowed = gap / (STALE_STOP_TIME + dt) - v_h;
        if allowed.is_nan() || allowed <= 0.0 {
            return 0.0;
        }
        let v_r = self.poses.surface_speed_bound(u);
        if v_r <= allowed { 1.0 } else { allowed / v_r }
    }

    /// Latency compensation (module docs): how far the human has moved since the newest
    /// observation, by its filtered velocity over its age (at most `human_stale_after`).
    fn latency_shift(&self, t: f64) -> Vector3<f64> {
        let Some(obs) = self.last_obs else {
            return Vector3::zeros();
        };
        let ahead = (t - obs.t_capture).clamp(0.0, self.cfg.human_stale_after);
        self.velocity * ahead
    }

    /// Where the safety controller takes the wrist to be at `t`: the newest accepted
    /// observation moved on by the tracker latency (module docs); `None` before the first.
    pub fn wrist_at(&self, t: f64) -> Option<Vector3<f64>> {
        self.last_obs.map(|o| o.wrist + self.latency_shift(t))
    }

    pub(super) fn observe_human(&mut self, now: f64, obs: &HumanObservation) {
        let limits = GateLimits {
            min: self.cfg.human_workspace_min.into(),
            max: self.cfg.human_workspace_max.into(),
            max_speed: self.cfg.human_max_speed,
            jump_tolerance: self.cfg.human_jump_tolerance,
            stale_after: self.cfg.human_stale_after,
        };
        if let Err(reason) = gate::check(obs, now, self.last_obs.as_ref(), &limits) {
            self.telemetry.human.count_rejection(reason);
            if matches!(
                reason,
                RejectReason::NonFinite | RejectReason::OutOfBounds | RejectReason::TooFast
            ) {
                // An implausible sample breaks the sequence the window holds: restart it, so
                // the prediction is valid again one window of good samples later.
                self.predictor.reset_window();
                self.resampler.reset();
                self.last_filtered = None;
                self.velocity = Vector3::zeros();
                self.telemetry.human.velocity = self.velocity;
                self.update_prediction_telemetry();
            }
            return;
        }
        let h = &mut self.telemetry.human;
        h.observations += 1;
        h.tracked = true;
        h.wrist_raw = obs.wrist;
        h.elbow = obs.elbow;
        h.action = obs.action;
        h.capture_t = obs.t_capture;
        self.last_obs = Some(*obs);
        let Some(fed) = self.resampler.push(obs) else {
            return;
        };
        let outcome = self.predictor.observe(fed.t_capture, fed.wrist, fed.action);
        if outcome == crate::predict::ObserveOutcome::Rejected {
            // The gate passed it and the resampler keeps time increasing: not reached.
            return;
        }
        let filtered = self.predictor.filtered();
        self.telemetry.human.wrist_filtered = filtered;
        if let Some(f) = filtered {
            // Velocity from consecutive filtered samples; reset across gaps.
            let period = self.cfg.predict.sample_period;
            self.velocity = match self.last_filtered {
                Some((tp, fp)) if fed.t_capture - tp < 1.5 * period => {
                    (f - fp) / (fed.t_capture - tp)
                }
                _ => Vector3::zeros(),
            };
            self.last_filtered = Some((fed.t_capture, f));
            self.telemetry.human.velocity = self.velocity;
            let newest = self.predictor.prediction().map(|p| p.points);
            self.telemetry.prediction.realised_error =
                self.scorer.score(f, self.cfg.predict.future, newest);
        }
        self.update_prediction_telemetry();
    }

    pub(super) fn update_prediction_telemetry(&mut self) {
        let usable = self.prediction_usable();
        let p = &mut self.telemetry.prediction;
        p.step = self.cfg.predict.sample_period;
        match self.predictor.prediction() {
            Some(pred) => {
                let n = pred.horizon.min(MAX_PREDICTION_STEPS);
                p.horizon = n;
                p.points[..n].copy_from_slice(&pred.points[..n]);
                p.std_dev[..n].copy_from_slice(&pred.std_dev[..n]);
                p.has_uncertainty = pred.has_uncertainty;
            }
            None => p.horizon = 0,
        }
        p.valid = usable;
    }

    /// A prediction is used when it exists, is finite and stays within reach of the human.
    pub(super) fn prediction_usable(&self) -> bool {
        let (Some(p), Some(obs)) = (self.predictor.prediction(), self.last_obs) else {
            return false;
        };
        p.points().iter().all(|x| {
            x.iter().all(|v| v.is_finite())
                && (x - obs.wrist).norm() <= self.cfg.prediction_max_jump
        }) && p.std_dev[..p.horizon].iter().all(|s| s.is_finite())
    }
}
