//! The telemetry record the closed-loop cell returns every tick.
//!
//! One plain-data value holds everything the bridge publishes (LCM, ROS 1, MCAP): the human
//! observation and its filtered state, the prediction, the robot's measured and commanded
//! joints, the current CFS plan, the safety controller's view, timing, faults and link health.
//! It is fixed-size (arrays, no `Vec`, no `String`) so the control tick can fill it in place
//! without allocating, and it can be copied into a bounded queue for the I/O threads.
//!
//! Each protocol maps this record to its own messages in one module of its own
//! (`bridge::lcm::telemetry`, `bridge::ros1::telemetry`); nothing else reads the cell.

use nalgebra::Vector3;

/// Joints of the arm (the LR Mate 200iD/7L and every arm serocs drives are serial 6-DOF).
pub const DOF: usize = 6;
/// Predicted steps carried in telemetry; equal to the predictors' maximum horizon.
pub const MAX_PREDICTION_STEPS: usize = 8;
/// Plan points carried in telemetry (the CFS horizon is at most this long).
pub const MAX_PLAN_POINTS: usize = 64;

/// Joint-space vector as carried in telemetry (radians or rad/s, in the URDF chain's joint
/// order; publishers take the names from the robot model).
pub type Joints = [f64; DOF];

/// One tick of the cell, everything the outside world may want to see.
#[derive(Debug, Clone, PartialEq)]
pub struct Telemetry {
    /// Cell time of this tick in seconds (the time the driver passed to the cell).
    pub t: f64,
    /// Tick counter since the cell started.
    pub tick: u64,
    /// The human as observed and filtered.
    pub human: HumanTelemetry,
    /// The predictor's latest output.
    pub prediction: PredictionTelemetry,
    /// Measured and commanded robot state.
    pub robot: RobotTelemetry,
    /// The current long-term (CFS) plan.
    pub plan: PlanTelemetry,
    /// The short-term safety controller (SSA).
    pub safety: SafetyTelemetry,
    /// Loop timing, filled by the driver (the cell reads no clock).
    pub timing: TimingTelemetry,
    /// Faults active now and how often each was raised.
    pub faults: FaultTelemetry,
    /// Health of the controller link, filled by the driver.
    pub link: LinkTelemetry,
    /// Sequence number of this record among the published ones (deadline ticks), from 1: what
    /// LCM's `tick` carries, so a consumer sees one step per record. `tick` also counts the
    /// event ticks that answer a controller state between deadlines and are not published;
    /// a skipped deadline is counted in [`TimingTelemetry::deadline_misses`], not as a gap.
    pub record: u64,
    /// Unix time, in nanoseconds, of session time 0 as the driver reported it
    /// (`Session::set_unix_origin_ns`), so publishers can give Unix (ROS, LCM) times; 0 when
    /// the session runs in virtual time (the study), whose times then start at the epoch.
    pub unix_origin_ns: i64,
    /// The external trajectory being followed, when the session follows the lab's
    /// trajectories instead of its task (`crate::trajectory`); id 0 otherwise.
    pub trajectory: crate::trajectory::TrajectoryTelemetry,
}

