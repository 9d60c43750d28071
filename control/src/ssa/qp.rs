//! The SSA projection QP on clarabel, one pre-built solver per number of safety rows.
//!
//! `min (u − u_ref)ᵀ Q (u − u_ref)  s.t.  lo ≤ u ≤ hi,  L_i u ≤ S_i (i < k)` with 6 variables.
//! clarabel takes `½xᵀPx + qᵀx` with `Ax + s = b, s ≥ 0`, so `P = 2Q`, `q = −2Q u_ref`,
//! `A = [I; −I; L]`, `b = [hi; −lo; S]`. Every solver is set up once (presolve, zero dropping and
//! equilibration off, so data updates keep the sparsity pattern and are always accepted); per
//! cycle only `q`, `A` and `b` values are overwritten in pre-sized vectors and `solve` runs.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{RowSVector, SMatrix};

use crate::robot::{DOF, JointVector};

/// A safety row `L u ≤ S`.
pub(crate) type Row = RowSVector<f64, DOF>;

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .equilibrate_enable(false)
        .max_iter(60)
        .build()
        .expect("static clarabel settings are valid")
}

/// Column-major dense pattern of `A = [I; −I; L(k×6)]`.
fn a_pattern(k: usize) -> CscMatrix<f64> {
    let m = 2 * DOF + k;
    let mut colptr = Vec::with_capacity(DOF + 1);
    let mut rowval = Vec::with_capacity(DOF * (2 + k));
    let mut nzval = Vec::with_capacity(DOF * (2 + k));
    colptr.push(0);
    for j in 0..DOF {
        rowval.push(j);
        nzval.push(1.0);
        rowval.push(DOF + j);
        nzval.push(-1.0);
        for i in 0..k {
            rowval.push(2 * DOF + i);
            nzval.push(1.0);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, DOF, colptr, rowval, nzval)
}

fn p_upper(q: &SMatrix<f64, DOF, DOF>) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..DOF {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(2.0 * q[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(DOF, DOF, colptr, rowval, nzval)
}

/// Pre-built solvers for 0..=max_rows safety rows.
pub(crate) struct ProjectionQp {
    q_weight: SMatrix<f64, DOF, DOF>,
    solvers: Vec<DefaultSolver<f64>>,
    q_buf: Vec<f64>,
    a_buf: Vec<f64>,
    b_buf: Vec<f64>,
}

impl std::fmt::Debug for ProjectionQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProjectionQp")
            .field("max_rows", &(self.solvers.len() - 1))
            .finish()
    }
}

impl ProjectionQp {
    /// Sets up one solver per row count. Allocates; call once.
    pub(crate) fn new(q_weight: SMatrix<f64, DOF, DOF>, max_rows: usize) -> Self {
        let p = p_upper(&q_weight);
        let q0 = vec![0.0; DOF];
        let solvers = (0..=max_rows)
            .map(|k| {
                let a = a_pattern(k);
                let b = vec![1.0; 2 * DOF + k];
                let cones = [SupportedConeT::NonnegativeConeT(2 * DOF + k)];
                DefaultSolver::new(&p, &q0, &a, &b, &cones, settings())
                    .expect("SSA QP dimensions are consistent")
            })
            .collect();
        Self {
            q_weight,
            solvers,
            q_buf: vec![0.0; DOF],
            a_buf: Vec::with_capacity(DOF * (2 + max_rows)),
            b_buf: Vec::with_capacity(2 * DOF + max_rows),
        }
    }

    /// Largest number of safety rows a solve accepts.
    pub(crate) fn max_rows(&self) -> usize {
        self.solvers.len() - 1
    }

    /// Solves (`None`: infeasible or solver failure) with the first `rows.len()` rows (≤ `max_rows`). No allocation on our side; see
    /// docs/planners.md for what clarabel's `solve` itself does.
    pub(crate) fn solve(
        &mut self,
        u_ref: &JointVector,
        lo: &JointVector,
        hi: &JointVector,
        rows: &[(Row, f64)],
    ) -> Option<JointVector> {
        let k = rows.len();
        debug_assert!(k <= self.max_rows());
        let lin = -2.0 * self.q_weight * u_ref;
        self.q_buf.clear();
        self.q_buf.extend(lin.iter());
        self.a_buf.clear();
        for j in 0..DOF {
            self.a_buf.push(1.0);
            self.a_buf.push(-1.0);
            self.a_buf.extend(rows.iter().map(|(l, _)| l[j]));
        }
        self.b_buf.clear();
        self.b_buf.extend(hi.iter());
        self.b_buf.extend(lo.iter().map(|v| -v));
        self.b_buf.extend(rows.iter().map(|(_, s)| *s));
        let solver = &mut self.solvers[k];
        let updated = solver
            .update_q(&self.q_buf)
            .and_then(|_| solver.update_A(&self.a_buf))
            .and_then(|_| solver.update_b(&self.b_buf));
        if updated.is_err() {
            return None;
        }
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                Some(JointVector::from_row_slice(&solver.solution.x))
            }
            _ => None,
        }
    }
}
