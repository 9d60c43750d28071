//! The simple_message types FANUC's KAREL driver speaks, as plain data (no bytes here; see
//! [`codec`](super::codec)).
//!
//! Joint arrays are the wire's 10 × f32 in the controller's convention (FANUC J3 measured
//! against the horizontal); [`joints`](super::joints) converts them to the URDF convention.

/// Joint slots in every simple_message joint array (`JointData::MAX_NUM_JOINTS`); unused
/// slots are 0.0.
pub const MAX_JOINTS: usize = 10;

/// A joint array as it is on the wire: rad, controller convention, 10 slots.
pub type WireJoints = [f32; MAX_JOINTS];

/// Message type ids (the `msg_type` header field, REP-I0004).
pub mod msg_type {
    /// PING: not handled by the KAREL driver (it would desynchronise port 11000).
    pub const PING: i32 = 1;
    /// JOINT_POSITION: the state topic, and the body of every reply on the motion port.
    pub const JOINT_POSITION: i32 = 10;
    /// JOINT_TRAJ_PT: one streamed point, the only request `ros_relay` parses.
    pub const JOINT_TRAJ_PT: i32 = 11;
    /// STATUS (ROBOT_STATUS): the status topic.
    pub const STATUS: i32 = 13;
    /// JOINT_TRAJ_PT_FULL (Motoman; decoded for completeness).
    pub const JOINT_TRAJ_PT_FULL: i32 = 14;
    /// JOINT_FEEDBACK (Motoman; decoded for completeness).
    pub const JOINT_FEEDBACK: i32 = 15;
}

/// Special JOINT_TRAJ_PT sequence values (`SpecialSeqValues`, KAREL `RI_SEQ_*`).
pub mod special_seq {
    /// START_TRAJECTORY_DOWNLOAD: ignored by `ros_relay`, no reply.
    pub const START_TRAJECTORY_DOWNLOAD: i32 = -1;
    /// START_TRAJECTORY_STREAMING: ignored by `ros_relay`, no reply.
    pub const START_TRAJECTORY_STREAMING: i32 = -2;
    /// END_TRAJECTORY: ignored by `ros_relay`, no reply.
    pub const END_TRAJECTORY: i32 = -3;
    /// STOP_TRAJECTORY: cancels the current motion, then acknowledged.
    pub const STOP_TRAJECTORY: i32 = -4;
}

/// The reply code of a SERVICE_REPLY.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ReplyCode {
    /// 1: the request was accepted.
    Success,
    /// 2: the request failed (on FANUC: a point out of range, followed by a disconnect).
    Failure,
}

/// The communication type, with the reply code where the header carries one. Invalid header
/// combinations (`validateMessage` rejects them) cannot be represented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommType {
    /// 1: a topic (reply code 0).
    Topic,
    /// 2: a service request (reply code 0).
    ServiceRequest,
    /// 3: a service reply with its code.
    ServiceReply(ReplyCode),
}

/// A simple_message tri-state (int32): −1 unknown, 0 false, 1 true.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum TriState {
    /// −1: not known.
    #[default]
    Unknown,
    /// 0: false / off / disabled / low.
    False,
    /// 1: true / on / enabled / high.
    True,
}

impl TriState {
    /// The wire value.
    pub fn to_wire(self) -> i32 {
        match self {
            TriState::Unknown => -1,
            TriState::False => 0,
            TriState::True => 1,
        }
    }

    /// The tri-state of a wire value, `None` for values outside {−1, 0, 1}.
    pub fn from_wire(v: i32) -> Option<Self> {
        match v {
            -1 => Some(TriState::Unknown),
            0 => Some(TriState::False),
            1 => Some(TriState::True),
            _ => None,
        }
    }

    /// `Some(bool)` when known.
    pub fn known(self) -> Option<bool> {
        match self {
            TriState::Unknown => None,
            TriState::False => Some(false),
            TriState::True => Some(true),
        }
    }
}

impl From<bool> for TriState {
    fn from(b: bool) -> Self {
        if b { TriState::True } else { TriState::False }
    }
}

/// The controller mode of a STATUS message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RobotMode {
    /// −1: not known.
    #[default]
    Unknown,
    /// 1: manual (T1/T2).
    Manual,
    /// 2: automatic.
    Auto,
}

impl RobotMode {
    /// The wire value.
    pub fn to_wire(self) -> i32 {
        match self {
            RobotMode::Unknown => -1,
            RobotMode::Manual => 1,
            RobotMode::Auto => 2,
        }
    }

    /// The mode of a wire value, `None` for values outside {−1, 1, 2}.
    pub fn from_wire(v: i32) -> Option<Self> {
        match v {
            -1 => Some(RobotMode::Unknown),
            1 => Some(RobotMode::Manual),
            2 => Some(RobotMode::Auto),
            _ => None,
        }
    }
}

/// JOINT_POSITION (10): 60 bytes on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointPosition {
    /// 0 on the state topic; the echoed request sequence in a reply.
    pub sequence: i32,
    /// Joint positions, rad, controller convention.
    pub joints: WireJoints,
}

