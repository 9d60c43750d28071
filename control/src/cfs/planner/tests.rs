use super::*;
use crate::geometry::capsule_capsule;
use crate::ssa::{SafetyController, SsaParams};
use crate::workcell::Workcell;

fn model() -> RobotModel {
    RobotModel::from_urdf_str(include_str!("../../../urdf/lrmate200id7l.urdf")).unwrap()
}

fn human_distance(m: &RobotModel, q: &JointVector, h: &HumanState, p: &CfsParams) -> f64 {
    let poses = m.fk(q);
    let mut best = f64::INFINITY;
    for part in h.body(&p.radii).parts().iter().flatten() {
        for c in 0..poses.n_capsules {
            if poses.capsule_links[c] > 0 {
                best = best.min(capsule_capsule(&poses.capsules[c], &part.capsule).distance);
            }
        }
    }
    best
}

/// The cost of the module docs, written out directly.
fn direct_cost(p: &CfsParams, pts: &[JointVector], qd0: &JointVector, g: &JointVector) -> f64 {
    let h = p.horizon;
    let dt = p.dt;
    let hf = h as f64;
    let q = |t: isize| -> JointVector {
        if t < 0 {
            pts[0] - qd0 * dt
        } else if t as usize > h {
            pts[h]
        } else {
            pts[t as usize]
        }
    };
    let mut c = 0.0;
    for t in 1..=h as isize {
        c += p.w_goal / hf * (q(t) - g).norm_squared();
        c += p.w_vel / hf * ((q(t) - q(t - 1)) / dt).norm_squared();
    }
    c += p.w_terminal * (q(h as isize) - g).norm_squared();
    for t in 0..=h as isize {
        c += p.w_acc / hf * ((q(t + 1) - q(t) * 2.0 + q(t - 1)) / (dt * dt)).norm_squared();
    }
    c
}

fn check_limits(m: &RobotModel, plan: &Plan, scale: f64) {
    let lim = m.limits();
    for (i, q) in plan.points().iter().enumerate() {
        assert!(
            lim.contains(q),
            "point {i} outside the position limits: {q:?}"
        );
        if i > 0 {
            let v = (q - plan.points()[i - 1]) / plan.dt;
            for j in 0..DOF {
                assert!(
                    v[j].abs() <= lim.velocity[j] * scale * (1.0 + 1e-6) + 1e-6,
                    "point {i} joint {j}"
                );
            }
        }
    }
}

#[test]
fn free_space_plan_converges_to_the_goal_within_limits() {
    let m = model();
    let cell = Workcell::experiment(&m).unwrap();
    let params = CfsParams::default();
    let mut planner = CfsPlanner::new(&m, &cell.obstacles, params.clone()).unwrap();
    let (q0, goal) = (cell.task.idle.q, cell.task.disk.q);
    let out = planner.plan(0.0, &q0, &JointVector::zeros(), &goal, &[]);
    assert!(out.converged(), "{:?} after {}", out.source, out.iterations);
    let plan = out.plan;
    assert_eq!(plan.points().len(), params.horizon + 1);
    assert_eq!(plan.points()[0], q0);
    check_limits(&m, &plan, params.velocity_scale);
    assert!((plan.points()[params.horizon] - goal).amax() < 0.02);
    assert!(plan.min_static_distance >= params.static_clearance - 1e-3);
    for q in plan.points() {
        assert!(cell.static_clearance(&m, q) >= params.static_clearance - 1e-3);
    }
    // The reported cost is the documented cost.
    let direct = direct_cost(&params, plan.points(), &JointVector::zeros(), &goal);
    assert!(
        (plan.cost - direct).abs() < 1e-9 * (1.0 + direct),
        "{} vs {direct}",
        plan.cost
    );
}

