//! Trajectories from the lab: the `joint_trajectory_action` action server
//! (control_msgs/FollowJointTrajectory, what ROS-Industrial's industrial_robot_client offers
//! and MoveIt's `FollowJointTrajectory` controllers talk to) and the `joint_path_command`
//! topic (trajectory_msgs/JointTrajectory).
//!
//! Two layers. [`ActionServer`] is sans-IO: it takes decoded goals, cancels and the control
//! loop's follower record ([`TrajectoryTelemetry`]) and returns [`Effect`]s — results,
//! feedback, commands for the control loop — implementing actionlib's goal status protocol:
//! an accepted goal is ACTIVE at once (there is no queue: a new goal preempts the running
//! one, as actionlib's SimpleActionServer does), a rejected one REJECTED with its
//! FollowJointTrajectoryResult error code; a cancel moves the active goal to PREEMPTING and,
//! once the control loop reports the arm held, PREEMPTED; the end of a trajectory is
//! SUCCEEDED or ABORTED with its reason. Cancels select goals as actionlib's do (an empty id
//! and zero stamp: every goal; a stamp: every goal accepted at or before it; an id: that
//! goal). Finished goals stay in the status list for [`STATUS_LIST_TIMEOUT_S`], at most
//! [`MAX_GOALS`] are kept. [`TrajectoryInterface`] is the thin transport on a [`Node`].
//!
//! [`goal_to_trajectory`] is the one check of a goal: joint names must be the robot's (any
//! order; the points are reordered), every point must have one position per joint (and
//! velocities, if any, one per joint), then [`Trajectory::new`] checks times, finiteness and
//! limits. A topic trajectory with no points stops the arm (what industrial_robot_client
//! does with one).

use super::node::{Node, NodeError};
use super::publisher::Publisher;
use super::subscriber::Subscriber;
use serocs_control::robot::{DOF, JointVector, RobotModel};
use serocs_control::trajectory::{
    AbortReason, FollowState, Trajectory, TrajectoryPoint, TrajectoryTelemetry,
};
use serocs_ros1_msgs::actionlib_msgs::{GoalID, GoalStatus, GoalStatusArray};
use serocs_ros1_msgs::control_msgs::{
    FollowJointTrajectoryActionFeedback, FollowJointTrajectoryActionGoal,
    FollowJointTrajectoryActionResult, FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal,
    FollowJointTrajectoryResult, JointTolerance,
};
use serocs_ros1_msgs::std_msgs::Header;
use serocs_ros1_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use serocs_ros1_msgs::{Duration, Time};

/// The action's namespace (relative, remappable): `joint_trajectory_action/goal`, …
pub const ACTION_NAMESPACE: &str = "joint_trajectory_action";
/// The topic of plain trajectories (relative, remappable).
pub const PATH_COMMAND_TOPIC: &str = "joint_path_command";
/// Most goals kept for the status list; the oldest finished ones go first.
pub const MAX_GOALS: usize = 32;
/// How long a finished goal stays in the status list, s (actionlib's default).
pub const STATUS_LIST_TIMEOUT_S: f64 = 5.0;
/// Period of `status`, s (actionlib's default 5 Hz).
pub const STATUS_PERIOD_S: f64 = 0.2;
/// Shortest time between two feedback messages, s.
pub const FEEDBACK_PERIOD_S: f64 = 0.1;
/// Goals and cancels buffered per subscriber before the oldest are dropped.
pub const INPUT_QUEUE: usize = 16;

/// What the control loop is to do with the external trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum TrajectoryCommand {
    /// Follow this trajectory under this id (preempting any other).
    Follow {
        /// Id the follower's record will carry.
        id: u64,
        /// The checked trajectory.
        trajectory: Trajectory,
    },
    /// Cancel the trajectory in progress: hold.
    Cancel,
}

/// What the server wants done.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Publish on `result`.
    Result(FollowJointTrajectoryActionResult),
    /// Publish on `feedback` (boxed: it is much larger than the others).
    Feedback(Box<FollowJointTrajectoryActionFeedback>),
    /// Hand to the control loop.
    Command(TrajectoryCommand),
}

/// Why a goal is refused: a FollowJointTrajectoryResult error code and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GoalError {
    /// `INVALID_GOAL`, `INVALID_JOINTS`, …
    pub code: i32,
    /// What is wrong, naming the point, joint or field.
    pub text: String,
}

