//! serocs' ROS 1 node against the real Debian ros_comm tools: rostopic, rosnode, a wrong-md5
//! subscriber, a SIGSTOPped subscriber, latching to a late subscriber, and `rostopic pub`
//! reaching our subscriber.

mod ros1_support;

use msgs::std_msgs;
use ros1_support::*;
use std::time::Duration;

#[test]
fn rostopic_list_echo_info_and_rosnode_info_ping() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs");
    let chatter = node
        .advertise::<std_msgs::String>("/hrc/chatter", false)
        .unwrap();
    wait_registered(&node);
    let _t = Ticker::start(Duration::from_millis(20), move |i| {
        chatter.publish(&std_msgs::String {
            data: format!("hello {i}"),
        })
    });

    let listed = master.run("/usr/bin/rostopic", &["list"], Duration::from_secs(20));
    assert!(
        listed.contains("/hrc/chatter") && listed.contains("/rosout"),
        "{listed}"
    );

    let out = master.run(
        "/usr/bin/rostopic",
        &["echo", "-n", "2", "/hrc/chatter"],
        Duration::from_secs(20),
    );
    assert!(out.contains("data: \"hello "), "{out}");

    let out = master.run(
        "/usr/bin/rostopic",
        &["info", "/hrc/chatter"],
        Duration::from_secs(20),
    );
    assert!(
        out.contains("Type: std_msgs/String") && out.contains("/serocs"),
        "{out}"
    );

    let out = master.run(
        "/usr/bin/rostopic",
        &["hz", "-w", "5", "/hrc/chatter"],
        // `rostopic hz` never ends by itself: it is stopped after this long. Its python start
        // (rospy imports, master registration) alone took over 4 s at load 15.
        Duration::from_secs(10),
    );
    assert!(out.contains("average rate"), "{out}");

    let out = master.run(
        "/usr/bin/rosnode",
        &["info", "/serocs"],
        Duration::from_secs(20),
    );
    assert!(
        out.contains("Publications:") && out.contains("/hrc/chatter [std_msgs/String]"),
        "{out}"
    );
    assert!(out.contains("Pid: "), "{out}");

    let out = master.run(
        "/usr/bin/rosnode",
        &["ping", "-c", "2", "/serocs"],
        Duration::from_secs(20),
    );
    assert!(out.contains("reply from http://127.0.0.1:"), "{out}");
}

#[test]
fn rosbag_records_our_types_md5s_and_definitions() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_bag");
    let tf = node
        .advertise::<msgs::tf2_msgs::TFMessage>("/tf", false)
        .unwrap();
    let joints = node
        .advertise::<msgs::sensor_msgs::JointState>("/joint_states", false)
        .unwrap();
    wait_registered(&node);
    let _t = Ticker::start(Duration::from_millis(20), move |i| {
        let mut t = msgs::geometry_msgs::TransformStamped::default();
        t.header.frame_id = "base_link".into();
        t.child_frame_id = "tool0".into();
        t.header.stamp.sec = 1000 + i;
        t.transform.rotation.w = 1.0;
        tf.publish(&msgs::tf2_msgs::TFMessage {
            transforms: vec![t],
        });
        joints.publish(&msgs::sensor_msgs::JointState {
            name: vec!["joint_1".into()],
            position: vec![0.1],
            ..Default::default()
        });
    });
    let bag = master.home.path().join("t.bag");
    let bag = bag.to_str().unwrap();
    let out = master.run(
        "/usr/bin/rosbag",
        &["record", "-O", bag, "--duration=3", "/tf", "/joint_states"],
        Duration::from_secs(30),
    );
    let info = master.run("/usr/bin/rosbag", &["info", bag], Duration::from_secs(20));
    assert!(
        info.contains("tf2_msgs/TFMessage     [94810edda583a504dfda3829e70d7eec]"),
        "{out}{info}"
    );
    assert!(
        info.contains("sensor_msgs/JointState [3066dcd76a6cfaef579bd0f34173e9fd]"),
        "{info}"
    );
    // Read back through rosbag's Python API: our frames deserialise as Debian's classes.
    let mut py = master.command(PYTHON);
    py.arg("-c").arg(format!(
        "import rosbag\nn=0\nfor topic, m, t in rosbag.Bag({bag:?}).read_messages(topics=['/tf']):\n  n+=1; c=m.transforms[0].child_frame_id\nprint('READ', n, c)"
    ));
    let out = text(&run_bounded(py, Duration::from_secs(20)));
    let read = out
        .lines()
        .find(|l| l.starts_with("READ "))
        .unwrap_or_else(|| panic!("{out}"));
    let n: u32 = read.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(n >= 10 && read.ends_with("tool0"), "{read}");
}
