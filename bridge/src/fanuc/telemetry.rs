//! The one mapping from the FANUC link's health and state to the cell's telemetry record
//! ([`serocs_control::telemetry::LinkTelemetry`]).

use serocs_control::telemetry::LinkTelemetry;

use super::health::LinkHealth;
use super::message::TriState;
use super::state_link::RobotStateSample;

/// Fills the telemetry's link part from [`LinkHealth`] and the latest state.
///
/// `state_age` is infinite before the first state; `reconnects` counts every connect of either
/// connection after its first; `motion_possible` needs both connections up and the latest
/// STATUS saying TRUE (UNKNOWN counts as not possible).
pub fn link_telemetry(health: &LinkHealth, state: Option<&RobotStateSample>) -> LinkTelemetry {
    let c = &health.counters;
    let connected = health.motion_connected && health.state_connected;
    LinkTelemetry {
        connected,
        state_age: health.state_age.map_or(f64::INFINITY, |a| a.as_secs_f64()),
        point_in_flight: health.point_in_flight.is_some(),
        points_acked: c.acks,
        ack_timeouts: c.ack_timeouts,
        points_rejected: c.failures,
        reconnects: c.motion_connects.saturating_sub(1) + c.state_connects.saturating_sub(1),
        motion_possible: connected
            && state
                .and_then(|s| s.status)
                .is_some_and(|s| s.motion_possible == TriState::True),
        // The session's resumption fills these in (it knows why the arm holds).
        fault: None,
        fault_since: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fanuc::health::LinkCounters;
    use crate::fanuc::message::RobotStatus;
    use serocs_control::motion::JointVector;
    use std::time::{Duration, Instant};

    #[test]
    fn maps_counters_age_and_motion_possible() {
        let health = LinkHealth {
            motion_connected: true,
            state_connected: true,
            state_age: Some(Duration::from_millis(30)),
            point_in_flight: Some(4),
            counters: LinkCounters {
                acks: 9,
                ack_timeouts: 1,
                failures: 2,
                motion_connects: 3,
                state_connects: 2,
                ..LinkCounters::default()
            },
            ..LinkHealth::default()
        };
        let mut state = RobotStateSample {
            positions: JointVector::zeros(),
            velocities: None,
            status: Some(RobotStatus {
                motion_possible: TriState::True,
                ..RobotStatus::default()
            }),
            stamp: Instant::now(),
            age: Duration::ZERO,
        };
        let t = link_telemetry(&health, Some(&state));
        assert!(t.connected && t.point_in_flight && t.motion_possible);
        assert_eq!(
            (
                t.points_acked,
                t.ack_timeouts,
                t.points_rejected,
                t.reconnects
            ),
            (9, 1, 2, 3)
        );
        assert!((t.state_age - 0.03).abs() < 1e-12);
        state.status.as_mut().unwrap().motion_possible = TriState::Unknown;
        assert!(!link_telemetry(&health, Some(&state)).motion_possible);
        let none = link_telemetry(&LinkHealth::default(), None);
        assert!(!none.connected && !none.motion_possible && none.state_age.is_infinite());
    }
}
