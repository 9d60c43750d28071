//! The cell's telemetry record: filled at the end of every tick ([`Cell::finish`]) and on
//! every new plan ([`Cell::record_plan`]).

use crate::robot::JointVector;
use crate::telemetry::MAX_PLAN_POINTS;

use super::{Cell, CellCommand};

impl Cell {
    /// Fills the rest of the telemetry and returns the command.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn finish(
        &mut self,
        t: f64,
        faults: u32,
        q: JointVector,
        qd: Option<JointVector>,
        q_cmd: JointVector,
        qd_cmd: JointVector,
        hold: bool,
        state_age: Option<f64>,
    ) -> CellCommand {
        if let Some(f) = &self.external {
            self.telemetry.trajectory = *f.telemetry();
        }
        self.model.forward_kinematics(&q, &mut self.poses);
        let flange = self
            .model
            .frame_pose(&self.poses, self.flange.0, &self.flange.1)
            .translation
            .vector;
        // Scored every tick, holds included, against the measured human only (the newest
        // accepted observation): no margin, no prediction, and no rejected sample.
        self.telemetry.safety.measured_distance = match (self.last_obs, qd.is_some()) {
            (Some(o), true) => {
                crate::study::true_distance(&self.poses, o.wrist, o.elbow, &self.cfg.ssa.radii)
            }
            _ => f64::INFINITY,
        };
        let target = self.task.goal().flange_position;
        let r = &mut self.telemetry.robot;
        r.q = q.into();
        r.qd = qd.unwrap_or_else(JointVector::zeros).into();
        r.q_cmd = q_cmd.into();
        r.qd_cmd = qd_cmd.into();
        r.state_age = state_age.unwrap_or(f64::INFINITY);
        r.flange = flange;
        r.target_distance = (flange - target).norm();
        r.task_phase = self.task.goal_index() as u32;
        r.task_cycles = self.task.cycles();
        if hold {
            let s = &mut self.telemetry.safety;
            s.intervened = false;
            s.fallback = false;
            s.active_constraints = 0;
        }
        let h = &mut self.telemetry.human;
        h.age = self
            .last_obs
            .map(|o| t - o.t_capture)
            .unwrap_or(f64::INFINITY);
        self.telemetry.faults.update(faults);
        CellCommand {
            q: q_cmd,
            qd: qd_cmd,
            hold,
        }
    }

    pub(super) fn record_plan(&mut self, iterations: usize, converged: bool) {
        let plan = *self.cfs.current();
        let tp = &mut self.telemetry.plan;
        tp.revision += 1;
        tp.replans += 1;
        tp.t0 = plan.t0;
        tp.dt = plan.dt;
        tp.converged = converged;
        tp.iterations = iterations as u32;
        tp.cost = plan.cost;
        let pts = plan.points();
        let n = pts.len().min(MAX_PLAN_POINTS);
        tp.len = n;
        for (i, qp) in pts.iter().take(n).enumerate() {
            self.model.forward_kinematics(qp, &mut self.poses);
            tp.q[i] = (*qp).into();
            tp.flange[i] = self
                .model
                .frame_pose(&self.poses, self.flange.0, &self.flange.1)
                .translation
                .vector;
        }
    }
}
