//! Convex feasible set planner.
