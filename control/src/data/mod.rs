//! Trajectory data sets. Filled by the predictors issue.
