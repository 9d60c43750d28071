//! The workcell of the experiment (CELL.md): the table and the Disk and RAM fixtures as static
//! boxes, and the fetching task idle → Disk → idle → RAM → idle.
//!
//! The task is given in Cartesian space (flange positions, flange x axis — tool0 z — pointing
//! down, approaching each fixture from above with the flange 0.10 m over its top) and turned
//! into joint targets once, at construction, by damped least-squares IK on the model's own
//! Jacobian. Nothing here depends on the particular robot beyond its reach.

use nalgebra::{Isometry3, Matrix6, Point3, Rotation3, UnitQuaternion, Vector3, Vector6};

use crate::geometry::{BoxObstacle, capsule_box};
use crate::robot::{DOF, JointVector, RobotModel};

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

/// The fetching task of the paper's experiment.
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
}

/// Why the workcell could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorkcellError {
    /// The IK did not reach a target (out of reach for this robot).
    #[error("IK for '{target}' did not converge: residual {residual:.3e}")]
    IkFailed {
        /// Which target.
        target: &'static str,
        /// Final error norm (m + rad).
        residual: f64,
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
    /// The fetching task.
    pub task: FetchTask,
}

/// Flange orientation pointing down (flange x = −z_world), turned about z towards `p`.
fn down_towards(p: &Vector3<f64>) -> UnitQuaternion<f64> {
    let yaw = p.y.atan2(p.x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(&Vector3::z_axis(), yaw))
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
}

/// Damped least-squares IK of the flange to `target`, from `seed`, within the joint limits.
pub fn flange_ik(
    model: &RobotModel,
    target: &Isometry3<f64>,
    seed: &JointVector,
) -> Result<JointVector, f64> {
    let (link, offset) = model.flange();
    let mut q = *seed;
    let lambda2 = 1e-4;
    let mut residual = f64::INFINITY;
    for _ in 0..500 {
        let poses = model.fk(&q);
        let pose = model.frame_pose(&poses, link, &offset);
        let ep = target.translation.vector - pose.translation.vector;
        let er = (target.rotation * pose.rotation.inverse()).scaled_axis();
        let e = Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
        residual = e.norm();
        if residual < 1e-10 {
            return Ok(q);
        }
        let jac = model.frame_jacobian(&poses, link, &Point3::from(pose.translation.vector));
        let jjt = jac * jac.transpose() + Matrix6::identity() * lambda2;
        let Some(step) = jjt.cholesky().map(|c| jac.transpose() * c.solve(&e)) else {
            break;
        };
        let max = step.amax();
        let step = if max > 0.2 { step * (0.2 / max) } else { step };
        q = model.limits().clamp(&(q + step));
    }
    Err(residual)
}

impl Workcell {
    /// The workcell of CELL.md for `model`: table top z = 0 (the robot base is bolted to it, so
    /// the base link is not checked against it), the Disk and RAM fixtures, and the fetching
    /// task solved by IK.
    pub fn experiment(model: &RobotModel) -> Result<Self, WorkcellError> {
        let mut table = BoxObstacle::new("table", [0.35, 0.0, -0.025], [1.40, 1.50, 0.05]);
        table.ignore_links = 1; // chain link 0, the base
        let disk = BoxObstacle::new("disk_fixture", [0.50, 0.38, 0.03], [0.12, 0.12, 0.06]);
        let ram = BoxObstacle::new("ram_fixture", [0.50, -0.38, 0.02], [0.14, 0.04, 0.04]);
        let obstacles = vec![table, disk, ram];
        for o in &obstacles {
            o.validate().map_err(WorkcellError::BadObstacle)?;
        }
        let solve = |name: &'static str, p: Vector3<f64>| -> Result<Waypoint, WorkcellError> {
            let rot = down_towards(&p);
            let target = Isometry3::from_parts(p.into(), rot);
            let mut seed = JointVector::zeros();
            seed[0] = p.y.atan2(p.x);
            seed[1] = 0.3;
            seed[2] = -0.3;
            seed[4] = -std::f64::consts::FRAC_PI_2;
            let q =
                flange_ik(model, &target, &seed).map_err(|residual| WorkcellError::IkFailed {
                    target: name,
                    residual,
                })?;
            Ok(Waypoint {
                q,
                flange_position: p,
                flange_rotation: rot,
            })
        };
        let task = FetchTask {
            idle: solve("idle", Vector3::new(0.30, 0.0, 0.50))?,
            disk: solve("disk", Vector3::new(0.50, 0.38, 0.06 + 0.10))?,
            ram: solve("ram", Vector3::new(0.50, -0.38, 0.04 + 0.10))?,
        };
        Ok(Self { obstacles, task })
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

const _: () = assert!(DOF == 6);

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

    #[test]
    fn unreachable_target_is_an_ik_error() {
        let m = model();
        let target = Isometry3::translation(2.0, 0.0, 0.5);
        assert!(flange_ik(&m, &target, &JointVector::zeros()).is_err());
    }
}
