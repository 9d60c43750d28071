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
        Duration::from_secs(4),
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
