//! The robot's task as data: an ordered list of joint or Cartesian goals, each with a dwell
//! time, optionally repeated, read from a TOML task file.
//!
//! Three stages, so each can fail where its input is:
//! 1. [`Task::from_toml_str`] / [`Task::load`] parse and check the file (errors name the file,
//!    the line and the key: `fetch.toml:24: goal[1].dwell_s: must be in [0, 3600] s, got -1`);
//! 2. [`Task::resolve`] turns every goal into a joint target for one robot model (Cartesian
//!    goals through [`crate::robot::flange_ik`]; joint goals checked against the limits);
//! 3. [`TaskProgress::update`], every control tick, decides when a goal is reached and which
//!    one is next. It is sans-IO and does not allocate.
//!
//! The paper's fetching task is the shipped file `docs/tasks/fetch.toml`, embedded as
//! [`Task::fetch`]. The format is documented in `docs/planners.md` ("Task files").

use std::ops::Range;
use std::path::Path;

use nalgebra::{Isometry3, Rotation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use toml::Spanned;

use crate::robot::{DOF, IkError, IkGoal, IkOptions, JointVector, RobotModel, flange_ik};
use crate::workcell::Waypoint;

/// Longest dwell a goal may ask for, s. A longer one is almost certainly a unit mistake
/// (milliseconds written as seconds), and an hour-long pause of a cell is better done by
/// stopping it.
pub const MAX_DWELL_S: f64 = 3600.0;

/// Joint speed below which a reached goal counts as settled, rad/s: the value the cell has
/// always used (pass it to [`TaskProgress::update`] unless there is a reason not to).
pub const SETTLE_SPEED: f64 = 0.05;

/// The fetching task file shipped with serocs (`docs/tasks/fetch.toml`).
pub const FETCH_TOML: &str = include_str!("../../docs/tasks/fetch.toml");

/// How the flange is to be turned at a Cartesian goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientation {
    /// The flange x axis (tool0 z, the approach axis of a gripper) points straight down,
    /// turned about the vertical towards the goal position (yaw = atan2(y, x)): the wrist
    /// faces the goal the way an arm reaching from its base naturally does, so it does not
    /// twist on the way.
    Down,
    /// Fixed roll, pitch, yaw of the flange frame in the base frame, rad, in the URDF
    /// convention (rotations about the fixed x, then y, then z axes).
    Rpy([f64; 3]),
    /// Any orientation: only the flange position is a goal (the IK keeps the orientation its
    /// seed leads to).
    Free,
}

impl Orientation {
    /// The flange rotation this asks for at `position`; `None` when it is free.
    pub fn rotation_at(&self, position: &Vector3<f64>) -> Option<UnitQuaternion<f64>> {
        match self {
            Self::Down => {
                let yaw = position.y.atan2(position.x);
                Some(
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(
                        &Vector3::z_axis(),
                        yaw,
                    )) * UnitQuaternion::from_axis_angle(
                        &Vector3::y_axis(),
                        std::f64::consts::FRAC_PI_2,
                    ),
                )
            }
            Self::Rpy([r, p, y]) => Some(UnitQuaternion::from_euler_angles(*r, *p, *y)),
            Self::Free => None,
        }
    }
}

/// Where a goal is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GoalTarget {
    /// Joint positions, rad, in URDF joint order.
    Joints([f64; DOF]),
    /// A flange pose.
    Cartesian {
        /// Flange origin, m, base frame.
        position: [f64; 3],
        /// Flange orientation.
        orientation: Orientation,
    },
}

/// One goal of a task.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Name, for messages and telemetry ("disk", "idle"); several goals may share one.
    pub name: String,
    /// Where the robot goes.
    pub target: GoalTarget,
    /// Time the robot stays at the reached goal before the next one (grasp, release), s, in
    /// [0, [`MAX_DWELL_S`]].
    pub dwell_s: f64,
}

/// An ordered list of goals: the robot's task.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Name of the task, for messages.
    pub name: String,
    /// The goals, visited in order; at least one.
    pub goals: Vec<Goal>,
    /// After the last goal, go on with `goals[repeat_from]`; otherwise stop at the last goal.
    pub repeat: bool,
    /// Index of the goal a repetition starts with, `< goals.len()`. Repeating from 1 when the
    /// first and last goals are the same pose (a home) makes each cycle start where the last
    /// ended.
    pub repeat_from: usize,
}

/// Why a task could not be read, checked or resolved.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The file could not be read.
    #[error("cannot read task file {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not TOML, or not the task format (an unknown key, a wrong type, a missing
    /// key).
    #[error("{}", located(origin, *line, key.as_deref(), message))]
    Syntax {
        /// Where the text came from (a file name).
        origin: String,
        /// 1-based line of the fault, when known.
        line: Option<usize>,
        /// Key path of the fault (`goal[2].position`), when known.
        key: Option<String>,
        /// What the parser said.
        message: String,
    },
    /// A value is out of range, or a goal is malformed (both or neither of `joints` and
    /// `position`, an orientation on a joint goal, a Cartesian goal without one).
    #[error("{}", located(origin.as_deref().unwrap_or("task"), *line, Some(key), message))]
    Invalid {
        /// Where the task came from, `None` for a task built in code.
        origin: Option<String>,
        /// 1-based line of the value, when the task came from text.
        line: Option<usize>,
        /// Key path of the value (`goal[2].dwell_s`, `repeat_from`).
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// A joint goal lies outside the robot model's joint limits.
    #[error(
        "task '{task}': goal[{goal}] '{name}': joints[{joint}] = {value} rad is outside {joint_name}'s limits [{lower}, {upper}] rad"
    )]
    JointOutOfLimits {
        /// Task name.
        task: String,
        /// Goal index.
        goal: usize,
        /// Goal name.
        name: String,
        /// Joint index, 0-based.
        joint: usize,
        /// The URDF joint name.
        joint_name: String,
        /// The goal's value, rad.
        value: f64,
        /// Lower limit, rad.
        lower: f64,
        /// Upper limit, rad.
        upper: f64,
    },
    /// The IK found no joint vector for a Cartesian goal.
    #[error("task '{task}': goal[{goal}] '{name}': {source}")]
    Unreachable {
        /// Task name.
        task: String,
        /// Goal index.
        goal: usize,
        /// Goal name.
        name: String,
        /// What the IK found (boxed: it carries the best attempt).
        source: Box<IkError>,
    },
}

