//! The closed-loop cell and study: determinism, a short study, and each fault's defined
//! behaviour at the cell level.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{
    Cell, CellConfig, CellError, CellInput, HumanObservation, MeasuredState,
};
use serocs_control::cfs::CfsPlanner;
use serocs_control::data::synthetic::{MotionPath, SubjectParams};
use serocs_control::predict::PredictorKind;
use serocs_control::replan::{self, PlanRequest};
use serocs_control::robot::JointVector;
use serocs_control::study::{
    Reference, StudyConfig, TrialResult, TrialSpec, reference_run, run_trial,
};
use serocs_control::telemetry::fault;

use fixture::fixture;

fn short_study_config() -> StudyConfig {
    let mut cfg = StudyConfig::new(CellConfig::default());
    cfg.duration = 4.0;
    cfg
}

/// One trial on the fixture's robot, workcell and models.
fn trial(
    spec: TrialSpec,
    human: &MotionPath,
    cfg: &StudyConfig,
    reference: &Reference,
) -> Result<TrialResult, CellError> {
    let f = fixture();
    run_trial(
        spec,
        human,
        &f.model,
        &f.workcell,
        &f.models,
        cfg,
        reference,
    )
}

fn human(motion: u32, trial: u32) -> MotionPath {
    MotionPath::new(
        motion,
        &SubjectParams::sample(101),
        4,
        1000 + u64::from(trial),
    )
}

#[test]
fn same_seed_gives_bit_identical_metrics() {
    let f = fixture();
    let cfg = short_study_config();
    let reference = reference_run(&f.model, &f.workcell, &f.models, &cfg).unwrap();
    let spec = TrialSpec {
        predictor: PredictorKind::SemiAdaptive,
        motion: 1,
        trial: 2,
        seed: 42,
    };
    let path = human(1, 2);
    let a = trial(spec, &path, &cfg, &reference).unwrap();
    let b = trial(spec, &path, &cfg, &reference).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.metrics.safety.to_bits(), b.metrics.safety.to_bits());
    // A different sensor seed changes the trial.
    let c = trial(TrialSpec { seed: 43, ..spec }, &path, &cfg, &reference).unwrap();
    assert_ne!(a.metrics, c.metrics);
}

#[test]
fn short_study_gives_sane_metrics_for_every_condition() {
    let f = fixture();
    let cfg = short_study_config();
    let reference = reference_run(&f.model, &f.workcell, &f.models, &cfg).unwrap();
    // The human-free run scores itself perfectly efficient and never sees a human.
    assert!(reference.d_rt > 0.0);
    assert_eq!(reference.result.metrics.efficiency, None);
    assert_eq!(
        reference.targets.len(),
        (cfg.duration / cfg.cell.period).round() as usize
    );
    for kind in PredictorKind::ALL {
        let path = human(0, 0);
        let spec = TrialSpec {
            predictor: kind,
            motion: 0,
            trial: 0,
            seed: 7,
        };
        let r = trial(spec, &path, &cfg, &reference).unwrap();
        let m = r.metrics;
        assert!(m.safety.is_finite() && m.safety > 0.0, "{kind}: {m:?}");
        assert!(m.min_distance <= m.safety, "{kind}: {m:?}");
        let e = m.efficiency.unwrap();
        assert!(e > 0.0 && e.is_finite(), "{kind}: {m:?}");
        assert!(
            m.prediction_error.is_some_and(|e| e > 0.0 && e < 0.5),
            "{kind}: {m:?}"
        );
        assert!((0.0..=1.0).contains(&m.intervention_rate));
    }
}

// ---- faults, at the cell level --------------------------------------------------------

fn cell(kind: PredictorKind) -> Cell {
    let f = fixture();
    let cfg = CellConfig {
        predictor: kind,
        ..CellConfig::default()
    };
    Cell::new(f.model.clone(), &f.workcell, &f.models, cfg).unwrap()
}

fn state(q: JointVector) -> Option<MeasuredState> {
    Some(MeasuredState {
        q,
        qd: JointVector::zeros(),
        age: 0.0,
    })
}

