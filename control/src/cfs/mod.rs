//! The convex feasible set (CFS) planner: the long-term, efficiency-oriented planner.
//!
//! Plans joint positions `q_1..q_H` at a fixed step `dt` from the current state `(q_0, q̇_0)`
//! towards a goal. The cost is quadratic and convex:
//!
//! ```text
//! J = Σ_j [ w_goal/H · Σ_t (q_t − g)² + w_terminal · (q_H − g)²
//!         + w_vel/H · Σ_t ((q_t − q_{t−1})/dt)² + w_acc/H · Σ_t ((q_{t+1} − 2q_t + q_{t−1})/dt²)² ]
//! ```
//!
//! with `q_{−1} = q_0 − dt·q̇_0` (continuity with the current velocity) and `q_{H+1} = q_H` (the
//! plan ends at rest). Hard constraints: position limits at every step, velocity limits
//! (scaled) between steps, and for every step and every obstacle (static boxes; the predicted
//! human's wrist sphere and forearm capsule at that step's time) the distance of the
//! [`LINKS_PER_OBSTACLE`] closest links, linearised around the current iterate:
//! `d(q^r_t) + ∇d(q^r_t)·(q_t − q^r_t) ≥ clearance`, with `∇d = (J_cᵀ n)ᵀ`. Each iteration solves
//! one QP with clarabel. Of its rows, only those that can bind are kept: distance candidates
//! within a margin of their clearance at the current iterate and limit rows near their bound;
//! after each solve every pruned row is checked against the solution and the violated ones are
//! added and the QP solved again (constraint generation), so the QP solution is the one of the
//! full QP. The pattern of each QP is fixed by its kept set (values are updated in place while
//! the set is unchanged, clarabel is set up again when it changes). Iteration stops when the
//! largest change of any joint of any plan point between two iterates is below `tolerance`
//! (rad), or the relative cost change is at most `cost_tolerance`, or after `max_iterations`.
//!
//! Replans allocate (clarabel's set-up and solve); they run when the goal changes or the human
//! comes close, not every tick. Figures: docs/performance.md, `## Planners`.

mod planner;
mod problem;

pub use planner::{CfsPlanner, PlanOutcome, PlanSource, ReplanTrigger};

use serde::{Deserialize, Serialize};

use crate::geometry::HumanRadii;
use crate::params::{CountRange, ParamErrors, Range};
use crate::robot::JointVector;

/// Longest horizon a planner accepts (the telemetry record holds up to 64 plan points: the
/// start point and 63 steps).
pub const MAX_HORIZON: usize = 63;

/// Allowed [`CfsParams::horizon`]: at least 2 steps, at most [`MAX_HORIZON`].
pub const HORIZON: CountRange = CountRange::new(2, MAX_HORIZON as u64);

/// Allowed [`CfsParams::max_iterations`]: each iteration is one QP over the whole horizon
/// (milliseconds), and CFS converges in a handful; beyond 100 a solve takes longer than the
/// plan it makes is good for, and a typo of 1e6 would hold the planner for minutes.
pub const MAX_ITERATIONS: CountRange = CountRange::new(1, 100);

/// Links linearised per (step, obstacle): the closest ones.
pub const LINKS_PER_OBSTACLE: usize = 2;

/// Most static boxes a planner accepts.
pub const MAX_STATIC_OBSTACLES: usize = 8;

/// Parameters of the CFS planner, metres, seconds, radians.
///
/// The serde form is the `[cfs]` section of the run configuration (docs/serocs.toml): every
/// key optional (a missing one keeps the default below), an unknown key an error. The ranges
/// are checked by [`CfsParams::validate`], the one set of rules, which [`CfsPlanner::new`]
/// applies too.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CfsParams {
    /// Number of steps H, in [2, [`MAX_HORIZON`] = 63] (default 40: a 4 s plan at `dt` 0.1).
    pub horizon: usize,
    /// Step, s, > 0 (default 0.1: a 4 s horizon).
    pub dt: f64,
    /// Weight of the distance to the goal along the plan, > 0 (default 1).
    pub w_goal: f64,
    /// Weight of the final distance to the goal, ≥ 0 (default 10).
    pub w_terminal: f64,
    /// Weight of joint velocities, ≥ 0 (default 0.05).
    pub w_vel: f64,
    /// Weight of joint accelerations, the smoothness term, ≥ 0 (default 0.02).
    pub w_acc: f64,
    /// Fraction of the URDF velocity limits a plan may use, (0, 1] (default 0.3, a
    /// collaborative speed).
    pub velocity_scale: f64,
    /// Clearance to the static boxes, m, ≥ 0 (default 0.02).
    pub static_clearance: f64,
    /// Clearance to the human, m, on top of the radii, ≥ 0 (default 0.20, above the SSA d_min
    /// so the safety controller seldom needs to intervene on a plan).
    pub human_clearance: f64,
    /// Radii of the human parts the plan keeps `human_clearance` from, m (each ≥ 0; default
    /// [`HumanRadii::default`], the same as the safety controller's).
    pub radii: HumanRadii,
    /// Rate at which the required human clearance may grow from the start distance when the
    /// human is already closer than `human_clearance`, m/s, > 0 (default 0.3).
    pub separation_speed: f64,
    /// Convergence on the plan: CFS stops once no joint of any plan point moves by this much
    /// or more between two iterates (the largest joint change, rad), > 0 (default 1e-3).
    pub tolerance: f64,
    /// Convergence on the cost: CFS also stops once the cost changes by at most this fraction
    /// between two iterates, > 0 (default 1e-3); whichever is met first.
    pub cost_tolerance: f64,
    /// Iteration limit (convex sub-problems per plan), in [1, 100] ([`MAX_ITERATIONS`])
    /// (default 10).
    pub max_iterations: usize,
}

