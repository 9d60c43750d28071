//! The session core as its drivers see it: a session that starts before its models, the
//! stop/hold edge, a link drop through the simulated link (hold, clear, resume from the
//! measured arm), state events between deadlines, and the study run "as serocs run".

mod fixture;

use serocs_control::cell::CellConfig;

use fixture::{far_human, fixture, state};
use serocs_control::data::synthetic::{MotionPath, SubjectParams};
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::robot::JointVector;
use serocs_control::session::{MotionCommand, OperatorCommand, Session, SessionInput, TickTrigger};
use serocs_control::sim::controller_link::{
    InjectedFault, LinkFaultWindow, LinkModel, SimulatedLink,
};
use serocs_control::study::{Reference, StudyConfig, TrialSpec, reference_run, run_trial};
use serocs_control::telemetry::fault;

#[test]
fn a_session_waiting_for_models_publishes_the_robot_and_holds() {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        ..CellConfig::default()
    };
    let mut s = Session::waiting_for_models(f.model.clone(), &f.workcell, cfg, None).unwrap();
    assert!(!s.is_ready());
    let q0 = f.workcell.task.idle.q;
    let mut motions = Vec::new();
    for k in 0..5 {
        let t = k as f64 * 0.008;
        let out = s.tick(&SessionInput::at(t, Some(state(k, t, q0)), &far_human(t)));
        motions.push(out.motion);
        assert!(out.publish && out.plan_request.is_none());
        let tel = s.telemetry();
        assert!(tel.faults.is_active(fault::STARTING));
        assert_eq!(tel.robot.q, <[f64; 6]>::from(q0));
        assert!(
            tel.robot.flange.norm() > 0.1,
            "flange from FK: {:?}",
            tel.robot.flange
        );
    }
    assert_eq!(
        motions[0],
        MotionCommand::Stop,
        "the first hold tick sends STOP"
    );
    assert!(
        motions[1..].iter().all(|m| *m == MotionCommand::Hold),
        "then nothing"
    );
    assert_eq!(s.telemetry().tick, 5);

    s.install_models(&f.models).unwrap();
    assert!(s.is_ready());
    let t = 0.04;
    let out = s.tick(&SessionInput::at(t, Some(state(6, t, q0)), &far_human(t)));
    assert!(
        matches!(out.motion, MotionCommand::Move { .. }),
        "{:?}",
        out.motion
    );
    let tel = s.telemetry();
    assert!(!tel.faults.is_active(fault::STARTING));
    assert_eq!(tel.tick, 6, "tick count carries over");
    assert_eq!(tel.faults.raised[10], 1, "starting was raised once");
}

#[test]
fn a_state_event_between_deadlines_answers_the_state_without_publishing() {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        ..CellConfig::default()
    };
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let q0 = f.workcell.task.idle.q;
    let out = s.tick(&SessionInput::at(
        0.0,
        Some(state(1, 0.0, q0)),
        &far_human(0.0),
    ));
    assert_eq!(out.answers_state, Some(1));
    let event = SessionInput {
        trigger: TickTrigger::StateEvent,
        ..SessionInput::at(0.003, Some(state(2, 0.003, q0)), &[])
    };
    let out = s.tick(&event);
    assert_eq!(out.answers_state, Some(2));
    assert!(!out.publish);
    let out = s.tick(&SessionInput::at(0.008, Some(state(2, 0.003, q0)), &[]));
    assert_eq!(out.answers_state, None, "the same state is answered once");
    let summary = s.summary();
    assert_eq!((summary.ticks, summary.event_ticks), (3, 1));
    assert_eq!(s.metrics().frames, 2, "event ticks are not metric frames");
    let tel = s.telemetry();
    assert_eq!(
        (tel.tick, tel.record),
        (3, 2),
        "the event tick is counted as a tick, but the published records step by one"
    );
    assert_eq!(
        (tel.robot.state_seq, tel.robot.state_received_at),
        (2, 0.003)
    );
}

#[test]
fn records_carry_the_unix_origin_and_number_one_per_published_tick() {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        ..CellConfig::default()
    };
    let mut s = Session::waiting_for_models(f.model.clone(), &f.workcell, cfg, None).unwrap();
    let origin = 1_765_000_000_123_456_789;
    s.set_unix_origin_ns(origin);
    let q0 = f.workcell.task.idle.q;
    let mut records = Vec::new();
    for k in 0..12u64 {
        let t = k as f64 * 0.004;
        let trigger = if k % 2 == 0 {
            TickTrigger::Deadline
        } else {
            TickTrigger::StateEvent
        };
        let out = s.tick(&SessionInput {
            trigger,
            ..SessionInput::at(t, Some(state(k / 2 + 1, t, q0)), &[])
        });
        if k == 6 {
            s.install_models(&f.models).unwrap();
        }
        if out.publish {
            records.push(s.telemetry().record);
        }
    }
    assert_eq!(
        records,
        (1..=6).collect::<Vec<_>>(),
        "through install_models too"
    );
    let tel = s.telemetry();
    assert_eq!(tel.unix_origin_ns, origin);
    assert_eq!(tel.unix_ns(1.5), origin + 1_500_000_000);
    assert_eq!(tel.robot.state_seq, 6);
}

