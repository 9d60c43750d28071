//! # serocs-ros1-msgs
//!
//! The ROS 1 message types serocs publishes and subscribes to. The `.msg` text of each type is
//! vendored under `msg/<package>/<Type>.msg` (BSD, from Debian's `ros-*-msgs` packages); the
//! build script parses it with the genmsg algorithm and generates, per type, a Rust struct with
//! ROS 1 serialisation ([`Wire`]) and its [`RosMessage`] constants: the type name, the md5sum and
//! the full `message_definition` that `rosbag` and rospy subscribers read from the connection
//! header. Services (`msg/<package>/<Type>.srv`, e.g. `std_srvs/Trigger`) give a request and a
//! response message and a [`RosService`] marker with the service md5sum. Only standard types
//! are used, so stock tools decode serocs' topics and call its services with no serocs package
//! installed.
//!
//! Decoding takes hostile input: every length is checked against the bytes that remain, so a
//! forged count can neither panic nor allocate more than the frame holds.

mod md5;
mod wire;

pub use md5::md5_hex;
pub use wire::{DecodeError, Duration, Reader, Time, Wire};

/// A ROS 1 message type: its identity on the wire plus its serialisation.
pub trait RosMessage: Wire + Clone + Default + Send + Sync + 'static {
    /// `package/Type`, as in the `type` connection-header field.
    const TYPE: &'static str;
    /// The genmsg md5sum (32 lowercase hex digits), as in the `md5sum` header field.
    const MD5SUM: &'static str;
    /// The full definition (genmsg `compute_full_text`), as in `message_definition`.
    const DEFINITION: &'static str;

    /// Serialises the message body (without the TCPROS length prefix) into a new buffer.
    fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.wire_len());
        self.write(&mut out);
        out
    }

    /// Decodes a whole message body; trailing bytes are an error.
    fn from_bytes(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut reader = Reader::new(bytes);
        let message = Self::read(&mut reader)?;
        reader.finish()?;
        Ok(message)
    }
}

/// A ROS 1 service type (`.srv`): its identity in the service connection header and its
/// request and response messages (`<Name>Request` / `<Name>Response`, as genpy names them).
pub trait RosService: Send + Sync + 'static {
    /// `package/Type`, as in the `type` connection-header field of a service.
    const TYPE: &'static str;
    /// The genmsg service md5sum (md5 of the request's then the response's md5 text), as in
    /// the `md5sum` field a client sends.
    const MD5SUM: &'static str;
    /// The request message.
    type Request: RosMessage;
    /// The response message.
    type Response: RosMessage;
}

#[allow(clippy::all)]
mod generated {
    include!(concat!(env!("OUT_DIR"), "/messages.rs"));
}
pub use generated::*;
