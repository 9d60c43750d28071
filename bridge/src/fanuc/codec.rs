//! simple_message bytes ↔ [`Message`]: framing, header validation and body layouts, in the
//! big-endian order FANUC speaks (little-endian by option).
//!
//! Decoding takes hostile input. The `length` field is bounded by [`MAX_LENGTH`]; a short
//! buffer gives [`DecodeError::Truncated`] (a stream reader waits for more); every other
//! error names the byte offset (from the start of the packet, length prefix included) and the
//! field. Nothing here panics or allocates on decode, whatever the bytes.

use super::message::{
    Body, CommType, JointFeedback, JointPosition, JointTrajPt, JointTrajPtFull, MAX_JOINTS,
    Message, ReplyCode, RobotMode, RobotStatus, TriState, WireJoints, msg_type,
};

/// The largest accepted `length` field (bytes after the prefix). simple_message has no
/// maximum; the C++ library's socket buffer is 1024 bytes and the largest known body
/// (JOINT_TRAJ_PT_FULL) gives 148, so 1024 keeps every real message and bounds the buffer.
pub const MAX_LENGTH: usize = 1024;

/// Bytes of the length prefix plus the header (`length, msg_type, comm_type, reply_code`).
pub const HEADER_LEN: usize = 16;

/// The largest packet on the wire, prefix included.
pub const MAX_PACKET: usize = 4 + MAX_LENGTH;

/// Byte order of every int32 and float32 on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ByteOrder {
    /// Network order: what FANUC controllers speak (`use_bswap:=true`).
    #[default]
    BigEndian,
    /// x86 order without swapping (some non-FANUC servers).
    LittleEndian,
}

/// A decode failure. Offsets count from the first byte of the length prefix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The buffer ends before the packet does; `needed` bytes in all are required.
    #[error("truncated: {available} bytes, the packet needs {needed}")]
    Truncated {
        /// Bytes available.
        available: usize,
        /// Bytes the packet needs (just the prefix/header when the length is not read yet).
        needed: usize,
    },
    /// The length field at offset 0 is below the header size or above [`MAX_LENGTH`].
    #[error("length field {length} at offset 0 is outside 12..={max}")]
    LengthOutOfRange {
        /// The value read.
        length: i64,
        /// [`MAX_LENGTH`].
        max: usize,
    },
    /// A header or enumeration field has a value the protocol forbids.
    #[error("field `{field}` at offset {offset} has invalid value {value}")]
    InvalidField {
        /// Byte offset of the field.
        offset: usize,
        /// Field name.
        field: &'static str,
        /// The value read.
        value: i32,
    },
    /// A message type this codec does not know (the frame boundary is still valid).
    #[error("unknown msg_type {msg_type} at offset 4")]
    UnknownMessageType {
        /// The value read.
        msg_type: i32,
    },
    /// The body is not the size its message type has.
    #[error("msg_type {msg_type}: body of {found} bytes at offset 16, expected {expected}")]
    BodySize {
        /// The message type.
        msg_type: i32,
        /// Body bytes in the frame.
        found: usize,
        /// Body bytes the type has.
        expected: usize,
    },
    /// A float field is NaN or infinite.
    #[error("field `{field}` at offset {offset} is not finite")]
    NotFinite {
        /// Byte offset of the float.
        offset: usize,
        /// Field name.
        field: &'static str,
    },
}

impl DecodeError {
    /// Whether more bytes could complete the packet (a stream reader should wait).
    pub fn is_truncated(&self) -> bool {
        matches!(self, DecodeError::Truncated { .. })
    }
}

/// An encode failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("output buffer of {available} bytes, the packet needs {needed}")]
pub struct BufferTooSmall {
    /// Bytes available.
    pub available: usize,
    /// Bytes needed.
    pub needed: usize,
}

const JOINTS_BYTES: usize = 4 * MAX_JOINTS;

/// Body size of each message type (bytes after the header).
fn body_len(body: &Body) -> usize {
    match body {
        Body::Ping => 0,
        Body::JointPosition(_) => 4 + JOINTS_BYTES,
        Body::JointTrajPt(_) => 4 + JOINTS_BYTES + 8,
        Body::Status(_) => 28,
        Body::JointTrajPtFull(_) => 16 + 3 * JOINTS_BYTES,
        Body::JointFeedback(_) => 12 + 3 * JOINTS_BYTES,
    }
}

