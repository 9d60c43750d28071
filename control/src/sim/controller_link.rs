//! A model of the controller link as `serocs run` sees it, for driving a [`Session`] in virtual
//! time: the arm ([`JointMotion`], the motion model the simulated FANUC controller runs), a
//! state message every `state_period` that arrives `state_latency` later, one trajectory point
//! in flight whose acknowledgement comes `ack_latency` after the controller took it, a
//! single-slot mailbox in front of it (a newer setpoint replaces one not yet sent, as the FANUC
//! client's), and the faults the FANUC link latches: a point outside the arm's limits is
//! answered FAILURE ([`LinkFaultKind::ControllerFailure`]), a point not acknowledged within
//! `ack_timeout` is an ack timeout, and injected connection drops ([`InjectedFault::Drop`]: no
//! states, commands lost) and acknowledgement stalls ([`InjectedFault::AckStall`]: a point is
//! sent but not taken; states flow). Each latched fault stops the arm and holds until the
//! session clears it with its resync ([`MotionCommand::HoldAt`]), whose hold point is
//! acknowledged like any other ([`LinkStatus::hold_acked`]): the study and `serocs run` share
//! the session's resumption.
//!
//! [`LinkModel::ideal`] is the study's historical model: states every 24 ms with no transport
//! delay and a point taken the tick it is offered when the controller is ready.
//!
//! [`Session`]: crate::session::Session

use crate::motion::{JointMotion, JointSample, MotionLimits, TrajectoryPoint};
use crate::robot::JointVector;
use crate::session::{ControllerState, LinkStatus, MotionCommand};
use crate::telemetry::{LinkFaultKind, LinkTelemetry};

/// One injected link fault, active for `t ∈ [from, until)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFaultWindow {
    /// What fails.
    pub kind: InjectedFault,
    /// Start, s.
    pub from: f64,
    /// End, s.
    pub until: f64,
}

/// Kinds of injected link faults (what the drill does to the link; the session sees the
/// resulting [`LinkFaultKind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InjectedFault {
    /// Both connections drop: no states, commands lost; the link latches a fault and the
    /// controller stops the arm (the KAREL relay stops when its socket closes).
    Drop,
    /// The controller stops acknowledging points (the TP program stalls): a point sent is not
    /// taken until the stall ends, states keep coming; past `ack_timeout` the link latches an
    /// ack timeout.
    AckStall,
}

/// Parameters of the link model.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkModel {
    /// Period of the controller's state messages, s (the KAREL driver: about 0.024).
    pub state_period: f64,
    /// Time from the controller sampling a state to the driver having it, s.
    pub state_latency: f64,
    /// Time from the controller taking a point to its acknowledgement reaching the driver, s;
    /// the next point waits for it.
    pub ack_latency: f64,
    /// A point not acknowledged this long after it was sent latches an ack timeout, s (the
    /// FANUC client's `ack_timeout`).
    pub ack_timeout: f64,
    /// Speed override of the controller, (0, 1].
    pub speed_override: f64,
    /// A setpoint the controller could not take at its tick waits in the one-slot mailbox and
    /// goes out as soon as the controller is ready (the FANUC client), instead of being
    /// dropped for the next tick's (the study's historical model).
    pub mailbox: bool,
    /// Injected faults.
    pub faults: Vec<LinkFaultWindow>,
}

impl LinkModel {
    /// The study's historical link: states every 24 ms, no delays, no faults.
    pub fn ideal() -> Self {
        Self {
            state_period: 0.024,
            state_latency: 0.0,
            ack_latency: 0.0,
            ack_timeout: 2.0,
            speed_override: 1.0,
            mailbox: false,
            faults: Vec::new(),
        }
    }

    /// The link as `serocs run` has it on loopback with the embedded simulated controller:
    /// states every 24 ms, received about 1 ms after sampling, and a point acknowledged when
    /// the controller's next 8 ms interpolation cycle latched it (docs/performance.md measures
    /// state → command on the wire p99 ≈ 24 ms, most of it waiting for the previous ack).
    pub fn as_run() -> Self {
        Self {
            state_latency: 0.001,
            ack_latency: 0.008,
            mailbox: true,
            ..Self::ideal()
        }
    }
}

