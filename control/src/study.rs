//! The closed-loop study of §IV in simulation: one trial is the [`Session`] — the same
//! `tick` `serocs run` drives — driving the simulated arm ([`crate::motion`]) behind a model of
//! the controller link ([`crate::sim::controller_link`]) next to a simulated human seen through
//! a Kinect-like tracker ([`crate::sim`]), scored with the metrics of §IV-E
//! ([`crate::metrics`]), with replans in the tick or on a modelled planner thread
//! ([`PlannerMode`]).
//!
//! A trial is a pure function of its [`TrialSpec`] (seed included) and the [`StudyConfig`]:
//! the same inputs give bit-identical metrics, whatever the thread or the machine.
//!
//! What the loop models, per control tick of period `dt`:
//! - the tracker delivers an observation when one has arrived (20 Hz, noise, latency);
//! - the controller reports its state every `link.state_period` (the simulated FANUC
//!   controller sends JOINT_POSITION about every 24 ms), so the measured state has a realistic
//!   age, plus the link's transport latency;
//! - the session's setpoint goes to the controller when it takes the next point (one point in
//!   flight, [`crate::motion::JointMotion::ready_for_next`], and with [`StudyConfig::as_run`]
//!   the acknowledgement pacing and one-slot mailbox of the FANUC client);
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

use std::sync::Arc;

use crate::cell::{CellConfig, CellError, HumanObservation};
use crate::cfs::CfsPlanner;
use crate::geometry::{Capsule, HumanRadii, capsule_capsule};
use crate::metrics::TrialMetrics;
use crate::motion::MotionLimits;
use crate::predict::{PredictorKind, TrainedModels};
use crate::robot::{LinkPoses, RobotModel};
use crate::session::{EfficiencyReference, Session, SessionInput};
use crate::sim::HumanMotion;
use crate::sim::controller_link::{LinkModel, SimulatedLink};
use crate::sim::planner::PlannerModel;
use crate::sim::sensing::{KinectSensor, SensorParams};
use crate::workcell::Workcell;

/// How replans are solved in a study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlannerMode {
    /// Inside the tick that asks (the paper's setting, and the study's historical one).
    InTick,
    /// On a modelled planner thread whose replies arrive this many seconds after the solve
    /// started ([`crate::sim::planner::PlannerModel`]), as in `serocs run`.
    Thread {
        /// Modelled solve time, s.
        solve_time: f64,
    },
}

/// Everything that is the same across the trials of one study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyConfig {
    /// The cell's configuration (its predictor kind is overridden per trial).
    pub cell: CellConfig,
    /// The simulated tracker.
    pub sensor: SensorParams,
    /// Joint limits of the simulated arm.
    pub motion_limits: MotionLimits,
    /// The controller link model (state period, latencies, speed override, injected faults).
    pub link: LinkModel,
    /// Where replans are solved.
    pub planner: PlannerMode,
    /// Length of a trial, s.
    pub duration: f64,
    /// Radii of the true human used for the safety metric, m.
    pub human_radii: HumanRadii,
}

impl StudyConfig {
    /// The study's defaults around a cell configuration: the ideal link and in-tick planning.
    pub fn new(cell: CellConfig) -> Self {
        Self {
            human_radii: cell.ssa.radii,
            cell,
            sensor: SensorParams::default(),
            motion_limits: MotionLimits::lrmate200id7l(),
            link: LinkModel::ideal(),
            planner: PlannerMode::InTick,
            duration: 16.0,
        }
    }

    /// The same study with the link and planner as `serocs run` has them: the FANUC client's
    /// mailbox and acknowledgement pacing ([`LinkModel::as_run`]) and replans on a planner
    /// thread taking `solve_time` seconds.
    pub fn as_run(mut self, solve_time: f64) -> Self {
        self.link = LinkModel {
            faults: self.link.faults.clone(),
            ..LinkModel::as_run()
        };
        self.planner = PlannerMode::Thread { solve_time };
        self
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

impl Reference {
    /// The reference in the form the session scores efficiency with.
    pub fn efficiency(&self, period: f64) -> EfficiencyReference {
        EfficiencyReference {
            d_rt: self.d_rt,
            period,
            targets: self.targets.clone(),
        }
    }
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

/// The simulation loop behind [`run_trial`] and [`reference_run`]: the [`Session`] driven in
/// virtual time by the simulated link, the tracker and (when configured) the planner thread
/// model — the same `tick` `serocs run` drives over sockets.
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
    cell_cfg.plan_in_tick = cfg.planner == PlannerMode::InTick;
    // The cell commands for the speed the simulated controller really moves at.
    cell_cfg.speed_override = cell_cfg.speed_override.min(cfg.link.speed_override);
    let dt = cell_cfg.period;
    let mut planner = match cfg.planner {
        PlannerMode::InTick => None,
        PlannerMode::Thread { solve_time } => Some(PlannerModel::new(
            CfsPlanner::new(model, &workcell.obstacles, cell_cfg.cfs.clone())?,
            solve_time,
        )),
    };
    let efficiency = reference.map(|r| Arc::new(r.efficiency(dt)));
    let mut session = Session::new(model.clone(), workcell, models, cell_cfg, efficiency)?;

    let mut link = SimulatedLink::new(cfg.link.clone(), cfg.motion_limits, workcell.task.idle.q);
    let mut sensor = KinectSensor::new(cfg.sensor, spec.seed);
    let mut poses = LinkPoses::default();
    let mut reply = None;

    let ticks = (cfg.duration / dt).round() as u64;
    for k in 0..ticks {
        let t = k as f64 * dt;
        link.poll(t);
        let (state, status) = link.report(t);
        let observation = human
            .and_then(|h| sensor.poll(t, h))
            .map(|o| HumanObservation {
                t_capture: o.t_capture,
                wrist: o.wrist,
                elbow: o.elbow,
                action: o.action,
            });
        if let Some(p) = planner.as_mut() {
            reply = p.poll(t);
        }
        // Scored against the truth at the tick: the true arm and the true human now.
        let truth = match human {
            Some(h) => {
                model.forward_kinematics(&link.arm().positions, &mut poses);
                true_distance(&poses, h.wrist(t), h.elbow(t), &cfg.human_radii)
            }
            None => f64::INFINITY,
        };
        let input = SessionInput {
            link: status,
            plan_reply: reply.take(),
            truth_min_distance: Some(truth),
            ..SessionInput::at(t, state, observation.as_slice())
        };
        let out = session.tick(&input);
        if let (Some(p), Some(request)) = (planner.as_mut(), out.plan_request) {
            p.submit(t, request);
        }
        link.command(t, &out.motion, out.clear_link_fault);
        link.step(dt);
        if let Some(targets) = record_targets.as_deref_mut()
            && let Some(cell) = session.cell()
        {
            targets.push(cell.current_waypoint().flange_position);
        }
    }
    let summary = session.summary();
    let mut metrics = summary.metrics;
    if reference.is_none() {
        // The reference run scores its own distance to the goal it pursues (`D_RT`).
        metrics.mean_target_distance = session.own_target_distance();
    }
    Ok(TrialResult {
        spec,
        metrics,
        replans: summary.replans,
        completion_time: summary.first_cycle_done_at,
        task_cycles: summary.task_cycles,
        fallbacks: summary.fallbacks,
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
