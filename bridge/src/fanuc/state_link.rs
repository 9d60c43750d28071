//! The client side of the state connection (`ros_state`, TCP 11002) as a state machine:
//! JOINT_POSITION (and JOINT_FEEDBACK) and STATUS topics become the robot state the cell
//! consumes, stamped on receipt (the controller's rate is ITP-bound, 27–42 Hz: never assume it).
//!
//! A connection that stays silent for longer than the state timeout is declared dead (a
//! half-open socket after ABORT ALL or a cable unplug) and the transport reconnects.

use std::time::{Duration, Instant};

use serocs_control::motion::JointVector;

use super::codec::DecodeError;
use super::health::{LinkError, Port};
use super::joints::JointConversion;
use super::message::{Body, CommType, Message, RobotStatus, WireJoints, valid_fields};

/// The latest robot state, as the cell reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotStateSample {
    /// Measured joint positions, rad, URDF convention.
    pub positions: JointVector,
    /// Measured joint velocities, rad/s, when the controller reports them (JOINT_FEEDBACK
    /// with the velocity bit; the KAREL driver's JOINT_POSITION carries none).
    pub velocities: Option<JointVector>,
    /// The latest STATUS, if one arrived on this connection.
    pub status: Option<RobotStatus>,
    /// When the positions arrived.
    pub stamp: Instant,
    /// How old the positions are at the time of the query.
    pub age: Duration,
}

/// The state connection state machine.
#[derive(Debug)]
pub struct StateLink {
    conversion: JointConversion,
    timeout: Duration,
    connected: bool,
    last_rx: Option<Instant>,
    positions: Option<(JointVector, Option<JointVector>, Instant)>,
    status: Option<RobotStatus>,
    drop_requested: bool,
    last_error: Option<LinkError>,
    messages: u64,
    statuses: u64,
    decode_errors: u64,
    connects: u64,
}

impl StateLink {
    /// A disconnected link; `timeout` is the longest silence tolerated on a connection.
    pub fn new(conversion: JointConversion, timeout: Duration) -> Self {
        Self {
            conversion,
            timeout,
            connected: false,
            last_rx: None,
            positions: None,
            status: None,
            drop_requested: false,
            last_error: None,
            messages: 0,
            statuses: 0,
            decode_errors: 0,
            connects: 0,
        }
    }

    /// A connection is established.
    pub fn on_connected(&mut self, now: Instant) {
        self.connected = true;
        self.last_rx = Some(now);
        self.drop_requested = false;
        // A STATUS from an earlier connection says nothing about the controller now.
        self.status = None;
        self.connects += 1;
    }

    /// The connection is gone.
    pub fn on_disconnected(&mut self, error: LinkError) {
        if self.connected && !self.drop_requested {
            self.last_error = Some(error);
        }
        self.connected = false;
        self.drop_requested = false;
    }

    /// A connect attempt failed.
    pub fn on_connect_failed(&mut self, error: LinkError) {
        self.last_error = Some(error);
    }

    /// A whole message arrived. Topics other than state ones are ignored.
    pub fn on_message(&mut self, now: Instant, msg: &Message) {
        self.last_rx = Some(now);
        if msg.comm != CommType::Topic {
            return;
        }
        match &msg.body {
            Body::JointPosition(p) => self.set_positions(now, &p.joints, None),
            Body::JointFeedback(f) if f.valid_fields & valid_fields::POSITION != 0 => {
                let v = (f.valid_fields & valid_fields::VELOCITY != 0).then_some(&f.velocities);
                self.set_positions(now, &f.positions, v);
            }
            Body::Status(s) => {
                self.status = Some(*s);
                self.statuses += 1;
            }
            _ => {}
        }
    }

    /// Bytes that do not decode: the connection must be dropped to resynchronise.
    pub fn on_decode_error(&mut self, error: DecodeError) {
        self.decode_errors += 1;
        self.last_error = Some(LinkError::Decode {
            port: Port::State,
            error,
        });
        self.drop_requested = true;
    }

