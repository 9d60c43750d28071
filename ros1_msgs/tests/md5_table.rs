//! The build-time genmsg md5sums and full definitions against the md5 table of the notes
//! (computed from Debian's genpy classes) and against RFC 1321.

use serocs_ros1_msgs::{
    RosMessage, RosService, diagnostic_msgs, geometry_msgs, industrial_msgs, md5_hex,
    rosgraph_msgs, sensor_msgs, std_msgs, std_srvs, tf2_msgs, visualization_msgs,
};

#[test]
fn md5_matches_rfc1321_vectors() {
    assert_eq!(md5_hex(b""), "d41d8cd98f00b204e9800998ecf8427e");
    assert_eq!(md5_hex(b"abc"), "900150983cd24fb0d6963f7d28e17f72");
    assert_eq!(
        md5_hex(
            b"12345678901234567890123456789012345678901234567890123456789012345678901234567890"
        ),
        "57edf4a22be3c955ac49da2e2107b67a"
    );
}

fn check<M: RosMessage>(ty: &str, md5: &str) {
    assert_eq!(M::TYPE, ty);
    assert_eq!(M::MD5SUM, md5, "md5sum of {ty}");
}

#[test]
fn md5sums_match_the_genpy_table() {
    check::<std_msgs::Header>("std_msgs/Header", "2176decaecbce78abc3b96ef049fabed");
    check::<std_msgs::String>("std_msgs/String", "992ce8a1687cec8c8bd883ec73ca41d1");
    check::<std_msgs::Float64>("std_msgs/Float64", "fdb28210bfa9d7c91146260178d9a584");
    check::<std_msgs::ColorRGBA>("std_msgs/ColorRGBA", "a29a96539573343b1310c73607334b00");
    check::<std_msgs::Int32>("std_msgs/Int32", "da5909fbe378aeaf85e547e830cc1bb7");
    check::<geometry_msgs::Point>("geometry_msgs/Point", "4a842b65f413084dc2b10fb484ea7f17");
    check::<geometry_msgs::Vector3>("geometry_msgs/Vector3", "4a842b65f413084dc2b10fb484ea7f17");
    check::<geometry_msgs::Quaternion>(
        "geometry_msgs/Quaternion",
        "a779879fadf0160734f906b8c19c7004",
    );
    check::<geometry_msgs::Pose>("geometry_msgs/Pose", "e45d45a5a1ce597b249e23fb30fc871f");
    check::<geometry_msgs::PointStamped>(
        "geometry_msgs/PointStamped",
        "c63aecb41bfdfd6b7e1fac37c7cbe7bf",
    );
    check::<geometry_msgs::Transform>(
        "geometry_msgs/Transform",
        "ac9eff44abf714214112b05d54a3cf9b",
    );
    check::<geometry_msgs::TransformStamped>(
        "geometry_msgs/TransformStamped",
        "b5764a33bfeb3588febc2682852579b0",
    );
    check::<tf2_msgs::TFMessage>("tf2_msgs/TFMessage", "94810edda583a504dfda3829e70d7eec");
    check::<sensor_msgs::JointState>("sensor_msgs/JointState", "3066dcd76a6cfaef579bd0f34173e9fd");
    check::<visualization_msgs::Marker>(
        "visualization_msgs/Marker",
        "4048c9de2a16f4ae8e0538085ebf1b97",
    );
    check::<visualization_msgs::MarkerArray>(
        "visualization_msgs/MarkerArray",
        "d155b9ce5188fbaf89745847fd5882d7",
    );
    check::<diagnostic_msgs::DiagnosticArray>(
        "diagnostic_msgs/DiagnosticArray",
        "60810da900de1dd6ddd437c3503511da",
    );
    check::<diagnostic_msgs::DiagnosticStatus>(
        "diagnostic_msgs/DiagnosticStatus",
        "d0ce08bc6e5ba34c7754f563a9cabaf1",
    );
    check::<diagnostic_msgs::KeyValue>(
        "diagnostic_msgs/KeyValue",
        "cf57fdc6617a881a88c16e768132149c",
    );
    check::<rosgraph_msgs::Log>("rosgraph_msgs/Log", "acffd30cd6b6de30f120938c17c593fb");
    check::<rosgraph_msgs::Clock>("rosgraph_msgs/Clock", "a9c97c1d230cfc112e270351a944ee47");
    // industrial_msgs 0.7.3 (ROS-Industrial industrial_core, the Noetic release): no Debian
    // package, so these are genmsg's md5sums of the vendored definitions (tests/tests/
    // ros1_msgs_genpy.rs recomputes them with Debian's genmsg); RobotStatus's is the one
    // industrial_robot_client's /robot_status carries.
    check::<industrial_msgs::TriState>(
        "industrial_msgs/TriState",
        "deb03829f3c2d0f1b647fa38d7087952",
    );
    check::<industrial_msgs::RobotMode>(
        "industrial_msgs/RobotMode",
        "24ac279e988b6b3db836e437e6ed1ba0",
    );
    check::<industrial_msgs::RobotStatus>(
        "industrial_msgs/RobotStatus",
        "b733cb45a38101840b75c4c0d6093d19",
    );
}

