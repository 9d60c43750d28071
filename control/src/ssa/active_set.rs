//! An exact dense dual active-set solver for the SSA projection QP (Goldfarb & Idnani).
//!
//! ```text
//! min (u − u_ref)ᵀ Q (u − u_ref)   s.t.  L_i u ≤ S_i (i < k),   lo ≤ u ≤ hi      (6 variables)
//! ```
//!
//! **Why not only clarabel.** The projection runs every control cycle. An interior-point solve
//! takes ~11 iterations on a sparse KKT system and allocates inside `solve`, and it was the
//! cycle-time tail (p99) of the controller. With 6 variables at most 6 constraints are active
//! at a vertex, and the dual active-set method of D. Goldfarb and A. Idnani, "A numerically
//! stable dual method for solving strictly convex quadratic programs", *Mathematical
//! Programming* 27 (1983) 1–33, reaches the exact optimum in a handful of rank-one updates on
//! 6×6 matrices: no allocation, a bounded number of steps. clarabel stays behind it for the
//! cases this solver declines ([`ActiveSetOutcome::Failed`]).
//!
//! **Method.** The constraints are written `nᵢᵀu ≥ bᵢ` (row `i`: `n = −Lᵢᵀ`, `b = −Sᵢ`; the
//! upper bound of joint `j`: `n = −e_j`, `b = −hi_j`; the lower bound: `n = e_j`, `b = lo_j`).
//! Start at the unconstrained optimum `u = u_ref` with no active constraint (dual feasible,
//! primal maybe not). Repeatedly pick the most violated constraint `p` and move primal and dual
//! variables so that `p` becomes active while the active multipliers stay ≥ 0 — dropping a
//! constraint whose multiplier reaches 0 on the way (partial step). With `Q = L Lᵀ` (Cholesky,
//! once at construction) and the active normals `N`, the solver keeps `J = L⁻ᵀ P` and an upper
//! triangular `R` with `Jᵀ N = [R; 0]` (`P` orthogonal), updated with Givens reflections. Then
//! the primal step direction is `z = J₂ J₂ᵀ n_p` and the dual one `r = R⁻¹ J₁ᵀ n_p`; the full
//! step length is `−s_p / ‖J₂ᵀ n_p‖²`. A violated normal that depends on the active ones
//! (`z = 0`: a duplicate row, a row parallel to an active bound) gets a pure dual step that
//! trades it for the active constraint it depends on. The objective grows with every step of
//! non-zero length, so active sets do not repeat in exact arithmetic; [`MAX_STEPS`] bounds the
//! numerical case (zero-length steps at degenerate vertices).
//!
//! **Infeasibility.** When `p` cannot be made active (no primal direction, no multiplier to
//! release), `(−r, 1)` is a Farkas certificate: a non-negative combination of the active
//! constraints and `p` whose normal cancels. It is re-checked in floating point against the
//! box (every feasible command lies in it); only a certificate that holds with margin is
//! reported as [`ActiveSetOutcome::Infeasible`], a doubtful one as a failure (clarabel decides).
//!
//! **Failure** (hand over to clarabel): the step limit, a new column of `R` that vanishes
//! numerically although `z ≠ 0` passed (a nearly dependent normal), a doubtful infeasibility
//! certificate, or non-finite data. None of these occurred in the benchmark scenario nor in
//! 3000 random problems of up to 24 rows (at most 18 steps there).

use nalgebra::{SMatrix, SVector};

use super::MAX_SAFETY_ROWS;
use super::qp::Row;
use crate::robot::{DOF, JointVector};

/// Most constraints one solve handles: the safety rows and two bounds per joint.
const MAX_CONSTRAINTS: usize = MAX_SAFETY_ROWS + 2 * DOF;

/// Most active-set changes (additions and drops) one solve makes before it gives up. A vertex
/// of 6 variables has at most 6 active constraints; the SSA problems take 1–10 steps.
pub(crate) const MAX_STEPS: u32 = 64;

/// A constraint is violated when `nᵀu − b < −FEAS_TOL·(1 + |b|)`. Far below the controller's
/// own acceptance tolerance on the rows (1e-7 relative); bounds are clamped afterwards.
const FEAS_TOL: f64 = 1e-10;

/// A new normal is dependent on the active ones when the part of `Jᵀn` outside the active
/// span is below this fraction of `‖Jᵀn‖`.
const DEPENDENCE_TOL: f64 = 1e-10;

type Mat = SMatrix<f64, DOF, DOF>;
type Vec6 = SVector<f64, DOF>;