fn obs(t: f64, wrist: Vector3<f64>) -> Option<HumanObservation> {
    Some(HumanObservation {
        t_capture: t,
        wrist,
        elbow: None,
        action: 0,
    })
}

/// Far from the robot, inside the human's zone.
fn far_wrist() -> Vector3<f64> {
    Vector3::new(1.0, -0.4, 0.3)
}

#[test]
fn link_lost_holds_and_resumes_when_state_is_fresh() {
    let mut c = cell(PredictorKind::NoPrediction);
    let q0 = fixture().workcell.task.idle.q;
    let dt = c.config().period;
    let mut t = 0.0;
    for _ in 0..20 {
        c.step(&CellInput::at(t, state(q0), obs(t, far_wrist())));
        t += dt;
    }
    // No state at all: hold, LINK_LOST.
    let cmd = c.step(&CellInput::at(t, None, obs(t, far_wrist())));
    assert!(cmd.hold);
    assert_eq!(cmd.qd, JointVector::zeros());
    assert!(c.telemetry().faults.is_active(fault::LINK_LOST));
    // A stale state is no better.
    t += dt;
    let stale = Some(MeasuredState {
        q: q0,
        qd: JointVector::zeros(),
        age: 0.5,
    });
    assert!(c.step(&CellInput::at(t, stale, obs(t, far_wrist()))).hold);
    // Fresh again: control resumes from the measured position.
    t += dt;
    let cmd = c.step(&CellInput::at(t, state(q0), obs(t, far_wrist())));
    assert!(!cmd.hold);
    assert!(!c.telemetry().faults.is_active(fault::LINK_LOST));
    assert!((cmd.q - q0).amax() < 0.05);
    assert_eq!(c.telemetry().faults.raised[0], 1);
}

#[test]
fn estop_holds_and_is_flagged() {
    let mut c = cell(PredictorKind::NoPrediction);
    let q0 = fixture().workcell.task.idle.q;
    let mut input = CellInput::at(0.0, state(q0), obs(0.0, far_wrist()));
    input.estop = true;
    input.motion_possible = false;
    let cmd = c.step(&input);
    assert!(cmd.hold);
    assert!(c.telemetry().faults.is_active(fault::ESTOP));
    assert!(!c.telemetry().faults.is_active(fault::LINK_LOST));
}

#[test]
fn stale_tracking_grows_the_margin_then_lost_tracking_stops() {
    let mut c = cell(PredictorKind::NoPrediction);
    let q0 = fixture().workcell.task.idle.q;
    let dt = c.config().period;
    c.step(&CellInput::at(0.0, state(q0), obs(0.0, far_wrist())));
    let mut t = 0.0;
    let mut margins = Vec::new();
    let mut stale_seen = false;
    let mut stopped = None;
    while t < 1.5 {
        t += dt;
        let cmd = c.step(&CellInput::at(t, state(q0), None));
        let tel = c.telemetry();
        if tel.faults.is_active(fault::HUMAN_STALE) {
            stale_seen = true;
            margins.push(tel.human.margin);
        }
        if tel.faults.is_active(fault::HUMAN_LOST) && stopped.is_none() {
            stopped = Some(t);
            assert!(cmd.hold);
            assert_eq!(cmd.qd, JointVector::zeros());
        }
    }
    assert!(stale_seen);
    assert!(margins.windows(2).all(|w| w[1] >= w[0]) && margins.last().unwrap() > &0.5);
    let stopped = stopped.expect("tracking lost after 1 s");
    assert!((stopped - 1.0).abs() < 2.0 * dt, "{stopped}");
    // Tracking returns: human_lost clears at once. The grown stale margin had brought the
    // (possibly walked-in) human within ssa.d_stop, so the protective stop may hold until the
    // real distance has stayed above d_min for ssa.resume_after_s; the robot then moves again.
    t += dt;
    let back = t;
    let cmd = c.step(&CellInput::at(t, state(q0), obs(t, far_wrist())));
    assert!(!c.telemetry().faults.is_active(fault::HUMAN_LOST));
    let resume_after = c.config().ssa.resume_after_s;
    let mut moved_at = (!cmd.hold).then_some(t);
    while moved_at.is_none() && t < back + resume_after + 0.1 {
        t += dt;
        if !c
            .step(&CellInput::at(t, state(q0), obs(t, far_wrist())))
            .hold
        {
            moved_at = Some(t);
        }
    }
    let moved_at = moved_at.expect("the robot moves again once tracking is back");
    assert!(
        moved_at - back <= resume_after + 2.0 * dt,
        "moved {:.3} s after tracking returned",
        moved_at - back
    );
    assert!(!c.telemetry().faults.is_active(fault::PROTECTIVE_STOP));
}

