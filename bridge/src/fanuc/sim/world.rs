//! The simulated controller's physical state: the arm (the shared motion model), the e-stop
//! and servo power. Time is advanced lazily, in fixed model steps, up to the caller's `now`.

use std::time::{Duration, Instant};

use serocs_control::motion::JointMotion;

use super::SimConfig;
use crate::fanuc::message::{RobotMode, RobotStatus, TriState};

/// FANUC alarm code reported while the e-stop is pressed (SRVO-001, operator panel E-stop:
/// facility 11 × 1000 + 1, the `ERR_DATA` code form).
pub(super) const E_STOP_ALARM: i32 = 11001;

pub(super) struct World {
    pub(super) motion: JointMotion,
    clock: Instant,
    step: Duration,
    e_stop: bool,
    drives: bool,
}

impl World {
    pub(super) fn new(config: &SimConfig, now: Instant) -> Self {
        let mut motion = JointMotion::new(config.limits, config.initial_positions);
        motion.set_speed_override(config.speed_override);
        motion.set_blend_fraction(config.blend_fraction);
        Self {
            motion,
            clock: now,
            step: Duration::from_secs_f64(config.model_step.clamp(1e-4, 0.05)),
            e_stop: false,
            drives: true,
        }
    }

    /// Steps the model up to `now`.
    pub(super) fn advance(&mut self, now: Instant) {
        let dt = self.step.as_secs_f64();
        while self.clock + self.step <= now {
            self.motion.step(dt);
            self.clock += self.step;
        }
    }

    pub(super) fn motion_possible(&self) -> bool {
        self.drives && !self.e_stop
    }

    /// The TP program's "ready" flag: it runs and the motion can take the next point.
    pub(super) fn ready_for_next(&self) -> bool {
        self.motion_possible() && self.motion.ready_for_next()
    }

    pub(super) fn set_e_stop(&mut self, pressed: bool) {
        self.e_stop = pressed;
        if pressed {
            self.motion.halt();
        }
    }

    pub(super) fn set_drives(&mut self, on: bool) {
        self.drives = on;
        if !on {
            self.motion.halt();
        }
    }

    pub(super) fn status(&self) -> RobotStatus {
        RobotStatus {
            drives_powered: (self.drives && !self.e_stop).into(),
            e_stopped: self.e_stop.into(),
            error_code: if self.e_stop { E_STOP_ALARM } else { 0 },
            in_error: self.e_stop.into(),
            in_motion: self.motion.sample().in_motion.into(),
            mode: RobotMode::Auto,
            motion_possible: TriState::from(self.motion_possible()),
        }
    }
}
