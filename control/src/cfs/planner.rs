//! The CFS iteration, the plan bookkeeping and the replanning trigger.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::RowSVector;

use super::problem::{Cost, Layout};
use super::{CfsParamError, CfsParams, LINKS_PER_OBSTACLE, MAX_STATIC_OBSTACLES, Plan};
use crate::geometry::{BoxObstacle, Capsule, Separation, capsule_box, capsule_capsule};
use crate::robot::{DOF, JointVector, LinkPoses, RobotModel};
use crate::ssa::HumanState;

/// A distance candidate is a row of the QP when its clearance gap at the current iterate,
/// `d(q^r_t) − clearance`, is below this, m. Rows farther away seldom bind; when one does, the
/// constraint generation in [`CfsPlanner::plan`] adds it and solves again, so the margin only
/// trades QP size against re-solves, never correctness.
const PRUNE_MARGIN: f64 = 0.02;
/// A position or velocity limit row is a row of the QP when its slack at the current iterate
/// is below this fraction of the per-step velocity bound (the same trade-off).
const FIXED_MARGIN: f64 = 0.5;
/// A pruned candidate whose linearisation the QP solution violates by more than this, m, is
/// added and the QP solved again (the solver meets its own rows to about 1e-6).
const GENERATION_TOL: f64 = 1.0e-6;
/// Constraint-generation rounds per CFS iteration before every candidate is kept.
const MAX_GENERATION_ROUNDS: usize = 4;
/// Exact-penalty weights of the per-step human-clearance slack (per m and per m²): large
/// enough that a linearisation that can be met is met exactly, while an iterate that starts
/// inside the human (e.g. a straight line through them) still gives a solvable QP that moves
/// out of them.
const SLACK_LINEAR: f64 = 1.0e4;
const SLACK_QUADRATIC: f64 = 1.0e3;
/// Accepted clearance shortfall of a plan point, m (the QP solves the linearisation to about
/// this accuracy).
const FEASIBILITY_TOL: f64 = 1.0e-3;

/// Where the plan returned by [`CfsPlanner::plan`] came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanSource {
    /// CFS converged to a feasible plan.
    Converged,
    /// CFS did not converge (iteration limit or solver failure); the last iterate of this run
    /// that met every constraint is kept.
    LastFeasibleIterate,
    /// No iterate of this run was feasible; the previously accepted plan is kept.
    PreviousPlan,
    /// Nothing feasible and no previous plan: hold the current position.
    Hold,
}

/// Result of one replan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOutcome {
    /// The plan now in force (also [`CfsPlanner::current`]).
    pub plan: Plan,
    /// Where it came from; anything but `Converged` is a flagged plan.
    pub source: PlanSource,
    /// CFS iterations (linearisations) in this run.
    pub iterations: usize,
    /// QPs solved in this run: one per iteration plus the constraint-generation re-solves.
    pub qp_solves: usize,
    /// QPs clarabel could not solve in this run.
    pub qp_failures: usize,
}

impl PlanOutcome {
    /// Whether the planner converged in this run.
    pub fn converged(&self) -> bool {
        self.source == PlanSource::Converged
    }
}

#[derive(Debug, Clone, Copy)]
struct Evaluation {
    min_human: f64,
    min_static: f64,
    feasible: bool,
}

