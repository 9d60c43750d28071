//! Hostile and failing peers: a wrong-md5 subscriber is refused with an `error=` header; a
//! SIGSTOPped subscriber does not delay the others; serocs starts without a master and
//! registers when one appears; `rosnode kill` makes it unregister.

mod ros1_support;

use msgs::std_msgs;
use ros1_support::*;
use std::process::Stdio;
use std::time::{Duration, Instant};

#[test]
fn wrong_md5_subscribers_are_refused() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_md5");
    let chatter = node
        .advertise::<std_msgs::String>("/hrc/chatter", false)
        .unwrap();
    wait_registered(&node);
    let _t = Ticker::start(Duration::from_millis(20), move |i| {
        chatter.publish(&std_msgs::String {
            data: format!("hello {i}"),
        })
    });

    let mut raw = master.command(PYTHON);
    raw.arg(script("ros1_wrong_md5.py")).args([
        node.uri(),
        "/hrc/chatter",
        "0123456789abcdef0123456789abcdef",
    ]);
    let out = text(&run_bounded(raw, Duration::from_secs(20)));
    let error = out
        .lines()
        .find(|l| l.starts_with("error="))
        .unwrap_or_else(|| panic!("no error header: {out}"));
    assert!(
        error.contains("0123456789abcdef0123456789abcdef")
            && error.contains("992ce8a1687cec8c8bd883ec73ca41d1"),
        "{out}"
    );
    assert!(
        !out.lines().any(|l| l.starts_with("md5sum=")),
        "a refusal carries only error=: {out}"
    );
    assert!(out.lines().any(|l| l == "CLOSED"), "{out}");

    // rospy with the wrong class: connects, is refused, receives nothing.
    let mut py = master.command(PYTHON);
    py.arg(script("ros1_receive_all.py"))
        .args(["4", "/hrc/chatter=std_msgs/Int32"]);
    let out = text(&run_bounded(py, Duration::from_secs(30)));
    assert!(out.contains("\"missing\": true"), "{out}");
}