#[test]
fn full_definitions_follow_genmsg() {
    // rospy sent exactly this for std_msgs/String (notes §9.2).
    assert_eq!(std_msgs::String::DEFINITION, "string data\n");
    // Lengths of genpy's `_full_text` for Debian's classes.
    assert_eq!(std_msgs::Header::DEFINITION.len(), 551);
    assert_eq!(tf2_msgs::TFMessage::DEFINITION.len(), 2093);
    assert_eq!(visualization_msgs::MarkerArray::DEFINITION.len(), 3992);
    assert_eq!(diagnostic_msgs::DiagnosticArray::DEFINITION.len(), 1585);
    let tf = tf2_msgs::TFMessage::DEFINITION;
    let order: Vec<&str> = tf.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    assert_eq!(
        order,
        [
            "geometry_msgs/TransformStamped",
            "std_msgs/Header",
            "geometry_msgs/Transform",
            "geometry_msgs/Vector3",
            "geometry_msgs/Quaternion"
        ]
    );
}

#[test]
fn constants_are_generated() {
    assert_eq!(visualization_msgs::Marker::SPHERE_LIST, 7);
    assert_eq!(visualization_msgs::Marker::DELETEALL, 3);
    assert_eq!(rosgraph_msgs::Log::WARN, 4);
    assert_eq!(diagnostic_msgs::DiagnosticStatus::STALE, 3);
}

#[test]
fn service_md5sums_and_definitions_match_the_genpy_table() {
    // std_srvs/Trigger: the service md5 is the md5 of the request's md5 text (empty) then the
    // response's, so it equals the response's own md5sum; the request is the empty message.
    assert_eq!(std_srvs::Trigger::TYPE, "std_srvs/Trigger");
    assert_eq!(
        std_srvs::Trigger::MD5SUM,
        "937c9679a518e3a18d831e57125ea522"
    );
    check::<std_srvs::TriggerRequest>(
        "std_srvs/TriggerRequest",
        "d41d8cd98f00b204e9800998ecf8427e",
    );
    check::<std_srvs::TriggerResponse>(
        "std_srvs/TriggerResponse",
        "937c9679a518e3a18d831e57125ea522",
    );
    // genpy's `_full_text`: the raw lines after `---`, each with its newline, then one more.
    assert_eq!(std_srvs::TriggerRequest::DEFINITION, "");
    assert_eq!(
        std_srvs::TriggerResponse::DEFINITION,
        "bool success   # indicate successful run of triggered service\n\
         string message # informational, e.g. for error messages\n\n"
    );
    let reply = std_srvs::TriggerResponse {
        success: true,
        message: "ok".into(),
    };
    assert_eq!(reply.to_bytes(), [1, 2, 0, 0, 0, b'o', b'k']);
}

/// The action interface of ROS-Industrial's `joint_trajectory_action` (control_msgs 1.5, as
/// Noetic ships it, and the genaction expansion), the trajectory types it carries and the
/// actionlib status types: md5sums as genmsg computes them from the same definitions (the
/// trajectory_msgs and actionlib_msgs ones also match Debian's installed genpy classes).
#[test]
fn action_md5sums_match_genmsg() {
    use serocs_ros1_msgs::{actionlib_msgs, control_msgs, trajectory_msgs};
    check::<trajectory_msgs::JointTrajectory>(
        "trajectory_msgs/JointTrajectory",
        "65b4f94a94d1ed67169da35a02f33d3f",
    );
    check::<trajectory_msgs::JointTrajectoryPoint>(
        "trajectory_msgs/JointTrajectoryPoint",
        "f3cd1e1c4d320c79d6985c904ae5dcd3",
    );
    check::<actionlib_msgs::GoalID>("actionlib_msgs/GoalID", "302881f31927c1df708a2dbab0e80ee8");
    check::<actionlib_msgs::GoalStatus>(
        "actionlib_msgs/GoalStatus",
        "d388f9b87b3c471f784434d671988d4a",
    );
    check::<actionlib_msgs::GoalStatusArray>(
        "actionlib_msgs/GoalStatusArray",
        "8b2b82f13216d0a8ea88bd3af735e619",
    );
    check::<control_msgs::JointTolerance>(
        "control_msgs/JointTolerance",
        "f544fe9c16cf04547e135dd6063ff5be",
    );
    check::<control_msgs::FollowJointTrajectoryAction>(
        "control_msgs/FollowJointTrajectoryAction",
        "bc4f9b743838566551c0390c65f1a248",
    );
    check::<control_msgs::FollowJointTrajectoryGoal>(
        "control_msgs/FollowJointTrajectoryGoal",
        "69636787b6ecbde4d61d711979bc7ecb",
    );
    check::<control_msgs::FollowJointTrajectoryResult>(
        "control_msgs/FollowJointTrajectoryResult",
        "493383b18409bfb604b4e26c676401d2",
    );
    check::<control_msgs::FollowJointTrajectoryFeedback>(
        "control_msgs/FollowJointTrajectoryFeedback",
        "10817c60c2486ef6b33e97dcd87f4474",
    );
    check::<control_msgs::FollowJointTrajectoryActionGoal>(
        "control_msgs/FollowJointTrajectoryActionGoal",
        "cff5c1d533bf2f82dd0138d57f4304bb",
    );
    check::<control_msgs::FollowJointTrajectoryActionResult>(
        "control_msgs/FollowJointTrajectoryActionResult",
        "c4fb3b000dc9da4fd99699380efcc5d9",
    );
    check::<control_msgs::FollowJointTrajectoryActionFeedback>(
        "control_msgs/FollowJointTrajectoryActionFeedback",
        "d8920dc4eae9fc107e00999cce4be641",
    );
    assert_eq!(
        control_msgs::FollowJointTrajectoryResult::INVALID_JOINTS,
        -2
    );
    assert_eq!(actionlib_msgs::GoalStatus::RECALLED, 8);
}
