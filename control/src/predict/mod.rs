//! Human motion predictors (§II of the paper).
//!
//! # Conventions (stated once, used everywhere)
//!
//! * Raw wrist samples `p(k)` (metres, sensor or robot frame) arrive at the tracking rate
//!   (`PredictConfig::sample_period`, 20 Hz by default). They are first smoothed by the §IV-C
//!   pre-filter `p_s(k) = 0.6 p(k-1) + 0.4 p(k)` ([`PreFilter`]). Everything below — windows,
//!   training targets, predictions, errors — is in this *filtered* frame.
//! * Past window `x*(k) ∈ R^{3N}`: the last `N` filtered positions, **oldest first**,
//!   `x*(k) = [p_s(k-N+1); …; p_s(k)]`.
//! * Future window `x(k+1) ∈ R^{3M}`: the next `M` filtered positions,
//!   `x(k+1) = [p_s(k+1); …; p_s(k+M)]`.
//! * Action label `a ∈ N` (a motion class, 0-based), appended to the regressor as a real number.
//! * Linear regressor (eq. 2): `φ = [x*(k); a] ∈ R^{3N+1}`, `x(k+1) ≈ θᵀ φ`, `θ ∈ R^{(3N+1)×3M}`
//!   (10×9 for N = M = 3). As in the paper, no bias term.
//! * Network input (eq. 5): `s = [x*(k); a; 1] ∈ R^{3N+2}` (11), hidden `h = max(0, U s)` (40),
//!   output `W [h; 1]` (9): the last layer carries a bias so that RLS-PAA adapts an offset too.
//! * Optional input normalisation ([`Normaliser`]) maps `[x*; a]` feature-wise before either model;
//!   it is part of the trained model file.
//! * Online models adapt *when the realised future of an earlier prediction becomes known*: at step
//!   `k` the window that ended at `k-M` and its realised future `p_s(k-M+1..=k)` form one training
//!   pair; the model adapts on it and then predicts `x(k+1)` from `x*(k)`.

mod evaluate;
mod linear;
mod metric;
mod model;
mod model_file;
mod nn;
mod online;
mod prefilter;
pub mod rls;
mod training;
mod window;

pub use evaluate::{TrialResult, evaluate_set, evaluate_trial};
pub use linear::LinearModel;
pub use metric::{COVERAGE_K, Coverage, ErrorStats, prediction_error};
pub use model::{MotionModel, build_model};
pub use model_file::{MODEL_FILE_FORMAT, MODEL_FILE_VERSION, ModelFileError, Provenance};
pub use nn::Mlp;
pub use online::{ObserveOutcome, OnlinePredictor, PredictCounters};
pub use prefilter::PreFilter;
pub use rls::{RlsPaa, WindupGuard};
pub use training::{
    Normaliser, TrainPart, TrainProgress, TrainedModels, TrainingSet, WindowPair, train,
};
pub use window::History;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::params::{Bound, CountRange, ParamErrors, Range};

/// Longest prediction horizon `M` supported; [`Prediction`] holds its points inline so the online
/// step never allocates. Checked by [`PredictConfig::validate`].
pub const MAX_HORIZON: usize = 8;

/// Longest past window `N` supported (keeps every per-step buffer bounded).
pub const MAX_PAST: usize = 16;

/// The five predictors compared by the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PredictorKind {
    /// No prediction: the human stays where last seen (the closed-loop baseline).
    NoPrediction,
    /// Linear regression trained offline by SGD (eqs. 2–4), fixed online.
    LinearSgd,
    /// The linear regression of [`PredictorKind::LinearSgd`] adapted online by RLS-PAA (eqs. 7–10).
    LinearRls,
    /// ReLU network 11-40-9 trained offline by SGD (eq. 5), fixed online.
    NeuralNet,
    /// The network of [`PredictorKind::NeuralNet`] with its last layer adapted by RLS-PAA (Alg. 1).
    SemiAdaptive,
}

impl PredictorKind {
    /// Every kind, in the order the reports list them.
    pub const ALL: [PredictorKind; 5] = [
        PredictorKind::NoPrediction,
        PredictorKind::LinearSgd,
        PredictorKind::LinearRls,
        PredictorKind::NeuralNet,
        PredictorKind::SemiAdaptive,
    ];

