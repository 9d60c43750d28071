use super::*;
use crate::geometry::{Capsule, HumanRadii, capsule_capsule};
use crate::ssa::qp::ProjectionQp;
use proptest::prelude::*;

const URDF: &str = include_str!("../../../urdf/lrmate200id7l.urdf");
const DT: f64 = 0.008;

fn model() -> RobotModel {
    RobotModel::from_urdf_str(URDF).unwrap()
}

fn spd(seed: [f64; 6]) -> SMatrix<f64, DOF, DOF> {
    let a = SMatrix::<f64, DOF, DOF>::from_fn(|i, j| {
        seed[(i + 2 * j) % 6] * ((i * 7 + j * 3) % 5) as f64 * 0.1
    });
    a * a.transpose() + SMatrix::identity() * 0.5
}

proptest! {
    /// The closed form equals the clarabel QP when the box is not binding.
    #[test]
    fn closed_form_equals_qp(
        l in proptest::array::uniform6(-1.0f64..1.0),
        u_ref in proptest::array::uniform6(-1.0f64..1.0),
        s in -1.0f64..1.0,
        seed in proptest::array::uniform6(-1.0f64..1.0),
    ) {
        let l = Row::from_row_slice(&l);
        prop_assume!(l.norm() > 0.1);
        let q = spd(seed);
        let u_ref = JointVector::from_row_slice(&u_ref);
        let cf = closed_form(&u_ref, &l, s, &q.try_inverse().unwrap());
        let mut qp = ProjectionQp::new(q, 2);
        let big = JointVector::repeat(1e3);
        let u = qp.solve(&u_ref, &(-big), &big, &[(l, s)]).expect("feasible");
        prop_assert!((u - cf).amax() < 1e-4, "qp {u:?} vs closed form {cf:?}");
        prop_assert!((l * cf)[0] <= s + 1e-9);
    }
}

/// Independent oracle for the distance of one robot capsule to a human part, at `q`.
fn pair_distance(m: &RobotModel, q: &JointVector, cap: usize, part: &Capsule) -> f64 {
    capsule_capsule(&m.fk(q).capsules[cap], part).distance
}