/// A point with the hold-point id it carries, if it is one.
type Point = (JointVector, Option<u64>);

/// The simulated controller and its link (see the module documentation).
#[derive(Debug, Clone)]
pub struct SimulatedLink {
    cfg: LinkModel,
    arm: JointMotion,
    /// Sequence number of the newest state sampled.
    seq: u64,
    /// The state the driver has (arrived after the latency).
    delivered: Option<ControllerState>,
    /// States sampled but not yet delivered (at most a few: latency ≪ period is expected;
    /// one slot is kept, a newer sample replaces it).
    in_transit: Option<(ControllerState, f64)>,
    mailbox: Option<Point>,
    /// A point was taken; its ack (with its hold id) arrives at this time.
    ack_due: Option<(f64, Option<u64>)>,
    /// A point sent during an ack stall, not taken yet, and when it was sent.
    stalled: Option<(Point, f64)>,
    fault: Option<LinkFaultKind>,
    faults_latched: u64,
    hold_acked: Option<u64>,
    was_down: bool,
    counters: LinkTelemetry,
    last_sample_at: Option<f64>,
}

impl SimulatedLink {
    /// An arm at rest at `q0` behind a link of `cfg`; `limits` are the controller's (a point
    /// outside them is answered FAILURE).
    pub fn new(cfg: LinkModel, limits: MotionLimits, q0: JointVector) -> Self {
        let mut arm = JointMotion::new(limits, q0);
        arm.set_speed_override(cfg.speed_override);
        Self {
            cfg,
            arm,
            seq: 0,
            delivered: None,
            in_transit: None,
            mailbox: None,
            ack_due: None,
            stalled: None,
            fault: None,
            faults_latched: 0,
            hold_acked: None,
            was_down: false,
            counters: LinkTelemetry::default(),
            last_sample_at: None,
        }
    }

    fn active(&self, t: f64, kind: InjectedFault) -> bool {
        self.cfg
            .faults
            .iter()
            .any(|w| w.kind == kind && t >= w.from && t < w.until)
    }

    /// The true arm state now (ground truth for scoring).
    pub fn arm(&self) -> JointSample {
        self.arm.sample()
    }

    /// The link latches `kind`: STOP, the point in flight and the mailbox are lost (the FANUC
    /// client drops the connection and reconnects).
    fn latch(&mut self, kind: LinkFaultKind) {
        if self.fault.is_none() {
            self.fault = Some(kind);
            self.faults_latched += 1;
        }
        self.arm.stop();
        self.mailbox = None;
        self.ack_due = None;
        self.stalled = None;
    }

    /// Advances the link to `now` before the session's tick: samples and delivers states,
    /// delivers acknowledgements and sends the mailbox's point when the controller is ready.
    pub fn poll(&mut self, now: f64) {
        let down = self.active(now, InjectedFault::Drop);
        if down && !self.was_down {
            // The connection drops: the link latches a fault, the relay stops the arm.
            self.latch(LinkFaultKind::Dropped);
            self.in_transit = None;
        }
        if !down && self.was_down {
            self.counters.reconnects += 1;
        }
        self.was_down = down;
        // State messages at their own period.
        let due = self
            .last_sample_at
            .is_none_or(|at| now - at >= self.cfg.state_period - 1e-12);
        if due {
            let s = self.arm.sample();
            self.seq += 1;
            let seq = self.seq;
            self.last_sample_at = Some(now);
            if !down {
                let state = ControllerState {
                    q: s.positions,
                    qd: Some(s.velocities),
                    received_at: now + self.cfg.state_latency,
                    seq,
                    estop: false,
                    drives_off: false,
                };
                self.in_transit = Some((state, now + self.cfg.state_latency));
            }
        }
        if let Some((state, at)) = self.in_transit
            && now >= at - 1e-12
        {
            self.delivered = Some(state);
            self.in_transit = None;
        }
        if let Some((point, sent_at)) = self.stalled {
            if !self.active(now, InjectedFault::AckStall) {
                self.stalled = None;
                self.take(now, point);
            } else if now - sent_at >= self.cfg.ack_timeout - 1e-12 {
                self.counters.ack_timeouts += 1;
                self.latch(LinkFaultKind::AckTimeout);
                self.counters.reconnects += 1;
            }
        }
        if let Some((at, hold)) = self.ack_due
            && now >= at - 1e-12
        {
            self.ack_due = None;
            self.acked(hold);
        }
        self.send_mailbox(now);
    }

