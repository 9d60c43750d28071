//! Simulation of the cell's surroundings for the closed-loop study: the human (ground truth)
//! and the sensor that observes them. The simulated robot is [`crate::motion`], the same motion
//! model the simulated FANUC controller runs, so the study and `serocs run` move alike.

pub mod controller_link;
pub mod planner;
pub mod recorded;
pub mod sensing;

use nalgebra::Vector3;

/// A human whose right wrist (and optionally elbow) follows a known trajectory: the ground
/// truth the sensor samples and the metrics are measured against.
pub trait HumanMotion {
    /// True right-wrist position at time `t` (seconds), `base_link`, metres.
    fn wrist(&self, t: f64) -> Vector3<f64>;
    /// True elbow position at `t`, when the motion models one.
    fn elbow(&self, _t: f64) -> Option<Vector3<f64>> {
        None
    }
    /// The action label of the motion being performed at `t`.
    fn action(&self, t: f64) -> u32;
    /// Time at which the motion ends, seconds.
    fn duration(&self) -> f64;
}

impl HumanMotion for crate::data::synthetic::MotionPath {
    fn wrist(&self, t: f64) -> Vector3<f64> {
        self.position(t)
    }
    fn action(&self, _t: f64) -> u32 {
        self.motion()
    }
    fn duration(&self) -> f64 {
        crate::data::synthetic::MotionPath::duration(self)
    }
}
