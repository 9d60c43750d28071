//! A steady-state SSA cycle does not allocate, including the cycles whose projection needs the
//! active-set solver and the infeasible ones that fall back to the retreat: a counting global
//! allocator wraps the system one for this test binary.

mod counting_alloc;

use nalgebra::Vector3;
use serocs_control::robot::{JointVector, RobotModel};
use serocs_control::ssa::{HumanState, SafetyController, SsaParams};
use serocs_control::workcell::Workcell;

/// The wrist (with elbow) and three predictions, as the cell passes them.
fn humans(wrist: Vector3<f64>, vel: Vector3<f64>) -> [HumanState; 4] {
    std::array::from_fn(|k| {
        let ahead = 0.05 * k as f64;
        HumanState {
            wrist: wrist + vel * ahead,
            wrist_velocity: vel,
            elbow: Some(wrist + vel * ahead + Vector3::new(0.25, -0.05, 0.05)),
            elbow_velocity: vel * 0.6,
            margin: 0.01 * k as f64,
            time_ahead: ahead,
        }
    })
}

#[test]
fn ssa_cycle_does_not_allocate() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/lrmate200id7l.urdf");
    let model = RobotModel::from_urdf_path(urdf).unwrap();
    let cell = Workcell::experiment(&model).unwrap();
    let q_mid = (cell.task.disk.q + cell.task.ram.q) * 0.5;
    let (fl, off) = model.flange();
    let flange = model
        .frame_pose(&model.fk(&q_mid), fl, &off)
        .translation
        .vector;
    let mut ssa = SafetyController::new(&model, SsaParams::default()).unwrap();
    let (mut active_set_cycles, mut clarabel_cycles, mut fallbacks, mut allocs) = (0, 0, 0, 0);
    // The arm sweeping around the Disk–RAM midpoint, the wrist swinging in front of the flange;
    // every 50th cycle the wrist sits right at the flange (the rows then conflict).
    let cycle = |ssa: &mut SafetyController, i: usize| {
        let phase = i as f64 * 0.008;
        let q = q_mid + JointVector::from_fn(|j, _| 0.3 * (phase + j as f64).sin());
        let u_ref = JointVector::from_fn(|j, _| 0.6 * (phase + j as f64).cos());
        let vel = Vector3::new(-0.4 * (0.7 * phase).cos(), 0.1, 0.0);
        let mut wrist = flange + Vector3::new(0.25 + 0.15 * (0.7 * phase).sin(), 0.0, 0.05);
        if i % 50 == 49 {
            wrist = model.frame_pose(&model.fk(&q), fl, &off).translation.vector;
        }
        ssa.project(&q, &u_ref, &humans(wrist, vel), 0.008)
    };
    for i in 0..100 {
        cycle(&mut ssa, i);
    }
    for i in 100..2_100 {
        // Counted: the whole cycle, the test's own FK for the wrist placement included.
        let (out, n) = counting_alloc::allocations_in(|| cycle(&mut ssa, i));
        allocs += n;
        active_set_cycles += usize::from(out.active_set_steps > 0);
        clarabel_cycles += usize::from(out.qp_iterations > 0);
        fallbacks += usize::from(out.fallback);
    }
    assert!(
        active_set_cycles > 100,
        "{active_set_cycles} active-set cycles"
    );
    assert_eq!(clarabel_cycles, 0, "the active-set solver declined");
    assert!(fallbacks > 0, "no infeasible cycle exercised");
    assert_eq!(allocs, 0, "the SSA cycle allocated");
}