#[test]
fn nan_observation_is_rejected_and_diverged_prediction_falls_back() {
    // The plausibility gate would reject the wild jumps below as too fast or out of bounds;
    // opened wide, they reach the predictor, whose extrapolation must then be distrusted.
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::LinearRls,
        human_workspace_min: [-50.0; 3],
        human_workspace_max: [50.0; 3],
        human_max_speed: 1e3,
        ..CellConfig::default()
    };
    let mut c = Cell::new(f.model.clone(), &f.workcell, &f.models, cfg).unwrap();
    let q0 = f.workcell.task.idle.q;
    let period = c.config().predict.sample_period;
    // Ticks at the tracker's frames, each seeing the frame just captured.
    let mut k = 0.0;
    // Fill the window with a steady human.
    for _ in 0..10 {
        let t = k * period;
        c.step(&CellInput::at(t, state(q0), obs(t, far_wrist())));
        k += 1.0;
    }
    assert!(c.telemetry().prediction.valid);
    // A NaN sample: dropped and counted.
    let rejected = c.telemetry().human.rejected;
    let t = k * period;
    c.step(&CellInput::at(
        t,
        state(q0),
        obs(t, Vector3::new(f64::NAN, 0.0, 0.0)),
    ));
    assert_eq!(c.telemetry().human.rejected, rejected + 1);
    // A NaN restarts the window: refill it.
    for _ in 0..10 {
        k += 1.0;
        let t = k * period;
        c.step(&CellInput::at(t, state(q0), obs(t, far_wrist())));
    }
    assert!(c.telemetry().prediction.valid);
    // A wild jump makes the extrapolation leave the human's reach: the prediction is
    // distrusted, flagged, and the margin widens.
    for j in 0..3 {
        k += 1.0;
        let t = k * period;
        let w = far_wrist() + Vector3::new(0.0, 0.0, 3.0 * (j + 1) as f64);
        c.step(&CellInput::at(t, state(q0), obs(t, w)));
    }
    let tel = c.telemetry();
    assert!(
        tel.faults.is_active(fault::PREDICTION_INVALID),
        "{:?}",
        tel.prediction
    );
    assert!(!tel.prediction.valid);
    assert!(tel.human.margin >= c.config().invalid_prediction_margin);
}

#[test]
fn missed_deadline_is_flagged_and_the_next_command_respects_limits() {
    let mut c = cell(PredictorKind::NoPrediction);
    let q0 = fixture().workcell.task.idle.q;
    let dt = c.config().period;
    c.step(&CellInput::at(0.0, state(q0), obs(0.0, far_wrist())));
    // The next tick comes 10 periods late.
    let t = 11.0 * dt;
    let mut input = CellInput::at(t, state(q0), obs(t, far_wrist()));
    input.timing.jitter = 10.0 * dt;
    let cmd = c.step(&input);
    assert!(c.telemetry().faults.is_active(fault::DEADLINE_MISSED));
    let vmax = fixture().model.limits().velocity;
    for j in 0..6 {
        assert!(cmd.qd[j].abs() <= vmax[j] + 1e-9);
        assert!((cmd.q[j] - q0[j]).abs() <= c.config().max_setpoint_lead + 1e-9);
    }
}

