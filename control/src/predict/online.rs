//! The online predictor: pre-filter + window + model, fed one tracker sample at a time.

use super::model::{MotionModel, build_model};
use super::prefilter::PreFilter;
use super::training::TrainedModels;
use super::window::History;
use super::{MAX_HORIZON, MAX_PAST, PredictConfig, PredictError, Prediction, PredictorKind};
use nalgebra::Vector3;

/// What [`OnlinePredictor::observe`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObserveOutcome {
    /// Dropped: non-finite time or position, or time not after the previous sample. The window and
    /// the model are untouched.
    Rejected,
    /// Accepted, but fewer than `N` consecutive samples are held, so there is no prediction.
    /// `reset` is true when this sample followed a time gap that restarted the window.
    Filling {
        /// A time gap restarted the window at this sample.
        reset: bool,
    },
    /// Accepted and a new prediction is available.
    Predicted {
        /// The model adapted on the realised window `M` steps back before predicting.
        adapted: bool,
    },
}

/// Event counters (monotonic since construction).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PredictCounters {
    /// Samples accepted.
    pub accepted: u64,
    /// Samples dropped for a NaN/inf time or position.
    pub rejected_non_finite: u64,
    /// Samples dropped because their time was not after the previous sample.
    pub rejected_time: u64,
    /// Window restarts caused by a time gap (missed frames).
    pub window_resets: u64,
    /// Model adaptations performed.
    pub adaptations: u64,
    /// Predictions produced.
    pub predictions: u64,
}

/// The one object a control cell holds per tracked wrist. Construction allocates; `observe` does
/// not.
#[derive(Debug)]
pub struct OnlinePredictor {
    kind: PredictorKind,
    cfg: PredictConfig,
    trained: TrainedModels,
    model: Box<dyn MotionModel>,
    filter: PreFilter,
    history: History,
    last_t: Option<f64>,
    filtered: Option<Vector3<f64>>,
    prediction: Option<Prediction>,
    counters: PredictCounters,
    reg: [f64; 3 * MAX_PAST + 1],
    fut: [f64; 3 * MAX_HORIZON],
    out: [f64; 3 * MAX_HORIZON],
}

impl OnlinePredictor {
    /// A predictor of `kind` starting from the offline-trained `models`; the window sizes of `cfg`
    /// must match the ones the models were trained with, and `cfg` supplies the online settings
    /// (sample period, gap factor, RLS λ1/λ2/F0).
    pub fn new(
        kind: PredictorKind,
        models: &TrainedModels,
        cfg: &PredictConfig,
    ) -> Result<Self, PredictError> {
        let model = build_model(kind, models, cfg)?;
        Ok(OnlinePredictor {
            kind,
            cfg: cfg.clone(),
            trained: models.clone(),
            model,
            filter: PreFilter::new(),
            history: History::new(cfg.past, cfg.future),
            last_t: None,
            filtered: None,
            prediction: None,
            counters: PredictCounters::default(),
            reg: [0.0; 3 * MAX_PAST + 1],
            fut: [0.0; 3 * MAX_HORIZON],
            out: [0.0; 3 * MAX_HORIZON],
        })
    }

    /// Feeds the raw wrist sample of time `t` (seconds) with its action label. Steps: reject bad
    /// input; on a time gap restart filter and window; pre-filter; push; if a realised pair is
    /// complete let the model adapt on it; if `N` samples are held, predict. No allocation.
    pub fn observe(&mut self, t: f64, wrist: Vector3<f64>, action: u32) -> ObserveOutcome {
        if !t.is_finite() || !wrist.iter().all(|v| v.is_finite()) {
            self.counters.rejected_non_finite += 1;
            return ObserveOutcome::Rejected;
        }
        let mut reset = false;
        if let Some(prev) = self.last_t {
            let dt = t - prev;
            if dt <= 0.0 {
                self.counters.rejected_time += 1;
                return ObserveOutcome::Rejected;
            }
            if dt > self.cfg.gap_factor * self.cfg.sample_period {
                self.reset_window();
                self.counters.window_resets += 1;
                reset = true;
            }
        }
        self.counters.accepted += 1;
        self.last_t = Some(t);
        let p = self.filter.push(wrist);
        self.filtered = Some(p);
        self.history.push(p, action);

        let (n_in, n_out) = (self.cfg.regressor_len(), self.cfg.output_len());
        let mut adapted = false;
        if self.history.has_training_pair() {
            self.history
                .regressor(self.cfg.future, &mut self.reg[..n_in]);
            self.trained.normaliser.apply(&mut self.reg[..n_in]);
            self.history.realised_future(&mut self.fut[..n_out]);
            self.trained.normaliser.apply_output(&mut self.fut[..n_out]);
            adapted = self.model.adapt(&self.reg[..n_in], &self.fut[..n_out]);
            if adapted {
                self.counters.adaptations += 1;
            }
        }
        if !self.history.has_past() {
            return ObserveOutcome::Filling { reset };
        }
        self.history.regressor(0, &mut self.reg[..n_in]);
        self.trained.normaliser.apply(&mut self.reg[..n_in]);
        self.model
            .predict(&self.reg[..n_in], p, &mut self.out[..n_out]);
        self.trained
            .normaliser
            .restore_output(&mut self.out[..n_out]);
        let mut pred = Prediction::empty(self.cfg.future);
        pred.t = t;
        for i in 0..self.cfg.future {
            pred.points[i] =
                Vector3::new(self.out[3 * i], self.out[3 * i + 1], self.out[3 * i + 2]);
        }
        pred.has_uncertainty = self.model.uncertainty(&mut pred.std_dev[..self.cfg.future]);
        self.prediction = Some(pred);
        self.counters.predictions += 1;
        ObserveOutcome::Predicted { adapted }
    }

    /// The latest prediction; `None` until `N` consecutive samples were seen (and again after a
    /// reset or a time gap).
    pub fn prediction(&self) -> Option<&Prediction> {
        self.prediction.as_ref()
    }

    /// The latest pre-filtered wrist position `p_s(k)`.
    pub fn filtered(&self) -> Option<Vector3<f64>> {
        self.filtered
    }

    /// Event counters.
    pub fn counters(&self) -> PredictCounters {
        self.counters
    }

    /// Which model runs.
    pub fn kind(&self) -> PredictorKind {
        self.kind
    }

    /// The configuration in use.
    pub fn config(&self) -> &PredictConfig {
        &self.cfg
    }

    /// Forgets the window, the filter and the prediction but keeps what the model adapted
    /// (e.g. the same person stepped out of view). Counters are kept.
    pub fn reset_window(&mut self) {
        self.filter.reset();
        self.history.clear();
        self.last_t = None;
        self.filtered = None;
        self.prediction = None;
    }

    /// Full reset for a new trial or person: window, filter, prediction, and the model back to its
    /// offline-trained state (this rebuilds the model, so it allocates; not for the control tick).
    pub fn reset(&mut self) {
        self.reset_window();
        self.model = build_model(self.kind, &self.trained, &self.cfg)
            .expect("configuration was validated at construction");
    }
}
