//! Issue #12 on synthetic time, through the study's simulated link: a controller whose joint
//! range is tighter than the URDF answers FAILURE, and the session latches after one attempt
//! instead of looping; an acknowledgement stall of 2.5 s is recovered through a hold point,
//! and the first streamed point after it starts at the measured arm.

mod fixture;

use serocs_control::cell::CellConfig;
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::robot::JointVector;
use serocs_control::session::{
    MotionCommand, OperatorCommand, RESYNC_BOUND, ResumeMode, ResumePolicy, Session, SessionInput,
    SessionOutput,
};
use serocs_control::sim::controller_link::{
    InjectedFault, LinkFaultWindow, LinkModel, SimulatedLink,
};
use serocs_control::telemetry::{LinkFaultKind, fault};

use fixture::{far_human, fixture};

fn session() -> Session {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        ..CellConfig::default()
    };
    Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap()
}

/// One tick of `s` on `link` at `t` with an optional operator command, carried out.
fn tick(
    s: &mut Session,
    link: &mut SimulatedLink,
    t: f64,
    operator: Option<OperatorCommand>,
) -> (SessionOutput, Option<JointVector>) {
    link.poll(t);
    let (state, status) = link.report(t);
    let out = s.tick(&SessionInput {
        link: status,
        operator,
        ..SessionInput::at(t, state, &far_human(t))
    });
    link.command(t, &out.motion, out.clear_link_fault);
    link.step(0.008);
    (out, state.map(|s| s.q))
}

/// The controller's joint range: the URDF's shrunk to ±0.05 rad around the start pose (user
/// soft limits), so the fetching task leaves it within a second.
fn tight_limits(q0: &JointVector) -> MotionLimits {
    let mut limits = MotionLimits::lrmate200id7l();
    for j in 0..6 {
        limits.lower[j] = q0[j] - 0.05;
        limits.upper[j] = q0[j] + 0.05;
    }
    limits
}

#[test]
fn a_controller_failure_latches_once_and_holds_until_an_operator_resets_it() {
    let q0 = fixture().workcell.task.idle.q;
    let mut model = LinkModel::as_run();
    // A cable pull later, to try the reset while the cause is present.
    model.faults.push(LinkFaultWindow {
        kind: InjectedFault::Drop,
        from: 20.0,
        until: 21.0,
    });
    let mut link = SimulatedLink::new(model, tight_limits(&q0), q0);
    let mut s = session();
    let dt = 0.008;
    let mut latched_at = None;
    let mut moves_after_latch = 0;
    for k in 0..(16.0 / dt) as u64 {
        let t = k as f64 * dt;
        let (out, _) = tick(&mut s, &mut link, t, None);
        if latched_at.is_some() && matches!(out.motion, MotionCommand::Move { .. }) {
            moves_after_latch += 1;
        }
        if latched_at.is_none() && s.telemetry().faults.is_active(fault::FAULT_LATCHED) {
            latched_at = Some(t);
        }
    }
    let latched_at = latched_at.expect("the FAILURE latched");
    assert!(latched_at < 5.0, "latched at {latched_at}");
    assert_eq!(moves_after_latch, 0, "latched: nothing streamed");
    let (_, status) = link.report(16.0);
    assert_eq!(
        status.telemetry.points_rejected, 1,
        "one FAILURE, not a FAILURE/reconnect loop"
    );
    let tel = s.telemetry();
    assert_eq!(tel.link.fault, Some(LinkFaultKind::ControllerFailure));
    assert!(tel.link.fault_since > 0.0 && tel.link.fault_since <= latched_at);
    assert_eq!(
        s.summary().link_faults[LinkFaultKind::ControllerFailure.index()],
        1
    );
    assert!(
        link.arm().velocities.amax() < 1e-6,
        "the arm holds: {:?}",
        link.arm().velocities
    );

    // The reset is refused while the link is down, with the reason.
    let mut t = 20.2;
    tick(&mut s, &mut link, t, None);
    t += dt;
    let (out, _) = tick(&mut s, &mut link, t, Some(OperatorCommand::ResetFault));
    let reply = out.operator_reply.unwrap();
    assert!(!reply.accepted, "{reply:?}");
    assert!(reply.message.contains("link"), "{}", reply.message);
    // Up again: accepted, resynchronised, resumed, and the same motion is refused again.
    while t < 21.5 {
        t += dt;
        tick(&mut s, &mut link, t, None);
    }
    let (out, _) = tick(&mut s, &mut link, t + dt, Some(OperatorCommand::ResetFault));
    assert!(out.operator_reply.unwrap().accepted);
    assert!(matches!(out.motion, MotionCommand::HoldAt { .. }));
    assert!(!s.telemetry().faults.is_active(fault::FAULT_LATCHED));
    let mut moved = false;
    for k in 0..(5.0 / dt) as u64 {
        let (out, _) = tick(&mut s, &mut link, t + 2.0 * dt + k as f64 * dt, None);
        moved |= matches!(out.motion, MotionCommand::Move { .. });
    }
    assert!(moved, "motion resumed after the reset");
    assert!(s.telemetry().faults.is_active(fault::FAULT_LATCHED));
    assert_eq!(link.report(30.0).1.telemetry.points_rejected, 2);
}

