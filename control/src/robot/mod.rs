//! The robot: a serial 6-DOF revolute arm read from a URDF, its forward kinematics and the
//! geometric Jacobian of any point on any link.
//!
//! Nothing about a particular robot is hard-coded here: joint origins, axes, position and
//! velocity limits and the collision capsules all come from the URDF
//! (`control/urdf/lrmate200id7l.urdf` for the FANUC LR Mate 200iD/7L, embedded in the crate as
//! [`LRMATE200ID7L_URDF`]). Another serial 6-DOF URDF works by changing the file.
//!
//! The kinematic calls ([`RobotModel::forward_kinematics`], [`RobotModel::point_jacobian`],
//! [`RobotModel::frame_jacobian`]) write into caller-owned fixed-size values and never allocate,
//! so they can run every control cycle. [`flange_ik`] (damped least squares on the same
//! Jacobian) turns a flange pose or position into joint targets once, when a task is loaded.

mod ik;
mod kinematics;
mod model;

pub use ik::{IkError, IkGoal, IkOptions, IkSolution, flange_ik};
pub use kinematics::LinkPoses;
pub use model::{COMMAND_MARGIN, JointLimits, LinkCapsule, ModelError, RobotModel, clamp_command};

/// The URDF of the FANUC LR Mate 200iD/7L (`control/urdf/lrmate200id7l.urdf`), compiled into
/// the crate so that a program built on it runs without its source tree (a copied or
/// `cargo install`ed binary finds no build-time path). [`RobotModel::lrmate200id7l`] parses it.
pub const LRMATE200ID7L_URDF: &str = include_str!("../../urdf/lrmate200id7l.urdf");

/// Number of joints of the arm. The control code is written for 6-DOF serial arms
/// (the LR Mate 200iD/7L and most industrial arms); [`RobotModel`] rejects any other chain.
pub const DOF: usize = 6;

/// Upper bound on the number of collision capsules a model may carry (documented limit, so
/// every per-cycle buffer is fixed-size).
pub const MAX_CAPSULES: usize = 16;

/// A joint-space vector (positions in rad, velocities in rad/s, ...), one entry per joint.
pub type JointVector = nalgebra::SVector<f64, DOF>;

/// The 3×DOF translational Jacobian of a point.
pub type PointJacobian = nalgebra::SMatrix<f64, 3, DOF>;

/// The 6×DOF geometric Jacobian of a frame: rows 0–2 linear velocity, rows 3–5 angular.
pub type FrameJacobian = nalgebra::SMatrix<f64, 6, DOF>;