/// The human as the cell sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanTelemetry {
    /// Whether any observation has arrived yet.
    pub tracked: bool,
    /// Last raw right-wrist observation in `base_link`, metres.
    pub wrist_raw: Vector3<f64>,
    /// Last elbow observation, when the tracker provides one.
    pub elbow: Option<Vector3<f64>>,
    /// Action label that came with the observation.
    pub action: u32,
    /// Time since that observation, seconds.
    pub age: f64,
    /// Pre-filtered wrist position (§IV-C filter), when the filter has started.
    pub wrist_filtered: Option<Vector3<f64>>,
    /// Estimated wrist velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Extra radius the safety controller adds around the human because tracking is stale
    /// or the prediction is distrusted, metres.
    pub margin: f64,
    /// Observations received since start.
    pub observations: u64,
    /// Observations rejected since start, all reasons (the sum of `rejected_by_reason`).
    pub rejected: u64,
    /// Capture time of the newest accepted observation on the session clock, s (0 before the
    /// first; `tracked` tells). `age` is the tick time minus this.
    pub capture_t: f64,
    /// Observations rejected since start, by [`RejectReason`] (index
    /// [`RejectReason::index`]). The cell counts the reasons it checks (non-finite,
    /// out of bounds, too fast, stale, future, out of order); the driver adds the transport's
    /// (malformed, fingerprint, wrong frame) before it publishes.
    pub rejected_by_reason: [u64; RejectReason::COUNT],
    /// Which input the observations come from (`sim`, `csv`, `ros`, `lcm`), named by the
    /// driver; empty when it does not say.
    pub source: &'static str,
}

/// Why a human observation was rejected: the counters an operator sees per reason
/// (`human_observation_t.rejected_by_reason`, `/diagnostics`, the session summary).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RejectReason {
    /// The message did not decode (a truncated or garbled datagram or frame).
    Malformed,
    /// An LCM message on the input channel with another type's fingerprint (a tracker built
    /// against another version of `human_input_t`).
    Fingerprint,
    /// A coordinate or the time is NaN or infinite.
    NonFinite,
    /// The wrist or elbow lies outside the configured workspace box.
    OutOfBounds,
    /// Reaching it from the previous accepted observation needs more than the human's
    /// maximum speed.
    TooFast,
    /// A ROS point in a frame serocs cannot express in the robot's base frame.
    WrongFrame,
    /// Captured longer ago than `human_stale_after`.
    Stale,
    /// Captured after the tick time (beyond the stamp rounding and the clock-lead correction).
    Future,
    /// Captured no later than an observation already accepted (a repeated or reordered stamp).
    OutOfOrder,
}

impl RejectReason {
    /// Number of reasons.
    pub const COUNT: usize = 9;
    /// Every reason, in index order.
    pub const ALL: [RejectReason; Self::COUNT] = [
        Self::Malformed,
        Self::Fingerprint,
        Self::NonFinite,
        Self::OutOfBounds,
        Self::TooFast,
        Self::WrongFrame,
        Self::Stale,
        Self::Future,
        Self::OutOfOrder,
    ];

    /// Position in [`HumanTelemetry::rejected_by_reason`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name the LCM, ROS and summary counters use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Malformed => "malformed",
            Self::Fingerprint => "fingerprint",
            Self::NonFinite => "non_finite",
            Self::OutOfBounds => "out_of_bounds",
            Self::TooFast => "too_fast",
            Self::WrongFrame => "wrong_frame",
            Self::Stale => "stale",
            Self::Future => "future",
            Self::OutOfOrder => "out_of_order",
        }
    }
}

impl HumanTelemetry {
    /// Counts one rejection for `reason` (and in the total).
    pub fn count_rejection(&mut self, reason: RejectReason) {
        self.rejected += 1;
        self.rejected_by_reason[reason.index()] += 1;
    }

    /// Adds counts kept elsewhere (the driver's transport counters) to the total and the
    /// per-reason counts.
    pub fn add_rejections(&mut self, counts: &[u64; RejectReason::COUNT]) {
        for (mine, more) in self.rejected_by_reason.iter_mut().zip(counts) {
            *mine += more;
            self.rejected += more;
        }
    }
}