impl GoalError {
    fn joints(text: String) -> Self {
        Self {
            code: FollowJointTrajectoryResult::INVALID_JOINTS,
            text,
        }
    }
    fn goal(text: String) -> Self {
        Self {
            code: FollowJointTrajectoryResult::INVALID_GOAL,
            text,
        }
    }
}

fn secs(d: &Duration) -> f64 {
    f64::from(d.sec) + f64::from(d.nsec) * 1e-9
}

/// For each of the robot's joints, its index in `names`; `INVALID_JOINTS` unless `names` is
/// the robot's joints in some order, each once.
pub fn joint_order(names: &[String], model: &RobotModel) -> Result<[usize; DOF], GoalError> {
    let robot = model.joint_names();
    let mismatch = || {
        GoalError::joints(format!(
            "joint_names {names:?} are not the robot's joints {robot:?} (in any order, each once)"
        ))
    };
    if names.len() != DOF {
        return Err(mismatch());
    }
    let mut order = [0; DOF];
    for (j, name) in robot.iter().enumerate() {
        let mut at = names.iter().enumerate().filter(|(_, n)| *n == name);
        match (at.next(), at.next()) {
            (Some((i, _)), None) => order[j] = i,
            _ => return Err(mismatch()),
        }
    }
    Ok(order)
}

/// Checks a trajectory message and reorders it into the robot's joint order.
pub fn trajectory_points(
    msg: &JointTrajectory,
    model: &RobotModel,
) -> Result<(Vec<TrajectoryPoint>, [usize; DOF]), GoalError> {
    let order = joint_order(&msg.joint_names, model)?;
    if msg.points.len() > serocs_control::trajectory::MAX_TRAJECTORY_POINTS {
        return Err(GoalError::goal(format!(
            "the trajectory has {} points, more than the {} serocs follows",
            msg.points.len(),
            serocs_control::trajectory::MAX_TRAJECTORY_POINTS
        )));
    }
    let mut points = Vec::with_capacity(msg.points.len());
    for (i, p) in msg.points.iter().enumerate() {
        if p.positions.len() != DOF {
            return Err(GoalError::goal(format!(
                "points[{i}].positions has {} values, the robot has {DOF} joints",
                p.positions.len()
            )));
        }
        if !p.velocities.is_empty() && p.velocities.len() != DOF {
            return Err(GoalError::goal(format!(
                "points[{i}].velocities has {} values: give none or one per joint ({DOF})",
                p.velocities.len()
            )));
        }
        let q = JointVector::from_fn(|j, _| p.positions[order[j]]);
        let qd =
            (!p.velocities.is_empty()).then(|| JointVector::from_fn(|j, _| p.velocities[order[j]]));
        points.push(TrajectoryPoint {
            t: secs(&p.time_from_start),
            q,
            qd,
        });
    }
    Ok((points, order))
}

/// The one check of a FollowJointTrajectory goal (module docs): its trajectory, its goal
/// tolerances by joint name (a position tolerance ≤ 0 keeps the default, as control_msgs
/// says) and its goal time tolerance. The path tolerances are not used: serocs slows down
/// and waits rather than aborting when the arm is held off the path (docs/ros1.md).
pub fn goal_to_trajectory(
    goal: &FollowJointTrajectoryGoal,
    model: &RobotModel,
    default_tolerance: f64,
) -> Result<Trajectory, GoalError> {
    let (points, _) = trajectory_points(&goal.trajectory, model)?;
    let mut trajectory =
        Trajectory::new(points, model).map_err(|e| GoalError::goal(e.to_string()))?;
    if !goal.goal_tolerance.is_empty() {
        let tolerance = tolerances(&goal.goal_tolerance, model, default_tolerance)?;
        trajectory = trajectory
            .with_goal_tolerance(tolerance, model)
            .map_err(|e| GoalError::goal(e.to_string()))?;
    }
    Ok(trajectory.with_goal_time_tolerance(secs(&goal.goal_time_tolerance)))
}

fn tolerances(
    given: &[JointTolerance],
    model: &RobotModel,
    default: f64,
) -> Result<JointVector, GoalError> {
    let mut out = JointVector::repeat(default);
    for t in given {
        let Some(j) = model.joint_names().iter().position(|n| *n == t.name) else {
            return Err(GoalError::joints(format!(
                "goal_tolerance names joint '{}', not one of the robot's {:?}",
                t.name,
                model.joint_names()
            )));
        };
        if t.position.is_nan() {
            return Err(GoalError::goal(format!(
                "goal_tolerance of {} is NaN",
                t.name
            )));
        }
        if t.position > 0.0 {
            out[j] = t.position;
        }
    }
    Ok(out)
}