impl Default for CfsParams {
    fn default() -> Self {
        Self {
            horizon: 40,
            dt: 0.1,
            w_goal: 1.0,
            w_terminal: 10.0,
            w_vel: 0.05,
            w_acc: 0.02,
            velocity_scale: 0.3,
            static_clearance: 0.02,
            human_clearance: 0.20,
            radii: HumanRadii::default(),
            separation_speed: 0.3,
            tolerance: 1e-3,
            cost_tolerance: 1e-3,
            max_iterations: 10,
        }
    }
}

/// Why a planner could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CfsParamError {
    /// Parameters out of range: every problem, each naming its key (`horizon: must be in
    /// [2, 63], got 64`).
    #[error("{0}")]
    Params(#[from] ParamErrors),
    /// Too many or malformed static boxes.
    #[error("{0}")]
    Obstacles(String),
    /// clarabel refused the problem set-up.
    #[error("QP set-up failed: {0}")]
    Solver(String),
}

impl CfsParams {
    /// Checks every field and reports every problem, keyed as in the serde form (`horizon`,
    /// `radii.wrist`). [`CfsPlanner::new`] calls this.
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check_count("horizon", self.horizon as u64, HORIZON);
        e.check("dt", self.dt, Range::POSITIVE);
        e.check("w_goal", self.w_goal, Range::POSITIVE);
        e.check("w_terminal", self.w_terminal, Range::NON_NEGATIVE);
        e.check("w_vel", self.w_vel, Range::NON_NEGATIVE);
        e.check("w_acc", self.w_acc, Range::NON_NEGATIVE);
        e.check("velocity_scale", self.velocity_scale, Range::FRACTION);
        e.check(
            "static_clearance",
            self.static_clearance,
            Range::NON_NEGATIVE,
        );
        e.check("human_clearance", self.human_clearance, Range::NON_NEGATIVE);
        e.nest("radii", self.radii.validate());
        e.check("separation_speed", self.separation_speed, Range::POSITIVE);
        e.check("tolerance", self.tolerance, Range::POSITIVE);
        e.check("cost_tolerance", self.cost_tolerance, Range::POSITIVE);
        e.check_count("max_iterations", self.max_iterations as u64, MAX_ITERATIONS);
        e.into_result()
    }
}

/// A planned joint trajectory: fixed-capacity, `points[0]` is the start state at `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    points: [JointVector; MAX_HORIZON + 1],
    len: usize,
    /// Time of `points[0]`, s.
    pub t0: f64,
    /// Step between points, s.
    pub dt: f64,
    /// The goal it was planned towards.
    pub goal: JointVector,
    /// Whether CFS converged for this plan.
    pub converged: bool,
    /// CFS iterations (QPs solved) that produced it.
    pub iterations: usize,
    /// Value of the cost J.
    pub cost: f64,
    /// Smallest exact human distance over the plan points, m (+∞ without a human).
    pub min_human_distance: f64,
    /// Smallest exact static-obstacle distance over the plan points, m.
    pub min_static_distance: f64,
}

impl Plan {
    /// A plan that holds `q` (used before any plan exists and as the last resort).
    pub fn hold(t0: f64, q: &JointVector, dt: f64) -> Self {
        let mut points = [*q; MAX_HORIZON + 1];
        points[1] = *q;
        Self {
            points,
            len: 2,
            t0,
            dt,
            goal: *q,
            converged: false,
            iterations: 0,
            cost: 0.0,
            min_human_distance: f64::INFINITY,
            min_static_distance: f64::INFINITY,
        }
    }

    /// The points, `points()[0]` being the start.
    pub fn points(&self) -> &[JointVector] {
        &self.points[..self.len]
    }

    /// Time of the last point, s.
    pub fn end_time(&self) -> f64 {
        self.t0 + self.dt * (self.len - 1) as f64
    }

    /// The reference at time `t`: position by linear interpolation between points and the
    /// segment's velocity (the SSA `u_ref` feed-forward). Before `t0` it is the first point with
    /// the first segment's velocity; after the end, the last point at rest.
    pub fn sample(&self, t: f64) -> (JointVector, JointVector) {
        if !(t.is_finite()) || self.len < 2 || t <= self.t0 {
            let v = if self.len >= 2 && t.is_finite() {
                (self.points[1] - self.points[0]) / self.dt
            } else {
                JointVector::zeros()
            };
            return (self.points[0], v);
        }
        let s = (t - self.t0) / self.dt;
        let i = s.floor() as usize;
        if i + 1 >= self.len {
            return (self.points[self.len - 1], JointVector::zeros());
        }
        let f = s - i as f64;
        let a = self.points[i];
        let b = self.points[i + 1];
        (a + (b - a) * f, (b - a) / self.dt)
    }
}