#[test]
fn a_link_drop_holds_then_resumes_from_the_measured_arm() {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        ..CellConfig::default()
    };
    let dt = cfg.period;
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let mut model = LinkModel::as_run();
    model.faults.push(LinkFaultWindow {
        kind: InjectedFault::Drop,
        from: 1.0,
        until: 1.5,
    });
    let mut link = SimulatedLink::new(model, MotionLimits::lrmate200id7l(), f.workcell.task.idle.q);
    let mut held_during_drop = true;
    let mut cleared_at = None;
    let mut first_move_after: Option<(JointVector, JointVector)> = None;
    let mut raised_before = 0;
    for k in 0..(2.5 / dt) as u64 {
        let t = k as f64 * dt;
        link.poll(t);
        let (state, status) = link.report(t);
        let out = s.tick(&SessionInput {
            link: status,
            ..SessionInput::at(t, state, &far_human(t))
        });
        if k == (0.5 / dt) as u64 {
            // (The first tick, before any state arrived, already counted as link lost.)
            raised_before = s.summary().faults_raised[0];
        }
        if (1.0..1.5).contains(&t) {
            held_during_drop &= !matches!(out.motion, MotionCommand::Move { .. });
            assert!(s.telemetry().faults.is_active(fault::LINK_LOST), "t = {t}");
        }
        if out.clear_link_fault && cleared_at.is_none() {
            cleared_at = Some(t);
        }
        if t >= 1.5
            && first_move_after.is_none()
            && let MotionCommand::Move { q, .. } = out.motion
        {
            first_move_after = Some((q, state.unwrap().q));
        }
        link.command(t, &out.motion, out.clear_link_fault);
        link.step(dt);
    }
    assert!(
        held_during_drop,
        "no motion command while the link was down"
    );
    let cleared_at = cleared_at.expect("the fault was cleared");
    assert!((1.5..1.6).contains(&cleared_at), "cleared at {cleared_at}");
    let (q_cmd, q_meas) = first_move_after.expect("motion resumed");
    assert!(
        (q_cmd - q_meas).amax() < 0.02,
        "the first point after the drop starts at the measured arm: {}",
        (q_cmd - q_meas).amax()
    );
    assert_eq!(
        s.summary().faults_raised[0],
        raised_before + 1,
        "link_lost raised once by the drop"
    );
}

#[test]
fn the_study_runs_as_serocs_run_and_stays_deterministic() {
    let f = fixture();
    let mut ideal = StudyConfig::new(CellConfig::default());
    ideal.duration = 6.0;
    let as_run = ideal.clone().as_run(0.012);
    let human = MotionPath::new(2, &SubjectParams::sample(101), 4, 11);
    let spec = TrialSpec {
        predictor: PredictorKind::SemiAdaptive,
        motion: 2,
        trial: 0,
        seed: 5,
    };
    let trial = |cfg: &StudyConfig, reference: &Reference| {
        run_trial(
            spec,
            &human,
            &f.model,
            &f.workcell,
            &f.models,
            cfg,
            reference,
        )
        .unwrap()
    };
    let r_ideal = reference_run(&f.model, &f.workcell, &f.models, &ideal).unwrap();
    let r_run = reference_run(&f.model, &f.workcell, &f.models, &as_run).unwrap();
    let a = trial(&as_run, &r_run);
    let b = trial(&as_run, &r_run);
    assert_eq!(
        a, b,
        "a trial is a pure function of its inputs, with the models too"
    );
    let i = trial(&ideal, &r_ideal);
    assert_ne!(
        a.metrics, i.metrics,
        "the link and planner models change the trial"
    );
    for r in [&a, &i] {
        assert!(r.metrics.safety.is_finite() && r.metrics.efficiency.is_some_and(|e| e > 0.0));
        assert!(r.replans > 0);
    }
}

#[test]
fn an_operator_stop_holds_until_resume_and_is_answered() {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        ..CellConfig::default()
    };
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let q0 = f.workcell.task.idle.q;
    let tick = |s: &mut Session, k: u64, op: Option<OperatorCommand>| {
        let t = k as f64 * 0.008;
        s.tick(&SessionInput {
            operator: op,
            ..SessionInput::at(t, Some(state(k, t, q0)), &far_human(t))
        })
    };
    let out = tick(&mut s, 0, None);
    assert!(matches!(out.motion, MotionCommand::Move { .. }));
    assert_eq!(out.operator_reply, None);
    let refused = tick(&mut s, 1, Some(OperatorCommand::Resume)).operator_reply;
    assert!(!refused.unwrap().accepted, "nothing to resume");
    let out = tick(&mut s, 2, Some(OperatorCommand::Stop));
    assert!(out.operator_reply.unwrap().accepted);
    assert_eq!(
        out.motion,
        MotionCommand::Stop,
        "the stop takes effect on its own tick"
    );
    for k in 3..10 {
        assert_eq!(tick(&mut s, k, None).motion, MotionCommand::Hold);
        let tel = s.telemetry();
        assert!(tel.faults.is_active(fault::OPERATOR_STOP));
        assert!(
            !tel.faults.is_active(fault::LINK_LOST),
            "an operator stop is not a link fault"
        );
    }
    let out = tick(&mut s, 10, Some(OperatorCommand::Resume));
    assert!(out.operator_reply.unwrap().accepted);
    assert!(matches!(out.motion, MotionCommand::Move { .. }));
    assert!(!s.telemetry().faults.is_active(fault::OPERATOR_STOP));
    assert_eq!(s.summary().faults_raised[13], 1);
}