#[derive(Debug, Clone)]
struct Entry {
    id: GoalID,
    status: u8,
    text: String,
    /// The id the control loop's record carries for it.
    seq: u64,
    ended_at: Option<f64>,
}

/// The sans-IO goal state machine (module docs).
#[derive(Debug)]
pub struct ActionServer {
    joint_names: Vec<String>,
    goals: Vec<Entry>,
    next_seq: u64,
    /// The id of the trajectory last handed to the control loop (a goal's or a topic's).
    current: u64,
    last_feedback: Option<f64>,
}

impl ActionServer {
    /// A server for a robot with these joint names (feedback carries them).
    pub fn new(joint_names: Vec<String>) -> Self {
        Self {
            joint_names,
            goals: Vec::with_capacity(MAX_GOALS),
            next_seq: 1,
            current: 0,
            last_feedback: None,
        }
    }

    fn result(
        entry: &Entry,
        stamp: Time,
        code: i32,
        text: &str,
    ) -> FollowJointTrajectoryActionResult {
        FollowJointTrajectoryActionResult {
            header: Header {
                stamp,
                ..Header::default()
            },
            status: GoalStatus {
                goal_id: entry.id.clone(),
                status: entry.status,
                text: entry.text.clone(),
            },
            result: FollowJointTrajectoryResult {
                error_code: code,
                error_string: text.to_string(),
            },
        }
    }

    fn finish(
        &mut self,
        i: usize,
        now: f64,
        stamp: Time,
        status: u8,
        code: i32,
        text: String,
    ) -> Effect {
        let e = &mut self.goals[i];
        e.status = status;
        e.text = text.clone();
        e.ended_at = Some(now);
        Effect::Result(Self::result(e, stamp, code, &text))
    }

    fn active_index(&self) -> Option<usize> {
        self.goals.iter().position(|e| {
            e.ended_at.is_none()
                && (e.status == GoalStatus::ACTIVE || e.status == GoalStatus::PREEMPTING)
        })
    }

    fn make_room(&mut self) {
        if self.goals.len() >= MAX_GOALS
            && let Some(i) = self.goals.iter().position(|e| e.ended_at.is_some())
        {
            self.goals.remove(i);
        }
    }

    /// A goal arrived at `now` (s, any monotonic clock; `stamp`: ROS time for headers);
    /// `check` turns it into a trajectory or says why not ([`goal_to_trajectory`]).
    pub fn on_goal(
        &mut self,
        now: f64,
        stamp: Time,
        goal: &FollowJointTrajectoryActionGoal,
        check: impl FnOnce(&FollowJointTrajectoryGoal) -> Result<Trajectory, GoalError>,
    ) -> Vec<Effect> {
        let mut out = Vec::new();
        if self.goals.iter().any(|e| e.id.id == goal.goal_id.id) {
            return out; // actionlib ignores a goal id it has seen
        }
        let mut id = goal.goal_id.clone();
        if id.stamp == Time::default() {
            id.stamp = stamp;
        }
        self.make_room();
        let seq = self.next_seq;
        self.next_seq += 1;
        self.goals.push(Entry {
            id,
            status: GoalStatus::PENDING,
            text: String::new(),
            seq,
            ended_at: None,
        });
        let i = self.goals.len() - 1;
        match check(&goal.goal) {
            Err(e) => {
                out.push(self.finish(i, now, stamp, GoalStatus::REJECTED, e.code, e.text));
            }
            Ok(trajectory) => {
                if let Some(a) = self.active_index() {
                    let text = format!("preempted by goal '{}'", goal.goal_id.id);
                    out.push(self.finish(a, now, stamp, GoalStatus::PREEMPTED, 0, text));
                }
                self.goals[i].status = GoalStatus::ACTIVE;
                self.current = seq;
                self.last_feedback = None;
                out.push(Effect::Command(TrajectoryCommand::Follow {
                    id: seq,
                    trajectory,
                }));
            }
        }
        out
    }

