//! External trajectories (issue #14, item 3) as the session's nominal motion, on synthetic time
//! against the simulated link as `serocs run` has it: a trajectory is followed to its goal,
//! a new one preempts it, a cancel holds the arm without a jump, and a human standing in the
//! way makes the arm stop short of it and wait until the trajectory is aborted for
//! `path_timeout`.

mod fixture;

use nalgebra::Vector3;
use serocs_control::cell::{CellConfig, HumanObservation};
use serocs_control::motion::MotionLimits;
use serocs_control::predict::PredictorKind;
use serocs_control::robot::{JointVector, LinkPoses};
use serocs_control::session::{MotionCommand, Session, SessionInput};
use serocs_control::sim::controller_link::{LinkModel, SimulatedLink};
use serocs_control::study::true_distance;
use serocs_control::trajectory::{
    AbortReason, FollowParams, FollowState, Trajectory, TrajectoryPoint,
};

use fixture::{far_human, fixture};

/// A session following external trajectories, its simulated arm at the task's idle pose.
struct Rig {
    session: Session,
    link: SimulatedLink,
    dt: f64,
    k: u64,
    poses: LinkPoses,
    /// Smallest true robot–human distance seen, m.
    min_distance: f64,
    /// Largest change of the commanded setpoint between two ticks, per tick, rad.
    max_setpoint_step: f64,
    last_setpoint: Option<JointVector>,
}

impl Rig {
    fn new(params: FollowParams) -> Self {
        let f = fixture();
        let cfg = CellConfig {
            predictor: PredictorKind::NoPrediction,
            plan_in_tick: false,
            ..CellConfig::default()
        };
        let dt = cfg.period;
        let mut session = Session::new(f.model.clone(), &f.workcell, &f.models, cfg, None).unwrap();
        session.follow_external(params);
        let q0 = f.workcell.task.idle.q;
        let link = SimulatedLink::new(LinkModel::as_run(), MotionLimits::lrmate200id7l(), q0);
        Self {
            session,
            link,
            dt,
            k: 0,
            poses: LinkPoses::default(),
            min_distance: f64::INFINITY,
            max_setpoint_step: 0.0,
            last_setpoint: None,
        }
    }

