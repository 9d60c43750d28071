//! The feed-forward ReLU network of eq. 5: `f(s) = W [max(0, U s); 1]`, `s = [x*; a; 1]`.

// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::training::{TrainPart, TrainProgress, TrainingSet};
use super::{PredictError, SgdConfig};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A one-hidden-layer ReLU network (the paper's "3-layer" 11-40-9 network).
///
/// `u` is hidden × (inputs + 1) (the last column multiplies the constant 1 of `s`); `w` is
/// outputs × (hidden + 1) (the last column is the output bias, adapted online with the rest of
/// the last layer by the semi-adaptable model).
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// First layer `U`.
    pub u: DMatrix<f64>,
    /// Last layer `W` (the part RLS-PAA adapts).
    pub w: DMatrix<f64>,
}

impl Mlp {
    /// Input length without the bias (3N+1).
    pub fn inputs(&self) -> usize {
        self.u.ncols() - 1
    }

    /// Hidden neurons.
    pub fn hidden(&self) -> usize {
        self.u.nrows()
    }

    /// Outputs (3M).
    pub fn outputs(&self) -> usize {
        self.w.nrows()
    }

    /// He-initialised network, seeded.
    pub fn init(inputs: usize, hidden: usize, outputs: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let nu = Normal::new(0.0, (2.0 / (inputs + 1) as f64).sqrt()).expect("finite");
        let nw = Normal::new(0.0, (1.0 / (hidden + 1) as f64).sqrt()).expect("finite");
        let u = DMatrix::from_fn(hidden, inputs + 1, |_, _| nu.sample(&mut rng));
        let w = DMatrix::from_fn(outputs, hidden + 1, |_, _| nw.sample(&mut rng));
        Mlp { u, w }
    }

    /// Hidden features `[max(0, U [x; 1]); 1]` into `h` (length hidden + 1). No allocation.
    pub fn features(&self, x: &[f64], h: &mut [f64]) {
        let ni = self.inputs();
        for (r, hr) in h.iter_mut().take(self.hidden()).enumerate() {
            let row = self.u.row(r);
            let mut z = row[ni];
            for j in 0..ni {
                z += row[j] * x[j];
            }
            *hr = z.max(0.0);
        }
        h[self.hidden()] = 1.0;
    }