/// `origin:line: key: message`, leaving out the parts that are not known.
fn located(origin: &str, line: Option<usize>, key: Option<&str>, message: &str) -> String {
    let mut s = origin.to_string();
    if let Some(line) = line {
        s.push_str(&format!(":{line}"));
    }
    if let Some(key) = key {
        s.push_str(&format!(": {key}"));
    }
    format!("{s}: {message}")
}

impl Task {
    /// The paper's fetching task, idle → Disk → idle → RAM → idle, repeated from Disk: the
    /// shipped `docs/tasks/fetch.toml`, embedded in the binary.
    pub fn fetch() -> Self {
        Self::from_toml_str(FETCH_TOML, "docs/tasks/fetch.toml")
            .expect("the shipped docs/tasks/fetch.toml is valid (tested)")
    }

    /// Reads and checks a task file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| TaskError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and checks task TOML. `origin` names the text in errors (usually the file name).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, TaskError> {
        let raw: RawTask = toml::from_str(text).map_err(|e| {
            let span = e.span();
            TaskError::Syntax {
                origin: origin.to_string(),
                line: span.as_ref().map(|s| line_of(text, s.start)),
                key: span.and_then(|s| key_path_at(text, s.start)),
                message: e.message().trim().to_string(),
            }
        })?;
        let (task, spans) = raw.into_task();
        let placed = |key: String, message: String| TaskError::Invalid {
            origin: Some(origin.to_string()),
            line: spans.line_of(text, &key),
            key,
            message,
        };
        let task = task.map_err(|(key, message)| placed(key, message))?;
        task.validate().map_err(|e| match e {
            TaskError::Invalid { key, message, .. } => placed(key, message),
            other => other,
        })?;
        Ok(task)
    }

    /// Checks what can be checked without a robot model: at least one goal, finite numbers,
    /// `0 ≤ dwell_s ≤ MAX_DWELL_S`, `repeat_from < goals.len()`, non-empty names. The error
    /// names the key path (`goal[2].position[1]`).
    pub fn validate(&self) -> Result<(), TaskError> {
        let invalid = |key: String, message: String| TaskError::Invalid {
            origin: None,
            line: None,
            key,
            message,
        };
        if self.name.trim().is_empty() {
            return Err(invalid("name".into(), "must not be empty".into()));
        }
        if self.goals.is_empty() {
            return Err(invalid(
                "goal".into(),
                "a task needs at least one [[goal]]".into(),
            ));
        }
        if self.repeat_from >= self.goals.len() {
            return Err(invalid(
                "repeat_from".into(),
                format!(
                    "must be a goal index below {} (the number of goals), got {}",
                    self.goals.len(),
                    self.repeat_from
                ),
            ));
        }
        for (i, goal) in self.goals.iter().enumerate() {
            if goal.name.trim().is_empty() {
                return Err(invalid(
                    format!("goal[{i}].name"),
                    "must not be empty".into(),
                ));
            }
            let (field, values): (&str, &[f64]) = match &goal.target {
                GoalTarget::Joints(q) => ("joints", q),
                GoalTarget::Cartesian { position, .. } => ("position", position),
            };
            if let Some(k) = values.iter().position(|v| !v.is_finite()) {
                return Err(invalid(
                    format!("goal[{i}].{field}[{k}]"),
                    format!("must be finite, got {}", values[k]),
                ));
            }
            if let GoalTarget::Cartesian {
                orientation: Orientation::Rpy(rpy),
                ..
            } = &goal.target
                && let Some(k) = rpy.iter().position(|v| !v.is_finite())
            {
                return Err(invalid(
                    format!("goal[{i}].orientation[{k}]"),
                    format!("must be finite, got {}", rpy[k]),
                ));
            }
            if !(goal.dwell_s.is_finite() && (0.0..=MAX_DWELL_S).contains(&goal.dwell_s)) {
                return Err(invalid(
                    format!("goal[{i}].dwell_s"),
                    format!("must be in [0, {MAX_DWELL_S}] s, got {}", goal.dwell_s),
                ));
            }
        }
        Ok(())
    }

    /// [`resolve_with`](Self::resolve_with) with the default IK options.
    pub fn resolve(&self, model: &RobotModel) -> Result<ResolvedTask, TaskError> {
        self.resolve_with(model, &IkOptions::default())
    }

    /// Every goal as a joint target for `model`, with its flange pose.
    ///
    /// A joint goal must lie within the model's limits. A Cartesian goal is solved by the IK
    /// seeded from the previous goal's joint target, so the arm stays in one configuration
    /// from goal to goal (the IK returns the solution its descent from the seed leads to,
    /// normally the nearest one). The first goal, and a goal that descent does not reach, is
    /// solved from [`default_seed`] and, failing that, the IK's restarts. To choose the arm's
    /// configuration for the first goal, put a joint goal before it. An unreachable goal is an
    /// error naming it.
    pub fn resolve_with(
        &self,
        model: &RobotModel,
        ik: &IkOptions,
    ) -> Result<ResolvedTask, TaskError> {
        self.validate()?;
        let (link, offset) = model.flange();
        let limits = model.limits();
        let mut goals = Vec::with_capacity(self.goals.len());
        let mut previous: Option<JointVector> = None;
        for (i, goal) in self.goals.iter().enumerate() {
            let resolved = match &goal.target {
                GoalTarget::Joints(values) => {
                    let q = JointVector::from_row_slice(values);
                    if let Some(j) =
                        (0..DOF).find(|&j| !(q[j] >= limits.lower[j] && q[j] <= limits.upper[j]))
                    {
                        return Err(TaskError::JointOutOfLimits {
                            task: self.name.clone(),
                            goal: i,
                            name: goal.name.clone(),
                            joint: j,
                            joint_name: model.joint_names()[j].clone(),
                            value: q[j],
                            lower: limits.lower[j],
                            upper: limits.upper[j],
                        });
                    }
                    let pose = model.frame_pose(&model.fk(&q), link, &offset);
                    ResolvedGoal {
                        name: goal.name.clone(),
                        q,
                        flange_position: pose.translation.vector,
                        flange_rotation: pose.rotation,
                        dwell_s: goal.dwell_s,
                    }
                }
                GoalTarget::Cartesian {
                    position,
                    orientation,
                } => {
                    let p = Vector3::from_row_slice(position);
                    let rotation = orientation.rotation_at(&p);
                    let ik_goal = match rotation {
                        Some(r) => IkGoal::Pose(Isometry3::from_parts(p.into(), r)),
                        None => IkGoal::Position(p),
                    };
                    // The previous target alone first (its branch, or nothing), then the
                    // default seed with the IK's restarts.
                    let local = IkOptions { restarts: 0, ..*ik };
                    let from_previous =
                        previous.and_then(|seed| flange_ik(model, &ik_goal, &seed, &local).ok());
                    let solved = match from_previous {
                        Some(solution) => Ok(solution),
                        None => flange_ik(model, &ik_goal, &default_seed(model, &p), ik),
                    };
                    let solution = solved.map_err(|source| TaskError::Unreachable {
                        task: self.name.clone(),
                        goal: i,
                        name: goal.name.clone(),
                        source: Box::new(source),
                    })?;
                    let q = solution.q;
                    // The goal's own position and rotation (met within the IK tolerance); a
                    // free orientation is what the solution gives.
                    let flange_rotation = rotation
                        .unwrap_or_else(|| model.frame_pose(&model.fk(&q), link, &offset).rotation);
                    ResolvedGoal {
                        name: goal.name.clone(),
                        q,
                        flange_position: p,
                        flange_rotation,
                        dwell_s: goal.dwell_s,
                    }
                }
            };
            previous = Some(resolved.q);
            goals.push(resolved);
        }
        Ok(ResolvedTask {
            name: self.name.clone(),
            goals,
            repeat: self.repeat,
            repeat_from: self.repeat_from,
        })
    }
}