/// The packet size of `msg` on the wire, prefix included.
pub fn encoded_len(msg: &Message) -> usize {
    HEADER_LEN + body_len(&msg.body)
}

struct Writer<'a> {
    out: &'a mut [u8],
    pos: usize,
    order: ByteOrder,
}

impl Writer<'_> {
    fn u32(&mut self, v: u32) {
        let b = match self.order {
            ByteOrder::BigEndian => v.to_be_bytes(),
            ByteOrder::LittleEndian => v.to_le_bytes(),
        };
        self.out[self.pos..self.pos + 4].copy_from_slice(&b);
        self.pos += 4;
    }
    fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    fn joints(&mut self, j: &WireJoints) {
        for v in j {
            self.f32(*v);
        }
    }
}

/// Encodes `msg` into the front of `out`, returning the packet size. Never allocates.
pub fn encode(msg: &Message, order: ByteOrder, out: &mut [u8]) -> Result<usize, BufferTooSmall> {
    let needed = encoded_len(msg);
    if out.len() < needed {
        return Err(BufferTooSmall {
            available: out.len(),
            needed,
        });
    }
    let mut w = Writer { out, pos: 0, order };
    w.i32((needed - 4) as i32);
    w.i32(msg.body.msg_type());
    let (comm, reply) = match msg.comm {
        CommType::Topic => (1, 0),
        CommType::ServiceRequest => (2, 0),
        CommType::ServiceReply(ReplyCode::Success) => (3, 1),
        CommType::ServiceReply(ReplyCode::Failure) => (3, 2),
    };
    w.i32(comm);
    w.i32(reply);
    match &msg.body {
        Body::Ping => {}
        Body::JointPosition(p) => {
            w.i32(p.sequence);
            w.joints(&p.joints);
        }
        Body::JointTrajPt(p) => {
            w.i32(p.sequence);
            w.joints(&p.joints);
            w.f32(p.velocity);
            w.f32(p.duration);
        }
        Body::Status(s) => {
            w.i32(s.drives_powered.to_wire());
            w.i32(s.e_stopped.to_wire());
            w.i32(s.error_code);
            w.i32(s.in_error.to_wire());
            w.i32(s.in_motion.to_wire());
            w.i32(s.mode.to_wire());
            w.i32(s.motion_possible.to_wire());
        }
        Body::JointTrajPtFull(p) => {
            w.i32(p.robot_id);
            w.i32(p.sequence);
            w.u32(p.valid_fields);
            w.f32(p.time);
            w.joints(&p.positions);
            w.joints(&p.velocities);
            w.joints(&p.accelerations);
        }
        Body::JointFeedback(p) => {
            w.i32(p.robot_id);
            w.u32(p.valid_fields);
            w.f32(p.time);
            w.joints(&p.positions);
            w.joints(&p.velocities);
            w.joints(&p.accelerations);
        }
    }
    debug_assert_eq!(w.pos, needed);
    Ok(needed)
}

/// Encodes `msg` into a new vector (for tests and tools; the links use [`encode`]).
pub fn encode_to_vec(msg: &Message, order: ByteOrder) -> Vec<u8> {
    let mut out = vec![0; encoded_len(msg)];
    let n = encode(msg, order, &mut out).expect("sized by encoded_len");
    out.truncate(n);
    out
}

/// Reads one raw int32 at `offset` of `buf` (which must hold it).
pub fn read_i32(buf: &[u8], offset: usize, order: ByteOrder) -> i32 {
    let b: [u8; 4] = [
        buf[offset],
        buf[offset + 1],
        buf[offset + 2],
        buf[offset + 3],
    ];
    match order {
        ByteOrder::BigEndian => i32::from_be_bytes(b),
        ByteOrder::LittleEndian => i32::from_le_bytes(b),
    }
}

/// The size of the packet at the front of `buf`, prefix included, from its length field
/// alone: the frame boundary. [`DecodeError::Truncated`] until 4 bytes are there.
pub fn frame_len(buf: &[u8], order: ByteOrder) -> Result<usize, DecodeError> {
    if buf.len() < 4 {
        return Err(DecodeError::Truncated {
            available: buf.len(),
            needed: 4,
        });
    }
    let length = read_i32(buf, 0, order);
    if length < 12 || length as usize > MAX_LENGTH {
        return Err(DecodeError::LengthOutOfRange {
            length: length.into(),
            max: MAX_LENGTH,
        });
    }
    Ok(4 + length as usize)
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    order: ByteOrder,
}

