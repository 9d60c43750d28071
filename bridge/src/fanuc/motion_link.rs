//! The client side of the motion connection (`ros_relay`, TCP 11000) as a state machine:
//! no sockets, no clock; the transport passes `now` in and sends what
//! [`MotionLink::poll_transmit`] returns.
//!
//! **One point in flight.** A JOINT_TRAJ_PT is sent only when the previous one is
//! acknowledged, as industrial_robot_client streams. Setpoints handed over meanwhile wait in a
//! single slot where the newest replaces the older (counted in
//! [`LinkCounters::setpoints_replaced`]): the controller always gets the latest setpoint,
//! never a queue of stale ones. So when the control loop runs faster than acknowledgements
//! come, the latency from a setpoint to its execution is at most about two ack round trips
//! (the point in flight, then this one), and intermediate setpoints are skipped.
//!
//! Replies are checked (unlike industrial_robot_client, industrial_core#118): a reply must be
//! a JOINT_POSITION SERVICE_REPLY echoing the sequence in flight. FAILURE, an ack timeout, an
//! unexpected reply, undecodable bytes or a lost connection **latch a fault**: STOP_TRAJECTORY
//! is sent (on this connection if it is still usable, else first thing on the next one), the
//! connection is dropped, and no setpoint is streamed until [`MotionLink::clear_fault`]. After
//! a reconnect nothing from before is resent: the slot is emptied and sequences restart at 0.
//!
//! **Hold points.** The session resumes after a fault only once the controller has
//! acknowledged a point at the measured position ([`MotionLink::set_hold_point`], reported by
//! [`MotionLink::hold_acked`]): a TCP connect alone does not prove the controller takes points.

use std::time::{Duration, Instant};

use serocs_control::motion::{DOF, JointVector, MotionLimits};

use super::codec::DecodeError;
use super::health::{LinkCounters, LinkError, Port};
use super::joints::JointConversion;
use super::message::{Body, CommType, JointTrajPt, Message, ReplyCode, special_seq};

/// A joint setpoint from the control loop (URDF convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCommand {
    /// Joint positions, rad.
    pub positions: JointVector,
    /// Joint velocities, rad/s, if the loop has them (they set the `velocity` field).
    pub velocities: Option<JointVector>,
}

/// Settings of the motion connection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLinkConfig {
    /// How long a point may wait for its acknowledgement. `ros_relay` acks a point only after
    /// the previous one is latched, i.e. once the arm is into the blend zone of the move before:
    /// this must exceed the longest segment time at the controller's speed.
    pub ack_timeout: Duration,
    /// Setpoints older than this when they could be sent are discarded, not streamed.
    pub max_setpoint_age: Duration,
    /// J2/J3 coupling of the controller.
    pub conversion: JointConversion,
    /// Limits the setpoints are clamped into before sending (an out-of-range point makes the
    /// controller disconnect), and whose velocity limits scale the `velocity` field.
    pub limits: MotionLimits,
    /// `velocity` field when the setpoint has no velocities (industrial_robot_client's
    /// `default_vel_ratio_`).
    pub default_velocity: f32,
    /// `duration` field of the first point after a (re)connect or a stop (industrial_robot_client's
    /// `default_duration_`); later points carry the time since the previous point was handed over.
    pub first_point_duration: f32,
}

