//! TF frames of the robot from serocs' own model, as robot_state_publisher would publish them:
//! every chain link on `/tf` (pose relative to its parent link, from the forward kinematics of
//! the tick), and the fixed children (`base`, `flange`, `tool0`) once on `/tf_static`.

use super::bridge_thread::{MAX_LINK_FRAMES, TelemetryFrame};
use super::tf::{FrameTransform, Isometry3};
use crate::config::TfLinks;
use serocs_control::robot::{DOF, LinkPoses, RobotModel};
use serocs_control::telemetry::Telemetry;

/// URDF links fixed to a chain link that serocs publishes as static frames when present.
pub const FIXED_FRAMES: [&str; 3] = ["base", "flange", "tool0"];

/// `(parent, child)` of each moving link frame, chain order: `link_names[i] → link_names[i+1]`.
pub fn link_frames(model: &RobotModel) -> Vec<(String, String)> {
    let names = model.link_names();
    (0..DOF)
        .map(|i| (names[i].clone(), names[i + 1].clone()))
        .collect()
}

/// The fixed children of chain links ([`FIXED_FRAMES`] found in the URDF), for `/tf_static`.
pub fn fixed_frames(model: &RobotModel) -> Vec<FrameTransform> {
    let names = model.link_names();
    FIXED_FRAMES
        .iter()
        .filter_map(|name| {
            let (link, offset) = model.frame(name)?;
            (names[link] != *name).then(|| FrameTransform::new(&names[link], name, offset))
        })
        .collect()
}

/// The link frames and the fixed frames serocs publishes under `ros.tf_links`: all of them
/// with [`TfLinks::Serocs`], none with [`TfLinks::RobotStatePublisher`] (the lab's
/// robot_state_publisher publishes both from `robot_description` and `/joint_states`, and a
/// second publisher of the same child frames would make tf2 jump between the two).
pub fn published_frames(
    model: &RobotModel,
    tf_links: TfLinks,
) -> (Vec<(String, String)>, Vec<FrameTransform>) {
    match tf_links {
        TfLinks::Serocs => (link_frames(model), fixed_frames(model)),
        TfLinks::RobotStatePublisher => (Vec::new(), Vec::new()),
    }
}

/// A [`TelemetryFrame`] for one tick: each chain link's pose relative to its parent, from the
/// forward kinematics `poses` (computed by the cell). Fixed-size, no allocation.
pub fn telemetry_frame(telemetry: &Telemetry, poses: &LinkPoses) -> TelemetryFrame {
    let mut link_poses = [Isometry3::identity(); MAX_LINK_FRAMES];
    for (pose, pair) in link_poses.iter_mut().zip(poses.links.windows(2)) {
        *pose = pair[0].inverse() * pair[1];
    }
    TelemetryFrame {
        telemetry: telemetry.clone(),
        link_poses,
        link_count: DOF,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serocs_control::robot::JointVector;

    fn model() -> RobotModel {
        let urdf = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../control/urdf/lrmate200id7l.urdf"
        );
        RobotModel::from_urdf_path(urdf).expect("the LR Mate URDF loads")
    }

    #[test]
    fn chaining_the_relative_poses_gives_the_fk_tool_pose() {
        let m = model();
        let q = JointVector::from([0.3, -0.4, 0.5, 0.2, -0.6, 0.1]);
        let poses = m.fk(&q);
        let frame = telemetry_frame(&Telemetry::empty("none"), &poses);
        let mut chained = Isometry3::identity();
        for p in &frame.link_poses[..frame.link_count] {
            chained *= p;
        }
        let (link, offset) = m.frame("tool0").expect("tool0 in the URDF");
        assert_eq!(link, DOF);
        let want = poses.links[DOF] * offset;
        let got = chained * offset;
        assert!((got.translation.vector - want.translation.vector).norm() < 1e-12);
        assert_eq!(link_frames(&m).len(), DOF);
        assert_eq!(link_frames(&m)[0].0, "base_link");
        let fixed: Vec<String> = fixed_frames(&m).iter().map(|f| f.child.clone()).collect();
        assert!(
            fixed.contains(&"tool0".to_string()) && fixed.contains(&"flange".to_string()),
            "{fixed:?}"
        );
    }

    #[test]
    fn robot_state_publisher_mode_leaves_every_robot_frame_to_it() {
        let m = model();
        let (links, fixed) = published_frames(&m, TfLinks::Serocs);
        assert_eq!(links, link_frames(&m));
        assert_eq!(fixed.len(), fixed_frames(&m).len());
        assert!(!fixed.is_empty());
        let (links, fixed) = published_frames(&m, TfLinks::RobotStatePublisher);
        assert!(links.is_empty(), "{links:?}");
        assert!(fixed.is_empty(), "{fixed:?}");
    }
}
