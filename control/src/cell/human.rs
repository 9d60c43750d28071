//! The cell's human gate: which observations are accepted (finite, in capture order), the
//! filtered wrist and its velocity, whether tracking is stale or lost, whether the prediction
//! may be used, and the current and predicted human states the safety controller and the
//! planner see (with the stale-tracking and uncertainty margins).

use nalgebra::Vector3;

use crate::predict::PredictorKind;
use crate::ssa::{HumanState, MAX_HUMAN_STATES};
use crate::telemetry::{MAX_PREDICTION_STEPS, fault};

use super::{Cell, HumanObservation};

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
        if self.cfg.require_human || self.last_obs.is_some() {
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
            let current = HumanState {
                wrist: obs.wrist,
                wrist_velocity: self.velocity,
                elbow: obs.elbow,
                elbow_velocity: self.velocity,
                margin,
                time_ahead: 0.0,
            };
            humans[0] = current;
            occupancy[0] = (obs.t_capture, current);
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

    pub(super) fn observe_human(&mut self, obs: &HumanObservation) {
        let h = &mut self.telemetry.human;
        let finite = obs.wrist.iter().all(|v| v.is_finite())
            && obs.t_capture.is_finite()
            && obs.elbow.is_none_or(|e| e.iter().all(|v| v.is_finite()));
        let in_order = self.last_obs.is_none_or(|o| obs.t_capture > o.t_capture);
        if !finite || !in_order {
            h.rejected += 1;
            return;
        }
        h.observations += 1;
        h.tracked = true;
        h.wrist_raw = obs.wrist;
        h.elbow = obs.elbow;
        h.action = obs.action;
        self.last_obs = Some(*obs);
        let outcome = self.predictor.observe(obs.t_capture, obs.wrist, obs.action);
        if outcome == crate::predict::ObserveOutcome::Rejected {
            h.rejected += 1;
            return;
        }
        let filtered = self.predictor.filtered();
        h.wrist_filtered = filtered;
        if let Some(f) = filtered {
            // Velocity from consecutive filtered samples; reset across gaps.
            let period = self.cfg.predict.sample_period;
            self.velocity = match self.last_filtered {
                Some((tp, fp)) if obs.t_capture - tp < 1.5 * period => {
                    (f - fp) / (obs.t_capture - tp)
                }
                _ => Vector3::zeros(),
            };
            self.last_filtered = Some((obs.t_capture, f));
            h.velocity = self.velocity;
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
