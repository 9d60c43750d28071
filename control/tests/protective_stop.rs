//! The protective stop (issue #12, defect 6): a human at the robot, standing still or chasing
//! the tool at 0.25, 1.0 and 1.6 m/s, never sees the robot move while they are in contact.
//!
//! The session runs on synthetic time against the simulated link as `serocs run` has it
//! (state latency, acknowledgement pacing, the client's mailbox), the human is observed
//! exactly (capture time = tick time) so what is tested is the stop rule, not the tracker, and
//! contact is judged on the *true* arm and human capsules.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{CellConfig, HumanObservation};
use serocs_control::geometry::{Capsule, capsule_capsule};
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::robot::LinkPoses;
use serocs_control::session::{MotionCommand, Session, SessionInput};
use serocs_control::sim::controller_link::{LinkModel, SimulatedLink};
use serocs_control::study::true_distance;
use serocs_control::telemetry::fault;

use fixture::fixture;

/// How the test human moves, given the true flange position.
#[derive(Debug, Clone, Copy)]
enum Human {
    /// Standing at this offset from where the flange starts.
    Static(Vector3<f64>),
    /// Starting at this offset from the flange, walking at `speed` m/s towards the nearest
    /// point of the arm (a person reaching into it, which the arm cannot simply outrun) until
    /// `until` s, then away at the same speed.
    Chasing {
        from: Vector3<f64>,
        speed: f64,
        until: f64,
    },
}

/// What a run saw.
#[derive(Debug, Default)]
struct Seen {
    /// Ticks in contact (true distance < 0).
    contact_ticks: u64,
    /// A motion point was commanded while in contact.
    moved_in_contact: u64,
    /// Largest true arm joint speed while in contact, later than the braking time after the
    /// stop was first commanded, rad/s.
    arm_speed_in_contact: f64,
    /// Smallest true distance, m.
    min_distance: f64,
    /// Ticks in protective stop.
    stop_ticks: u64,
    /// A Move commanded while the true distance had not stayed above d_min for
    /// resume_after_s since the last stop.
    early_resume: bool,
    /// Motion resumed after a protective stop.
    resumed: bool,
}

/// The longest a joint of the arm takes to brake from full speed at its acceleration limit
/// (the simulated arm brakes at `max_acceleration`, 2.5 × the velocity limit per second).
const BRAKING_S: f64 = 0.4 + 0.05;

fn run(human: Human, duration: f64) -> (Seen, Session) {
    let f = fixture();
    let cfg = CellConfig {
        predictor: PredictorKind::NoPrediction,
        plan_in_tick: true,
        ..CellConfig::default()
    };
    let (dt, ssa) = (cfg.period, cfg.ssa.clone());
    let mut s = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
    let q0 = f.workcell.task.idle.q;
    let mut link = SimulatedLink::new(LinkModel::as_run(), MotionLimits::lrmate200id7l(), q0);
    let mut poses = LinkPoses::default();
    let flange_of = |poses: &mut LinkPoses, q: &serocs_control::robot::JointVector| {
        f.model.forward_kinematics(q, poses);
        let (li, off) = f.model.flange();
        f.model.frame_pose(poses, li, &off).translation.vector
    };
    let start = flange_of(&mut poses, &q0);
    let mut wrist = match human {
        Human::Static(offset) | Human::Chasing { from: offset, .. } => start + offset,
    };
    let mut seen = Seen {
        min_distance: f64::INFINITY,
        ..Seen::default()
    };
    let mut stop_since: Option<f64> = None;
    let mut clear_since: Option<f64> = None;
    let mut was_stopped = false;
    for k in 0..(duration / dt).round() as u64 {
        let t = k as f64 * dt;
        let arm = link.arm();
        flange_of(&mut poses, &arm.positions);
        if let Human::Chasing { speed, until, .. } = human {
            let to = nearest_axis_point(&poses, wrist) - wrist;
            let step = speed * dt;
            if t < until {
                if to.norm() > step {
                    wrist += to.normalize() * step;
                }
            } else if to.norm() > 1e-9 {
                wrist -= to.normalize() * step;
            }
        }
        let d = true_distance(&poses, wrist, None, &ssa.radii);
        seen.min_distance = seen.min_distance.min(d);
        clear_since = if d > ssa.d_min {
            clear_since.or(Some(t))
        } else {
            None
        };
        link.poll(t);
        let (state, status) = link.report(t);
        let obs = [HumanObservation {
            t_capture: t,
            wrist,
            elbow: None,
            action: 0,
        }];
        let out = s.tick(&SessionInput {
            link: status,
            truth_min_distance: Some(d),
            ..SessionInput::at(t, state, &obs)
        });
        let stopped = s.telemetry().faults.is_active(fault::PROTECTIVE_STOP);
        if stopped {
            seen.stop_ticks += 1;
            stop_since.get_or_insert(t);
            assert!(
                !matches!(out.motion, MotionCommand::Move { .. }),
                "t = {t}: a protective stop streams no motion"
            );
            assert!(
                s.telemetry().robot.qd_cmd.iter().all(|v| *v == 0.0),
                "t = {t}: commanded speed is zero in a protective stop"
            );
        } else {
            stop_since = None;
        }
        let moving = matches!(out.motion, MotionCommand::Move { .. });
        if was_stopped && !stopped && moving {
            seen.resumed = true;
            // The session saw the distance of the arm as its last state reported it, so allow
            // one state period of slack against the truth.
            let clear_for = clear_since.map_or(0.0, |c| t - c);
            if clear_for + 0.03 < ssa.resume_after_s {
                seen.early_resume = true;
            }
        }
        was_stopped = stopped;
        if d < 0.0 {
            seen.contact_ticks += 1;
            if moving {
                seen.moved_in_contact += 1;
            }
            if stop_since.is_some_and(|s0| t - s0 > BRAKING_S) {
                let v = arm.velocities.amax();
                seen.arm_speed_in_contact = seen.arm_speed_in_contact.max(v);
            }
        }
        link.command(t, &out.motion, out.clear_link_fault);
        link.step(dt);
    }
    (seen, s)
}

