//! `Session::tick` in steady state does not allocate with the planner outside the tick (what
//! `serocs run` does), and with the planner inside the tick only the ticks that replan
//! allocate (the CFS QP solver is built per solve). A counting global allocator wraps the
//! system one for this test binary.

mod counting_alloc;

use serocs_control::cell::{CellConfig, HumanObservation};
use serocs_control::cfs::CfsPlanner;
use serocs_control::data::synthetic::{MotionPath, SubjectParams, dataset};
use serocs_control::motion::MotionLimits;
use serocs_control::predict::{PredictConfig, PredictorKind, train};
use serocs_control::robot::RobotModel;
use serocs_control::session::{Session, SessionInput};
use serocs_control::sim::controller_link::{LinkModel, SimulatedLink};
use serocs_control::sim::planner::PlannerModel;
use serocs_control::sim::sensing::{KinectSensor, SensorParams};
use serocs_control::workcell::Workcell;

/// Runs 12 s of a session next to a human walking into the arm's way; returns the ticks that
/// allocated after a 2 s warm-up, and whether each of them replanned.
fn allocating_ticks(plan_in_tick: bool) -> (usize, Vec<(u64, bool)>) {
    // The allocator counts every thread: the two tests of this binary take turns.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/lrmate200id7l.urdf");
    let model = RobotModel::from_urdf_path(urdf).unwrap();
    let workcell = Workcell::experiment(&model).unwrap();
    let mut pcfg = PredictConfig::default();
    pcfg.linear_sgd.epochs = 2;
    pcfg.nn_sgd.epochs = 2;
    let models = train(&dataset(1, 1, 1, 20.0), &pcfg, &mut |_| {}).unwrap();
    let cfg = CellConfig {
        predictor: PredictorKind::SemiAdaptive,
        plan_in_tick,
        ..CellConfig::default()
    };
    let dt = cfg.period;
    let mut planner = (!plan_in_tick).then(|| {
        PlannerModel::new(
            CfsPlanner::new(&model, &workcell.obstacles, cfg.cfs.clone()).unwrap(),
            0.012,
        )
    });
    let mut session = Session::new(model.clone(), &workcell, &models, cfg, None).unwrap();
    let mut link = SimulatedLink::new(
        LinkModel::as_run(),
        MotionLimits::lrmate200id7l(),
        workcell.task.idle.q,
    );
    let human = MotionPath::new(1, &SubjectParams::sample(101), 6, 7);
    let mut sensor = KinectSensor::new(SensorParams::default(), 3);
    let mut reply = None;
    let mut replans = 0;
    let mut allocating = Vec::new();
    for k in 0..(12.0 / dt) as u64 {
        let t = k as f64 * dt;
        link.poll(t);
        if let Some(p) = planner.as_mut() {
            reply = p.poll(t);
        }
        let (state, status) = link.report(t);
        let obs = sensor.poll(t, &human).map(|o| HumanObservation {
            t_capture: o.t_capture,
            wrist: o.wrist,
            elbow: o.elbow,
            action: o.action,
        });
        let input = SessionInput {
            link: status,
            plan_reply: reply.take(),
            ..SessionInput::at(t, state, obs.as_slice())
        };
        let before = session.telemetry().plan.replans;
        let (out, n) = counting_alloc::allocations_in(|| session.tick(&input));
        let replanned = session.telemetry().plan.replans > before;
        replans += usize::from(replanned);
        if t > 2.0 && n > 0 {
            allocating.push((k, replanned));
        }
        if let (Some(p), Some(r)) = (planner.as_mut(), out.plan_request) {
            p.submit(t, r);
        }
        link.command(t, &out.motion, out.clear_link_fault);
        link.step(dt);
    }
    (replans, allocating)
}

#[test]
fn session_tick_does_not_allocate_with_the_planner_outside_the_tick() {
    let (replans, allocating) = allocating_ticks(false);
    assert!(replans >= 3, "the scenario replans ({replans} replans)");
    assert!(
        allocating.is_empty(),
        "ticks that allocated: {allocating:?}"
    );
}

#[test]
fn with_the_planner_in_the_tick_only_replanning_ticks_allocate() {
    let (replans, allocating) = allocating_ticks(true);
    assert!(replans >= 3, "the scenario replans ({replans} replans)");
    let others: Vec<_> = allocating
        .iter()
        .filter(|(_, replanned)| !replanned)
        .collect();
    assert!(
        others.is_empty(),
        "non-replanning ticks that allocated: {others:?}"
    );
    assert!(
        !allocating.is_empty(),
        "a replan in the tick allocates (the doc says so)"
    );
}