#[test]
fn static_human_on_the_straight_line_is_avoided_by_plan_and_execution() {
    let m = model();
    let cell = Workcell::experiment(&m).unwrap();
    let params = CfsParams::default();
    let ssa_params = SsaParams::default();
    // Disk → RAM: the longest straight move of the cell, across the shared zone.
    let (q0, goal) = (cell.task.disk.q, cell.task.ram.q);
    // The wrist sits on the flange's straight-line (joint-space) path, at the first point
    // from half way on that leaves the start and the goal clear of d_min.
    let (fl, off) = m.flange();
    let human = (10..=14)
        .map(|i| {
            let q = q0 + (goal - q0) * (i as f64 * 0.05);
            HumanState::wrist_at(m.frame_pose(&m.fk(&q), fl, &off).translation.vector)
        })
        .find(|h| {
            human_distance(&m, &q0, h, &params) > ssa_params.d_min + 0.02
                && human_distance(&m, &goal, h, &params) > ssa_params.d_min + 0.02
        })
        .expect("a blocking human position with clear start and goal");
    assert!(
        (0..=20).any(|i| {
            let q = q0 + (goal - q0) * (i as f64 / 20.0);
            human_distance(&m, &q, &human, &params) < ssa_params.d_min
        }),
        "the straight line must violate d_min for this test to mean anything"
    );

    let mut planner = CfsPlanner::new(&m, &cell.obstacles, params.clone()).unwrap();
    let out = planner.plan(0.0, &q0, &JointVector::zeros(), &goal, &[(0.0, human)]);
    assert!(out.converged(), "{:?} after {}", out.source, out.iterations);
    check_limits(&m, &out.plan, params.velocity_scale);
    for (s, q) in out.plan.points()[1..].iter().enumerate() {
        let d = human_distance(&m, q, &human, &params);
        assert!(d >= planner.human_clearance_at(s) - 1e-3, "step {s}: {d}");
    }
    let d_start = human_distance(&m, &q0, &human, &params);
    assert!(
        d_start > ssa_params.d_min,
        "start already too close: {d_start}"
    );
    assert!(out.plan.min_human_distance >= params.human_clearance - 1e-3);
    assert!(
        (out.plan.points()[params.horizon] - goal).amax() < 0.05,
        "reaches the goal"
    );

    // Execute at 125 Hz: u_ref = plan velocity + P feedback, through the SSA projection.
    let mut ssa = SafetyController::new(&m, ssa_params.clone()).unwrap();
    let dt = 0.008;
    let mut q = q0;
    let mut min_d = f64::INFINITY;
    let mut min_plan_d = f64::INFINITY;
    for k in 0..=(out.plan.end_time() / dt) as usize + 50 {
        let t = k as f64 * dt;
        let (q_ref, qd_ref) = out.plan.sample(t);
        min_plan_d = min_plan_d.min(human_distance(&m, &q_ref, &human, &params));
        let u_ref = qd_ref + (q_ref - q) * 5.0;
        let o = ssa.project(&q, &u_ref, &[human], dt);
        q += o.u * dt;
        let d = human_distance(&m, &q, &human, &params);
        min_d = min_d.min(d);
        assert!(m.limits().contains(&q));
    }
    assert!(min_plan_d >= ssa_params.d_min, "sampled plan: {min_plan_d}");
    assert!(min_d >= ssa_params.d_min, "executed: {min_d}");
    assert!((q - goal).amax() < 0.05, "arrives: {q:?}");
}

