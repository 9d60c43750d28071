//! Long-term planning outside the control tick.
//!
//! A CFS replan takes tens of milliseconds (docs/performance.md, Planners), several control
//! periods at 125–250 Hz. Solved inside the tick it makes the tick overrun and skip deadlines
//! while the safety controller waits. With [`CellConfig::plan_in_tick`] off, the cell instead
//! hands a [`PlanRequest`] to the driver ([`Cell::take_plan_request`]) and goes on tracking
//! the plan in force under the safe set algorithm; the driver solves it elsewhere with
//! [`solve`] (its own [`CfsPlanner`], e.g. on a worker thread) and gives the [`PlanReply`]
//! back ([`Cell::accept_plan`]). The cell takes a reply only if it answers its latest request
//! (or a later one than the plan in force) and plans towards the goal still in force; anything
//! else is counted as stale and dropped.
//!
//! This keeps the cell deterministic: when and where the reply is solved is the driver's
//! business, and a test can play any delay on a simulated clock. The study keeps the
//! in-tick planner (the paper's setting: the plan is there at the tick that asked for it).
//!
//! [`CellConfig::plan_in_tick`]: crate::cell::CellConfig::plan_in_tick
//! [`Cell::take_plan_request`]: crate::cell::Cell::take_plan_request
//! [`Cell::accept_plan`]: crate::cell::Cell::accept_plan

use crate::cfs::{CfsPlanner, PlanOutcome};
use crate::robot::JointVector;
use crate::ssa::{HumanState, MAX_HUMAN_STATES};

/// Everything a planner needs for one replan, by value (it crosses threads).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanRequest {
    /// Increasing number of the request; the reply carries it back.
    pub id: u64,
    /// Cell time of the request, s.
    pub t: f64,
    /// Measured joints at `t`, rad.
    pub q0: JointVector,
    /// Measured joint velocities at `t`, rad/s.
    pub qd0: JointVector,
    /// The goal in force at `t`.
    pub goal: JointVector,
    /// The human occupancy `(absolute time, state)`, the first `occupancy_len` entries.
    pub occupancy: [(f64, HumanState); MAX_HUMAN_STATES],
    /// How many entries of `occupancy` are valid.
    pub occupancy_len: usize,
    /// Start from the straight line, not from the previous plan (the cell restarted control,
    /// e.g. after a fault, so the previous plan no longer starts near the arm).
    pub cold: bool,
}

impl PlanRequest {
    /// The valid part of the occupancy.
    pub fn occupancy(&self) -> &[(f64, HumanState)] {
        &self.occupancy[..self.occupancy_len.min(MAX_HUMAN_STATES)]
    }
}

/// A solved [`PlanRequest`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanReply {
    /// The request's id.
    pub id: u64,
    /// The planner's outcome (the plan, where it came from, iterations).
    pub outcome: PlanOutcome,
}

/// Solves `request` with `planner` (which keeps its plan as the next warm start).
pub fn solve(planner: &mut CfsPlanner, request: &PlanRequest) -> PlanReply {
    if request.cold {
        planner.reset();
    }
    let outcome = planner.plan(
        request.t,
        &request.q0,
        &request.qd0,
        &request.goal,
        request.occupancy(),
    );
    PlanReply {
        id: request.id,
        outcome,
    }
}
