//! The session's view of the controller link: what the latest controller state means for this
//! tick (fresh or stale, its velocity), whether the controller can move the arm, and when a
//! latched link fault may be cleared.
//!
//! The driver reports what it saw — the newest [`ControllerState`] with its receive time on the
//! session clock, and the link's [`LinkStatus`] — and [`LinkView::update`] turns it into a
//! [`LinkDecision`]. Nothing here reads a clock or a socket.
//!
//! ## Fault-clear policy
//! A link fault (a FAILURE reply, an acknowledgement timeout, a dropped connection) is latched
//! by the link itself, which sends STOP. The session asks the driver to clear it
//! ([`LinkDecision::clear_fault`]) only when both connections are up, the state is fresh and
//! the controller reports no e-stop — the policy `serocs run` has always had. Motion then
//! restarts from the measured position: the cell re-synchronises its setpoint and replans
//! (docs/faults.md). A bounded, latching resumption policy is the subject of issue #12.

use crate::cell::MeasuredState;
use crate::robot::JointVector;
use crate::telemetry::LinkTelemetry;

/// The newest robot state the controller reported, as the driver received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerState {
    /// Joint positions, rad (URDF convention).
    pub q: JointVector,
    /// Joint velocities, rad/s, when the controller reports them (the KAREL driver does not:
    /// the session then estimates them from consecutive states).
    pub qd: Option<JointVector>,
    /// When the driver received the state, on the session clock, s. Its age at a tick is
    /// `now − received_at`.
    pub received_at: f64,
    /// Increases by one for each state the controller sent (the driver's counter). A tick that
    /// sees a new number answers a new state.
    pub seq: u64,
    /// The controller reports an e-stop.
    pub estop: bool,
    /// The controller reports the drives (servo power) off.
    pub drives_off: bool,
}

/// What the link itself reports about its connections and faults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkStatus {
    /// The motion (command) connection is up.
    pub motion_connected: bool,
    /// The state connection is up.
    pub state_connected: bool,
    /// The link has latched a fault and sent STOP; it stays latched until the driver clears it.
    pub fault_latched: bool,
    /// Counters and health for telemetry (copied through).
    pub telemetry: LinkTelemetry,
}

impl LinkStatus {
    /// A healthy, connected link (simulation with an ideal controller link).
    pub fn healthy() -> Self {
        Self {
            motion_connected: true,
            state_connected: true,
            fault_latched: false,
            telemetry: LinkTelemetry {
                connected: true,
                motion_possible: true,
                ..LinkTelemetry::default()
            },
        }
    }
}

/// What the link means for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkDecision {
    /// The measured state for the cell (velocity filled in, age at `now`), if any arrived.
    pub measured: Option<MeasuredState>,
    /// The controller can move the arm: link up, state fresh, no latched fault, no e-stop,
    /// drives on.
    pub motion_possible: bool,
    /// The controller reports an e-stop.
    pub estop: bool,
    /// Ask the driver to clear the link's latched fault (see the module's policy).
    pub clear_fault: bool,
    /// The state's sequence number when this tick is the first to see it.
    pub new_state: Option<u64>,
}

/// Tracks consecutive controller states (see the module documentation).
#[derive(Debug, Clone, Default)]
pub struct LinkView {
    state_stale_after: f64,
    last: Option<(u64, f64, JointVector)>,
    qd_estimate: JointVector,
    seen_seq: Option<u64>,
}

impl LinkView {
    /// A view that counts a state older than `state_stale_after` seconds as stale.
    pub fn new(state_stale_after: f64) -> Self {
        Self {
            state_stale_after,
            last: None,
            qd_estimate: JointVector::zeros(),
            seen_seq: None,
        }
    }