/// The IK seed of a task's first Cartesian goal at `position` (and of any goal the previous
/// target does not lead to): J1 turned towards the goal (atan2(y, x)), J2 = 0.3, J3 = −0.3,
/// J4 = 0, J5 = −π/2, J6 = 0 rad, clamped into the limits. For the usual 6R industrial arm in
/// the URDF convention (zero = upper arm up, forearm forward) that is the elbow above the
/// wrist and the flange pointing down and forward: the configuration of table-top work. The
/// IK tries further starts when this one leads nowhere ([`IkOptions::restarts`]).
pub fn default_seed(model: &RobotModel, position: &Vector3<f64>) -> JointVector {
    let mut seed = JointVector::zeros();
    seed[0] = position.y.atan2(position.x);
    seed[1] = 0.3;
    seed[2] = -0.3;
    seed[4] = -std::f64::consts::FRAC_PI_2;
    model.limits().clamp(&seed)
}

/// A goal as a joint target.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedGoal {
    /// The goal's name.
    pub name: String,
    /// Joint target, rad, within the model's limits.
    pub q: JointVector,
    /// Flange position at the goal, m, base frame: what the robot–target distance of the
    /// efficiency score (eq. 12) is measured to. For a Cartesian goal the goal position itself.
    pub flange_position: Vector3<f64>,
    /// Flange orientation at the goal, base frame.
    pub flange_rotation: UnitQuaternion<f64>,
    /// Dwell at the reached goal, s.
    pub dwell_s: f64,
}

impl ResolvedGoal {
    /// The goal as the cell's [`Waypoint`].
    pub fn waypoint(&self) -> Waypoint {
        Waypoint {
            q: self.q,
            flange_position: self.flange_position,
            flange_rotation: self.flange_rotation,
        }
    }
}

/// A task whose goals are joint targets for one robot model ([`Task::resolve`]). Always has at
/// least one goal and `repeat_from < goals().len()`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedTask {
    name: String,
    goals: Vec<ResolvedGoal>,
    repeat: bool,
    repeat_from: usize,
}

impl ResolvedTask {
    /// The task's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The goals, in order (never empty).
    pub fn goals(&self) -> &[ResolvedGoal] {
        &self.goals
    }

    /// Whether the task goes round again after its last goal.
    pub fn repeat(&self) -> bool {
        self.repeat
    }

    /// Index of the goal a repetition starts with.
    pub fn repeat_from(&self) -> usize {
        self.repeat_from
    }
}

/// Progress through a [`ResolvedTask`]: which goal is pursued, how long the robot has been at
/// it, how many cycles are done. Sans-IO: time and the measured joint state are inputs.
///
/// [`new`](Self::new) copies the task (one allocation); [`update`](Self::update) and the
/// accessors never allocate, so it can run in the control tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskProgress {
    task: ResolvedTask,
    index: usize,
    dwell_since: Option<f64>,
    cycles: u32,
    first_cycle_done_at: Option<f64>,
    finished: bool,
}

impl TaskProgress {
    /// At the task's first goal, nothing done yet.
    pub fn new(task: &ResolvedTask) -> Self {
        Self {
            task: task.clone(),
            index: 0,
            dwell_since: None,
            cycles: 0,
            first_cycle_done_at: None,
            finished: false,
        }
    }

