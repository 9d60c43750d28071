//! [`CellConfig`]: the cell's tuning beyond the planners' and the predictor's own parameters,
//! and its range checks.

use crate::cfs::CfsParams;
use crate::predict::{PredictConfig, PredictorKind};
use crate::ssa::SsaParams;

use super::CellError;

/// Tuning of the cell beyond the planners' and the predictor's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CellConfig {
    /// Nominal control period, s (default 1/125).
    pub period: f64,
    /// Which predictor runs.
    pub predictor: PredictorKind,
    /// Predictor parameters (window, horizon, RLS factors).
    pub predict: PredictConfig,
    /// Safety controller parameters.
    pub ssa: SsaParams,
    /// CFS planner parameters.
    pub cfs: CfsParams,
    /// Human–robot distance below which CFS replans, m (default 0.35).
    pub replan_distance: f64,
    /// Least time between distance-triggered replans, s (default 0.5).
    pub replan_interval: f64,
    /// Proportional gain pulling the command back onto the plan, 1/s (default 4).
    pub tracking_gain: f64,
    /// A waypoint is reached when every joint is within this of it, rad (default 0.02).
    pub goal_tolerance: f64,
    /// Time spent at a reached waypoint (grasp or release) before the next one, s (default 0.3).
    pub dwell: f64,
    /// Tracking older than this is stale: the human is held with a growing margin, s (default 0.25).
    pub human_stale_after: f64,
    /// Tracking older than this is lost: the robot stops, s (default 1.0).
    pub human_lost_after: f64,
    /// Speed bound of the human for the stale-tracking margin, m/s (default 1.6, ISO 13855).
    pub human_speed_bound: f64,
    /// Whether the cell expects a human. Without one (human-free reference runs) missing
    /// tracking is not a fault.
    pub require_human: bool,
    /// A measured state older than this is stale, s (default 0.1).
    pub state_stale_after: f64,
    /// A predicted point farther than this from the current wrist marks the prediction as
    /// diverged, m (default 1.0).
    pub prediction_max_jump: f64,
    /// Extra margin while the prediction is distrusted, m (default 0.05).
    pub invalid_prediction_margin: f64,
    /// Predicted points are inflated by this many standard deviations of their uncertainty
    /// (default 2; the paper preset uses 0: no uncertainty margin).
    pub uncertainty_sigmas: f64,
    /// Largest distance between setpoint and measured joints, rad (default 0.15).
    pub max_setpoint_lead: f64,
    /// Solve CFS replans inside [`Cell::step`] (default true: the study's and the paper's
    /// setting). When false the cell hands out [`PlanRequest`]s and takes [`PlanReply`]s
    /// (module [`crate::replan`]), so a driver can plan off the real-time thread.
    pub plan_in_tick: bool,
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
            dwell: 0.3,
            human_stale_after: 0.25,
            human_lost_after: 1.0,
            human_speed_bound: 1.6,
            require_human: true,
            state_stale_after: 0.1,
            prediction_max_jump: 1.0,
            invalid_prediction_margin: 0.05,
            uncertainty_sigmas: 2.0,
            max_setpoint_lead: 0.15,
            plan_in_tick: true,
        }
    }
}

pub(super) fn validate(cfg: &CellConfig) -> Result<(), CellError> {
    let positive = [
        ("period", cfg.period),
        ("replan_interval", cfg.replan_interval),
        ("goal_tolerance", cfg.goal_tolerance),
        ("human_stale_after", cfg.human_stale_after),
        ("human_lost_after", cfg.human_lost_after),
        ("state_stale_after", cfg.state_stale_after),
        ("prediction_max_jump", cfg.prediction_max_jump),
        ("max_setpoint_lead", cfg.max_setpoint_lead),
    ];
    for (key, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(CellError::Param {
                key,
                why: format!("must be > 0, got {v}"),
            });
        }
    }
    let non_negative = [
        ("replan_distance", cfg.replan_distance),
        ("tracking_gain", cfg.tracking_gain),
        ("dwell", cfg.dwell),
        ("human_speed_bound", cfg.human_speed_bound),
        ("invalid_prediction_margin", cfg.invalid_prediction_margin),
        ("uncertainty_sigmas", cfg.uncertainty_sigmas),
    ];
    for (key, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CellError::Param {
                key,
                why: format!("must be >= 0, got {v}"),
            });
        }
    }
    if cfg.human_lost_after < cfg.human_stale_after {
        return Err(CellError::Param {
            key: "human_lost_after",
            why: format!(
                "must be >= human_stale_after ({}), got {}",
                cfg.human_stale_after, cfg.human_lost_after
            ),
        });
    }
    Ok(())
}