/// The CFS planner. Construction sizes every buffer for the full QP; each
/// [`CfsPlanner::plan`] solves QPs holding only the rows that can bind (see the module docs),
/// setting clarabel up again whenever that row set changes.
pub struct CfsPlanner {
    model: RobotModel,
    params: CfsParams,
    obstacles: Vec<BoxObstacle>,
    cost: Cost,
    layout: Layout,
    settings: DefaultSettings<f64>,
    hessian: CscMatrix<f64>,
    solver: DefaultSolver<f64>,
    /// The kept sets `solver` was set up with (its pattern): fixed rows, then candidates.
    solver_kept: Vec<bool>,
    q_lin: Vec<f64>,
    /// Right-hand sides of the fixed rows (position and velocity limits).
    b_fixed: Vec<f64>,
    /// The QP's constraint matrix and right-hand side (fixed rows, kept rows, slack rows).
    a: CscMatrix<f64>,
    b: Vec<f64>,
    /// Per distance candidate: coefficients on the joints of its step (`−∇d`), right-hand side,
    /// clearance gap at the current iterate, whether a link was found, whether it is a row.
    coef: Vec<[f64; DOF]>,
    rhs: Vec<f64>,
    gap: Vec<f64>,
    valid: Vec<bool>,
    kept: Vec<bool>,
    /// Which fixed rows (position and velocity limits) are rows of the QP.
    kept_fixed: Vec<bool>,
    /// Row of each fixed row, then of each candidate, in the assembled QP.
    row_of: Vec<usize>,
    x_ref: Vec<f64>,
    x_best: Vec<f64>,
    human_clearance: Vec<f64>,
    poses: LinkPoses,
    current: Plan,
    has_plan: bool,
    /// Row pruning with constraint generation (see [`CfsPlanner::set_row_pruning`]).
    prune: bool,
}

impl std::fmt::Debug for CfsPlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CfsPlanner")
            .field("params", &self.params)
            .field("obstacles", &self.obstacles)
            .finish_non_exhaustive()
    }
}

