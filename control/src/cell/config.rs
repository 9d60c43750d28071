//! [`CellConfig`]: the cell's tuning beyond the planners' and the predictor's own parameters,
//! and its one set of range checks.

use serde::{Deserialize, Serialize};

use crate::cfs::CfsParams;
use crate::params::{Bound, ParamErrors, Range};
use crate::predict::{PredictConfig, PredictorKind};
use crate::ssa::SsaParams;

/// Tuning of the cell beyond the planners' and the predictor's own parameters.
///
/// The serde form has every field optional (the default below) and refuses unknown keys; the
/// nested parameter structs keep their own serde forms (`[ssa]`, `[cfs]`, `[predict]` tables)
/// and `predictor` is the command-line name (`semi-adaptive`). [`CellConfig::validate`] is the
/// one set of rules; [`Cell::new`](super::Cell::new) applies it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CellConfig {
    /// Nominal control period, s, > 0 (default 1/125).
    pub period: f64,
    /// Which predictor runs.
    #[serde(with = "crate::predict::kind_by_name")]
    pub predictor: PredictorKind,
    /// Predictor parameters (window, horizon, RLS factors).
    pub predict: PredictConfig,
    /// Safety controller parameters.
    pub ssa: SsaParams,
    /// CFS planner parameters.
    pub cfs: CfsParams,
    /// Human–robot distance below which CFS replans, m, ≥ 0 (default 0.35).
    pub replan_distance: f64,
    /// Least time between distance-triggered replans, s, > 0 (default 0.5).
    pub replan_interval: f64,
    /// Proportional gain pulling the command back onto the plan, 1/s, ≥ 0 (default 4).
    pub tracking_gain: f64,
    /// A waypoint is reached when every joint is within this of it, rad, > 0 (default 0.02).
    pub goal_tolerance: f64,
    /// Tracking older than this is stale: the human is held with a growing margin, s, > 0
    /// (default 0.25).
    pub human_stale_after: f64,
    /// Tracking older than this is lost: the robot stops, s, ≥ `human_stale_after` (default
    /// 1.0).
    pub human_lost_after: f64,
    /// Speed bound of the human for the stale-tracking margin, m/s, ≥ 0 (default 1.6, ISO
    /// 13855).
    pub human_speed_bound: f64,
    /// Lower corner of the box a human observation must lie in, `base_link`, m (default
    /// (−2, −2, −1.5): with `human_workspace_max`, 5 m × 4 m × 4 m around the robot's base,
    /// anywhere a person at the cell can put a hand). Outside: rejected `out_of_bounds`.
    pub human_workspace_min: [f64; 3],
    /// Upper corner of that box, `base_link`, m, each > the lower (default (3, 2, 2.5)); every
    /// corner coordinate in ±[`HUMAN_WORKSPACE_LIMIT_M`].
    pub human_workspace_max: [f64; 3],
    /// Fastest plausible wrist motion between two observations, m/s, > 0 (default 3: above a
    /// fast arm reach, about 2 m/s, well below a tracker glitch); faster is rejected
    /// `too_fast`.
    pub human_max_speed: f64,
    /// Tracker noise allowed on top of `human_max_speed · Δt` between two observations, m,
    /// ≥ 0 (default 0.05: a few standard deviations of a Kinect-class tracker's noise).
    pub human_jump_tolerance: f64,
    /// Whether the cell expects a human. Without one (human-free reference runs) missing
    /// tracking is not a fault.
    pub require_human: bool,
    /// A measured state older than this is stale, s, > 0 (default 0.1).
    pub state_stale_after: f64,
    /// A predicted point farther than this from the current wrist marks the prediction as
    /// diverged, m, > 0 (default 1.0).
    pub prediction_max_jump: f64,
    /// Extra margin while the prediction is distrusted, m, ≥ 0 (default 0.05).
    pub invalid_prediction_margin: f64,
    /// Predicted points are inflated by this many standard deviations of their uncertainty,
    /// ≥ 0 (default 2; the paper preset uses 0: no uncertainty margin).
    pub uncertainty_sigmas: f64,
    /// Largest distance between setpoint and measured joints, rad, > 0 (default 0.15).
    pub max_setpoint_lead: f64,
    /// The controller's real speed, a fraction of the URDF velocity limits, (0, 1] (default 1;
    /// FANUC's stock `ros_relay` moves at a fixed 20 %: 0.2). The KAREL driver ignores the
    /// streamed velocity, so the cell must not command more than the arm will do: the SSA's
    /// velocity bound is at most this fraction, and the setpoint leads the measured joints by
    /// at most what the arm covers at this speed in [`SETPOINT_LEAD_TIME`] (and never more
    /// than `max_setpoint_lead`).
    pub speed_override: f64,
    /// Solve CFS replans inside [`Cell::step`](super::Cell::step) (default true: the study's
    /// and the paper's setting). When false the cell hands out
    /// [`PlanRequest`](crate::replan::PlanRequest)s and takes
    /// [`PlanReply`](crate::replan::PlanReply)s
    /// (module [`crate::replan`]), so a driver can plan off the real-time thread.
    pub plan_in_tick: bool,
}

