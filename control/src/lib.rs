//! # serocs-control
//!
//! The pure algorithms of serocs, the control core for safe and efficient human–robot
//! collaboration of Zhao, Sun, Liu and Tomizuka, *Experimental Evaluation of Human Motion
//! Prediction Toward Safe and Efficient Human Robot Collaboration* (arXiv 2001.09550).
//!
//! Nothing in this crate opens a socket or reads the OS clock: time is always an argument,
//! so every algorithm is deterministic and testable on a simulated clock. The bridge crate
//! (`serocs-bridge`) drives these types over real I/O.
//!
//! Modules:
//! - [`predict`]: the sensor pre-filter, the window conventions and the four human motion
//!   predictors of §II (linear regression by SGD, the same adapted online by RLS-PAA, a ReLU
//!   network by SGD, the semi-adaptable network), plus the no-prediction baseline.
//! - [`data`]: trajectory data sets: the documented CSV format, the human_assembly loader and
//!   the synthetic generator of the paper's four right-wrist motions.
//! - [`robot`]: the arm read from URDF, forward kinematics, geometric Jacobians and the IK.
//! - [`geometry`]: link capsules, the human body, workcell boxes and their distances.
//! - [`ssa`]: the safe set algorithm, the short-term safety controller run every cycle.
//! - [`cfs`]: the convex feasible set planner, the long-term trajectory planner.
//! - [`task`]: the robot's task as data (joint or Cartesian goals, dwell, repeat), read from a
//!   TOML task file, resolved to joint targets by IK, and followed tick by tick.
//! - [`workcell`]: the workcell obstacles and the fetching task of the experiment.
//! - [`motion`]: the joint motion model shared by the simulated controller and the study.
//! - [`sim`]: the simulated human and the Kinect-like tracker of the study.
//! - [`metrics`]: safety (eq. 11) and efficiency (eq. 12) of a trial.
//! - [`cell`]: the closed-loop step: filter, predict, plan, project, command, telemetry.
//! - [`session`]: the session core `serocs run` and the study share: the cell, the link view,
//!   the human-input gate, the replan hand-off and the session metrics, one `tick`.
//! - [`replan`]: CFS replans handed out of the tick and back, for planning off the real-time thread.
//! - [`study`]: one trial of the closed-loop study in simulation.
//! - [`telemetry`]: the fixed-size record the cell returns each tick, for every publisher.
//! - [`trajectory`]: external joint trajectories (the lab's planner) as the nominal motion,
//!   followed in time under the safety controller.
//! - [`params`]: the key-path errors and numeric ranges every parameter struct validates with.

pub mod cell;
pub mod cfs;
pub mod data;
pub mod geometry;
pub mod metrics;
pub mod motion;
pub mod params;
pub mod predict;
pub mod replan;
pub mod robot;
pub mod session;
pub mod sim;
pub mod ssa;
pub mod study;
pub mod task;
pub mod telemetry;
pub mod trajectory;
pub mod workcell;
