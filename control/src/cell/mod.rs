//! The closed-loop cell: one sans-IO control step of the SERoCS loop of §IV-B.
//!
//! Every tick [`Cell::step`] takes the time, the robot's measured joint state and the newest
//! human observation (when one arrived) and runs, in order:
//!
//! 1. **T1, cognition**: the §IV-C pre-filter and the predictor ([`crate::predict`]) on each new
//!    observation; the predictor adapts online when it is an adaptive one.
//! 2. **Fault checks**: controller link, e-stop, stale or lost human tracking, an invalid
//!    prediction, a missed deadline — each with a defined behaviour (below).
//! 3. **T3, long term**: the CFS planner ([`crate::cfs`]) replans on a new task waypoint or when
//!    the human comes closer than the replan distance (the paper's rule, §IV-B step 2).
//! 4. **T3, short term**: the safe set algorithm ([`crate::ssa`]) projects the plan-tracking
//!    command onto the safe set for the current and the predicted human positions.
//! 5. **Output**: a joint position setpoint and velocity for the controller, and a
//!    [`Telemetry`] record.
//!
//! `serocs run` drives exactly this step over sockets and the closed-loop study drives it in
//! simulation: there is one copy of the control logic.
//!
//! ## Faults and their defined behaviour
//! | fault | behaviour |
//! |---|---|
//! | controller link lost, state stale, e-stop | hold: zero velocity, setpoint = measured position; replan once fresh again |
//! | human not seen for `human_stale_after` | hold the human at its last position with a margin growing at `human_speed_bound` |
//! | human not seen for `human_lost_after` | stop (zero velocity) until tracking returns |
//! | prediction NaN, inf or farther than `prediction_max_jump` from the human | ignore the prediction this tick (no-prediction behaviour) and widen the margin by `invalid_prediction_margin` |
//! | missed deadline (late tick, or skipped deadlines counted by the driver) | flagged; the SSA uses the real elapsed time since the last tick, so its one-step bound still holds |
//! | no feasible SSA command | the SSA's own fallback (retreat along the distance gradient or stop), flagged |
//! | robot–human distance below `ssa.d_stop`, or contact | protective stop: hold (zero velocity, setpoint = measured) this tick; resume, from the measured position, once the distance has stayed above `ssa.d_min` for `ssa.resume_after_s` |
//!
//! ## The setpoint
//! The FANUC driver executes joint *position* targets, so the cell integrates the safe velocity
//! `u` into a setpoint `q_c ← q_c + u·dt` (clamped to the joint limits) and sends `(q_c, u)`. The
//! setpoint is re-synchronised to the measured position whenever control (re)starts, and held
//! within `max_setpoint_lead` of it so a slow arm is never commanded far ahead of where it is.
//!
//! After [`Cell::new`] a step allocates nothing, except a CFS replan solved inside the step
//! ([`CellConfig::plan_in_tick`]), whose QP solver is built per solve; with `plan_in_tick` off
//! the replan leaves as a [`PlanRequest`] and no step allocates
//! (`control/tests/session_no_alloc.rs`).
//!
//! The cell's seams are its submodules: `human` (the human gate and the human states the
//! planners see), `scoring` (the prediction against what happened), `report` (the telemetry
//! record), `config` (its parameters); the task's progress is [`crate::task::TaskProgress`]
//! (the task is data: `docs/tasks/fetch.toml`), the replan trigger
//! [`crate::cfs::ReplanTrigger`] and the hand-off [`crate::replan`].

use nalgebra::Vector3;

use crate::cfs::{CfsParamError, CfsPlanner, Plan, PlanSource, ReplanTrigger};
use crate::predict::{OnlinePredictor, PredictError, TrainedModels};
use crate::replan::{PlanReply, PlanRequest};
use crate::robot::{DOF, JointVector, LinkPoses, RobotModel};
use crate::ssa::{SafetyController, SsaParamError};
use crate::task::{SETTLE_SPEED, TaskProgress};
use crate::telemetry::{LinkTelemetry, Telemetry, TimingTelemetry, fault};
use crate::trajectory::{FollowParams, Trajectory, TrajectoryFollower};
use crate::workcell::{Waypoint, Workcell};

