//! The joint motion model of the robot: how the arm moves when it is handed joint targets one
//! at a time, the way the FANUC KAREL driver (`ros_relay` + TP `ros_movesm`) executes them.
//!
//! One model serves two users: the simulated controller in the bridge (`serocs sim-controller`)
//! and the closed-loop study, so the robot the planner is evaluated against is the robot the
//! protocol tests drive.
//!
//! What it models, and why:
//! - **One target at a time.** The TP program latches one point (`PR[1]` → `PR[2]`) and runs a
//!   joint move to it; the next point is taken only when the program raises its "ready" flag.
//!   [`JointMotion::ready_for_next`] is that flag: true when idle, or once the remaining move
//!   is inside the blend zone (`CNT`) of the current one.
//! - **A coordinated joint move.** All joints head for the target together: a move from rest
//!   follows the straight line in joint space (joints speed up by a common fraction of what
//!   they want, and cruise speeds are scaled so they would arrive together); near the end each
//!   joint brakes on its own acceleration limit.
//! - **Velocity and acceleration limits per joint**, and a **speed override** (a fraction of
//!   the velocity limits; the real driver runs at a fixed `R[1]` = 20 %). The acceleration
//!   limit is not scaled by the override. Lowering the override while moving brakes at the
//!   acceleration limit, so for a few steps the speed can exceed the new, lower cap.
//! - **The streamed velocity and duration fields are ignored**, as `ros_relay` ignores them
//!   (fanuc#1): the model moves as fast as its limits and override allow.
//!
//! Time is an input: [`JointMotion::step`] takes `dt`, works at any step size, never allocates
//! and never reads a clock. The braking law is exact for the discrete update used
//! (`q += v·dt` with `|Δv| ≤ a·dt`), so a joint never overshoots a target it is braking for,
//! and positions never leave the joint limits.

use crate::robot::JointLimits;
/// The joint count and joint vector type of the robot model (J1..J6, URDF convention),
/// re-exported so motion users need one import.
pub use crate::robot::{DOF, JointVector};

/// Joint limits of the motion model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// Lower position limit per joint, rad.
    pub lower: JointVector,
    /// Upper position limit per joint, rad.
    pub upper: JointVector,
    /// Velocity limit per joint at 100 % override, rad/s (strictly positive).
    pub max_velocity: JointVector,
    /// Acceleration limit per joint, rad/s² (strictly positive).
    pub max_acceleration: JointVector,
}

impl MotionLimits {
    /// The LR Mate 200iD/7L limits of the ROS-Industrial description (operator's manual
    /// B-83494EN/03, J3 corrected in ae433d5), URDF convention.
    ///
    /// The description gives no acceleration limits. The values here (about 2.5 × the velocity
    /// limit per second, i.e. full speed in ≈ 0.4 s) are an assumption, not a FANUC figure:
    /// pass measured values when they are known.
    pub fn lrmate200id7l() -> Self {
        let rad = |deg: [f64; DOF]| JointVector::from(deg.map(f64::to_radians));
        let max_velocity = rad([370.0, 310.0, 410.0, 550.0, 545.0, 1000.0]);
        Self {
            lower: rad([-170.0, -100.0, -70.0, -190.0, -125.0, -360.0]),
            upper: rad([170.0, 145.0, 213.0, 190.0, 125.0, 360.0]),
            max_velocity,
            max_acceleration: max_velocity * 2.5,
        }
    }

    /// Limits from the URDF's position and velocity limits (the URDF has no acceleration
    /// limits: pass them, e.g. `MotionLimits::lrmate200id7l().max_acceleration`).
    pub fn from_joint_limits(limits: &JointLimits, max_acceleration: JointVector) -> Self {
        Self {
            lower: limits.lower,
            upper: limits.upper,
            max_velocity: limits.velocity,
            max_acceleration,
        }
    }