    /// The driver's report for the session's tick at `now`.
    pub fn report(&self, now: f64) -> (Option<ControllerState>, LinkStatus) {
        let up = !self.active(now, InjectedFault::Drop);
        let mut telemetry = self.counters;
        telemetry.connected = up;
        telemetry.motion_possible = up && self.fault.is_none();
        telemetry.point_in_flight = self.ack_due.is_some() || self.stalled.is_some();
        telemetry.state_age = self
            .delivered
            .map_or(f64::MAX, |s| (now - s.received_at).max(0.0));
        (
            self.delivered,
            LinkStatus {
                motion_connected: up,
                state_connected: up,
                fault_latched: self.fault.is_some(),
                fault_kind: self.fault,
                faults_latched: self.faults_latched,
                hold_acked: self.hold_acked,
                telemetry,
            },
        )
    }

    /// Takes the session's output at `now`: a setpoint into the mailbox, a stop, or the
    /// resync (clear the latched fault, then the hold point).
    pub fn command(&mut self, now: f64, motion: &MotionCommand, clear_fault: bool) {
        let down = self.active(now, InjectedFault::Drop);
        if clear_fault && !down {
            self.fault = None;
        }
        match *motion {
            MotionCommand::Move { q, .. } => {
                // A latched or dropped link takes no setpoint, not even into the mailbox.
                if self.fault.is_some() || down {
                    return;
                }
                if self.cfg.mailbox {
                    self.mailbox = Some((q, None));
                    self.send_mailbox(now);
                } else if self.can_send(now) {
                    // No mailbox: a setpoint the controller cannot take now is dropped.
                    self.send(now, (q, None));
                }
            }
            MotionCommand::HoldAt { q, id } => {
                // The hold point always waits for the controller (the session waits for its
                // acknowledgement, whatever the mailbox model).
                if self.fault.is_some() || down {
                    return;
                }
                self.mailbox = Some((q, Some(id)));
                self.send_mailbox(now);
            }
            MotionCommand::Stop => {
                self.mailbox = None;
                self.arm.stop();
            }
            MotionCommand::Hold => {}
        }
    }

    /// The controller takes a point now: the link is up and unfaulted, no acknowledgement is
    /// outstanding and the arm is ready for the next point.
    fn can_send(&self, now: f64) -> bool {
        self.ack_due.is_none()
            && self.stalled.is_none()
            && self.fault.is_none()
            && !self.active(now, InjectedFault::Drop)
            && self.arm.ready_for_next()
    }

    /// Sends the mailbox's setpoint when the controller takes one.
    fn send_mailbox(&mut self, now: f64) {
        if self.can_send(now)
            && let Some(point) = self.mailbox.take()
        {
            self.send(now, point);
        }
    }

    /// A point on the wire: stalled, or taken now.
    fn send(&mut self, now: f64, point: Point) {
        if self.active(now, InjectedFault::AckStall) {
            self.stalled = Some((point, now));
        } else {
            self.take(now, point);
        }
    }

    /// The controller takes a point: a point outside its limits is answered FAILURE (the
    /// controller disconnects next and the client reconnects), else the arm moves to it and
    /// its ack follows after the latency.
    fn take(&mut self, now: f64, (q, hold): Point) {
        if self.arm.set_target(TrajectoryPoint::at(q)).is_err() {
            self.counters.points_rejected += 1;
            self.latch(LinkFaultKind::ControllerFailure);
            self.counters.reconnects += 1;
        } else if self.cfg.ack_latency > 0.0 {
            self.ack_due = Some((now + self.cfg.ack_latency, hold));
        } else {
            self.acked(hold);
        }
    }