    /// Interprets the driver's report at `now`.
    pub fn update(
        &mut self,
        now: f64,
        state: Option<&ControllerState>,
        link: &LinkStatus,
    ) -> LinkDecision {
        let mut new_state = None;
        let measured = state.map(|s| {
            if self.seen_seq != Some(s.seq) {
                self.seen_seq = Some(s.seq);
                new_state = Some(s.seq);
            }
            let qd = match s.qd {
                Some(v) => v,
                None => {
                    // Finite difference between consecutive distinct states, by receive time.
                    if let Some((seq, at, q)) = self.last
                        && seq != s.seq
                        && s.received_at > at
                    {
                        self.qd_estimate = (s.q - q) / (s.received_at - at);
                    }
                    self.qd_estimate
                }
            };
            if self
                .last
                .is_none_or(|(seq, at, _)| seq != s.seq && s.received_at > at)
            {
                self.last = Some((s.seq, s.received_at, s.q));
            }
            MeasuredState {
                q: s.q,
                qd,
                age: (now - s.received_at).max(0.0),
            }
        });
        let estop = state.is_some_and(|s| s.estop);
        let drives_off = state.is_some_and(|s| s.drives_off);
        let connected = link.motion_connected && link.state_connected;
        let fresh = measured.is_some_and(|m| m.age <= self.state_stale_after);
        let clear_fault = link.fault_latched && connected && fresh && !estop;
        LinkDecision {
            measured,
            motion_possible: connected && fresh && !link.fault_latched && !estop && !drives_off,
            estop,
            clear_fault,
            new_state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(seq: u64, at: f64, q0: f64) -> ControllerState {
        ControllerState {
            q: JointVector::repeat(q0),
            qd: None,
            received_at: at,
            seq,
            estop: false,
            drives_off: false,
        }
    }

    #[test]
    fn velocity_is_estimated_between_distinct_states_only() {
        let mut v = LinkView::new(0.1);
        let link = LinkStatus::healthy();
        let d = v.update(0.0, Some(&state(1, 0.0, 0.0)), &link);
        assert_eq!(d.new_state, Some(1));
        assert_eq!(d.measured.unwrap().qd, JointVector::zeros());
        // The same state seen again: no new state, the estimate is kept.
        let d = v.update(0.008, Some(&state(1, 0.0, 0.0)), &link);
        assert_eq!(d.new_state, None);
        assert!((d.measured.unwrap().age - 0.008).abs() < 1e-12);
        let d = v.update(0.024, Some(&state(2, 0.024, 0.024)), &link);
        assert_eq!(d.new_state, Some(2));
        assert!((d.measured.unwrap().qd[0] - 1.0).abs() < 1e-9);
        let d = v.update(0.03, Some(&state(2, 0.024, 0.024)), &link);
        assert!((d.measured.unwrap().qd[0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn motion_needs_a_fresh_state_an_unfaulted_link_and_no_estop() {
        let mut v = LinkView::new(0.1);
        let link = LinkStatus::healthy();
        assert!(!v.update(0.0, None, &link).motion_possible);
        assert!(
            v.update(0.05, Some(&state(1, 0.0, 0.0)), &link)
                .motion_possible
        );
        assert!(
            !v.update(0.2, Some(&state(1, 0.0, 0.0)), &link)
                .motion_possible,
            "stale"
        );
        let mut s = state(2, 0.2, 0.0);
        s.estop = true;
        let d = v.update(0.2, Some(&s), &link);
        assert!(!d.motion_possible && d.estop);
        s.estop = false;
        s.drives_off = true;
        assert!(!v.update(0.2, Some(&s), &link).motion_possible);
    }

    #[test]
    fn a_latched_fault_is_cleared_only_with_the_link_up_fresh_and_no_estop() {
        let mut v = LinkView::new(0.1);
        let mut link = LinkStatus::healthy();
        link.fault_latched = true;
        let d = v.update(0.0, Some(&state(1, 0.0, 0.0)), &link);
        assert!(d.clear_fault && !d.motion_possible);
        // Stale: not cleared.
        assert!(!v.update(0.5, Some(&state(1, 0.0, 0.0)), &link).clear_fault);
        // Disconnected: not cleared.
        link.motion_connected = false;
        assert!(!v.update(0.5, Some(&state(2, 0.5, 0.0)), &link).clear_fault);
        // E-stop: not cleared.
        link.motion_connected = true;
        let mut s = state(3, 0.6, 0.0);
        s.estop = true;
        assert!(!v.update(0.6, Some(&s), &link).clear_fault);
    }
}