fn lims(m: &RobotModel) -> (JointVector, JointVector) {
    (m.limits().lower, m.limits().upper)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Whenever φ ≥ 0 for a pair (oracle: distance from FK, ḋ by finite differences along the
    /// command, not through the Jacobian), the command keeps the discrete φ̇ ≤ −η (unless the
    /// controller flagged its fallback), and it never exceeds the joint limits.
    #[test]
    fn projected_command_decreases_phi_and_respects_limits(
        qs in proptest::array::uniform6(0.0f64..1.0),
        ur in proptest::array::uniform6(-1.0f64..1.0),
        up in proptest::array::uniform6(-0.5f64..0.5),
        link_pick in 1usize..7,
        offset in proptest::array::uniform3(-0.25f64..0.25),
        vh in proptest::array::uniform3(-1.0f64..1.0),
        with_elbow in any::<bool>(),
    ) {
        let m = model();
        let (lo, hi) = lims(&m);
        let q = JointVector::from_fn(|j, _| lo[j] + (hi[j] - lo[j]) * qs[j]);
        let u_ref = JointVector::from_fn(|j, _| ur[j] * m.limits().velocity[j] * 0.3);
        let u_prev = JointVector::from_fn(|j, _| up[j]);
        // Put the wrist near a point of the chosen link, so φ ≥ 0 happens often.
        let poses = m.fk(&q);
        let base = poses.links[link_pick].translation.vector;
        let wrist = base + Vector3::from(offset);
        let vh = Vector3::from(vh);
        let human = HumanState {
            wrist,
            wrist_velocity: vh,
            elbow: with_elbow.then(|| wrist + Vector3::new(0.25, 0.05, -0.05)),
            elbow_velocity: vh * 0.5,
            margin: 0.02,
            time_ahead: 0.0,
        };
        let params = SsaParams::default();
        let mut ssa = SafetyController::new(&m, params.clone()).unwrap();
        ssa.set_velocity(&u_prev);
        let out = ssa.project(&q, &u_ref, &[human], DT);

        // Limits, always.
        let lim = m.limits();
        for j in 0..DOF {
            prop_assert!(out.u[j].abs() <= lim.velocity[j] * (1.0 + 1e-9));
            let qn = q[j] + out.u[j] * DT;
            prop_assert!(qn >= lim.lower[j] - 1e-9 && qn <= lim.upper[j] + 1e-9);
        }
        if out.fallback {
            return Ok(());
        }
        let body = human.body(&params.radii);
        let eps = 1e-7;
        for part in body.parts().iter().flatten() {
            for c in 0..m.capsules().len() {
                if m.capsules()[c].link == 0 {
                    continue;
                }
                let d = pair_distance(&m, &q, c, &part.capsule);
                let moved = |u: &JointVector, t: f64| {
                    let qn = q + u * t;
                    let mut hp = part.capsule;
                    hp.a += part.velocity_a * t;
                    hp.b += part.velocity_b * t;
                    pair_distance(&m, &qn, c, &hp)
                };
                let d_dot_prev = (moved(&u_prev, eps) - moved(&u_prev, -eps)) / (2.0 * eps);
                let d_dot_u = (moved(&out.u, eps) - moved(&out.u, -eps)) / (2.0 * eps);
                let phi = params.d_min.powi(2) - d * d.abs() - params.k_phi * d_dot_prev;
                // Skip pairs whose closest feature is ambiguous (non-smooth distance).
                let d_dot_fwd = (moved(&out.u, eps) - d) / eps;
                prop_assume!((d_dot_fwd - d_dot_u).abs() < 1e-3);
                if phi >= 0.0 {
                    let phi_next = params.d_min.powi(2) - d * d.abs()
                        - (2.0 * d.abs() * DT + params.k_phi) * d_dot_u;
                    prop_assert!(
                        phi_next - phi <= -params.eta * DT + 1e-5,
                        "pair capsule {c}: φ {phi} → {phi_next} (needs ≤ {})",
                        phi - params.eta * DT
                    );
                }
            }
        }
    }
}

#[test]
fn no_human_passes_u_ref_through_and_clamps_to_limits() {
    let m = model();
    let mut ssa = SafetyController::new(&m, SsaParams::default()).unwrap();
    let q = JointVector::zeros();
    let u = JointVector::from_row_slice(&[0.1, -0.2, 0.3, 0.0, 0.5, -0.1]);
    let out = ssa.project(&q, &u, &[], DT);
    assert_eq!(out.u, u);
    assert!(!out.intervened && !out.fallback && out.active == 0);
    assert_eq!(out.min_distance, f64::INFINITY);
    // At the upper limit of joint 2 a positive command is cut to 0.
    let mut q2 = q;
    q2[1] = m.limits().upper[1];
    let out = ssa.project(&q2, &u.map(|v| v.abs()), &[], DT);
    assert!(out.u[1].abs() < 1e-12 && out.intervened);
}

#[test]
fn far_human_does_not_intervene_close_approaching_human_does() {
    let m = model();
    let mut ssa = SafetyController::new(&m, SsaParams::default()).unwrap();
    let q = JointVector::zeros();
    // Flange at (0.55, 0, 0.805); move the arm forward (+x via joint 2).
    let u_ref = JointVector::from_row_slice(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
    let far = HumanState::wrist_at(Vector3::new(1.5, 0.0, 0.8));
    let out = ssa.project(&q, &u_ref, &[far], DT);
    assert!(!out.intervened && out.phi_max < 0.0);
    ssa.set_velocity(&JointVector::zeros());
    let mut near = HumanState::wrist_at(Vector3::new(0.80, 0.0, 0.75));
    near.wrist_velocity = Vector3::new(-0.3, 0.0, 0.0);
    let out = ssa.project(&q, &u_ref, &[near], DT);
    assert!(out.phi_max >= 0.0 && out.active >= 1, "{out:?}");
    assert!(out.intervened && !out.fallback);
    // The arm must not keep approaching: the projected joint-2 speed drops.
    assert!(out.u[1] < u_ref[1]);
    let c = out.closest.unwrap();
    assert!(c.distance < 0.2 && c.link >= 4);
}

#[test]
fn infeasible_projection_falls_back_to_a_retreat() {
    let m = model();
    let mut ssa = SafetyController::new(&m, SsaParams::default()).unwrap();
    let q = JointVector::zeros();
    // Two wrists on either side (±y) of the flange capsule (axis x ∈ [0.55, 0.57], z 0.805,
    // radius 0.035): the rows ask for opposite motions, so no command satisfies both.
    let r = 0.035 + 0.08;
    let near = HumanState::wrist_at(Vector3::new(0.56, r + 0.01, 0.805));
    let other = HumanState::wrist_at(Vector3::new(0.56, -(r + 0.03), 0.805));
    let out = ssa.project(&q, &JointVector::zeros(), &[near, other], DT);
    assert!(out.fallback && out.intervened, "{out:?}");
    // The retreat moves the closest robot point away from the nearer wrist (ḋ_robot > 0).
    let c = out.closest.unwrap();
    assert_eq!(c.human_index, 0);
    let poses = m.fk(&q);
    let jac = m.point_jacobian(&poses, c.link, &c.robot_point);
    let n = (c.robot_point - c.human_point).normalize();
    assert!(n.dot(&(jac * out.u)) > 1e-3, "{:?}", out.u);
    let (lo, hi) = ssa.command_bounds(&q, DT);
    assert!((0..DOF).all(|j| out.u[j] >= lo[j] && out.u[j] <= hi[j]));
}

#[test]
fn predicted_states_constrain_but_do_not_set_min_distance() {
    let m = model();
    let mut ssa = SafetyController::new(&m, SsaParams::default()).unwrap();
    let q = JointVector::zeros();
    let u_ref = JointVector::from_row_slice(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
    let now = HumanState::wrist_at(Vector3::new(1.4, 0.0, 0.8));
    let mut pred = HumanState::wrist_at(Vector3::new(0.80, 0.0, 0.80));
    pred.time_ahead = 0.15;
    pred.margin = 0.05;
    let out = ssa.project(&q, &u_ref, &[now, pred], DT);
    assert!(out.intervened, "the prediction alone must slow the arm");
    assert!(
        out.min_distance > 0.5,
        "min distance is the current human's"
    );
}

#[test]
fn invalid_parameters_give_their_errors() {
    let m = model();
    let bad = |f: &dyn Fn(&mut SsaParams)| {
        let mut p = SsaParams::default();
        f(&mut p);
        let e = SafetyController::new(&m, p.clone()).unwrap_err();
        // The constructor applies exactly the rules of `validate`.
        assert_eq!(Err(e.0.clone()), p.validate());
        e.0.keys().iter().map(|k| k.to_string()).collect::<Vec<_>>()
    };
    assert_eq!(bad(&|p| p.d_min = 0.0), ["d_min"]);
    assert_eq!(bad(&|p| p.d_min = f64::NAN), ["d_min"]);
    assert_eq!(bad(&|p| p.k_phi = -1.0), ["k_phi"]);
    assert_eq!(bad(&|p| p.eta = 0.0), ["eta"]);
    assert_eq!(bad(&|p| p.radii.wrist = -0.01), ["radii.wrist"]);
    assert_eq!(bad(&|p| p.radii.forearm = f64::INFINITY), ["radii.forearm"]);
    assert_eq!(bad(&|p| p.q_weight[(2, 2)] = -1.0), ["q_weights[2]"]);
    assert_eq!(bad(&|p| p.q_weight[(0, 1)] = 0.3), ["q_weights"]);
    assert_eq!(bad(&|p| p.velocity_scale = 1.5), ["velocity_scale"]);
    // Every problem at once, in field order.
    assert_eq!(
        bad(&|p| {
            p.retreat_scale = 0.0;
            p.d_min = -0.1;
            p.eta = f64::NAN;
        }),
        ["d_min", "eta", "retreat_scale"]
    );
    let shown = SafetyController::new(
        &m,
        SsaParams {
            d_min: -0.1,
            ..SsaParams::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert_eq!(shown, "d_min: must be > 0, got -0.1");
}

#[test]
fn the_file_form_is_the_documented_section() {
    let p: SsaParams = serde_json::from_str(
        r#"{"d_min": 0.2, "q_weights": [1, 2, 3, 4, 5, 6], "radii": {"wrist": 0.1}}"#,
    )
    .unwrap();
    assert_eq!(p.d_min, 0.2);
    assert_eq!(p.q_weight[(2, 2)], 3.0);
    assert_eq!(p.q_weight[(0, 1)], 0.0);
    assert_eq!(p.radii.wrist, 0.1);
    assert_eq!(
        p.radii.forearm,
        HumanRadii::default().forearm,
        "defaults fill in"
    );
    assert_eq!(p.eta, SsaParams::default().eta);
    let back: SsaParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
    let e = serde_json::from_str::<SsaParams>(r#"{"dmin": 0.2}"#).unwrap_err();
    assert!(e.to_string().contains("unknown field `dmin`"), "{e}");
    let e = serde_json::from_str::<SsaParams>(r#"{"q_weights": [1, 2]}"#).unwrap_err();
    assert!(e.to_string().contains("length"), "{e}");
    let mut full = SsaParams::default();
    full.q_weight[(0, 1)] = 0.1;
    full.q_weight[(1, 0)] = 0.1;
    assert!(full.validate().is_ok(), "a full SPD Q is valid in code");
    assert!(
        serde_json::to_string(&full).is_err(),
        "but has no file form"
    );
}

proptest! {
    /// The controller's projection (one-row closed form, then the active-set method, then
    /// clarabel) gives clarabel's projection, with and without binding bounds.
    #[test]
    fn shortcuts_equal_the_qp(
        ls in proptest::collection::vec(proptest::array::uniform6(-1.0f64..1.0), 1..10),
        ss in proptest::collection::vec(-0.5f64..0.5, 9),
        u_ref in proptest::array::uniform6(-1.0f64..1.0),
        seed in proptest::array::uniform6(-1.0f64..1.0),
        tight in any::<bool>(),
    ) {
        let m = model();
        let q = spd(seed);
        let params = SsaParams { q_weight: q, ..SsaParams::default() };
        let mut ssa = SafetyController::new(&m, params).unwrap();
        let rows: Vec<(Row, f64)> = ls.iter().zip(&ss).map(|(l, s)| (Row::from_row_slice(l), *s)).collect();
        let u_ref = JointVector::from_row_slice(&u_ref);
        let (lo, hi) = if tight {
            (JointVector::repeat(-0.4), JointVector::repeat(0.6))
        } else {
            (JointVector::repeat(-1e3), JointVector::repeat(1e3))
        };
        let mut qp = ProjectionQp::new(q, rows.len());
        let want = qp.solve(&u_ref, &lo, &hi, &rows);
        let got = ssa.solve_rows(&rows, &u_ref, &lo, &hi);
        match (want, got) {
            (Some(w), Some(g)) => prop_assert!((w - g).amax() < 1e-4, "qp {w:?} vs {g:?}"),
            (None, None) => {}
            (w, g) => prop_assert!(false, "qp {w:?} vs shortcut/qp {g:?}"),
        }
    }
}

#[test]
fn declined_projection_goes_to_clarabel() {
    // Three rows binding at the optimum need three active-set steps; allowed one, the method
    // declines and the controller must take clarabel's answer.
    let m = model();
    let mut ssa = SafetyController::new(&m, SsaParams::default()).unwrap();
    let rows: Vec<(Row, f64)> = [
        [0.4, -0.3, 0.2, 0.5, -0.1, 0.3],
        [-0.1, 0.6, 0.2, 0.0, 0.3, -0.2],
        [0.3, 0.2, -0.5, 0.1, 0.4, 0.2],
    ]
    .iter()
    .map(|l| (Row::from_row_slice(l), -0.1))
    .collect();
    let (lo, hi) = (JointVector::repeat(-10.0), JointVector::repeat(10.0));
    let u_ref = JointVector::repeat(1.0);
    let want = ProjectionQp::new(SMatrix::identity(), rows.len())
        .solve(&u_ref, &lo, &hi, &rows)
        .expect("feasible");
    let exact = ssa.solve_rows(&rows, &u_ref, &lo, &hi).unwrap();
    assert_eq!(ssa.qp_iterations, 0, "the active-set method solves it");
    ssa.active_set.max_steps = 1;
    let got = ssa.solve_rows(&rows, &u_ref, &lo, &hi).unwrap();
    assert!(ssa.qp_iterations > 0, "clarabel was not asked");
    assert!((want - got).amax() < 1e-9, "{want:?} vs {got:?}");
    assert!((exact - got).amax() < 1e-4, "{exact:?} vs {got:?}");
}