    /// When [`handle_timeout`](Self::handle_timeout) must next be called.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.connected
            .then_some(self.last_rx)
            .flatten()
            .map(|t| t + self.timeout)
    }

    /// Declares a silent connection dead.
    pub fn handle_timeout(&mut self, now: Instant) {
        if let Some(deadline) = self.poll_timeout()
            && now >= deadline
            && !self.drop_requested
        {
            self.last_error = Some(LinkError::StateSilent);
            self.drop_requested = true;
        }
    }

    /// Whether the transport should close the connection.
    pub fn wants_disconnect(&self) -> bool {
        self.connected && self.drop_requested
    }

    /// Whether the connection is up.
    pub fn is_connected(&self) -> bool {
        self.connected
    }

    /// The latest state with its age at `now`.
    pub fn sample(&self, now: Instant) -> Option<RobotStateSample> {
        self.positions
            .map(|(positions, velocities, stamp)| RobotStateSample {
                positions,
                velocities,
                status: self.status,
                stamp,
                age: now.saturating_duration_since(stamp),
            })
    }

    /// The most recent error.
    pub fn last_error(&self) -> Option<LinkError> {
        self.last_error
    }

    /// (state messages, STATUS messages, decode errors, connects) so far.
    pub fn counts(&self) -> (u64, u64, u64, u64) {
        (
            self.messages,
            self.statuses,
            self.decode_errors,
            self.connects,
        )
    }

    fn set_positions(&mut self, now: Instant, q: &WireJoints, v: Option<&WireJoints>) {
        let q = self.conversion.from_wire(q);
        let v = v.map(|v| self.conversion.from_wire(v));
        self.positions = Some((q, v, now));
        self.messages += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fanuc::message::{JointFeedback, JointPosition, TriState};

    fn topic(body: Body) -> Message {
        Message {
            comm: CommType::Topic,
            body,
        }
    }

    #[test]
    fn joint_position_and_status_become_the_state_with_its_age() {
        let t0 = Instant::now();
        let mut s = StateLink::new(JointConversion::default(), Duration::from_secs(1));
        s.on_connected(t0);
        assert!(s.sample(t0).is_none());
        let mut joints = [0.0; 10];
        joints[1] = 0.5;
        joints[2] = -0.3; // FANUC J3: URDF J3 = −0.3 + 0.5
        s.on_message(
            t0,
            &topic(Body::JointPosition(JointPosition {
                sequence: 0,
                joints,
            })),
        );
        s.on_message(
            t0,
            &topic(Body::Status(RobotStatus {
                e_stopped: TriState::True,
                ..RobotStatus::default()
            })),
        );
        let later = t0 + Duration::from_millis(30);
        let got = s.sample(later).unwrap();
        assert!((got.positions[2] - 0.2).abs() < 1e-7);
        assert_eq!(got.velocities, None);
        assert_eq!(got.age, Duration::from_millis(30));
        assert_eq!(got.status.unwrap().e_stopped, TriState::True);
    }

    #[test]
    fn feedback_velocities_when_valid() {
        let t0 = Instant::now();
        let mut s = StateLink::new(JointConversion { j23_factor: 0.0 }, Duration::from_secs(1));
        s.on_connected(t0);
        let mut f = JointFeedback {
            valid_fields: valid_fields::POSITION | valid_fields::VELOCITY,
            ..JointFeedback::default()
        };
        f.velocities[0] = 1.5;
        s.on_message(t0, &topic(Body::JointFeedback(f)));
        assert_eq!(s.sample(t0).unwrap().velocities.unwrap()[0], 1.5);
    }

    #[test]
    fn silence_is_declared_dead() {
        let t0 = Instant::now();
        let mut s = StateLink::new(JointConversion::default(), Duration::from_millis(500));
        s.on_connected(t0);
        s.handle_timeout(t0 + Duration::from_millis(499));
        assert!(!s.wants_disconnect());
        s.handle_timeout(t0 + Duration::from_millis(500));
        assert!(s.wants_disconnect());
        assert_eq!(s.last_error(), Some(LinkError::StateSilent));
    }
}