/// Why the active-set method declined a problem (clarabel then solves it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ActiveSetFailure {
    /// `max_steps` active-set changes without reaching the optimum.
    StepLimit,
    /// A constraint to add is numerically a combination of the active ones (the new column of
    /// `R` vanishes), or the infeasibility certificate does not hold with margin.
    Degenerate,
    /// More rows than [`MAX_SAFETY_ROWS`], or non-finite data.
    BadInput,
}

/// The result of one active-set solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ActiveSetOutcome {
    /// The exact optimum (every constraint met within `FEAS_TOL`).
    Solved {
        /// The projected command.
        u: JointVector,
        /// Active-set changes made.
        steps: u32,
    },
    /// No command meets every constraint (a verified Farkas certificate).
    Infeasible {
        /// Active-set changes made.
        steps: u32,
    },
    /// Declined; solve with clarabel.
    Failed {
        /// Why.
        reason: ActiveSetFailure,
        /// Active-set changes made.
        steps: u32,
    },
}

/// The Goldfarb–Idnani solver for one weighting `Q`. Holds only `J₀ = L⁻ᵀ`; every solve works
/// on stack copies (no allocation, no state between cycles).
#[derive(Debug, Clone)]
pub(crate) struct ActiveSetQp {
    j0: Mat,
    /// Active-set changes allowed per solve ([`MAX_STEPS`]; lowered only by tests).
    pub(crate) max_steps: u32,
}

/// The constraints of one solve in the `nᵀu ≥ b` form, indexed `0..k` (rows), `k..k+6` (upper
/// bounds), `k+6..k+12` (lower bounds).
struct Constraints<'a> {
    rows: &'a [(Row, f64)],
    lo: &'a JointVector,
    hi: &'a JointVector,
}

impl Constraints<'_> {
    fn len(&self) -> usize {
        self.rows.len() + 2 * DOF
    }

    fn normal(&self, i: usize) -> Vec6 {
        let k = self.rows.len();
        if i < k {
            -self.rows[i].0.transpose()
        } else if i < k + DOF {
            -Vec6::ith(i - k, 1.0)
        } else {
            Vec6::ith(i - k - DOF, 1.0)
        }
    }

    fn rhs(&self, i: usize) -> f64 {
        let k = self.rows.len();
        if i < k {
            -self.rows[i].1
        } else if i < k + DOF {
            -self.hi[i - k]
        } else {
            self.lo[i - k - DOF]
        }
    }

    /// `nᵢᵀu − bᵢ`, negative when violated.
    fn slack(&self, i: usize, u: &JointVector) -> f64 {
        let k = self.rows.len();
        if i < k {
            self.rows[i].1 - (self.rows[i].0 * u)[0]
        } else if i < k + DOF {
            self.hi[i - k] - u[i - k]
        } else {
            u[i - k - DOF] - self.lo[i - k - DOF]
        }
    }
}

/// Applies the plane reflection `[c s; s −c]` to `(a, b)`.
fn reflect(c: f64, s: f64, a: f64, b: f64) -> (f64, f64) {
    (c * a + s * b, s * a - c * b)
}

/// The working set of one solve: `J`, `R`, the active constraints and their multipliers.
/// Position `iq` (one past the active ones) holds the constraint being added.
struct WorkingSet {
    j: Mat,
    r: Mat,
    active: [usize; DOF + 1],
    mult: [f64; DOF + 1],
    iq: usize,
    r_norm: f64,
    is_active: [bool; MAX_CONSTRAINTS],
}