/// How far ahead of the measured arm the setpoint may run, in time at the controller's real
/// speed, s: the measured state is up to one state period old (24 ms on the KAREL driver),
/// and one point is in flight while the next waits for its acknowledgement (about two more
/// state periods); 0.1 s covers that with margin, so the arm is never starved of a target and
/// never handed one far beyond where it can be within that time.
pub const SETPOINT_LEAD_TIME: f64 = 0.1;

/// Allowed `human_stale_after` and `human_lost_after`, s: beyond a minute without a sample
/// the human is not tracked at all, and a threshold that never fires is no fault detection.
pub const FAULT_AFTER_S: Range = Range::new(Bound::Exclusive(0.0), Bound::Inclusive(60.0));

/// Allowed `state_stale_after`, s: the KAREL driver reports every 24 ms; a state a second old
/// is a link that is gone, and the arm must hold rather than be commanded from it.
pub const STATE_STALE_AFTER_S: Range = Range::new(Bound::Exclusive(0.0), Bound::Inclusive(1.0));

/// The largest magnitude of a corner of the human workspace box, m: the box is where a hand
/// at the cell can be; a corner beyond a hundred metres is a typo or a unit error, and would
/// let a tracker glitch (±1e9 m) through the gate as a plausible observation.
pub const HUMAN_WORKSPACE_LIMIT_M: f64 = 100.0;

/// The time the stale-tracking speed bound allows the arm from a stop command to rest, s: the
/// setpoint's lead ([`SETPOINT_LEAD_TIME`]) plus the braking of an LR Mate 200iD/7L joint from
/// full speed (about 0.4 s at 2.5 × its velocity limit per second, the deceleration the
/// simulated controller models). See docs/faults.md, "Stale tracking: the speed bound".
pub const STALE_STOP_TIME: f64 = 0.5;

impl CellConfig {
    /// The setpoint's largest lead per joint, rad: `speed_override × velocity limit ×`
    /// [`SETPOINT_LEAD_TIME`], at most `max_setpoint_lead`.
    pub fn setpoint_lead(&self, velocity_limit: f64) -> f64 {
        (self.speed_override * velocity_limit * SETPOINT_LEAD_TIME).min(self.max_setpoint_lead)
    }
}

impl Default for CellConfig {
    fn default() -> Self {
        Self {
            period: 1.0 / 125.0,
            predictor: PredictorKind::SemiAdaptive,
            predict: PredictConfig::default(),
            ssa: SsaParams::default(),
            cfs: CfsParams::default(),
            replan_distance: 0.35,
            replan_interval: 0.5,
            tracking_gain: 4.0,
            goal_tolerance: 0.02,
            human_stale_after: 0.25,
            human_lost_after: 1.0,
            human_speed_bound: 1.6,
            human_workspace_min: [-2.0, -2.0, -1.5],
            human_workspace_max: [3.0, 2.0, 2.5],
            human_max_speed: 3.0,
            human_jump_tolerance: 0.05,
            require_human: true,
            state_stale_after: 0.1,
            prediction_max_jump: 1.0,
            invalid_prediction_margin: 0.05,
            uncertainty_sigmas: 2.0,
            max_setpoint_lead: 0.15,
            speed_override: 1.0,
            plan_in_tick: true,
        }
    }
}

