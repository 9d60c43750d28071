//! External trajectories: a joint trajectory from the lab's planner (MoveIt, a script) as the
//! session's nominal motion, under the safety layer.
//!
//! Two stages, so each runs where it may:
//! 1. [`Trajectory::new`], on the I/O side (it allocates): checks a trajectory against the robot
//!    model — at least one and at most [`MAX_TRAJECTORY_POINTS`] points, every number finite,
//!    times non-negative and strictly increasing, at most [`MAX_TRAJECTORY_DURATION_S`] long,
//!    every position within the joint limits — and fails with the point, joint and value at
//!    fault.
//! 2. [`TrajectoryFollower`], in the control tick (it does not allocate: its point buffer is
//!    sized at construction and a new trajectory is copied into it): gives the cell its
//!    reference each tick and decides when the trajectory succeeded, must be aborted, or was
//!    cancelled.
//!
//! ## Following in time, under the safety controller
//! The follower keeps its own trajectory time `τ`. Each tick `τ` advances by the elapsed time
//! scaled by how well the arm keeps up: fully while the largest joint error to the reference
//! `r(τ)` is at most half the path tolerance, not at all once it reaches the path tolerance, in
//! proportion between. When the safety controller slows the arm (a human close by) or a
//! protective stop holds it, the error grows, `τ` slows down or waits, and the arm resumes the
//! trajectory where it left it instead of cutting a corner to where the clock says it should
//! be. The reference between two points is a cubic Hermite segment when both points give
//! velocities (what MoveIt sends), else linear.
//!
//! ## Outcomes
//! - **succeeded**: `τ` reached the end and every joint is within its goal tolerance of the last
//!   point while the arm is settled (all joint speeds below the settle speed);
//! - **aborted, blocked**: `τ` stood still (advanced at less than [`CREEP_RATE`]) for
//!   `path_timeout` (the arm could not follow: a
//!   human in the way, a protective stop, or a hold for a link fault or the operator), or the
//!   goal was not reached within the goal time tolerance after `τ` reached the end;
//! - **cancelled**: the driver cancelled it; the arm holds at the setpoint commanded at that
//!   tick, which is where the controller was already going, so the command does not jump.
//!
//! After any outcome the arm holds (at the last point, or where it was cancelled or aborted)
//! until the next trajectory.

use crate::params::{Bound, ParamErrors, Range};
use crate::robot::{DOF, JointVector, RobotModel};
use crate::telemetry::Joints;

/// Most points a trajectory may have: the follower's buffer is this large (about 100 KiB),
/// allocated once. MoveIt's trajectories have tens to a few hundred points.
pub const MAX_TRAJECTORY_POINTS: usize = 1024;

/// Longest trajectory accepted, s. A longer one is almost certainly a unit mistake
/// (nanoseconds for seconds) rather than an hour-long motion.
pub const MAX_TRAJECTORY_DURATION_S: f64 = 3600.0;

/// Below this rate (trajectory time per real time) the trajectory counts as standing still
/// for `path_timeout`: an arm held off its path by the safety controller creeps towards it
/// ever more slowly and would otherwise never time out.
pub const CREEP_RATE: f64 = 0.1;

/// One point of a joint trajectory, in the robot model's joint order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Time from the start of the trajectory, s.
    pub t: f64,
    /// Joint positions, rad.
    pub q: JointVector,
    /// Joint velocities, rad/s, when the planner gave them.
    pub qd: Option<JointVector>,
}