#[test]
fn non_convergence_keeps_a_feasible_plan_and_flags_it() {
    let m = model();
    let cell = Workcell::experiment(&m).unwrap();
    let params = CfsParams {
        max_iterations: 1,
        horizon: 20,
        ..CfsParams::default()
    };
    let mut planner = CfsPlanner::new(&m, &cell.obstacles, params.clone()).unwrap();
    let (q0, goal) = (cell.task.idle.q, cell.task.disk.q);
    let (fl, off) = m.flange();
    let mid = q0 + (goal - q0) * 0.5;
    let human = HumanState::wrist_at(m.frame_pose(&m.fk(&mid), fl, &off).translation.vector);
    let out = planner.plan(0.0, &q0, &JointVector::zeros(), &goal, &[(0.0, human)]);
    assert!(!out.converged() && !out.plan.converged);
    assert_ne!(out.source, PlanSource::Converged);
    check_limits(&m, &out.plan, params.velocity_scale);
    if out.source == PlanSource::LastFeasibleIterate {
        assert!(out.plan.min_human_distance >= params.human_clearance - 1e-3);
    }
    // With a converged plan in force, an impossible goal (the human sits on it) keeps it.
    let short = CfsParams {
        horizon: 20,
        ..CfsParams::default()
    };
    let mut planner = CfsPlanner::new(&m, &cell.obstacles, short).unwrap();
    let first = planner.plan(0.0, &q0, &JointVector::zeros(), &goal, &[]);
    assert!(first.converged());
    let at_goal = HumanState::wrist_at(cell.task.disk.flange_position);
    let out = planner.plan(0.1, &q0, &JointVector::zeros(), &goal, &[(0.0, at_goal)]);
    assert_ne!(out.source, PlanSource::Converged);
    if out.source == PlanSource::PreviousPlan {
        assert_eq!(out.plan.points(), first.plan.points());
    }
    check_limits(&m, &out.plan, 1.0);
}

#[test]
fn plans_near_the_joint_limits_stay_inside() {
    let m = model();
    let params = CfsParams::default();
    let mut planner = CfsPlanner::new(&m, &[], params.clone()).unwrap();
    let lim = *m.limits();
    let q0 = JointVector::from_fn(|j, _| lim.upper[j] - 0.01);
    // A goal beyond the limits is clamped; the overshooting dynamics must not leave them.
    let goal = JointVector::from_fn(|j, _| lim.upper[j] + 1.0);
    let qd0 = JointVector::from_fn(|j, _| lim.velocity[j] * params.velocity_scale * 0.5);
    let out = planner.plan(0.0, &q0, &qd0, &goal, &[]);
    check_limits(&m, &out.plan, params.velocity_scale);
}

#[test]
fn sample_interpolates_positions_and_velocities() {
    let mut plan = Plan::hold(1.0, &JointVector::zeros(), 0.1);
    plan.points[1] = JointVector::repeat(0.1);
    plan.points[2] = JointVector::repeat(0.3);
    plan.len = 3;
    let (q, qd) = plan.sample(1.15);
    assert!((q[0] - 0.2).abs() < 1e-12 && (qd[0] - 2.0).abs() < 1e-9);
    let (q, qd) = plan.sample(5.0);
    assert_eq!((q[3], qd[3]), (0.3, 0.0));
    let (q, _) = plan.sample(0.0);
    assert_eq!(q[0], 0.0);
    assert!((plan.end_time() - 1.2).abs() < 1e-12);
}

#[test]
fn replan_trigger_follows_the_paper_rule() {
    let mut trig = ReplanTrigger::new(0.35, 0.5);
    let g1 = JointVector::repeat(0.1);
    let g2 = JointVector::repeat(0.2);
    assert!(trig.should_replan(0.0, &g1, 1.0), "first goal");
    assert!(!trig.should_replan(0.1, &g1, 1.0), "same goal, far human");
    assert!(
        !trig.should_replan(0.2, &g1, 0.3),
        "close, but within min_interval"
    );
    assert!(trig.should_replan(0.6, &g1, 0.3), "close");
    assert!(trig.should_replan(0.7, &g2, 1.0), "new goal");
}