impl Reader<'_> {
    fn i32(&mut self) -> i32 {
        let v = read_i32(self.buf, self.pos, self.order);
        self.pos += 4;
        v
    }
    fn f32(&mut self, field: &'static str) -> Result<f32, DecodeError> {
        let offset = self.pos;
        let v = f32::from_bits(self.i32() as u32);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(DecodeError::NotFinite { offset, field })
        }
    }
    fn joints(&mut self, field: &'static str) -> Result<WireJoints, DecodeError> {
        let mut j = [0.0; MAX_JOINTS];
        for v in &mut j {
            *v = self.f32(field)?;
        }
        Ok(j)
    }
    fn tri(&mut self, field: &'static str) -> Result<TriState, DecodeError> {
        let offset = self.pos;
        let value = self.i32();
        TriState::from_wire(value).ok_or(DecodeError::InvalidField {
            offset,
            field,
            value,
        })
    }
}

/// Decodes the packet at the front of `buf`, returning it and its size (the bytes to consume).
///
/// Applies the rules of the C++ library's `validateMessage` (no msg_type 0 or comm_type 0, a
/// reply code only on replies and always on replies) and the exact body size of each type.
pub fn decode(buf: &[u8], order: ByteOrder) -> Result<(Message, usize), DecodeError> {
    let size = frame_len(buf, order)?;
    if buf.len() < size {
        return Err(DecodeError::Truncated {
            available: buf.len(),
            needed: size,
        });
    }
    let frame = &buf[..size];
    let mut r = Reader {
        buf: frame,
        pos: 4,
        order,
    };
    let kind = r.i32();
    let comm = r.i32();
    let reply = r.i32();
    let invalid = |offset, field, value| DecodeError::InvalidField {
        offset,
        field,
        value,
    };
    let comm = match (comm, reply) {
        (1, 0) => CommType::Topic,
        (2, 0) => CommType::ServiceRequest,
        (3, 1) => CommType::ServiceReply(ReplyCode::Success),
        (3, 2) => CommType::ServiceReply(ReplyCode::Failure),
        (1..=3, _) => return Err(invalid(12, "reply_code", reply)),
        _ => return Err(invalid(8, "comm_type", comm)),
    };
    let found = size - HEADER_LEN;
    let expect = |expected: usize| {
        if found == expected {
            Ok(())
        } else {
            Err(DecodeError::BodySize {
                msg_type: kind,
                found,
                expected,
            })
        }
    };
    let body = match kind {
        msg_type::PING => {
            // The C++ library sends an empty body, the draft REP ten zero ints: accept both.
            if found != 0 && found != JOINTS_BYTES {
                expect(0)?;
            }
            Body::Ping
        }
        msg_type::JOINT_POSITION => {
            expect(4 + JOINTS_BYTES)?;
            Body::JointPosition(JointPosition {
                sequence: r.i32(),
                joints: r.joints("joints")?,
            })
        }
        msg_type::JOINT_TRAJ_PT => {
            expect(4 + JOINTS_BYTES + 8)?;
            Body::JointTrajPt(JointTrajPt {
                sequence: r.i32(),
                joints: r.joints("joints")?,
                velocity: r.f32("velocity")?,
                duration: r.f32("duration")?,
            })
        }
        msg_type::STATUS => {
            expect(28)?;
            let drives_powered = r.tri("drives_powered")?;
            let e_stopped = r.tri("e_stopped")?;
            let error_code = r.i32();
            let in_error = r.tri("in_error")?;
            let in_motion = r.tri("in_motion")?;
            let offset = r.pos;
            let value = r.i32();
            let mode = RobotMode::from_wire(value).ok_or(invalid(offset, "mode", value))?;
            let motion_possible = r.tri("motion_possible")?;
            Body::Status(RobotStatus {
                drives_powered,
                e_stopped,
                error_code,
                in_error,
                in_motion,
                mode,
                motion_possible,
            })
        }
        msg_type::JOINT_TRAJ_PT_FULL => {
            expect(16 + 3 * JOINTS_BYTES)?;
            Body::JointTrajPtFull(JointTrajPtFull {
                robot_id: r.i32(),
                sequence: r.i32(),
                valid_fields: r.i32() as u32,
                time: r.f32("time")?,
                positions: r.joints("positions")?,
                velocities: r.joints("velocities")?,
                accelerations: r.joints("accelerations")?,
            })
        }
        msg_type::JOINT_FEEDBACK => {
            expect(12 + 3 * JOINTS_BYTES)?;
            Body::JointFeedback(JointFeedback {
                robot_id: r.i32(),
                valid_fields: r.i32() as u32,
                time: r.f32("time")?,
                positions: r.joints("positions")?,
                velocities: r.joints("velocities")?,
                accelerations: r.joints("accelerations")?,
            })
        }
        0 => return Err(invalid(4, "msg_type", 0)),
        other => return Err(DecodeError::UnknownMessageType { msg_type: other }),
    };
    Ok((Message { comm, body }, size))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fanuc::message::special_seq;
    use proptest::prelude::*;

    /// Hex words as the notes print them (spaces and newlines ignored).
    fn hex(s: &str) -> Vec<u8> {
        let digits: String = s.chars().filter(|c| c.is_ascii_hexdigit()).collect();
        (0..digits.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&digits[i..i + 2], 16).unwrap())
            .collect()
    }

    const TRAJ_PT: &str = "00000040 0000000B 00000002 00000000 00000001
        80000000 3EA7CDE8 BF5D9E57 C0490FDB 3F34815F C0490FDB 00000000 00000000 00000000 00000000
        3DCCCCCD 40A00000";
    const STOP: &str = "00000040 0000000B 00000002 00000000 FFFFFFFC
        00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000
        00000000 00000000";
    const STATUS: &str = "00000028 0000000D 00000001 00000000 00000001 FFFFFFFF 00000000 00000000
        00000000 00000002 00000001";
    const JOINT_POSITION: &str = "00000038 0000000A 00000001 00000000 00000000
        B81AD9FA B6836312 B7C043F5 B8B81516 B865D055 B8B6365E 00000000 00000000 00000000 00000000";
    const ACK_SEQ1: &str = "00000038 0000000A 00000003 00000001 00000001
        00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000";

    #[test]
    fn golden_joint_traj_pt() {
        let bytes = hex(TRAJ_PT);
        assert_eq!(bytes.len(), 68);
        let (msg, n) = decode(&bytes, ByteOrder::BigEndian).unwrap();
        assert_eq!(n, 68);
        let Body::JointTrajPt(p) = msg.body else {
            panic!("{msg:?}")
        };
        assert_eq!(msg.comm, CommType::ServiceRequest);
        assert_eq!(p.sequence, 1);
        assert_eq!(p.joints[0].to_bits(), 0x8000_0000); // -0.0
        // The notes print 7 significant digits; the re-encode below checks the bits.
        #[allow(clippy::approx_constant)]
        let printed: [f32; 6] = [
            -0.0,
            0.3277428,
            -0.8656973,
            -3.141_592_7,
            0.705_099,
            -3.141_592_7,
        ];
        for (got, want) in p.joints.iter().zip(printed) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        assert_eq!(p.joints[3], -std::f32::consts::PI);
        assert_eq!(&p.joints[6..], &[0.0; 4]);
        assert_eq!((p.velocity, p.duration), (0.1, 5.0));
        assert_eq!(encode_to_vec(&msg, ByteOrder::BigEndian), bytes);
    }

    #[test]
    fn golden_stop_is_what_the_constructor_builds() {
        assert_eq!(
            encode_to_vec(&Message::stop_trajectory(), ByteOrder::BigEndian),
            hex(STOP)
        );
        let (msg, _) = decode(&hex(STOP), ByteOrder::BigEndian).unwrap();
        let Body::JointTrajPt(p) = msg.body else {
            panic!()
        };
        assert_eq!(p.sequence, special_seq::STOP_TRAJECTORY);
    }

    #[test]
    fn golden_status() {
        let (msg, n) = decode(&hex(STATUS), ByteOrder::BigEndian).unwrap();
        assert_eq!(n, 44);
        let expected = RobotStatus {
            drives_powered: TriState::True,
            e_stopped: TriState::Unknown,
            error_code: 0,
            in_error: TriState::False,
            in_motion: TriState::False,
            mode: RobotMode::Auto,
            motion_possible: TriState::True,
        };
        assert_eq!(
            msg,
            Message {
                comm: CommType::Topic,
                body: Body::Status(expected)
            }
        );
        assert_eq!(encode_to_vec(&msg, ByteOrder::BigEndian), hex(STATUS));
    }

    #[test]
    fn golden_joint_position_and_reply() {
        let (msg, n) = decode(&hex(JOINT_POSITION), ByteOrder::BigEndian).unwrap();
        assert_eq!(n, 60);
        let Body::JointPosition(p) = msg.body else {
            panic!()
        };
        assert_eq!(msg.comm, CommType::Topic);
        assert_eq!(p.joints[0].to_bits(), 0xB81A_D9FA);
        assert!(p.joints[..6].iter().all(|j| j.abs() < 1e-3 && *j < 0.0));
        assert_eq!(
            encode_to_vec(&msg, ByteOrder::BigEndian),
            hex(JOINT_POSITION)
        );
        let ack = Message::relay_reply(1, ReplyCode::Success);
        assert_eq!(encode_to_vec(&ack, ByteOrder::BigEndian), hex(ACK_SEQ1));
        let mut nack = hex(ACK_SEQ1);
        nack[15] = 2;
        assert_eq!(
            encode_to_vec(
                &Message::relay_reply(1, ReplyCode::Failure),
                ByteOrder::BigEndian
            ),
            nack
        );
    }

    #[test]
    fn little_endian_is_every_word_swapped() {
        let be = hex(TRAJ_PT);
        let (msg, _) = decode(&be, ByteOrder::BigEndian).unwrap();
        let le = encode_to_vec(&msg, ByteOrder::LittleEndian);
        let swapped: Vec<u8> = be.chunks(4).flat_map(|w| w.iter().rev().copied()).collect();
        assert_eq!(le, swapped);
        assert_eq!(decode(&le, ByteOrder::LittleEndian).unwrap().0, msg);
    }

    #[test]
    fn ping_accepts_both_body_forms() {
        let empty = hex("0000000C 00000001 00000001 00000000");
        assert_eq!(
            decode(&empty, ByteOrder::BigEndian).unwrap().0.body,
            Body::Ping
        );
        let mut padded = hex("00000034 00000001 00000001 00000000");
        padded.extend([0; 40]);
        assert_eq!(decode(&padded, ByteOrder::BigEndian).unwrap().1, 56);
    }

    #[test]
    fn hostile_lengths_and_headers_give_typed_errors() {
        let order = ByteOrder::BigEndian;
        assert_eq!(
            decode(&hex("7FFFFFFF 0000000A"), order),
            Err(DecodeError::LengthOutOfRange {
                length: i32::MAX as i64,
                max: MAX_LENGTH
            })
        );
        assert!(matches!(
            decode(&hex("FFFFFFF0"), order),
            Err(DecodeError::LengthOutOfRange { length: -16, .. })
        ));
        assert!(matches!(
            decode(&hex("00000008"), order),
            Err(DecodeError::LengthOutOfRange { length: 8, .. })
        ));
        let good = hex(TRAJ_PT);
        for cut in 0..good.len() {
            assert!(
                decode(&good[..cut], order).unwrap_err().is_truncated(),
                "cut {cut}"
            );
        }
        let mut bad = good.clone();
        bad[7] = 0; // msg_type 0
        assert_eq!(
            decode(&bad, order),
            Err(DecodeError::InvalidField {
                offset: 4,
                field: "msg_type",
                value: 0
            })
        );
        let mut bad = good.clone();
        bad[11] = 0; // comm_type 0
        assert!(matches!(
            decode(&bad, order),
            Err(DecodeError::InvalidField { offset: 8, .. })
        ));
        let mut bad = good.clone();
        bad[15] = 1; // reply code on a request
        assert!(matches!(
            decode(&bad, order),
            Err(DecodeError::InvalidField { offset: 12, .. })
        ));
        let mut bad = hex(ACK_SEQ1);
        bad[15] = 0; // reply without a code
        assert!(matches!(
            decode(&bad, order),
            Err(DecodeError::InvalidField { offset: 12, .. })
        ));
        let mut bad = hex(STATUS);
        bad[39] = 7; // mode 7
        assert_eq!(
            decode(&bad, order),
            Err(DecodeError::InvalidField {
                offset: 36,
                field: "mode",
                value: 7
            })
        );
        let mut bad = good.clone();
        bad[24..28].copy_from_slice(&f32::NAN.to_be_bytes());
        assert_eq!(
            decode(&bad, order),
            Err(DecodeError::NotFinite {
                offset: 24,
                field: "joints"
            })
        );
        // A JOINT_TRAJ_PT with a JOINT_POSITION-sized body (the 8-byte desync of fanuc#354).
        let mut short = good[..60].to_vec();
        short[3] = 56;
        assert_eq!(
            decode(&short, order),
            Err(DecodeError::BodySize {
                msg_type: 11,
                found: 44,
                expected: 52
            })
        );
        let mut unknown = hex(STATUS);
        unknown[7] = 99;
        assert_eq!(
            decode(&unknown, order),
            Err(DecodeError::UnknownMessageType { msg_type: 99 })
        );
        assert_eq!(frame_len(&unknown, order), Ok(44));
    }

    fn finite() -> impl Strategy<Value = f32> {
        prop::num::f32::NORMAL | prop::num::f32::ZERO | prop::num::f32::SUBNORMAL
    }

    fn joints() -> impl Strategy<Value = WireJoints> {
        prop::array::uniform10(finite())
    }

    fn tri() -> impl Strategy<Value = TriState> {
        prop_oneof![
            Just(TriState::Unknown),
            Just(TriState::False),
            Just(TriState::True)
        ]
    }

    fn body() -> impl Strategy<Value = Body> {
        prop_oneof![
            Just(Body::Ping),
            (any::<i32>(), joints()).prop_map(|(sequence, joints)| Body::JointPosition(
                JointPosition { sequence, joints }
            )),
            (any::<i32>(), joints(), finite(), finite()).prop_map(
                |(sequence, joints, velocity, duration)| Body::JointTrajPt(JointTrajPt {
                    sequence,
                    joints,
                    velocity,
                    duration
                })
            ),
            (tri(), tri(), any::<i32>(), tri(), tri(), 0..3usize, tri()).prop_map(
                |(d, e, code, err, mot, mode, poss)| Body::Status(RobotStatus {
                    drives_powered: d,
                    e_stopped: e,
                    error_code: code,
                    in_error: err,
                    in_motion: mot,
                    mode: [RobotMode::Unknown, RobotMode::Manual, RobotMode::Auto][mode],
                    motion_possible: poss,
                })
            ),
            (
                any::<i32>(),
                any::<i32>(),
                any::<u32>(),
                finite(),
                joints(),
                joints(),
                joints()
            )
                .prop_map(|(robot_id, sequence, valid_fields, time, p, v, a)| {
                    Body::JointTrajPtFull(JointTrajPtFull {
                        robot_id,
                        sequence,
                        valid_fields,
                        time,
                        positions: p,
                        velocities: v,
                        accelerations: a,
                    })
                }),
            (
                any::<i32>(),
                any::<u32>(),
                finite(),
                joints(),
                joints(),
                joints()
            )
                .prop_map(|(robot_id, valid_fields, time, p, v, a)| {
                    Body::JointFeedback(JointFeedback {
                        robot_id,
                        valid_fields,
                        time,
                        positions: p,
                        velocities: v,
                        accelerations: a,
                    })
                }),
        ]
    }

    fn comm() -> impl Strategy<Value = CommType> {
        prop_oneof![
            Just(CommType::Topic),
            Just(CommType::ServiceRequest),
            Just(CommType::ServiceReply(ReplyCode::Success)),
            Just(CommType::ServiceReply(ReplyCode::Failure)),
        ]
    }

    proptest! {
        #[test]
        fn round_trip(comm in comm(), body in body(), le in any::<bool>()) {
            let order = if le { ByteOrder::LittleEndian } else { ByteOrder::BigEndian };
            let msg = Message { comm, body };
            let bytes = encode_to_vec(&msg, order);
            prop_assert_eq!(bytes.len(), encoded_len(&msg));
            let (back, n) = decode(&bytes, order).unwrap();
            prop_assert_eq!(n, bytes.len());
            // Compare bit patterns so -0.0 and 0.0 stay distinct.
            prop_assert_eq!(encode_to_vec(&back, order), bytes);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
            for order in [ByteOrder::BigEndian, ByteOrder::LittleEndian] {
                if let Ok((_, n)) = decode(&bytes, order) {
                    prop_assert!(n <= bytes.len());
                }
            }
        }
    }
}
