//! The active-set solver against clarabel (the oracle) on random and degenerate problems.

use super::*;
use crate::ssa::qp::ProjectionQp;
use proptest::prelude::*;

/// A random symmetric positive definite weighting from six numbers (the controller tests'
/// construction, plus a diagonal spread).
fn spd(seed: [f64; 6]) -> Mat {
    let a = Mat::from_fn(|i, j| seed[(i + 2 * j) % 6] * ((i * 7 + j * 3) % 5) as f64 * 0.3);
    a * a.transpose() + Mat::from_diagonal(&Vec6::from_fn(|i, _| 0.2 + 0.3 * i as f64))
}

fn v6(a: [f64; 6]) -> JointVector {
    JointVector::from_row_slice(&a)
}

/// clarabel's answer, `None` when it reports no solution.
fn oracle(
    q: &Mat,
    u_ref: &JointVector,
    lo: &JointVector,
    hi: &JointVector,
    rows: &[(Row, f64)],
) -> Option<JointVector> {
    ProjectionQp::new(*q, rows.len()).solve(u_ref, lo, hi, rows)
}

fn objective(q: &Mat, u: &JointVector, u_ref: &JointVector) -> f64 {
    ((u - u_ref).transpose() * q * (u - u_ref))[0]
}

/// The largest violation of any constraint by `u`.
fn violation(u: &JointVector, lo: &JointVector, hi: &JointVector, rows: &[(Row, f64)]) -> f64 {
    let rows_v = rows
        .iter()
        .map(|(l, s)| (l * u)[0] - s)
        .fold(0.0f64, f64::max);
    (0..DOF)
        .map(|j| (lo[j] - u[j]).max(u[j] - hi[j]))
        .fold(rows_v, f64::max)
}