mod config;
mod gate;
mod human;
mod report;
mod scoring;

use config::validate;
pub use config::{
    CellConfig, FAULT_AFTER_S, HUMAN_WORKSPACE_LIMIT_M, SETPOINT_LEAD_TIME, STALE_STOP_TIME,
    STATE_STALE_AFTER_S,
};
pub use gate::FUTURE_TOLERANCE_S;
use scoring::PredictionScorer;

/// Checks a cell configuration without building a cell (the same checks as [`Cell::new`]).
pub fn validate_config(cfg: &CellConfig) -> Result<(), CellError> {
    Ok(validate(cfg)?)
}

/// Why a cell could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    /// Parameters are out of range: every problem, each with its key path
    /// (`ssa.d_min: must be > 0, got 0; cfs.horizon: …`).
    #[error("{0}")]
    Params(#[from] crate::params::ParamErrors),
    /// The predictor could not be built.
    #[error("predictor: {0}")]
    Predict(#[from] PredictError),
    /// The safety controller parameters are invalid.
    #[error("ssa: {0}")]
    Ssa(#[from] SsaParamError),
    /// The planner parameters are invalid.
    #[error("cfs: {0}")]
    Cfs(#[from] CfsParamError),
}

/// The robot's measured joint state as the controller reported it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Joint positions, rad.
    pub q: JointVector,
    /// Joint velocities, rad/s (estimated when the controller reports none).
    pub qd: JointVector,
    /// Age of the measurement at the tick, s.
    pub age: f64,
}

/// One human observation, as the tracker delivered it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanObservation {
    /// Capture time on the cell clock, s.
    pub t_capture: f64,
    /// Right wrist, `base_link`, m.
    pub wrist: Vector3<f64>,
    /// Right elbow when tracked, m.
    pub elbow: Option<Vector3<f64>>,
    /// Action label.
    pub action: u32,
}

/// Everything the cell needs for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellInput {
    /// Cell time, s (monotonic).
    pub t: f64,
    /// The latest measured robot state, if any has arrived.
    pub robot: Option<MeasuredState>,
    /// A human observation that arrived since the last tick.
    pub human: Option<HumanObservation>,
    /// The controller can move the arm (link up, drives on, no e-stop).
    pub motion_possible: bool,
    /// The controller reports an e-stop.
    pub estop: bool,
    /// Health of the controller link (copied into telemetry).
    pub link: LinkTelemetry,
    /// Timing of the previous tick, as measured by the driver (copied into telemetry).
    pub timing: TimingTelemetry,
    /// External faults the driver raises (e.g. [`fault::ROS_DOWN`], [`fault::LCM_DOWN`]).
    pub external_faults: u32,
    /// Faults the session raises that hold the arm ([`HOLDING_FAULTS`]: an operator stop, a
    /// latched fault): reported as active, and the arm holds while any is set.
    pub holds: u32,
}

/// The session-level faults that hold the arm when passed in [`CellInput::holds`].
pub const HOLDING_FAULTS: u32 = fault::OPERATOR_STOP | fault::FAULT_LATCHED;

impl CellInput {
    /// An input with a state and nothing else, the link healthy.
    pub fn at(t: f64, robot: Option<MeasuredState>, human: Option<HumanObservation>) -> Self {
        Self {
            t,
            robot,
            human,
            motion_possible: true,
            estop: false,
            link: LinkTelemetry {
                connected: true,
                motion_possible: true,
                ..LinkTelemetry::default()
            },
            timing: TimingTelemetry::default(),
            external_faults: 0,
            holds: 0,
        }
    }
}

/// The command for the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellCommand {
    /// Joint position setpoint, rad.
    pub q: JointVector,
    /// Joint velocity at the setpoint, rad/s.
    pub qd: JointVector,
    /// The cell wants the arm held (a fault is active): send a stop, not a motion point.
    pub hold: bool,
}

