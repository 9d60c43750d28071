//! Safe set algorithm.
