//! The session core: one sans-IO [`Session::tick`] that both `serocs run` and the closed-loop
//! study drive.
//!
//! A session owns the [`Cell`] (filter, predict, plan, project), the human-input gate (every
//! sample since the last tick, in capture order, through the cell's plausibility gate; the
//! newest accepted one is the human's current observation, its age `now − t_capture`), the
//! view of the controller link ([`link::LinkView`]: state age, velocity estimate, motion
//! possible, the resumption after link faults),
//! the hand-off of CFS replans to a planner elsewhere ([`crate::replan`]) and the session's
//! safety and efficiency figures ([`metrics::SessionMetrics`]). Its driver only moves data:
//!
//! ```text
//!  driver (sockets, threads, clock — or the study's simulated link and planner)
//!    │  SessionInput { now, trigger, controller state + receive time, link status,
//!    │                 human samples + capture times, plan reply, timing, external faults }
//!    ▼
//!  Session::tick ── LinkView ── human gate ── Cell::step ── metrics
//!    │  SessionOutput { Move(q, qd) | Stop | Hold | HoldAt(q, id), answers_state,
//!    │                  clear_link_fault, plan_request, publish }  +  Session::telemetry()
//!    ▼
//!  driver: command to the controller, request to the planner, telemetry to LCM/ROS/MCAP
//! ```
//!
//! Time is an input (`now`, seconds on the session clock, monotonic); nothing here reads a
//! clock or blocks. A session can start before its predictor models are ready
//! ([`Session::waiting_for_models`]): until [`Session::install_models`] it publishes the
//! measured robot state, raises [`fault::STARTING`] and holds the arm.
//!
//! ## Allocation
//! After construction a tick allocates nothing, with one exception: with
//! [`CellConfig::plan_in_tick`] on, a tick that replans runs the CFS planner, whose QP solver
//! (clarabel) is built per solve and allocates. With `plan_in_tick` off (what `serocs run`
//! does) no tick allocates: the planner runs on the driver's side of [`PlanRequest`]. Both are
//! checked by `control/tests/session_no_alloc.rs`.

pub mod link;
pub mod metrics;

use std::sync::Arc;

use crate::cell::{Cell, CellConfig, CellError, CellInput, HumanObservation};
use crate::metrics::{Frame, RobotAtMinimum, TrialMetrics};
use crate::predict::TrainedModels;
use crate::replan::{PlanReply, PlanRequest};
use crate::robot::{JointVector, LinkPoses, RobotModel};
use crate::telemetry::{LinkFaultKind, Telemetry, TimingTelemetry, fault};
use crate::trajectory::{FollowParams, Trajectory};
use crate::workcell::Workcell;

pub use link::{
    ControllerState, LinkDecision, LinkStatus, LinkView, RESYNC_BOUND, ResumeMode, ResumePhase,
    ResumePolicy,
};
pub use metrics::{EfficiencyReference, SessionMetrics};

/// What started a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickTrigger {
    /// The periodic deadline: the tick commands, publishes telemetry and counts in the metrics.
    Deadline,
    /// A fresh controller state arrived between deadlines: the tick only answers it with a
    /// command (no telemetry, no metrics frame), so the answer does not wait for the deadline.
    StateEvent,
}

/// Everything the driver reports for one tick.
#[derive(Debug, Clone, Copy)]
pub struct SessionInput<'a> {
    /// Session time, s (monotonic).
    pub now: f64,
    /// What started the tick.
    pub trigger: TickTrigger,
    /// The newest controller state with its receive time, if any has arrived.
    pub controller: Option<ControllerState>,
    /// The link's connections and latched fault.
    pub link: LinkStatus,
    /// Human samples received since the last tick, oldest first, each with its capture time
    /// on the session clock (the driver maps the tracker's clock to it). All go through the
    /// gate; the newest accepted is the current observation, and the predictor gets them
    /// resampled to its own period.
    pub human: &'a [HumanObservation],
    /// A solved replan that came back since the last tick.
    pub plan_reply: Option<PlanReply>,
    /// Timing of the previous tick, as the driver measured it.
    pub timing: TimingTelemetry,
    /// Faults the driver raises itself ([`fault::ROS_DOWN`], [`fault::LCM_DOWN`]).
    pub external_faults: u32,
    /// Simulation only: the ground-truth human–robot distance now, m, scored instead of the
    /// session's own estimate (the study knows the true human; `serocs run` does not).
    pub truth_min_distance: Option<f64>,
    /// An operator's request that arrived since the last tick (ROS service, LCM command).
    pub operator: Option<OperatorCommand>,
}