impl CfsPlanner {
    /// Validates the parameters and obstacles and sets up the QP.
    pub fn new(
        model: &RobotModel,
        obstacles: &[BoxObstacle],
        params: CfsParams,
    ) -> Result<Self, CfsParamError> {
        params.validate()?;
        if obstacles.len() > MAX_STATIC_OBSTACLES {
            return Err(CfsParamError::Obstacles(format!(
                "{} static boxes, the limit is {MAX_STATIC_OBSTACLES}",
                obstacles.len()
            )));
        }
        for o in obstacles {
            o.validate().map_err(CfsParamError::Obstacles)?;
        }
        let h = params.horizon;
        let cost = Cost::new(&params);
        let hessian: CscMatrix<f64> = cost.hessian(2.0 * SLACK_QUADRATIC);
        let layout = Layout::new(h, obstacles.len());
        let n = layout.n();
        let cands = layout.candidates();
        // Measured with callgrind on the planner benchmark (docs/performance.md): iterative
        // refinement doubled the cost of every KKT solve without changing a plan (clarabel still
        // checks its residuals on the unregularised problem before it reports `Solved`), and
        // Ruiz equilibration saves 3–4 of the ~15 interior-point iterations per QP (the slack
        // penalty makes the unscaled problem badly conditioned).
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .iterative_refinement_enable(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .equilibrate_enable(true)
            .max_iter(100)
            .tol_gap_abs(1e-5)
            .tol_gap_rel(1e-5)
            .tol_feas(1e-6)
            .tol_ktratio(1e-4)
            .build()
            .map_err(|e| CfsParamError::Solver(e.to_string()))?;
        // Set up once with every candidate a (zero) row: validates the problem and the settings
        // and sizes every buffer for the largest QP.
        let kept = vec![true; cands];
        let kept_fixed = vec![true; 4 * n];
        let coef = vec![[0.0; DOF]; cands];
        let mut row_of = vec![0; 4 * n + cands];
        let mut a = CscMatrix::new(0, 0, vec![0], Vec::new(), Vec::new());
        let m = layout.assemble(&kept_fixed, &kept, &coef, &mut row_of, &mut a);
        let mut b = vec![0.0; m];
        b[..4 * n + cands].fill(1.0);
        let q_lin: Vec<f64> = (0..n + h)
            .map(|i| if i < n { 0.0 } else { SLACK_LINEAR })
            .collect();
        let solver = DefaultSolver::new(
            &hessian,
            &q_lin,
            &a,
            &b,
            &[SupportedConeT::NonnegativeConeT(m)],
            settings.clone(),
        )
        .map_err(|e| CfsParamError::Solver(e.to_string()))?;
        Ok(Self {
            model: model.clone(),
            obstacles: obstacles.to_vec(),
            cost,
            settings,
            hessian,
            solver,
            solver_kept: vec![true; 4 * n + cands],
            q_lin,
            b_fixed: vec![0.0; 4 * n],
            a,
            b,
            coef,
            rhs: vec![0.0; cands],
            gap: vec![0.0; cands],
            valid: vec![false; cands],
            kept,
            kept_fixed,
            row_of,
            x_ref: vec![0.0; n],
            x_best: vec![0.0; n],
            human_clearance: vec![0.0; h],
            poses: LinkPoses::default(),
            current: Plan::hold(0.0, &JointVector::zeros(), params.dt),
            has_plan: false,
            prune: true,
            layout,
            params,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &CfsParams {
        &self.params
    }

    /// The plan in force (a hold plan before the first successful plan).
    pub fn current(&self) -> &Plan {
        &self.current
    }

    /// Turns row pruning on (the default) or off. Off, every QP holds every row (all limit rows
    /// and every distance candidate): the same plans, several times slower; for comparisons.
    pub fn set_row_pruning(&mut self, on: bool) {
        self.prune = on;
    }

    /// Forgets the plan in force (e.g. after the robot was moved by hand).
    pub fn reset(&mut self) {
        self.has_plan = false;
    }

    /// Puts `plan` in force, e.g. one solved by another planner instance off the control
    /// thread ([`crate::replan`]); it is also the next plan's first iterate.
    pub fn adopt(&mut self, plan: Plan) {
        self.current = plan;
        self.has_plan = true;
    }

    /// The exact cost J of a trajectory given as plan points after the start
    /// (`x[s*6 + j]` = joint j of q_{s+1}), for comparisons with other solvers.
    pub fn cost_of(
        &self,
        x: &[f64],
        q0: &JointVector,
        qd0: &JointVector,
        goal: &JointVector,
    ) -> f64 {
        self.cost.value(x, q0, qd0, goal)
    }

    /// Plans from `(q0, qd0)` at time `t` towards `goal`, avoiding the static boxes and the
    /// human occupancy: `(absolute time, state)` samples (the current observation and the
    /// predictions; step `s` uses the latest sample not after its time, or the first sample,
    /// so the last prediction is held beyond the prediction horizon).
    pub fn plan(
        &mut self,
        t: f64,
        q0: &JointVector,
        qd0: &JointVector,
        goal: &JointVector,
        human_occupancy: &[(f64, HumanState)],
    ) -> PlanOutcome {
        let h = self.params.horizon;
        let n = h * DOF;
        let dt = self.params.dt;
        let lim = *self.model.limits();
        let goal = lim.clamp(goal);

        // Linear cost term and the fixed rows' right-hand side.
        for s in 0..h {
            for j in 0..DOF {
                let col = s * DOF + j;
                self.q_lin[col] = self.cost.lin_q0[s] * q0[j]
                    + self.cost.lin_qd0[s] * qd0[j]
                    + self.cost.lin_g[s] * goal[j];
                let step = lim.velocity[j] * self.params.velocity_scale * dt;
                self.b_fixed[col] = lim.upper[j];
                self.b_fixed[n + col] = -lim.lower[j];
                self.b_fixed[2 * n + col] = step + if s == 0 { q0[j] } else { 0.0 };
                self.b_fixed[3 * n + col] = step - if s == 0 { q0[j] } else { 0.0 };
            }
        }
        self.initial_reference(t, q0, &goal);
        self.ramp_human_clearance(t, q0, human_occupancy);

        let mut iterations = 0;
        let mut qp_failures = 0;
        let mut qp_solves = 0;
        let (prune_margin, fixed_margin) = if self.prune {
            (PRUNE_MARGIN, FIXED_MARGIN)
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        let mut converged = false;
        let mut best: Option<(usize, Evaluation)> = None;
        let mut last_eval;
        let mut prev_cost = f64::INFINITY;
        loop {
            last_eval = self.linearise(t, human_occupancy);
            if iterations > 0 && last_eval.feasible {
                self.x_best.copy_from_slice(&self.x_ref);
                best = Some((iterations, last_eval));
            }
            if converged || iterations >= self.params.max_iterations {
                break;
            }
            // Row selection (see PRUNE_MARGIN): the candidates near their clearance and the
            // limit rows near their bound; the first iteration starts from the straight line,
            // far from where its QP ends, so it keeps every velocity row.
            for c in 0..self.kept.len() {
                self.kept[c] = self.valid[c] && self.gap[c] < prune_margin;
            }
            self.select_fixed_rows(fixed_margin, iterations == 0);
            let mut solved = false;
            for round in 0..=MAX_GENERATION_ROUNDS {
                if round == MAX_GENERATION_ROUNDS {
                    self.kept.copy_from_slice(&self.valid);
                    self.kept_fixed.fill(true);
                }
                qp_solves += 1;
                solved = self.solve_qp();
                if !solved || !self.add_violated_candidates() {
                    break;
                }
            }
            if !solved {
                qp_failures += 1;
                break;
            }
            iterations += 1;
            let mut delta: f64 = 0.0;
            for (col, (xr, xn)) in self
                .x_ref
                .iter_mut()
                .zip(&self.solver.solution.x[..n])
                .enumerate()
            {
                let j = col % DOF;
                let v = xn.clamp(lim.lower[j], lim.upper[j]);
                delta = delta.max((v - *xr).abs());
                *xr = v;
            }
            let cost = self.cost.value(&self.x_ref, q0, qd0, &goal);
            converged = delta < self.params.tolerance
                || (cost - prev_cost).abs() <= self.params.cost_tolerance * cost.abs().max(1e-9);
            prev_cost = cost;
        }
        let source = if converged && last_eval.feasible {
            PlanSource::Converged
        } else if best.is_some() {
            PlanSource::LastFeasibleIterate
        } else if self.has_plan {
            PlanSource::PreviousPlan
        } else {
            PlanSource::Hold
        };
        match source {
            PlanSource::Converged | PlanSource::LastFeasibleIterate => {
                let (x, eval) = if source == PlanSource::Converged {
                    (&self.x_ref, last_eval)
                } else {
                    (&self.x_best, best.expect("checked").1)
                };
                let mut plan = Plan::hold(t, q0, dt);
                for s in 0..h {
                    plan.points[s + 1] = JointVector::from_column_slice(&x[s * DOF..(s + 1) * DOF]);
                }
                plan.len = h + 1;
                plan.goal = goal;
                plan.converged = source == PlanSource::Converged;
                plan.iterations = iterations;
                plan.cost = self.cost.value(x, q0, qd0, &goal);
                plan.min_human_distance = eval.min_human;
                plan.min_static_distance = eval.min_static;
                self.current = plan;
                self.has_plan = true;
            }
            PlanSource::PreviousPlan => {
                self.current.converged = false;
            }
            PlanSource::Hold => {
                self.current = Plan::hold(t, q0, dt);
            }
        }
        PlanOutcome {
            plan: self.current,
            source,
            iterations,
            qp_solves,
            qp_failures,
        }
    }

    /// Assembles the QP for the kept candidates and solves it: a value update when the kept set
    /// is the one the solver was set up with, else a new set-up (clarabel fixes the pattern at
    /// set-up). Returns whether clarabel solved it.
    fn solve_qp(&mut self) -> bool {
        let m = self.layout.assemble(
            &self.kept_fixed,
            &self.kept,
            &self.coef,
            &mut self.row_of,
            &mut self.a,
        );
        self.b.clear();
        for (r, &kept) in self.kept_fixed.iter().enumerate() {
            if kept {
                self.b.push(self.b_fixed[r]);
            }
        }
        for (c, &kept) in self.kept.iter().enumerate() {
            if kept {
                self.b.push(self.rhs[c]);
            }
        }
        self.b.resize(m, 0.0);
        let nf = self.kept_fixed.len();
        let ready = if self.solver_kept[..nf] == self.kept_fixed[..]
            && self.solver_kept[nf..] == self.kept[..]
        {
            self.solver
                .update_q(&self.q_lin)
                .and_then(|_| self.solver.update_A(&self.a.nzval))
                .and_then(|_| self.solver.update_b(&self.b))
                .is_ok()
        } else {
            match DefaultSolver::new(
                &self.hessian,
                &self.q_lin,
                &self.a,
                &self.b,
                &[SupportedConeT::NonnegativeConeT(m)],
                self.settings.clone(),
            ) {
                Ok(solver) => {
                    self.solver = solver;
                    self.solver_kept[..nf].copy_from_slice(&self.kept_fixed);
                    self.solver_kept[nf..].copy_from_slice(&self.kept);
                    true
                }
                Err(_) => false,
            }
        };
        ready && {
            self.solver.solve();
            matches!(
                self.solver.solution.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            )
        }
    }

    /// Keeps the position and velocity limit rows whose slack at the current iterate is below
    /// `margin` times the step's velocity bound, and every velocity row if `keep_velocity`.
    fn select_fixed_rows(&mut self, margin: f64, keep_velocity: bool) {
        let n = self.layout.n();
        let lim = self.model.limits();
        for r in 0..self.kept_fixed.len() {
            let j = r % DOF;
            let step = lim.velocity[j] * self.params.velocity_scale * self.params.dt;
            let ax: f64 = self
                .layout
                .fixed_row(r)
                .iter()
                .filter(|(col, _)| *col < n)
                .map(|(col, a)| a * self.x_ref[*col])
                .sum();
            self.kept_fixed[r] =
                (keep_velocity && r >= 2 * n) || self.b_fixed[r] - ax < margin * step;
        }
    }

    /// Constraint generation: keeps every pruned candidate whose linearisation the QP solution
    /// violates; returns whether any was added (the QP must then be solved again).
    fn add_violated_candidates(&mut self) -> bool {
        let n = self.layout.n();
        let x = &self.solver.solution.x;
        let mut added = false;
        for r in 0..self.kept_fixed.len() {
            if self.kept_fixed[r] {
                continue;
            }
            let v: f64 = self
                .layout
                .fixed_row(r)
                .iter()
                .filter(|(col, _)| *col < n)
                .map(|(col, a)| a * x[*col])
                .sum();
            if v - self.b_fixed[r] > GENERATION_TOL {
                self.kept_fixed[r] = true;
                added = true;
            }
        }
        for c in 0..self.kept.len() {
            if self.kept[c] || !self.valid[c] {
                continue;
            }
            let s = self.layout.step_of(c);
            let mut v = -self.rhs[c];
            for j in 0..DOF {
                v += self.coef[c][j] * x[s * DOF + j];
            }
            if self.layout.is_human(c) {
                v -= x[n + s];
            }
            if v > GENERATION_TOL {
                self.kept[c] = true;
                added = true;
            }
        }
        added
    }

    /// Per-step human clearance: the full `human_clearance`, except that a human already
    /// closer than that at the start only has to be cleared at `separation_speed`
    /// (the robot cannot leave a close human instantly; the safety controller covers it):
    /// `c_s = min(human_clearance, max(d(q0), 0) + separation_speed·(s+1)·dt)`.
    fn ramp_human_clearance(&mut self, t: f64, q0: &JointVector, occupancy: &[(f64, HumanState)]) {
        let dt = self.params.dt;
        self.model.forward_kinematics(q0, &mut self.poses);
        for s in 0..self.params.horizon {
            let mut d0 = f64::INFINITY;
            if let Some(hs) = human_at(occupancy, t + (s + 1) as f64 * dt) {
                for part in hs.body(&self.params.radii).parts().iter().flatten() {
                    for c in 0..self.poses.n_capsules {
                        if self.poses.capsule_links[c] > 0 {
                            d0 = d0.min(
                                capsule_capsule(&self.poses.capsules[c], &part.capsule).distance,
                            );
                        }
                    }
                }
            }
            self.human_clearance[s] = self
                .params
                .human_clearance
                .min(d0.max(0.0) + self.params.separation_speed * (s + 1) as f64 * dt);
        }
    }

    /// The human clearance required at step `s` (see the ramp in [`CfsPlanner::plan`]), m.
    pub fn human_clearance_at(&self, s: usize) -> f64 {
        self.human_clearance[s.min(self.params.horizon - 1)]
    }

    /// The straight joint-space line from `q0` reaching `goal` at 80 % of the velocity bound
    /// and holding it, as plan points after the start (`x[s*6 + j]`): the cold-start iterate.
    pub fn straight_line(&self, q0: &JointVector, goal: &JointVector) -> Vec<f64> {
        let mut x = vec![0.0; self.params.horizon * DOF];
        self.fill_straight_line(q0, goal, &mut x);
        x
    }

    fn fill_straight_line(&self, q0: &JointVector, goal: &JointVector, x: &mut [f64]) {
        let dt = self.params.dt;
        let lim = self.model.limits();
        let mut steps: f64 = 1.0;
        for j in 0..DOF {
            let v = lim.velocity[j] * self.params.velocity_scale * 0.8;
            steps = steps.max((goal[j] - q0[j]).abs() / (v * dt));
        }
        for s in 0..self.params.horizon {
            let f = ((s + 1) as f64 / steps.ceil()).min(1.0);
            let q = lim.clamp(&(q0 + (goal - q0) * f));
            x[s * DOF..(s + 1) * DOF].copy_from_slice(q.as_slice());
        }
    }

    /// The starting iterate: the previous plan re-timed to `t` when it went to the same goal,
    /// else the straight line.
    fn initial_reference(&mut self, t: f64, q0: &JointVector, goal: &JointVector) {
        let warm = self.has_plan && (self.current.goal - goal).amax() < 1e-9;
        let mut x = std::mem::take(&mut self.x_ref);
        if warm {
            let lim = self.model.limits();
            for s in 0..self.params.horizon {
                let q = lim.clamp(&self.current.sample(t + (s + 1) as f64 * self.params.dt).0);
                x[s * DOF..(s + 1) * DOF].copy_from_slice(q.as_slice());
            }
        } else {
            self.fill_straight_line(q0, goal, &mut x);
        }
        self.x_ref = x;
    }

    /// Linearises the distance constraints around `x_ref` (writes the candidates' coefficients, right-hand sides and gaps) and returns
    /// the exact clearances of `x_ref`.
    fn linearise(&mut self, t: f64, occupancy: &[(f64, HumanState)]) -> Evaluation {
        let h = self.params.horizon;
        let dt = self.params.dt;
        let n_static = self.obstacles.len();
        let mut eval = Evaluation {
            min_human: f64::INFINITY,
            min_static: f64::INFINITY,
            feasible: true,
        };
        for s in 0..h {
            let q = JointVector::from_column_slice(&self.x_ref[s * DOF..(s + 1) * DOF]);
            self.model.forward_kinematics(&q, &mut self.poses);
            let human = human_at(occupancy, t + (s + 1) as f64 * dt);
            let parts = human.map(|hs| hs.body(&self.params.radii).parts());
            for o in 0..n_static + 2 {
                let (target, clearance): (Target<'_>, f64) = if o < n_static {
                    (
                        Target::Box(&self.obstacles[o]),
                        self.params.static_clearance,
                    )
                } else {
                    match parts.and_then(|p| p[o - n_static]) {
                        Some(part) => (Target::Capsule(part.capsule), self.human_clearance[s]),
                        None => (Target::None, 0.0),
                    }
                };
                let best = closest_links(&self.poses, &target);
                for (k, slot) in best.iter().enumerate() {
                    let c = self.layout.candidate(s, o, k);
                    match slot {
                        Some((link, sep)) => {
                            let jac = self.model.point_jacobian(&self.poses, *link, &sep.point_a);
                            let grad: RowSVector<f64, DOF> = sep.normal.transpose() * jac;
                            for j in 0..DOF {
                                self.coef[c][j] = -grad[j];
                            }
                            self.rhs[c] = sep.distance - (grad * q)[0] - clearance;
                            self.gap[c] = sep.distance - clearance;
                            self.valid[c] = true;
                            if k == 0 {
                                if o < n_static {
                                    eval.min_static = eval.min_static.min(sep.distance);
                                } else {
                                    eval.min_human = eval.min_human.min(sep.distance);
                                }
                                if sep.distance < clearance - FEASIBILITY_TOL {
                                    eval.feasible = false;
                                }
                            }
                        }
                        None => self.valid[c] = false,
                    }
                }
            }
        }
        eval
    }
}

enum Target<'a> {
    Box(&'a BoxObstacle),
    Capsule(Capsule),
    None,
}

/// The [`LINKS_PER_OBSTACLE`] movable links closest to `target`, closest first (per link the
/// closest of its capsules).
fn closest_links(
    poses: &LinkPoses,
    target: &Target<'_>,
) -> [Option<(usize, Separation)>; LINKS_PER_OBSTACLE] {
    let mut per_link: [Option<Separation>; DOF + 1] = [None; DOF + 1];
    for c in 0..poses.n_capsules {
        let link = poses.capsule_links[c];
        if link == 0 {
            continue; // the root link cannot move: no joint changes its distance
        }
        let sep = match target {
            Target::Box(b) if b.checks_link(link) => capsule_box(&poses.capsules[c], b),
            Target::Capsule(cap) => Some(capsule_capsule(&poses.capsules[c], cap)),
            _ => None,
        };
        if let Some(sep) = sep
            && per_link[link].is_none_or(|p| sep.distance < p.distance)
        {
            per_link[link] = Some(sep);
        }
    }
    let mut best: [Option<(usize, Separation)>; LINKS_PER_OBSTACLE] = [None; LINKS_PER_OBSTACLE];
    for (link, sep) in per_link.iter().enumerate() {
        let Some(sep) = sep else { continue };
        let mut cand = Some((link, *sep));
        for slot in best.iter_mut() {
            match (slot.as_ref(), cand) {
                (None, Some(_)) => {
                    *slot = cand;
                    cand = None;
                }
                (Some(cur), Some(c)) if c.1.distance < cur.1.distance => {
                    cand = slot.replace(c);
                }
                _ => {}
            }
        }
    }
    best
}

/// The occupancy sample for time `tau`: the latest not after it, else the first.
fn human_at(occupancy: &[(f64, HumanState)], tau: f64) -> Option<&HumanState> {
    occupancy
        .iter()
        .rev()
        .find(|(ts, _)| *ts <= tau)
        .or(occupancy.first())
        .map(|(_, hs)| hs)
}

/// When to replan (the paper's rule): on a new goal, or when the human–robot distance falls
/// below `distance_threshold`, distance-triggered replans being at least `min_interval` apart.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplanTrigger {
    /// Distance below which the planner replans, m (default 0.35).
    pub distance_threshold: f64,
    /// Least time between distance-triggered replans, s (default 0.5).
    pub min_interval: f64,
    last_time: Option<f64>,
    last_goal: Option<JointVector>,
}

impl Default for ReplanTrigger {
    fn default() -> Self {
        Self::new(0.35, 0.5)
    }
}

impl ReplanTrigger {
    /// A trigger with the given threshold (m) and interval (s).
    pub fn new(distance_threshold: f64, min_interval: f64) -> Self {
        Self {
            distance_threshold,
            min_interval,
            last_time: None,
            last_goal: None,
        }
    }

    /// Whether to replan at `t` for `goal` with the current minimum human distance; records
    /// the replan when it says yes.
    pub fn should_replan(&mut self, t: f64, goal: &JointVector, min_distance: f64) -> bool {
        let new_goal = self.last_goal.is_none_or(|g| (g - goal).amax() > 1e-9);
        let close = min_distance < self.distance_threshold
            && self.last_time.is_none_or(|lt| t - lt >= self.min_interval);
        if new_goal || close {
            self.last_time = Some(t);
            self.last_goal = Some(*goal);
            true
        } else {
            false
        }
    }

    /// Whether to replan at `t` because the plan in force ran out before its goal was reached
    /// (a human blocked the way for the whole horizon): yes at most once per `min_interval`,
    /// so the arm does not wait at the end of a spent plan for ever. Records the replan.
    pub fn should_retry_spent_plan(&mut self, t: f64) -> bool {
        if self.last_time.is_none_or(|lt| t - lt >= self.min_interval) {
            self.last_time = Some(t);
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests;
