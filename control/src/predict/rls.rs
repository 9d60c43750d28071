//! RLS-PAA with two forgetting factors (eqs. 8–9), written once for any feature vector.
//!
//! The model is `y = W h` with `W ∈ R^{m×n}` (m = 3M outputs, n features). Stacking the rows of
//! `W` into `θ` gives the paper's form `y = Φᵀ θ` with `Φ = I_m ⊗ h`. With `F0 = c·I` the gain
//! stays `F(k) = I_m ⊗ P(k)` for every `k` (notes §4.2), so only the n×n matrix `P` is stored
//! and updated:
//!
//! ```text
//! s      = hᵀ P h
//! P(k+1) = (1/λ1) · [ P − λ2 · P h hᵀ P / (λ1 + λ2 s) ]        (eq. 9, reduced)
//! e      = y − W h                                               (a-priori error)
//! W(k+1) = W + e · (P(k+1) h)ᵀ,   P(k+1) h = P h / (λ1 + λ2 s)   (eq. 8 with F(k+1), Alg. 1 order)
//! ```
//!
//! Gain convention: the parameter step uses the *updated* gain `F(k+1)` as Algorithm 1 does
//! ("update F, then adapt θ"); for `λ2 = 1` this is ordinary exponentially weighted RLS. For
//! `λ2 = 0`, `λ1 = 1` it is the constant-gain algorithm `W += e (F0 h)ᵀ`.
//!
//! [`NaiveRls`] is the same algorithm on the full `(mn)×(mn)` gain, kept as the test oracle and
//! the benchmark baseline.

use nalgebra::{DMatrix, DVector, DVectorView};
use serde::{Deserialize, Serialize};

use crate::params::{ParamErrors, Range};

/// Protection against covariance wind-up (notes §4.3): with `λ1 < 1` and an input that does not
/// excite every direction (a person standing still), `P` grows by `1/λ1` per step in the
/// unexcited directions and the gain explodes when motion resumes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindupGuard {
    /// `trace(P)` is bounded by `max_trace_factor · trace(P0)`: when an update exceeds it, `P` is
    /// scaled back onto the bound. 1.0 means "never more uncertain than at start"; > 0 (+∞ turns
    /// the bound off; a bound ≤ 0 would scale `P` to zero or below).
    pub max_trace_factor: f64,
    /// Re-symmetrise `P ← (P + Pᵀ)/2` after every update (rounding otherwise breaks symmetry).
    pub symmetrise: bool,
    /// Updates with `‖h‖² <` this are skipped entirely (no information, only forgetting); ≥ 0.
    pub min_excitation: f64,
}

impl Default for WindupGuard {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl WindupGuard {
    /// The default guard: trace bounded by the initial trace, symmetrised, skip `h ≈ 0`.
    pub const DEFAULT: WindupGuard = WindupGuard {
        max_trace_factor: 1.0,
        symmetrise: true,
        min_excitation: 1e-18,
    };
    /// No guard (tests only: shows the wind-up it prevents).
    pub const OFF: WindupGuard = WindupGuard {
        max_trace_factor: f64::INFINITY,
        symmetrise: false,
        min_excitation: 0.0,
    };

    /// Checks the fields (keys `max_trace_factor`, `min_excitation`).
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        // +∞ is the documented "no bound", so this one is not a finite range (and NaN fails).
        if self.max_trace_factor.is_nan() || self.max_trace_factor <= 0.0 {
            e.push(
                "max_trace_factor",
                format!("must be > 0 (inf: no bound), got {}", self.max_trace_factor),
            );
        }
        e.check("min_excitation", self.min_excitation, Range::NON_NEGATIVE);
        e.into_result()
    }
}

/// Reduced RLS-PAA state: `W` (m×n), `P` (n×n) and preallocated scratch. `update` and `predict`
/// do not allocate.
#[derive(Debug, Clone)]
pub struct RlsPaa {
    w: DMatrix<f64>,
    p: DMatrix<f64>,
    lambda1: f64,
    lambda2: f64,
    max_trace: f64,
    guard: WindupGuard,
    ph: DVector<f64>,
    e: DVector<f64>,
    updates: u64,
    guard_hits: u64,
    skipped: u64,
}

