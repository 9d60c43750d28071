//! A roscpp-compatible ROS 1 node, written for serocs (notes/ros1.md): the master and
//! parameter client, the whole slave XML-RPC API the introspection tools call, TCPROS
//! publishing with latching and per-connection drop-oldest queues, TCPROS subscribing with
//! `publisherUpdate` reconciliation and reconnection, TCPROS services, names and remapping,
//! `/rosout`.
//!
//! Layers: [`xmlrpc`], [`http`] and [`header`] are pure codecs over bytes; [`names`] is pure;
//! [`rpc`], [`master`], [`slave`], [`tcpros`], [`publisher`], [`subscriber`], [`service`] and
//! [`node`] are the thin std-socket transport, every queue bounded. The two servers (XML-RPC,
//! and the TCPROS handshake) are one event-loop thread each over a bounded [`server`]
//! connection table; a thread is spent only on an established subscriber or service
//! connection.
//!
//! ```no_run
//! use serocs_bridge::ros1::{Node, NodeOptions, msgs::sensor_msgs::JointState};
//! let node = Node::start(NodeOptions::from_env("serocs", &std::env::args().collect::<Vec<_>>()))?;
//! let joints = node.advertise::<JointState>("joint_states", false)?;
//! joints.publish(&JointState::default()); // never blocks
//! # Ok::<(), serocs_bridge::ros1::NodeError>(())
//! ```

pub mod action_server;
pub mod bridge_thread;
pub mod header;
pub mod http;
pub mod human_input;
pub mod master;
pub mod names;
pub mod node;
pub mod operator_services;
pub mod params;
pub mod publisher;
pub mod robot_frames;
pub mod robot_status;
pub mod rosout;
pub mod rpc;
pub mod server;
pub mod service;
pub mod slave;
pub mod subscriber;
pub mod tcpros;
pub mod telemetry;
pub mod tf;
pub mod tf_buffer;
pub mod tf_listener;
pub mod xmlrpc;

pub use bridge_thread::{HumanSample, Ros1Bridge, Ros1BridgeConfig, TelemetryFrame};
pub use node::{Node, NodeError, NodeOptions, ShutdownRequest};
pub use publisher::{Publisher, PublisherStats};
pub use serocs_ros1_msgs as msgs;
pub use subscriber::{Subscriber, SubscriberStats};
pub use xmlrpc::Value;