impl CellConfig {
    /// Checks every field and reports every problem, keyed as in the serde form: the cell's
    /// own keys (`period`, `human_lost_after`) and the nested structs' under their field
    /// (`ssa.d_min`, `cfs.horizon`, `predict.past`).
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check("period", self.period, Range::POSITIVE);
        e.nest("predict", self.predict.validate());
        e.nest("ssa", self.ssa.validate());
        e.nest("cfs", self.cfs.validate());
        for (key, v, range) in [
            ("replan_distance", self.replan_distance, Range::NON_NEGATIVE),
            ("replan_interval", self.replan_interval, Range::POSITIVE),
            ("tracking_gain", self.tracking_gain, Range::NON_NEGATIVE),
            ("goal_tolerance", self.goal_tolerance, Range::POSITIVE),
            ("human_stale_after", self.human_stale_after, FAULT_AFTER_S),
            ("human_lost_after", self.human_lost_after, FAULT_AFTER_S),
            (
                "human_speed_bound",
                self.human_speed_bound,
                Range::NON_NEGATIVE,
            ),
            ("human_max_speed", self.human_max_speed, Range::POSITIVE),
            (
                "human_jump_tolerance",
                self.human_jump_tolerance,
                Range::NON_NEGATIVE,
            ),
            (
                "state_stale_after",
                self.state_stale_after,
                STATE_STALE_AFTER_S,
            ),
            (
                "prediction_max_jump",
                self.prediction_max_jump,
                Range::POSITIVE,
            ),
            (
                "invalid_prediction_margin",
                self.invalid_prediction_margin,
                Range::NON_NEGATIVE,
            ),
            (
                "uncertainty_sigmas",
                self.uncertainty_sigmas,
                Range::NON_NEGATIVE,
            ),
            ("max_setpoint_lead", self.max_setpoint_lead, Range::POSITIVE),
            ("speed_override", self.speed_override, Range::FRACTION),
        ] {
            e.check(key, v, range);
        }
        for i in 0..3 {
            let (lo, hi) = (self.human_workspace_min[i], self.human_workspace_max[i]);
            for (key, v) in [("human_workspace_min", lo), ("human_workspace_max", hi)] {
                if v.is_finite() && v.abs() > HUMAN_WORKSPACE_LIMIT_M {
                    e.push(
                        format!("{key}[{i}]"),
                        format!(
                            "must be in [-{HUMAN_WORKSPACE_LIMIT_M}, {HUMAN_WORKSPACE_LIMIT_M}] m, got {v}"
                        ),
                    );
                }
            }
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                e.push(
                    format!("human_workspace_max[{i}]"),
                    format!("must be finite and > human_workspace_min[{i}] ({lo}), got {hi}"),
                );
            }
        }
        if self.human_lost_after < self.human_stale_after {
            e.push(
                "human_lost_after",
                format!(
                    "must be ≥ human_stale_after ({}), got {}",
                    self.human_stale_after, self.human_lost_after
                ),
            );
        }
        e.into_result()
    }
}

/// What [`Cell::new`](super::Cell::new) checks: [`CellConfig::validate`], nothing else.
pub(super) fn validate(cfg: &CellConfig) -> Result<(), ParamErrors> {
    cfg.validate()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_problem_is_reported_with_its_nested_key() {
        let mut c = CellConfig {
            period: 0.0,
            human_stale_after: 2.0,
            ..CellConfig::default()
        };
        c.ssa.d_min = -0.1;
        c.cfs.horizon = 64;
        c.predict.past = 17;
        c.predict.nn_rls.lambda2 = 3.0;
        let e = c.validate().unwrap_err();
        assert_eq!(
            e.keys(),
            [
                "period",
                "predict.past",
                "predict.nn_rls.lambda2",
                "ssa.d_min",
                "cfs.horizon",
                "human_lost_after",
            ]
        );
        assert!(CellConfig::default().validate().is_ok());
    }

    #[test]
    fn lambda2_zero_is_the_papers_constant_gain_and_two_is_refused() {
        let mut c = CellConfig::default();
        c.predict.linear_rls = crate::predict::RlsConfig::CONSTANT_GAIN;
        c.predict.nn_rls.lambda2 = 0.0;
        assert!(c.validate().is_ok(), "{:?}", c.validate());
        c.predict.nn_rls.lambda2 = 2.0;
        assert_eq!(
            c.validate().unwrap_err().to_string(),
            "predict.nn_rls.lambda2: must be in [0, 2), got 2"
        );
    }

    #[test]
    fn the_serde_form_has_defaults_and_refuses_unknown_keys() {
        let c: CellConfig = serde_json::from_str(
            r#"{"period": 0.004, "predictor": "lr-rls", "ssa": {"d_min": 0.2},
                "cfs": {"horizon": 20}, "predict": {"past": 4}}"#,
        )
        .unwrap();
        assert_eq!(c.period, 0.004);
        assert_eq!(c.predictor, PredictorKind::LinearRls);
        assert_eq!(c.ssa.d_min, 0.2);
        assert_eq!(c.cfs.horizon, 20);
        assert_eq!(c.predict.past, 4);
        assert_eq!(c.replan_distance, CellConfig::default().replan_distance);
        let back: CellConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        for bad in [r#"{"perod": 1}"#, r#"{"cfs": {"horizn": 3}}"#] {
            let e = serde_json::from_str::<CellConfig>(bad).unwrap_err();
            assert!(e.to_string().contains("unknown field"), "{bad}: {e}");
        }
    }
}