    /// Command-line / file name of the kind.
    pub fn name(self) -> &'static str {
        match self {
            PredictorKind::NoPrediction => "none",
            PredictorKind::LinearSgd => "lr",
            PredictorKind::LinearRls => "lr-rls",
            PredictorKind::NeuralNet => "nn",
            PredictorKind::SemiAdaptive => "semi-adaptive",
        }
    }

    /// The paper's name of the model (Table I row labels).
    pub fn paper_name(self) -> &'static str {
        match self {
            PredictorKind::NoPrediction => "no prediction",
            PredictorKind::LinearSgd => "LTM (linear, offline)",
            PredictorKind::LinearRls => "RLS w/o NN (linear + RLS-PAA)",
            PredictorKind::NeuralNet => "NN (offline)",
            PredictorKind::SemiAdaptive => "RLS w NN (semi-adaptable)",
        }
    }

    /// True for the models adapted online by RLS-PAA.
    pub fn is_adaptive(self) -> bool {
        matches!(self, PredictorKind::LinearRls | PredictorKind::SemiAdaptive)
    }
}

impl std::fmt::Display for PredictorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PredictorKind {
    type Err = PredictError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PredictorKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| PredictError::UnknownKind(s.to_owned()))
    }
}

/// Serde helper for configuration files: a [`PredictorKind`] by its command-line name
/// (`none`, `lr`, `lr-rls`, `nn`, `semi-adaptive`; [`PredictorKind::name`]), used as
/// `#[serde(with = "serocs_control::predict::kind_by_name")]`. The kind's own serde form
/// (variant names) stays what model files use; a configuration speaks the names the command
/// line takes.
pub mod kind_by_name {
    use serde::{Deserialize, Deserializer, Serializer};

    use super::PredictorKind;

    /// Writes the command-line name.
    pub fn serialize<S: Serializer>(k: &PredictorKind, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(k.name())
    }

    /// Reads a command-line name; an unknown one lists the known names.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<PredictorKind, D::Error> {
        const NAMES: [&str; 5] = ["none", "lr", "lr-rls", "nn", "semi-adaptive"];
        let name = String::deserialize(d)?;
        name.parse()
            .map_err(|_| serde::de::Error::unknown_variant(&name, &NAMES))
    }
}

/// Input normalisation applied to `[x*; a]` before the models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NormalisationMode {
    /// Raw metres and raw label (the paper).
    None,
    /// Per-feature z-score from the training set's mean and standard deviation.
    Standardise,
}

/// RLS-PAA settings (eqs. 9–10). The paper lists three typical choices:
/// 1. `λ1 = 1, λ2 = 1`: standard least-squares gain (no forgetting);
/// 2. `0 < λ1 < 1, λ2 = 1`: least squares with forgetting factor (Algorithm 1 uses 0.998);
/// 3. `λ1 = 1, λ2 = 0`: constant adaptation gain (`F` stays `F0`).
///
/// The accepted ranges are `0 < λ1 ≤ 1` and `0 ≤ λ2 < 2` ([`LAMBDA1`](RlsConfig::LAMBDA1),
/// [`LAMBDA2`](RlsConfig::LAMBDA2)). `λ2 = 0` is accepted because it is the paper's third
/// choice, although its text writes `0 < λ2`: [`RlsPaa`] then keeps `F = F0` when `λ1 = 1`
/// (tested). The reduced update keeps the gain positive definite for any `λ2 ≥ 0`, so the upper
/// limit is not arithmetic: `λ2 < 2` is the condition of Landau's stability theorem for the
/// PAA gain `F(k+1)⁻¹ = λ1 F(k)⁻¹ + λ2 φφᵀ` (for this equation-error form, `1 − λ2/2 > 0`), so
/// `λ2 = 2` and above are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RlsConfig {
    /// Forgetting factor `λ1 ∈ (0, 1]`.
    pub lambda1: f64,
    /// Gain weight `λ2 ∈ [0, 2)`.
    pub lambda2: f64,
    /// `F0 = c·I`: the initial gain, > 0 (paper: 1000).
    pub initial_gain: f64,
    /// Wind-up guard (trace bound, re-symmetrisation).
    pub guard: WindupGuard,
}

impl Default for RlsConfig {
    fn default() -> Self {
        Self::PAPER
    }
}