    /// The first joint whose position lies outside `[lower, upper]` (or is not finite), with
    /// its value.
    pub fn first_violation(&self, q: &JointVector) -> Option<(usize, f64)> {
        (0..DOF).find_map(|i| {
            let v = q[i];
            (!v.is_finite() || v < self.lower[i] || v > self.upper[i]).then_some((i, v))
        })
    }

    /// `q` with every joint clamped into its position limits.
    pub fn clamp(&self, q: &JointVector) -> JointVector {
        JointVector::from_fn(|i, _| q[i].clamp(self.lower[i], self.upper[i]))
    }

    /// `q` clamped for sending as a command: inside the position limits by
    /// [`COMMAND_MARGIN`](crate::robot::COMMAND_MARGIN), so it is still inside them after the
    /// wire's f32 encoding and J2/J3 conversion ([`crate::robot::clamp_command`]).
    pub fn clamp_command(&self, q: &JointVector) -> JointVector {
        crate::robot::clamp_command(&self.lower, &self.upper, q)
    }
}

/// One streamed point, as a JOINT_TRAJ_PT carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Target joint positions, rad (URDF convention).
    pub positions: JointVector,
    /// Joint velocities at the point, rad/s, when the sender knows them. Ignored by this model,
    /// like `ros_relay` ignores them.
    pub velocities: Option<JointVector>,
    /// Planned duration of the segment, s. Ignored by this model, like `ros_relay` ignores it.
    pub duration: f64,
}

impl TrajectoryPoint {
    /// A point with positions only.
    pub fn at(positions: JointVector) -> Self {
        Self {
            positions,
            velocities: None,
            duration: 0.0,
        }
    }
}

/// The state of the arm after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample {
    /// Time since the model was made, s (the sum of the `dt` it was stepped by).
    pub time: f64,
    /// Joint positions, rad.
    pub positions: JointVector,
    /// Joint velocities, rad/s.
    pub velocities: JointVector,
    /// Whether any joint is moving or a target is not yet reached.
    pub in_motion: bool,
}

/// Why a target was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// A target joint lies outside the position limits (or is not finite).
    #[error("joint J{} target {value} rad is outside its limits", joint + 1)]
    OutOfLimits {
        /// Zero-based joint index.
        joint: usize,
        /// The refused value, rad.
        value: f64,
    },
}

/// Positions closer than this to the target count as reached (rad).
const REACHED: f64 = 1e-9;

/// The joint motion model. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct JointMotion {
    limits: MotionLimits,
    override_fraction: f64,
    blend_fraction: f64,
    time: f64,
    q: JointVector,
    v: JointVector,
    target: Option<JointVector>,
    /// Largest joint distance to the target (normalised by the velocity limit) when it was
    /// latched; the blend zone is a fraction of it.
    segment_span: f64,
}

impl JointMotion {
    /// A model at rest at `q0` (clamped into the limits), 100 % override, blend fraction 0.5
    /// (the driver's CNT 50).
    pub fn new(limits: MotionLimits, q0: JointVector) -> Self {
        Self {
            limits,
            override_fraction: 1.0,
            blend_fraction: 0.5,
            time: 0.0,
            q: limits.clamp(&q0),
            v: JointVector::zeros(),
            target: None,
            segment_span: 0.0,
        }
    }

    /// The limits in use.
    pub fn limits(&self) -> &MotionLimits {
        &self.limits
    }

    /// Sets the speed override, a fraction of the velocity limits, clamped to [0.01, 1]
    /// (FANUC's `R[1]` = 20 % is 0.2).
    pub fn set_speed_override(&mut self, fraction: f64) {
        self.override_fraction = if fraction.is_finite() {
            fraction.clamp(0.01, 1.0)
        } else {
            1.0
        };
    }

    /// The speed override in use, a fraction.
    pub fn speed_override(&self) -> f64 {
        self.override_fraction
    }

    /// Sets how early the next point is taken: the fraction of the current segment that may
    /// still remain when [`ready_for_next`](Self::ready_for_next) turns true, clamped to [0, 1].
    /// 0 is FANUC `FINE` (wait until reached), 0.5 approximates the driver's `CNT 50`.
    pub fn set_blend_fraction(&mut self, fraction: f64) {
        self.blend_fraction = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
    }

