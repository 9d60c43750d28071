//! Workcell.