impl RlsConfig {
    /// Paper choice 2 / Algorithm 1: `λ1 = 0.998, λ2 = 1, F0 = 1000 I`.
    pub const PAPER: RlsConfig = RlsConfig {
        lambda1: 0.998,
        lambda2: 1.0,
        initial_gain: 1000.0,
        guard: WindupGuard::DEFAULT,
    };
    /// Paper choice 1: standard least squares gain.
    pub const LEAST_SQUARES: RlsConfig = RlsConfig {
        lambda1: 1.0,
        lambda2: 1.0,
        ..RlsConfig::PAPER
    };
    /// Paper choice 3: constant adaptation gain.
    pub const CONSTANT_GAIN: RlsConfig = RlsConfig {
        lambda1: 1.0,
        lambda2: 0.0,
        ..RlsConfig::PAPER
    };
    /// Allowed forgetting factor `λ1`: (0, 1].
    pub const LAMBDA1: Range = Range::FRACTION;
    /// Allowed gain weight `λ2`: [0, 2).
    pub const LAMBDA2: Range = Range::new(Bound::Inclusive(0.0), Bound::Exclusive(2.0));
    /// Allowed initial gain `c` of `F0 = c·I`: > 0.
    pub const INITIAL_GAIN: Range = Range::POSITIVE;

    /// Checks every field (keys `lambda1`, `lambda2`, `initial_gain`, `guard.…`).
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check("lambda1", self.lambda1, Self::LAMBDA1);
        e.check("lambda2", self.lambda2, Self::LAMBDA2);
        e.check("initial_gain", self.initial_gain, Self::INITIAL_GAIN);
        e.nest("guard", self.guard.validate());
        e.into_result()
    }
}

/// Offline SGD settings shared by the linear model and the network (§IV-C: lr 0.001, 100 epochs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SgdConfig {
    /// Learning rate `η` of eq. 4, > 0.
    pub learning_rate: f64,
    /// Passes over the training windows, ≥ 1 (0 would leave the model at its initial weights).
    pub epochs: usize,
    /// Windows averaged per update (`m` of eq. 4), ≥ 1; 1 is plain per-sample SGD.
    pub batch_size: usize,
    /// Seed of the shuffling (and of the network's initial weights).
    pub seed: u64,
}

impl Default for SgdConfig {
    fn default() -> Self {
        Self::PAPER
    }
}

impl SgdConfig {
    /// §IV-C: learning rate 0.001, 100 epochs, per-sample updates, seed 1.
    pub const PAPER: SgdConfig = SgdConfig {
        learning_rate: 0.001,
        epochs: 100,
        batch_size: 1,
        seed: 1,
    };
    /// Allowed learning rate: > 0.
    pub const LEARNING_RATE: Range = Range::POSITIVE;
    /// Allowed epochs: ≥ 1.
    pub const EPOCHS: CountRange = CountRange::at_least(1);

    /// Checks every field (keys `learning_rate`, `epochs`, `batch_size`).
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check("learning_rate", self.learning_rate, Self::LEARNING_RATE);
        e.check_count("epochs", self.epochs as u64, Self::EPOCHS);
        e.check_count(
            "batch_size",
            self.batch_size as u64,
            CountRange::at_least(1),
        );
        e.into_result()
    }
}

/// Everything that configures the predictors. `Default` is the paper's recipe
/// ([`PredictConfig::paper`]). The serde form is also the `config` of a model file; every key
/// is optional (the paper's value) and an unknown key is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictConfig {
    /// Past steps `N` (paper 3), in [1, [`MAX_PAST`] = 16].
    pub past: usize,
    /// Future steps `M` (paper 3), in [1, [`MAX_HORIZON`] = 8].
    pub future: usize,
    /// Nominal sample period of the tracker, seconds, > 0 (paper ≈ 1/20 s).
    pub sample_period: f64,
    /// A time step larger than `gap_factor · sample_period` counts as missed frames: the window
    /// is reset instead of mixing non-consecutive samples. > 1.
    pub gap_factor: f64,
    /// Hidden neurons of the network (paper 40), ≥ 1.
    pub hidden: usize,
    /// SGD for the linear model.
    pub linear_sgd: SgdConfig,
    /// SGD for the network.
    pub nn_sgd: SgdConfig,
    /// RLS-PAA of the adapted linear model.
    pub linear_rls: RlsConfig,
    /// RLS-PAA of the semi-adaptable network.
    pub nn_rls: RlsConfig,
    /// Input normalisation.
    pub normalisation: NormalisationMode,
    /// Forgetting factor of the exponentially weighted RMS of realised a-priori errors that
    /// gives [`Prediction::std_dev`] for the adaptive models, in (0, 1).
    pub uncertainty_forgetting: f64,
}