    /// Latches a new target; the previous one, if any, is abandoned (the arm blends into the
    /// new move without stopping). A target outside the position limits is refused and the
    /// current motion goes on unchanged.
    pub fn set_target(&mut self, point: TrajectoryPoint) -> Result<(), MotionError> {
        if let Some((joint, value)) = self.limits.first_violation(&point.positions) {
            return Err(MotionError::OutOfLimits { joint, value });
        }
        self.segment_span = self.normalised_distance(&point.positions);
        self.target = Some(point.positions);
        Ok(())
    }

    /// Cancels the target: every joint brakes at its acceleration limit and the arm holds
    /// where it comes to rest.
    pub fn stop(&mut self) {
        self.target = None;
    }

    /// Stops at once (an e-stop or servo power loss: the brakes hold the arm where it is).
    pub fn halt(&mut self) {
        self.target = None;
        self.v = JointVector::zeros();
    }

    /// The target being moved to, if any.
    pub fn target(&self) -> Option<JointVector> {
        self.target
    }

    /// Whether the controller would take the next streamed point now (the TP "ready" flag):
    /// no target, or the remaining move is within the blend zone of the current segment.
    pub fn ready_for_next(&self) -> bool {
        match self.target {
            None => true,
            Some(t) => {
                let remaining = self.normalised_distance(&t);
                remaining <= self.blend_fraction * self.segment_span
            }
        }
    }

    /// The current state, without stepping.
    pub fn sample(&self) -> JointSample {
        JointSample {
            time: self.time,
            positions: self.q,
            velocities: self.v,
            in_motion: self.in_motion(),
        }
    }

    /// Advances the model by `dt` seconds (non-positive or non-finite `dt` only reports).
    pub fn step(&mut self, dt: f64) -> JointSample {
        if !(dt.is_finite() && dt > 0.0) {
            return self.sample();
        }
        // Each joint's own highest speed now (cruise cap, braking law, no overshoot); the
        // joint that needs longest at that speed sets the pace and the others are slowed to
        // arrive with it, so the wanted velocity points straight at the target.
        let vmax = self.limits.max_velocity * self.override_fraction;
        let mut desired = JointVector::zeros();
        if let Some(t) = self.target {
            let e = t - self.q;
            let reach = JointVector::from_fn(|i, _| {
                let d = e[i].abs();
                vmax[i]
                    .min(braking_speed(d, self.limits.max_acceleration[i], dt))
                    .min(d / dt)
            });
            let pace = (0..DOF)
                .filter(|&i| e[i] != 0.0)
                .map(|i| e[i].abs() / reach[i])
                .fold(0.0, f64::max);
            if pace > 0.0 {
                desired = JointVector::from_fn(|i, _| (e[i] / pace).clamp(-reach[i], reach[i]));
            }
        }
        // Joints that speed up share one fraction of their wanted change, so a move from rest
        // leaves along the joint-space line; joints that slow down brake on their own limit.
        let v0 = self.v;
        let speeding_up = |i: usize| desired[i] * v0[i] >= 0.0 && desired[i].abs() > v0[i].abs();
        let mut share: f64 = 1.0;
        for i in (0..DOF).filter(|&i| speeding_up(i)) {
            let change = (desired[i] - self.v[i]).abs();
            share = share.min(self.limits.max_acceleration[i] * dt / change);
        }
        for i in 0..DOF {
            let dv = self.limits.max_acceleration[i] * dt;
            let change = desired[i] - self.v[i];
            let mut v = if speeding_up(i) {
                self.v[i] + share * change
            } else {
                self.v[i] + change.clamp(-dv, dv)
            };
            let mut q = self.q[i] + v * dt;
            if let Some(t) = self.target {
                // Land exactly on a target reached this step (the braking law already keeps
                // |v| ≤ a·dt here, so the next step may bring v to zero).
                if (t[i] - q).abs() <= REACHED && v.abs() <= dv {
                    q = t[i];
                }
            }
            // Guard: a target switch while fast could only overshoot towards a target that was
            // itself inside the limits, but rounding must never push a joint out of range.
            if q < self.limits.lower[i] || q > self.limits.upper[i] {
                q = q.clamp(self.limits.lower[i], self.limits.upper[i]);
                v = 0.0;
            }
            self.q[i] = q;
            self.v[i] = v;
        }
        // Reached once every joint sits on the target at rest (a joint landing with a residual
        // velocity ≤ a·dt brings it to zero on the next step).
        if let Some(t) = self.target
            && (0..DOF).all(|i| self.q[i] == t[i] && self.v[i] == 0.0)
        {
            self.target = None;
        }
        self.time += dt;
        self.sample()
    }