#[test]
fn invalid_parameters_give_their_errors() {
    let m = model();
    let bad = |f: &dyn Fn(&mut CfsParams)| {
        let mut p = CfsParams::default();
        f(&mut p);
        match CfsPlanner::new(&m, &[], p.clone()).unwrap_err() {
            CfsParamError::Params(e) => {
                // The constructor applies exactly the rules of `validate`.
                assert_eq!(Err(e.clone()), p.validate());
                e.keys().iter().map(|k| k.to_string()).collect::<Vec<_>>()
            }
            other => panic!("expected a parameter error, got {other:?}"),
        }
    };
    assert_eq!(bad(&|p| p.horizon = 1), ["horizon"]);
    assert_eq!(bad(&|p| p.horizon = 100), ["horizon"]);
    assert_eq!(bad(&|p| p.dt = 0.0), ["dt"]);
    assert_eq!(bad(&|p| p.w_acc = -1.0), ["w_acc"]);
    assert_eq!(bad(&|p| p.human_clearance = f64::NAN), ["human_clearance"]);
    assert_eq!(bad(&|p| p.velocity_scale = 0.0), ["velocity_scale"]);
    assert_eq!(bad(&|p| p.max_iterations = 0), ["max_iterations"]);
    assert_eq!(bad(&|p| p.radii.wrist = -0.1), ["radii.wrist"]);
    assert_eq!(
        bad(&|p| {
            p.tolerance = 0.0;
            p.horizon = 0;
        }),
        ["horizon", "tolerance"],
        "every problem at once"
    );
    let bad_box = BoxObstacle::new("flat", [0.0; 3], [1.0, 0.0, 1.0]);
    assert!(matches!(
        CfsPlanner::new(&m, &[bad_box], CfsParams::default()),
        Err(CfsParamError::Obstacles(_))
    ));
}

/// The planner takes exactly the horizons the telemetry record can carry: 63 steps is the
/// 64-point record, 64 steps is refused (the run configuration once accepted 64).
#[test]
fn the_longest_horizon_fills_the_telemetry_record_exactly() {
    use crate::cfs::MAX_HORIZON;
    use crate::telemetry::MAX_PLAN_POINTS;
    let m = model();
    let at = |h| CfsParams {
        horizon: h,
        ..CfsParams::default()
    };
    assert_eq!(MAX_HORIZON + 1, MAX_PLAN_POINTS);
    assert!(CfsPlanner::new(&m, &[], at(MAX_HORIZON)).is_ok());
    let e = CfsPlanner::new(&m, &[], at(MAX_HORIZON + 1))
        .unwrap_err()
        .to_string();
    assert_eq!(e, "horizon: must be in [2, 63], got 64");
}

/// Disk → RAM with a static human on the straight line (the planner benchmark's problem, with
/// the cell's own boxes): the case where pruning and constraint generation both act.
fn blocked_disk_to_ram(
    m: &RobotModel,
) -> (Workcell, JointVector, JointVector, Vec<(f64, HumanState)>) {
    let cell = Workcell::experiment(m).unwrap();
    let (q0, goal) = (cell.task.disk.q, cell.task.ram.q);
    let (fl, off) = m.flange();
    let mid = q0 + (goal - q0) * 0.5;
    let wrist = m.frame_pose(&m.fk(&mid), fl, &off).translation.vector;
    let human = HumanState {
        elbow: Some(wrist + nalgebra::Vector3::new(0.25, -0.05, 0.05)),
        ..HumanState::wrist_at(wrist)
    };
    (cell, q0, goal, vec![(0.0, human)])
}

/// The clearance of every robot link to every obstacle part — not only the linearised
/// candidates — at each plan point is at least what the planner was asked for.
fn assert_clears_every_pair(
    m: &RobotModel,
    planner: &CfsPlanner,
    cell: &Workcell,
    plan: &Plan,
    human: &HumanState,
) {
    let p = planner.params();
    for (s, q) in plan.points()[1..].iter().enumerate() {
        let poses = m.fk(q);
        for c in 0..poses.n_capsules {
            let link = poses.capsule_links[c];
            if link == 0 {
                continue;
            }
            for part in human.body(&p.radii).parts().iter().flatten() {
                let d = capsule_capsule(&poses.capsules[c], &part.capsule).distance;
                assert!(
                    d >= planner.human_clearance_at(s) - 1e-3,
                    "step {s} link {link}: human {d}"
                );
            }
            for b in cell.obstacles.iter().filter(|b| b.checks_link(link)) {
                let d = crate::geometry::capsule_box(&poses.capsules[c], b)
                    .expect("checked link")
                    .distance;
                assert!(
                    d >= p.static_clearance - 1e-3,
                    "step {s} link {link}: {} {d}",
                    b.name
                );
            }
        }
    }
}