/// The closed-loop cell. Build once; call [`Cell::step`] every tick.
#[derive(Debug)]
pub struct Cell {
    cfg: CellConfig,
    model: RobotModel,
    task: TaskProgress,
    predictor: OnlinePredictor,
    ssa: SafetyController,
    cfs: CfsPlanner,
    trigger: ReplanTrigger,
    poses: LinkPoses,
    flange: (usize, nalgebra::Isometry3<f64>),
    telemetry: Telemetry,
    // Human state.
    last_obs: Option<HumanObservation>,
    resampler: gate::Resampler,
    /// Time of the first step: the start grace of `human_lost` counts from it.
    started_at: Option<f64>,
    last_filtered: Option<(f64, Vector3<f64>)>,
    velocity: Vector3<f64>,
    scorer: PredictionScorer,
    // Robot state.
    setpoint: Option<JointVector>,
    last_t: Option<f64>,
    controlling: bool,
    /// A protective stop is in force, and since when the distance has been above `d_min`.
    in_protective_stop: bool,
    clear_since: Option<f64>,
    // Planning outside the tick (`plan_in_tick == false`).
    plan_request: Option<PlanRequest>,
    requests_issued: u64,
    reply_accepted: u64,
    cold_request: bool,
    stale_replies: u64,
    reply_taken: bool,
    /// The lab's trajectories instead of the task ([`Cell::follow_external`]).
    external: Option<TrajectoryFollower>,
}

