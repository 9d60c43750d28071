//! The closed-loop study of §IV in simulation: one trial is the [`Cell`] driving the simulated
//! arm ([`crate::motion`]) next to a simulated human seen through a Kinect-like tracker
//! ([`crate::sim`]), scored with the metrics of §IV-E ([`crate::metrics`]).
//!
//! A trial is a pure function of its [`TrialSpec`] (seed included) and the [`StudyConfig`]:
//! the same inputs give bit-identical metrics, whatever the thread or the machine.
//!
//! What the loop models, per control tick of period `dt`:
//! - the tracker delivers an observation when one has arrived (20 Hz, noise, latency);
//! - the controller reports its state every `state_period` (the simulated FANUC controller
//!   sends JOINT_POSITION about every 24 ms), so the measured state has a realistic age;
//! - the cell's setpoint goes to the controller when it takes the next point (one point in
//!   flight, [`JointMotion::ready_for_next`]); a newer setpoint replaces one not yet taken;
//! - the arm moves by the shared motion model;
//! - the metrics use the *true* human and robot, not what the cell saw.
//!
//! ## The target of eq. 12
//! Eq. 12 compares the robot's distance to "its target" with the same figure in a human-free
//! run. With a multi-waypoint task (idle → Disk → idle → RAM → idle) the target must be fixed
//! in time, not taken from the robot's own progress: a robot that is held up next to the Disk
//! would otherwise score as "close to its target" while it falls behind. So the target at
//! frame i is the waypoint the **human-free reference run** pursued at frame i
//! ([`Reference::targets`]); a robot that keeps pace scores 1, one that lags scores less.

use nalgebra::Vector3;

use crate::cell::{Cell, CellConfig, CellError, CellInput, HumanObservation, MeasuredState};
use crate::geometry::{Capsule, HumanRadii, capsule_capsule};
use crate::metrics::{Frame, TrialAccumulator, TrialMetrics};
use crate::motion::{JointMotion, MotionLimits, TrajectoryPoint};
use crate::predict::{PredictorKind, TrainedModels};
use crate::robot::{LinkPoses, RobotModel};
use crate::sim::HumanMotion;
use crate::sim::sensing::{KinectSensor, SensorParams};
use crate::workcell::Workcell;

/// Everything that is the same across the trials of one study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyConfig {
    /// The cell's configuration (its predictor kind is overridden per trial).
    pub cell: CellConfig,
    /// The simulated tracker.
    pub sensor: SensorParams,
    /// Joint limits of the simulated arm.
    pub motion_limits: MotionLimits,
    /// Speed override of the simulated controller, (0, 1].
    pub speed_override: f64,
    /// Period of the controller's state messages, s (0.024 like the KAREL driver).
    pub state_period: f64,
    /// Length of a trial, s.
    pub duration: f64,
    /// Radii of the true human used for the safety metric, m.
    pub human_radii: HumanRadii,
}

impl StudyConfig {
    /// The study's defaults around a cell configuration.
    pub fn new(cell: CellConfig) -> Self {
        Self {
            human_radii: cell.ssa.radii,
            cell,
            sensor: SensorParams::default(),
            motion_limits: MotionLimits::lrmate200id7l(),
            speed_override: 1.0,
            state_period: 0.024,
            duration: 16.0,
        }
    }
}

/// One trial: which predictor, which human motion, and the seed of everything random in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TrialSpec {
    /// The predictor under test.
    pub predictor: PredictorKind,
    /// The human motion (action label).
    pub motion: u32,
    /// Trial index within the motion.
    pub trial: u32,
    /// Seed of the sensor noise (the human's own seed is in the motion passed to the trial).
    pub seed: u64,
}

/// The outcome of one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// What was run.
    pub spec: TrialSpec,
    /// The §IV-E metrics (efficiency filled when a human-free reference was given).
    pub metrics: TrialMetrics,
    /// CFS replans during the trial.
    pub replans: u64,
    /// Time at which the first full pass of the fetching task completed, s.
    pub completion_time: Option<f64>,
    /// Passes of the fetching task completed.
    pub task_cycles: u32,
    /// Ticks on which the safety controller fell back (no feasible command).
    pub fallbacks: u64,
}

/// The human-free reference run of a study: eq. 12's `D_RT` and the target schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Mean flange–target distance of the human-free run, m (`D_RT`).
    pub d_rt: f64,
    /// Flange position of the waypoint pursued at each tick of the human-free run, m.
    pub targets: Vec<Vector3<f64>>,
    /// The reference run's own result.
    pub result: TrialResult,
}

/// Runs the human-free reference of a study (deterministic: no human, no noise).
pub fn reference_run(
    model: &RobotModel,
    workcell: &Workcell,
    models: &TrainedModels,
    cfg: &StudyConfig,
) -> Result<Reference, CellError> {
    let spec = TrialSpec {
        predictor: PredictorKind::NoPrediction,
        motion: 0,
        trial: 0,
        seed: 0,
    };
    let mut targets = Vec::new();
    let result = simulate(
        spec,
        None,
        model,
        workcell,
        models,
        cfg,
        None,
        Some(&mut targets),
    )?;
    Ok(Reference {
        d_rt: result.metrics.mean_target_distance,
        targets,
        result,
    })
}