    /// Advances the task with the measured state at time `t` (s); returns true when the goal
    /// changed (the robot has a new goal to plan to).
    ///
    /// The current goal is reached when every joint is within `goal_tolerance` (rad) of it and
    /// no joint moves faster than `settle_speed` (rad/s, usually [`SETTLE_SPEED`]). Once it
    /// has stayed reached for the goal's `dwell_s` the next goal is current; leaving the goal
    /// restarts the dwell. After the last goal a cycle is complete
    /// ([`cycles`](Self::cycles), [`first_cycle_done_at`](Self::first_cycle_done_at)) and the
    /// task goes on at `repeat_from`, or, when it does not repeat, is
    /// [`finished`](Self::finished) and keeps its last goal for good.
    pub fn update(
        &mut self,
        t: f64,
        q: &JointVector,
        qd: &JointVector,
        goal_tolerance: f64,
        settle_speed: f64,
    ) -> bool {
        if self.finished {
            return false;
        }
        let goal = &self.task.goals[self.index];
        let reached = (q - goal.q).amax() <= goal_tolerance && qd.amax() <= settle_speed;
        if !reached {
            self.dwell_since = None;
            return false;
        }
        let since = *self.dwell_since.get_or_insert(t);
        if t - since < goal.dwell_s {
            return false;
        }
        self.dwell_since = None;
        if self.index + 1 == self.task.goals.len() {
            self.cycles += 1;
            self.first_cycle_done_at.get_or_insert(t);
            if self.task.repeat {
                let changed = self.index != self.task.repeat_from;
                self.index = self.task.repeat_from;
                changed
            } else {
                self.finished = true;
                false
            }
        } else {
            self.index += 1;
            true
        }
    }

    /// Index of the goal being pursued (the last one once finished).
    pub fn goal_index(&self) -> usize {
        self.index
    }

    /// The goal being pursued: its joint target and flange position.
    pub fn goal(&self) -> &ResolvedGoal {
        &self.task.goals[self.index]
    }

    /// Completed passes through the whole goal list.
    pub fn cycles(&self) -> u32 {
        self.cycles
    }

    /// Time the first pass through the goal list completed, s.
    pub fn first_cycle_done_at(&self) -> Option<f64> {
        self.first_cycle_done_at
    }

    /// True once a non-repeating task has dwelt at its last goal.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Since when the robot has been at the current goal (dwelling), s.
    pub fn dwelling_since(&self) -> Option<f64> {
        self.dwell_since
    }

    /// The task being followed.
    pub fn task(&self) -> &ResolvedTask {
        &self.task
    }
}

// ---------------------------------------------------------------------------------------------
// The TOML form.

/// The file as written. Every value keeps its span so a validation error can name its line.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    name: Spanned<String>,
    repeat: Option<Spanned<bool>>,
    repeat_from: Option<Spanned<usize>>,
    goal: Option<Spanned<Vec<Spanned<RawGoal>>>>,
}

/// One `[[goal]]` table.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGoal {
    name: Spanned<String>,
    joints: Option<Spanned<[f64; DOF]>>,
    position: Option<Spanned<[f64; 3]>>,
    orientation: Option<Spanned<Orientation>>,
    dwell_s: Option<Spanned<f64>>,
}

/// Where each key path's value is in the text.
struct Spans(Vec<(String, Range<usize>)>);

impl Spans {
    /// The line of `key`'s value, or of its closest enclosing key that has a span
    /// (`goal[2].position[1]` → `goal[2].position` → `goal[2]`).
    fn line_of(&self, text: &str, key: &str) -> Option<usize> {
        let mut k = key;
        loop {
            if let Some((_, span)) = self.0.iter().find(|(p, _)| p == k) {
                return Some(line_of(text, span.start));
            }
            k = &k[..k.rfind(['.', '['])?];
        }
    }
}

impl RawTask {
    /// The task and the spans of its values, or the first structural fault (a goal with both
    /// or neither of `joints` and `position`, an orientation on a joint goal, a Cartesian goal
    /// without one) as its key path and message, with the spans to place it.
    fn into_task(self) -> (Result<Task, (String, String)>, Spans) {
        let mut spans = vec![("name".to_string(), self.name.span())];
        if let Some(r) = &self.repeat {
            spans.push(("repeat".into(), r.span()));
        }
        if let Some(r) = &self.repeat_from {
            spans.push(("repeat_from".into(), r.span()));
        }
        let raw_goals = match self.goal {
            Some(list) => {
                spans.push(("goal".into(), list.span()));
                list.into_inner()
            }
            None => Vec::new(),
        };
        let mut goals = Vec::with_capacity(raw_goals.len());
        let mut fault = None;
        for (i, g) in raw_goals.into_iter().enumerate() {
            spans.push((format!("goal[{i}]"), g.span()));
            let g = g.into_inner();
            spans.push((format!("goal[{i}].name"), g.name.span()));
            for (key, span) in [
                ("joints", g.joints.as_ref().map(Spanned::span)),
                ("position", g.position.as_ref().map(Spanned::span)),
                ("orientation", g.orientation.as_ref().map(Spanned::span)),
                ("dwell_s", g.dwell_s.as_ref().map(Spanned::span)),
            ] {
                if let Some(span) = span {
                    spans.push((format!("goal[{i}].{key}"), span));
                }
            }
            match g.into_goal() {
                Ok(goal) => goals.push(goal),
                Err((key, message)) => {
                    fault.get_or_insert((format!("goal[{i}]{key}"), message));
                }
            }
        }
        let task = match fault {
            Some(fault) => Err(fault),
            None => Ok(Task {
                name: self.name.into_inner(),
                goals,
                repeat: self.repeat.is_some_and(|r| r.into_inner()),
                repeat_from: self.repeat_from.map_or(0, Spanned::into_inner),
            }),
        };
        (task, Spans(spans))
    }
}

impl RawGoal {
    /// The goal, or the key path (below the goal, e.g. `.orientation`) and message of what
    /// makes it neither a joint goal nor a Cartesian one.
    fn into_goal(self) -> Result<Goal, (String, String)> {
        let target = match (self.joints, self.position, self.orientation) {
            (Some(_), Some(_), _) => {
                return Err((
                    ".position".into(),
                    "a goal has either `joints` or `position`, not both".into(),
                ));
            }
            (Some(_), None, Some(_)) => {
                return Err((
                    ".orientation".into(),
                    "only a Cartesian goal (`position`) has an orientation; `joints` fix it already"
                        .into(),
                ));
            }
            (Some(q), None, None) => GoalTarget::Joints(q.into_inner()),
            (None, Some(_), None) => {
                return Err((
                    ".position".into(),
                    "a Cartesian goal needs `orientation`: \"down\", \"free\" or [roll, pitch, yaw] (rad)"
                        .into(),
                ));
            }
            (None, Some(p), Some(o)) => GoalTarget::Cartesian {
                position: p.into_inner(),
                orientation: o.into_inner(),
            },
            (None, None, _) => {
                return Err((
                    String::new(),
                    "a goal needs `joints` (rad) or `position` (m)".into(),
                ));
            }
        };
        Ok(Goal {
            name: self.name.into_inner(),
            target,
            dwell_s: self.dwell_s.map_or(0.0, Spanned::into_inner),
        })
    }
}

