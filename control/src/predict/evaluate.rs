//! Offline evaluation of a predictor on recorded trials: the per-trial error series of Fig. 4
//! and the pooled statistics of Table I.

use super::metric::{Coverage, ErrorStats, prediction_error};
use super::online::OnlinePredictor;
use super::training::TrainedModels;
use super::{PredictConfig, PredictError, Prediction, PredictorKind};
use crate::data::Trajectory;
use nalgebra::Vector3;

/// Errors of one predictor on one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// Subject id.
    pub subject: String,
    /// Trial id.
    pub trial: u32,
    /// Motion class.
    pub motion: u32,
    /// Statistics of the per-step error `e(k)` (metres), one value per prediction whose whole
    /// future was observed without a gap.
    pub errors: ErrorStats,
    /// How often the truth lay within the predicted `k·σ` (models with an uncertainty).
    pub coverage: Coverage,
}

/// Runs a fresh [`OnlinePredictor`] (offline-trained state) over every sample of `traj` and
/// scores each prediction `x̂(k+1|k)` against the filtered positions the same predictor observed
/// at `k+1..=k+M` (predictions whose future crosses a gap or the end are not scored).
pub fn evaluate_trial(
    kind: PredictorKind,
    models: &TrainedModels,
    cfg: &PredictConfig,
    traj: &Trajectory,
) -> Result<TrialResult, PredictError> {
    let mut p = OnlinePredictor::new(kind, models, cfg)?;
    // Per accepted sample: (window epoch, filtered position, prediction made at it).
    let mut rows: Vec<(u64, Vector3<f64>, Option<Prediction>)> =
        Vec::with_capacity(traj.samples.len());
    for s in &traj.samples {
        if p.observe(s.t, s.wrist, s.action) == super::ObserveOutcome::Rejected {
            continue;
        }
        let epoch = p.counters().window_resets;
        let f = p.filtered().expect("accepted sample is filtered");
        rows.push((epoch, f, p.prediction().copied()));
    }
    let m = cfg.future;
    let mut errors = ErrorStats::new();
    let mut coverage = Coverage::new();
    let mut truth = Vec::with_capacity(m);
    for i in 0..rows.len().saturating_sub(m) {
        let Some(pred) = rows[i].2 else { continue };
        if rows[i + m].0 != rows[i].0 {
            continue;
        }
        truth.clear();
        truth.extend(rows[i + 1..=i + m].iter().map(|r| r.1));
        if let Some(e) = prediction_error(&pred, &truth) {
            errors.push(e);
        }
        coverage.push(&pred, &truth);
    }
    Ok(TrialResult {
        subject: traj.subject.clone(),
        trial: traj.trial,
        motion: traj.motion,
        errors,
        coverage,
    })
}

/// [`evaluate_trial`] over a set; the pooled statistics are `ErrorStats::merge` of the trials.
pub fn evaluate_set(
    kind: PredictorKind,
    models: &TrainedModels,
    cfg: &PredictConfig,
    trials: &[Trajectory],
) -> Result<(Vec<TrialResult>, ErrorStats), PredictError> {
    let mut pooled = ErrorStats::new();
    let mut out = Vec::with_capacity(trials.len());
    for t in trials {
        let r = evaluate_trial(kind, models, cfg, t)?;
        pooled.merge(&r.errors);
        out.push(r);
    }
    Ok((out, pooled))
}