impl Default for PredictConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl PredictConfig {
    /// Allowed past window `N`: [1, [`MAX_PAST`]].
    pub const PAST: CountRange = CountRange::new(1, MAX_PAST as u64);
    /// Allowed prediction horizon `M`: [1, [`MAX_HORIZON`]].
    pub const FUTURE: CountRange = CountRange::new(1, MAX_HORIZON as u64);

    /// The paper's recipe (§IV-C and Algorithm 1).
    pub fn paper() -> Self {
        PredictConfig {
            past: 3,
            future: 3,
            sample_period: 0.05,
            gap_factor: 1.5,
            hidden: 40,
            linear_sgd: SgdConfig::PAPER,
            nn_sgd: SgdConfig::PAPER,
            linear_rls: RlsConfig::PAPER,
            nn_rls: RlsConfig::PAPER,
            normalisation: NormalisationMode::None,
            uncertainty_forgetting: 0.95,
        }
    }

    /// Checks every field and reports every problem, keyed as in the serde form (`past`,
    /// `nn_rls.lambda2`); every constructor that takes a config calls it.
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check_count("past", self.past as u64, Self::PAST);
        e.check_count("future", self.future as u64, Self::FUTURE);
        e.check("sample_period", self.sample_period, Range::POSITIVE);
        e.check(
            "gap_factor",
            self.gap_factor,
            Range::new(Bound::Exclusive(1.0), Bound::Unbounded),
        );
        e.check_count("hidden", self.hidden as u64, CountRange::at_least(1));
        e.nest("linear_sgd", self.linear_sgd.validate());
        e.nest("nn_sgd", self.nn_sgd.validate());
        e.nest("linear_rls", self.linear_rls.validate());
        e.nest("nn_rls", self.nn_rls.validate());
        e.check(
            "uncertainty_forgetting",
            self.uncertainty_forgetting,
            Range::new(Bound::Exclusive(0.0), Bound::Exclusive(1.0)),
        );
        e.into_result()
    }

    /// Length of the linear regressor `[x*; a]`: `3N + 1`.
    pub fn regressor_len(&self) -> usize {
        3 * self.past + 1
    }

    /// Length of the output `x(k+1)`: `3M`.
    pub fn output_len(&self) -> usize {
        3 * self.future
    }
}

/// One prediction `x̂(k+1|k)`, stored inline (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Number of valid points (`M`).
    pub horizon: usize,
    /// `points[i]` = predicted filtered wrist position at step `k+1+i`, for `i < horizon`.
    pub points: [Vector3<f64>; MAX_HORIZON],
    /// Standard deviation of the Euclidean error of `points[i]`, metres (0 when unknown).
    pub std_dev: [f64; MAX_HORIZON],
    /// True when `std_dev` carries an estimate.
    pub has_uncertainty: bool,
    /// Time of the sample the prediction was made at (step `k`).
    pub t: f64,
}

impl Prediction {
    /// An empty prediction of the given horizon.
    pub fn empty(horizon: usize) -> Self {
        Prediction {
            horizon,
            points: [Vector3::zeros(); MAX_HORIZON],
            std_dev: [0.0; MAX_HORIZON],
            has_uncertainty: false,
            t: 0.0,
        }
    }

    /// The valid points.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points[..self.horizon]
    }
}

/// Errors of the predictors.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// Configuration values out of range: every problem, each naming its key.
    #[error("invalid predictor configuration: {0}")]
    Config(#[from] ParamErrors),
    /// Unknown predictor name.
    #[error("unknown predictor kind {0:?} (expected one of none, lr, lr-rls, nn, semi-adaptive)")]
    UnknownKind(String),
    /// The trained models do not fit the configuration.
    #[error("trained models do not match the configuration: {0}")]
    Mismatch(String),
    /// Training could not run.
    #[error("training failed: {0}")]
    Training(String),
}

#[cfg(test)]
mod tests;
