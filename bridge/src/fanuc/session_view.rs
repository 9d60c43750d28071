//! What the FANUC client's latest state and health mean to the session core: the
//! [`ControllerState`] with its receive time on the session clock, and the [`LinkStatus`].
//! The session decides what to do with them (`serocs_control::session::link`); this module
//! only translates.

use std::time::Instant;

use serocs_control::session::{ControllerState, LinkStatus};

use super::health::LinkHealth;
use super::message::TriState;
use super::state_link::RobotStateSample;
use super::telemetry::link_telemetry;

/// Seconds from `epoch` to `at` (negative when `at` came first).
pub fn session_time(epoch: Instant, at: Instant) -> f64 {
    match at.checked_duration_since(epoch) {
        Some(d) => d.as_secs_f64(),
        None => -(epoch.duration_since(at).as_secs_f64()),
    }
}

/// The client's report for a session whose clock started at `epoch`; `seq` is the client's
/// state counter read before `state`.
pub fn session_view(
    epoch: Instant,
    seq: u64,
    state: Option<&RobotStateSample>,
    health: &LinkHealth,
) -> (Option<ControllerState>, LinkStatus) {
    let controller = state.map(|s| {
        let status = s.status;
        ControllerState {
            q: s.positions,
            qd: s.velocities,
            received_at: session_time(epoch, s.stamp),
            seq,
            estop: status.is_some_and(|st| st.e_stopped == TriState::True),
            drives_off: status.is_some_and(|st| st.drives_powered == TriState::False),
        }
    });
    let status = LinkStatus {
        motion_connected: health.motion_connected,
        state_connected: health.state_connected,
        fault_latched: health.fault.is_some(),
        fault_kind: health.fault.map(|e| e.kind()),
        faults_latched: health.counters.faults_latched,
        hold_acked: health.hold_acked,
        telemetry: link_telemetry(health, state),
    };
    (controller, status)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn session_time_is_signed() {
        let epoch = Instant::now();
        let later = epoch + Duration::from_millis(250);
        assert!((session_time(epoch, later) - 0.25).abs() < 1e-9);
        assert!((session_time(later, epoch) + 0.25).abs() < 1e-9);
    }
}