impl Default for MotionLinkConfig {
    fn default() -> Self {
        Self {
            ack_timeout: Duration::from_secs(2),
            max_setpoint_age: Duration::from_millis(500),
            conversion: JointConversion::default(),
            limits: MotionLimits::lrmate200id7l(),
            default_velocity: 0.1,
            first_point_duration: 10.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct InFlight {
    sequence: i32,
    sent_at: Instant,
    /// The hold point's id, when this point is one.
    hold: Option<u64>,
}

/// The motion connection state machine. See the [module documentation](self).
#[derive(Debug)]
pub struct MotionLink {
    config: MotionLinkConfig,
    connected: bool,
    ever_connected: bool,
    /// Requests sent and not yet answered, oldest first: a point, possibly followed by a STOP.
    awaiting: [Option<InFlight>; 2],
    slot: Option<(JointCommand, Instant)>,
    /// The slot's point is the hold point with this id.
    slot_hold: Option<u64>,
    hold_acked: Option<u64>,
    stop_pending: bool,
    drop_requested: bool,
    next_sequence: i32,
    last_sent_stamp: Option<Instant>,
    fault: Option<LinkError>,
    last_error: Option<LinkError>,
    counters: LinkCounters,
}

impl MotionLink {
    /// A disconnected link.
    pub fn new(config: MotionLinkConfig) -> Self {
        Self {
            config,
            connected: false,
            ever_connected: false,
            awaiting: [None; 2],
            slot: None,
            slot_hold: None,
            hold_acked: None,
            stop_pending: false,
            drop_requested: false,
            next_sequence: 0,
            last_sent_stamp: None,
            fault: None,
            last_error: None,
            counters: LinkCounters::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &MotionLinkConfig {
        &self.config
    }

    /// A connection is established.
    pub fn on_connected(&mut self, _now: Instant) {
        self.connected = true;
        self.ever_connected = true;
        self.awaiting = [None; 2];
        self.slot = None;
        self.drop_requested = false;
        self.next_sequence = 0;
        self.last_sent_stamp = None;
        self.counters.motion_connects += 1;
        if self.fault.is_some() {
            // Whatever the arm was doing when the link failed, stop it first.
            self.stop_pending = true;
        }
    }

    /// The connection is gone (closed by either side, or a socket error). Latches a fault
    /// unless the link asked for the drop itself or had never been up.
    pub fn on_disconnected(&mut self, _now: Instant, error: LinkError) {
        let was_connected = self.connected;
        self.connected = false;
        self.awaiting = [None; 2];
        if self.slot.take().is_some() {
            self.counters.setpoints_dropped += 1;
        }
        if was_connected && !self.drop_requested {
            self.latch(error);
        } else if !was_connected {
            self.last_error = Some(error);
        }
        self.drop_requested = false;
    }

    /// A connect attempt failed.
    pub fn on_connect_failed(&mut self, error: LinkError) {
        self.last_error = Some(error);
    }

    /// The newest setpoint; replaces one not yet sent. `now` is when the loop handed it over.
    pub fn set_command(&mut self, now: Instant, command: JointCommand) {
        if !self.connected || self.fault.is_some() {
            self.counters.setpoints_dropped += 1;
            return;
        }
        self.slot_hold = None;
        if self.slot.replace((command, now)).is_some() {
            self.counters.setpoints_replaced += 1;
        }
    }

    /// Clears the latched fault and streams a hold point at `q` (the measured joints, zero
    /// velocity), the session's resync after a fault; its acknowledgement is reported as
    /// [`hold_acked`](Self::hold_acked) = `id`. Dropped (and counted) while disconnected.
    pub fn set_hold_point(&mut self, now: Instant, q: JointVector, id: u64) {
        self.clear_fault();
        self.set_command(
            now,
            JointCommand {
                positions: q,
                velocities: Some(JointVector::zeros()),
            },
        );
        if self.slot.is_some() {
            self.slot_hold = Some(id);
        }
    }

    /// The id of the newest hold point the controller acknowledged.
    pub fn hold_acked(&self) -> Option<u64> {
        self.hold_acked
    }

    /// Stops the arm: STOP_TRAJECTORY is sent as soon as the connection allows, the unsent
    /// setpoint is dropped, and the next point starts a new trajectory.
    pub fn request_stop(&mut self) {
        self.stop_pending = true;
        if self.slot.take().is_some() {
            self.counters.setpoints_dropped += 1;
        }
        self.last_sent_stamp = None;
    }

    /// Clears the latched fault so streaming may resume. The cell calls this once it has seen
    /// the fault and its own state is consistent again.
    pub fn clear_fault(&mut self) {
        self.fault = None;
    }

    /// A whole message arrived on the motion connection.
    pub fn on_message(&mut self, _now: Instant, msg: &Message) {
        let (code, sequence) = match (msg.comm, &msg.body) {
            (CommType::ServiceReply(code), Body::JointPosition(p)) => (code, p.sequence),
            _ => {
                let sequence = match &msg.body {
                    Body::JointPosition(p) => p.sequence,
                    Body::JointTrajPt(p) => p.sequence,
                    _ => 0,
                };
                self.fail(LinkError::UnexpectedReply {
                    msg_type: msg.body.msg_type(),
                    sequence,
                });
                return;
            }
        };
        if code == ReplyCode::Failure {
            // ros_relay sends FAILURE after the SUCCESS it already sent for the same point,
            // then disconnects.
            self.counters.failures += 1;
            self.fail(LinkError::Rejected { sequence });
            return;
        }
        match self.awaiting[0] {
            Some(f) if f.sequence == sequence => {
                self.counters.acks += 1;
                if f.hold.is_some() {
                    self.hold_acked = f.hold;
                }
                self.awaiting = [self.awaiting[1], None];
            }
            _ => self.fail(LinkError::UnexpectedReply {
                msg_type: msg.body.msg_type(),
                sequence,
            }),
        }
    }

    /// The motion connection delivered bytes that do not decode.
    pub fn on_decode_error(&mut self, error: DecodeError) {
        self.counters.decode_errors += 1;
        self.fail(LinkError::Decode {
            port: Port::Motion,
            error,
        });
    }

    /// The next message to send now, if any. Call until `None`.
    pub fn poll_transmit(&mut self, now: Instant) -> Option<Message> {
        if !self.connected {
            return None;
        }
        if self.stop_pending && self.awaiting[1].is_none() {
            self.stop_pending = false;
            self.push_awaiting(special_seq::STOP_TRAJECTORY, now, None);
            self.counters.stops_sent += 1;
            return Some(Message::stop_trajectory());
        }
        if self.drop_requested || self.fault.is_some() || self.awaiting[0].is_some() {
            return None;
        }
        let (command, stamp) = self.slot.take()?;
        let hold = self.slot_hold.take();
        if now.saturating_duration_since(stamp) > self.config.max_setpoint_age {
            self.counters.setpoints_dropped += 1;
            return None;
        }
        let point = self.encode_point(&command, stamp);
        self.push_awaiting(point.sequence, now, hold);
        self.counters.points_sent += 1;
        Some(Message::trajectory_point(point))
    }

    /// When [`handle_timeout`](Self::handle_timeout) must next be called.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.awaiting[0].map(|f| f.sent_at + self.config.ack_timeout)
    }

    /// Checks the ack timeout.
    pub fn handle_timeout(&mut self, now: Instant) {
        if let Some(f) = self.awaiting[0]
            && now >= f.sent_at + self.config.ack_timeout
        {
            self.counters.ack_timeouts += 1;
            self.fail(LinkError::AckTimeout {
                sequence: f.sequence,
            });
        }
    }

    /// Whether the transport should close the connection (after sending what
    /// [`poll_transmit`](Self::poll_transmit) still returns).
    pub fn wants_disconnect(&self) -> bool {
        self.connected && self.drop_requested
    }

    /// Whether the connection is up.
    pub fn is_connected(&self) -> bool {
        self.connected
    }

    /// Sequence of the point in flight.
    pub fn point_in_flight(&self) -> Option<i32> {
        self.awaiting
            .iter()
            .flatten()
            .find(|f| f.sequence >= 0)
            .map(|f| f.sequence)
    }

    /// The latched fault.
    pub fn fault(&self) -> Option<LinkError> {
        self.fault
    }

    /// The most recent error.
    pub fn last_error(&self) -> Option<LinkError> {
        self.last_error
    }

    /// The counters.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    fn latch(&mut self, error: LinkError) {
        self.last_error = Some(error);
        if self.fault.is_none() {
            self.fault = Some(error);
            self.counters.faults_latched += 1;
        }
        // Stop the arm: on this connection if it still works, else on the next one.
        self.stop_pending = true;
        self.last_sent_stamp = None;
        if self.slot.take().is_some() {
            self.counters.setpoints_dropped += 1;
        }
    }

    fn fail(&mut self, error: LinkError) {
        self.latch(error);
        self.drop_requested = true;
        // Replies to what is in flight can no longer be matched.
        self.awaiting = [None; 2];
    }

    fn push_awaiting(&mut self, sequence: i32, now: Instant, hold: Option<u64>) {
        let f = Some(InFlight {
            sequence,
            sent_at: now,
            hold,
        });
        if self.awaiting[0].is_none() {
            self.awaiting[0] = f;
        } else {
            self.awaiting[1] = f;
        }
    }

    fn encode_point(&mut self, command: &JointCommand, stamp: Instant) -> JointTrajPt {
        let limits = &self.config.limits;
        let clamped = limits.clamp_command(&command.positions);
        if clamped != command.positions {
            self.counters.setpoints_clamped += 1;
        }
        // industrial_robot_client: max |v_i / vmax_i|, clipped to [0, 1]; 0.1 without velocities.
        let velocity = match command.velocities {
            Some(v) => (0..DOF)
                .map(|i| (v[i] / limits.max_velocity[i]).abs())
                .filter(|r| r.is_finite())
                .fold(0.0, f64::max)
                .clamp(0.0, 1.0) as f32,
            None => self.config.default_velocity,
        };
        let duration = match self.last_sent_stamp {
            Some(prev) => stamp.saturating_duration_since(prev).as_secs_f32(),
            None => self.config.first_point_duration,
        };
        self.last_sent_stamp = Some(stamp);
        let sequence = self.next_sequence;
        self.next_sequence = if sequence == i32::MAX {
            0
        } else {
            sequence + 1
        };
        JointTrajPt {
            sequence,
            joints: self.config.conversion.to_wire(&clamped),
            velocity,
            duration,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fanuc::message::JointPosition;

    fn cmd(x: f64) -> JointCommand {
        JointCommand {
            positions: JointVector::from([x, 0.2, 0.3, 0.0, 0.0, 0.0]),
            velocities: None,
        }
    }

    fn point(m: Option<Message>) -> JointTrajPt {
        match m {
            Some(Message {
                comm: CommType::ServiceRequest,
                body: Body::JointTrajPt(p),
            }) => p,
            other => panic!("expected a point request, got {other:?}"),
        }
    }

    fn reply(seq: i32, code: ReplyCode) -> Message {
        Message::relay_reply(seq, code)
    }

    fn connected() -> (MotionLink, Instant) {
        let t0 = Instant::now();
        let mut l = MotionLink::new(MotionLinkConfig::default());
        l.on_connected(t0);
        (l, t0)
    }

    #[test]
    fn one_point_in_flight_and_the_newest_setpoint_wins() {
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        let p0 = point(l.poll_transmit(t0));
        assert_eq!(p0.sequence, 0);
        assert_eq!(p0.duration, 10.0);
        assert_eq!(p0.velocity, 0.1);
        // J3 on the wire is J3 − J2.
        assert_eq!(p0.joints[2], (0.3f64 - 0.2) as f32);
        let t1 = t0 + Duration::from_millis(8);
        let t2 = t0 + Duration::from_millis(16);
        l.set_command(t1, cmd(0.2));
        l.set_command(t2, cmd(0.3));
        assert!(l.poll_transmit(t2).is_none(), "a point is in flight");
        assert_eq!(l.point_in_flight(), Some(0));
        l.on_message(t2, &reply(0, ReplyCode::Success));
        let p1 = point(l.poll_transmit(t2));
        assert_eq!((p1.sequence, p1.joints[0]), (1, 0.3));
        assert!((p1.duration - 0.016).abs() < 1e-6);
        assert_eq!(l.counters().setpoints_replaced, 1);
        assert!(l.poll_transmit(t2).is_none());
    }

    #[test]
    fn velocity_field_is_the_largest_speed_ratio() {
        let (mut l, t0) = connected();
        let vmax = l.config().limits.max_velocity;
        let mut v = JointVector::zeros();
        v[1] = 0.5 * vmax[1];
        v[4] = -0.25 * vmax[4];
        l.set_command(
            t0,
            JointCommand {
                velocities: Some(v),
                ..cmd(0.0)
            },
        );
        assert!((point(l.poll_transmit(t0)).velocity - 0.5).abs() < 1e-6);
    }

    #[test]
    fn ack_timeout_latches_stops_and_drops() {
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        point(l.poll_transmit(t0));
        assert_eq!(l.poll_timeout(), Some(t0 + Duration::from_secs(2)));
        l.handle_timeout(t0 + Duration::from_millis(1999));
        assert!(l.fault().is_none());
        let late = t0 + Duration::from_secs(2);
        l.handle_timeout(late);
        assert_eq!(l.fault(), Some(LinkError::AckTimeout { sequence: 0 }));
        assert_eq!(
            point(l.poll_transmit(late)).sequence,
            special_seq::STOP_TRAJECTORY
        );
        assert!(l.wants_disconnect());
        l.set_command(late, cmd(0.5));
        assert!(l.poll_transmit(late).is_none());
        l.on_disconnected(
            late,
            LinkError::Disconnected {
                port: Port::Motion,
                kind: std::io::ErrorKind::ConnectionAborted,
            },
        );
        // The drop was ours: the fault stays the ack timeout.
        assert_eq!(l.fault(), Some(LinkError::AckTimeout { sequence: 0 }));
    }

    #[test]
    fn failure_after_success_is_a_rejection() {
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        point(l.poll_transmit(t0));
        l.on_message(t0, &reply(0, ReplyCode::Success));
        l.on_message(t0, &reply(0, ReplyCode::Failure));
        assert_eq!(l.fault(), Some(LinkError::Rejected { sequence: 0 }));
        assert_eq!(l.counters().failures, 1);
        assert!(l.wants_disconnect());
    }

    #[test]
    fn reconnect_resends_nothing_stale_and_stops_first() {
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        point(l.poll_transmit(t0));
        l.set_command(t0, cmd(0.2)); // waits in the slot
        let lost = LinkError::Disconnected {
            port: Port::Motion,
            kind: std::io::ErrorKind::UnexpectedEof,
        };
        l.on_disconnected(t0, lost);
        assert_eq!(l.fault(), Some(lost));
        let t1 = t0 + Duration::from_millis(300);
        l.on_connected(t1);
        // First a STOP, and nothing from before the drop.
        assert_eq!(
            point(l.poll_transmit(t1)).sequence,
            special_seq::STOP_TRAJECTORY
        );
        assert!(l.poll_transmit(t1).is_none());
        l.on_message(t1, &reply(special_seq::STOP_TRAJECTORY, ReplyCode::Success));
        l.set_command(t1, cmd(0.3));
        assert!(
            l.poll_transmit(t1).is_none(),
            "faulted: nothing is streamed"
        );
        l.clear_fault();
        l.set_command(t1, cmd(0.4));
        let p = point(l.poll_transmit(t1));
        assert_eq!((p.sequence, p.joints[0], p.duration), (0, 0.4, 10.0));
    }

    #[test]
    fn stop_is_sent_behind_a_point_in_flight_and_both_are_matched() {
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        point(l.poll_transmit(t0));
        l.request_stop();
        assert_eq!(point(l.poll_transmit(t0)).sequence, -4);
        l.on_message(t0, &reply(0, ReplyCode::Success));
        l.on_message(t0, &reply(-4, ReplyCode::Success));
        assert!(l.fault().is_none());
        assert_eq!(l.counters().acks, 2);
        assert_eq!(l.poll_timeout(), None);
    }

    #[test]
    fn unexpected_replies_and_stale_setpoints() {
        let (mut l, t0) = connected();
        l.on_message(t0, &reply(5, ReplyCode::Success));
        assert!(matches!(
            l.fault(),
            Some(LinkError::UnexpectedReply { sequence: 5, .. })
        ));
        let (mut l, t0) = connected();
        l.on_message(
            t0,
            &Message {
                comm: CommType::Topic,
                body: Body::JointPosition(JointPosition::default()),
            },
        );
        assert!(l.fault().is_some());
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        assert!(l.poll_transmit(t0 + Duration::from_secs(1)).is_none());
        assert_eq!(l.counters().setpoints_dropped, 1);
    }

    #[test]
    fn out_of_limit_setpoints_are_clamped() {
        let (mut l, t0) = connected();
        let mut c = cmd(10.0);
        c.positions[2] = 0.3;
        l.set_command(t0, c);
        let p = point(l.poll_transmit(t0));
        let upper = MotionLimits::lrmate200id7l().upper[0];
        assert_eq!(
            p.joints[0],
            (upper - serocs_control::robot::COMMAND_MARGIN) as f32
        );
        assert_eq!(l.counters().setpoints_clamped, 1);
    }

    #[test]
    fn a_hold_point_clears_the_fault_and_its_ack_is_reported() {
        let (mut l, t0) = connected();
        l.set_command(t0, cmd(0.1));
        point(l.poll_transmit(t0));
        l.handle_timeout(t0 + Duration::from_secs(2));
        assert_eq!(l.counters().faults_latched, 1);
        let t1 = t0 + Duration::from_secs(3);
        l.on_disconnected(
            t1,
            LinkError::Disconnected {
                port: Port::Motion,
                kind: std::io::ErrorKind::ConnectionAborted,
            },
        );
        l.on_connected(t1);
        let q = JointVector::from([0.3, 0.2, 0.1, 0.0, 0.0, 0.0]);
        l.set_hold_point(t1, q, 7);
        assert!(l.fault().is_none());
        // The STOP owed to the fault goes first, then the hold point at q with zero speed.
        let stop = point(l.poll_transmit(t1));
        assert_eq!(stop.sequence, special_seq::STOP_TRAJECTORY);
        assert!(l.poll_transmit(t1).is_none(), "behind the STOP's ack");
        l.on_message(t1, &reply(special_seq::STOP_TRAJECTORY, ReplyCode::Success));
        let p = point(l.poll_transmit(t1));
        assert_eq!(p.joints[0], 0.3);
        assert_eq!(p.velocity, 0.0);
        assert_eq!(l.hold_acked(), None, "sent, not acknowledged");
        l.on_message(t1, &reply(p.sequence, ReplyCode::Success));
        assert_eq!(l.hold_acked(), Some(7));
        // An ordinary point's ack does not count as a hold point's.
        l.set_command(t1, cmd(0.2));
        let p = point(l.poll_transmit(t1));
        l.on_message(t1, &reply(p.sequence, ReplyCode::Success));
        assert_eq!(l.hold_acked(), Some(7));
        assert_eq!(l.counters().faults_latched, 1);
    }
}