/// The prediction of the human's right wrist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictionTelemetry {
    /// Which predictor runs (`"none"`, `"lr"`, `"lr-rls"`, `"nn"`, `"semi-adaptive"`).
    pub predictor: &'static str,
    /// Whether `points` holds a prediction used this tick.
    pub valid: bool,
    /// Number of predicted steps M in `points` and `std_dev`.
    pub horizon: usize,
    /// Time between predicted steps, seconds.
    pub step: f64,
    /// Predicted wrist positions at steps k+1 … k+M, `base_link`, metres.
    pub points: [Vector3<f64>; MAX_PREDICTION_STEPS],
    /// One standard deviation of each predicted position, metres (0 when unknown).
    pub std_dev: [f64; MAX_PREDICTION_STEPS],
    /// Whether `std_dev` carries a real uncertainty estimate.
    pub has_uncertainty: bool,
    /// Error of the prediction made M steps ago against what happened, metres (mean over the
    /// M steps); `None` until one can be scored.
    pub realised_error: Option<f64>,
}

/// Robot joint state, measured and commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotTelemetry {
    /// Measured joint positions, rad.
    pub q: Joints,
    /// Measured (or estimated) joint velocities, rad/s.
    pub qd: Joints,
    /// Commanded joint positions sent this tick, rad.
    pub q_cmd: Joints,
    /// Commanded joint velocities sent this tick, rad/s.
    pub qd_cmd: Joints,
    /// Age of the measured state, seconds.
    pub state_age: f64,
    /// Flange (tool0) position from forward kinematics of `q`, metres.
    pub flange: Vector3<f64>,
    /// Distance from the flange to the current task target, metres (eq. 12's Dist(R, T)).
    pub target_distance: f64,
    /// Index of the fetching-task waypoint being pursued.
    pub task_phase: u32,
    /// Completed passes of the whole fetching task.
    pub task_cycles: u32,
    /// Sequence number of the controller state `q` comes from (the driver's counter, see
    /// `session::ControllerState::seq`); 0 before the first state. Publishers send the
    /// measured joints once per new value (a new controller state), not once per tick.
    pub state_seq: u64,
    /// When the driver received that state, on the session clock, s (0 before the first).
    /// The stamp of the published joint states, so they carry the state's time, not the tick's.
    pub state_received_at: f64,
}

/// The current CFS plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanTelemetry {
    /// Increments on every new plan.
    pub revision: u64,
    /// Cell time of the plan's first point, seconds.
    pub t0: f64,
    /// Time between plan points, seconds.
    pub dt: f64,
    /// Points used in `q` and `flange`.
    pub len: usize,
    /// Joint positions of the plan points, rad.
    pub q: [Joints; MAX_PLAN_POINTS],
    /// Flange position of each plan point, metres.
    pub flange: [Vector3<f64>; MAX_PLAN_POINTS],
    /// Whether the last CFS run converged (if not, the last feasible plan is kept).
    pub converged: bool,
    /// Iterations of the last CFS run.
    pub iterations: u32,
    /// Cost of the plan.
    pub cost: f64,
    /// Whether this tick replanned.
    pub replanned: bool,
    /// Replans since start.
    pub replans: u64,
}

/// The safety controller's view of this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyTelemetry {
    /// Largest safety index φ over all robot–human pairs (φ ≥ 0: constraint active).
    pub phi_max: f64,
    /// Minimum distance between robot and human surfaces now, metres.
    pub min_distance: f64,
    /// Robot–human pairs whose constraint was active.
    pub active_constraints: u32,
    /// Whether the safety controller changed the reference command.
    pub intervened: bool,
    /// Whether no feasible command existed and the fallback ran.
    pub fallback: bool,
    /// Closest point on the robot, metres.
    pub closest_robot: Vector3<f64>,
    /// Closest point on the human, metres.
    pub closest_human: Vector3<f64>,
    /// Robot link index (URDF chain order) of the closest point.
    pub closest_link: u32,
    /// Ticks with an intervention since start.
    pub interventions: u64,
    /// Distance between the robot surfaces at the *measured* joints and the *measured* human
    /// (the newest accepted observation as it was captured: no stale-tracking margin, no
    /// prediction, no latency shift), metres; +∞ before the first accepted observation or
    /// without a measured robot state. Updated every tick, holds included: this is what the
    /// session's safety figures score (`min_distance` above is the safety controller's view,
    /// with the margin, and is not updated while the arm is held).
    pub measured_distance: f64,
    /// Factor (in [0, 1]) the stale-tracking speed bound scaled the commanded speed by this
    /// tick: 1 with fresh tracking, 0 when the arm is stopped before the worst-case envelope
    /// of the human reaches it (docs/faults.md, "Stale tracking: the speed bound").
    pub stale_speed_scale: f64,
}