/// A request from an operator: the ROS services `~stop`, `~resume`, `~reset_fault` and the
/// LCM command channel map onto these.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorCommand {
    /// Hold the arm (fault `operator_stop`) until [`OperatorCommand::Resume`].
    Stop,
    /// End an operator stop.
    Resume,
    /// Clear a latched fault (fault `fault_latched`) once its cause is gone.
    ResetFault,
}

impl OperatorCommand {
    /// The command's name as the services and the LCM channel spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stop => "stop",
            Self::Resume => "resume",
            Self::ResetFault => "reset_fault",
        }
    }
}

/// The session's answer to an [`OperatorCommand`] (std_srvs/Trigger's `success` and
/// `message`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OperatorReply {
    /// The command answered.
    pub command: OperatorCommand,
    /// Whether it took effect.
    pub accepted: bool,
    /// Why, in words an operator reads.
    pub message: &'static str,
}

impl<'a> SessionInput<'a> {
    /// A deadline tick at `now` with a healthy link and nothing else.
    pub fn at(
        now: f64,
        controller: Option<ControllerState>,
        human: &'a [HumanObservation],
    ) -> Self {
        Self {
            now,
            trigger: TickTrigger::Deadline,
            controller,
            link: LinkStatus::healthy(),
            human,
            plan_reply: None,
            timing: TimingTelemetry::default(),
            external_faults: 0,
            truth_min_distance: None,
            operator: None,
        }
    }
}

/// What the controller link should do after this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionCommand {
    /// Stream this joint setpoint (rad) with these joint velocities (rad/s).
    Move {
        /// Joint position setpoint, rad.
        q: JointVector,
        /// Joint velocity at the setpoint, rad/s.
        qd: JointVector,
    },
    /// The arm must hold: send STOP now (the first tick of a hold).
    Stop,
    /// Resynchronise after a link fault (the resumption in [`link`]): clear the link's latched
    /// fault, then stream one point at `q` (the measured joints) with zero velocity, and report
    /// its acknowledgement by the controller as [`LinkStatus::hold_acked`] = `id`. The arm
    /// does not move; the acknowledgement proves the controller takes points again.
    HoldAt {
        /// The measured joints, rad.
        q: JointVector,
        /// The hold point's id, echoed in [`LinkStatus::hold_acked`].
        id: u64,
    },
    /// The arm is already held: send nothing.
    Hold,
}

/// The session's answer to one tick. The telemetry record is [`Session::telemetry`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionOutput {
    /// The command for the controller.
    pub motion: MotionCommand,
    /// The controller state (by sequence number) this tick is the first to answer; the driver
    /// can measure its state-to-command latency from it.
    pub answers_state: Option<u64>,
    /// Clear the link's latched fault (the resumption in [`link`]; always together with
    /// [`MotionCommand::HoldAt`]).
    pub clear_link_fault: bool,
    /// A replan for the planner (only with `plan_in_tick` off).
    pub plan_request: Option<PlanRequest>,
    /// Telemetry of this tick is to be published (deadline ticks).
    pub publish: bool,
    /// The answer to this tick's [`SessionInput::operator`] command.
    pub operator_reply: Option<OperatorReply>,
}

