//! # serocs-ros1-msgs
//!
//! Will hold the ROS 1 message definitions serocs publishes and subscribes to (`.msg` text),
//! Rust types with ROS 1 serialisation generated from them at build time, and their md5sums
//! and full message definitions computed by the genmsg algorithm. Empty until the ROS 1 shim
//! issue fills it: nothing here works yet.
