//! Forward kinematics and geometric Jacobians, allocation-free.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use super::{DOF, FrameJacobian, JointVector, MAX_CAPSULES, PointJacobian, RobotModel};
use crate::geometry::Capsule;

/// The output of [`RobotModel::forward_kinematics`]: every chain link pose, the joint axes and
/// origins in the base frame (what the Jacobians need), and the collision capsules in the base
/// frame. Fixed-size: filling it never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPoses {
    /// Pose of each chain link in the root (`base_link`) frame; index 0 is the root.
    pub links: [Isometry3<f64>; DOF + 1],
    /// Unit axis of each joint, root frame.
    pub joint_axes: [Vector3<f64>; DOF],
    /// A point on each joint axis (the joint frame origin), root frame, m.
    pub joint_origins: [Vector3<f64>; DOF],
    /// World capsules; only the first [`LinkPoses::n_capsules`] are meaningful.
    pub capsules: [Capsule; MAX_CAPSULES],
    /// Chain link index of each capsule.
    pub capsule_links: [usize; MAX_CAPSULES],
    /// Number of capsules in use.
    pub n_capsules: usize,
}

impl Default for LinkPoses {
    fn default() -> Self {
        Self {
            links: [Isometry3::identity(); DOF + 1],
            joint_axes: [Vector3::zeros(); DOF],
            joint_origins: [Vector3::zeros(); DOF],
            capsules: [Capsule::default(); MAX_CAPSULES],
            capsule_links: [0; MAX_CAPSULES],
            n_capsules: 0,
        }
    }
}

impl LinkPoses {
    /// The capsules in use, root frame.
    pub fn capsules(&self) -> &[Capsule] {
        &self.capsules[..self.n_capsules]
    }

    /// An upper bound on the speed of every point of the collision capsules under joint
    /// velocities `u`, m/s: `Σ_j |u_j|·ρ_j`, where `ρ_j` is the largest distance from joint
    /// `j`'s origin to a capsule it moves (segment end plus radius: a point turning about an
    /// axis moves at most its distance from any point of the axis times the joint speed). The
    /// stale-tracking speed bound of the cell is stated in it (docs/faults.md).
    pub fn surface_speed_bound(&self, u: &JointVector) -> f64 {
        (0..DOF)
            .map(|j| {
                let o = self.joint_origins[j];
                let reach = self
                    .capsules()
                    .iter()
                    .zip(&self.capsule_links)
                    // Joint j moves chain link j + 1 onwards.
                    .filter(|(_, link)| **link > j)
                    .map(|(c, _)| (c.a - o).norm().max((c.b - o).norm()) + c.radius)
                    .fold(0.0, f64::max);
                u[j].abs() * reach
            })
            .sum()
    }
}

impl RobotModel {
    /// Forward kinematics at `q`, written into `out` (no allocation).
    pub fn forward_kinematics(&self, q: &JointVector, out: &mut LinkPoses) {
        let mut t = Isometry3::identity();
        out.links[0] = t;
        for j in 0..DOF {
            let joint_frame = t * self.joint_origins[j];
            let axis_local = self.joint_axes[j];
            out.joint_axes[j] = joint_frame.rotation * axis_local.into_inner();
            out.joint_origins[j] = joint_frame.translation.vector;
            let rot = UnitQuaternion::from_axis_angle(&axis_local, q[j]);
            t = joint_frame * rot;
            out.links[j + 1] = t;
        }
        out.n_capsules = self.capsules.len();
        for (i, c) in self.capsules.iter().enumerate() {
            let pose = &out.links[c.link];
            out.capsules[i] = Capsule {
                a: (pose * c.a).coords,
                b: (pose * c.b).coords,
                radius: c.radius,
            };
            out.capsule_links[i] = c.link;
        }
    }

    /// Convenience: forward kinematics into a fresh [`LinkPoses`].
    pub fn fk(&self, q: &JointVector) -> LinkPoses {
        let mut out = LinkPoses::default();
        self.forward_kinematics(q, &mut out);
        out
    }

    /// Pose of a frame attached to chain link `link` with constant `offset`, from FK output.
    pub fn frame_pose(
        &self,
        poses: &LinkPoses,
        link: usize,
        offset: &Isometry3<f64>,
    ) -> Isometry3<f64> {
        poses.links[link] * offset
    }

    /// Translational Jacobian (3×6) of the point `p` (root frame) rigidly attached to chain
    /// link `link`: column `j` is `z_j × (p − o_j)` for the joints that move the link, 0 after.
    pub fn point_jacobian(
        &self,
        poses: &LinkPoses,
        link: usize,
        p: &Vector3<f64>,
    ) -> PointJacobian {
        let mut jac = PointJacobian::zeros();
        for j in 0..link.min(DOF) {
            let col = poses.joint_axes[j].cross(&(p - poses.joint_origins[j]));
            jac.fixed_view_mut::<3, 1>(0, j).copy_from(&col);
        }
        jac
    }