impl WorkingSet {
    /// Makes `J₂ᵀn` (the part of `d = Jᵀn` below row `iq`) a multiple of the first unit vector
    /// by rotating the columns `iq..` of `J`, and appends `d[..=iq]` as the new column of `R`.
    /// `false` when the new diagonal entry vanishes (dependent normal): nothing is changed then
    /// beyond an orthogonal rotation of `J₂`, which keeps the invariants.
    fn add(&mut self, d: &mut Vec6, constraint: usize) -> bool {
        let iq = self.iq;
        for c in (iq + 1..DOF).rev() {
            let (a, b) = (d[c - 1], d[c]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (cs, sn) = (a / h, b / h);
            d[c - 1] = h;
            d[c] = 0.0;
            for row in 0..DOF {
                let (x, y) = reflect(cs, sn, self.j[(row, c - 1)], self.j[(row, c)]);
                self.j[(row, c - 1)] = x;
                self.j[(row, c)] = y;
            }
        }
        if d[iq].abs() <= f64::EPSILON * self.r_norm * 1e3 {
            return false;
        }
        for row in 0..=iq {
            self.r[(row, iq)] = d[row];
        }
        self.r_norm = self.r_norm.max(d[iq].abs());
        self.active[iq] = constraint;
        self.is_active[constraint] = true;
        self.iq += 1;
        true
    }

    /// Removes the active constraint at position `pos` (< `iq`); the constraint being added
    /// (position `iq`) moves down with its multiplier. `R` is made triangular again with
    /// rotations of neighbouring rows, mirrored on the columns of `J`.
    fn drop(&mut self, pos: usize) {
        let iq = self.iq;
        self.is_active[self.active[pos]] = false;
        for i in pos..iq {
            self.active[i] = self.active[i + 1];
            self.mult[i] = self.mult[i + 1];
            if i + 1 < iq {
                for row in 0..DOF {
                    self.r[(row, i)] = self.r[(row, i + 1)];
                }
            }
        }
        for row in 0..DOF {
            self.r[(row, iq - 1)] = 0.0;
        }
        self.iq -= 1;
        let iq = self.iq;
        for c in pos..iq {
            let (a, b) = (self.r[(c, c)], self.r[(c + 1, c)]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (cs, sn) = (a / h, b / h);
            self.r[(c, c)] = h;
            self.r[(c + 1, c)] = 0.0;
            for col in c + 1..iq {
                let (x, y) = reflect(cs, sn, self.r[(c, col)], self.r[(c + 1, col)]);
                self.r[(c, col)] = x;
                self.r[(c + 1, col)] = y;
            }
            for row in 0..DOF {
                let (x, y) = reflect(cs, sn, self.j[(row, c)], self.j[(row, c + 1)]);
                self.j[(row, c)] = x;
                self.j[(row, c + 1)] = y;
            }
        }
    }

    /// `r = R⁻¹ d[..iq]` by back substitution (the dual step direction).
    fn dual_direction(&self, d: &Vec6) -> [f64; DOF] {
        let mut r = [0.0; DOF];
        for i in (0..self.iq).rev() {
            let mut sum = d[i];
            for (c, rc) in r.iter().enumerate().take(self.iq).skip(i + 1) {
                sum -= self.r[(i, c)] * rc;
            }
            r[i] = sum / self.r[(i, i)];
        }
        r
    }
}

impl ActiveSetQp {
    /// Factors `Q` (symmetric positive definite); `None` when it is not.
    pub(crate) fn new(q_weight: &SMatrix<f64, DOF, DOF>) -> Option<Self> {
        let l = q_weight.cholesky()?.unpack();
        let l_inv = l.solve_lower_triangular(&Mat::identity())?;
        let j0 = l_inv.transpose();
        j0.iter().all(|v| v.is_finite()).then_some(Self {
            j0,
            max_steps: MAX_STEPS,
        })
    }

    /// Projects `u_ref` onto `{u : L_i u ≤ S_i, lo ≤ u ≤ hi}` (`lo ≤ hi` expected, at most
    /// [`MAX_SAFETY_ROWS`] rows). Allocation-free; at most `max_steps` active-set changes.
    pub(crate) fn solve(
        &self,
        u_ref: &JointVector,
        lo: &JointVector,
        hi: &JointVector,
        rows: &[(Row, f64)],
    ) -> ActiveSetOutcome {
        let fail = |reason, steps| ActiveSetOutcome::Failed { reason, steps };
        let finite = u_ref
            .iter()
            .chain(lo.iter())
            .chain(hi.iter())
            .all(|v| v.is_finite())
            && rows
                .iter()
                .all(|(l, s)| s.is_finite() && l.iter().all(|v| v.is_finite()));
        if rows.len() > MAX_SAFETY_ROWS || !finite {
            return fail(ActiveSetFailure::BadInput, 0);
        }
        let cons = Constraints { rows, lo, hi };
        let m = cons.len();
        // Normal lengths, to pick the violated constraint by its distance, not its scale.
        let mut inv_norm = [0.0; MAX_CONSTRAINTS];
        for (i, v) in inv_norm.iter_mut().enumerate().take(m) {
            let n = cons.normal(i).norm();
            *v = if n > 0.0 { 1.0 / n } else { 0.0 };
        }
        // Every feasible command lies in the box: |u_j| ≤ box_max_j (certificate check).
        let box_max = Vec6::from_fn(|j, _| lo[j].abs().max(hi[j].abs()));

        let mut ws = WorkingSet {
            j: self.j0,
            r: Mat::zeros(),
            active: [0; DOF + 1],
            mult: [0.0; DOF + 1],
            iq: 0,
            r_norm: 1.0,
            is_active: [false; MAX_CONSTRAINTS],
        };
        let mut u = *u_ref;
        let mut steps = 0u32;
        loop {
            // Step 1: the most violated inactive constraint, by normalised slack.
            let mut p = None;
            let mut worst = 0.0;
            for (i, inv_n) in inv_norm.iter().enumerate().take(m) {
                if ws.is_active[i] {
                    continue;
                }
                let s = cons.slack(i, &u);
                if s >= -FEAS_TOL * (1.0 + cons.rhs(i).abs()) {
                    continue;
                }
                if *inv_n == 0.0 {
                    // A zero row with S < 0: 0 ≤ S fails for every command.
                    return ActiveSetOutcome::Infeasible { steps };
                }
                if s * inv_n < worst {
                    worst = s * inv_n;
                    p = Some(i);
                }
            }
            let Some(p) = p else {
                return ActiveSetOutcome::Solved { u, steps };
            };
            let n_p = cons.normal(p);
            ws.mult[ws.iq] = 0.0;
            ws.active[ws.iq] = p;
            // Step 2: make p active, dropping constraints whose multipliers reach zero.
            loop {
                steps += 1;
                if steps > self.max_steps {
                    return fail(ActiveSetFailure::StepLimit, steps);
                }
                let iq = ws.iq;
                let mut d = ws.j.transpose() * n_p;
                let d2_sq: f64 = (iq..DOF).map(|c| d[c] * d[c]).sum();
                let primal = d2_sq > (DEPENDENCE_TOL * DEPENDENCE_TOL) * d.norm_squared();
                let r = ws.dual_direction(&d);
                // Partial step: the largest dual step keeping the active multipliers ≥ 0.
                let mut t1 = f64::INFINITY;
                let mut drop_pos = 0;
                for (k, rk) in r.iter().enumerate().take(iq) {
                    if *rk > 0.0 && ws.mult[k] / rk < t1 {
                        t1 = ws.mult[k] / rk;
                        drop_pos = k;
                    }
                }
                // Full step: the primal step that makes p active (zᵀn_p = ‖J₂ᵀn_p‖²).
                let t2 = if primal {
                    (-cons.slack(p, &u) / d2_sq).max(0.0)
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if t == f64::INFINITY {
                    return self.certify_infeasible(&cons, &ws, p, &r, &box_max, steps);
                }
                for (mk, rk) in ws.mult.iter_mut().zip(&r).take(iq) {
                    *mk -= t * rk;
                }
                ws.mult[iq] += t;
                if primal {
                    let mut z = Vec6::zeros();
                    for c in iq..DOF {
                        z += ws.j.column(c) * d[c];
                    }
                    u += z * t;
                }
                if t2 <= t1 {
                    if !ws.add(&mut d, p) {
                        return fail(ActiveSetFailure::Degenerate, steps);
                    }
                    break;
                }
                ws.mult[drop_pos] = 0.0;
                ws.drop(drop_pos);
            }
        }
    }

    /// The solve stopped because `p` can be neither reached nor traded for an active
    /// constraint: check `y = (−r, 1) ≥ 0` proves infeasibility in floating point. For any
    /// feasible `u`, `yᵀNᵀu ≥ yᵀb`; with `ρ = n_p − Σ r_k n_k` (zero in exact arithmetic) the
    /// left side is at most `Σ|ρ_j|·max|u_j|`, so `yᵀb` above that (with margin) is a proof.
    fn certify_infeasible(
        &self,
        cons: &Constraints<'_>,
        ws: &WorkingSet,
        p: usize,
        r: &[f64; DOF],
        box_max: &Vec6,
        steps: u32,
    ) -> ActiveSetOutcome {
        let mut rho = cons.normal(p);
        let mut gap = cons.rhs(p);
        let mut scale = cons.rhs(p).abs();
        for (k, rk) in r.iter().enumerate().take(ws.iq) {
            let c = ws.active[k];
            rho -= cons.normal(c) * *rk;
            gap -= rk * cons.rhs(c);
            scale += (rk * cons.rhs(c)).abs();
        }
        let bound = rho.abs().dot(box_max);
        if gap > bound + 1e-9 * (1.0 + scale) {
            ActiveSetOutcome::Infeasible { steps }
        } else {
            ActiveSetOutcome::Failed {
                reason: ActiveSetFailure::Degenerate,
                steps,
            }
        }
    }
}

#[cfg(test)]
mod tests;
