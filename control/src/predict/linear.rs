//! Linear regression `x(k+1) = θᵀ φ` with `φ = [x*(k); a]` (eq. 2), trained by SGD (eqs. 3–4).

// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::training::{TrainPart, TrainProgress, TrainingSet};
use super::{PredictError, SgdConfig};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// The linear model. `weights` is `θᵀ` (3M × (3N+1)), i.e. one row per output, so RLS-PAA adapts
/// it directly as `y = W φ`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    /// `θᵀ`, outputs × regressor length.
    pub weights: DMatrix<f64>,
}

impl LinearModel {
    /// `out = θᵀ φ` (no allocation).
    pub fn predict(&self, phi: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self
                .weights
                .row(i)
                .iter()
                .zip(phi)
                .map(|(w, x)| w * x)
                .sum();
        }
    }

    /// SGD on `E = ‖x(k+1) − θᵀφ‖²` from `θ = 0`: each step averages the gradient over
    /// `batch_size` shuffled windows (eq. 4 with `m = batch_size`). Reports the epoch's mean loss.
    pub fn train(
        set: &TrainingSet,
        sgd: &SgdConfig,
        progress: &mut dyn FnMut(TrainProgress),
    ) -> Result<Self, PredictError> {
        if set.is_empty() {
            return Err(PredictError::Training("no training windows".into()));
        }
        let (n_in, n_out) = (set.input_len(), set.output_len());
        let mut w = DMatrix::<f64>::zeros(n_out, n_in);
        let mut grad = DMatrix::<f64>::zeros(n_out, n_in);
        let mut order: Vec<usize> = (0..set.len()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(sgd.seed);
        let mut e = vec![0.0; n_out];
        for epoch in 0..sgd.epochs {
            order.shuffle(&mut rng);
            let mut loss = 0.0;
            for batch in order.chunks(sgd.batch_size) {
                grad.fill(0.0);
                for &idx in batch {
                    let (x, y) = (set.input(idx), set.target(idx));
                    for i in 0..n_out {
                        let pred: f64 = w.row(i).iter().zip(x).map(|(a, b)| a * b).sum();
                        e[i] = y[i] - pred;
                        loss += e[i] * e[i];
                    }
                    // ∇E = −2 e φᵀ
                    for j in 0..n_in {
                        for i in 0..n_out {
                            grad[(i, j)] += e[i] * x[j];
                        }
                    }
                }
                let step = 2.0 * sgd.learning_rate / batch.len() as f64;
                w.zip_apply(&grad, |wi, gi| *wi += step * gi);
            }
            let loss = loss / set.len() as f64;
            if !loss.is_finite() {
                return Err(PredictError::Training(format!(
                    "linear SGD diverged at epoch {}",
                    epoch + 1
                )));
            }
            progress(TrainProgress {
                part: TrainPart::Linear,
                epoch: epoch + 1,
                epochs: sgd.epochs,
                loss,
            });
        }
        Ok(LinearModel { weights: w })
    }
}