/// Why a trajectory was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// No points at all.
    #[error("the trajectory has no points")]
    Empty,
    /// More points than the follower holds.
    #[error("the trajectory has {len} points, more than the {max} serocs follows")]
    TooManyPoints {
        /// Points given.
        len: usize,
        /// [`MAX_TRAJECTORY_POINTS`].
        max: usize,
    },
    /// A NaN or infinite number.
    #[error("points[{point}].{field}[{joint}] is {value}, not a finite number")]
    NonFinite {
        /// Point index.
        point: usize,
        /// `positions` or `velocities`.
        field: &'static str,
        /// Joint index in the robot model's order.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// A time that is negative, not finite or too late.
    #[error("points[{point}].time_from_start is {t} s, outside [0, {MAX_TRAJECTORY_DURATION_S}] s")]
    BadTime {
        /// Point index.
        point: usize,
        /// The time, s.
        t: f64,
    },
    /// Times not strictly increasing.
    #[error(
        "points[{point}].time_from_start is {t} s, not after points[{}].time_from_start = {previous} s (times must increase strictly)",
        point - 1
    )]
    TimeNotIncreasing {
        /// Point index.
        point: usize,
        /// Its time, s.
        t: f64,
        /// The previous point's time, s.
        previous: f64,
    },
    /// A position outside the joint limits.
    #[error(
        "points[{point}].positions: {joint_name} = {value} rad is outside its limits [{lower}, {upper}] rad"
    )]
    OutOfLimits {
        /// Point index.
        point: usize,
        /// Joint index.
        joint: usize,
        /// The URDF joint name.
        joint_name: String,
        /// The value, rad.
        value: f64,
        /// Lower limit, rad.
        lower: f64,
        /// Upper limit, rad.
        upper: f64,
    },
    /// A goal tolerance that is not a positive finite number.
    #[error("goal_tolerance of {joint_name} is {value} rad, not a positive finite number")]
    BadTolerance {
        /// The URDF joint name.
        joint_name: String,
        /// The value given.
        value: f64,
    },
}

/// A checked trajectory, ready for [`TrajectoryFollower::start`].
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    points: Vec<TrajectoryPoint>,
    goal_tolerance: Option<JointVector>,
    goal_time_tolerance: Option<f64>,
}

impl Trajectory {
    /// Checks `points` (robot model joint order) against `model` (module docs, stage 1).
    pub fn new(points: Vec<TrajectoryPoint>, model: &RobotModel) -> Result<Self, TrajectoryError> {
        if points.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        if points.len() > MAX_TRAJECTORY_POINTS {
            return Err(TrajectoryError::TooManyPoints {
                len: points.len(),
                max: MAX_TRAJECTORY_POINTS,
            });
        }
        let limits = model.limits();
        let mut previous: Option<f64> = None;
        for (i, p) in points.iter().enumerate() {
            if !p.t.is_finite() || p.t < 0.0 || p.t > MAX_TRAJECTORY_DURATION_S {
                return Err(TrajectoryError::BadTime { point: i, t: p.t });
            }
            if let Some(prev) = previous
                && p.t <= prev
            {
                return Err(TrajectoryError::TimeNotIncreasing {
                    point: i,
                    t: p.t,
                    previous: prev,
                });
            }
            previous = Some(p.t);
            let fields = [("positions", Some(p.q)), ("velocities", p.qd)];
            for (field, v) in fields {
                let Some(v) = v else { continue };
                if let Some(j) = (0..DOF).find(|&j| !v[j].is_finite()) {
                    return Err(TrajectoryError::NonFinite {
                        point: i,
                        field,
                        joint: j,
                        value: v[j],
                    });
                }
            }
            for j in 0..DOF {
                if p.q[j] < limits.lower[j] || p.q[j] > limits.upper[j] {
                    return Err(TrajectoryError::OutOfLimits {
                        point: i,
                        joint: j,
                        joint_name: model.joint_names()[j].clone(),
                        value: p.q[j],
                        lower: limits.lower[j],
                        upper: limits.upper[j],
                    });
                }
            }
        }
        Ok(Self {
            points,
            goal_tolerance: None,
            goal_time_tolerance: None,
        })
    }

    /// Sets a goal tolerance per joint, rad (the goal's own, instead of the follower's
    /// default); each must be positive and finite.
    pub fn with_goal_tolerance(
        mut self,
        tolerance: JointVector,
        model: &RobotModel,
    ) -> Result<Self, TrajectoryError> {
        if let Some(j) = (0..DOF).find(|&j| !(tolerance[j].is_finite() && tolerance[j] > 0.0)) {
            return Err(TrajectoryError::BadTolerance {
                joint_name: model.joint_names()[j].clone(),
                value: tolerance[j],
            });
        }
        self.goal_tolerance = Some(tolerance);
        Ok(self)
    }

    /// Sets how long after the trajectory's end the goal may still be reached, s (the goal's
    /// own, instead of the follower's default). Zero, negative or non-finite values keep the
    /// default, as control_msgs says of unset tolerances.
    pub fn with_goal_time_tolerance(mut self, seconds: f64) -> Self {
        self.goal_time_tolerance = (seconds.is_finite() && seconds > 0.0).then_some(seconds);
        self
    }