#[test]
fn a_stopped_subscriber_does_not_delay_the_others() {
    let Some(master) = Master::start() else {
        return;
    };
    // Room for the live subscriber to lag on a loaded machine; the stopped one still overflows.
    let mut options = NodeOptions::loopback(&master.uri(), "serocs_load");
    options.publisher_queue = 256;
    let node = Node::start(options).unwrap();
    let load = node
        .advertise::<std_msgs::String>("/hrc/load", false)
        .unwrap();
    wait_registered(&node);
    let padding = "x".repeat(50_000);
    let publisher = load.clone();
    let _t = Ticker::start(Duration::from_millis(5), move |i| {
        publisher.publish(&std_msgs::String {
            data: format!("seq {i} {padding}"),
        })
    });
    // The subscriber that will be stopped.
    let mut echo = master.command("/usr/bin/rostopic");
    echo.args(["echo", "/hrc/load"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut stopped = echo.spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while load.subscriber_count() < 1 {
        assert!(Instant::now() < deadline, "rostopic echo never connected");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let sig = |s: &str, child: &std::process::Child| {
        std::process::Command::new("kill")
            .args([s, &child.id().to_string()])
            .status()
            .unwrap()
    };
    assert!(sig("-STOP", &stopped).success());
    let dropped_before = load.stats().dropped;

    let mut count = master.command(PYTHON);
    count.arg(script("ros1_count.py")).args(["/hrc/load", "3"]);
    let out = text(&run_bounded(count, Duration::from_secs(40)));
    let stats = load.stats();
    sig("-CONT", &stopped);
    terminate(&mut stopped);

    let line = out
        .lines()
        .find(|l| l.starts_with("COUNT "))
        .unwrap_or_else(|| panic!("{out}"));
    let f: Vec<&str> = line.split_whitespace().collect();
    let (n, first, last): (u64, u64, u64) = (
        f[1].parse().unwrap(),
        f[2].parse().unwrap(),
        f[3].parse().unwrap(),
    );
    let span = last - first + 1;
    eprintln!(
        "live subscriber: {n} of {span}; publisher {stats:?}, dropped before the count {dropped_before}"
    );
    // The live subscriber got (almost) every message published while it listened...
    assert!(
        n >= 100 && n * 100 >= span * 95,
        "live subscriber got {n} of {span}: {out}"
    );
    // ...while the stopped one's queue overflowed (dropped oldest, counted).
    assert!(
        stats.dropped > dropped_before,
        "stopped subscriber never dropped: {stats:?}"
    );
}

#[test]
fn starts_without_a_master_and_registers_when_it_appears() {
    let Some(exe) = serocs_tests::require_peer("/usr/bin/rosmaster") else {
        return;
    };
    let port = free_port();
    let node = Node::start(NodeOptions::loopback(
        &format!("http://127.0.0.1:{port}/"),
        "serocs_late",
    ))
    .unwrap();
    let chatter = node
        .advertise::<std_msgs::String>("/hrc/late", false)
        .unwrap();
    node.set_param_if_absent(
        "/robot_description",
        serocs_bridge::ros1::Value::str("<robot name=\"r\"/>"),
    )
    .unwrap();
    // Publishing goes on (nothing blocks) with no master.
    for i in 0..50 {
        chatter.publish(&std_msgs::String {
            data: format!("before {i}"),
        });
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!node.master_connected() && !node.registered());

    let master = Master::start_with(exe, port);
    let _t = Ticker::start(Duration::from_millis(20), move |i| {
        chatter.publish(&std_msgs::String {
            data: format!("after {i}"),
        })
    });
    wait_registered(&node);
    let out = master.run(
        "/usr/bin/rostopic",
        &["echo", "-n", "1", "/hrc/late"],
        Duration::from_secs(20),
    );
    assert!(out.contains("data: \"after "), "{out}");
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut desc = String::new();
    while Instant::now() < deadline && !desc.contains("robot") {
        desc = master.run(
            "/usr/bin/rosparam",
            &["get", "/robot_description"],
            Duration::from_secs(10),
        );
    }
    assert!(desc.contains("<robot name=\"r\"/>"), "{desc}");
}

#[test]
fn robot_description_present_is_kept_and_rosnode_kill_unregisters() {
    let Some(master) = Master::start() else {
        return;
    };
    let set = master.run(
        "/usr/bin/rosparam",
        &["set", "/robot_description", "lab_urdf"],
        Duration::from_secs(10),
    );
    assert!(!set.contains("ERROR"), "{set}");
    let node = master.node("serocs_kill");
    node.set_param_if_absent(
        "/robot_description",
        serocs_bridge::ros1::Value::str("ours"),
    )
    .unwrap();
    let _p = node
        .advertise::<std_msgs::String>("/hrc/kill", false)
        .unwrap();
    wait_registered(&node);
    std::thread::sleep(Duration::from_millis(600));
    assert_eq!(
        node.get_param("/robot_description").unwrap(),
        Some(serocs_bridge::ros1::Value::str("lab_urdf"))
    );
    let out = master.run(
        "/usr/bin/rosnode",
        &["kill", "/serocs_kill"],
        Duration::from_secs(20),
    );
    assert!(out.contains("killed"), "{out}");
    let deadline = Instant::now() + Duration::from_secs(10);
    while !node.shutdown_requested() {
        assert!(Instant::now() < deadline, "shutdown never requested");
        std::thread::sleep(Duration::from_millis(20));
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let list = master.run("/usr/bin/rostopic", &["list"], Duration::from_secs(10));
        if !list.contains("/hrc/kill") {
            break;
        }
        assert!(Instant::now() < deadline, "still registered: {list}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn slave_api_answers_pythons_xmlrpc_client_like_rospy_does() {
    let Some(python) = serocs_tests::require_peer(PYTHON) else {
        return;
    };
    // No master needed: the slave API answers on its own.
    let node = Node::start(NodeOptions::loopback(
        &format!("http://127.0.0.1:{}/", free_port()),
        "serocs_api",
    ))
    .unwrap();
    let _p = node
        .advertise::<std_msgs::String>("/hrc/api", false)
        .unwrap();
    let probe = r#"
import sys, xmlrpc.client
s = xmlrpc.client.ServerProxy(sys.argv[1])
try:
    s.fooBar("/probe"); print("NOFAULT")
except xmlrpc.client.Fault as f:
    print("FAULT", f.faultCode, f.faultString)
print("UNKNOWN", s.requestTopic("/probe", "/nope", [["TCPROS"]]))
print("UDPROS", s.requestTopic("/probe", "/hrc/api", [["UDPROS"]]))
print("TCPROS", s.requestTopic("/probe", "/hrc/api", [["TCPROS"]]))
print("PUBS", s.getPublications("/probe"))
print("STATS", s.getBusStats("/probe"))
print("PID", s.getPid("/probe"))
print("MASTER", s.getMasterUri("/probe"))
"#;
    let mut cmd = std::process::Command::new(python);
    cmd.args(["-c", probe, node.uri()]);
    let out = text(&run_bounded(cmd, Duration::from_secs(20)));
    assert!(
        out.contains("FAULT -1 fooBar: unknown method name"),
        "{out}"
    );
    assert!(
        out.contains("UNKNOWN [-1, 'Not a publisher of [/nope]', []]"),
        "{out}"
    );
    assert!(
        out.contains("UDPROS [0, 'no supported protocol implementations', []]"),
        "{out}"
    );
    assert!(out.contains("TCPROS [1, 'ready on 127.0.0.1:"), "{out}");
    assert!(out.contains("['/hrc/api', 'std_msgs/String']"), "{out}");
    assert!(out.contains("STATS [1, '', [[['/hrc/api', 0, []]"), "{out}");
    assert!(
        out.contains(&format!("PID [1, '', {}]", std::process::id())),
        "{out}"
    );
    assert!(out.contains("MASTER [1, 'http://127.0.0.1:"), "{out}");
}

#[test]
fn subscriber_follows_publisher_update_to_a_restarted_publisher() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("serocs_re");
    let sub = node.subscribe::<std_msgs::String>("/hrc/re", 64).unwrap();
    wait_registered(&node);
    let start_pub = |text: &str| {
        let mut c = master.command("/usr/bin/rostopic");
        c.args([
            "pub",
            "-r",
            "10",
            "/hrc/re",
            "std_msgs/String",
            &format!("data: {text}"),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
        c.spawn().unwrap()
    };
    let wait_for = |want: &str| {
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(m) = sub.recv_timeout(Duration::from_millis(100))
                && m.data == want
            {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "never received {want:?}: {:?}",
                sub.stats()
            );
        }
    };
    let mut first = start_pub("first");
    wait_for("first");
    // SIGKILL: the dead publisher stays registered, so its stale URI stays in every
    // publisherUpdate and our link to it keeps failing and retrying with backoff.
    first.kill().unwrap();
    first.wait().unwrap();
    let mut second = start_pub("second");
    wait_for("second");
    terminate(&mut second);
    assert!(
        sub.stats().link_errors > 0,
        "the stale publisher's link should have failed: {:?}",
        sub.stats()
    );
}
