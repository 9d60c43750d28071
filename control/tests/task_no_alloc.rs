//! Following a task in the control tick does not allocate: `TaskProgress::update` and its
//! accessors, over many cycles of the shipped fetching task (a counting global allocator wraps
//! the system one for this test binary).

mod counting_alloc;

use serocs_control::robot::{JointVector, RobotModel};
use serocs_control::task::{SETTLE_SPEED, Task, TaskProgress};

#[test]
fn task_progress_update_does_not_allocate() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/lrmate200id7l.urdf");
    let model = RobotModel::from_urdf_path(urdf).unwrap();
    let task = Task::fetch().resolve(&model).unwrap();
    let mut progress = TaskProgress::new(&task);
    let dt = 0.008;
    let mut q = progress.goal().q;
    let mut changes = 0;
    let (flange_sum, allocs) = counting_alloc::allocations_in(|| {
        let mut flange_sum = 0.0;
        // 60 s at 125 Hz of an arm moving towards the current goal at up to 1 rad/s.
        for k in 0..7_500 {
            let t = k as f64 * dt;
            let goal = progress.goal().q;
            let qd: JointVector = (goal - q).map(|e| (e / dt).clamp(-1.0, 1.0));
            q += qd * dt;
            if progress.update(t, &q, &qd, 0.02, SETTLE_SPEED) {
                changes += 1;
            }
            flange_sum += progress.goal().flange_position.norm();
        }
        flange_sum
    });
    assert!(flange_sum > 0.0);
    // Many goals visited and cycles completed, dwell paths included.
    assert!(
        changes > 20 && progress.cycles() > 4,
        "{changes} changes, {} cycles",
        progress.cycles()
    );
    assert_eq!(allocs, 0, "TaskProgress::update allocated");
}
