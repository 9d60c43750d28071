//! serocs against roscpp peers (xmlrpcpp's XML-RPC dialect, roscpp's TCPROS): `tf_echo` (a
//! roscpp subscriber that sends no message_definition) reads our /tf, and our subscriber
//! receives the latched /tf_static of `static_transform_publisher` (a roscpp publisher).

mod ros1_support;

use msgs::{geometry_msgs, tf2_msgs};
use ros1_support::*;
use std::process::Stdio;
use std::time::{Duration, Instant};

#[test]
fn tf_echo_reads_our_tf() {
    let Some(tf_echo) = serocs_tests::require_peer("/usr/lib/tf/tf_echo") else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_cpp");
    let tf = node.advertise::<tf2_msgs::TFMessage>("/tf", false).unwrap();
    wait_registered(&node);
    let now = node.now();
    let _t = Ticker::start(Duration::from_millis(20), move |i| {
        let mut t = geometry_msgs::TransformStamped::default();
        t.header.frame_id = "base_link".into();
        t.child_frame_id = "tool0".into();
        t.header.stamp = msgs::Time::from_secs_f64(now.as_secs_f64() + 0.02 * f64::from(i));
        t.transform.translation = geometry_msgs::Vector3 {
            x: 0.0,
            y: 0.3,
            z: 0.5,
        };
        t.transform.rotation.w = 1.0;
        tf.publish(&tf2_msgs::TFMessage {
            transforms: vec![t],
        });
    });
    let out = master.run(
        tf_echo.to_str().unwrap(),
        &["base_link", "tool0"],
        Duration::from_secs(6),
    );
    assert!(out.contains("Translation: [0.000, 0.300, 0.500]"), "{out}");
}

#[test]
fn our_subscriber_gets_the_latched_tf_static_of_a_roscpp_publisher() {
    let Some(stp) = serocs_tests::require_peer("/usr/lib/tf2_ros/static_transform_publisher")
    else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let mut c = master.command(stp.to_str().unwrap());
    c.args(["1", "2", "3", "0", "0", "0", "1", "world", "robot_base"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut child = c.spawn().unwrap();
    let node = master.node("serocs_cpp_sub");
    let sub = node
        .subscribe::<tf2_msgs::TFMessage>("/tf_static", 4)
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let msg = loop {
        if let Some(m) = sub.recv_timeout(Duration::from_millis(100)) {
            break m;
        }
        assert!(
            Instant::now() < deadline,
            "no latched /tf_static from roscpp: {:?}",
            sub.stats()
        );
    };
    terminate(&mut child);
    let t = &msg.transforms[0];
    assert_eq!(
        (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
        ("world", "robot_base")
    );
    assert_eq!(
        t.transform.translation,
        geometry_msgs::Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0
        }
    );
    assert_eq!(t.transform.rotation.w, 1.0);
}