    /// Geometric Jacobian (6×6) of a point `p` on chain link `link`: linear velocity of `p`
    /// (rows 0–2) and angular velocity of the link (rows 3–5).
    pub fn frame_jacobian(&self, poses: &LinkPoses, link: usize, p: &Point3<f64>) -> FrameJacobian {
        let mut jac = FrameJacobian::zeros();
        for j in 0..link.min(DOF) {
            let z = poses.joint_axes[j];
            let col = z.cross(&(p.coords - poses.joint_origins[j]));
            jac.fixed_view_mut::<3, 1>(0, j).copy_from(&col);
            jac.fixed_view_mut::<3, 1>(3, j).copy_from(&z);
        }
        jac
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::ModelError;
    use proptest::prelude::*;

    const URDF: &str = include_str!("../../urdf/lrmate200id7l.urdf");

    fn model() -> RobotModel {
        RobotModel::from_urdf_str(URDF).expect("LR Mate URDF loads")
    }

    fn flange(m: &RobotModel, q: &JointVector) -> Vector3<f64> {
        let (link, off) = m.flange();
        m.frame_pose(&m.fk(q), link, &off).translation.vector
    }

    #[test]
    fn loads_names_and_limits_from_urdf() {
        let m = model();
        assert_eq!(m.dof(), 6);
        assert_eq!(m.joint_names()[0], "joint_1");
        assert_eq!(m.joint_names()[5], "joint_6");
        assert_eq!(m.link_names()[0], "base_link");
        assert_eq!(m.link_names()[6], "link_6");
        // Table of fanuc.md §12.1.
        assert!((m.limits().upper[2] - 3.717551).abs() < 1e-9);
        assert!((m.limits().lower[1] + 1.745329).abs() < 1e-9);
        assert!((m.limits().velocity[5] - 17.453293).abs() < 1e-9);
        assert_eq!(m.capsules().len(), 7);
        assert_eq!(m.frame("tool0").map(|f| f.0), Some(6));
    }

    #[test]
    fn fk_check_values_from_the_notes() {
        let m = model();
        let cases = [
            ([0.0; 6], [0.550, 0.0, 0.805]),
            (
                [0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0],
                [0.085, 0.0, 0.270],
            ),
            (
                [0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0],
                [0.525, 0.0, -0.170],
            ),
            (
                [0.3, 0.2, -0.4, 0.5, 0.6, 0.7],
                [0.548360, 0.192296, 0.548402],
            ),
        ];
        for (q, want) in cases {
            let p = flange(&m, &JointVector::from_row_slice(&q));
            for k in 0..3 {
                assert!((p[k] - want[k]).abs() < 1e-5, "q {q:?}: {p:?} vs {want:?}");
            }
        }
        let (link, off) = m.flange();
        let rot = m
            .frame_pose(&m.fk(&JointVector::zeros()), link, &off)
            .rotation;
        assert!(rot.angle() < 1e-12, "flange orientation identity at zero");
    }

    #[test]
    fn tool0_z_is_flange_x() {
        let m = model();
        let q = JointVector::from_row_slice(&[0.1, -0.3, 0.4, 0.2, -0.5, 1.0]);
        let poses = m.fk(&q);
        let (l, off) = m.frame("tool0").unwrap();
        let tool = m.frame_pose(&poses, l, &off);
        let fl = poses.links[6];
        let d = tool.rotation * Vector3::z() - fl.rotation * Vector3::x();
        assert!(d.norm() < 1e-6);
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            q in proptest::array::uniform6(-2.0f64..2.0),
            link in 1usize..=6,
            local in proptest::array::uniform3(-0.2f64..0.2),
        ) {
            let m = model();
            let q = JointVector::from_row_slice(&q);
            let poses = m.fk(&q);
            let local = Point3::new(local[0], local[1], local[2]);
            let p = (poses.links[link] * local).coords;
            let jac = m.point_jacobian(&poses, link, &p);
            let fjac = m.frame_jacobian(&poses, link, &Point3::from(p));
            let h = 1e-6;
            for j in 0..6 {
                let mut qp = q;
                qp[j] += h;
                let mut qm = q;
                qm[j] -= h;
                let pp = (m.fk(&qp).links[link] * local).coords;
                let pm = (m.fk(&qm).links[link] * local).coords;
                let fd = (pp - pm) / (2.0 * h);
                prop_assert!((fd - jac.column(j)).norm() < 1e-6, "joint {j}: fd {fd:?} vs {:?}", jac.column(j));
                prop_assert!((fd - fjac.fixed_view::<3, 1>(0, j)).norm() < 1e-6);
                // Angular part: R(q+h) R(q-h)^T ≈ exp(2h [ω]).
                let rp = m.fk(&qp).links[link].rotation;
                let rm = m.fk(&qm).links[link].rotation;
                let w = (rp * rm.inverse()).scaled_axis() / (2.0 * h);
                prop_assert!((w - fjac.fixed_view::<3, 1>(3, j)).norm() < 1e-6);
            }
        }
    }

