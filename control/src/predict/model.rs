//! The one trait every predictor implements, and the five implementations.

// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::linear::LinearModel;
use super::nn::Mlp;
use super::rls::RlsPaa;
use super::training::TrainedModels;
use super::{MAX_HORIZON, PredictConfig, PredictError, PredictorKind, RlsConfig};
use nalgebra::Vector3;

/// A motion model `x̂(k+1) = f(x*(k), a)`.
///
/// The online predictor calls, at every step `k` with a full window: [`MotionModel::adapt`] on
/// the window that ended at `k-M` and its now realised future (offline models ignore it), then
/// [`MotionModel::predict`] on `x*(k)`. Implementations must not allocate in either call.
pub trait MotionModel: Send + std::fmt::Debug {
    /// Which predictor this is.
    fn kind(&self) -> PredictorKind;

    /// Learns from one realised pair: `regressor` = normalised `[x*(k-M); a]`, `future` =
    /// realised `x(k-M+1)` (3M, metres). Returns true when the model changed.
    fn adapt(&mut self, regressor: &[f64], future: &[f64]) -> bool;

    /// Writes `x̂(k+1)` (3M) for the normalised regressor; `current` is `p_s(k)`.
    fn predict(&mut self, regressor: &[f64], current: Vector3<f64>, out: &mut [f64]);

    /// Per-horizon-step standard deviation of the Euclidean error (metres) into `out[..M]`;
    /// false when the model has no estimate.
    fn uncertainty(&self, out: &mut [f64]) -> bool;
}

/// Builds the model of `kind` from trained models 1 and 3 and the online settings of `cfg`.
pub fn build_model(
    kind: PredictorKind,
    models: &TrainedModels,
    cfg: &PredictConfig,
) -> Result<Box<dyn MotionModel>, PredictError> {
    cfg.validate()?;
    let tc = &models.config;
    if tc.past != cfg.past || tc.future != cfg.future {
        return Err(PredictError::Mismatch(format!(
            "models trained for N = {}, M = {}, configuration asks N = {}, M = {}",
            tc.past, tc.future, cfg.past, cfg.future
        )));
    }
    let (n_in, n_out) = (cfg.regressor_len(), cfg.output_len());
    if models.linear.weights.shape() != (n_out, n_in)
        || models.nn.inputs() != n_in
        || models.nn.outputs() != n_out
        || models.normaliser.offset.len() != n_in
        || models.normaliser.scale.len() != n_in
        || models.normaliser.out_offset.len() != n_out
        || models.normaliser.out_scale.len() != n_out
    {
        return Err(PredictError::Mismatch(
            "weight shapes do not match N and M".into(),
        ));
    }
    let m = cfg.future;
    Ok(match kind {
        PredictorKind::NoPrediction => Box::new(NoPrediction {
            m,
            out_offset: models.normaliser.out_offset.clone(),
            out_scale: models.normaliser.out_scale.clone(),
        }),
        PredictorKind::LinearSgd => Box::new(FixedLinear {
            model: models.linear.clone(),
        }),
        PredictorKind::NeuralNet => Box::new(FixedNet {
            h: vec![0.0; models.nn.hidden() + 1],
            net: models.nn.clone(),
        }),
        PredictorKind::LinearRls => Box::new(AdaptiveLinear {
            rls: rls_from(models.linear.weights.clone(), &cfg.linear_rls),
            stats: ErrorEma::new(m, cfg.uncertainty_forgetting, &models.normaliser.out_scale),
        }),
        PredictorKind::SemiAdaptive => Box::new(SemiAdaptive {
            rls: rls_from(models.nn.w.clone(), &cfg.nn_rls),
            h: vec![0.0; models.nn.hidden() + 1],
            net: models.nn.clone(),
            stats: ErrorEma::new(m, cfg.uncertainty_forgetting, &models.normaliser.out_scale),
        }),
    })
}

fn rls_from(w0: nalgebra::DMatrix<f64>, c: &RlsConfig) -> RlsPaa {
    RlsPaa::new(w0, c.lambda1, c.lambda2, c.initial_gain, c.guard)
}

/// Exponentially weighted mean of the squared Euclidean a-priori error per horizon step,
/// bias-corrected: `std_dev[i] = sqrt(Σ β^j ‖e_i‖² / Σ β^j)`. This is the a-priori error
/// statistic of the RLS filter (the realised error of the prediction made `M` steps earlier with
/// the parameters of that moment), not the MSEE recursion of notes §4.5. The models adapt in
/// the normaliser's output space, so each error coordinate is scaled back to metres first.
#[derive(Debug, Clone)]
struct ErrorEma {
    m: usize,
    beta: f64,
    weighted: [f64; MAX_HORIZON],
    weight: f64,
    /// Output scale per coordinate (normalised error → metres).
    scale: [f64; 3 * MAX_HORIZON],
}

