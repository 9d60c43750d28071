//! The node's TCPROS service server against the real Debian tools: `rosservice list/info/
//! type/call` (a probe, then a call), a persistent rospy `ServiceProxy`, a wrong md5sum, the
//! bound on concurrent service connections, and registration again after the master restarts.

mod ros1_support;

use msgs::std_srvs::{Trigger, TriggerResponse};
use ros1_support::*;
use serocs_bridge::ros1::header::Header;
use serocs_bridge::ros1::service::MAX_SERVICE_CONNECTIONS;
use std::io::Read as _;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A node serving `~trigger`, answering "call N".
fn trigger_node(master: &Master, name: &str) -> (Node, Arc<AtomicU32>) {
    let node = master.node(name);
    let count = Arc::new(AtomicU32::new(0));
    let c = Arc::clone(&count);
    node.advertise_service::<Trigger>("~trigger", move |_| {
        let n = c.fetch_add(1, Ordering::Relaxed) + 1;
        Ok(TriggerResponse {
            success: n % 2 == 1,
            message: format!("call {n}"),
        })
    })
    .unwrap();
    wait_registered(&node);
    (node, count)
}

#[test]
fn rosservice_list_info_type_and_call() {
    let Some(master) = Master::start() else {
        return;
    };
    let (node, count) = trigger_node(&master, "srv_node");
    let t = Duration::from_secs(20);
    let out = master.run("/usr/bin/rosservice", &["list"], t);
    assert!(out.contains("/srv_node/trigger"), "{out}");
    let out = master.run("/usr/bin/rosservice", &["type", "/srv_node/trigger"], t);
    assert_eq!(out.trim(), "std_srvs/Trigger", "{out}");
    let out = master.run("/usr/bin/rosservice", &["info", "/srv_node/trigger"], t);
    assert!(
        out.contains("Node: /srv_node")
            && out.contains(&format!("URI: {}", node.rosrpc_uri()))
            && out.contains("Type: std_srvs/Trigger"),
        "{out}"
    );
    assert_eq!(count.load(Ordering::Relaxed), 0, "probes are not calls");
    let out = master.run("/usr/bin/rosservice", &["call", "/srv_node/trigger"], t);
    assert!(
        out.contains("success: True") && out.contains("message: \"call 1\""),
        "{out}"
    );
    let out = master.run("/usr/bin/rosservice", &["call", "/srv_node/trigger"], t);
    assert!(
        out.contains("success: False") && out.contains("message: \"call 2\""),
        "{out}"
    );
    assert_eq!(node.service_calls("~trigger"), Some(2));
}

/// rospy's persistent proxy makes three calls on one connection; a proxy with another
/// service type is refused with rospy's md5 text.
const PERSISTENT: &str = r#"
import sys, rospy, std_srvs.srv as s
p = rospy.ServiceProxy(sys.argv[1], s.Trigger, persistent=True)
for _ in range(3):
    r = p()
    print("reply", r.success, r.message)
p.close()
try:
    rospy.ServiceProxy(sys.argv[1], s.SetBool)(True)
    print("wrong type accepted")
except Exception as e:
    print("refused:", e)
"#;

#[test]
fn a_persistent_rospy_proxy_and_a_wrong_md5sum() {
    let Some(master) = Master::start() else {
        return;
    };
    let (_node, count) = trigger_node(&master, "srv_node");
    let mut cmd = master.command(PYTHON);
    cmd.args(["-c", PERSISTENT, "/srv_node/trigger"]);
    let out = text(&run_bounded(cmd, Duration::from_secs(30)));
    assert!(
        out.contains("reply True call 1")
            && out.contains("reply False call 2")
            && out.contains("reply True call 3"),
        "{out}"
    );
    assert!(
        out.contains("refused:") && out.contains("md5sums do not match"),
        "{out}"
    );
    assert_eq!(count.load(Ordering::Relaxed), 3);
}

#[test]
fn concurrent_service_connections_are_bounded() {
    let Some(master) = Master::start() else {
        return;
    };
    let node = master.node("busy_node");
    // Every call waits until the test opens the gate.
    let gate = Arc::new((Mutex::new(false), Condvar::new()));
    let g = Arc::clone(&gate);
    node.advertise_service::<Trigger>("~slow", move |_| {
        let (open, cv) = &*g;
        let guard = open.lock().unwrap();
        let _ = cv
            .wait_timeout_while(guard, Duration::from_secs(20), |o| !*o)
            .unwrap();
        Ok(TriggerResponse {
            success: true,
            message: "done".into(),
        })
    })
    .unwrap();
    wait_registered(&node);
    let addr = node
        .rosrpc_uri()
        .trim_start_matches("rosrpc://")
        .to_string();
    let call_header = Header::new([
        ("callerid", "/raw"),
        ("service", "/busy_node/slow"),
        ("md5sum", "*"),
    ]);
    let connect = || {
        let s = std::net::TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        call_header.write_to(&mut &s).unwrap();
        s
    };
    let mut held = Vec::new();
    for _ in 0..MAX_SERVICE_CONNECTIONS {
        let s = connect();
        let reply = Header::read_from(&mut &s).unwrap();
        assert_eq!(reply.get("type"), Some("std_srvs/Trigger"), "{reply:?}");
        // The (empty) request: the handler now waits at the gate.
        std::io::Write::write_all(&mut &s, &0u32.to_le_bytes()).unwrap();
        held.push(s);
    }
    // Each held connection is in the handler (counted) before the next one arrives.
    std::thread::sleep(Duration::from_millis(300));
    let extra = connect();
    let refused = Header::read_from(&mut &extra).unwrap();
    assert!(
        refused
            .get("error")
            .is_some_and(|e| e.contains("too many connections")),
        "{refused:?}"
    );
    {
        let (open, cv) = &*gate;
        *open.lock().unwrap() = true;
        cv.notify_all();
    }
    for mut s in held {
        let mut frame = Vec::new();
        s.read_to_end(&mut frame).unwrap();
        let len = u32::from_le_bytes(frame[1..5].try_into().unwrap()) as usize;
        assert_eq!(frame[0], 1, "ok byte");
        let reply: TriggerResponse = msgs::RosMessage::from_bytes(&frame[5..5 + len]).unwrap();
        assert_eq!(reply.message, "done");
    }
    // The slots are free again: a tool's call goes through.
    let out = master.run(
        "/usr/bin/rosservice",
        &["call", "/busy_node/slow"],
        Duration::from_secs(20),
    );
    assert!(out.contains("message: \"done\""), "{out}");
}

#[test]
fn services_are_registered_again_after_the_master_restarts() {
    let Some(mut master) = Master::start() else {
        return;
    };
    let (node, _) = trigger_node(&master, "srv_node");
    let port = master.port;
    master.stop();
    let _old = master;
    let master = Master::start_with("/usr/bin/rosmaster".into(), port);
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let out = master.run(
            "/usr/bin/rosservice",
            &["call", "/srv_node/trigger"],
            Duration::from_secs(10),
        );
        if out.contains("message: \"call 1\"") {
            break;
        }
        assert!(Instant::now() < deadline, "not registered again: {out}");
        std::thread::sleep(Duration::from_millis(200));
    }
    assert!(node.registered());
    drop(node);
    // A node that shut down withdrew its service.
    let out = master.run("/usr/bin/rosservice", &["list"], Duration::from_secs(20));
    assert!(!out.contains("/srv_node/trigger"), "{out}");
}