    fn in_motion(&self) -> bool {
        self.target.is_some() || self.v.iter().any(|v| *v != 0.0)
    }

    /// Largest |target − q| / v_max over the joints: the cruise time at 100 %.
    fn normalised_distance(&self, t: &JointVector) -> f64 {
        (0..DOF)
            .map(|i| (t[i] - self.q[i]).abs() / self.limits.max_velocity[i])
            .fold(0.0, f64::max)
    }
}

/// The highest speed from which a joint braking at `a` by steps of `dt` (`v ← v − a·dt`,
/// then `q ← q + v·dt`) stops within distance `d`: `n·a·dt` with the largest integer `n`
/// such that `a·dt²·n(n+1)/2 ≤ d`. Below one step's worth the joint may cover `d` in one
/// step (`d/dt ≤ a·dt`) and stop on the next.
fn braking_speed(d: f64, a: f64, dt: f64) -> f64 {
    let unit = a * dt * dt;
    let n = ((-1.0 + (1.0 + 8.0 * d / unit).sqrt()) / 2.0).floor();
    let n = if n.is_finite() { n.max(0.0) } else { 0.0 };
    // Rounding can make the floor one too large: check the stopping distance.
    let n = if unit * n * (n + 1.0) / 2.0 > d {
        (n - 1.0).max(0.0)
    } else {
        n
    };
    (n * a * dt).max((d / dt).min(a * dt))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> MotionLimits {
        MotionLimits::lrmate200id7l()
    }

    /// Checks one step against the limits, independently of the model's internals.
    fn check_step(l: &MotionLimits, ovr: f64, prev: &JointSample, next: &JointSample, dt: f64) {
        for i in 0..DOF {
            let q = next.positions[i];
            assert!(
                q >= l.lower[i] && q <= l.upper[i],
                "J{} at {q} out of limits",
                i + 1
            );
            let v = next.velocities[i];
            assert!(
                v.abs() <= l.max_velocity[i] * ovr * (1.0 + 1e-9),
                "J{} speed {v} over the limit",
                i + 1
            );
            let acc = (v - prev.velocities[i]) / dt;
            assert!(
                acc.abs() <= l.max_acceleration[i] * (1.0 + 1e-9),
                "J{} acceleration {acc} over the limit",
                i + 1
            );
            // The position follows the velocity (q += v dt), so positions can't jump.
            let dq = next.positions[i] - prev.positions[i];
            assert!((dq - v * dt).abs() <= 1e-8, "J{} jumped", i + 1);
        }
    }

    fn run_to_rest(m: &mut JointMotion, dt: f64, max_steps: usize) -> JointSample {
        let l = *m.limits();
        let ovr = m.speed_override();
        let mut prev = m.sample();
        for _ in 0..max_steps {
            let s = m.step(dt);
            check_step(&l, ovr, &prev, &s, dt);
            prev = s;
            if !s.in_motion {
                return s;
            }
        }
        panic!("did not come to rest in {max_steps} steps: {prev:?}");
    }

    #[test]
    fn reaches_target_exactly_within_limits_at_several_step_sizes() {
        let target = JointVector::from([1.0, -0.5, 0.7, -2.0, 1.5, 3.0]);
        for dt in [0.001, 0.004, 0.008, 0.024, 0.1] {
            let mut m = JointMotion::new(limits(), JointVector::zeros());
            m.set_target(TrajectoryPoint::at(target)).unwrap();
            let s = run_to_rest(&mut m, dt, 100_000);
            assert_eq!(s.positions, target, "dt {dt}");
            assert_eq!(s.velocities, JointVector::zeros());
        }
    }

    #[test]
    fn move_time_matches_the_trapezoid_of_the_slowest_joint() {
        // J1 alone, 2 rad: v = 6.457718, a = 2.5 v. Trapezoid time = d/v + v/a = 0.3097 + 0.4.
        let l = limits();
        let mut m = JointMotion::new(l, JointVector::zeros());
        let mut t = JointVector::zeros();
        t[0] = 2.0;
        m.set_target(TrajectoryPoint::at(t)).unwrap();
        let dt = 0.001;
        let s = run_to_rest(&mut m, dt, 10_000);
        let v = l.max_velocity[0];
        let expected = 2.0 / v + v / l.max_acceleration[0];
        assert!((s.time - expected).abs() < 0.01, "{} vs {expected}", s.time);
    }

    #[test]
    fn coordinated_move_stays_on_the_joint_space_line_while_cruising() {
        let mut m = JointMotion::new(limits(), JointVector::zeros());
        let target = JointVector::from([1.0, 0.5, -0.5, 0.2, 0.1, 0.3]);
        m.set_target(TrajectoryPoint::at(target)).unwrap();
        let dir = target.normalize();
        for _ in 0..150 {
            let s = m.step(0.002);
            let off_line = (s.positions - dir * s.positions.dot(&dir)).norm();
            // Each joint brakes on its own limit at the end; from rest and while cruising the
            // arm stays on the straight line.
            if s.positions.norm() < 0.8 * target.norm() {
                assert!(
                    off_line < 1e-6,
                    "off the line by {off_line} at {:?}",
                    s.positions
                );
            }
        }
    }

    #[test]
    fn override_scales_the_cruise_speed() {
        let l = limits();
        let mut m = JointMotion::new(l, JointVector::zeros());
        m.set_speed_override(0.2);
        let mut t = JointVector::zeros();
        t[1] = 2.0;
        m.set_target(TrajectoryPoint::at(t)).unwrap();
        let mut peak: f64 = 0.0;
        let dt = 0.004;
        let mut prev = m.sample();
        while m.sample().in_motion || prev.time == 0.0 {
            let s = m.step(dt);
            check_step(&l, 0.2, &prev, &s, dt);
            peak = peak.max(s.velocities[1].abs());
            prev = s;
        }
        assert!((peak - 0.2 * l.max_velocity[1]).abs() < 1e-9, "peak {peak}");
        assert_eq!(prev.positions[1], 2.0);
    }

    #[test]
    fn stop_decelerates_within_the_limit_and_holds() {
        let l = limits();
        let mut m = JointMotion::new(l, JointVector::zeros());
        let t = JointVector::from([2.5, 2.0, 3.0, 3.0, 2.0, 6.0]);
        m.set_target(TrajectoryPoint::at(t)).unwrap();
        for _ in 0..100 {
            m.step(0.004);
        }
        let before = m.sample();
        assert!(before.velocities.iter().all(|v| v.abs() > 0.1));
        m.stop();
        let rest = run_to_rest(&mut m, 0.004, 10_000);
        // Braking at the limit from v takes v/a; allow one step of discretisation.
        let worst = (0..DOF)
            .map(|i| before.velocities[i].abs() / l.max_acceleration[i])
            .fold(0.0, f64::max);
        assert!(
            rest.time - before.time <= worst + 0.0081,
            "braked in {}",
            rest.time - before.time
        );
        let held = m.step(0.004);
        assert_eq!(held.positions, rest.positions);
        assert!(!held.in_motion);
    }

    #[test]
    fn out_of_limit_target_is_refused_and_motion_goes_on() {
        let mut m = JointMotion::new(limits(), JointVector::zeros());
        let mut good = JointVector::zeros();
        good[0] = 0.5;
        m.set_target(TrajectoryPoint::at(good)).unwrap();
        let mut bad = JointVector::zeros();
        bad[2] = 4.0;
        assert_eq!(
            m.set_target(TrajectoryPoint::at(bad)),
            Err(MotionError::OutOfLimits {
                joint: 2,
                value: 4.0
            })
        );
        bad[2] = f64::NAN;
        assert!(m.set_target(TrajectoryPoint::at(bad)).is_err());
        assert_eq!(m.target(), Some(good));
    }

    #[test]
    fn ready_for_next_follows_the_blend_zone() {
        let mut m = JointMotion::new(limits(), JointVector::zeros());
        assert!(m.ready_for_next());
        let mut t = JointVector::zeros();
        t[0] = 1.0;
        m.set_target(TrajectoryPoint::at(t)).unwrap();
        assert!(!m.ready_for_next());
        let mut steps = 0;
        while !m.ready_for_next() {
            m.step(0.001);
            steps += 1;
        }
        // Ready once half the way is covered (blend 0.5), well before the end.
        let q = m.sample().positions[0];
        assert!((0.5..0.52).contains(&q), "ready at {q} after {steps} steps");
        m.set_blend_fraction(0.0);
        while !m.ready_for_next() {
            m.step(0.001);
        }
        assert_eq!(m.sample().positions[0], 1.0);
    }

    #[test]
    fn target_switches_and_random_steps_never_break_the_limits() {
        use rand::{Rng, SeedableRng};
        let l = limits();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut m = JointMotion::new(l, JointVector::zeros());
        m.set_speed_override(0.8);
        let mut prev = m.sample();
        for k in 0..20_000 {
            if k % 37 == 0 {
                // Targets near the limits, switched mid-motion, sometimes reversing.
                let t = JointVector::from_fn(|i, _| {
                    let u: f64 = rng.random_range(0.0..1.0);
                    l.lower[i] + u * (l.upper[i] - l.lower[i])
                });
                m.set_target(TrajectoryPoint::at(t)).unwrap();
            }
            if k % 1000 == 999 {
                m.stop();
            }
            let dt = rng.random_range(0.0005..0.03);
            let s = m.step(dt);
            check_step(&l, 0.8, &prev, &s, dt);
            prev = s;
        }
    }

    #[test]
    fn urdf_limits_agree_with_the_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/lrmate200id7l.urdf");
        let model = crate::robot::RobotModel::from_urdf_path(path).unwrap();
        let table = MotionLimits::lrmate200id7l();
        let urdf = MotionLimits::from_joint_limits(model.limits(), table.max_acceleration);
        for i in 0..DOF {
            assert!(
                (urdf.lower[i] - table.lower[i]).abs() < 1e-5,
                "J{} lower",
                i + 1
            );
            assert!(
                (urdf.upper[i] - table.upper[i]).abs() < 1e-5,
                "J{} upper",
                i + 1
            );
            assert!(
                (urdf.max_velocity[i] - table.max_velocity[i]).abs() < 1e-5,
                "J{} vel",
                i + 1
            );
        }
    }

    #[test]
    fn braking_speed_is_exact_for_the_discrete_update() {
        for &(d, a, dt) in &[(1.0, 10.0, 0.01), (0.0003, 10.0, 0.01), (5.0, 3.0, 0.004)] {
            let v0: f64 = braking_speed(d, a, dt);
            let mut v = v0;
            let mut covered = 0.0;
            while v > 0.0 {
                let step = v.min(a * dt);
                covered += v * dt;
                v -= step;
            }
            assert!(covered <= d + 1e-12, "d {d}: covered {covered} from {v0}");
        }
    }
}
