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
//! - [`telemetry`]: the fixed-size record the cell returns each tick, for every publisher.

pub mod data;
pub mod metrics;
pub mod predict;
pub mod sim;
pub mod telemetry;