impl RlsPaa {
    /// Starts from parameters `w0` (m×n) with `P0 = initial_gain · I`.
    pub fn new(
        w0: DMatrix<f64>,
        lambda1: f64,
        lambda2: f64,
        initial_gain: f64,
        guard: WindupGuard,
    ) -> Self {
        let (m, n) = w0.shape();
        RlsPaa {
            w: w0,
            p: DMatrix::identity(n, n) * initial_gain,
            lambda1,
            lambda2,
            max_trace: guard.max_trace_factor * initial_gain * n as f64,
            guard,
            ph: DVector::zeros(n),
            e: DVector::zeros(m),
            updates: 0,
            guard_hits: 0,
            skipped: 0,
        }
    }

    /// Feature length n.
    pub fn features(&self) -> usize {
        self.w.ncols()
    }

    /// Output length m.
    pub fn outputs(&self) -> usize {
        self.w.nrows()
    }

    /// `out = W h`.
    pub fn predict(&self, h: &[f64], out: &mut [f64]) {
        let hv = DVectorView::from_slice(h, self.features());
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.w.row(i).tr_dot(&hv);
        }
    }

    /// One adaptation step on the pair `(h, y)`; returns the a-priori error `y − W h`
    /// (before the update). No allocation.
    pub fn update(&mut self, h: &[f64], y: &[f64]) -> &[f64] {
        let n = self.features();
        let hv = DVectorView::from_slice(h, n);
        for (i, yi) in y.iter().enumerate() {
            self.e[i] = yi - self.w.row(i).tr_dot(&hv);
        }
        if hv.norm_squared() < self.guard.min_excitation {
            self.skipped += 1;
            return self.e.as_slice();
        }
        self.ph.gemv(1.0, &self.p, &hv, 0.0);
        let s = hv.dot(&self.ph);
        let denom = self.lambda1 + self.lambda2 * s;
        let c = self.lambda2 / denom;
        let inv_l1 = 1.0 / self.lambda1;
        if self.guard.symmetrise {
            // P ← (P − c·(ph_i·ph_j))/λ1, column by column (contiguous). Because IEEE products
            // commute, entry (i, j) and (j, i) get bit-identical values: a symmetric P stays
            // exactly symmetric, which is the re-symmetrisation fused into the update.
            let ph = self.ph.as_slice();
            let p = self.p.as_mut_slice(); // column-major, n×n
            for (col, &phj) in p.chunks_exact_mut(n).zip(ph) {
                for (pij, &phi) in col.iter_mut().zip(ph) {
                    *pij = (*pij - c * (phi * phj)) * inv_l1;
                }
            }
        } else {
            self.p.ger(-c, &self.ph, &self.ph, 1.0);
            self.p.scale_mut(inv_l1);
        }
        // gain = P(k+1) h = ph / denom ; W ← W + e gainᵀ
        self.ph.scale_mut(1.0 / denom);
        self.w.ger(1.0, &self.e, &self.ph, 1.0);
        let tr = self.p.trace();
        if tr > self.max_trace {
            self.p.scale_mut(self.max_trace / tr);
            self.guard_hits += 1;
        }
        self.updates += 1;
        self.e.as_slice()
    }

    /// Current parameters `W`.
    pub fn weights(&self) -> &DMatrix<f64> {
        &self.w
    }

    /// Current reduced gain `P` (the full gain is `I_m ⊗ P`).
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// `hᵀ P h` for a feature vector (the gain in the direction of `h`; allocation-free).
    pub fn gain_along(&self, h: &[f64]) -> f64 {
        let hv = DVectorView::from_slice(h, self.features());
        (&self.p * hv).dot(&hv)
    }

    /// Updates applied.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Updates after which the trace bound rescaled `P`.
    pub fn guard_hits(&self) -> u64 {
        self.guard_hits
    }

    /// Updates skipped for lack of excitation.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }
}

/// The textbook RLS-PAA on the full parameter vector `θ ∈ R^{mn}` (rows of `W` stacked) with the
/// full gain `F ∈ R^{mn×mn}` and an m×m inverse per step. O(n²m³) per step and it allocates: a
/// verification oracle and benchmark baseline, not for the control loop.
#[derive(Debug, Clone)]
pub struct NaiveRls {
    theta: DVector<f64>,
    f: DMatrix<f64>,
    m: usize,
    n: usize,
    lambda1: f64,
    lambda2: f64,
}

