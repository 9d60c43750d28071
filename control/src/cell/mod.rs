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
//!
//! ## The setpoint
//! The FANUC driver executes joint *position* targets, so the cell integrates the safe velocity
//! `u` into a setpoint `q_c ← q_c + u·dt` (clamped to the joint limits) and sends `(q_c, u)`. The
//! setpoint is re-synchronised to the measured position whenever control (re)starts, and held
//! within `max_setpoint_lead` of it so a slow arm is never commanded far ahead of where it is.
//!
//! Nothing here allocates after [`Cell::new`].

use nalgebra::Vector3;

use crate::cfs::{CfsParamError, CfsPlanner, Plan, PlanSource, ReplanTrigger};
use crate::predict::{MAX_HORIZON, OnlinePredictor, PredictError, PredictorKind, TrainedModels};
use crate::replan::{PlanReply, PlanRequest};
use crate::robot::{DOF, JointVector, LinkPoses, RobotModel};
use crate::ssa::{HumanState, MAX_HUMAN_STATES, SafetyController, SsaParamError};
use crate::telemetry::{
    LinkTelemetry, MAX_PLAN_POINTS, MAX_PREDICTION_STEPS, Telemetry, TimingTelemetry, fault,
};
use crate::workcell::{Waypoint, Workcell};

mod config;

pub use config::CellConfig;
use config::validate;

/// Checks a cell configuration without building a cell (the same checks as [`Cell::new`]).
pub fn validate_config(cfg: &CellConfig) -> Result<(), CellError> {
    validate(cfg)
}

/// Why a cell could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    /// A cell parameter is out of range.
    #[error("cell.{key}: {why}")]
    Param {
        /// The parameter.
        key: &'static str,
        /// What is wrong with it.
        why: String,
    },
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
}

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

/// Number of predictions kept for scoring against what happened.
const SCORE_DEPTH: usize = MAX_HORIZON + 1;

