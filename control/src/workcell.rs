//! The workcell of the experiment (CELL.md): the table and the Disk and RAM fixtures as static
//! boxes, and the fetching task idle → Disk → idle → RAM → idle.
//!
//! The task itself is data: the shipped task file `docs/tasks/fetch.toml` ([`Task::fetch`]),
//! resolved to joint targets by IK on the model ([`Task::resolve`]). [`FetchTask`] is that
//! resolved task's three distinct poses, kept for the callers that name them. Nothing here
//! depends on the particular robot beyond its reach.

use nalgebra::{UnitQuaternion, Vector3};

use crate::geometry::{BoxObstacle, capsule_box};
use crate::robot::{JointVector, RobotModel};
use crate::task::{ResolvedTask, Task, TaskError};

/// A Cartesian target and its joint solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Joint target, rad.
    pub q: JointVector,
    /// Flange position, m, root frame.
    pub flange_position: Vector3<f64>,
    /// Flange orientation, root frame.
    pub flange_rotation: UnitQuaternion<f64>,
}

/// The fetching task of the paper's experiment: the distinct poses of [`Task::fetch`].
#[derive(Debug, Clone, PartialEq)]
pub struct FetchTask {
    /// Idle pose, outside the human's shared zone: flange at (0.30, 0, 0.50) m.
    pub idle: Waypoint,
    /// Above the Disk fixture: flange at (0.50, 0.38, 0.16) m (0.10 m over its top).
    pub disk: Waypoint,
    /// Above the RAM fixture: flange at (0.50, −0.38, 0.14) m (0.10 m over its top).
    pub ram: Waypoint,
}

impl FetchTask {
    /// The task sequence: idle → Disk → idle → RAM → idle.
    pub fn sequence(&self) -> [Waypoint; 5] {
        [self.idle, self.disk, self.idle, self.ram, self.idle]
    }

    /// The poses of a resolved fetching task: its first goals named `idle`, `disk` and `ram`.
    pub fn from_resolved(task: &ResolvedTask) -> Result<Self, WorkcellError> {
        let find = |name: &'static str| {
            task.goals()
                .iter()
                .find(|g| g.name == name)
                .map(|g| g.waypoint())
                .ok_or(WorkcellError::MissingGoal {
                    task: task.name().to_string(),
                    name,
                })
        };
        Ok(Self {
            idle: find("idle")?,
            disk: find("disk")?,
            ram: find("ram")?,
        })
    }
}

/// Why the workcell could not be built.
#[derive(Debug, thiserror::Error)]
pub enum WorkcellError {
    /// The fetching task did not resolve for this robot (a goal out of its reach).
    #[error(transparent)]
    Task(#[from] TaskError),
    /// The task has no goal of a name [`FetchTask`] needs.
    #[error("task '{task}' has no goal named '{name}'")]
    MissingGoal {
        /// The task.
        task: String,
        /// The goal name looked for.
        name: &'static str,
    },
    /// A box is malformed.
    #[error("{0}")]
    BadObstacle(String),
}

/// The static workcell: obstacles and the task.
#[derive(Debug, Clone, PartialEq)]
pub struct Workcell {
    /// Static boxes: table, Disk fixture, RAM fixture.
    pub obstacles: Vec<BoxObstacle>,
    /// The fetching task's named poses.
    pub task: FetchTask,
    /// The task the robot performs: by default the shipped fetching task ([`Task::fetch`]);
    /// `serocs run`'s `task.file` replaces it with a lab's own.
    pub resolved_task: ResolvedTask,
}

impl Workcell {
    /// The workcell of CELL.md for `model`: table top z = 0 (the robot base is bolted to it, so
    /// the base link is not checked against it), the Disk and RAM fixtures, and the fetching
    /// task of `docs/tasks/fetch.toml` solved by IK.
    pub fn experiment(model: &RobotModel) -> Result<Self, WorkcellError> {
        let mut table = BoxObstacle::new("table", [0.35, 0.0, -0.025], [1.40, 1.50, 0.05]);
        table.ignore_links = 1; // chain link 0, the base
        let disk = BoxObstacle::new("disk_fixture", [0.50, 0.38, 0.03], [0.12, 0.12, 0.06]);
        let ram = BoxObstacle::new("ram_fixture", [0.50, -0.38, 0.02], [0.14, 0.04, 0.04]);
        let obstacles = vec![table, disk, ram];
        for o in &obstacles {
            o.validate().map_err(WorkcellError::BadObstacle)?;
        }
        let resolved_task = Task::fetch().resolve(model)?;
        let task = FetchTask::from_resolved(&resolved_task)?;
        Ok(Self {
            obstacles,
            task,
            resolved_task,
        })
    }

    /// Smallest signed distance between the robot's capsules at `q` and the static boxes, m.
    pub fn static_clearance(&self, model: &RobotModel, q: &JointVector) -> f64 {
        let poses = model.fk(q);
        let mut best = f64::INFINITY;
        for (c, cap) in poses.capsules().iter().enumerate() {
            let link = poses.capsule_links[c];
            for o in self.obstacles.iter().filter(|o| o.checks_link(link)) {
                if let Some(sep) = capsule_box(cap, o) {
                    best = best.min(sep.distance);
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> RobotModel {
        RobotModel::from_urdf_str(include_str!("../urdf/lrmate200id7l.urdf")).unwrap()
    }

    #[test]
    fn joint_targets_reach_the_cartesian_targets() {
        let m = model();
        let cell = Workcell::experiment(&m).unwrap();
        let (link, off) = m.flange();
        for (name, wp) in [
            ("idle", cell.task.idle),
            ("disk", cell.task.disk),
            ("ram", cell.task.ram),
        ] {
            let pose = m.frame_pose(&m.fk(&wp.q), link, &off);
            assert!(
                (pose.translation.vector - wp.flange_position).norm() < 1e-6,
                "{name}: {:?}",
                pose.translation.vector
            );
            // Flange x axis (tool0 z) points down.
            let x = pose.rotation * Vector3::x();
            assert!((x + Vector3::z()).norm() < 1e-6, "{name}: {x:?}");
            assert!(m.limits().contains(&wp.q));
            let clear = cell.static_clearance(&m, &wp.q);
            assert!(clear > 0.03, "{name}: static clearance {clear}");
        }
        // Above the fixtures, with the flange 0.10 m over their tops.
        assert!((cell.task.disk.flange_position.z - 0.16).abs() < 1e-12);
        assert_eq!(cell.task.sequence()[1], cell.task.disk);
        assert_eq!(cell.task.sequence()[3], cell.task.ram);
    }
}
