//! Trajectory data sets for the predictors.
//!
//! * [`csv`]: the documented CSV trajectory format (strict parser, writer).
//! * [`human_assembly`]: loader of the real RealSense + OpenPose recordings (right wrist).
//! * [`synthetic`]: generator of the paper's four predefined right-wrist motions in the robot
//!   frame of the fetching cell.

pub mod csv;
pub mod human_assembly;
pub mod synthetic;

use nalgebra::Vector3;

/// One tracker sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, seconds (strictly increasing within a trajectory).
    pub t: f64,
    /// Right-wrist position, metres.
    pub wrist: Vector3<f64>,
    /// Action label `a` (0-based motion class).
    pub action: u32,
}

/// One recorded or generated trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Samples in time order.
    pub samples: Vec<Sample>,
    /// Subject id (the unit of the subject-wise split).
    pub subject: String,
    /// Trial id, unique per subject.
    pub trial: u32,
    /// Motion class of the trial (the action label of its first sample).
    pub motion: u32,
    /// Provenance: file path or generator description (including the frame rate).
    pub source: String,
}

/// Errors loading data. Every parse error names the file, 1-based line and column.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// File or directory.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A malformed value.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// File.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column (field number).
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A structural problem (empty set, missing directory, bad parameter).
    #[error("{0}")]
    Invalid(String),
}
