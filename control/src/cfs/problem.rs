//! The CFS quadratic program: cost matrices and the fixed-pattern constraint matrix.

use clarabel::algebra::CscMatrix;

use super::{CfsParams, LINKS_PER_OBSTACLE};
use crate::robot::{DOF, JointVector};

/// One scalar residual of the cost, identical for every joint:
/// `r = Σ_k a_k x_{s_k} + c_q0·q0 + c_qd0·q̇0 + c_g·g`, weighted by `w`.
#[derive(Debug, Clone)]
struct Residual {
    coeffs: Vec<(usize, f64)>,
    c_q0: f64,
    c_qd0: f64,
    c_g: f64,
    w: f64,
}

/// Cost structure for one joint (shared by all joints): `½xᵀPx + lᵀx + c`.
#[derive(Debug, Clone)]
pub(super) struct Cost {
    residuals: Vec<Residual>,
    /// Dense H×H scalar Hessian (per joint).
    pub(super) p: Vec<f64>,
    /// Linear term coefficients of q0, q̇0 and g (length H each).
    pub(super) lin_q0: Vec<f64>,
    pub(super) lin_qd0: Vec<f64>,
    pub(super) lin_g: Vec<f64>,
    h: usize,
}

impl Cost {
    pub(super) fn new(p: &CfsParams) -> Self {
        let h = p.horizon;
        let hf = h as f64;
        let dt = p.dt;
        let mut residuals = Vec::new();
        let res = |coeffs: Vec<(usize, f64)>, c_q0: f64, c_qd0: f64, c_g: f64, w: f64| Residual {
            coeffs,
            c_q0,
            c_qd0,
            c_g,
            w,
        };
        // x index s ↔ q_{s+1}.
        for s in 0..h {
            residuals.push(res(vec![(s, 1.0)], 0.0, 0.0, -1.0, p.w_goal / hf));
        }
        residuals.push(res(vec![(h - 1, 1.0)], 0.0, 0.0, -1.0, p.w_terminal));
        for s in 0..h {
            let mut c = vec![(s, 1.0 / dt)];
            let mut c_q0 = 0.0;
            if s == 0 {
                c_q0 = -1.0 / dt;
            } else {
                c.push((s - 1, -1.0 / dt));
            }
            residuals.push(res(c, c_q0, 0.0, 0.0, p.w_vel / hf));
        }
        let a = 1.0 / (dt * dt);
        // t = 0: (q1 − q0 − dt·q̇0)/dt².
        residuals.push(res(vec![(0, a)], -a, -a * dt, 0.0, p.w_acc / hf));
        // t = 1..H−1: (q_{t+1} − 2q_t + q_{t−1})/dt², with q_0 constant.
        for t in 1..h {
            let mut c = vec![(t, a), (t - 1, -2.0 * a)];
            let mut c_q0 = 0.0;
            if t == 1 {
                c_q0 = a;
            } else {
                c.push((t - 2, a));
            }
            residuals.push(res(c, c_q0, 0.0, 0.0, p.w_acc / hf));
        }
        // t = H: (q_{H−1} − q_H)/dt² (q_{H+1} = q_H).
        let last = if h >= 2 {
            vec![(h - 1, -a), (h - 2, a)]
        } else {
            vec![(h - 1, -a)]
        };
        let c_q0 = if h == 1 { a } else { 0.0 };
        residuals.push(res(last, c_q0, 0.0, 0.0, p.w_acc / hf));

        let mut pm = vec![0.0; h * h];
        let mut lin_q0 = vec![0.0; h];
        let mut lin_qd0 = vec![0.0; h];
        let mut lin_g = vec![0.0; h];
        for r in &residuals {
            for &(i, ai) in &r.coeffs {
                for &(k, ak) in &r.coeffs {
                    pm[i * h + k] += 2.0 * r.w * ai * ak;
                }
                lin_q0[i] += 2.0 * r.w * r.c_q0 * ai;
                lin_qd0[i] += 2.0 * r.w * r.c_qd0 * ai;
                lin_g[i] += 2.0 * r.w * r.c_g * ai;
            }
        }
        Self {
            residuals,
            p: pm,
            lin_q0,
            lin_qd0,
            lin_g,
            h,
        }
    }

    /// Exact cost of a trajectory `x` (step-major, `x[s*DOF + j]` = joint j of q_{s+1}).
    pub(super) fn value(
        &self,
        x: &[f64],
        q0: &JointVector,
        qd0: &JointVector,
        g: &JointVector,
    ) -> f64 {
        let mut total = 0.0;
        for j in 0..DOF {
            for r in &self.residuals {
                let mut v = r.c_q0 * q0[j] + r.c_qd0 * qd0[j] + r.c_g * g[j];
                for &(s, a) in &r.coeffs {
                    v += a * x[s * DOF + j];
                }
                total += r.w * v * v;
            }
        }
        total
    }