/// Asserts the active-set solve equals the oracle's: the same point within clarabel's accuracy
/// (its stopping gap, 1e-8 on the objective, leaves ~1e-5 in position on flat faces), feasible,
/// and an objective no worse than clarabel's — together: the optimum, as exact as clarabel's.
fn assert_matches_oracle(
    q: &Mat,
    u_ref: &JointVector,
    lo: &JointVector,
    hi: &JointVector,
    rows: &[(Row, f64)],
) -> Result<(), TestCaseError> {
    let solver = ActiveSetQp::new(q).unwrap();
    let want = oracle(q, u_ref, lo, hi, rows);
    match (solver.solve(u_ref, lo, hi, rows), want) {
        (ActiveSetOutcome::Solved { u, steps }, Some(w)) => {
            prop_assert!(steps <= MAX_STEPS);
            prop_assert!(
                (u - w).amax() < 1e-4 * (1.0 + w.amax()),
                "active set {u:?} vs clarabel {w:?}: objective {} vs {}, violation {:e} vs {:e}",
                objective(q, &u, u_ref),
                objective(q, &w, u_ref),
                violation(&u, lo, hi, rows),
                violation(&w, lo, hi, rows)
            );
            prop_assert!(violation(&u, lo, hi, rows) < 1e-9 * (1.0 + u.amax()));
            let (fu, fw) = (objective(q, &u, u_ref), objective(q, &w, u_ref));
            prop_assert!(
                fu <= fw + 1e-7 * (1.0 + fw),
                "objective {fu} vs clarabel {fw}"
            );
        }
        (ActiveSetOutcome::Infeasible { .. }, None) => {}
        (got, want) => prop_assert!(false, "active set {got:?} vs clarabel {want:?}"),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(192))]

    /// Feasible by construction (every row holds at `u_f` with slack ≥ 0, some exactly 0;
    /// `u_f` inside the box), `u_ref` far outside: both solvers give the same projection.
    #[test]
    fn equals_clarabel_on_random_feasible_problems(
        ls in proptest::collection::vec(proptest::array::uniform6(-1.0f64..1.0), 0..=MAX_SAFETY_ROWS),
        slack in proptest::collection::vec(prop_oneof![Just(0.0), 0.0f64..0.5], MAX_SAFETY_ROWS),
        u_f in proptest::array::uniform6(-0.5f64..0.5),
        u_ref in proptest::array::uniform6(-3.0f64..3.0),
        width in proptest::array::uniform6(0.05f64..2.0),
        seed in proptest::array::uniform6(-1.0f64..1.0),
    ) {
        let q = spd(seed);
        let u_f = v6(u_f);
        let lo = JointVector::from_fn(|j, _| u_f[j] - width[j]);
        let hi = JointVector::from_fn(|j, _| u_f[j] + 0.7 * width[j]);
        let rows: Vec<(Row, f64)> = ls
            .iter()
            .zip(&slack)
            .map(|(l, s)| {
                let l = Row::from_row_slice(l);
                (l, (l * u_f)[0] + s)
            })
            .collect();
        assert_matches_oracle(&q, &v6(u_ref), &lo, &hi, &rows)?;
    }

    /// Infeasible by construction: a row and its opposite leave a gap, or a row cuts the whole
    /// box off. clarabel finds no solution and the active-set method proves infeasibility.
    #[test]
    fn detects_infeasibility_like_clarabel(
        ls in proptest::collection::vec(proptest::array::uniform6(-1.0f64..1.0), 1..12),
        rhs in proptest::collection::vec(-0.5f64..0.5, 12),
        gap in 0.01f64..1.0,
        against_box in any::<bool>(),
        u_ref in proptest::array::uniform6(-2.0f64..2.0),
        seed in proptest::array::uniform6(-1.0f64..1.0),
    ) {
        let q = spd(seed);
        let (lo, hi) = (JointVector::repeat(-1.0), JointVector::repeat(1.0));
        let mut rows: Vec<(Row, f64)> = ls
            .iter()
            .zip(&rhs)
            .map(|(l, s)| (Row::from_row_slice(l), *s))
            .collect();
        let l0 = rows[0].0;
        prop_assume!(l0.norm() > 0.1);
        if against_box {
            // min over the box of L u is −‖L‖₁: ask for less.
            rows.push((l0, -l0.lp_norm(1) - gap));
        } else {
            rows.push((-l0, -rows[0].1 - gap));
        }
        let got = ActiveSetQp::new(&q).unwrap().solve(&v6(u_ref), &lo, &hi, &rows);
        prop_assert!(oracle(&q, &v6(u_ref), &lo, &hi, &rows).is_none());
        prop_assert!(matches!(got, ActiveSetOutcome::Infeasible { .. }), "{got:?}");
    }

    /// Random problems without a construction: whatever clarabel says, the active-set method
    /// agrees (or declines, and then the controller asks clarabel anyway).
    #[test]
    fn agrees_with_clarabel_on_random_problems(
        ls in proptest::collection::vec(proptest::array::uniform6(-1.0f64..1.0), 1..10),
        rhs in proptest::collection::vec(-0.3f64..0.3, 10),
        u_ref in proptest::array::uniform6(-2.0f64..2.0),
        seed in proptest::array::uniform6(-1.0f64..1.0),
    ) {
        let q = spd(seed);
        let (lo, hi) = (JointVector::repeat(-0.5), JointVector::repeat(0.8));
        let rows: Vec<(Row, f64)> = ls
            .iter()
            .zip(&rhs)
            .map(|(l, s)| (Row::from_row_slice(l), *s))
            .collect();
        let u_ref = v6(u_ref);
        let got = ActiveSetQp::new(&q).unwrap().solve(&u_ref, &lo, &hi, &rows);
        if !matches!(got, ActiveSetOutcome::Failed { .. }) {
            assert_matches_oracle(&q, &u_ref, &lo, &hi, &rows)?;
        }
    }
}

fn run(
    q: &Mat,
    u_ref: JointVector,
    lo: JointVector,
    hi: JointVector,
    rows: &[(Row, f64)],
) -> ActiveSetOutcome {
    assert_matches_oracle(q, &u_ref, &lo, &hi, rows).unwrap();
    ActiveSetQp::new(q).unwrap().solve(&u_ref, &lo, &hi, rows)
}

fn big_box() -> (JointVector, JointVector) {
    (JointVector::repeat(-10.0), JointVector::repeat(10.0))
}