/// JOINT_TRAJ_PT (11): 68 bytes on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTrajPt {
    /// 0..N-1, or one of [`special_seq`].
    pub sequence: i32,
    /// Target joint positions, rad, controller convention.
    pub joints: WireJoints,
    /// A fraction (0, 1] of the maximum joint speed (ignored by `ros_relay`).
    pub velocity: f32,
    /// Segment duration, s (ignored by `ros_relay`).
    pub duration: f32,
}

/// STATUS (13): 44 bytes on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RobotStatus {
    /// Servo power on (`$SERVO_READY`).
    pub drives_powered: TriState,
    /// An emergency stop is active (operator panel, teach pendant or external).
    pub e_stopped: TriState,
    /// The latest vendor alarm code, 0 when none.
    pub error_code: i32,
    /// The controller's fault LED.
    pub in_error: TriState,
    /// The arm is moving (`$ROB_MOVE`).
    pub in_motion: TriState,
    /// AUTO or MANUAL.
    pub mode: RobotMode,
    /// The controller would execute motion now.
    pub motion_possible: TriState,
}

/// `valid_fields` bits of JOINT_TRAJ_PT_FULL and JOINT_FEEDBACK.
pub mod valid_fields {
    /// `time` is valid.
    pub const TIME: u32 = 0x01;
    /// `positions` is valid.
    pub const POSITION: u32 = 0x02;
    /// `velocities` is valid.
    pub const VELOCITY: u32 = 0x04;
    /// `accelerations` is valid.
    pub const ACCELERATION: u32 = 0x08;
}

/// JOINT_TRAJ_PT_FULL (14): 152 bytes on the wire. Not used by FANUC.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTrajPtFull {
    /// Robot (motion group) index.
    pub robot_id: i32,
    /// Point sequence.
    pub sequence: i32,
    /// Which fields are valid, [`valid_fields`] bits.
    pub valid_fields: u32,
    /// Time from start, s.
    pub time: f32,
    /// Positions, rad.
    pub positions: WireJoints,
    /// Velocities, rad/s.
    pub velocities: WireJoints,
    /// Accelerations, rad/s².
    pub accelerations: WireJoints,
}

/// JOINT_FEEDBACK (15): 148 bytes on the wire. Not used by FANUC.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointFeedback {
    /// Robot (motion group) index.
    pub robot_id: i32,
    /// Which fields are valid, [`valid_fields`] bits.
    pub valid_fields: u32,
    /// Controller time stamp, s.
    pub time: f32,
    /// Positions, rad.
    pub positions: WireJoints,
    /// Velocities, rad/s.
    pub velocities: WireJoints,
    /// Accelerations, rad/s².
    pub accelerations: WireJoints,
}

/// A message body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Body {
    /// PING (1), empty body (a 40-byte zero body is accepted on decode).
    Ping,
    /// JOINT_POSITION (10).
    JointPosition(JointPosition),
    /// JOINT_TRAJ_PT (11).
    JointTrajPt(JointTrajPt),
    /// STATUS (13).
    Status(RobotStatus),
    /// JOINT_TRAJ_PT_FULL (14).
    JointTrajPtFull(JointTrajPtFull),
    /// JOINT_FEEDBACK (15).
    JointFeedback(JointFeedback),
}

impl Body {
    /// The `msg_type` id.
    pub fn msg_type(&self) -> i32 {
        match self {
            Body::Ping => msg_type::PING,
            Body::JointPosition(_) => msg_type::JOINT_POSITION,
            Body::JointTrajPt(_) => msg_type::JOINT_TRAJ_PT,
            Body::Status(_) => msg_type::STATUS,
            Body::JointTrajPtFull(_) => msg_type::JOINT_TRAJ_PT_FULL,
            Body::JointFeedback(_) => msg_type::JOINT_FEEDBACK,
        }
    }
}

/// One whole simple_message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Message {
    /// Topic, request or reply (with code).
    pub comm: CommType,
    /// The body.
    pub body: Body,
}

impl Message {
    /// A JOINT_TRAJ_PT service request, as streamed on the motion port.
    pub fn trajectory_point(point: JointTrajPt) -> Self {
        Self {
            comm: CommType::ServiceRequest,
            body: Body::JointTrajPt(point),
        }
    }

    /// STOP_TRAJECTORY as industrial_robot_client sends it: seq −4, everything else 0.
    pub fn stop_trajectory() -> Self {
        Self::trajectory_point(JointTrajPt {
            sequence: special_seq::STOP_TRAJECTORY,
            ..JointTrajPt::default()
        })
    }

    /// The reply `ros_relay` sends: JOINT_POSITION, SERVICE_REPLY, sequence echoed, joints 0.
    pub fn relay_reply(sequence: i32, code: ReplyCode) -> Self {
        Self {
            comm: CommType::ServiceReply(code),
            body: Body::JointPosition(JointPosition {
                sequence,
                joints: [0.0; MAX_JOINTS],
            }),
        }
    }
}