/// Loop timing as measured by the driver.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimingTelemetry {
    /// Nominal tick period, seconds.
    pub period: f64,
    /// Compute time of this tick, seconds.
    pub compute: f64,
    /// Lateness of this tick's start against its absolute deadline, seconds.
    pub jitter: f64,
    /// Ticks that missed their deadline since start.
    pub deadline_misses: u64,
}

/// Fault flags, one bit each in [`FaultTelemetry::active`].
pub mod fault {
    /// The controller link is down or the state is stale.
    pub const LINK_LOST: u32 = 1 << 0;
    /// The controller reports an e-stop or drives off.
    pub const ESTOP: u32 = 1 << 1;
    /// Human tracking is stale; the human is held at its last position with a growing margin.
    pub const HUMAN_STALE: u32 = 1 << 2;
    /// Human tracking is lost for longer than allowed; the robot stops.
    pub const HUMAN_LOST: u32 = 1 << 3;
    /// The prediction was NaN or diverged; the cell fell back to no prediction.
    pub const PREDICTION_INVALID: u32 = 1 << 4;
    /// A control deadline was missed.
    pub const DEADLINE_MISSED: u32 = 1 << 5;
    /// The safety controller had no feasible command and used its fallback.
    pub const SSA_FALLBACK: u32 = 1 << 6;
    /// The planner did not converge and kept its last feasible plan.
    pub const PLAN_NOT_CONVERGED: u32 = 1 << 7;
    /// The ROS master is unreachable (control continues).
    pub const ROS_DOWN: u32 = 1 << 8;
    /// LCM publishing fails (control continues).
    pub const LCM_DOWN: u32 = 1 << 9;
    /// The session is starting: the predictor's models are not ready yet and the robot holds.
    pub const STARTING: u32 = 1 << 10;
    /// Protective stop (ISO/TS 15066 speed and separation monitoring): the robot and human
    /// capsules are closer than `ssa.d_stop` (or in contact); the commanded joint speed is zero
    /// until the separation has stayed above `d_min` for `ssa.resume_after_s`.
    pub const PROTECTIVE_STOP: u32 = 1 << 11;
    /// A fault is latched: the robot holds until an operator resets it (`~reset_fault`, the
    /// LCM command channel), whatever the link does meanwhile.
    pub const FAULT_LATCHED: u32 = 1 << 12;
    /// An operator asked the robot to stop (`~stop`); it holds until `~resume`.
    pub const OPERATOR_STOP: u32 = 1 << 13;
    /// The MCAP recording stopped on a write error (disk full, I/O error, file too large); the
    /// file ends at its last complete chunk. Control continues: recording is not
    /// safety-relevant, so this never holds the arm.
    pub const RECORD_FAILED: u32 = 1 << 14;
    /// Number of fault kinds.
    pub const COUNT: usize = 15;
    /// Names of the bits, in bit order.
    pub const NAMES: [&str; COUNT] = [
        "link_lost",
        "estop",
        "human_stale",
        "human_lost",
        "prediction_invalid",
        "deadline_missed",
        "ssa_fallback",
        "plan_not_converged",
        "ros_down",
        "lcm_down",
        "starting",
        "protective_stop",
        "fault_latched",
        "operator_stop",
        "record_failed",
    ];
}

/// Faults active now, and how many times each was raised.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultTelemetry {
    /// Bit set of [`fault`] flags active this tick.
    pub active: u32,
    /// Rising edges of each flag since start, in bit order.
    pub raised: [u64; fault::COUNT],
}

