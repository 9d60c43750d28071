//! `/robot_status` (industrial_msgs/RobotStatus), what ROS-Industrial tools watch (the
//! industrial_robot_client drivers publish it from the controller's STATUS message): the
//! controller link's state as serocs sees it, mapped from the telemetry record. Pure mapping
//! ([`robot_status`]) and a pure schedule ([`StatusSchedule`]); the bridge thread publishes.
//!
//! | field | `TRUE` | `FALSE` | `UNKNOWN` |
//! |---|---|---|---|
//! | `e_stopped` | the e-stop fault, or the link holds for an e-stop | link up, no e-stop | link down |
//! | `drives_powered` | link up and motion possible | the link holds for drives off | otherwise |
//! | `motion_possible` | link up, the controller reports motion possible, no link fault | otherwise | – |
//! | `in_motion` | link up and a measured joint faster than [`IN_MOTION_SPEED`] | link up, all slower | link down |
//! | `in_error` | a link fault (the reason the arm holds for the link), or a latched fault | otherwise | – |
//!
//! `error_code` is the link fault's code (`LinkFaultKind::code`, the LCM `fault_kind`, 0 when
//! none: docs/faults.md). `mode` is `UNKNOWN`: the telemetry does not carry the controller's
//! teach/auto mode.

use super::telemetry::stamp_of;
use serocs_control::telemetry::{LinkFaultKind, Telemetry, fault};
use serocs_ros1_msgs::Time;
use serocs_ros1_msgs::industrial_msgs::{RobotMode, RobotStatus, TriState};
use serocs_ros1_msgs::std_msgs::Header;

/// The topic, relative (so `/robot_status` at the root, as industrial_robot_client names it).
pub const TOPIC: &str = "robot_status";
/// A measured joint faster than this (rad/s) means the arm moves: above the velocity noise of
/// a standing arm's state messages, far below any commanded motion.
pub const IN_MOTION_SPEED: f64 = 1e-3;
/// Longest time between two messages, s: a heartbeat while nothing changes.
pub const PERIOD_S: f64 = 1.0;
/// Shortest time between two messages, s: a flickering field (`in_motion` at the threshold)
/// cannot raise the rate above 10 Hz.
pub const MIN_INTERVAL_S: f64 = 0.1;

fn tri(value: Option<bool>) -> TriState {
    TriState {
        val: match value {
            Some(true) => TriState::TRUE,
            Some(false) => TriState::FALSE,
            None => TriState::UNKNOWN,
        },
    }
}

/// The status of one telemetry record, stamped with its tick's ROS time (`fallback` when the
/// record has no Unix origin).
pub fn robot_status(t: &Telemetry, fallback: Time) -> RobotStatus {
    let link = &t.link;
    let up = link.connected;
    let estop = t.faults.is_active(fault::ESTOP) || link.fault == Some(LinkFaultKind::EStop);
    let drives = if link.fault == Some(LinkFaultKind::DrivesOff) {
        Some(false)
    } else if up && link.motion_possible {
        Some(true)
    } else {
        None
    };
    let moving = t.robot.qd.iter().any(|v| v.abs() > IN_MOTION_SPEED);
    RobotStatus {
        header: Header {
            seq: 0,
            stamp: stamp_of(t, t.t, fallback),
            frame_id: String::new(),
        },
        mode: RobotMode {
            val: RobotMode::UNKNOWN,
        },
        e_stopped: tri(if estop {
            Some(true)
        } else {
            up.then_some(false)
        }),
        drives_powered: tri(drives),
        motion_possible: tri(Some(up && link.motion_possible && link.fault.is_none())),
        in_motion: tri(up.then_some(moving)),
        in_error: tri(Some(
            link.fault.is_some() || t.faults.is_active(fault::FAULT_LATCHED),
        )),
        error_code: link.fault.map_or(0, LinkFaultKind::code),
    }
}

/// When to publish: on a change of any field but the header (at most every
/// [`MIN_INTERVAL_S`]) and every [`PERIOD_S`] regardless. Times are seconds on any one clock.
#[derive(Debug, Clone, Default)]
pub struct StatusSchedule {
    last: Option<(f64, RobotStatus)>,
}