    fn t(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// Runs for `seconds` with the human at `wrist` (far away when `None`).
    fn run(&mut self, seconds: f64, wrist: Option<Vector3<f64>>) {
        let f = fixture();
        for _ in 0..(seconds / self.dt).round() as u64 {
            let t = self.t();
            let arm = self.link.arm();
            f.model.forward_kinematics(&arm.positions, &mut self.poses);
            let obs = match wrist {
                Some(w) => [HumanObservation {
                    t_capture: t,
                    wrist: w,
                    elbow: None,
                    action: 0,
                }],
                None => far_human(t),
            };
            let d = true_distance(
                &self.poses,
                obs[0].wrist,
                None,
                &CellConfig::default().ssa.radii,
            );
            self.min_distance = self.min_distance.min(d);
            self.link.poll(t);
            let (state, status) = self.link.report(t);
            let out = self.session.tick(&SessionInput {
                link: status,
                truth_min_distance: Some(d),
                ..SessionInput::at(t, state, &obs)
            });
            assert!(out.plan_request.is_none(), "no CFS replan while following");
            if let MotionCommand::Move { q, .. } = out.motion {
                if let Some(last) = self.last_setpoint {
                    self.max_setpoint_step = self.max_setpoint_step.max((q - last).amax());
                }
                self.last_setpoint = Some(q);
            }
            self.link.command(t, &out.motion, out.clear_link_fault);
            self.link.step(self.dt);
            self.k += 1;
        }
    }

    fn arm(&self) -> JointVector {
        self.link.arm().positions
    }

    fn state(&self) -> serocs_control::trajectory::TrajectoryTelemetry {
        self.session.telemetry().trajectory
    }
}

/// A trajectory from `from` to `to` in `seconds`, through 10 points with velocities (a
/// smooth cosine profile, as a time-parameterised MoveIt plan has).
fn trajectory(from: JointVector, to: JointVector, seconds: f64) -> Trajectory {
    let n = 10;
    let points = (0..=n)
        .map(|i| {
            let s = i as f64 / n as f64;
            let shape = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
            let rate = 0.5 * std::f64::consts::PI * (std::f64::consts::PI * s).sin() / seconds;
            TrajectoryPoint {
                t: s * seconds,
                q: from + (to - from) * shape,
                qd: Some((to - from) * rate),
            }
        })
        .collect();
    Trajectory::new(points, &fixture().model).expect("a valid trajectory")
}

fn away(q0: JointVector) -> JointVector {
    q0 + JointVector::from([0.5, 0.2, -0.2, 0.3, 0.2, -0.4])
}

#[test]
fn a_trajectory_is_followed_to_its_goal_within_tolerance() {
    let params = FollowParams::default();
    let mut rig = Rig::new(params);
    let q0 = rig.arm();
    rig.run(0.5, None);
    assert_eq!(rig.state().state, FollowState::Idle);
    assert!(
        (rig.arm() - q0).amax() < 1e-6,
        "idle: the arm holds where it started"
    );
    let goal = away(q0);
    assert!(rig.session.start_trajectory(7, &trajectory(q0, goal, 3.0)));
    let mut worst_error: f64 = 0.0;
    for _ in 0..200 {
        rig.run(0.05, None);
        let s = rig.state();
        if s.state != FollowState::Following {
            break;
        }
        let e = s.error.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        worst_error = worst_error.max(e);
    }
    let s = rig.state();
    assert_eq!(s.id, 7);
    assert_eq!(s.state, FollowState::Succeeded, "{s:?}");
    assert!((rig.arm() - goal).amax() <= params.goal_tolerance + 1e-9);
    assert!(
        worst_error < params.path_tolerance,
        "the arm stayed on the path: worst error {worst_error} rad"
    );
    // It holds at the goal afterwards.
    rig.run(1.0, None);
    assert!((rig.arm() - goal).amax() <= params.goal_tolerance);
}

#[test]
fn a_new_trajectory_preempts_the_one_in_progress() {
    let mut rig = Rig::new(FollowParams::default());
    let q0 = rig.arm();
    rig.run(0.2, None);
    rig.session
        .start_trajectory(1, &trajectory(q0, away(q0), 4.0));
    rig.run(1.5, None);
    assert_eq!(rig.state().id, 1);
    assert_eq!(rig.state().state, FollowState::Following);
    let here = rig.arm();
    let second = q0 + JointVector::from([-0.3, 0.1, 0.1, -0.2, 0.0, 0.3]);
    rig.session
        .start_trajectory(2, &trajectory(here, second, 3.0));
    rig.run(8.0, None);
    let s = rig.state();
    assert_eq!((s.id, s.state), (2, FollowState::Succeeded), "{s:?}");
    assert!((rig.arm() - second).amax() <= FollowParams::default().goal_tolerance);
}

#[test]
fn a_cancel_holds_the_arm_without_a_jump() {
    let mut rig = Rig::new(FollowParams::default());
    let q0 = rig.arm();
    rig.run(0.2, None);
    rig.session
        .start_trajectory(3, &trajectory(q0, away(q0), 3.0));
    rig.run(1.5, None);
    let before = rig.max_setpoint_step;
    assert!(rig.session.cancel_trajectory());
    rig.run(0.1, None);
    assert_eq!(rig.state().state, FollowState::Cancelled);
    rig.run(1.5, None);
    // The setpoint never stepped further in one tick than it did while following.
    assert!(
        rig.max_setpoint_step <= before + 1e-9,
        "no jump: {} rad per tick after the cancel, {before} before",
        rig.max_setpoint_step
    );
    // The arm stopped short of the goal and stays put.
    let held = rig.arm();
    assert!((held - away(q0)).amax() > 0.05, "it stopped on the way");
    rig.run(1.0, None);
    assert!((rig.arm() - held).amax() < 1e-3, "it holds");
    assert!(rig.link.arm().velocities.amax() < 1e-3);
}

#[test]
fn a_human_in_the_way_makes_the_arm_wait_then_the_trajectory_aborts() {
    let params = FollowParams {
        path_timeout: 2.0,
        ..FollowParams::default()
    };
    let mut rig = Rig::new(params);
    let q0 = rig.arm();
    // The arm reaches for the disk, where the human's hand is.
    let f = fixture();
    let goal = f.workcell.task.disk.q;
    let mut poses = LinkPoses::default();
    f.model.forward_kinematics(&goal, &mut poses);
    let (li, off) = f.model.flange();
    let wrist = f.model.frame_pose(&poses, li, &off).translation.vector;
    rig.run(0.2, Some(wrist));
    assert!(rig.min_distance > 0.3, "the human starts clear of the arm");
    rig.session.start_trajectory(4, &trajectory(q0, goal, 3.0));
    rig.run(12.0, Some(wrist));
    let s = rig.state();
    assert_eq!(s.state, FollowState::Aborted, "{s:?}");
    assert_eq!(s.reason, AbortReason::HumanBlocking, "{s:?}");
    assert!(
        s.progress < s.duration,
        "it never got past the human: {s:?}"
    );
    // The arm stopped before it touched the hand. (It does come closer than d_min: the SSA
    // alone, without the CFS clearance the task's plans keep, lets a trajectory that reaches
    // into the hand approach to the protective-stop distance; see docs/ros1.md.)
    assert!(
        rig.min_distance > 0.0,
        "stopped short of contact: {} m",
        rig.min_distance
    );
    // Aborted, it holds.
    let held = rig.arm();
    rig.run(1.0, Some(wrist));
    assert!((rig.arm() - held).amax() < 1e-3);
}