impl FaultTelemetry {
    /// Sets the active flags for this tick and counts each flag that rose.
    pub fn update(&mut self, active: u32) {
        let rising = active & !self.active;
        for (bit, count) in self.raised.iter_mut().enumerate() {
            if rising & (1 << bit) != 0 {
                *count += 1;
            }
        }
        self.active = active;
    }

    /// Whether `flag` is active.
    pub fn is_active(&self, flag: u32) -> bool {
        self.active & flag != 0
    }

    /// Names of the active flags.
    pub fn active_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        fault::NAMES
            .iter()
            .enumerate()
            .filter(move |(bit, _)| self.active & (1 << bit) != 0)
            .map(|(_, name)| *name)
    }
}

/// Controller link health, filled by the driver from the FANUC client.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkTelemetry {
    /// Both connections (motion and state) are up.
    pub connected: bool,
    /// Age of the last state message, seconds.
    pub state_age: f64,
    /// A trajectory point is waiting for its acknowledgement.
    pub point_in_flight: bool,
    /// Points acknowledged since start.
    pub points_acked: u64,
    /// Acknowledgement timeouts since start.
    pub ack_timeouts: u64,
    /// Points the controller rejected (FAILURE reply).
    pub points_rejected: u64,
    /// Reconnections since start.
    pub reconnects: u64,
    /// Whether the controller reports motion possible (drives on, no e-stop).
    pub motion_possible: bool,
    /// Why the arm holds for the link, when it does: the kind of the fault the session's
    /// resumption handles now (`None` while the link is healthy and the arm may move).
    pub fault: Option<LinkFaultKind>,
    /// Session time the fault in `fault` began, s (0 while `fault` is `None`).
    pub fault_since: f64,
}

/// What went wrong with the controller link: the reason the arm holds, as the session's
/// resumption (`session::link::Resumption`), the telemetry, LCM `link_health_t`, `/diagnostics`
/// and the session summary name it. Each has a stable numeric code (LCM `fault_kind`) and a
/// name (docs/faults.md lists what raises each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkFaultKind {
    /// The controller answered FAILURE to a trajectory point (on FANUC: out of its joint
    /// range); retrying the same motion would be rejected again, so it latches at once.
    ControllerFailure,
    /// A point's acknowledgement did not come within the ack timeout (the TP program stalled
    /// or the network is gone).
    AckTimeout,
    /// A connect attempt failed: refused (no server on the port) or timed out.
    ConnectRefused,
    /// An established connection closed (EOF, reset, a cable pull).
    Dropped,
    /// The controller sent bytes that are not simple_message (or a reply that answers nothing).
    GarbledFrame,
    /// No state message within `state_stale_after` (or the state connection went silent).
    StaleState,
    /// The controller reports an e-stop.
    EStop,
    /// The controller reports the drives (servo power) off.
    DrivesOff,
}

impl LinkFaultKind {
    /// Number of kinds.
    pub const COUNT: usize = 8;
    /// Every kind, in code order (code = index + 1; 0 means no fault).
    pub const ALL: [LinkFaultKind; Self::COUNT] = [
        Self::ControllerFailure,
        Self::AckTimeout,
        Self::ConnectRefused,
        Self::Dropped,
        Self::GarbledFrame,
        Self::StaleState,
        Self::EStop,
        Self::DrivesOff,
    ];

    /// The stable numeric code carried on the wire (LCM `link_health_t.fault_kind`); 0 is
    /// reserved for "no fault".
    pub fn code(self) -> i32 {
        Self::ALL
            .iter()
            .position(|k| *k == self)
            .map_or(0, |i| i as i32 + 1)
    }

    /// Index into per-kind counters (`code() - 1`).
    pub fn index(self) -> usize {
        self.code() as usize - 1
    }

