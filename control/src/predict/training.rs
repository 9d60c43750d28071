//! Training windows, input normalisation and the offline training of models 1 and 3.

use super::linear::LinearModel;
use super::model_file::Provenance;
use super::nn::Mlp;
use super::prefilter::PreFilter;
use super::{NormalisationMode, PredictConfig, PredictError};
use crate::data::Trajectory;

/// Pairs `([x*(k); a], x(k+1))` in flat row-major storage.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    n_in: usize,
    n_out: usize,
    inputs: Vec<f64>,
    targets: Vec<f64>,
}

/// One window pair, borrowed from a [`TrainingSet`].
#[derive(Debug, Clone, Copy)]
pub struct WindowPair<'a> {
    /// `[x*(k); a]`.
    pub regressor: &'a [f64],
    /// `x(k+1)`.
    pub future: &'a [f64],
}

impl TrainingSet {
    /// From flat rows (`inputs.len() = len · n_in`, `targets.len() = len · n_out`).
    pub fn from_rows(n_in: usize, n_out: usize, inputs: Vec<f64>, targets: Vec<f64>) -> Self {
        assert_eq!(inputs.len() / n_in, targets.len() / n_out);
        TrainingSet {
            n_in,
            n_out,
            inputs,
            targets,
        }
    }

    /// Every window of every trajectory, on the pre-filtered positions, exactly as the online
    /// predictor forms them: a time gap (`dt > gap_factor · sample_period`, or `dt ≤ 0`) or a
    /// non-finite sample restarts the pre-filter and the window.
    pub fn from_trajectories(data: &[Trajectory], cfg: &PredictConfig) -> Self {
        let (n, m) = (cfg.past, cfg.future);
        let mut set = TrainingSet::from_rows(3 * n + 1, 3 * m, Vec::new(), Vec::new());
        for traj in data {
            for seg in segments(traj, cfg) {
                let raw: Vec<_> = seg.iter().map(|s| s.wrist).collect();
                let p = PreFilter::filter_all(&raw);
                if p.len() < n + m {
                    continue;
                }
                for k in (n - 1)..(p.len() - m) {
                    for q in &p[k + 1 - n..=k] {
                        set.inputs.extend_from_slice(q.as_slice());
                    }
                    set.inputs.push(f64::from(seg[k].action));
                    for q in &p[k + 1..=k + m] {
                        set.targets.extend_from_slice(q.as_slice());
                    }
                }
            }
        }
        set
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.targets.len() / self.n_out
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Regressor length (3N+1).
    pub fn input_len(&self) -> usize {
        self.n_in
    }

    /// Output length (3M).
    pub fn output_len(&self) -> usize {
        self.n_out
    }

    /// Regressor `i`.
    pub fn input(&self, i: usize) -> &[f64] {
        &self.inputs[i * self.n_in..(i + 1) * self.n_in]
    }

    /// Target `i`.
    pub fn target(&self, i: usize) -> &[f64] {
        &self.targets[i * self.n_out..(i + 1) * self.n_out]
    }

    /// Pair `i`.
    pub fn pair(&self, i: usize) -> WindowPair<'_> {
        WindowPair {
            regressor: self.input(i),
            future: self.target(i),
        }
    }

    /// Applies a normaliser to every regressor and every target in place.
    pub fn normalise(&mut self, norm: &Normaliser) {
        for row in self.inputs.chunks_mut(self.n_in) {
            norm.apply(row);
        }
        for row in self.targets.chunks_mut(self.n_out) {
            norm.apply_output(row);
        }
    }
}

/// Splits a trajectory into runs of consecutive, finite samples.
pub(crate) fn segments<'a>(
    traj: &'a Trajectory,
    cfg: &PredictConfig,
) -> Vec<&'a [crate::data::Sample]> {
    let s = &traj.samples;
    let max_dt = cfg.gap_factor * cfg.sample_period;
    let mut out = Vec::new();
    let mut start = 0;
    for i in 0..s.len() {
        let finite = s[i].t.is_finite() && s[i].wrist.iter().all(|v| v.is_finite());
        if !finite {
            if i > start {
                out.push(&s[start..i]);
            }
            start = i + 1;
            continue;
        }
        if i > start {
            let dt = s[i].t - s[i - 1].t;
            if !(dt > 0.0 && dt <= max_dt) {
                out.push(&s[start..i]);
                start = i;
            }
        }
    }
    if start < s.len() {
        out.push(&s[start..]);
    }
    out
}

/// Feature-wise affine maps of the regressor `[x*; a]` and of the output `x(k+1)`:
/// `x ← (x − offset) / scale` for each. The models are trained and adapted in the normalised
/// space and their predictions mapped back to metres ([`Normaliser::restore_output`]).
///
/// Both sides are needed: the models of eqs. 2 and 5 have no bias term, so a model fed
/// centred inputs can only produce centred outputs; normalising the inputs alone (as an
/// earlier version did) left the linear model unable to reach the workspace and made it
/// predict about 0.9 m off.
#[derive(Debug, Clone, PartialEq)]
pub struct Normaliser {
    /// Mode it was fitted with.
    pub mode: NormalisationMode,
    /// Per-feature offset of the regressor.
    pub offset: Vec<f64>,
    /// Per-feature scale of the regressor (> 0).
    pub scale: Vec<f64>,
    /// Per-coordinate offset of the output (3M).
    pub out_offset: Vec<f64>,
    /// Per-coordinate scale of the output (> 0).
    pub out_scale: Vec<f64>,
}

