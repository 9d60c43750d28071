//! The cell's task progress: when a goal counts as reached, the dwell there, the next goal
//! and the completed passes.

use super::{Cell, MeasuredState};

impl Cell {
    /// Moves to the next waypoint after dwelling at a reached one.
    pub(super) fn advance_task(&mut self, t: f64, state: &MeasuredState) {
        let goal = self.waypoints[self.phase].q;
        let reached = (state.q - goal).amax() <= self.cfg.goal_tolerance && state.qd.amax() <= 0.05;
        if !reached {
            self.dwell_since = None;
            return;
        }
        let since = *self.dwell_since.get_or_insert(t);
        if t - since < self.cfg.dwell {
            return;
        }
        self.dwell_since = None;
        if self.phase + 1 == self.waypoints.len() {
            self.task_cycles += 1;
            self.first_cycle_done_at.get_or_insert(t);
            // The sequence starts and ends at idle: go round again from the first target.
            self.phase = 1;
        } else {
            self.phase += 1;
        }
    }
}