    fn acked(&mut self, hold: Option<u64>) {
        self.counters.points_acked += 1;
        if hold.is_some() {
            self.hold_acked = hold;
        }
    }

    /// Moves the arm by `dt` after the tick.
    pub fn step(&mut self, dt: f64) -> JointSample {
        self.arm.step(dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(v: f64) -> JointVector {
        JointVector::repeat(v)
    }

    /// A setpoint with every joint at `v`, at rest.
    fn move_to(v: f64) -> MotionCommand {
        MotionCommand::Move {
            q: q(v),
            qd: q(0.0),
        }
    }

    /// A link of `cfg` with one injected fault, its arm at rest at 0.
    fn link_with(mut cfg: LinkModel, kind: InjectedFault, from: f64, until: f64) -> SimulatedLink {
        cfg.faults.push(LinkFaultWindow { kind, from, until });
        SimulatedLink::new(cfg, MotionLimits::lrmate200id7l(), q(0.0))
    }

    #[test]
    fn states_come_at_their_period_with_their_latency() {
        let mut cfg = LinkModel::as_run();
        cfg.state_latency = 0.004;
        let mut l = SimulatedLink::new(cfg, MotionLimits::lrmate200id7l(), q(0.0));
        let dt = 0.002;
        let mut seen = Vec::new();
        for k in 0..60 {
            let t = k as f64 * dt;
            l.poll(t);
            if let (Some(s), _) = l.report(t)
                && seen.last() != Some(&s.seq)
            {
                seen.push(s.seq);
                assert!((t - s.received_at).abs() < 1e-9, "delivered when received");
                assert!(s.received_at >= 0.004 - 1e-12);
            }
            l.step(dt);
        }
        assert_eq!(seen, vec![1, 2, 3, 4, 5], "a state every 24 ms over 0.12 s");
    }

    #[test]
    fn one_point_in_flight_a_newer_setpoint_replaces_an_unsent_one() {
        let mut cfg = LinkModel::as_run();
        cfg.ack_latency = 0.02;
        let mut l = SimulatedLink::new(cfg, MotionLimits::lrmate200id7l(), q(0.0));
        l.poll(0.0);
        l.command(0.0, &move_to(0.001), false);
        assert_eq!(l.arm.target(), Some(q(0.001)));
        // Before the ack, newer setpoints wait in the one-slot mailbox.
        l.step(0.008);
        l.poll(0.008);
        l.command(0.008, &move_to(0.002), false);
        l.command(0.009, &move_to(0.003), false);
        assert_eq!(l.arm.target(), Some(q(0.001)));
        l.step(0.02);
        l.poll(0.03);
        assert_eq!(l.arm.target(), Some(q(0.003)), "the newest, once acked");
    }

    #[test]
    fn a_drop_latches_a_fault_stops_the_arm_and_needs_a_clear() {
        let mut l = link_with(LinkModel::ideal(), InjectedFault::Drop, 0.1, 0.2);
        l.poll(0.0);
        l.command(0.0, &move_to(0.5), false);
        l.poll(0.15);
        let (_, status) = l.report(0.15);
        assert!(!status.motion_connected && status.fault_latched);
        assert_eq!(l.arm.target(), None, "stopped");
        l.poll(0.25);
        let (_, status) = l.report(0.25);
        assert!(status.motion_connected && status.fault_latched);
        l.command(0.25, &move_to(0.5), false);
        assert_eq!(l.arm.target(), None, "latched: no motion until cleared");
        l.command(0.25, &move_to(0.5), true);
        assert_eq!(l.arm.target(), Some(q(0.5)));
        assert_eq!(l.report(0.25).1.telemetry.reconnects, 1);
    }

    #[test]
    fn an_ack_stall_takes_no_point() {
        let mut l = link_with(LinkModel::as_run(), InjectedFault::AckStall, 0.0, 0.1);
        l.poll(0.0);
        l.command(0.0, &move_to(0.5), false);
        assert_eq!(l.arm.target(), None);
        l.poll(0.1);
        assert_eq!(l.arm.target(), Some(q(0.5)), "taken once the stall ends");
    }
}