    /// A `joint_path_command` trajectory was taken: it preempts the active goal. Returns the
    /// id to follow it under, and the result of the preempted goal.
    pub fn on_path_command(&mut self, now: f64, stamp: Time) -> (u64, Option<Effect>) {
        let seq = self.next_seq;
        self.next_seq += 1;
        self.current = seq;
        let preempted = self.active_index().map(|a| {
            let text = "preempted by a joint_path_command trajectory".to_string();
            self.finish(a, now, stamp, GoalStatus::PREEMPTED, 0, text)
        });
        (seq, preempted)
    }

    /// A cancel request (actionlib's selection rules, module docs).
    pub fn on_cancel(&mut self, now: f64, stamp: Time, cancel: &GoalID) -> Vec<Effect> {
        let all = cancel.id.is_empty() && cancel.stamp == Time::default();
        let mut out = Vec::new();
        for i in 0..self.goals.len() {
            let e = &self.goals[i];
            let selected = all
                || (!cancel.id.is_empty() && e.id.id == cancel.id)
                || (cancel.stamp != Time::default() && e.id.stamp <= cancel.stamp);
            if !selected || e.ended_at.is_some() {
                continue;
            }
            match e.status {
                GoalStatus::PENDING => {
                    let text = "cancelled before it started".to_string();
                    out.push(self.finish(i, now, stamp, GoalStatus::RECALLED, 0, text));
                }
                GoalStatus::ACTIVE => {
                    self.goals[i].status = GoalStatus::PREEMPTING;
                    if self.goals[i].seq == self.current {
                        out.push(Effect::Command(TrajectoryCommand::Cancel));
                    } else {
                        let text = "cancelled".to_string();
                        out.push(self.finish(i, now, stamp, GoalStatus::PREEMPTED, 0, text));
                    }
                }
                _ => {}
            }
        }
        out
    }

    /// The control loop's follower record of a tick: feedback while the active goal runs,
    /// its result when it ends.
    pub fn on_progress(&mut self, now: f64, stamp: Time, tel: &TrajectoryTelemetry) -> Vec<Effect> {
        let mut out = Vec::new();
        let Some(i) = self
            .goals
            .iter()
            .position(|e| e.seq == tel.id && e.ended_at.is_none())
        else {
            return out;
        };
        let joint = || {
            self.joint_names
                .get(usize::from(tel.joint))
                .cloned()
                .unwrap_or_default()
        };
        match tel.state {
            FollowState::Idle => {}
            FollowState::Following => {
                if self.goals[i].status == GoalStatus::ACTIVE
                    && self
                        .last_feedback
                        .is_none_or(|t| now - t >= FEEDBACK_PERIOD_S)
                {
                    self.last_feedback = Some(now);
                    out.push(Effect::Feedback(Box::new(self.feedback(i, stamp, tel))));
                }
            }
            FollowState::Succeeded => {
                let text = "goal reached within goal_tolerance".to_string();
                out.push(self.finish(i, now, stamp, GoalStatus::SUCCEEDED, 0, text));
            }
            FollowState::Cancelled => {
                let text = "cancelled: the arm holds".to_string();
                out.push(self.finish(i, now, stamp, GoalStatus::PREEMPTED, 0, text));
            }
            FollowState::Aborted => {
                let (code, text) = match tel.reason {
                    AbortReason::GoalTolerance => (
                        FollowJointTrajectoryResult::GOAL_TOLERANCE_VIOLATED,
                        format!(
                            "goal_tolerance: {} is {:.4} rad from the last point after the goal time tolerance",
                            joint(),
                            tel.error_at_abort.abs()
                        ),
                    ),
                    reason => (
                        FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED,
                        format!(
                            "{}: the arm could not follow the trajectory for {:.1} s at t = {:.2} of {:.2} s ({} is {:.3} rad off the path){}",
                            reason.name(),
                            tel.waiting_s,
                            tel.progress,
                            tel.duration,
                            joint(),
                            tel.error_at_abort.abs(),
                            match reason {
                                AbortReason::HumanBlocking => ": a human blocked it",
                                AbortReason::Held =>
                                    ": the arm was held (link fault, e-stop or operator stop)",
                                _ => "",
                            }
                        ),
                    ),
                };
                out.push(self.finish(i, now, stamp, GoalStatus::ABORTED, code, text));
            }
        }
        out
    }

