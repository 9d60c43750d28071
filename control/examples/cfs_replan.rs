//! Runs cold CFS replans of the planner benchmark problem (Disk → RAM, a static human on the
//! straight line, a table slab) and prints time, iterations and cost per horizon: a small,
//! deterministic target for instruction-count profiling, e.g.
//! `valgrind --tool=callgrind target/release/examples/cfs_replan 30 1`.
//!
//! Arguments: horizon (default 30), repetitions (default 5).

use std::time::Instant;

use nalgebra::Vector3;
use serocs_control::cfs::{CfsParams, CfsPlanner};
use serocs_control::geometry::BoxObstacle;
use serocs_control::robot::{JointVector, RobotModel};
use serocs_control::ssa::HumanState;
use serocs_control::workcell::Workcell;

fn main() {
    let mut args = std::env::args().skip(1);
    let h: usize = args.next().map_or(30, |a| a.parse().expect("horizon"));
    let reps: usize = args.next().map_or(5, |a| a.parse().expect("repetitions"));
    let model =
        RobotModel::from_urdf_str(include_str!("../urdf/lrmate200id7l.urdf")).expect("URDF");
    let cell = Workcell::experiment(&model).expect("workcell");
    let (q0, goal) = (cell.task.disk.q, cell.task.ram.q);
    let (fl, off) = model.flange();
    let mid = q0 + (goal - q0) * 0.5;
    let wrist = model
        .frame_pose(&model.fk(&mid), fl, &off)
        .translation
        .vector;
    let occupancy: Vec<(f64, HumanState)> = (0..4)
        .map(|k| {
            let ahead = 0.05 * k as f64;
            let hs = HumanState {
                wrist,
                wrist_velocity: Vector3::zeros(),
                elbow: Some(wrist + Vector3::new(0.25, -0.05, 0.05)),
                elbow_velocity: Vector3::zeros(),
                margin: 0.01 * k as f64,
                time_ahead: ahead,
            };
            (ahead, hs)
        })
        .collect();
    let mut table = BoxObstacle::new("table", [0.0, 0.0, -0.025], [20.0, 20.0, 0.05]);
    table.ignore_links = 1;
    let params = CfsParams {
        horizon: h,
        dt: 4.0 / h as f64,
        ..CfsParams::default()
    };
    let mut planner = CfsPlanner::new(&model, &[table], params).expect("planner");
    for _ in 0..reps {
        planner.reset();
        let t0 = Instant::now();
        let out = planner.plan(0.0, &q0, &JointVector::zeros(), &goal, &occupancy);
        println!(
            "h={h} ms={:.2} iterations={} source={:?} cost={:.6} min_human_m={:.4}",
            t0.elapsed().as_secs_f64() * 1e3,
            out.iterations,
            out.source,
            out.plan.cost,
            out.plan.min_human_distance
        );
    }
}