impl Normaliser {
    /// The identity on `n_in` regressor features and `n_out` outputs.
    pub fn identity(n_in: usize, n_out: usize) -> Self {
        Normaliser {
            mode: NormalisationMode::None,
            offset: vec![0.0; n_in],
            scale: vec![1.0; n_in],
            out_offset: vec![0.0; n_out],
            out_scale: vec![1.0; n_out],
        }
    }

    /// Fits the mode on a raw training set (z-score: mean and standard deviation per feature
    /// and per output coordinate; a constant one keeps scale 1).
    pub fn fit(set: &TrainingSet, mode: NormalisationMode) -> Self {
        let (n_in, n_out) = (set.input_len(), set.output_len());
        match mode {
            NormalisationMode::None => Self::identity(n_in, n_out),
            NormalisationMode::Standardise => {
                let (offset, scale) = z_score(set.len(), n_in, |i| set.input(i));
                let (out_offset, out_scale) = z_score(set.len(), n_out, |i| set.target(i));
                Normaliser {
                    mode,
                    offset,
                    scale,
                    out_offset,
                    out_scale,
                }
            }
        }
    }

    /// Normalises one regressor in place (no allocation).
    pub fn apply(&self, x: &mut [f64]) {
        for ((v, o), s) in x.iter_mut().zip(&self.offset).zip(&self.scale) {
            *v = (*v - o) / s;
        }
    }

    /// Normalises one output (a realised future, before a model adapts on it) in place.
    pub fn apply_output(&self, y: &mut [f64]) {
        for ((v, o), s) in y.iter_mut().zip(&self.out_offset).zip(&self.out_scale) {
            *v = (*v - o) / s;
        }
    }

    /// Maps a normalised output (a model's prediction) back to metres in place.
    pub fn restore_output(&self, y: &mut [f64]) {
        for ((v, o), s) in y.iter_mut().zip(&self.out_offset).zip(&self.out_scale) {
            *v = *v * s + o;
        }
    }
}

/// Mean and standard deviation of each of `len` columns over `n` rows (scale 1 for a
/// constant column).
fn z_score<'a>(n: usize, len: usize, row: impl Fn(usize) -> &'a [f64]) -> (Vec<f64>, Vec<f64>) {
    let count = n.max(1) as f64;
    let mut mean = vec![0.0; len];
    for i in 0..n {
        for (m, x) in mean.iter_mut().zip(row(i)) {
            *m += x / count;
        }
    }
    let mut var = vec![0.0; len];
    for i in 0..n {
        for ((v, x), m) in var.iter_mut().zip(row(i)).zip(&mean) {
            *v += (x - m).powi(2) / count;
        }
    }
    let scale = var
        .iter()
        .map(|v| if v.sqrt() > 1e-9 { v.sqrt() } else { 1.0 })
        .collect();
    (mean, scale)
}

/// Which model a progress report is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainPart {
    /// Model 1 (linear, SGD).
    Linear,
    /// Model 3 (network, SGD).
    NeuralNet,
}

/// One epoch finished.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainProgress {
    /// Model being trained.
    pub part: TrainPart,
    /// Epochs done (1-based).
    pub epoch: usize,
    /// Epochs in total.
    pub epochs: usize,
    /// Mean `‖x(k+1) − x̂‖²` over the epoch's windows, m².
    pub loss: f64,
}

/// Offline-trained models 1 and 3 (models 2 and 4 start from them) and what is needed to use
/// them: the configuration they were trained with, the input normaliser and the data provenance.
/// Saved and loaded by [`TrainedModels::save`] / [`TrainedModels::load`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedModels {
    /// Training configuration (N, M, hyper-parameters).
    pub config: PredictConfig,
    /// Input normalisation of `[x*; a]`.
    pub normaliser: Normaliser,
    /// Model 1.
    pub linear: LinearModel,
    /// Model 3.
    pub nn: Mlp,
    /// Where the training data came from.
    pub provenance: Provenance,
}

/// Trains models 1 and 3 on `data` (windows formed by [`TrainingSet::from_trajectories`]),
/// reporting every epoch through `progress`.
pub fn train(
    data: &[Trajectory],
    cfg: &PredictConfig,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<TrainedModels, PredictError> {
    cfg.validate()?;
    let mut set = TrainingSet::from_trajectories(data, cfg);
    if set.is_empty() {
        return Err(PredictError::Training(format!(
            "{} trajectories gave no window of N + M = {} consecutive samples",
            data.len(),
            cfg.past + cfg.future
        )));
    }
    let normaliser = Normaliser::fit(&set, cfg.normalisation);
    set.normalise(&normaliser);
    let linear = LinearModel::train(&set, &cfg.linear_sgd, progress)?;
    let nn = Mlp::train(&set, cfg.hidden, &cfg.nn_sgd, progress)?;
    let mut subjects: Vec<String> = data.iter().map(|t| t.subject.clone()).collect();
    subjects.sort();
    subjects.dedup();
    let mut sources: Vec<String> = data.iter().map(|t| t.source.clone()).collect();
    sources.sort();
    sources.dedup();
    Ok(TrainedModels {
        config: cfg.clone(),
        normaliser,
        linear,
        nn,
        provenance: Provenance {
            sources,
            subjects,
            trajectories: data.len(),
            windows: set.len(),
        },
    })
}
