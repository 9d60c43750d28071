//! The FANUC link: ROS-Industrial simple_message as the KAREL driver (`ros_relay` on TCP 11000,
//! `ros_state` on TCP 11002) speaks it, the client serocs plays, and a simulated controller.
//!
//! Layers, sans-IO first:
//! - [`message`]: plain message types; [`codec`]: bytes ↔ messages, hostile-input safe;
//!   [`joints`]: URDF ↔ wire joint conversion (the J2/J3 coupling, in one place).
//! - [`motion_link`], [`state_link`]: the client's connection state machines, time as input.
//! - [`client`]: [`client::FanucClient`], threads and std sockets over the state machines.
//! - [`sim`]: a KAREL-faithful simulated controller with fault injection.
//! - [`telemetry`]: the mapping of link health to the cell's telemetry record.
//!
//! See `docs/fanuc.md` for the behaviour, the limits and the differences from a real cell.

pub mod client;
pub mod codec;
pub mod health;
pub mod joints;
pub mod message;
pub mod motion_link;
pub mod session_view;
pub mod sim;
pub mod state_link;
pub mod stream;
pub mod telemetry;
