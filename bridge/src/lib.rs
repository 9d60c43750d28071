//! # serocs-bridge
//!
//! Everything in serocs that touches the outside world: the plots and reports of the
//! studies. Later modules: the FANUC simple_message link and its simulated controller,
//! LCM telemetry, the ROS 1 shim and MCAP recording.
//!
//! Protocols are written sans-IO (types → codec → state machine taking `now`) with a thin
//! transport over std sockets and threads on top.

pub mod config;
pub mod drill;
pub mod fanuc;
pub mod lcm;
pub mod queue;
pub mod record;
pub mod record_session;
pub mod report;
pub mod ros1;
pub mod rt;
pub mod shutdown;