impl NaiveRls {
    /// Same start as [`RlsPaa::new`]: `θ` = rows of `w0`, `F0 = c·I`.
    pub fn new(w0: &DMatrix<f64>, lambda1: f64, lambda2: f64, initial_gain: f64) -> Self {
        let (m, n) = w0.shape();
        let theta = DVector::from_iterator(
            m * n,
            (0..m)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| w0[(i, j)]),
        );
        NaiveRls {
            theta,
            f: DMatrix::identity(m * n, m * n) * initial_gain,
            m,
            n,
            lambda1,
            lambda2,
        }
    }

    /// One step of eqs. 8–9 on the full matrices: `S = λ1 I + λ2 ΦᵀFΦ` (m×m) is inverted and the
    /// whole `F` is updated. `FΦ` is gathered column-block by column-block because `Φ = I_m ⊗ h`
    /// (the only concession to structure; the rank-m update of `F` is done in full).
    pub fn update(&mut self, h: &[f64], y: &[f64]) {
        let (m, n) = (self.m, self.n);
        let hv = DVector::from_column_slice(h);
        // FΦ: column i = F[:, i·n..(i+1)·n] h
        let mut fphi = DMatrix::zeros(m * n, m);
        for i in 0..m {
            fphi.set_column(i, &(self.f.columns(i * n, n) * &hv));
        }
        // Φᵀ v for v ∈ R^{mn}: the m dot products of h with the blocks of v.
        let phit = |v: &DVector<f64>| DVector::from_fn(m, |i, _| v.rows(i * n, n).dot(&hv));
        let mut phit_fphi = DMatrix::zeros(m, m);
        for j in 0..m {
            phit_fphi.set_column(j, &phit(&fphi.column(j).into_owned()));
        }
        let e = DVector::from_column_slice(y) - phit(&self.theta);
        let s = DMatrix::identity(m, m) * self.lambda1 + phit_fphi * self.lambda2;
        let s_inv = s
            .try_inverse()
            .expect("λ1 I + λ2 ΦᵀFΦ is positive definite");
        let k = &fphi * s_inv;
        self.f.gemm(-self.lambda2, &k, &fphi.transpose(), 1.0);
        self.f /= self.lambda1;
        // θ += F(k+1) Φ e, Φ e = e ⊗ h
        let phi_e = DVector::from_fn(m * n, |r, _| e[r / n] * h[r % n]);
        self.theta += &self.f * phi_e;
    }

    /// `W` rebuilt from `θ`.
    pub fn weights(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.m, self.n, |i, j| self.theta[i * self.n + j])
    }

    /// The full gain `F`.
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_matrix(rng: &mut ChaCha8Rng, m: usize, n: usize, s: f64) -> DMatrix<f64> {
        DMatrix::from_fn(m, n, |_, _| rng.random_range(-s..s))
    }

    #[test]
    fn reduced_equals_full_matrix_rls_over_600_steps() {
        // m = 3M = 9 outputs, n = 21 features (the full filter has 189 parameters; 41 features as
        // in the network make the naive filter too slow for a debug-build unit test; the benchmark
        // runs both at n = 41).
        let (m, n) = (9, 21);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let w0 = random_matrix(&mut rng, m, n, 0.1);
        let w_true = random_matrix(&mut rng, m, n, 1.0);
        let mut fast = RlsPaa::new(
            w0.clone(),
            0.998,
            1.0,
            1000.0,
            WindupGuard {
                symmetrise: true,
                ..WindupGuard::OFF
            },
        );
        let mut slow = NaiveRls::new(&w0, 0.998, 1.0, 1000.0);
        for _ in 0..600 {
            let h: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let hv = DVector::from_column_slice(&h);
            let y: Vec<f64> = (&w_true * &hv)
                .iter()
                .map(|v| v + rng.random_range(-0.01..0.01))
                .collect();
            fast.update(&h, &y);
            slow.update(&h, &y);
        }
        let wf = fast.weights();
        let ws = slow.weights();
        let rel = (wf - &ws).norm() / ws.norm();
        assert!(rel < 1e-8, "θ relative difference {rel}");
        // F stays I ⊗ P
        let mut kron = DMatrix::zeros(m * n, m * n);
        for i in 0..m {
            kron.view_mut((i * n, i * n), (n, n)).copy_from(fast.gain());
        }
        let frel = (&kron - slow.gain()).norm() / slow.gain().norm();
        assert!(frel < 1e-8, "F − I⊗P relative {frel}");
        // and it learned the true parameters (oracle: the generating matrix)
        assert!((wf - &w_true).norm() / w_true.norm() < 0.05);
    }

    #[test]
    fn general_lambda2_matches_full_matrix() {
        let (m, n) = (3, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let w0 = random_matrix(&mut rng, m, n, 1.0);
        let mut fast = RlsPaa::new(w0.clone(), 0.99, 0.6, 10.0, WindupGuard::OFF);
        let mut slow = NaiveRls::new(&w0, 0.99, 0.6, 10.0);
        for _ in 0..500 {
            let h: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let y: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..1.0)).collect();
            fast.update(&h, &y);
            slow.update(&h, &y);
        }
        let ws = slow.weights();
        let rel = (fast.weights() - &ws).norm() / ws.norm();
        assert!(rel < 1e-8, "relative {rel}");
    }

    #[test]
    fn hand_checked_scalar_step() {
        // m = n = 1, P0 = 10, λ1 = 0.5, λ2 = 1, h = 2, y = 3, w0 = 0:
        // s = 40, denom = 40.5, P1 = (10 − 400/40.5)/0.5 = 0.2469…, gain = 20/40.5, w1 = 3·20/40.5
        let mut r = RlsPaa::new(DMatrix::zeros(1, 1), 0.5, 1.0, 10.0, WindupGuard::OFF);
        let e = r.update(&[2.0], &[3.0])[0];
        assert_eq!(e, 3.0);
        assert!((r.gain()[(0, 0)] - (10.0 - 400.0 / 40.5) / 0.5).abs() < 1e-12);
        assert!((r.weights()[(0, 0)] - 60.0 / 40.5).abs() < 1e-12);
        // constant gain (λ1 = 1, λ2 = 0): P stays, w += e·P·h
        let mut c = RlsPaa::new(DMatrix::zeros(1, 1), 1.0, 0.0, 0.1, WindupGuard::OFF);
        c.update(&[2.0], &[3.0]);
        assert_eq!(c.gain()[(0, 0)], 0.1);
        assert!((c.weights()[(0, 0)] - 0.6).abs() < 1e-12);
    }

    #[test]
    fn windup_guard_bounds_gain_on_stationary_input() {
        let (m, n) = (3, 6);
        let w_true = DMatrix::from_fn(m, n, |i, j| (i as f64 + 1.0) * 0.1 - j as f64 * 0.05);
        let h_still = [0.8, -0.2, 0.5, 0.1, 0.0, 1.0];
        let y_still: Vec<f64> = (&w_true * DVector::from_column_slice(&h_still))
            .iter()
            .copied()
            .collect();
        let mut guarded = RlsPaa::new(
            DMatrix::zeros(m, n),
            0.998,
            1.0,
            1000.0,
            WindupGuard::DEFAULT,
        );
        let mut unguarded = RlsPaa::new(DMatrix::zeros(m, n), 0.998, 1.0, 1000.0, WindupGuard::OFF);
        // 30 000 steps = 25 min at 20 Hz of a person standing still.
        for _ in 0..30_000 {
            guarded.update(&h_still, &y_still);
            unguarded.update(&h_still, &y_still);
        }
        let bound = 1000.0 * n as f64 * (1.0 + 1e-12);
        assert!(guarded.gain().trace() <= bound);
        assert!(guarded.guard_hits() > 0);
        assert!(
            unguarded.gain().trace() > 1e10,
            "the unguarded filter must wind up"
        );
        let p = guarded.gain();
        assert!((p - p.transpose()).norm() == 0.0);
        assert!(p.clone().cholesky().is_some(), "P stays positive definite");
        // Excitation returns: the guarded filter converges to the true model without blowing up.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut worst: f64 = 0.0;
        for _ in 0..400 {
            let h: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let y: Vec<f64> = (&w_true * DVector::from_column_slice(&h))
                .iter()
                .map(|v| v + rng.random_range(-0.01..0.01))
                .collect();
            guarded.update(&h, &y);
            worst = worst.max(guarded.weights().norm());
        }
        assert!(
            worst < 10.0 * w_true.norm(),
            "parameters stayed bounded: {worst}"
        );
        assert!((guarded.weights() - &w_true).norm() / w_true.norm() < 0.05);
    }
}