    fn feedback(
        &self,
        i: usize,
        stamp: Time,
        tel: &TrajectoryTelemetry,
    ) -> FollowJointTrajectoryActionFeedback {
        let at = |q: &[f64; DOF], qd: Option<&[f64; DOF]>| JointTrajectoryPoint {
            positions: q.to_vec(),
            velocities: qd.map(|v| v.to_vec()).unwrap_or_default(),
            time_from_start: Duration {
                sec: tel.progress.trunc() as i32,
                nsec: (tel.progress.fract() * 1e9) as i32,
            },
            ..JointTrajectoryPoint::default()
        };
        let header = Header {
            stamp,
            ..Header::default()
        };
        let e = &self.goals[i];
        FollowJointTrajectoryActionFeedback {
            header: header.clone(),
            status: GoalStatus {
                goal_id: e.id.clone(),
                status: e.status,
                text: e.text.clone(),
            },
            feedback: FollowJointTrajectoryFeedback {
                header,
                joint_names: self.joint_names.clone(),
                desired: at(&tel.desired, Some(&tel.desired_qd)),
                actual: at(&tel.actual, Some(&tel.actual_qd)),
                error: at(&tel.error, None),
            },
        }
    }

    /// The status list at `now`; finished goals older than [`STATUS_LIST_TIMEOUT_S`] leave it.
    pub fn status(&mut self, now: f64, stamp: Time) -> GoalStatusArray {
        self.goals
            .retain(|e| e.ended_at.is_none_or(|t| now - t < STATUS_LIST_TIMEOUT_S));
        GoalStatusArray {
            header: Header {
                stamp,
                ..Header::default()
            },
            status_list: self
                .goals
                .iter()
                .map(|e| GoalStatus {
                    goal_id: e.id.clone(),
                    status: e.status,
                    text: e.text.clone(),
                })
                .collect(),
        }
    }
}

/// The action server and the `joint_path_command` subscriber on a node: polled by the ROS
/// bridge thread, which hands the commands to the control loop.
#[derive(Debug)]
pub struct TrajectoryInterface {
    server: ActionServer,
    model: RobotModel,
    default_tolerance: f64,
    goal: Subscriber<FollowJointTrajectoryActionGoal>,
    cancel: Subscriber<GoalID>,
    path: Subscriber<JointTrajectory>,
    status: Publisher<GoalStatusArray>,
    feedback: Publisher<FollowJointTrajectoryActionFeedback>,
    result: Publisher<FollowJointTrajectoryActionResult>,
    last_status: Option<f64>,
}

impl TrajectoryInterface {
    /// Subscribes and advertises the action's topics under [`ACTION_NAMESPACE`] and
    /// [`PATH_COMMAND_TOPIC`]; goals are checked against `model`, with `default_tolerance`
    /// (rad) for joints a goal gives no tolerance for.
    pub fn new(node: &Node, model: RobotModel, default_tolerance: f64) -> Result<Self, NodeError> {
        let ns = ACTION_NAMESPACE;
        Ok(Self {
            server: ActionServer::new(model.joint_names().to_vec()),
            default_tolerance,
            goal: node.subscribe(&format!("{ns}/goal"), INPUT_QUEUE)?,
            cancel: node.subscribe(&format!("{ns}/cancel"), INPUT_QUEUE)?,
            path: node.subscribe(PATH_COMMAND_TOPIC, INPUT_QUEUE)?,
            status: node.advertise(&format!("{ns}/status"), false)?,
            feedback: node.advertise(&format!("{ns}/feedback"), false)?,
            result: node.advertise(&format!("{ns}/result"), false)?,
            model,
            last_status: None,
        })
    }

    fn apply(&self, effects: Vec<Effect>, commands: &mut impl FnMut(TrajectoryCommand)) {
        for e in effects {
            match e {
                Effect::Result(r) => {
                    tracing::info!(
                        goal = %r.status.goal_id.id,
                        status = r.status.status,
                        error_code = r.result.error_code,
                        "joint_trajectory_action: {}",
                        r.result.error_string
                    );
                    self.result.publish(&r);
                }
                Effect::Feedback(f) => self.feedback.publish(&f),
                Effect::Command(c) => commands(c),
            }
        }
    }