#[test]
fn no_violation_returns_u_ref_untouched() {
    let (lo, hi) = big_box();
    let u_ref = v6([0.1, -0.2, 0.3, 0.0, 0.5, -0.1]);
    let row = (Row::from_row_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]), 1.0);
    let got = ActiveSetQp::new(&Mat::identity())
        .unwrap()
        .solve(&u_ref, &lo, &hi, &[row]);
    assert_eq!(got, ActiveSetOutcome::Solved { u: u_ref, steps: 0 });
}

#[test]
fn single_row_is_the_closed_form() {
    // Hand-computed: Q = I, L = (1, 1, 0, 0, 0, 0), S = 0, u_ref = (1, 0, …): u = (½, −½, 0, …).
    let (lo, hi) = big_box();
    let row = (Row::from_row_slice(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]), 0.0);
    let got = run(&Mat::identity(), JointVector::x(), lo, hi, &[row]);
    let ActiveSetOutcome::Solved { u, steps: 1 } = got else {
        panic!("{got:?}")
    };
    assert!((u - v6([0.5, -0.5, 0.0, 0.0, 0.0, 0.0])).amax() < 1e-15);
}

#[test]
fn duplicate_rows_are_added_once() {
    let q = spd([0.3, -0.2, 0.5, 0.1, -0.4, 0.2]);
    let (lo, hi) = big_box();
    let l = Row::from_row_slice(&[0.4, -0.3, 0.2, 0.5, -0.1, 0.3]);
    let l2 = Row::from_row_slice(&[-0.1, 0.6, 0.2, 0.0, 0.3, -0.2]);
    let rows = [(l, -0.2), (l, -0.2), (l2, -0.1), (l, -0.2), (l * 2.0, -0.4)];
    let got = run(&q, JointVector::repeat(0.5), lo, hi, &rows);
    assert!(matches!(got, ActiveSetOutcome::Solved { .. }), "{got:?}");
}

#[test]
fn rows_parallel_to_bounds() {
    let q = spd([0.1, 0.2, -0.3, 0.4, 0.0, -0.1]);
    let lo = JointVector::repeat(-1.0);
    let hi = JointVector::repeat(0.6);
    let u_ref = JointVector::repeat(2.0);
    let e = |j: usize, c: f64| Row::from_fn(|_, k| if k == j { c } else { 0.0 });
    // Coincident with the upper bound of joint 0, tighter than joint 1's, looser than joint 2's,
    // and a scaled row coinciding with joint 3's bound, plus a generic row.
    let rows = [
        (e(0, 1.0), 0.6),
        (e(1, 2.0), 0.4),
        (e(2, 1.0), 0.9),
        (e(3, -3.0), -1.8),
        (Row::from_row_slice(&[0.2, 0.1, 0.3, -0.2, 0.5, 0.4]), 0.3),
    ];
    let got = run(&q, u_ref, lo, hi, &rows);
    let ActiveSetOutcome::Solved { u, .. } = got else {
        panic!("{got:?}")
    };
    assert!(u[0] <= 0.6 + 1e-12 && u[1] <= 0.2 + 1e-12 && u[3] <= 0.6 + 1e-12);
}

#[test]
fn zero_rows() {
    let q = Mat::identity();
    let (lo, hi) = big_box();
    let zero = Row::zeros();
    let l = Row::from_row_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    // 0·u ≤ 0 and 0·u ≤ 1 hold for every command: the projection onto the other row alone
    // (clarabel itself reports no solution with zero rows in A, so it gets the problem without).
    let solver = ActiveSetQp::new(&q).unwrap();
    let got = solver.solve(
        &JointVector::x(),
        &lo,
        &hi,
        &[(zero, 0.0), (l, 0.5), (zero, 1.0)],
    );
    let want = run(&q, JointVector::x(), lo, hi, &[(l, 0.5)]);
    assert!(matches!(got, ActiveSetOutcome::Solved { .. }), "{got:?}");
    assert_eq!(got, want);
    // 0·u ≤ −0.1 holds for none.
    let got = run(&q, JointVector::x(), lo, hi, &[(l, 0.5), (zero, -0.1)]);
    assert!(
        matches!(got, ActiveSetOutcome::Infeasible { .. }),
        "{got:?}"
    );
}

