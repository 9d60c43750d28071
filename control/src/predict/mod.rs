//! Human motion predictors (§II of the paper). Filled by the predictors issue.