/// Runs one trial with `human` as the ground truth, scored against the human-free
/// `reference` (which gives eq. 12's target schedule and `D_RT`).
pub fn run_trial(
    spec: TrialSpec,
    human: &dyn HumanMotion,
    model: &RobotModel,
    workcell: &Workcell,
    models: &TrainedModels,
    cfg: &StudyConfig,
    reference: &Reference,
) -> Result<TrialResult, CellError> {
    simulate(
        spec,
        Some(human),
        model,
        workcell,
        models,
        cfg,
        Some(reference),
        None,
    )
}

/// The simulation loop behind [`run_trial`] and [`reference_run`].
#[allow(clippy::too_many_arguments)]
fn simulate(
    spec: TrialSpec,
    human: Option<&dyn HumanMotion>,
    model: &RobotModel,
    workcell: &Workcell,
    models: &TrainedModels,
    cfg: &StudyConfig,
    reference: Option<&Reference>,
    mut record_targets: Option<&mut Vec<Vector3<f64>>>,
) -> Result<TrialResult, CellError> {
    let mut cell_cfg = cfg.cell.clone();
    cell_cfg.predictor = spec.predictor;
    cell_cfg.require_human = human.is_some();
    let dt = cell_cfg.period;
    let d_min = cell_cfg.ssa.d_min;
    let mut cell = Cell::new(model.clone(), workcell, models, cell_cfg)?;

    let q0 = workcell.task.idle.q;
    let mut arm = JointMotion::new(cfg.motion_limits, q0);
    arm.set_speed_override(cfg.speed_override);
    let mut sensor = KinectSensor::new(cfg.sensor, spec.seed);
    let mut poses = LinkPoses::default();
    let mut acc = TrialAccumulator::new();
    let mut fallbacks = 0;

    let ticks = (cfg.duration / dt).round() as u64;
    let mut reported = arm.sample();
    let mut reported_at = 0.0;
    for k in 0..ticks {
        let t = k as f64 * dt;
        // Controller state messages at their own period.
        if t - reported_at >= cfg.state_period - 1e-12 || k == 0 {
            reported = arm.sample();
            reported_at = t;
        }
        let observation = human
            .and_then(|h| sensor.poll(t, h))
            .map(|o| HumanObservation {
                t_capture: o.t_capture,
                wrist: o.wrist,
                elbow: o.elbow,
                action: o.action,
            });
        let measured = MeasuredState {
            q: reported.positions,
            qd: reported.velocities,
            age: t - reported_at,
        };
        let cmd = cell.step(&CellInput::at(t, Some(measured), observation));
        if cmd.hold {
            arm.stop();
        } else if arm.ready_for_next() {
            // A setpoint outside the limits is refused by the model, as the controller would.
            let _ = arm.set_target(TrajectoryPoint::at(cmd.q));
        }
        let now = arm.step(dt);

        // Score against the truth at the end of the tick.
        let tel = cell.telemetry();
        if tel.safety.fallback {
            fallbacks += 1;
        }
        let min_distance = match human {
            Some(h) => {
                model.forward_kinematics(&now.positions, &mut poses);
                true_distance(&poses, h.wrist(t + dt), h.elbow(t + dt), &cfg.human_radii)
            }
            None => f64::INFINITY,
        };
        let target_distance = match reference {
            Some(r) => {
                let target = r.targets[(k as usize).min(r.targets.len().saturating_sub(1))];
                (tel.robot.flange - target).norm()
            }
            None => tel.robot.target_distance,
        };
        if let Some(targets) = record_targets.as_deref_mut() {
            targets.push(cell.current_waypoint().flange_position);
        }
        acc.push(
            Frame {
                min_distance,
                target_distance,
                intervened: tel.safety.intervened,
                prediction_error: tel.prediction.realised_error,
            },
            d_min,
        );
    }
    let tel = cell.telemetry();
    Ok(TrialResult {
        spec,
        metrics: acc.finish(reference.map(|r| r.d_rt)),
        replans: tel.plan.replans,
        completion_time: cell.first_cycle_done_at(),
        task_cycles: tel.robot.task_cycles,
        fallbacks,
    })
}

/// Smallest surface distance between the robot's link capsules and the true human (a wrist
/// sphere, plus a forearm capsule when an elbow is given), m.
pub fn true_distance(
    poses: &LinkPoses,
    wrist: Vector3<f64>,
    elbow: Option<Vector3<f64>>,
    radii: &HumanRadii,
) -> f64 {
    let wrist_part = Capsule::sphere(wrist, radii.wrist);
    let forearm = elbow.map(|e| Capsule {
        a: e,
        b: wrist,
        radius: radii.forearm,
    });
    poses
        .capsules()
        .iter()
        .flat_map(|c| {
            std::iter::once(capsule_capsule(c, &wrist_part).distance)
                .chain(forearm.iter().map(|f| capsule_capsule(c, f).distance))
        })
        .fold(f64::INFINITY, f64::min)
}