impl<'de> Deserialize<'de> for Orientation {
    /// `"down"`, `"free"` or `[roll, pitch, yaw]` in rad.
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct OrientationVisitor;
        impl<'de> Visitor<'de> for OrientationVisitor {
            type Value = Orientation;

            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(r#""down", "free" or [roll, pitch, yaw] (rad)"#)
            }

            fn visit_str<E: de::Error>(self, v: &str) -> Result<Orientation, E> {
                match v {
                    "down" => Ok(Orientation::Down),
                    "free" => Ok(Orientation::Free),
                    other => Err(E::invalid_value(de::Unexpected::Str(other), &self)),
                }
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Orientation, A::Error> {
                let mut rpy = [0.0; 3];
                for (k, slot) in rpy.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(k, &self))?;
                }
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(Orientation::Rpy(rpy))
            }
        }
        deserializer.deserialize_any(OrientationVisitor)
    }
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The key path of the entry on the line that holds byte `offset`, in the task format's
/// layout (top-level keys, then `[[goal]]` tables): `goal[2].position`, `repeat_from`. For
/// the parser's errors, which carry a span but no key.
fn key_path_at(text: &str, offset: usize) -> Option<String> {
    let target = line_of(text, offset);
    let mut table: Option<String> = None;
    let mut goals = 0usize;
    for (n, line) in text.lines().enumerate().map(|(i, l)| (i + 1, l)) {
        let code = line.split('#').next().unwrap_or("").trim();
        let header = code
            .strip_prefix("[[")
            .and_then(|r| r.strip_suffix("]]"))
            .map(|h| (h.trim(), true))
            .or_else(|| {
                code.strip_prefix('[')
                    .and_then(|r| r.strip_suffix(']'))
                    .map(|h| (h.trim(), false))
            });
        if let Some((name, array)) = header {
            table = Some(if array && name == "goal" {
                goals += 1;
                format!("goal[{}]", goals - 1)
            } else {
                name.to_string()
            });
            if n == target {
                return table;
            }
            continue;
        }
        if n == target {
            let key = code
                .split_once('=')
                .map(|(k, _)| k.trim().trim_matches('"'))?;
            if key.is_empty() {
                return table;
            }
            return Some(match &table {
                Some(t) => format!("{t}.{key}"),
                None => key.to_string(),
            });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workcell::Workcell;

    fn model() -> RobotModel {
        RobotModel::from_urdf_str(include_str!("../urdf/lrmate200id7l.urdf")).unwrap()
    }

    /// The joint targets `Workcell::experiment` computed before the task became data (serocs
    /// at e303b72, printed with `{:?}`): the closed-loop study's numbers depend on them.
    const IDLE: [f64; 6] = [
        0.0,
        -0.3151463147705226,
        -0.8091524364348828,
        0.0,
        -1.0767902051304086,
        0.0,
    ];
    const DISK: [f64; 6] = [
        0.6498704494119475,
        0.9239706876987898,
        -0.1614843620732544,
        1.9881367130189566e-17,
        -0.4853412770216523,
        1.5121553013154057e-16,
    ];
    const RAM: [f64; 6] = [
        -0.6498704494119475,
        0.962719575249476,
        -0.15067043170221725,
        -1.6078080894225322e-16,
        -0.45740631984031194,
        1.22013280376572e-16,
    ];

    fn close(a: &JointVector, b: &[f64; 6], tol: f64) -> bool {
        (a - JointVector::from_row_slice(b)).amax() <= tol
    }

    #[test]
    fn fetch_resolves_to_the_joint_targets_the_study_always_used() {
        let m = model();
        let task = Task::fetch().resolve(&m).unwrap();
        let names: Vec<&str> = task.goals().iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names, ["idle", "disk", "idle", "ram", "idle"]);
        for (i, want) in [IDLE, DISK, IDLE, RAM, IDLE].iter().enumerate() {
            let q = &task.goals()[i].q;
            assert!(
                close(q, want, 1e-9),
                "goal[{i}]: {:?} vs {want:?}",
                q.as_slice()
            );
        }
        // Workcell::experiment is built from the same file, so there is one source of numbers.
        let cell = Workcell::experiment(&m).unwrap();
        for (wp, want) in [
            (cell.task.idle, IDLE),
            (cell.task.disk, DISK),
            (cell.task.ram, RAM),
        ] {
            assert!(
                close(&wp.q, &want, 1e-9),
                "{:?} vs {want:?}",
                wp.q.as_slice()
            );
        }
        assert_eq!(cell.task.disk, task.goals()[1].waypoint());
        assert!(task.repeat() && task.repeat_from() == 1);
        assert!(task.goals().iter().all(|g| g.dwell_s == 0.3));
        assert_eq!(
            task.goals()[1].flange_position,
            Vector3::new(0.50, 0.38, 0.16)
        );
    }

    #[test]
    fn fetch_file_reads_as_written() {
        let task = Task::fetch();
        assert_eq!(task.name, "fetch");
        assert_eq!(task.goals.len(), 5);
        assert_eq!(
            task.goals[3].target,
            GoalTarget::Cartesian {
                position: [0.50, -0.38, 0.14],
                orientation: Orientation::Down,
            }
        );
        // Loading the file from disk gives the same task.
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/tasks/fetch.toml");
        assert_eq!(Task::load(path).unwrap(), task);
    }

    /// A task of joint goals `q_k = (0.1·k, 0, …)` with the given dwells.
    fn joint_task(dwells: &[f64], repeat: bool, repeat_from: usize) -> ResolvedTask {
        let goals = dwells
            .iter()
            .enumerate()
            .map(|(k, &dwell_s)| Goal {
                name: format!("g{k}"),
                target: GoalTarget::Joints([0.1 * k as f64, 0.0, 0.0, 0.0, -1.0, 0.0]),
                dwell_s,
            })
            .collect();
        Task {
            name: "scripted".into(),
            goals,
            repeat,
            repeat_from,
        }
        .resolve(&model())
        .unwrap()
    }

    /// (time, goal index).
    type Event = (f64, usize);

    /// Drives `progress` with a first-order arm that approaches the current goal at up to
    /// 0.5 rad/s, ticking at 125 Hz for `duration` s; returns (time, goal index) at each goal
    /// change and the time each goal was first reached within tolerance.
    fn drive(progress: &mut TaskProgress, duration: f64) -> (Vec<Event>, Vec<Event>) {
        let dt = 0.008;
        let mut q = progress.goal().q;
        q[0] -= 0.05; // start a little away from the first goal
        let mut changes = Vec::new();
        let mut arrivals = Vec::new();
        let mut arrived = false;
        let mut t = 0.0;
        while t < duration {
            let goal = progress.goal().q;
            let err = goal - q;
            let qd = err.map(|e| (e / dt).clamp(-0.5, 0.5));
            q += qd * dt;
            let at = (q - goal).amax() <= 0.01 && qd.amax() <= SETTLE_SPEED;
            if at && !arrived {
                arrivals.push((t, progress.goal_index()));
            }
            arrived = at;
            if progress.update(t, &q, &qd, 0.01, SETTLE_SPEED) {
                changes.push((t, progress.goal_index()));
                arrived = false;
            }
            t += dt;
        }
        (changes, arrivals)
    }

    #[test]
    fn progress_visits_goals_in_order_dwells_and_repeats_from_repeat_from() {
        let task = joint_task(&[0.2, 0.5, 0.0, 0.3], true, 1);
        let mut p = TaskProgress::new(&task);
        assert_eq!((p.goal_index(), p.cycles(), p.finished()), (0, 0, false));
        let (changes, arrivals) = drive(&mut p, 8.0);
        let order: Vec<usize> = changes.iter().map(|c| c.1).collect();
        // 0 → 1 → 2 → 3, then round again from 1 (never back to 0).
        assert!(order.len() >= 7, "{order:?}");
        assert_eq!(&order[..7], &[1, 2, 3, 1, 2, 3, 1], "{order:?}");
        // Each change comes one dwell (of the goal left) after the arrival there, to the tick.
        for &(t_change, next) in &changes {
            let left = if next == 1 && t_change > changes[0].0 {
                3
            } else {
                next - 1
            };
            let (t_arrive, _) = *arrivals
                .iter()
                .rev()
                .find(|a| a.1 == left && a.0 <= t_change)
                .unwrap();
            let waited = t_change - t_arrive;
            let dwell = task.goals()[left].dwell_s;
            assert!(
                waited >= dwell - 1e-9 && waited < dwell + 0.008 + 1e-9,
                "left {left}: waited {waited}, dwell {dwell}"
            );
        }
        // A cycle is complete at each return from the last goal; the first time is kept.
        let wraps: Vec<f64> = changes
            .windows(2)
            .filter(|w| w[0].1 == 3)
            .map(|w| w[1].0)
            .collect();
        assert!(
            p.cycles() as usize >= wraps.len() && p.cycles() >= 2,
            "{}",
            p.cycles()
        );
        assert_eq!(p.first_cycle_done_at(), Some(changes[3].0));
        assert!(!p.finished());
    }

    #[test]
    fn a_task_that_does_not_repeat_stops_at_its_last_goal() {
        let task = joint_task(&[0.0, 0.1, 0.2], false, 0);
        let mut p = TaskProgress::new(&task);
        let (changes, _) = drive(&mut p, 6.0);
        assert_eq!(changes.iter().map(|c| c.1).collect::<Vec<_>>(), [1, 2]);
        assert!(p.finished());
        assert_eq!((p.goal_index(), p.cycles()), (2, 1));
        let done = p.first_cycle_done_at().unwrap();
        assert!(done > changes[1].0 + 0.2 - 1e-9);
        // Finished for good: moving away and back changes nothing.
        let far = JointVector::repeat(1.0);
        assert!(!p.update(10.0, &far, &JointVector::zeros(), 0.01, SETTLE_SPEED));
        assert!(!p.update(
            11.0,
            &p.goal().q.clone(),
            &JointVector::zeros(),
            0.01,
            SETTLE_SPEED
        ));
        assert_eq!(
            (p.goal_index(), p.cycles(), p.first_cycle_done_at()),
            (2, 1, Some(done))
        );
    }

    #[test]
    fn moving_or_leaving_restarts_the_dwell() {
        let task = joint_task(&[0.5, 0.0], true, 0);
        let mut p = TaskProgress::new(&task);
        let at = task.goals()[0].q;
        let still = JointVector::zeros();
        let tol = 0.02;
        assert!(!p.update(0.0, &at, &still, tol, SETTLE_SPEED));
        assert_eq!(p.dwelling_since(), Some(0.0));
        // Within tolerance but moving faster than the settle speed: not reached.
        let moving = JointVector::repeat(SETTLE_SPEED * 1.5);
        assert!(!p.update(0.3, &at, &moving, tol, SETTLE_SPEED));
        assert_eq!(p.dwelling_since(), None);
        // Settled again at 0.4: the dwell counts from there.
        assert!(!p.update(0.4, &at, &still, tol, SETTLE_SPEED));
        assert!(!p.update(0.8, &at, &still, tol, SETTLE_SPEED));
        // Just outside the tolerance: left the goal.
        let mut off = at;
        off[2] += tol * 1.01;
        assert!(!p.update(0.875, &off, &still, tol, SETTLE_SPEED));
        // Back at 1.0: the dwell of 0.5 s ends at 1.5, not earlier (binary-exact times).
        assert!(!p.update(1.0, &at, &still, tol, SETTLE_SPEED));
        assert!(!p.update(1.375, &at, &still, tol, SETTLE_SPEED));
        assert!(p.update(1.5, &at, &still, tol, SETTLE_SPEED));
        assert_eq!(p.goal_index(), 1);
        // Goal 1 has no dwell: reached is done; repeat_from 0 goes back to the start.
        assert!(p.update(1.625, &task.goals()[1].q, &still, tol, SETTLE_SPEED));
        assert_eq!(
            (p.goal_index(), p.cycles(), p.first_cycle_done_at()),
            (0, 1, Some(1.625))
        );
    }

    #[test]
    fn a_single_goal_task_repeating_from_itself_counts_cycles_without_a_goal_change() {
        let task = joint_task(&[0.25], true, 0);
        let mut p = TaskProgress::new(&task);
        let q = task.goals()[0].q;
        let z = JointVector::zeros();
        // Ticks every 0.125 s at the goal: the dwell starts on the tick after a cycle ends
        // (as the cell has always done), so cycles end at 0.25, 0.625 and 1.0.
        for k in 0..=10 {
            assert!(!p.update(0.125 * k as f64, &q, &z, 0.01, SETTLE_SPEED));
        }
        assert_eq!(p.cycles(), 3);
        assert_eq!(p.first_cycle_done_at(), Some(0.25));
        assert_eq!(p.goal_index(), 0);
    }

    const TWO_GOALS: &str = r#"# a test task
name = "t"
repeat = true
repeat_from = 0

[[goal]]
name = "home"
joints = [0, 0.3, -0.3, 0, -1.5, 0]

[[goal]]
name = "pick"
position = [0.5, 0, 0.2]
orientation = "down"
dwell_s = 0.5
"#;

    /// `TWO_GOALS` with line `line` (1-based) replaced.
    fn with_line(line: usize, text: &str) -> String {
        let mut lines: Vec<&str> = TWO_GOALS.lines().collect();
        lines[line - 1] = text;
        lines.join("\n")
    }

    #[test]
    fn a_valid_file_parses_with_defaults() {
        let task = Task::from_toml_str(TWO_GOALS, "t.toml").unwrap();
        assert_eq!(task.goals[0].dwell_s, 0.0, "dwell defaults to 0");
        assert_eq!(
            task.goals[0].target,
            GoalTarget::Joints([0.0, 0.3, -0.3, 0.0, -1.5, 0.0])
        );
        assert_eq!(task.goals[1].dwell_s, 0.5);
        let minimal = "name = \"m\"\n[[goal]]\nname = \"a\"\njoints = [0, 0, 0, 0, 0, 0]\n";
        let task = Task::from_toml_str(minimal, "m.toml").unwrap();
        assert!(!task.repeat && task.repeat_from == 0);
    }

    #[test]
    fn errors_name_the_file_line_and_key() {
        let cases: [(usize, &str, &str, &str); 10] = [
            // (line, replacement, expected key, expected text)
            (
                14,
                "dwell_s = -1",
                "goal[1].dwell_s",
                "must be in [0, 3600] s, got -1",
            ),
            (
                14,
                "dwell_s = 7200.0",
                "goal[1].dwell_s",
                "must be in [0, 3600] s",
            ),
            (14, "dwell_s = \"long\"", "goal[1].dwell_s", "invalid type"),
            (
                12,
                "position = [0.5, nan, 0.2]",
                "goal[1].position[1]",
                "must be finite, got NaN",
            ),
            (
                12,
                "position = [0.5, 0.2]",
                "goal[1].position",
                "invalid length 2",
            ),
            (
                13,
                "orientation = \"up\"",
                "goal[1].orientation",
                r#""down", "free" or [roll, pitch, yaw]"#,
            ),
            (
                13,
                "orientation = [0, inf, 0]",
                "goal[1].orientation[1]",
                "must be finite",
            ),
            (
                4,
                "repeat_from = 2",
                "repeat_from",
                "below 2 (the number of goals), got 2",
            ),
            (4, "repeat_from = -1", "repeat_from", "invalid value"),
            (
                8,
                "joints = [0, 0.3, -0.3, 0, -1.5]",
                "goal[0].joints",
                "invalid length 5",
            ),
        ];
        for (line, replacement, key, text) in cases {
            let toml = with_line(line, replacement);
            let err = Task::from_toml_str(&toml, "t.toml").unwrap_err();
            let msg = err.to_string();
            assert!(
                msg.starts_with(&format!("t.toml:{line}: {key}: ")),
                "{replacement}: {msg}"
            );
            assert!(msg.contains(text), "{replacement}: {msg}");
        }
    }

    #[test]
    fn unknown_keys_are_rejected() {
        // In a goal, and at the top level; each with its line and key.
        let err = Task::from_toml_str(&with_line(14, "dwell = 0.5"), "t.toml").unwrap_err();
        assert!(
            matches!(err, TaskError::Syntax { line: Some(14), .. }),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.starts_with("t.toml:14: goal[1].dwell: unknown field `dwell`"),
            "{msg}"
        );
        assert!(msg.contains("dwell_s"), "names the accepted keys: {msg}");
        let err = Task::from_toml_str(&with_line(3, "loop = true"), "t.toml").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("t.toml:3: loop: unknown field `loop`"),
            "{err}"
        );
        // Not TOML at all.
        let err = Task::from_toml_str(&with_line(7, "name = "), "t.toml").unwrap_err();
        assert!(
            matches!(err, TaskError::Syntax { line: Some(7), .. }),
            "{err:?}"
        );
    }

    #[test]
    fn malformed_goals_are_errors_at_their_line() {
        let both = with_line(13, "joints = [0, 0, 0, 0, 0, 0]");
        let err = Task::from_toml_str(&both, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("t.toml:12: goal[1].position: a goal has either"),
            "{err}"
        );
        let no_orientation = with_line(13, "");
        let err = Task::from_toml_str(&no_orientation, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("t.toml:12: goal[1].position: a Cartesian goal needs"),
            "{err}"
        );
        let orientation_on_joints = with_line(7, "name = \"home\"\norientation = \"down\"");
        let err = Task::from_toml_str(&orientation_on_joints, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("t.toml:8: goal[0].orientation: only a Cartesian goal"),
            "{err}"
        );
        let nothing = with_line(8, "");
        let err = Task::from_toml_str(&nothing, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("t.toml:6: goal[0]: a goal needs `joints`"),
            "{err}"
        );
        let err = Task::from_toml_str("name = \"empty\"\n", "e.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(err, "e.toml: goal: a task needs at least one [[goal]]");
        let err = Task::from_toml_str(&with_line(7, "name = \" \""), "t.toml").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("t.toml:7: goal[0].name: must not be empty"),
            "{err}"
        );
    }

    #[test]
    fn load_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cell.toml");
        std::fs::write(&path, with_line(14, "dwell_s = -2")).unwrap();
        let err = Task::load(&path).unwrap_err().to_string();
        assert!(
            err.starts_with(&format!("{}:14: goal[1].dwell_s", path.display())),
            "{err}"
        );
        let missing = dir.path().join("missing.toml");
        let err = Task::load(&missing).unwrap_err();
        assert!(matches!(err, TaskError::Io { .. }), "{err:?}");
        assert!(err.to_string().contains("missing.toml"), "{err}");
    }

    #[test]
    fn a_joint_goal_outside_the_limits_is_an_error() {
        // joint_2's limits are [-1.745329, 2.530727] rad.
        let text = with_line(8, "joints = [0, 2.6, -0.3, 0, -1.5, 0]");
        let task = Task::from_toml_str(&text, "t.toml").unwrap();
        let err = task.resolve(&model()).unwrap_err();
        assert!(
            matches!(
                err,
                TaskError::JointOutOfLimits {
                    goal: 0,
                    joint: 1,
                    ..
                }
            ),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains("goal[0] 'home'") && msg.contains("joints[1] = 2.6"),
            "{msg}"
        );
        assert!(
            msg.contains("joint_2's limits [-1.745329, 2.530727]"),
            "{msg}"
        );
    }

    #[test]
    fn an_unreachable_goal_is_an_error_naming_it() {
        let text = with_line(12, "position = [3.0, 0, 0.5]");
        let err = Task::from_toml_str(&text, "t.toml")
            .unwrap()
            .resolve(&model())
            .unwrap_err();
        assert!(
            matches!(err, TaskError::Unreachable { goal: 1, .. }),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.starts_with("task 't': goal[1] 'pick': goal out of reach"),
            "{msg}"
        );
        assert!(msg.contains("(3.0000, 0.0000, 0.5000) m"), "{msg}");
    }

    #[test]
    fn rpy_and_free_goals_resolve_to_what_they_ask() {
        let m = model();
        let (link, off) = m.flange();
        let rpy = [0.1, std::f64::consts::FRAC_PI_2 - 0.2, 0.3];
        let text = format!(
            "name = \"o\"\n[[goal]]\nname = \"tilted\"\nposition = [0.45, 0.1, 0.3]\norientation = {rpy:?}\n\
             [[goal]]\nname = \"anyhow\"\nposition = [0.4, -0.2, 0.35]\norientation = \"free\"\n"
        );
        let task = Task::from_toml_str(&text, "o.toml").unwrap();
        assert_eq!(
            task.goals[0].target,
            GoalTarget::Cartesian {
                position: [0.45, 0.1, 0.3],
                orientation: Orientation::Rpy(rpy)
            }
        );
        let resolved = task.resolve(&m).unwrap();
        let tilted = m.frame_pose(&m.fk(&resolved.goals()[0].q), link, &off);
        let want = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        assert!((tilted.rotation * want.inverse()).angle() < 1e-6);
        assert!((tilted.translation.vector - Vector3::new(0.45, 0.1, 0.3)).norm() < 1e-6);
        let free = m.frame_pose(&m.fk(&resolved.goals()[1].q), link, &off);
        assert!((free.translation.vector - Vector3::new(0.4, -0.2, 0.35)).norm() < 1e-6);
        assert!((free.rotation * resolved.goals()[1].flange_rotation.inverse()).angle() < 1e-12);
        // Seeded from the previous goal: the free goal keeps close to the tilted posture.
        let moved = (resolved.goals()[1].q - resolved.goals()[0].q).amax();
        assert!(moved < 1.5, "{moved}");
    }

    #[test]
    fn down_points_the_flange_x_axis_down_towards_the_goal() {
        let p = Vector3::new(0.5, -0.38, 0.14);
        let r = Orientation::Down.rotation_at(&p).unwrap();
        assert!((r * Vector3::x() + Vector3::z()).norm() < 1e-12);
        // The flange z axis lies horizontal, pointing away from the base towards the goal.
        let z = r * Vector3::z();
        let towards = Vector3::new(p.x, p.y, 0.0).normalize();
        assert!((z - towards).norm() < 1e-12, "{z:?}");
        assert_eq!(Orientation::Free.rotation_at(&p), None);
    }

    #[test]
    fn the_documented_example_task_file_resolves() {
        // docs/planners.md, "Task files": the example a lab starts from must work as written.
        let doc = include_str!("../../docs/planners.md");
        let section = &doc[doc.find("### Task files").expect("section")..];
        let start = section.find("```toml\n").expect("toml block") + "```toml\n".len();
        let block = &section[start..start + section[start..].find("```").unwrap()];
        let task = Task::from_toml_str(block, "planners.md").unwrap();
        assert_eq!(task.goals.len(), 4);
        assert!(matches!(
            task.goals[2].target,
            GoalTarget::Cartesian {
                orientation: Orientation::Rpy(_),
                ..
            }
        ));
        let m = model();
        let resolved = task.resolve(&m).unwrap();
        let (link, off) = m.flange();
        for g in &resolved.goals()[1..] {
            let p = m.frame_pose(&m.fk(&g.q), link, &off).translation.vector;
            assert!((p - g.flange_position).norm() < 1e-6, "{}: {p:?}", g.name);
        }
    }

    #[test]
    fn tasks_built_in_code_are_validated_by_resolve() {
        let mut task = Task::fetch();
        task.goals[2].dwell_s = f64::NAN;
        let err = task.resolve(&model()).unwrap_err().to_string();
        assert_eq!(
            err,
            "task: goal[2].dwell_s: must be in [0, 3600] s, got NaN"
        );
        task.goals.clear();
        assert!(task.validate().is_err());
    }
}