/// The closed-loop cell. Build once; call [`Cell::step`] every tick.
#[derive(Debug)]
pub struct Cell {
    cfg: CellConfig,
    model: RobotModel,
    waypoints: [Waypoint; 5],
    predictor: OnlinePredictor,
    ssa: SafetyController,
    cfs: CfsPlanner,
    trigger: ReplanTrigger,
    poses: LinkPoses,
    flange: (usize, nalgebra::Isometry3<f64>),
    telemetry: Telemetry,
    // Human state.
    last_obs: Option<HumanObservation>,
    last_filtered: Option<(f64, Vector3<f64>)>,
    velocity: Vector3<f64>,
    // Prediction scoring: predictions by the sample count they were made at, and filtered
    // positions by sample count, both in rings.
    samples: u64,
    past_predictions: [Option<[Vector3<f64>; MAX_HORIZON]>; SCORE_DEPTH],
    past_filtered: [Vector3<f64>; SCORE_DEPTH],
    // Robot state.
    setpoint: Option<JointVector>,
    last_t: Option<f64>,
    controlling: bool,
    phase: usize,
    dwell_since: Option<f64>,
    task_cycles: u32,
    first_cycle_done_at: Option<f64>,
    // Planning outside the tick (`plan_in_tick == false`).
    plan_request: Option<PlanRequest>,
    requests_issued: u64,
    reply_accepted: u64,
    cold_request: bool,
    stale_replies: u64,
    reply_taken: bool,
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
        let ssa = SafetyController::new(&model, cfg.ssa.clone())?;
        let cfs = CfsPlanner::new(&model, &workcell.obstacles, cfg.cfs.clone())?;
        let trigger = ReplanTrigger::new(cfg.replan_distance, cfg.replan_interval);
        let flange = model.flange();
        let telemetry = Telemetry::empty(cfg.predictor.name());
        Ok(Self {
            waypoints: workcell.task.sequence(),
            predictor,
            ssa,
            cfs,
            trigger,
            poses: LinkPoses::default(),
            flange,
            telemetry,
            last_obs: None,
            last_filtered: None,
            velocity: Vector3::zeros(),
            samples: 0,
            past_predictions: [None; SCORE_DEPTH],
            past_filtered: [Vector3::zeros(); SCORE_DEPTH],
            setpoint: None,
            last_t: None,
            controlling: false,
            phase: 0,
            dwell_since: None,
            task_cycles: 0,
            first_cycle_done_at: None,
            plan_request: None,
            requests_issued: 0,
            reply_accepted: 0,
            cold_request: true,
            stale_replies: 0,
            reply_taken: false,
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

    /// The plan in force.
    pub fn plan(&self) -> &Plan {
        self.cfs.current()
    }

    /// The task waypoint being pursued.
    pub fn current_waypoint(&self) -> &Waypoint {
        &self.waypoints[self.phase]
    }

    /// Time at which the first full pass of the fetching task completed.
    pub fn first_cycle_done_at(&self) -> Option<f64> {
        self.first_cycle_done_at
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
        let goal = self.model.limits().clamp(&self.waypoints[self.phase].q);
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

    /// Feeds one human observation (filter, adapt, predict) ahead of the next [`step`](Self::step);
    /// a driver with several samples since the last tick feeds them all, oldest first. A
    /// non-finite or out-of-order sample is rejected and counted.
    pub fn observe(&mut self, obs: &HumanObservation) {
        self.observe_human(obs);
    }

    /// Continues the counters of a record published before this cell existed (a session that
    /// waited for its models): the tick count, the time and the faults raised.
    pub fn carry_over(&mut self, earlier: &Telemetry) {
        self.telemetry.tick = earlier.tick;
        self.telemetry.t = earlier.t;
        self.telemetry.faults = earlier.faults;
        self.telemetry.human.observations = earlier.human.observations;
    }

    /// Plan replies dropped as stale by [`accept_plan`](Self::accept_plan).
    pub fn stale_plan_replies(&self) -> u64 {
        self.stale_replies
    }

    /// One control tick. Never allocates.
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
        let mut faults = input.external_faults & (fault::ROS_DOWN | fault::LCM_DOWN);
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
            self.observe_human(&obs);
        }

        // 2. Human tracking state.
        let age = self
            .last_obs
            .map(|o| t - o.t_capture)
            .unwrap_or(f64::INFINITY);
        let mut margin = 0.0;
        let mut human_lost = false;
        if self.cfg.require_human || self.last_obs.is_some() {
            if age > self.cfg.human_lost_after {
                faults |= fault::HUMAN_LOST;
                human_lost = self.cfg.require_human || self.last_obs.is_some();
            } else if age > self.cfg.human_stale_after {
                faults |= fault::HUMAN_STALE;
                margin += self.cfg.human_speed_bound * (age - self.cfg.human_stale_after);
            }
        }

        // Prediction validity.
        let mut humans = [HumanState::wrist_at(Vector3::zeros()); MAX_HUMAN_STATES];
        let mut n_humans = 0;
        let mut occupancy = [(0.0, HumanState::wrist_at(Vector3::zeros())); MAX_HUMAN_STATES];
        let prediction_ok = self.prediction_usable();
        if self.cfg.predictor != PredictorKind::NoPrediction
            && !prediction_ok
            && self.last_obs.is_some()
            && self.predictor.prediction().is_some()
        {
            faults |= fault::PREDICTION_INVALID;
            margin += self.cfg.invalid_prediction_margin;
        }
        if let Some(obs) = self.last_obs {
            let current = HumanState {
                wrist: obs.wrist,
                wrist_velocity: self.velocity,
                elbow: obs.elbow,
                elbow_velocity: self.velocity,
                margin,
                time_ahead: 0.0,
            };
            humans[0] = current;
            occupancy[0] = (obs.t_capture, current);
            n_humans = 1;
            if prediction_ok && let Some(p) = self.predictor.prediction() {
                let step = self.cfg.predict.sample_period;
                let mut prev = obs.wrist;
                for i in 0..p.horizon.min(MAX_HUMAN_STATES - 1) {
                    let at = p.t + (i + 1) as f64 * step;
                    let sigma = if p.has_uncertainty { p.std_dev[i] } else { 0.0 };
                    let state = HumanState {
                        wrist: p.points[i],
                        wrist_velocity: (p.points[i] - prev) / step,
                        elbow: None,
                        elbow_velocity: Vector3::zeros(),
                        margin: margin + self.cfg.uncertainty_sigmas * sigma,
                        time_ahead: (at - t).max(1e-6),
                    };
                    prev = p.points[i];
                    humans[n_humans] = state;
                    occupancy[n_humans] = (at, state);
                    n_humans += 1;
                }
            }
        }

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
        let Some(state) = fresh.filter(|_| input.motion_possible && !input.estop) else {
            // Hold: nothing to command safely but "stay where you are".
            self.controlling = false;
            self.setpoint = None;
            let q = input.robot.map(|s| s.q).unwrap_or_else(JointVector::zeros);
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
        if !self.controlling {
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

        // Task progress.
        self.advance_task(t, &state);
        let goal = self.waypoints[self.phase].q;

        // 3. T3 long term: replan on a new goal or a close human.
        let last_min = self.telemetry.safety.min_distance;
        let mut replanned = std::mem::take(&mut self.reply_taken);
        // A plan that ran out short of its goal is replanned, else the arm would wait there.
        let spent =
            t >= self.cfs.current().end_time() && (q - goal).amax() > self.cfg.goal_tolerance;
        let replan_now = self.trigger.should_replan(t, &goal, last_min)
            || (spent && self.trigger.should_retry_spent_plan(t));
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
        let (q_ref, qd_ref) = self.cfs.current().sample(t + dt_nominal);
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

        // 5. The setpoint.
        let limits = self.model.limits();
        let mut sp = self.setpoint.unwrap_or(q) + u * setpoint_step;
        for j in 0..DOF {
            let lead = self.cfg.max_setpoint_lead;
            sp[j] = sp[j].clamp(q[j] - lead, q[j] + lead);
        }
        let sp = limits.clamp(&sp);
        self.setpoint = Some(sp);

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
        self.telemetry.human.margin = margin;
        self.finish(t, faults, q, Some(state.qd), sp, u, hold, Some(state.age))
    }

    /// Fills the rest of the telemetry and returns the command.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        t: f64,
        faults: u32,
        q: JointVector,
        qd: Option<JointVector>,
        q_cmd: JointVector,
        qd_cmd: JointVector,
        hold: bool,
        state_age: Option<f64>,
    ) -> CellCommand {
        self.model.forward_kinematics(&q, &mut self.poses);
        let flange = self
            .model
            .frame_pose(&self.poses, self.flange.0, &self.flange.1)
            .translation
            .vector;
        let target = self.waypoints[self.phase].flange_position;
        let r = &mut self.telemetry.robot;
        r.q = q.into();
        r.qd = qd.unwrap_or_else(JointVector::zeros).into();
        r.q_cmd = q_cmd.into();
        r.qd_cmd = qd_cmd.into();
        r.state_age = state_age.unwrap_or(f64::INFINITY);
        r.flange = flange;
        r.target_distance = (flange - target).norm();
        r.task_phase = self.phase as u32;
        r.task_cycles = self.task_cycles;
        if hold {
            let s = &mut self.telemetry.safety;
            s.intervened = false;
            s.fallback = false;
            s.active_constraints = 0;
        }
        let h = &mut self.telemetry.human;
        h.age = self
            .last_obs
            .map(|o| t - o.t_capture)
            .unwrap_or(f64::INFINITY);
        self.telemetry.faults.update(faults);
        CellCommand {
            q: q_cmd,
            qd: qd_cmd,
            hold,
        }
    }

    fn observe_human(&mut self, obs: &HumanObservation) {
        let h = &mut self.telemetry.human;
        let finite = obs.wrist.iter().all(|v| v.is_finite())
            && obs.t_capture.is_finite()
            && obs.elbow.is_none_or(|e| e.iter().all(|v| v.is_finite()));
        let in_order = self.last_obs.is_none_or(|o| obs.t_capture > o.t_capture);
        if !finite || !in_order {
            h.rejected += 1;
            return;
        }
        h.observations += 1;
        h.tracked = true;
        h.wrist_raw = obs.wrist;
        h.elbow = obs.elbow;
        h.action = obs.action;
        self.last_obs = Some(*obs);
        let outcome = self.predictor.observe(obs.t_capture, obs.wrist, obs.action);
        if outcome == crate::predict::ObserveOutcome::Rejected {
            h.rejected += 1;
            return;
        }
        let filtered = self.predictor.filtered();
        h.wrist_filtered = filtered;
        if let Some(f) = filtered {
            // Velocity from consecutive filtered samples; reset across gaps.
            let period = self.cfg.predict.sample_period;
            self.velocity = match self.last_filtered {
                Some((tp, fp)) if obs.t_capture - tp < 1.5 * period => {
                    (f - fp) / (obs.t_capture - tp)
                }
                _ => Vector3::zeros(),
            };
            self.last_filtered = Some((obs.t_capture, f));
            h.velocity = self.velocity;
            self.score_prediction(f);
        }
        self.update_prediction_telemetry();
    }

    /// Records the filtered position, scores the prediction made M samples ago against the M
    /// filtered positions since, and remembers the newest prediction.
    fn score_prediction(&mut self, filtered: Vector3<f64>) {
        let m = self.cfg.predict.future;
        self.samples += 1;
        let k = self.samples as usize;
        self.past_filtered[k % SCORE_DEPTH] = filtered;
        let mut error = None;
        if k > m
            && let Some(old) = self.past_predictions[(k - m) % SCORE_DEPTH]
        {
            let sum: f64 = (0..m)
                .map(|i| (old[i] - self.past_filtered[(k - m + 1 + i) % SCORE_DEPTH]).norm())
                .sum();
            error = Some(sum / m as f64);
        }
        self.telemetry.prediction.realised_error = error;
        self.past_predictions[k % SCORE_DEPTH] = self.predictor.prediction().map(|p| p.points);
    }

    fn update_prediction_telemetry(&mut self) {
        let usable = self.prediction_usable();
        let p = &mut self.telemetry.prediction;
        p.step = self.cfg.predict.sample_period;
        match self.predictor.prediction() {
            Some(pred) => {
                let n = pred.horizon.min(MAX_PREDICTION_STEPS);
                p.horizon = n;
                p.points[..n].copy_from_slice(&pred.points[..n]);
                p.std_dev[..n].copy_from_slice(&pred.std_dev[..n]);
                p.has_uncertainty = pred.has_uncertainty;
            }
            None => p.horizon = 0,
        }
        p.valid = usable;
    }

    /// A prediction is used when it exists, is finite and stays within reach of the human.
    fn prediction_usable(&self) -> bool {
        let (Some(p), Some(obs)) = (self.predictor.prediction(), self.last_obs) else {
            return false;
        };
        p.points().iter().all(|x| {
            x.iter().all(|v| v.is_finite())
                && (x - obs.wrist).norm() <= self.cfg.prediction_max_jump
        }) && p.std_dev[..p.horizon].iter().all(|s| s.is_finite())
    }

    /// Moves to the next waypoint after dwelling at a reached one.
    fn advance_task(&mut self, t: f64, state: &MeasuredState) {
        let goal = self.waypoints[self.phase].q;
        let reached = (state.q - goal).amax() <= self.cfg.goal_tolerance && state.qd.amax() <= 0.05;
        if !reached {
            self.dwell_since = None;
            return;
        }
        let since = *self.dwell_since.get_or_insert(t);
        if t - since < self.cfg.dwell {
            return;
        }
        self.dwell_since = None;
        if self.phase + 1 == self.waypoints.len() {
            self.task_cycles += 1;
            self.first_cycle_done_at.get_or_insert(t);
            // The sequence starts and ends at idle: go round again from the first target.
            self.phase = 1;
        } else {
            self.phase += 1;
        }
    }

    fn record_plan(&mut self, iterations: usize, converged: bool) {
        let plan = *self.cfs.current();
        let tp = &mut self.telemetry.plan;
        tp.revision += 1;
        tp.replans += 1;
        tp.t0 = plan.t0;
        tp.dt = plan.dt;
        tp.converged = converged;
        tp.iterations = iterations as u32;
        tp.cost = plan.cost;
        let pts = plan.points();
        let n = pts.len().min(MAX_PLAN_POINTS);
        tp.len = n;
        for (i, qp) in pts.iter().take(n).enumerate() {
            self.model.forward_kinematics(qp, &mut self.poses);
            tp.q[i] = (*qp).into();
            tp.flange[i] = self
                .model
                .frame_pose(&self.poses, self.flange.0, &self.flange.1)
                .translation
                .vector;
        }
    }
}
