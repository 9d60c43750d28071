//! Issue #17, defect 6 (the arm kept moving at up to 2.19 rad/s while its stale human's
//! worst-case envelope overlapped it): the stale-tracking speed bound of docs/faults.md.
//!
//! The session runs on synthetic time against the simulated link as `serocs run` has it; the
//! human stands still and is seen every tick until tracking stops, then is not seen until it
//! is lost. The envelope is judged on the *true* arm: the last observation grown at
//! `human_max_speed` since its capture.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{CellConfig, HumanObservation, STALE_STOP_TIME};
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::robot::{JointVector, LinkPoses};
use serocs_control::session::{Session, SessionInput};
use serocs_control::sim::controller_link::{LinkModel, SimulatedLink};
use serocs_control::study::true_distance;
use serocs_control::telemetry::fault;

use fixture::fixture;

/// What a run saw while tracking was stale.
#[derive(Debug, Default)]
struct Seen {
    /// Largest true arm joint speed when tracking turned stale, rad/s.
    speed_at_stale: f64,
    /// Ticks with stale tracking.
    stale_ticks: u64,
    /// Ticks whose commanded surface speed exceeded the bound.
    over_bound: Vec<(f64, f64, f64)>,
    /// Ticks at which the envelope overlapped the true arm while the arm still moved:
    /// (t, gap, arm speed).
    moving_in_envelope: Vec<(f64, f64, f64)>,
    /// Whether the envelope reached the true arm during the stale period.
    envelope_reached: bool,
    /// Ticks bounded below full speed.
    bounded_ticks: u64,
}

/// The human stands at `offset` from where the flange starts; it is seen every tick until
/// `unseen_from` s, then not again within `duration`.
fn run(offset: Vector3<f64>, unseen_from: f64, duration: f64) -> Seen {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        plan_in_tick: true,
        ..CellConfig::default()
    };
    let (dt, radii, v_h) = (cfg.period, cfg.ssa.radii, cfg.human_max_speed);
    let stale_after = cfg.human_stale_after;
    let lost_after = cfg.human_lost_after;
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let q0 = f.workcell.task.idle.q;
    let mut link = SimulatedLink::new(LinkModel::as_run(), MotionLimits::lrmate200id7l(), q0);
    let mut poses = LinkPoses::default();
    f.model.forward_kinematics(&q0, &mut poses);
    let (li, off) = f.model.flange();
    let wrist = f.model.frame_pose(&poses, li, &off).translation.vector + offset;
    let mut seen = Seen::default();
    let mut last_seen = 0.0;
    for k in 0..(duration / dt).round() as u64 {
        let t = k as f64 * dt;
        let arm = link.arm();
        f.model.forward_kinematics(&arm.positions, &mut poses);
        link.poll(t);
        let (state, status) = link.report(t);
        let obs = [HumanObservation {
            t_capture: t,
            wrist,
            elbow: None,
            action: 0,
        }];
        let visible = t < unseen_from;
        if visible {
            last_seen = t;
        }
        let out = s.tick(&SessionInput {
            link: status,
            ..SessionInput::at(t, state, if visible { &obs[..] } else { &[] })
        });
        let tel = s.telemetry();
        let age = t - last_seen;
        let stale = tel.faults.is_active(fault::HUMAN_STALE);
        if stale {
            assert!(
                age > stale_after && age <= lost_after + dt,
                "t = {t}: age {age}"
            );
            if seen.stale_ticks == 0 {
                seen.speed_at_stale = arm.velocities.amax();
            }
            seen.stale_ticks += 1;
            // The bound, on what the cell commanded at the joints it measured.
            let mut at = LinkPoses::default();
            let q_cell = JointVector::from(tel.robot.q);
            let qd_cmd = JointVector::from(tel.robot.qd_cmd);
            f.model.forward_kinematics(&q_cell, &mut at);
            let gap = true_distance(&at, wrist, None, &radii) - v_h * age;
            let allowed = (gap / (STALE_STOP_TIME + dt) - v_h).max(0.0);
            let v_r = at.surface_speed_bound(&qd_cmd);
            if v_r > allowed + 1e-9 {
                seen.over_bound.push((t, v_r, allowed));
            }
            if tel.safety.stale_speed_scale < 1.0 {
                seen.bounded_ticks += 1;
            }
            // The envelope against the true arm.
            let true_gap = true_distance(&poses, wrist, None, &radii) - v_h * age;
            if true_gap <= 0.0 {
                seen.envelope_reached = true;
                let v = arm.velocities.amax();
                if v > 1e-9 {
                    seen.moving_in_envelope.push((t, true_gap, v));
                }
            }
        }
        link.command(t, &out.motion, out.clear_link_fault);
        link.step(dt);
    }
    seen
}

#[test]
fn a_stale_human_near_the_arm_never_has_its_envelope_reach_a_moving_arm() {
    // 1.5 m ahead of the flange's start, the arm under way when tracking stops at 3 s: the
    // envelope grows at 3 m/s and reaches the arm before tracking is lost (1 s unseen).
    let seen = run(Vector3::new(1.5, 0.0, 0.3), 3.0, 4.2);
    assert!(seen.stale_ticks > 50, "{seen:?}");
    assert!(
        seen.speed_at_stale > 0.1,
        "the arm must be moving when tracking turns stale for this to test anything: {seen:?}"
    );
    assert!(seen.bounded_ticks > 0, "{seen:?}");
    assert!(seen.envelope_reached, "{seen:?}");
    assert_eq!(
        seen.over_bound,
        vec![],
        "commanded surface speed over the bound"
    );
    assert_eq!(
        seen.moving_in_envelope,
        vec![],
        "the arm still moved when its worst-case envelope reached it"
    );
}

#[test]
fn fresh_tracking_of_a_far_human_is_not_bounded() {
    let seen = run(Vector3::new(1.5, 0.0, 0.3), 10.0, 3.0);
    assert_eq!((seen.stale_ticks, seen.bounded_ticks), (0, 0), "{seen:?}");
}