#[test]
fn more_active_rows_than_variables() {
    // Eight rows through the same vertex u* = (0.2, …): the optimum is overdetermined.
    let q = spd([0.5, 0.1, -0.2, 0.3, 0.2, -0.4]);
    let (lo, hi) = big_box();
    let vertex = JointVector::repeat(0.2);
    let rows: Vec<(Row, f64)> = (0..8)
        .map(|i| {
            let l = Row::from_fn(|_, k| 1.0 + 0.3 * ((i * 5 + k * 3) % 7) as f64);
            (l, (l * vertex)[0])
        })
        .collect();
    let got = run(&q, JointVector::repeat(3.0), lo, hi, &rows);
    assert!(matches!(got, ActiveSetOutcome::Solved { .. }), "{got:?}");
}

#[test]
fn pinned_joint_and_active_bounds() {
    // Joint 2 at its position limit (lo = hi = 0), the others partly at their bounds.
    let q = spd([0.2, 0.4, -0.1, 0.3, -0.3, 0.1]);
    let lo = v6([-0.3, -0.3, 0.0, -1.0, -0.2, -0.5]);
    let hi = v6([0.3, 0.3, 0.0, 1.0, 0.2, 0.5]);
    let row = (Row::from_row_slice(&[0.5, 0.5, 0.5, 0.5, 0.5, 0.5]), 0.1);
    let got = run(&q, v6([1.0, -1.0, 0.5, 0.8, 0.9, 0.4]), lo, hi, &[row]);
    let ActiveSetOutcome::Solved { u, .. } = got else {
        panic!("{got:?}")
    };
    assert_eq!(u[2], 0.0);
}

#[test]
fn non_finite_data_is_declined() {
    let (lo, hi) = big_box();
    let row = (
        Row::from_row_slice(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]),
        0.0,
    );
    let got =
        ActiveSetQp::new(&Mat::identity())
            .unwrap()
            .solve(&JointVector::x(), &lo, &hi, &[row]);
    assert!(matches!(
        got,
        ActiveSetOutcome::Failed {
            reason: ActiveSetFailure::BadInput,
            ..
        }
    ));
    assert!(ActiveSetQp::new(&(-Mat::identity())).is_none());
}

#[test]
fn nearly_infeasible_is_declined_not_guessed() {
    // A row and its opposite 5e-10 apart (beyond the 1e-10 feasibility tolerance): infeasible,
    // but below what a floating-point certificate can prove, so the method hands it over.
    let (lo, hi) = big_box();
    let l = Row::from_row_slice(&[0.4, -0.3, 0.2, 0.5, -0.1, 0.3]);
    let rows = [(l, 0.1), (-l, -0.1 - 5e-10)];
    let got = ActiveSetQp::new(&Mat::identity()).unwrap().solve(
        &JointVector::repeat(1.0),
        &lo,
        &hi,
        &rows,
    );
    assert!(
        matches!(
            got,
            ActiveSetOutcome::Failed {
                reason: ActiveSetFailure::Degenerate,
                ..
            }
        ),
        "{got:?}"
    );
    // With the slab exactly closed (an equality), the solve succeeds; allowed no step, it
    // gives up.
    let rows = [(l, 0.1), (-l, -0.1)];
    let got = run(&Mat::identity(), JointVector::repeat(1.0), lo, hi, &rows);
    assert!(matches!(got, ActiveSetOutcome::Solved { .. }), "{got:?}");
    let mut solver = ActiveSetQp::new(&Mat::identity()).unwrap();
    solver.max_steps = 0;
    let got = solver.solve(&JointVector::repeat(1.0), &lo, &hi, &rows);
    assert!(
        matches!(
            got,
            ActiveSetOutcome::Failed {
                reason: ActiveSetFailure::StepLimit,
                ..
            }
        ),
        "{got:?}"
    );
}