/// What a finished session reports.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionSummary {
    /// Safety (eq. 11), efficiency (eq. 12, when the reference was known), prediction error.
    pub metrics: TrialMetrics,
    /// Frames left out of the efficiency because its reference was not ready.
    pub frames_without_reference: u64,
    /// CFS replans.
    pub replans: u64,
    /// Completed passes of the task.
    pub task_cycles: u32,
    /// When the first pass completed, s.
    pub first_cycle_done_at: Option<f64>,
    /// Ticks on which the safety controller fell back.
    pub fallbacks: u64,
    /// Plan replies dropped as stale.
    pub stale_plan_replies: u64,
    /// Ticks run, and how many answered a fresh state between deadlines.
    pub ticks: u64,
    /// Event ticks (answering a fresh state between deadlines).
    pub event_ticks: u64,
    /// How often each fault was raised, in [`fault::NAMES`] order.
    pub faults_raised: [u64; fault::COUNT],
    /// Link faults the resumption handled, per kind ([`LinkFaultKind::ALL`] order).
    pub link_faults: [u64; LinkFaultKind::COUNT],
}

/// Largest absolute value of a joint array.
fn amax(v: &[f64; crate::robot::DOF]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The parts a session needs before its models are ready.
#[derive(Debug)]
struct Waiting {
    workcell: Workcell,
    config: CellConfig,
    poses: LinkPoses,
}

/// The session core (see the module documentation).
#[derive(Debug)]
pub struct Session {
    model: RobotModel,
    cell: Option<Cell>,
    waiting: Option<Box<Waiting>>,
    link: LinkView,
    metrics: SessionMetrics,
    /// Telemetry while no cell exists (models not ready).
    idle_telemetry: Telemetry,
    stopped: bool,
    /// An operator stop is in force (fault `operator_stop`).
    operator_stop: bool,
    fallbacks: u64,
    ticks: u64,
    event_ticks: u64,
    /// Records published so far ([`Telemetry::record`]).
    records: u64,
    /// Unix time of session time 0, ns ([`Telemetry::unix_origin_ns`]).
    unix_origin_ns: i64,
    /// Follow external trajectories with these parameters ([`Session::follow_external`]).
    external: Option<FollowParams>,
}

impl Session {
    /// A session with its models: ready to control from the first tick.
    pub fn new(
        model: RobotModel,
        workcell: &Workcell,
        models: &TrainedModels,
        config: CellConfig,
        reference: Option<Arc<EfficiencyReference>>,
    ) -> Result<Self, CellError> {
        let cell = Cell::new(model.clone(), workcell, models, config.clone())?;
        Ok(Self::with(model, Some(cell), None, &config, reference))
    }

    /// A session whose predictor models are still being loaded or trained: it ticks, reports
    /// the robot state and holds until [`install_models`](Self::install_models). The
    /// configuration is checked now, so a bad one fails before any waiting.
    pub fn waiting_for_models(
        model: RobotModel,
        workcell: &Workcell,
        config: CellConfig,
        reference: Option<Arc<EfficiencyReference>>,
    ) -> Result<Self, CellError> {
        crate::cell::validate_config(&config)?;
        let waiting = Box::new(Waiting {
            workcell: workcell.clone(),
            config: config.clone(),
            poses: LinkPoses::default(),
        });
        Ok(Self::with(model, None, Some(waiting), &config, reference))
    }

    fn with(
        model: RobotModel,
        cell: Option<Cell>,
        waiting: Option<Box<Waiting>>,
        config: &CellConfig,
        reference: Option<Arc<EfficiencyReference>>,
    ) -> Self {
        Self {
            model,
            cell,
            waiting,
            link: LinkView::new(config.state_stale_after),
            metrics: SessionMetrics::new(config.ssa.d_min, reference),
            idle_telemetry: Telemetry::empty(config.predictor.name()),
            stopped: false,
            operator_stop: false,
            fallbacks: 0,
            ticks: 0,
            event_ticks: 0,
            records: 0,
            unix_origin_ns: 0,
            external: None,
        }
    }

    /// Tells the session the Unix time, in nanoseconds, of its time 0, so every telemetry
    /// record can be converted to the lab's clock ([`Telemetry::unix_ns`]): LCM `utime` and ROS
    /// stamps are Unix time. A driver in virtual time (the study) leaves it at 0.
    pub fn set_unix_origin_ns(&mut self, origin_ns: i64) {
        self.unix_origin_ns = origin_ns;
    }

    /// Builds the cell with the predictor `models` once they are ready. The telemetry counters
    /// of the waiting ticks carry over.
    pub fn install_models(&mut self, models: &TrainedModels) -> Result<(), CellError> {
        let Some(w) = self.waiting.take() else {
            return Ok(());
        };
        match Cell::new(self.model.clone(), &w.workcell, models, w.config.clone()) {
            Ok(mut cell) => {
                cell.carry_over(&self.idle_telemetry);
                if let Some(params) = self.external {
                    cell.follow_external(params);
                }
                self.cell = Some(cell);
                Ok(())
            }
            Err(e) => {
                self.waiting = Some(w);
                Err(e)
            }
        }
    }

    /// The session follows the lab's trajectories instead of its task
    /// ([`Cell::follow_external`]), now or once its models are installed. Allocates the
    /// follower: call before the first tick.
    pub fn follow_external(&mut self, params: FollowParams) {
        self.external = Some(params);
        if let Some(cell) = self.cell.as_mut() {
            cell.follow_external(params);
        }
    }

    /// Starts an external trajectory under the driver's `id` from the next tick, preempting
    /// the one in progress. Returns false when it cannot be taken yet (the models are not
    /// installed) or the session does not follow external trajectories; the driver keeps it
    /// and offers it again. Does not allocate.
    pub fn start_trajectory(&mut self, id: u64, trajectory: &Trajectory) -> bool {
        self.cell
            .as_mut()
            .is_some_and(|c| c.start_trajectory(id, trajectory))
    }

    /// Cancels the external trajectory in progress: the arm holds without a jump
    /// ([`Cell::cancel_trajectory`]). Returns false when there is no cell yet.
    pub fn cancel_trajectory(&mut self) -> bool {
        match self.cell.as_mut() {
            Some(c) => {
                c.cancel_trajectory();
                true
            }
            None => false,
        }
    }

    /// Whether the predictor models are in place (the session controls the arm).
    pub fn is_ready(&self) -> bool {
        self.cell.is_some()
    }

    /// Sets how motion resumes after link faults (`controller.resume` and its bounds).
    pub fn set_resume_policy(&mut self, policy: ResumePolicy) {
        self.link.set_policy(policy);
    }

    /// The view of the controller link, with its resumption state.
    pub fn link_view(&self) -> &LinkView {
        &self.link
    }

    /// Gives the efficiency reference (eq. 12) once it is computed.
    pub fn set_reference(&mut self, reference: Arc<EfficiencyReference>) {
        self.metrics.set_reference(reference);
    }

    /// The cell, once the models are ready.
    pub fn cell(&self) -> Option<&Cell> {
        self.cell.as_ref()
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The telemetry record of the last tick.
    pub fn telemetry(&self) -> &Telemetry {
        match &self.cell {
            Some(c) => c.telemetry(),
            None => &self.idle_telemetry,
        }
    }

    /// Link poses of the measured joints at the last tick (for publishers).
    pub fn link_poses(&self) -> &LinkPoses {
        match (&self.cell, &self.waiting) {
            (Some(c), _) => c.link_poses(),
            (None, Some(w)) => &w.poses,
            (None, None) => unreachable!("a session has a cell or waits for one"),
        }
    }

    /// Mean distance from the flange to the goal the session pursued, m (see
    /// [`SessionMetrics::own_target_distance`]).
    pub fn own_target_distance(&self) -> f64 {
        self.metrics.own_target_distance()
    }

    /// The metrics so far.
    pub fn metrics(&self) -> TrialMetrics {
        self.metrics.finish()
    }

    /// One tick. Allocates nothing (see the module documentation for the in-tick planner).
    pub fn tick(&mut self, input: &SessionInput<'_>) -> SessionOutput {
        self.ticks += 1;
        let publish = input.trigger == TickTrigger::Deadline;
        if !publish {
            self.event_ticks += 1;
        }
        let operator_reply = input.operator.map(|c| self.operator(input.now, c));
        let link = self
            .link
            .update(input.now, input.controller.as_ref(), &input.link);
        let holds = self.holds(link.latched);
        let mut link_telemetry = input.link.telemetry;
        link_telemetry.fault = link.fault.map(|(kind, _)| kind);
        link_telemetry.fault_since = link.fault.map_or(0.0, |(_, since)| since);
        let (hold, q, qd, plan_request) = match &mut self.cell {
            Some(cell) => {
                if let Some(reply) = &input.plan_reply {
                    cell.accept_plan(reply);
                }
                for obs in input.human {
                    cell.observe(input.now, obs);
                }
                let cmd = cell.step(&CellInput {
                    t: input.now,
                    robot: link.measured,
                    human: None,
                    motion_possible: link.motion_possible,
                    estop: link.estop,
                    link: link_telemetry,
                    timing: input.timing,
                    external_faults: input.external_faults,
                    holds,
                });
                if cell.telemetry().safety.fallback {
                    self.fallbacks += 1;
                }
                (cmd.hold, cmd.q, cmd.qd, cell.take_plan_request())
            }
            None => {
                self.waiting_tick(input, &link, holds, link_telemetry);
                (true, JointVector::zeros(), JointVector::zeros(), None)
            }
        };
        let motion = if let Some((id, q)) = link.hold_at {
            // The resync's hold point: the arm stays where it is, nothing else is streamed.
            self.stopped = true;
            MotionCommand::HoldAt { q, id }
        } else if hold {
            if self.stopped {
                MotionCommand::Hold
            } else {
                self.stopped = true;
                MotionCommand::Stop
            }
        } else {
            self.stopped = false;
            MotionCommand::Move { q, qd }
        };
        self.stamp(input, publish);
        if publish {
            self.score(input, hold);
        }
        SessionOutput {
            motion,
            answers_state: link.new_state.filter(|_| !hold),
            clear_link_fault: link.clear_fault,
            plan_request,
            publish,
            operator_reply,
        }
    }

    /// The session's own fields of the record: the controller state the measured joints come
    /// from, the clock origin and, on a published tick, the record's number.
    fn stamp(&mut self, input: &SessionInput<'_>, publish: bool) {
        if publish {
            self.records += 1;
        }
        let (records, origin) = (self.records, self.unix_origin_ns);
        let tel = match &mut self.cell {
            Some(c) => c.telemetry_mut(),
            None => &mut self.idle_telemetry,
        };
        tel.record = records;
        tel.unix_origin_ns = origin;
        if let Some(s) = &input.controller {
            tel.robot.state_seq = s.seq;
            tel.robot.state_received_at = s.received_at;
        }
    }

    /// Carries out an operator's command.
    fn operator(&mut self, now: f64, command: OperatorCommand) -> OperatorReply {
        let (accepted, message) = match command {
            OperatorCommand::Stop if self.operator_stop => (true, "already stopped by an operator"),
            OperatorCommand::Stop => {
                self.operator_stop = true;
                (true, "stopped: the robot holds until resume")
            }
            OperatorCommand::Resume if self.operator_stop => {
                self.operator_stop = false;
                (true, "resumed: motion restarts from the measured position")
            }
            OperatorCommand::Resume => (false, "not stopped by an operator: nothing to resume"),
            OperatorCommand::ResetFault => match self.link.reset(now) {
                Ok(message) => (true, message),
                Err(message) => (false, message),
            },
        };
        OperatorReply {
            command,
            accepted,
            message,
        }
    }

    /// The session-level faults that hold the arm this tick ([`crate::cell::HOLDING_FAULTS`]).
    fn holds(&self, latched: bool) -> u32 {
        let mut holds = 0;
        if self.operator_stop {
            holds |= fault::OPERATOR_STOP;
        }
        if latched {
            holds |= fault::FAULT_LATCHED;
        }
        holds
    }

    /// A metrics frame from this tick's telemetry: the measured flange against the
    /// reference's target, and the ground-truth distance when the driver knows it (else the
    /// session's own, counted once the human is tracked).
    fn score(&mut self, input: &SessionInput<'_>, held: bool) {
        if self.cell.is_none() {
            return;
        }
        let tel = self.telemetry();
        // The measured human only (no margin, no rejected sample), every tick, holds
        // included: `safety.measured_distance`; the margin goes apart.
        let min_distance = input
            .truth_min_distance
            .unwrap_or(tel.safety.measured_distance);
        if input.truth_min_distance.is_none() && !min_distance.is_finite() {
            return;
        }
        let frame = Frame {
            min_distance,
            margin: tel.human.margin,
            target_distance: tel.robot.target_distance,
            intervened: tel.safety.intervened,
            prediction_error: tel.prediction.realised_error,
            robot: RobotAtMinimum {
                t: tel.t,
                commanded_speed: if held { 0.0 } else { amax(&tel.robot.qd_cmd) },
                measured_speed: amax(&tel.robot.qd),
                held,
                protective_stop: tel.faults.is_active(fault::PROTECTIVE_STOP),
            },
        };
        let (t, flange) = (tel.t, tel.robot.flange);
        self.metrics.push(t, flange, frame);
    }

    /// Telemetry of a tick without a cell: the measured robot, the link, and a hold.
    fn waiting_tick(
        &mut self,
        input: &SessionInput<'_>,
        link: &LinkDecision,
        holds: u32,
        link_telemetry: crate::telemetry::LinkTelemetry,
    ) {
        let Some(w) = self.waiting.as_deref_mut() else {
            return;
        };
        let tel = &mut self.idle_telemetry;
        tel.t = input.now;
        tel.tick += 1;
        tel.link = link_telemetry;
        tel.timing = input.timing;
        let mut faults = fault::STARTING
            | (input.external_faults & (fault::ROS_DOWN | fault::LCM_DOWN | fault::RECORD_FAILED))
            | holds;
        if link.estop {
            faults |= fault::ESTOP;
        }
        if !link.motion_possible && !link.estop {
            faults |= fault::LINK_LOST;
        }
        if let Some(m) = link.measured {
            self.model.forward_kinematics(&m.q, &mut w.poses);
            let (li, offset) = self.model.flange();
            tel.robot.q = m.q.into();
            tel.robot.qd = m.qd.into();
            tel.robot.q_cmd = m.q.into();
            tel.robot.qd_cmd = [0.0; crate::robot::DOF];
            tel.robot.state_age = m.age;
            tel.robot.flange = self
                .model
                .frame_pose(&w.poses, li, &offset)
                .translation
                .vector;
        }
        tel.human.observations += input.human.len() as u64;
        tel.faults.update(faults);
    }

    /// What the session did, for the end-of-run report.
    pub fn summary(&self) -> SessionSummary {
        let tel = self.telemetry();
        SessionSummary {
            metrics: self.metrics.finish(),
            frames_without_reference: self.metrics.frames_without_reference(),
            replans: tel.plan.replans,
            task_cycles: tel.robot.task_cycles,
            first_cycle_done_at: self.cell.as_ref().and_then(|c| c.first_cycle_done_at()),
            fallbacks: self.fallbacks,
            stale_plan_replies: self.cell.as_ref().map_or(0, |c| c.stale_plan_replies()),
            ticks: self.ticks,
            event_ticks: self.event_ticks,
            faults_raised: tel.faults.raised,
            link_faults: self.link.resumption().counts(),
        }
    }
}