    /// The points.
    pub fn points(&self) -> &[TrajectoryPoint] {
        &self.points
    }

    /// Time of the last point, s.
    pub fn duration(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.t)
    }
}

/// How the follower judges a trajectory. `serocs run` reads them from `[trajectory]`
/// (docs/serocs.toml).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowParams {
    /// Goal tolerance per joint when the trajectory gives none, rad, > 0.
    pub goal_tolerance: f64,
    /// Largest joint error to the reference at which the trajectory time still advances,
    /// rad, > 0 (it advances fully up to half of this).
    pub path_tolerance: f64,
    /// Longest the trajectory time may stand still before the trajectory is aborted, s, > 0.
    pub path_timeout: f64,
    /// How long after the end the goal may still be reached when the trajectory gives no
    /// goal time tolerance, s, > 0.
    pub goal_time_tolerance: f64,
    /// Joint speed below which the arm counts as settled at the goal, rad/s, > 0.
    pub settle_speed: f64,
}

impl Default for FollowParams {
    fn default() -> Self {
        Self {
            goal_tolerance: 0.01,
            path_tolerance: 0.2,
            path_timeout: 10.0,
            goal_time_tolerance: 5.0,
            settle_speed: crate::task::SETTLE_SPEED,
        }
    }
}

impl FollowParams {
    /// Checks every value, naming each key at fault under `prefix` (`trajectory.`).
    pub fn validate(&self, prefix: &str) -> Result<(), ParamErrors> {
        let mut errors = ParamErrors::new();
        let within = |lo: f64, hi: f64| Range::new(Bound::Inclusive(lo), Bound::Inclusive(hi));
        for (key, value, range) in [
            ("goal_tolerance_rad", self.goal_tolerance, within(1e-6, 1.0)),
            ("path_tolerance_rad", self.path_tolerance, within(1e-3, 3.2)),
            ("path_timeout_s", self.path_timeout, within(0.1, 3600.0)),
            (
                "goal_time_tolerance_s",
                self.goal_time_tolerance,
                within(0.0, 3600.0),
            ),
            ("settle_speed", self.settle_speed, within(1e-4, 1.0)),
        ] {
            errors.check(&format!("{prefix}{key}"), value, range);
        }
        errors.into_result()
    }
}

/// Where the follower is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum FollowState {
    /// No trajectory yet: the arm holds where control started.
    #[default]
    Idle = 0,
    /// Following a trajectory.
    Following = 1,
    /// The last trajectory reached its goal.
    Succeeded = 2,
    /// The last trajectory was aborted ([`AbortReason`]).
    Aborted = 3,
    /// The last trajectory was cancelled.
    Cancelled = 4,
}

/// Why a trajectory was aborted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum AbortReason {
    /// Not aborted.
    #[default]
    None = 0,
    /// The arm waited `path_timeout` with a human close (within the replan distance, or a
    /// protective stop): the human blocked the path.
    HumanBlocking = 1,
    /// The arm waited `path_timeout` while held for a fault or the operator (link lost, e-stop,
    /// stale state, operator stop).
    Held = 2,
    /// The arm waited `path_timeout` with no human close: it could not follow (the safety
    /// controller's limits, a slow controller, an unreachable point).
    PathTimeout = 3,
    /// The end was reached but a joint stayed outside its goal tolerance for the goal time
    /// tolerance.
    GoalTolerance = 4,
}

impl AbortReason {
    /// A short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::HumanBlocking => "human_blocking",
            Self::Held => "held",
            Self::PathTimeout => "path_timeout",
            Self::GoalTolerance => "goal_tolerance",
        }
    }
}

/// The follower in the telemetry record: what the action server reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryTelemetry {
    /// The driver's id of the trajectory (0: none yet).
    pub id: u64,
    /// Where the follower is.
    pub state: FollowState,
    /// Why it aborted ([`AbortReason::None`] otherwise).
    pub reason: AbortReason,
    /// For an abort: the joint with the largest error (model order).
    pub joint: u8,
    /// For an abort: that joint's error, rad; for a blocked path also the time waited, below.
    pub error_at_abort: f64,
    /// How long the trajectory time has stood still, s.
    pub waiting_s: f64,
    /// Trajectory time `τ`, s.
    pub progress: f64,
    /// Time of the last point, s.
    pub duration: f64,
    /// The reference at `τ`, rad.
    pub desired: Joints,
    /// Its velocity, rad/s.
    pub desired_qd: Joints,
    /// The measured joints, rad.
    pub actual: Joints,
    /// The measured joint velocities, rad/s.
    pub actual_qd: Joints,
    /// `desired − actual`, rad.
    pub error: Joints,
}