#[test]
fn deadlines_skipped_by_the_scheduler_are_flagged_once() {
    // A scheduler that skips missed deadlines reports a small jitter on the tick after a
    // stall but a grown miss counter: the cell flags that tick, and only that one.
    let mut c = cell(PredictorKind::NoPrediction);
    let q0 = fixture().workcell.task.idle.q;
    let dt = c.config().period;
    let mut input = CellInput::at(0.0, state(q0), obs(0.0, far_wrist()));
    c.step(&input);
    assert!(!c.telemetry().faults.is_active(fault::DEADLINE_MISSED));
    let t = 13.0 * dt;
    input = CellInput::at(t, state(q0), obs(t, far_wrist()));
    input.timing.jitter = 0.1 * dt;
    input.timing.deadline_misses = 11;
    let cmd = c.step(&input);
    assert!(c.telemetry().faults.is_active(fault::DEADLINE_MISSED));
    assert_eq!(c.telemetry().faults.raised[5], 1);
    let vmax = fixture().model.limits().velocity;
    for j in 0..6 {
        assert!(cmd.qd[j].abs() <= vmax[j] + 1e-9);
    }
    let t = 14.0 * dt;
    input = CellInput::at(t, state(q0), obs(t, far_wrist()));
    input.timing.deadline_misses = 11;
    c.step(&input);
    assert!(!c.telemetry().faults.is_active(fault::DEADLINE_MISSED));
}

#[test]
fn extra_ticks_between_deadlines_do_not_speed_the_setpoint_up() {
    // The driver may tick on a fresh controller state between deadlines: the setpoint must
    // still advance with time, not with the number of ticks.
    let q0 = fixture().workcell.task.idle.q;
    let run = |extra: bool| {
        let mut c = cell(PredictorKind::NoPrediction);
        let dt = c.config().period;
        let mut last = None;
        for k in 0..=40 {
            let t = f64::from(k) * dt;
            last = Some(c.step(&CellInput::at(t, state(q0), obs(t, far_wrist()))));
            if extra && k < 40 {
                let te = t + 0.3 * dt;
                c.step(&CellInput::at(te, state(q0), obs(t, far_wrist())));
            }
        }
        last.unwrap().q
    };
    let periodic = run(false);
    let with_extra = run(true);
    let travel = (periodic - q0).amax();
    assert!(travel > 0.01, "the arm should be moving: {travel}");
    // Extra ticks without the time step would have moved it 2× as far.
    assert!(
        (with_extra - periodic).amax() < 0.25 * travel,
        "periodic {periodic:?} with extra ticks {with_extra:?}"
    );
}

/// A cell that plans outside the tick, and the planner that answers it.
fn deferred_cell() -> (Cell, CfsPlanner) {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        plan_in_tick: false,
        ..CellConfig::default()
    };
    let planner = CfsPlanner::new(&f.model, &f.workcell.obstacles, cfg.cfs.clone()).unwrap();
    (
        Cell::new(f.model.clone(), &f.workcell, &f.models, cfg).unwrap(),
        planner,
    )
}

#[test]
fn replans_solved_outside_the_tick_arrive_late_and_drive_the_task() {
    // The reply comes 10 ticks after the request, as from a planner thread; the arm follows
    // its setpoints exactly. The cell must hold until the first plan, then reach the Disk.
    let (mut c, mut planner) = deferred_cell();
    let dt = c.config().period;
    let mut q = fixture().workcell.task.idle.q;
    let mut in_flight: Option<(usize, PlanRequest)> = None;
    let mut requests = 0;
    for k in 0..1500 {
        let t = k as f64 * dt;
        if let Some((due, req)) = in_flight
            && k >= due
        {
            c.accept_plan(&replan::solve(&mut planner, &req));
            in_flight = None;
        }
        let cmd = c.step(&CellInput::at(t, state(q), obs(t, far_wrist())));
        assert!(!cmd.hold);
        if k < 10 {
            // Before the first reply: the hold plan keeps the arm where it is.
            assert!((cmd.q - q).amax() < 1e-6, "tick {k} moved before any plan");
        }
        q = cmd.q;
        if let Some(req) = c.take_plan_request() {
            requests += 1;
            in_flight = Some((k + 10, req));
        }
        if c.telemetry().robot.task_phase >= 2 {
            break;
        }
    }
    assert!(
        requests >= 2,
        "one request per new goal at least: {requests}"
    );
    let tel = c.telemetry();
    assert!(
        tel.robot.task_phase >= 2,
        "the Disk was not reached: phase {}",
        tel.robot.task_phase
    );
    assert!(tel.plan.replans >= 1 && tel.plan.converged);
    assert_eq!(c.stale_plan_replies(), 0);
}