#[test]
fn pruned_qps_give_the_full_qp_solution_and_clear_every_pair() {
    let m = model();
    let (cell, q0, goal, occ) = blocked_disk_to_ram(&m);
    let params = CfsParams {
        horizon: 30,
        dt: 4.0 / 30.0,
        ..CfsParams::default()
    };
    let mut pruned = CfsPlanner::new(&m, &cell.obstacles, params.clone()).unwrap();
    let mut full = CfsPlanner::new(&m, &cell.obstacles, params.clone()).unwrap();
    full.set_row_pruning(false);
    let qd0 = JointVector::zeros();

    // Iteration by iteration from the same first iterate: the same QP solutions, although the
    // pruned QPs hold a fraction of the rows.
    let full_rows = 4 * full.layout.n() + full.layout.candidates() + params.horizon;
    for k in 1..=3 {
        let limited = CfsParams {
            max_iterations: k,
            ..params.clone()
        };
        let mut p = CfsPlanner::new(&m, &cell.obstacles, limited.clone()).unwrap();
        let mut f = CfsPlanner::new(&m, &cell.obstacles, limited).unwrap();
        f.set_row_pruning(false);
        p.plan(0.0, &q0, &qd0, &goal, &occ);
        f.plan(0.0, &q0, &qd0, &goal, &occ);
        // clarabel stops at a relative gap of 1e-5, so the objectives agree to about that;
        // the objective is flat along the slack-penalised first QP, so its iterates may differ
        // by centiradians at equal cost.
        let (op, of) = (p.solver.solution.obj_val, f.solver.solution.obj_val);
        assert!(
            (op - of).abs() <= 2e-5 * of.abs().max(1.0),
            "iteration {k}: QP objective {op} vs {of}"
        );
        let (jp, jf) = (
            p.cost.value(&p.x_ref, &q0, &qd0, &goal),
            f.cost.value(&f.x_ref, &q0, &qd0, &goal),
        );
        assert!(
            (jp - jf).abs() <= 1e-3 * jf,
            "iteration {k}: J {jp} vs {jf}"
        );
        assert_eq!(f.a.m, full_rows, "the full QP keeps every row");
        assert!(
            p.a.m * 2 < full_rows,
            "iteration {k}: {} of {full_rows} rows kept",
            p.a.m
        );
    }

    // Whole replans: both converge to the same cost; the pruned plan clears every pair.
    let a = pruned.plan(0.0, &q0, &qd0, &goal, &occ);
    let b = full.plan(0.0, &q0, &qd0, &goal, &occ);
    assert!(
        a.converged() && b.converged(),
        "{:?} {:?}",
        a.source,
        b.source
    );
    assert_eq!(b.qp_solves, b.iterations, "nothing to add to the full QP");
    assert!(
        a.qp_solves > a.iterations,
        "this case needs constraint generation: {} solves, {} iterations",
        a.qp_solves,
        a.iterations
    );
    assert!(
        (a.plan.cost - b.plan.cost).abs() <= params.cost_tolerance * b.plan.cost,
        "pruned {} vs full {}",
        a.plan.cost,
        b.plan.cost
    );
    check_limits(&m, &a.plan, params.velocity_scale);
    assert_clears_every_pair(&m, &pruned, &cell, &a.plan, &occ[0].1);
    assert!(a.plan.min_human_distance >= params.human_clearance - 1e-3);
}