    #[test]
    fn visual_geometry_is_display_only() {
        // The embedded URDF carries <visual> boxes and cylinders for rviz; the model must
        // read the same capsules and kinematics with every visual removed.
        // Elements only, from the <robot> tag on (the header comment may name them).
        let body = URDF.find("<robot").expect("a robot element");
        let mut bare = URDF[..body].to_string();
        let mut rest = &URDF[body..];
        let mut removed = 0;
        while let Some(start) = rest.find("<visual>") {
            let end = rest[start..].find("</visual>").expect("closed visual") + start;
            bare.push_str(&rest[..start]);
            rest = &rest[end + "</visual>".len()..];
            removed += 1;
        }
        bare.push_str(rest);
        assert!(
            removed >= 7,
            "one visual per chain link at least, found {removed}"
        );
        let (full, bare) = (model(), RobotModel::from_urdf_str(&bare).unwrap());
        assert_eq!(full.capsules(), bare.capsules());
        assert_eq!(full.limits(), bare.limits());
        let q = JointVector::from_row_slice(&[0.3, -0.2, 0.4, 1.0, -0.7, 0.5]);
        assert_eq!(flange(&full, &q), flange(&bare, &q));
    }

    #[test]
    fn xacro_is_rejected_clearly() {
        let xacro = r#"<?xml version="1.0"?>
<robot xmlns:xacro="http://wiki.ros.org/xacro" name="lrmate">
  <xacro:include filename="$(find fanuc_lrmate200id_support)/urdf/lrmate200id7l_macro.xacro"/>
  <xacro:fanuc_lrmate200id7l prefix=""/>
</robot>"#;
        let err = RobotModel::from_urdf_str(xacro).unwrap_err();
        assert!(matches!(err, ModelError::NoMovableJoints { .. }), "{err}");
        assert!(err.to_string().contains("xacro"));
    }

    #[test]
    fn invalid_models_give_their_errors() {
        // Missing file.
        assert!(matches!(
            RobotModel::from_urdf_path("/nonexistent/robot.urdf"),
            Err(ModelError::Io { .. })
        ));
        // Not XML.
        assert!(matches!(
            RobotModel::from_urdf_str("<robot"),
            Err(ModelError::Parse(_))
        ));
        // Five movable joints: make joint_6 fixed.
        let five = URDF.replacen(
            "<joint name=\"joint_6\" type=\"revolute\">",
            "<joint name=\"joint_6\" type=\"fixed\">",
            1,
        );
        let err = RobotModel::from_urdf_str(&five).unwrap_err();
        assert!(matches!(err, ModelError::WrongDof { found: 5 }), "{err}");
        // A negative cylinder radius.
        let neg = URDF.replacen("radius=\"0.065\"", "radius=\"-0.065\"", 1);
        assert!(matches!(
            RobotModel::from_urdf_str(&neg),
            Err(ModelError::BadCollision { .. })
        ));
        // A mesh collision.
        let mesh = URDF.replacen(
            "<cylinder radius=\"0.085\" length=\"0.10\"/>",
            "<mesh filename=\"package://x/link_1.stl\"/>",
            1,
        );
        assert!(matches!(
            RobotModel::from_urdf_str(&mesh),
            Err(ModelError::BadCollision { .. })
        ));
        // Velocity limit of zero.
        let novel = URDF.replacen("velocity=\"6.457718\"", "velocity=\"0\"", 1);
        assert!(matches!(
            RobotModel::from_urdf_str(&novel),
            Err(ModelError::BadLimits { .. })
        ));
        // A prismatic joint.
        let pri = URDF.replacen(
            "<joint name=\"joint_2\" type=\"revolute\">",
            "<joint name=\"joint_2\" type=\"prismatic\">",
            1,
        );
        assert!(matches!(
            RobotModel::from_urdf_str(&pri),
            Err(ModelError::UnsupportedJoint { .. })
        ));
        // A branch: a second revolute joint under link_3.
        let branch = URDF.replace(
            "</robot>",
            r#"<link name="extra"/><joint name="j_extra" type="revolute"><parent link="link_3"/><child link="extra"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint></robot>"#,
        );
        let err = RobotModel::from_urdf_str(&branch).unwrap_err();
        assert!(
            matches!(
                err,
                ModelError::NotSerial { .. } | ModelError::WrongDof { .. }
            ),
            "{err}"
        );
    }
}
