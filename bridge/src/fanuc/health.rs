//! Link health: what the telemetry publishes about the FANUC link, as one plain `Copy` value.

use std::io;
use std::time::Duration;

use serocs_control::telemetry::LinkFaultKind;

use super::codec::DecodeError;

/// Which of the two KAREL connections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Port {
    /// The motion connection (`ros_relay`, TCP 11000).
    Motion,
    /// The state connection (`ros_state`, TCP 11002).
    State,
}

/// Something that went wrong on the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// Connecting failed (the controller is down, or refuses).
    #[error("{port:?}: connect failed: {kind}")]
    ConnectFailed {
        /// The connection.
        port: Port,
        /// The socket error.
        kind: io::ErrorKind,
    },
    /// An established connection closed or failed.
    #[error("{port:?}: connection lost ({kind})")]
    Disconnected {
        /// The connection.
        port: Port,
        /// The socket error (`UnexpectedEof` when the peer closed).
        kind: io::ErrorKind,
    },
    /// The peer sent bytes that are not simple_message; the connection is dropped to resync.
    #[error("{port:?}: {error}")]
    Decode {
        /// The connection.
        port: Port,
        /// What did not decode.
        error: DecodeError,
    },
    /// No acknowledgement for a point within the ack timeout.
    #[error("no acknowledgement for sequence {sequence} within the timeout")]
    AckTimeout {
        /// The point's sequence.
        sequence: i32,
    },
    /// The controller answered FAILURE (on FANUC: a point out of range; it disconnects next).
    #[error("controller rejected sequence {sequence} (FAILURE)")]
    Rejected {
        /// The echoed sequence.
        sequence: i32,
    },
    /// A reply that answers nothing in flight, or is not a JOINT_POSITION SERVICE_REPLY.
    #[error("unexpected reply: msg_type {msg_type}, sequence {sequence}")]
    UnexpectedReply {
        /// Its message type.
        msg_type: i32,
        /// Its sequence (0 when it has none).
        sequence: i32,
    },
    /// The state connection delivered nothing for longer than the state timeout (a half-open
    /// socket after ABORT ALL or a cable unplug); it is dropped and reconnected.
    #[error("state connection silent for longer than the timeout")]
    StateSilent,
}

impl LinkError {
    /// The kind the session's resumption, the telemetry and the summary report.
    pub fn kind(&self) -> LinkFaultKind {
        match self {
            Self::ConnectFailed { .. } => LinkFaultKind::ConnectRefused,
            Self::Disconnected { .. } => LinkFaultKind::Dropped,
            Self::Decode { .. } | Self::UnexpectedReply { .. } => LinkFaultKind::GarbledFrame,
            Self::AckTimeout { .. } => LinkFaultKind::AckTimeout,
            Self::Rejected { .. } => LinkFaultKind::ControllerFailure,
            Self::StateSilent => LinkFaultKind::StaleState,
        }
    }
}

/// Counters of the link since the client started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Trajectory points sent (not counting STOP).
    pub points_sent: u64,
    /// SUCCESS replies matched to a request.
    pub acks: u64,
    /// FAILURE replies.
    pub failures: u64,
    /// Acknowledgements that did not come in time.
    pub ack_timeouts: u64,
    /// STOP_TRAJECTORY requests sent.
    pub stops_sent: u64,
    /// Setpoints replaced by a newer one before they were sent (one point in flight).
    pub setpoints_replaced: u64,
    /// Setpoints discarded unsent: stale, or handed over while faulted or disconnected.
    pub setpoints_dropped: u64,
    /// Setpoints clamped into the joint limits before sending.
    pub setpoints_clamped: u64,
    /// Successful connects of the motion connection.
    pub motion_connects: u64,
    /// Successful connects of the state connection.
    pub state_connects: u64,
    /// JOINT_POSITION / JOINT_FEEDBACK state messages received.
    pub state_messages: u64,
    /// STATUS messages received.
    pub status_messages: u64,
    /// Frames that did not decode (either connection).
    pub decode_errors: u64,
    /// Faults the motion link latched (each needs a clear before streaming resumes).
    pub faults_latched: u64,
}

/// The health of the link at one instant. `Copy`, fixed size: telemetry can embed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkHealth {
    /// The motion connection is up.
    pub motion_connected: bool,
    /// The state connection is up.
    pub state_connected: bool,
    /// Time since the last robot state arrived, `None` before the first.
    pub state_age: Option<Duration>,
    /// Sequence of the point sent and not yet acknowledged.
    pub point_in_flight: Option<i32>,
    /// The latched motion fault: while set, no setpoint is streamed (they are counted as
    /// dropped) until [`FanucClient::clear_fault`](super::client::FanucClient::clear_fault).
    pub fault: Option<LinkError>,
    /// The most recent error on either connection, latched or not.
    pub last_error: Option<LinkError>,
    /// The id of the newest hold point ([`MotionLink::set_hold_point`]) the controller
    /// acknowledged.
    ///
    /// [`MotionLink::set_hold_point`]: super::motion_link::MotionLink::set_hold_point
    pub hold_acked: Option<u64>,
    /// Counters.
    pub counters: LinkCounters,
}