    /// The kind's name, as logs, `/diagnostics` and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::ControllerFailure => "controller FAILURE",
            Self::AckTimeout => "ack timeout",
            Self::ConnectRefused => "connect refused",
            Self::Dropped => "dropped connection",
            Self::GarbledFrame => "garbled frame",
            Self::StaleState => "stale state",
            Self::EStop => "e-stop",
            Self::DrivesOff => "drives off",
        }
    }
}

impl Telemetry {
    /// An all-zero record for a cell that has not ticked yet.
    pub fn empty(predictor: &'static str) -> Self {
        let zero = Vector3::zeros();
        Self {
            t: 0.0,
            tick: 0,
            human: HumanTelemetry {
                tracked: false,
                wrist_raw: zero,
                elbow: None,
                action: 0,
                age: f64::INFINITY,
                wrist_filtered: None,
                velocity: zero,
                margin: 0.0,
                observations: 0,
                rejected: 0,
                capture_t: 0.0,
                rejected_by_reason: [0; RejectReason::COUNT],
                source: "",
            },
            prediction: PredictionTelemetry {
                predictor,
                valid: false,
                horizon: 0,
                step: 0.0,
                points: [zero; MAX_PREDICTION_STEPS],
                std_dev: [0.0; MAX_PREDICTION_STEPS],
                has_uncertainty: false,
                realised_error: None,
            },
            robot: RobotTelemetry {
                q: [0.0; DOF],
                qd: [0.0; DOF],
                q_cmd: [0.0; DOF],
                qd_cmd: [0.0; DOF],
                state_age: f64::INFINITY,
                flange: zero,
                target_distance: 0.0,
                task_phase: 0,
                task_cycles: 0,
                state_seq: 0,
                state_received_at: 0.0,
            },
            plan: PlanTelemetry {
                revision: 0,
                t0: 0.0,
                dt: 0.0,
                len: 0,
                q: [[0.0; DOF]; MAX_PLAN_POINTS],
                flange: [zero; MAX_PLAN_POINTS],
                converged: false,
                iterations: 0,
                cost: 0.0,
                replanned: false,
                replans: 0,
            },
            safety: SafetyTelemetry {
                phi_max: f64::NEG_INFINITY,
                min_distance: f64::INFINITY,
                active_constraints: 0,
                intervened: false,
                fallback: false,
                closest_robot: zero,
                closest_human: zero,
                closest_link: 0,
                interventions: 0,
                measured_distance: f64::INFINITY,
                stale_speed_scale: 1.0,
            },
            timing: TimingTelemetry::default(),
            faults: FaultTelemetry::default(),
            link: LinkTelemetry::default(),
            record: 0,
            unix_origin_ns: 0,
            trajectory: crate::trajectory::TrajectoryTelemetry::default(),
        }
    }

    /// Unix time of session time `t` (s), in nanoseconds, from [`Telemetry::unix_origin_ns`];
    /// saturates rather than wraps for times no clock reaches, and maps NaN to the origin.
    pub fn unix_ns(&self, t: f64) -> i64 {
        // `as` saturates out-of-range floats and maps NaN to 0.
        self.unix_origin_ns.saturating_add((t * 1e9).round() as i64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_count_rising_edges_only() {
        let mut f = FaultTelemetry::default();
        f.update(fault::LINK_LOST);
        f.update(fault::LINK_LOST | fault::HUMAN_STALE);
        f.update(fault::HUMAN_STALE);
        f.update(0);
        f.update(fault::LINK_LOST);
        assert_eq!(f.raised[0], 2);
        assert_eq!(f.raised[2], 1);
        assert_eq!(f.active_names().collect::<Vec<_>>(), vec!["link_lost"]);
    }

    #[test]
    fn fault_names_match_bits() {
        assert_eq!(fault::NAMES.len(), fault::COUNT);
        assert_eq!(1u32 << (fault::COUNT - 1), fault::RECORD_FAILED);
    }
}