    /// Last layer `out = W h`.
    pub fn head(&self, h: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.w.row(i).iter().zip(h).map(|(a, b)| a * b).sum();
        }
    }

    /// SGD on the L2 loss `‖y − f(s)‖²` by back-propagation, from [`Mlp::init`].
    pub fn train(
        set: &TrainingSet,
        hidden: usize,
        sgd: &SgdConfig,
        progress: &mut dyn FnMut(TrainProgress),
    ) -> Result<Self, PredictError> {
        if set.is_empty() {
            return Err(PredictError::Training("no training windows".into()));
        }
        let (ni, no) = (set.input_len(), set.output_len());
        let mut net = Mlp::init(ni, hidden, no, sgd.seed);
        let mut gu = DMatrix::<f64>::zeros(hidden, ni + 1);
        let mut gw = DMatrix::<f64>::zeros(no, hidden + 1);
        let mut h = vec![0.0; hidden + 1];
        let mut e = vec![0.0; no];
        let mut dh = vec![0.0; hidden];
        let mut order: Vec<usize> = (0..set.len()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(sgd.seed ^ 0x5eed);
        for epoch in 0..sgd.epochs {
            order.shuffle(&mut rng);
            let mut loss = 0.0;
            for batch in order.chunks(sgd.batch_size) {
                gu.fill(0.0);
                gw.fill(0.0);
                for &idx in batch {
                    let (x, y) = (set.input(idx), set.target(idx));
                    net.features(x, &mut h);
                    for i in 0..no {
                        let pred: f64 = net.w.row(i).iter().zip(&h).map(|(a, b)| a * b).sum();
                        e[i] = y[i] - pred;
                        loss += e[i] * e[i];
                    }
                    // −∂E/∂W = 2 e hᵀ ; −∂E/∂h = 2 Wᵀ e (through ReLU)
                    for j in 0..hidden {
                        let mut acc = 0.0;
                        for i in 0..no {
                            acc += net.w[(i, j)] * e[i];
                        }
                        dh[j] = if h[j] > 0.0 { acc } else { 0.0 };
                    }
                    for j in 0..=hidden {
                        for i in 0..no {
                            gw[(i, j)] += e[i] * h[j];
                        }
                    }
                    for c in 0..=ni {
                        let xc = if c < ni { x[c] } else { 1.0 };
                        for r in 0..hidden {
                            gu[(r, c)] += dh[r] * xc;
                        }
                    }
                }
                let step = 2.0 * sgd.learning_rate / batch.len() as f64;
                net.w.zip_apply(&gw, |a, g| *a += step * g);
                net.u.zip_apply(&gu, |a, g| *a += step * g);
            }
            let loss = loss / set.len() as f64;
            if !loss.is_finite() {
                return Err(PredictError::Training(format!(
                    "network SGD diverged at epoch {}",
                    epoch + 1
                )));
            }
            progress(TrainProgress {
                part: TrainPart::NeuralNet,
                epoch: epoch + 1,
                epochs: sgd.epochs,
                loss,
            });
        }
        Ok(net)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_checked_forward() {
        // 2 inputs, 2 hidden, 1 output.
        let net = Mlp {
            u: DMatrix::from_row_slice(2, 3, &[1.0, -1.0, 0.5, -2.0, 0.0, 1.0]),
            w: DMatrix::from_row_slice(1, 3, &[2.0, 3.0, -1.0]),
        };
        let mut h = [0.0; 3];
        net.features(&[1.0, 2.0], &mut h);
        // z1 = 1 − 2 + 0.5 = −0.5 → 0 ; z2 = −2 + 1 = −1 → 0
        assert_eq!(h, [0.0, 0.0, 1.0]);
        net.features(&[3.0, 1.0], &mut h);
        // z1 = 3 − 1 + 0.5 = 2.5 ; z2 = −6 + 1 = −5 → 0
        assert_eq!(h, [2.5, 0.0, 1.0]);
        let mut y = [0.0];
        net.head(&h, &mut y);
        assert_eq!(y[0], 2.0 * 2.5 - 1.0);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        // One SGD step with a tiny learning rate moves the loss by −lr·‖∇‖²: compare the
        // back-propagated step against central differences of the loss.
        let set = TrainingSet::from_rows(3, 2, vec![0.3, -0.7, 1.1], vec![0.5, -0.2]);
        let net = Mlp::init(3, 5, 2, 9);
        let loss = |n: &Mlp| {
            let mut h = vec![0.0; 6];
            let mut y = [0.0; 2];
            n.features(set.input(0), &mut h);
            n.head(&h, &mut y);
            (y[0] - 0.5).powi(2) + (y[1] + 0.2).powi(2)
        };
        let lr = 1e-7;
        let sgd = SgdConfig {
            learning_rate: lr,
            epochs: 1,
            batch_size: 1,
            seed: 9,
        };
        let trained = Mlp::train(&set, 5, &sgd, &mut |_| {}).unwrap();
        let eps = 1e-6;
        for (r, c) in [(0, 0), (2, 3), (4, 1)] {
            let mut p = net.clone();
            p.u[(r, c)] += eps;
            let mut m = net.clone();
            m.u[(r, c)] -= eps;
            let g = (loss(&p) - loss(&m)) / (2.0 * eps);
            let step = trained.u[(r, c)] - net.u[(r, c)];
            assert!(
                (step + lr * g).abs() < 1e-12 + 1e-4 * (lr * g).abs(),
                "U[{r},{c}] step {step} vs {}",
                -lr * g
            );
        }
        for (r, c) in [(0, 0), (1, 5)] {
            let mut p = net.clone();
            p.w[(r, c)] += eps;
            let mut m = net.clone();
            m.w[(r, c)] -= eps;
            let g = (loss(&p) - loss(&m)) / (2.0 * eps);
            let step = trained.w[(r, c)] - net.w[(r, c)];
            assert!((step + lr * g).abs() < 1e-12 + 1e-4 * (lr * g).abs());
        }
    }
}