/// Follows one trajectory at a time in the control tick (module docs). Allocates only in
/// [`new`](Self::new).
#[derive(Debug)]
pub struct TrajectoryFollower {
    params: FollowParams,
    points: Box<[TrajectoryPoint]>,
    len: usize,
    goal_tolerance: JointVector,
    goal_time_tolerance: f64,
    tau: f64,
    last_t: Option<f64>,
    still_since: Option<f64>,
    end_since: Option<f64>,
    hold: Option<JointVector>,
    telemetry: TrajectoryTelemetry,
}

impl TrajectoryFollower {
    /// An idle follower with its point buffer ([`MAX_TRAJECTORY_POINTS`]).
    pub fn new(params: FollowParams) -> Self {
        let empty = TrajectoryPoint {
            t: 0.0,
            q: JointVector::zeros(),
            qd: None,
        };
        Self {
            params,
            points: vec![empty; MAX_TRAJECTORY_POINTS].into_boxed_slice(),
            len: 0,
            goal_tolerance: JointVector::repeat(params.goal_tolerance),
            goal_time_tolerance: params.goal_time_tolerance,
            tau: 0.0,
            last_t: None,
            still_since: None,
            end_since: None,
            hold: None,
            telemetry: TrajectoryTelemetry::default(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &FollowParams {
        &self.params
    }

    /// Starts `trajectory` under the driver's `id` at the next tick, replacing (preempting) any
    /// trajectory in progress. Copies the points; does not allocate.
    pub fn start(&mut self, id: u64, trajectory: &Trajectory) {
        let n = trajectory.points.len().min(MAX_TRAJECTORY_POINTS);
        self.points[..n].copy_from_slice(&trajectory.points[..n]);
        self.len = n;
        self.goal_tolerance = trajectory
            .goal_tolerance
            .unwrap_or_else(|| JointVector::repeat(self.params.goal_tolerance));
        self.goal_time_tolerance = trajectory
            .goal_time_tolerance
            .unwrap_or(self.params.goal_time_tolerance);
        self.tau = 0.0;
        self.last_t = None;
        self.still_since = None;
        self.end_since = None;
        self.hold = None;
        self.telemetry = TrajectoryTelemetry {
            id,
            state: FollowState::Following,
            duration: self.points[n - 1].t,
            ..TrajectoryTelemetry::default()
        };
    }

    /// Cancels the trajectory in progress (if any): the arm holds at `hold_at` (the cell's
    /// setpoint of the last tick).
    pub fn cancel(&mut self, hold_at: JointVector) {
        if self.telemetry.state == FollowState::Following {
            self.telemetry.state = FollowState::Cancelled;
        }
        self.hold = Some(hold_at);
    }

    /// The follower's record.
    pub fn telemetry(&self) -> &TrajectoryTelemetry {
        &self.telemetry
    }

    /// Whether a trajectory is in progress.
    pub fn is_following(&self) -> bool {
        self.telemetry.state == FollowState::Following
    }

    /// The reference position and velocity at trajectory time `tau` (clamped to the
    /// trajectory). The first point is reached from where the arm was when it started
    /// ([`step`](Self::step) holds `τ` at 0 until it is close).
    pub fn sample(&self, tau: f64) -> (JointVector, JointVector) {
        let pts = &self.points[..self.len];
        let Some(last) = pts.last() else {
            return (JointVector::zeros(), JointVector::zeros());
        };
        if tau <= pts[0].t {
            return (pts[0].q, JointVector::zeros());
        }
        if tau >= last.t {
            return (last.q, JointVector::zeros());
        }
        // The segment [a, b] with a.t < tau <= b.t (binary search: times increase strictly).
        let k = pts.partition_point(|p| p.t < tau).max(1);
        let (a, b) = (&pts[k - 1], &pts[k]);
        let h = b.t - a.t;
        let s = (tau - a.t) / h;
        match (a.qd, b.qd) {
            (Some(va), Some(vb)) => {
                // Cubic Hermite: positions and velocities at both ends.
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                let q = a.q * h00 + va * (h10 * h) + b.q * h01 + vb * (h11 * h);
                let d00 = (6.0 * s2 - 6.0 * s) / h;
                let d10 = 3.0 * s2 - 4.0 * s + 1.0;
                let d01 = (-6.0 * s2 + 6.0 * s) / h;
                let d11 = 3.0 * s2 - 2.0 * s;
                let qd = a.q * d00 + va * d10 + b.q * d01 + vb * d11;
                (q, qd)
            }
            _ => (a.q + (b.q - a.q) * s, (b.q - a.q) / h),
        }
    }

    /// One tick while the cell holds the arm (a fault or the operator): the trajectory time
    /// stands still, and a hold longer than `path_timeout` aborts ([`AbortReason::Held`]).
    pub fn step_held(&mut self, t: f64, q: &JointVector) {
        self.last_t = Some(t);
        if !self.is_following() {
            return;
        }
        let since = *self.still_since.get_or_insert(t);
        self.telemetry.waiting_s = t - since;
        if t - since >= self.params.path_timeout {
            self.abort(AbortReason::Held, q);
        }
    }

    /// One control tick with the arm measured at `(q, qd)`; `human_close` says whether a
    /// human is within the replan distance or a protective stop is in force (for the abort
    /// reason). Returns the reference `(q_ref, qd_ref)` for the next tick.
    pub fn step(
        &mut self,
        t: f64,
        q: &JointVector,
        qd: &JointVector,
        human_close: bool,
    ) -> (JointVector, JointVector) {
        let dt = self.last_t.map_or(0.0, |lt| (t - lt).max(0.0));
        self.last_t = Some(t);
        self.telemetry.actual = (*q).into();
        self.telemetry.actual_qd = (*qd).into();
        if !self.is_following() {
            let hold = *self.hold.get_or_insert(*q);
            self.telemetry.desired = hold.into();
            self.telemetry.desired_qd = [0.0; DOF];
            self.telemetry.error = (hold - q).into();
            return (hold, JointVector::zeros());
        }
        let end = self.points[self.len - 1].t;
        let (r, _) = self.sample(self.tau);
        let e = (r - q).amax();
        let tol = self.params.path_tolerance;
        let rate = ((tol - e) / (0.5 * tol)).clamp(0.0, 1.0);
        if self.tau < end {
            if rate < CREEP_RATE {
                let since = *self.still_since.get_or_insert(t);
                self.telemetry.waiting_s = t - since;
                if t - since >= self.params.path_timeout {
                    let reason = if human_close {
                        AbortReason::HumanBlocking
                    } else {
                        AbortReason::PathTimeout
                    };
                    self.abort(reason, q);
                    return (self.hold.unwrap_or(*q), JointVector::zeros());
                }
            } else {
                self.still_since = None;
                self.telemetry.waiting_s = 0.0;
            }
            self.tau = (self.tau + rate * dt).min(end);
        }
        let (q_ref, qd_ref) = self.sample(self.tau);
        let qd_ref = qd_ref * rate;
        self.telemetry.progress = self.tau;
        self.telemetry.desired = q_ref.into();
        self.telemetry.desired_qd = qd_ref.into();
        self.telemetry.error = (q_ref - q).into();
        if self.tau >= end {
            let goal = self.points[self.len - 1].q;
            let within = (0..DOF).all(|j| (q[j] - goal[j]).abs() <= self.goal_tolerance[j]);
            if within && qd.amax() <= self.params.settle_speed {
                self.telemetry.state = FollowState::Succeeded;
                self.hold = Some(goal);
            } else {
                let since = *self.end_since.get_or_insert(t);
                if t - since > self.goal_time_tolerance {
                    let reason = if human_close {
                        AbortReason::HumanBlocking
                    } else {
                        AbortReason::GoalTolerance
                    };
                    self.abort(reason, q);
                    return (self.hold.unwrap_or(*q), JointVector::zeros());
                }
            }
        }
        (q_ref, qd_ref)
    }

    fn abort(&mut self, reason: AbortReason, q: &JointVector) {
        let (r, _) = self.sample(self.tau);
        let err = r - q;
        let joint = (0..DOF)
            .max_by(|&a, &b| err[a].abs().total_cmp(&err[b].abs()))
            .unwrap_or(0);
        self.telemetry.state = FollowState::Aborted;
        self.telemetry.reason = reason;
        self.telemetry.joint = joint as u8;
        self.telemetry.error_at_abort = err[joint];
        self.hold = Some(*q);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> RobotModel {
        RobotModel::lrmate200id7l()
    }

    fn point(t: f64, q: [f64; DOF]) -> TrajectoryPoint {
        TrajectoryPoint {
            t,
            q: JointVector::from(q),
            qd: None,
        }
    }

    #[test]
    fn malformed_trajectories_are_refused_with_the_point_at_fault() {
        let m = model();
        assert_eq!(Trajectory::new(vec![], &m), Err(TrajectoryError::Empty));
        let nan = vec![
            point(0.0, [0.0; DOF]),
            point(1.0, [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]),
        ];
        let e = Trajectory::new(nan, &m).unwrap_err();
        assert!(
            matches!(
                e,
                TrajectoryError::NonFinite {
                    point: 1,
                    joint: 1,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("points[1].positions[1]"), "{e}");
        let back = vec![
            point(0.0, [0.0; DOF]),
            point(1.0, [0.0; DOF]),
            point(1.0, [0.0; DOF]),
        ];
        let e = Trajectory::new(back, &m).unwrap_err();
        assert!(
            matches!(e, TrajectoryError::TimeNotIncreasing { point: 2, .. }),
            "{e}"
        );
        let far = vec![point(0.0, [0.0, 0.0, 0.0, 0.0, 0.0, 100.0])];
        let e = Trajectory::new(far, &m).unwrap_err();
        assert!(
            matches!(
                e,
                TrajectoryError::OutOfLimits {
                    point: 0,
                    joint: 5,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains(&m.joint_names()[5]), "{e}");
        let neg = vec![point(-1.0, [0.0; DOF])];
        assert!(matches!(
            Trajectory::new(neg, &m),
            Err(TrajectoryError::BadTime { point: 0, .. })
        ));
        let many = (0..=MAX_TRAJECTORY_POINTS).map(|i| point(i as f64 * 0.01, [0.0; DOF]));
        assert!(matches!(
            Trajectory::new(many.collect(), &m),
            Err(TrajectoryError::TooManyPoints { .. })
        ));
        let ok = Trajectory::new(vec![point(0.5, [0.0; DOF])], &m).unwrap();
        assert!(
            ok.with_goal_tolerance(JointVector::repeat(0.0), &m)
                .is_err()
        );
    }

    #[test]
    fn sampling_meets_the_points_and_their_velocities() {
        let m = model();
        let v = JointVector::repeat(0.2);
        let pts = vec![
            TrajectoryPoint {
                t: 0.0,
                q: JointVector::zeros(),
                qd: Some(JointVector::zeros()),
            },
            TrajectoryPoint {
                t: 1.0,
                q: JointVector::repeat(0.1),
                qd: Some(v),
            },
            TrajectoryPoint {
                t: 2.0,
                q: JointVector::repeat(0.3),
                qd: Some(JointVector::zeros()),
            },
        ];
        let traj = Trajectory::new(pts, &m).unwrap();
        let mut f = TrajectoryFollower::new(FollowParams::default());
        f.start(1, &traj);
        let (q, qd) = f.sample(1.0);
        assert!((q - JointVector::repeat(0.1)).amax() < 1e-12);
        assert!((qd - v).amax() < 1e-12);
        let (q, qd) = f.sample(1.0 + 1e-9);
        assert!((q - JointVector::repeat(0.1)).amax() < 1e-8 && (qd - v).amax() < 1e-6);
        assert_eq!(f.sample(5.0).0, JointVector::repeat(0.3));
        assert_eq!(f.sample(5.0).1, JointVector::zeros());
    }

    #[test]
    fn follow_params_are_checked_by_key() {
        let bad = FollowParams {
            path_timeout: 0.0,
            ..FollowParams::default()
        };
        let e = bad.validate("trajectory.").unwrap_err();
        assert_eq!(e.keys(), ["trajectory.path_timeout_s"]);
        assert!(FollowParams::default().validate("trajectory.").is_ok());
    }
}