#[test]
fn operator_mode_latches_a_drop_that_auto_mode_rides_through() {
    let q0 = fixture().workcell.task.idle.q;
    for mode in [ResumeMode::Auto, ResumeMode::Operator] {
        let mut model = LinkModel::as_run();
        model.faults.push(LinkFaultWindow {
            kind: InjectedFault::Drop,
            from: 1.0,
            until: 1.3,
        });
        let mut link = SimulatedLink::new(model, MotionLimits::lrmate200id7l(), q0);
        let mut s = session();
        s.set_resume_policy(ResumePolicy {
            mode,
            ..ResumePolicy::default()
        });
        let mut moved_after = false;
        for k in 0..(3.0 / 0.008) as u64 {
            let t = k as f64 * 0.008;
            let (out, _) = tick(&mut s, &mut link, t, None);
            moved_after |= t > 1.3 && matches!(out.motion, MotionCommand::Move { .. });
        }
        let latched = s.telemetry().faults.is_active(fault::FAULT_LATCHED);
        assert_eq!(latched, mode == ResumeMode::Operator, "{mode:?}");
        assert_eq!(moved_after, mode == ResumeMode::Auto, "{mode:?}");
        assert_eq!(s.summary().link_faults[LinkFaultKind::Dropped.index()], 1);
    }
}

#[test]
fn after_an_ack_stall_the_first_point_starts_at_the_measured_arm() {
    let q0 = fixture().workcell.task.idle.q;
    let mut model = LinkModel::as_run();
    model.faults.push(LinkFaultWindow {
        kind: InjectedFault::AckStall,
        from: 2.0,
        until: 4.5,
    });
    let mut link = SimulatedLink::new(model, MotionLimits::lrmate200id7l(), q0);
    let mut s = session();
    let dt = 0.008;
    let mut hold_point = None;
    let mut first_after: Option<(JointVector, JointVector, JointVector)> = None;
    let mut moving_before = false;
    for k in 0..(7.0 / dt) as u64 {
        let t = k as f64 * dt;
        let (out, measured) = tick(&mut s, &mut link, t, None);
        match out.motion {
            MotionCommand::Move { q, qd } if t > 1.0 && t < 2.0 => {
                moving_before |= (q - measured.unwrap()).amax() > 1e-3 || qd.amax() > 0.0;
            }
            MotionCommand::HoldAt { q, .. } if t > 2.0 => {
                assert!(
                    (q - measured.unwrap()).amax() < 1e-12,
                    "at the measured arm"
                );
                hold_point.get_or_insert(t);
            }
            MotionCommand::Move { q, qd } if hold_point.is_some() && first_after.is_none() => {
                first_after = Some((q, qd, measured.unwrap()));
                assert!(
                    t >= 4.5,
                    "no motion before the stall ends and the hold point is acked (t = {t})"
                );
            }
            _ => {}
        }
    }
    assert!(moving_before, "the arm was moving when the stall began");
    let hold_at = hold_point.expect("a hold point was commanded");
    assert!(
        (4.0..4.5).contains(&hold_at),
        "after the ack timeout: {hold_at}"
    );
    assert_eq!(
        s.summary().link_faults[LinkFaultKind::AckTimeout.index()],
        1
    );
    let (q, qd, measured) = first_after.expect("motion resumed");
    let lead = (q - measured).amax();
    assert!(
        lead <= RESYNC_BOUND + 1e-12,
        "first point {lead} rad from the arm"
    );
    assert!(
        (q - measured - qd * dt).amax() < 1e-9,
        "the velocity field says how far the point leads: {:?} vs {:?}",
        q - measured,
        qd * dt
    );
}