impl ErrorEma {
    fn new(m: usize, beta: f64, out_scale: &[f64]) -> Self {
        let mut scale = [1.0; 3 * MAX_HORIZON];
        for (s, v) in scale.iter_mut().zip(out_scale) {
            *s = *v;
        }
        ErrorEma {
            m,
            beta,
            weighted: [0.0; MAX_HORIZON],
            weight: 0.0,
            scale,
        }
    }

    fn push(&mut self, e: &[f64]) {
        for i in 0..self.m {
            let sq: f64 = (3 * i..3 * i + 3)
                .map(|j| (e[j] * self.scale[j]).powi(2))
                .sum();
            self.weighted[i] = self.beta * self.weighted[i] + sq;
        }
        self.weight = self.beta * self.weight + 1.0;
    }

    fn std_dev(&self, out: &mut [f64]) -> bool {
        if self.weight == 0.0 {
            return false;
        }
        for i in 0..self.m {
            out[i] = (self.weighted[i] / self.weight).sqrt();
        }
        true
    }
}

/// "The wrist stays where it is". It writes its output in the normaliser's output space like
/// every model, so the shared de-normalisation gives back `p_s(k)` exactly.
#[derive(Debug)]
struct NoPrediction {
    m: usize,
    out_offset: Vec<f64>,
    out_scale: Vec<f64>,
}

impl MotionModel for NoPrediction {
    fn kind(&self) -> PredictorKind {
        PredictorKind::NoPrediction
    }
    fn adapt(&mut self, _: &[f64], _: &[f64]) -> bool {
        false
    }
    fn predict(&mut self, _: &[f64], current: Vector3<f64>, out: &mut [f64]) {
        for i in 0..self.m {
            for ax in 0..3 {
                let j = 3 * i + ax;
                out[j] = (current[ax] - self.out_offset[j]) / self.out_scale[j];
            }
        }
    }
    fn uncertainty(&self, _: &mut [f64]) -> bool {
        false
    }
}

#[derive(Debug)]
struct FixedLinear {
    model: LinearModel,
}

impl MotionModel for FixedLinear {
    fn kind(&self) -> PredictorKind {
        PredictorKind::LinearSgd
    }
    fn adapt(&mut self, _: &[f64], _: &[f64]) -> bool {
        false
    }
    fn predict(&mut self, x: &[f64], _: Vector3<f64>, out: &mut [f64]) {
        self.model.predict(x, out);
    }
    fn uncertainty(&self, _: &mut [f64]) -> bool {
        false
    }
}

#[derive(Debug)]
struct FixedNet {
    net: Mlp,
    h: Vec<f64>,
}

impl MotionModel for FixedNet {
    fn kind(&self) -> PredictorKind {
        PredictorKind::NeuralNet
    }
    fn adapt(&mut self, _: &[f64], _: &[f64]) -> bool {
        false
    }
    fn predict(&mut self, x: &[f64], _: Vector3<f64>, out: &mut [f64]) {
        self.net.features(x, &mut self.h);
        self.net.head(&self.h, out);
    }
    fn uncertainty(&self, _: &mut [f64]) -> bool {
        false
    }
}

#[derive(Debug)]
struct AdaptiveLinear {
    rls: RlsPaa,
    stats: ErrorEma,
}

impl MotionModel for AdaptiveLinear {
    fn kind(&self) -> PredictorKind {
        PredictorKind::LinearRls
    }
    fn adapt(&mut self, x: &[f64], future: &[f64]) -> bool {
        let e = self.rls.update(x, future);
        self.stats.push(e);
        true
    }
    fn predict(&mut self, x: &[f64], _: Vector3<f64>, out: &mut [f64]) {
        self.rls.predict(x, out);
    }
    fn uncertainty(&self, out: &mut [f64]) -> bool {
        self.stats.std_dev(out)
    }
}

#[derive(Debug)]
struct SemiAdaptive {
    net: Mlp,
    rls: RlsPaa,
    h: Vec<f64>,
    stats: ErrorEma,
}

impl MotionModel for SemiAdaptive {
    fn kind(&self) -> PredictorKind {
        PredictorKind::SemiAdaptive
    }
    fn adapt(&mut self, x: &[f64], future: &[f64]) -> bool {
        self.net.features(x, &mut self.h);
        let e = self.rls.update(&self.h, future);
        self.stats.push(e);
        true
    }
    fn predict(&mut self, x: &[f64], _: Vector3<f64>, out: &mut [f64]) {
        self.net.features(x, &mut self.h);
        self.rls.predict(&self.h, out);
    }
    fn uncertainty(&self, out: &mut [f64]) -> bool {
        self.stats.std_dev(out)
    }
}