#[test]
fn stale_or_duplicate_plan_replies_are_dropped_and_counted() {
    let (mut c, mut planner) = deferred_cell();
    let q0 = fixture().workcell.task.idle.q;
    c.step(&CellInput::at(0.0, state(q0), obs(0.0, far_wrist())));
    let req = c
        .take_plan_request()
        .expect("the first tick asks for a plan");
    let reply = replan::solve(&mut planner, &req);
    c.accept_plan(&reply);
    assert_eq!(c.plan().goal, reply.outcome.plan.goal);
    assert_eq!(c.stale_plan_replies(), 0);
    // The same reply again, and one for a request never made.
    c.accept_plan(&reply);
    let mut unknown = reply;
    unknown.id += 5;
    c.accept_plan(&unknown);
    assert_eq!(c.stale_plan_replies(), 2);
    // A reply for a goal not in force: a close human makes the cell ask again (after the
    // trigger's least interval), and the answer comes back planned towards another goal.
    let t = 0.6;
    c.step(&CellInput::at(
        t,
        state(q0),
        obs(t, Vector3::new(0.45, 0.0, 0.35)),
    ));
    let second = c
        .take_plan_request()
        .expect("a close human triggers a replan");
    let mut other = second;
    other.goal = q0 + JointVector::from_element(0.2);
    let wrong_goal = replan::solve(&mut planner, &other);
    assert!(wrong_goal.outcome.converged());
    let before = c.stale_plan_replies();
    c.accept_plan(&wrong_goal);
    assert_eq!(c.stale_plan_replies(), before + 1);
    assert_eq!(
        c.plan().goal,
        reply.outcome.plan.goal,
        "the plan in force stays"
    );
}

#[test]
fn a_plan_spent_short_of_its_goal_is_replanned_and_the_task_goes_on() {
    // A human stands on the way to the Disk for longer than a plan's horizon, then leaves:
    // the arm must not wait for ever at the end of the plan that stopped short of the goal.
    let mut c = cell(PredictorKind::NoPrediction);
    let dt = c.config().period;
    let horizon_s = c.config().cfs.horizon as f64 * c.config().cfs.dt;
    let blocking = Vector3::new(0.55, 0.3, 0.25);
    let mut q = fixture().workcell.task.idle.q;
    let leave_at = 2.0 * horizon_s;
    let mut reached = None;
    for k in 0..((leave_at + 8.0) / dt) as usize {
        let t = k as f64 * dt;
        let wrist = if t < leave_at { blocking } else { far_wrist() };
        let cmd = c.step(&CellInput::at(t, state(q), obs(t, wrist)));
        q = cmd.q;
        if c.telemetry().robot.task_phase >= 2 {
            reached = Some(t);
            break;
        }
    }
    let reached = reached.unwrap_or_else(|| {
        panic!(
            "the Disk was never reached after the human left at {leave_at} s: {} replans",
            c.telemetry().plan.replans
        )
    });
    assert!(
        reached > leave_at,
        "the human should have blocked the way: {reached}"
    );
}

#[test]
fn bad_cell_parameters_name_the_key() {
    let f = fixture();
    let cfg = CellConfig {
        period: -1.0,
        ..CellConfig::default()
    };
    let err = Cell::new(f.model.clone(), &f.workcell, &f.models, cfg).unwrap_err();
    assert_eq!(err.to_string(), "period: must be > 0, got -1");
    let mut cfg = CellConfig {
        human_lost_after: 0.1,
        ..CellConfig::default()
    };
    cfg.ssa.d_min = 0.0;
    cfg.cfs.horizon = 64;
    // Every problem at once, each under its key, as `CellConfig::validate` finds them.
    let err = Cell::new(f.model.clone(), &f.workcell, &f.models, cfg.clone()).unwrap_err();
    assert_eq!(err.to_string(), cfg.validate().unwrap_err().to_string());
    assert_eq!(
        cfg.validate().unwrap_err().keys(),
        ["ssa.d_min", "cfs.horizon", "human_lost_after"]
    );
}