impl Cell {
    /// Builds the cell: validates every parameter, builds the predictor from `models`, the
    /// safety controller and the planner for `model` in `workcell`.
    pub fn new(
        model: RobotModel,
        workcell: &Workcell,
        models: &TrainedModels,
        cfg: CellConfig,
    ) -> Result<Self, CellError> {
        validate(&cfg)?;
        let predictor = OnlinePredictor::new(cfg.predictor, models, &cfg.predict)?;
        // The SSA may not command more than the controller executes (its real speed).
        let mut ssa_params = cfg.ssa.clone();
        ssa_params.velocity_scale = ssa_params.velocity_scale.min(cfg.speed_override);
        ssa_params.retreat_scale = ssa_params.retreat_scale.min(cfg.speed_override);
        let ssa = SafetyController::new(&model, ssa_params)?;
        let cfs = CfsPlanner::new(&model, &workcell.obstacles, cfg.cfs.clone())?;
        let trigger = ReplanTrigger::new(cfg.replan_distance, cfg.replan_interval);
        let flange = model.flange();
        let telemetry = Telemetry::empty(cfg.predictor.name());
        Ok(Self {
            task: TaskProgress::new(&workcell.resolved_task),
            predictor,
            ssa,
            cfs,
            trigger,
            poses: LinkPoses::default(),
            flange,
            telemetry,
            last_obs: None,
            resampler: gate::Resampler::new(cfg.predict.sample_period),
            started_at: None,
            last_filtered: None,
            velocity: Vector3::zeros(),
            scorer: PredictionScorer::new(),
            setpoint: None,
            last_t: None,
            controlling: false,
            in_protective_stop: false,
            clear_since: None,
            plan_request: None,
            requests_issued: 0,
            reply_accepted: 0,
            cold_request: true,
            stale_replies: 0,
            reply_taken: false,
            external: None,
            model,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CellConfig {
        &self.cfg
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The latest telemetry record.
    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    /// The record, for the session's own fields (record number, clock origin, state).
    pub(crate) fn telemetry_mut(&mut self) -> &mut Telemetry {
        &mut self.telemetry
    }

    /// The plan in force.
    pub fn plan(&self) -> &Plan {
        self.cfs.current()
    }

    /// The task goal being pursued.
    pub fn current_waypoint(&self) -> Waypoint {
        self.task.goal().waypoint()
    }

    /// The task's progress (goal, dwell, passes).
    pub fn task(&self) -> &TaskProgress {
        &self.task
    }

    /// Time at which the first full pass of the fetching task completed.
    pub fn first_cycle_done_at(&self) -> Option<f64> {
        self.task.first_cycle_done_at()
    }

    /// Forward kinematics of the measured joints of the last tick (what `finish` computed for
    /// the flange), so publishers need not repeat it.
    pub fn link_poses(&self) -> &LinkPoses {
        &self.poses
    }

    /// The predictor.
    pub fn predictor(&self) -> &OnlinePredictor {
        &self.predictor
    }

    /// The replan the cell asks for, if it asked since the last call (only with
    /// [`CellConfig::plan_in_tick`] off). Solve it with [`crate::replan::solve`] and give the
    /// reply to [`accept_plan`](Self::accept_plan).
    pub fn take_plan_request(&mut self) -> Option<PlanRequest> {
        self.plan_request.take()
    }

    /// Takes a solved replan. A reply older than one already taken, or planned towards a goal
    /// that is no longer in force, is dropped and counted ([`stale_plan_replies`](Self::stale_plan_replies)).
    /// A reply that did not find a feasible plan of its own (previous plan or hold) leaves the
    /// plan in force as it is and is flagged as not converged, like an in-tick replan. Call
    /// between ticks; the next tick's telemetry reports the replan.
    pub fn accept_plan(&mut self, reply: &PlanReply) {
        if reply.id <= self.reply_accepted || reply.id > self.requests_issued {
            self.stale_replies += 1;
            return;
        }
        let outcome = &reply.outcome;
        let goal = self.model.limits().clamp(&self.task.goal().q);
        let usable = matches!(
            outcome.source,
            PlanSource::Converged | PlanSource::LastFeasibleIterate
        );
        if usable && (outcome.plan.goal - goal).amax() > 1e-9 {
            self.stale_replies += 1;
            return;
        }
        self.reply_accepted = reply.id;
        if usable {
            self.cfs.adopt(outcome.plan);
        }
        self.reply_taken = true;
        self.record_plan(outcome.iterations, outcome.source == PlanSource::Converged);
    }

    /// Feeds one human observation ahead of the next [`step`](Self::step) at `now`: the
    /// plausibility gate (non-finite, future, stale, out of order, out of bounds, too fast:
    /// rejected and counted by reason, and a plausibility rejection restarts the predictor's
    /// window), then, resampled onto the predictor's period, the filter, the adaptation and
    /// the prediction. A driver with several samples since the last tick feeds them all,
    /// oldest first; the newest accepted one is the human's current observation.
    pub fn observe(&mut self, now: f64, obs: &HumanObservation) {
        self.observe_human(now, obs);
    }

    /// Continues the counters of a record published before this cell existed (a session that
    /// waited for its models): the tick count, the time and the faults raised.
    pub fn carry_over(&mut self, earlier: &Telemetry) {
        self.telemetry.tick = earlier.tick;
        self.telemetry.t = earlier.t;
        self.telemetry.faults = earlier.faults;
        self.telemetry.human.observations = earlier.human.observations;
        self.telemetry.human.rejected = earlier.human.rejected;
        self.telemetry.human.rejected_by_reason = earlier.human.rejected_by_reason;
        self.telemetry.record = earlier.record;
        self.telemetry.unix_origin_ns = earlier.unix_origin_ns;
        self.telemetry.robot.state_seq = earlier.robot.state_seq;
        self.telemetry.robot.state_received_at = earlier.robot.state_received_at;
    }

    /// From now on the cell follows external trajectories ([`crate::trajectory`]) instead of
    /// its task: it holds where control starts until [`start_trajectory`](Self::start_trajectory),
    /// follows each trajectory in time under the safety controller, and holds after it. The
    /// CFS planner is not used in this mode (no replans are requested). Allocates the
    /// follower's point buffer: call before the first tick.
    pub fn follow_external(&mut self, params: FollowParams) {
        self.external = Some(TrajectoryFollower::new(params));
    }

    /// The trajectory follower, when the cell follows external trajectories.
    pub fn follower(&self) -> Option<&TrajectoryFollower> {
        self.external.as_ref()
    }

    /// Starts `trajectory` under the driver's `id`, preempting the one in progress. Returns
    /// false (and does nothing) when the cell does not follow external trajectories. Copies
    /// the points; does not allocate.
    pub fn start_trajectory(&mut self, id: u64, trajectory: &Trajectory) -> bool {
        let Some(f) = self.external.as_mut() else {
            return false;
        };
        f.start(id, trajectory);
        true
    }

    /// Cancels the trajectory in progress: the arm holds at the setpoint of the last tick
    /// (where the controller is already going: no jump), or where it was measured when the
    /// cell was holding anyway.
    pub fn cancel_trajectory(&mut self) {
        let at = self
            .setpoint
            .unwrap_or_else(|| JointVector::from(self.telemetry.robot.q));
        if let Some(f) = self.external.as_mut() {
            f.cancel(at);
        }
    }

    /// Plan replies dropped as stale by [`accept_plan`](Self::accept_plan).
    pub fn stale_plan_replies(&self) -> u64 {
        self.stale_replies
    }

    /// Whether the cell is in a protective stop ([`fault::PROTECTIVE_STOP`]).
    pub fn in_protective_stop(&self) -> bool {
        self.in_protective_stop
    }

    /// The protective-stop rule (ISO/TS 15066 speed and separation monitoring), given the
    /// robot–human distance `d` of this tick: stop at once when `d < ssa.d_stop` (contact,
    /// `d < 0`, included; a non-finite distance with a human present counts as contact), end
    /// the stop only once `d > ssa.d_min` has held for `ssa.resume_after_s`. `d` is the SSA's
    /// distance to the *current* human, which carries the stale-tracking margin: a human that
    /// may have walked in unseen is treated as close, and once tracking is lost the cell stops
    /// for that reason instead; fresh tracking removes the margin, so the stop ends.
    fn protective_stop(&mut self, t: f64, d: f64, human: bool) -> bool {
        let p = &self.cfg.ssa;
        if human && (d.is_nan() || d < p.d_stop) {
            self.in_protective_stop = true;
            self.clear_since = None;
        } else if self.in_protective_stop {
            // Only a measured distance counts towards resuming: while no human state is
            // known (tracking lost) the wait does not run.
            if human && d > p.d_min {
                let since = *self.clear_since.get_or_insert(t);
                if t - since >= p.resume_after_s {
                    self.in_protective_stop = false;
                    self.clear_since = None;
                    // Restart as after any hold: setpoint from the measured joints, replan.
                    self.controlling = false;
                }
            } else {
                self.clear_since = None;
            }
        }
        self.in_protective_stop
    }

    /// One control tick. Allocates only for a replan solved in the tick (module docs).
    pub fn step(&mut self, input: &CellInput) -> CellCommand {
        let t = input.t;
        let dt_nominal = self.cfg.period;
        // A late tick means more time passed: the SSA bound must cover the real step.
        let dt = self
            .last_t
            .map(|lt| (t - lt).max(dt_nominal))
            .unwrap_or(dt_nominal);
        // The setpoint advances by the time that passed, at most one nominal period: a tick the
        // driver starts early (on a fresh controller state, between deadlines) moves it only
        // that far, and a late one does not make it jump. (Periodic ticks, whose spacing equals
        // the period up to rounding, step by exactly the period.)
        let setpoint_step = match self.last_t {
            Some(lt) if t - lt < dt_nominal * (1.0 - 1e-9) => (t - lt).max(0.0),
            _ => dt_nominal,
        };
        self.last_t = Some(t);
        self.started_at.get_or_insert(t);
        let mut faults = input.external_faults
            & (fault::ROS_DOWN | fault::LCM_DOWN | fault::RECORD_FAILED)
            | input.holds & HOLDING_FAULTS;
        // A late tick (jitter beyond a period), or deadlines the driver's scheduler skipped
        // since the last tick (a scheduler that skips reports small jitter after a stall).
        if input.timing.jitter > dt_nominal
            || input.timing.deadline_misses > self.telemetry.timing.deadline_misses
        {
            faults |= fault::DEADLINE_MISSED;
        }

        self.telemetry.t = t;
        self.telemetry.tick += 1;
        self.telemetry.link = input.link;
        self.telemetry.timing = input.timing;

        // 1. T1: filter, adapt, predict on a new observation.
        if let Some(obs) = input.human {
            self.observe_human(t, &obs);
        }

        // 2. Human tracking state: stale or lost, the margin, the current and predicted
        //    human states for the safety controller and the planner.
        let view = self.human_view(t);
        faults |= view.faults;
        let (margin, human_lost, n_humans) = (view.margin, view.lost, view.len);
        let (humans, occupancy) = (view.states, view.occupancy);
        // Set before a hold returns too, so the margin in force is what a held tick reports.
        self.telemetry.human.margin = margin;
        self.telemetry.safety.stale_speed_scale = 1.0;

        // Robot state and link.
        let fresh = input
            .robot
            .filter(|s| s.age <= self.cfg.state_stale_after && s.q.iter().all(|v| v.is_finite()));
        if input.estop {
            faults |= fault::ESTOP;
        }
        if fresh.is_none() || (!input.motion_possible && !input.estop) {
            faults |= fault::LINK_LOST;
        }
        let held = input.holds & HOLDING_FAULTS != 0;
        let Some(state) = fresh.filter(|_| input.motion_possible && !input.estop && !held) else {
            // Hold: nothing to command safely but "stay where you are".
            self.controlling = false;
            self.setpoint = None;
            let q = input.robot.map(|s| s.q).unwrap_or_else(JointVector::zeros);
            if let Some(f) = self.external.as_mut() {
                f.step_held(t, &q);
            }
            return self.finish(
                t,
                faults,
                q,
                input.robot.map(|s| s.qd),
                q,
                JointVector::zeros(),
                true,
                None,
            );
        };
        let q = state.q;
        let restarting = !self.controlling;
        if restarting {
            // (Re)start: resynchronise the setpoint and replan from where the arm is.
            self.controlling = true;
            self.setpoint = Some(q);
            self.trigger = ReplanTrigger::new(self.cfg.replan_distance, self.cfg.replan_interval);
            self.cfs.reset();
            self.cold_request = true;
            if !self.cfg.plan_in_tick {
                // Until the first reply, hold here rather than track a plan made before.
                self.cfs.adopt(Plan::hold(t, &q, self.cfg.cfs.dt));
            }
        }

        // Task progress (external trajectories have their own, below).
        let external = self.external.is_some();
        if !external {
            self.task.update(
                t,
                &state.q,
                &state.qd,
                self.cfg.goal_tolerance,
                SETTLE_SPEED,
            );
        }
        let goal = self.task.goal().q;

        // 3. T3 long term: replan on a new goal or a close human.
        let last_min = self.telemetry.safety.min_distance;
        let mut replanned = std::mem::take(&mut self.reply_taken);
        // A plan that ran out short of its goal is replanned, else the arm would wait there.
        let spent =
            t >= self.cfs.current().end_time() && (q - goal).amax() > self.cfg.goal_tolerance;
        let replan_now = !external
            && (self.trigger.should_replan(t, &goal, last_min)
                || (spent && self.trigger.should_retry_spent_plan(t)));
        if replan_now && !self.cfg.plan_in_tick {
            // Planned elsewhere: the plan in force is tracked until the reply comes.
            self.requests_issued += 1;
            self.plan_request = Some(PlanRequest {
                id: self.requests_issued,
                t,
                q0: q,
                qd0: state.qd,
                goal,
                occupancy,
                occupancy_len: n_humans,
                cold: std::mem::take(&mut self.cold_request),
            });
        } else if replan_now {
            let outcome = self
                .cfs
                .plan(t, &q, &state.qd, &goal, &occupancy[..n_humans]);
            replanned = true;
            if outcome.source != PlanSource::Converged {
                faults |= fault::PLAN_NOT_CONVERGED;
            }
            self.record_plan(outcome.iterations, outcome.source == PlanSource::Converged);
        } else if !self.telemetry.plan.converged && self.telemetry.plan.replans > 0 {
            faults |= fault::PLAN_NOT_CONVERGED;
        }

        // 4. T3 short term: track the plan, project onto the safe set.
        let (q_ref, qd_ref) = match self.external.as_mut() {
            Some(f) => {
                let close = last_min < self.cfg.replan_distance || self.in_protective_stop;
                f.step(t, &q, &state.qd, close)
            }
            None => self.cfs.current().sample(t + dt_nominal),
        };
        let u_ref = qd_ref + (q_ref - q) * self.cfg.tracking_gain;
        self.ssa.set_velocity(&state.qd);
        let ssa = self.ssa.project(&q, &u_ref, &humans[..n_humans], dt);
        let mut u = ssa.u;
        if ssa.fallback {
            faults |= fault::SSA_FALLBACK;
        }
        let mut hold = false;
        if human_lost {
            u = JointVector::zeros();
            hold = true;
        }
        if self.protective_stop(t, ssa.min_distance, n_humans > 0) {
            faults |= fault::PROTECTIVE_STOP;
            u = JointVector::zeros();
            hold = true;
        }
        // Stale tracking: the speed bound of docs/faults.md (the arm at rest before the
        // human's worst-case envelope can reach it). It scales the command and the setpoint's
        // lead alike, so the arm cannot run on to a lead taken at full speed.
        let stale_scale = if view.faults & fault::HUMAN_STALE != 0 && !human_lost {
            self.stale_speed_scale(t, &q, &u, dt)
        } else {
            1.0
        };
        self.telemetry.safety.stale_speed_scale = stale_scale;
        if stale_scale < 1.0 {
            u *= stale_scale;
        }
        if stale_scale == 0.0 {
            hold = true;
            // Restart as after any hold once the bound lets the arm move again.
            self.controlling = false;
        }

        // 5. The setpoint.
        let limits = self.model.limits();
        let mut sp = self.setpoint.unwrap_or(q) + u * setpoint_step;
        for j in 0..DOF {
            let lead = self.cfg.setpoint_lead(limits.velocity[j]) * stale_scale;
            sp[j] = sp[j].clamp(q[j] - lead, q[j] + lead);
        }
        if restarting {
            // The first setpoint of a (re)start stays within RESYNC_BOUND of the measured arm,
            // and its velocity says how far it actually leads (no jump, no hidden lead).
            let bound = crate::session::RESYNC_BOUND;
            for j in 0..DOF {
                sp[j] = sp[j].clamp(q[j] - bound, q[j] + bound);
            }
        }
        let sp = limits.clamp_command(&sp);
        if restarting && setpoint_step > 0.0 {
            u = (sp - q) / setpoint_step;
        }
        self.setpoint = Some(sp);
        let sp = if self.in_protective_stop {
            // Held where the arm is: the setpoint must not keep a lead the arm would still
            // run to, and control restarts from here once the stop ends.
            self.setpoint = Some(q);
            q
        } else {
            sp
        };

        // Telemetry of the safety controller.
        let s = &mut self.telemetry.safety;
        s.phi_max = ssa.phi_max;
        s.min_distance = ssa.min_distance;
        s.active_constraints = ssa.active as u32;
        s.intervened = ssa.intervened;
        s.fallback = ssa.fallback;
        if ssa.intervened {
            s.interventions += 1;
        }
        if let Some(c) = ssa.closest {
            s.closest_robot = c.robot_point;
            s.closest_human = c.human_point;
            s.closest_link = c.link as u32;
        }
        self.telemetry.plan.replanned = replanned;
        self.finish(t, faults, q, Some(state.qd), sp, u, hold, Some(state.age))
    }
}