impl StatusSchedule {
    /// Whether `status` goes out at time `now`; if so, it becomes the last one sent.
    pub fn due(&mut self, now: f64, status: &RobotStatus) -> bool {
        let due = match &self.last {
            None => true,
            Some((at, last)) => {
                let since = now - at;
                !(0.0..PERIOD_S).contains(&since)
                    || (since >= MIN_INTERVAL_S && !same_state(last, status))
            }
        };
        if due {
            self.last = Some((now, status.clone()));
        }
        due
    }
}

fn same_state(a: &RobotStatus, b: &RobotStatus) -> bool {
    a.mode.val == b.mode.val
        && a.e_stopped.val == b.e_stopped.val
        && a.drives_powered.val == b.drives_powered.val
        && a.motion_possible.val == b.motion_possible.val
        && a.in_motion.val == b.in_motion.val
        && a.in_error.val == b.in_error.val
        && a.error_code == b.error_code
}

#[cfg(test)]
mod tests {
    use super::*;

    fn healthy() -> Telemetry {
        let mut t = Telemetry::empty("none");
        t.link.connected = true;
        t.link.motion_possible = true;
        t
    }

    fn vals(s: &RobotStatus) -> [i8; 6] {
        [
            s.mode.val,
            s.e_stopped.val,
            s.drives_powered.val,
            s.motion_possible.val,
            s.in_motion.val,
            s.in_error.val,
        ]
    }

    const U: i8 = TriState::UNKNOWN;
    const T: i8 = TriState::TRUE;
    const F: i8 = TriState::FALSE;

    #[test]
    fn a_healthy_standing_then_moving_arm() {
        let mut t = healthy();
        let s = robot_status(&t, Time::default());
        assert_eq!(vals(&s), [RobotMode::UNKNOWN, F, T, T, F, F]);
        assert_eq!(s.error_code, 0);
        t.robot.qd[2] = -0.2;
        assert_eq!(vals(&robot_status(&t, Time::default()))[4], T);
    }

    #[test]
    fn estop_drives_off_and_a_lost_link() {
        let mut t = healthy();
        t.link.motion_possible = false;
        t.link.fault = Some(LinkFaultKind::EStop);
        t.faults.update(fault::ESTOP);
        let s = robot_status(&t, Time::default());
        assert_eq!(vals(&s), [RobotMode::UNKNOWN, T, U, F, F, T]);
        assert_eq!(s.error_code, LinkFaultKind::EStop.code());

        let mut t = healthy();
        t.link.motion_possible = false;
        t.link.fault = Some(LinkFaultKind::DrivesOff);
        let s = robot_status(&t, Time::default());
        assert_eq!(vals(&s), [RobotMode::UNKNOWN, F, F, F, F, T]);
        assert_eq!(s.error_code, LinkFaultKind::DrivesOff.code());

        let mut t = Telemetry::empty("none");
        t.link.fault = Some(LinkFaultKind::Dropped);
        t.robot.qd[0] = 1.0; // a last velocity from before the drop says nothing now
        let s = robot_status(&t, Time::default());
        assert_eq!(vals(&s), [RobotMode::UNKNOWN, U, U, F, U, T]);
        assert_eq!(s.error_code, LinkFaultKind::Dropped.code());
    }

    #[test]
    fn a_latched_fault_is_an_error_without_a_link_fault() {
        let mut t = healthy();
        t.faults.update(fault::FAULT_LATCHED);
        let s = robot_status(&t, Time::default());
        assert_eq!(s.in_error.val, T);
        assert_eq!(s.error_code, 0);
    }

    #[test]
    fn the_schedule_sends_changes_and_a_heartbeat_but_not_a_flicker() {
        let mut schedule = StatusSchedule::default();
        let still = robot_status(&healthy(), Time::default());
        let mut t = healthy();
        t.robot.qd[0] = 0.5;
        let moving = robot_status(&t, Time::default());
        assert!(schedule.due(10.0, &still), "the first one goes out");
        assert!(!schedule.due(10.5, &still), "nothing changed");
        assert!(schedule.due(10.6, &moving), "a change goes out");
        assert!(
            !schedule.due(10.65, &still),
            "a change back within 0.1 s waits"
        );
        assert!(schedule.due(10.75, &still), "then goes out");
        assert!(!schedule.due(11.5, &still));
        assert!(schedule.due(11.8, &still), "heartbeat after 1 s");
        assert!(
            schedule.due(11.0, &moving),
            "a clock stepping back restarts"
        );
    }
}