    /// Upper-triangular CSC of the full Hessian (block-diagonal per joint in step-major
    /// ordering: entry (s,j),(k,j) = p[s][k]), followed by `H` slack variables with the
    /// quadratic weight `slack_quad`.
    pub(super) fn hessian(&self, slack_quad: f64) -> CscMatrix<f64> {
        let h = self.h;
        let n = h * DOF;
        let mut colptr = Vec::with_capacity(n + h + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in 0..n {
            let (k, j) = (col / DOF, col % DOF);
            for s in 0..=k {
                let v = self.p[s * h + k];
                if v != 0.0 {
                    rowval.push(s * DOF + j);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        for s in 0..h {
            rowval.push(n + s);
            nzval.push(slack_quad);
            colptr.push(rowval.len());
        }
        CscMatrix::new(n + h, n + h, colptr, rowval, nzval)
    }
}

/// Row layout of the constraint matrix `A x ≤ b` (x = joints step-major, n = H·DOF, then one
/// slack σ_s ≥ 0 per step for the human rows):
/// `[0,n)` upper position limits, `[n,2n)` lower position limits, `[2n,3n)` forward velocity
/// limits, `[3n,4n)` backward velocity limits, then the *kept* distance rows in candidate order
/// (the human rows of step s also carry `−σ_s`), then `−σ_s ≤ 0`.
///
/// The distance candidates are indexed `c = (s·n_obs + o)·K + k` (step s, obstacle o — the
/// static boxes, then the wrist and the forearm —, k-th closest link). Only the candidates that
/// can bind are rows of the QP (see `CfsPlanner::plan`), so the pattern depends on the kept set.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    pub(super) h: usize,
    pub(super) n_static: usize,
    pub(super) n_obs: usize,
}

impl Layout {
    pub(super) fn new(h: usize, n_static: usize) -> Self {
        Self {
            h,
            n_static,
            n_obs: n_static + 2,
        }
    }

    pub(super) fn n(&self) -> usize {
        self.h * DOF
    }

    pub(super) fn rows_per_step(&self) -> usize {
        self.n_obs * LINKS_PER_OBSTACLE
    }

    /// Number of distance candidates.
    pub(super) fn candidates(&self) -> usize {
        self.h * self.rows_per_step()
    }

    pub(super) fn candidate(&self, s: usize, o: usize, k: usize) -> usize {
        (s * self.n_obs + o) * LINKS_PER_OBSTACLE + k
    }

    /// Step of candidate `c`.
    pub(super) fn step_of(&self, c: usize) -> usize {
        c / self.rows_per_step()
    }

    /// Whether candidate `c` is a human row (carries the step's slack).
    pub(super) fn is_human(&self, c: usize) -> bool {
        (c / LINKS_PER_OBSTACLE) % self.n_obs >= self.n_static
    }

    /// The fixed row `r` (`0..4n`, see the layout above) as `(column, coefficient)` pairs.
    pub(super) fn fixed_row(&self, r: usize) -> [(usize, f64); 2] {
        let n = self.n();
        let (kind, col) = (r / n, r % n);
        let prev = col.checked_sub(DOF);
        let none = (usize::MAX, 0.0);
        match kind {
            0 => [(col, 1.0), none],
            1 => [(col, -1.0), none],
            2 => [(col, 1.0), prev.map_or(none, |p| (p, -1.0))],
            _ => [(col, -1.0), prev.map_or(none, |p| (p, 1.0))],
        }
    }

    /// Fills `a` (pattern and values) with the kept fixed rows and the kept distance rows,
    /// whose coefficients on the joints of their step are `coef[c]`, and the slack rows;
    /// returns the number of rows. Row numbers keep the layout's order.
    pub(super) fn assemble(
        &self,
        kept_fixed: &[bool],
        kept: &[bool],
        coef: &[[f64; DOF]],
        row_of: &mut [usize],
        a: &mut CscMatrix<f64>,
    ) -> usize {
        let (h, n) = (self.h, self.n());
        let mut next = 0;
        for (r, &k) in row_of[..4 * n].iter_mut().zip(kept_fixed) {
            if k {
                *r = next;
                next += 1;
            }
        }
        for (r, &k) in row_of[4 * n..].iter_mut().zip(kept) {
            if k {
                *r = next;
                next += 1;
            }
        }
        let m = next + h;
        a.colptr.clear();
        a.rowval.clear();
        a.nzval.clear();
        a.colptr.push(0);
        let per = self.rows_per_step();
        for col in 0..n {
            let s = col / DOF;
            let mut push = |r: usize, v: f64| {
                if kept_fixed[r] {
                    a.rowval.push(row_of[r]);
                    a.nzval.push(v);
                }
            };
            push(col, 1.0);
            push(n + col, -1.0);
            push(2 * n + col, 1.0);
            if s + 1 < h {
                push(2 * n + col + DOF, -1.0);
            }
            push(3 * n + col, -1.0);
            if s + 1 < h {
                push(3 * n + col + DOF, 1.0);
            }
            for c in s * per..(s + 1) * per {
                if kept[c] {
                    a.rowval.push(row_of[4 * n + c]);
                    a.nzval.push(coef[c][col % DOF]);
                }
            }
            a.colptr.push(a.rowval.len());
        }
        for s in 0..h {
            for c in s * per..(s + 1) * per {
                if kept[c] && self.is_human(c) {
                    a.rowval.push(row_of[4 * n + c]);
                    a.nzval.push(-1.0);
                }
            }
            a.rowval.push(next + s);
            a.nzval.push(-1.0);
            a.colptr.push(a.rowval.len());
        }
        a.m = m;
        a.n = n + h;
        m
    }
}