/// The point on the arm's capsule axes nearest to `p`.
fn nearest_axis_point(poses: &LinkPoses, p: Vector3<f64>) -> Vector3<f64> {
    poses
        .capsules()
        .iter()
        .map(|c| capsule_capsule(c, &Capsule::sphere(p, 0.0)))
        .min_by(|a, b| a.distance.total_cmp(&b.distance))
        .expect("the arm has capsules")
        .point_a
}

fn assert_never_moves_in_contact(name: &str, seen: &Seen) {
    assert_eq!(
        seen.moved_in_contact, 0,
        "{name}: a motion point was commanded in contact ({seen:?})"
    );
    assert!(
        seen.arm_speed_in_contact < 1e-6,
        "{name}: the arm still moved in contact after braking ({seen:?})"
    );
    assert!(
        !seen.early_resume,
        "{name}: motion resumed before the distance stayed above d_min ({seen:?})"
    );
}

#[test]
fn a_human_standing_on_the_tool_stops_the_robot_from_the_first_tick() {
    let (seen, s) = run(Human::Static(Vector3::zeros()), 2.0);
    assert!(
        seen.contact_ticks > 0 && seen.min_distance < 0.0,
        "{seen:?}"
    );
    assert_never_moves_in_contact("static", &seen);
    assert!(seen.stop_ticks as f64 * 0.008 > 1.9, "{seen:?}");
    let m = s.summary().metrics;
    let why = m.at_min_distance.expect("frames were scored");
    assert!(why.held && why.commanded_speed == 0.0, "{why:?}");
    assert!(
        why.explanation().contains("the human moved into it"),
        "{}",
        why.explanation()
    );
}

#[test]
fn a_human_chasing_the_tool_never_sees_it_move_in_contact_and_it_resumes_after_they_leave() {
    for speed in [0.25, 1.0, 1.6] {
        let name = format!("chasing at {speed} m/s");
        let human = Human::Chasing {
            from: Vector3::new(0.0, 0.6, 0.0),
            speed,
            until: 4.0,
        };
        let (seen, s) = run(human, 8.0);
        eprintln!("{name}: {seen:?}");
        assert!(
            seen.contact_ticks > 0,
            "{name}: the human reached the robot ({seen:?})"
        );
        assert_never_moves_in_contact(&name, &seen);
        assert!(seen.resumed, "{name}: motion resumed once clear ({seen:?})");
        let summary = s.summary();
        assert!(
            summary.metrics.share_protective_stop > 0.0,
            "{name}: time in protective stop is reported"
        );
        assert!(
            summary.faults_raised[fault::NAMES
                .iter()
                .position(|n| *n == "protective_stop")
                .unwrap()]
                >= 1
        );
        let why = summary.metrics.at_min_distance.unwrap();
        assert!(
            summary.metrics.min_distance >= 0.0 || why.held,
            "{name}: in contact the robot was held: {}",
            why.explanation()
        );
    }
}

#[test]
fn between_d_stop_and_d_min_the_ssa_steers_without_a_stop() {
    // A human 0.1 m from the tool (d_stop 0.05 < d < d_min 0.15 for the surfaces? the wrist
    // radius counts): the SSA's retreat acts, the protective stop does not, unless the
    // surfaces come closer than d_stop.
    let f = fixture();
    let ssa = CellConfig::default().ssa;
    let q0 = f.workcell.task.idle.q;
    let mut poses = LinkPoses::default();
    f.model.forward_kinematics(&q0, &mut poses);
    let (li, off) = f.model.flange();
    let flange = f.model.frame_pose(&poses, li, &off).translation.vector;
    // Find an offset along +y that puts the surfaces 0.1 m apart.
    let mut y = 0.0;
    while true_distance(&poses, flange + Vector3::new(0.0, y, 0.0), None, &ssa.radii) < 0.1 {
        y += 0.001;
    }
    let (seen, s) = run(Human::Static(Vector3::new(0.0, y, 0.0)), 1.0);
    assert_eq!(seen.contact_ticks, 0);
    assert!(seen.min_distance >= ssa.d_stop, "{seen:?}");
    assert_eq!(seen.stop_ticks, 0, "{seen:?}");
    assert!(
        s.telemetry().safety.interventions > 0,
        "the SSA steered the arm"
    );
}
