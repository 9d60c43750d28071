//! A model of `serocs run`'s planner thread for driving a [`Session`] in virtual time: one
//! request slot (a newer request replaces one not yet started), one solve at a time, and the
//! reply available `solve_time` after the solve started. The solve itself is the real CFS
//! planner, run at once (the result does not depend on when it is computed); only its delivery
//! waits, so trials stay deterministic.
//!
//! [`Session`]: crate::session::Session

use crate::cfs::CfsPlanner;
use crate::replan::{PlanReply, PlanRequest, solve};

/// The planner thread model (see the module documentation).
#[derive(Debug)]
pub struct PlannerModel {
    planner: CfsPlanner,
    solve_time: f64,
    pending: Option<PlanRequest>,
    in_flight: Option<(PlanReply, f64)>,
    solved: u64,
    replaced: u64,
}

impl PlannerModel {
    /// A planner thread whose replies take `solve_time` seconds (docs/performance.md measures
    /// a CFS replan at H = 30 at 10.4 ms median under load).
    pub fn new(planner: CfsPlanner, solve_time: f64) -> Self {
        Self {
            planner,
            solve_time: solve_time.max(0.0),
            pending: None,
            in_flight: None,
            solved: 0,
            replaced: 0,
        }
    }

    /// Hands over a request at `now` (replacing one not yet started).
    pub fn submit(&mut self, now: f64, request: PlanRequest) {
        if self.pending.replace(request).is_some() {
            self.replaced += 1;
        }
        self.start(now);
    }

    fn start(&mut self, now: f64) {
        if self.in_flight.is_none()
            && let Some(request) = self.pending.take()
        {
            let reply = solve(&mut self.planner, &request);
            self.solved += 1;
            self.in_flight = Some((reply, now + self.solve_time));
        }
    }

    /// The reply that is ready at `now`, if any; starts the next pending request.
    pub fn poll(&mut self, now: f64) -> Option<PlanReply> {
        let ready = match self.in_flight {
            Some((_, at)) if now >= at - 1e-12 => self.in_flight.take().map(|(r, _)| r),
            _ => None,
        };
        if ready.is_some() {
            self.start(now);
        }
        ready
    }

    /// Requests solved, and requests replaced before they were started.
    pub fn counts(&self) -> (u64, u64) {
        (self.solved, self.replaced)
    }
}
