//! # serocs-bridge
//!
//! Everything in serocs that touches the outside world: the FANUC simple_message link and its
//! simulated controller, LCM telemetry, the ROS 1 shim, MCAP recording, the real-time helpers
//! and the planner thread of `serocs run`, the run-time assets compiled into the binary (the
//! robot model, the shipped pre-trained model), and the plots and reports of the studies.
//!
//! Protocols are written sans-IO (types → codec → state machine taking `now`) with a thin
//! transport over std sockets and threads on top.

pub mod assets;
pub mod config;
pub mod drill;
pub mod fanuc;
pub mod human_clock;
pub mod human_feed;
pub mod lcm;
pub mod log_limit;
pub mod operator;
pub mod planner_thread;
pub mod queue;
pub mod record;
pub mod record_session;
pub mod report;
pub mod ros1;
pub mod rt;
pub mod sentinel;
pub mod shutdown;
mod sync;