    /// One pass: takes the goals, cancels and path commands received, publishes results,
    /// feedback and (every [`STATUS_PERIOD_S`]) the status, and hands the control loop its
    /// commands through `commands`. `now` is a monotonic time in seconds, `stamp` ROS time,
    /// `progress` the follower's newest record, if a new one came.
    pub fn poll(
        &mut self,
        now: f64,
        stamp: Time,
        progress: Option<&TrajectoryTelemetry>,
        mut commands: impl FnMut(TrajectoryCommand),
    ) {
        while let Some(goal) = self.goal.try_recv() {
            let (model, tol) = (&self.model, self.default_tolerance);
            let effects = self
                .server
                .on_goal(now, stamp, &goal, |g| goal_to_trajectory(g, model, tol));
            self.apply(effects, &mut commands);
        }
        while let Some(path) = self.path.try_recv() {
            if path.points.is_empty() {
                // industrial_robot_client: an empty trajectory stops the arm.
                let effects = self.server.on_cancel(now, stamp, &GoalID::default());
                self.apply(effects, &mut commands);
                commands(TrajectoryCommand::Cancel);
                continue;
            }
            let checked = trajectory_points(&path, &self.model).and_then(|(points, _)| {
                Trajectory::new(points, &self.model).map_err(|e| GoalError::goal(e.to_string()))
            });
            match checked {
                Ok(trajectory) => {
                    let (id, preempted) = self.server.on_path_command(now, stamp);
                    self.apply(preempted.into_iter().collect(), &mut commands);
                    commands(TrajectoryCommand::Follow { id, trajectory });
                }
                Err(e) => {
                    crate::throttled!(WARN, "joint_path_command refused: {}", e.text);
                }
            }
        }
        while let Some(cancel) = self.cancel.try_recv() {
            let effects = self.server.on_cancel(now, stamp, &cancel);
            self.apply(effects, &mut commands);
        }
        if let Some(tel) = progress {
            let effects = self.server.on_progress(now, stamp, tel);
            self.apply(effects, &mut commands);
        }
        if self.last_status.is_none_or(|t| now - t >= STATUS_PERIOD_S) {
            self.last_status = Some(now);
            let status = self.server.status(now, stamp);
            self.status.publish(&status);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> RobotModel {
        RobotModel::lrmate200id7l()
    }

    fn goal_msg(
        id: &str,
        names: Vec<String>,
        points: Vec<(f64, [f64; DOF])>,
    ) -> FollowJointTrajectoryActionGoal {
        FollowJointTrajectoryActionGoal {
            goal_id: GoalID {
                id: id.into(),
                stamp: Time { sec: 1, nsec: 0 },
            },
            goal: FollowJointTrajectoryGoal {
                trajectory: JointTrajectory {
                    joint_names: names,
                    points: points
                        .into_iter()
                        .map(|(t, q)| JointTrajectoryPoint {
                            positions: q.to_vec(),
                            time_from_start: Duration {
                                sec: t.trunc() as i32,
                                nsec: (t.fract() * 1e9) as i32,
                            },
                            ..JointTrajectoryPoint::default()
                        })
                        .collect(),
                    ..JointTrajectory::default()
                },
                ..FollowJointTrajectoryGoal::default()
            },
            ..FollowJointTrajectoryActionGoal::default()
        }
    }

    fn names() -> Vec<String> {
        model().joint_names().to_vec()
    }

    fn check(g: &FollowJointTrajectoryGoal) -> Result<Trajectory, GoalError> {
        goal_to_trajectory(g, &model(), 0.01)
    }

    fn results(effects: &[Effect]) -> Vec<(u8, i32)> {
        effects
            .iter()
            .filter_map(|e| match e {
                Effect::Result(r) => Some((r.status.status, r.result.error_code)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn joint_names_in_another_order_are_reordered() {
        let mut n = names();
        n.reverse();
        let g = goal_msg("a", n, vec![(1.0, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])]);
        let t = check(&g.goal).unwrap();
        let q = t.points()[0].q;
        assert_eq!(q[0], 0.6);
        assert_eq!(q[5], 0.1);
    }

    #[test]
    fn malformed_goals_are_rejected_with_their_error_code() {
        let mut server = ActionServer::new(names());
        let now = Time::default();
        let mut wrong = names();
        wrong[2] = "elbow".into();
        let cases = [
            (
                goal_msg("w", wrong, vec![(1.0, [0.0; DOF])]),
                FollowJointTrajectoryResult::INVALID_JOINTS,
            ),
            (
                goal_msg("t", names(), vec![(1.0, [0.0; DOF]), (0.5, [0.0; DOF])]),
                FollowJointTrajectoryResult::INVALID_GOAL,
            ),
            (
                goal_msg(
                    "n",
                    names(),
                    vec![(1.0, [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])],
                ),
                FollowJointTrajectoryResult::INVALID_GOAL,
            ),
            (
                goal_msg("e", names(), vec![]),
                FollowJointTrajectoryResult::INVALID_GOAL,
            ),
        ];
        for (g, code) in cases {
            let out = server.on_goal(0.0, now, &g, check);
            assert_eq!(
                results(&out),
                [(GoalStatus::REJECTED, code)],
                "{}",
                g.goal_id.id
            );
            assert!(!out.iter().any(|e| matches!(e, Effect::Command(_))));
        }
        let status = server.status(0.1, now);
        assert!(
            status
                .status_list
                .iter()
                .all(|s| s.status == GoalStatus::REJECTED)
        );
        assert_eq!(status.status_list.len(), 4);
        // Finished goals leave the list after the timeout.
        assert!(
            server
                .status(STATUS_LIST_TIMEOUT_S + 0.1, now)
                .status_list
                .is_empty()
        );
    }

    #[test]
    fn a_goal_runs_succeeds_and_a_new_one_preempts() {
        let mut server = ActionServer::new(names());
        let now = Time::default();
        let out = server.on_goal(
            0.0,
            now,
            &goal_msg("a", names(), vec![(1.0, [0.0; DOF])]),
            check,
        );
        let Some(Effect::Command(TrajectoryCommand::Follow { id: a, .. })) = out.last() else {
            panic!("{out:?}")
        };
        let a = *a;
        let mut tel = TrajectoryTelemetry {
            id: a,
            state: FollowState::Following,
            ..TrajectoryTelemetry::default()
        };
        let fb = server.on_progress(0.1, now, &tel);
        assert!(matches!(fb.as_slice(), [Effect::Feedback(_)]));
        assert!(
            server.on_progress(0.15, now, &tel).is_empty(),
            "feedback is rate-limited"
        );
        let out = server.on_goal(
            0.2,
            now,
            &goal_msg("b", names(), vec![(1.0, [0.0; DOF])]),
            check,
        );
        assert_eq!(results(&out), [(GoalStatus::PREEMPTED, 0)]);
        // The old goal's late record changes nothing; the new one succeeds.
        tel.state = FollowState::Succeeded;
        assert!(server.on_progress(0.3, now, &tel).is_empty());
        tel.id = a + 1;
        assert_eq!(
            results(&server.on_progress(0.4, now, &tel)),
            [(GoalStatus::SUCCEEDED, 0)]
        );
    }

    #[test]
    fn a_cancel_preempts_once_the_arm_holds_and_abort_reasons_are_reported() {
        let mut server = ActionServer::new(names());
        let now = Time::default();
        server.on_goal(
            0.0,
            now,
            &goal_msg("a", names(), vec![(1.0, [0.0; DOF])]),
            check,
        );
        let id = GoalID {
            id: "a".into(),
            ..GoalID::default()
        };
        let out = server.on_cancel(0.1, now, &id);
        assert_eq!(out, [Effect::Command(TrajectoryCommand::Cancel)]);
        assert_eq!(
            server.status(0.1, now).status_list[0].status,
            GoalStatus::PREEMPTING
        );
        let tel = TrajectoryTelemetry {
            id: 1,
            state: FollowState::Cancelled,
            ..TrajectoryTelemetry::default()
        };
        assert_eq!(
            results(&server.on_progress(0.2, now, &tel)),
            [(GoalStatus::PREEMPTED, 0)]
        );
        // Cancel-all with an empty id and stamp; then an abort for a blocking human.
        server.on_goal(
            1.0,
            now,
            &goal_msg("b", names(), vec![(1.0, [0.0; DOF])]),
            check,
        );
        let tel = TrajectoryTelemetry {
            id: 2,
            state: FollowState::Aborted,
            reason: AbortReason::HumanBlocking,
            ..TrajectoryTelemetry::default()
        };
        let out = server.on_progress(1.1, now, &tel);
        assert_eq!(
            results(&out),
            [(
                GoalStatus::ABORTED,
                FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED
            )]
        );
        let Effect::Result(r) = &out[0] else {
            unreachable!()
        };
        assert!(
            r.result.error_string.contains("human"),
            "{}",
            r.result.error_string
        );
        server.on_goal(
            2.0,
            now,
            &goal_msg("c", names(), vec![(1.0, [0.0; DOF])]),
            check,
        );
        let out = server.on_cancel(2.1, now, &GoalID::default());
        assert_eq!(out, [Effect::Command(TrajectoryCommand::Cancel)]);
    }
}
