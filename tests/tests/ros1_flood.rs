//! Hostile peers against the node's servers (issue #17 item 1): a slowloris on the XML-RPC
//! port, 500 idle connections to it, 300 idle connections to the TCPROS port. During each,
//! with the attack still going: an existing subscriber keeps receiving, `rosnode info` and a
//! new rospy subscriber work, a new subscriber of ours gets its first message within
//! [`FIRST_MESSAGE_BOUND`] (target 1 s; measured value printed), and the node's threads stay
//! bounded (the test process hosts the node, so its `/proc/self/task` is the node's).
//!
//! The three run one after another (a lock), so the thread counts do not mix.

mod ros1_support;

use msgs::std_msgs;
use ros1_support::*;
use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A new subscriber must see its first message within this long while under attack. The
/// target is 1 s; the bound leaves room for a loaded 2-core CI machine, and stays below the
/// outages this test exists for (70 s, 10 s and 5 s before the fix).
const FIRST_MESSAGE_BOUND: Duration = Duration::from_secs(4);

/// Threads the test process may gain while attacked: the probe node's own (its two server
/// loops, registrar and subscriber link), the two writer threads our node gives the probe and
/// the rospy subscriber, and room for a transient one. Before the fix: one per attacking
/// connection (32, 32 and 256).
const THREAD_SLACK: usize = 10;

fn threads() -> usize {
    std::fs::read_dir("/proc/self/task").map_or(0, |d| d.count())
}

fn addr_of(uri: &str) -> SocketAddr {
    let rest = uri.split("://").nth(1).unwrap();
    let authority = rest.split('/').next().unwrap();
    authority.parse().unwrap()
}

struct Cell {
    master: Master,
    node: Node,
    listener: serocs_bridge::ros1::Subscriber<std_msgs::String>,
    _ticker: Ticker,
}

/// A master, our node publishing `/hrc/flood` at 50 Hz, and one subscriber of ours already
/// receiving it (a second node, the "existing subscriber").
fn cell(name: &str) -> Option<(Cell, Node)> {
    let master = Master::start()?;
    let node = master.node(name);
    let chatter = node
        .advertise::<std_msgs::String>("/hrc/flood", false)
        .unwrap();
    wait_registered(&node);
    let ticker = Ticker::start(Duration::from_millis(20), move |i| {
        chatter.publish(&std_msgs::String {
            data: format!("seq {i}"),
        })
    });
    let other = master.node(&format!("{name}_listener"));
    let listener = other
        .subscribe::<std_msgs::String>("/hrc/flood", 64)
        .unwrap();
    assert!(
        listener.recv_timeout(Duration::from_secs(20)).is_some(),
        "the existing subscriber never received"
    );
    Some((
        Cell {
            master,
            node,
            listener,
            _ticker: ticker,
        },
        other,
    ))
}

/// Everything that must keep working during an attack; `baseline` is the thread count
/// before it.
fn still_serves(cell: &Cell, baseline: usize, what: &str) {
    // The existing subscriber keeps receiving.
    while cell.listener.try_recv().is_some() {}
    assert!(
        cell.listener.recv_timeout(Duration::from_secs(2)).is_some(),
        "{what}: the existing subscriber stopped receiving"
    );
    // A new subscriber of ours: requestTopic over XML-RPC, then a TCPROS handshake.
    let probe = Node::start(NodeOptions::loopback(
        &cell.master.uri(),
        &format!("probe_{}", std::process::id()),
    ))
    .unwrap();
    let t0 = Instant::now();
    let sub = probe
        .subscribe::<std_msgs::String>("/hrc/flood", 8)
        .unwrap();
    let first = sub.recv_timeout(Duration::from_secs(15));
    let latency = t0.elapsed();
    eprintln!("{what}: a new subscriber's first message after {latency:?}");
    assert!(first.is_some(), "{what}: a new subscriber got nothing");
    assert!(
        latency < FIRST_MESSAGE_BOUND,
        "{what}: first message after {latency:?}"
    );
    // rosnode info (getBusInfo on our XML-RPC port) and a rospy subscriber.
    let info = cell.master.run(
        "/usr/bin/rosnode",
        &["info", cell.node.name()],
        Duration::from_secs(30),
    );
    assert!(
        info.contains("Publications:") && info.contains("/hrc/flood"),
        "{what}: rosnode info: {info}"
    );
    assert!(
        info.contains("Connections:") && !info.contains("Communication with node"),
        "{what}: rosnode info could not reach the node: {info}"
    );
    let mut count = cell.master.command(PYTHON);
    count.arg(script("ros1_count.py")).args(["/hrc/flood", "1"]);
    let out = text(&run_bounded(count, Duration::from_secs(40)));
    let n: u64 = out
        .lines()
        .find_map(|l| l.strip_prefix("COUNT "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(
        n > 0,
        "{what}: the rospy subscriber received nothing: {out}"
    );
    let now = threads();
    eprintln!("{what}: threads {baseline} before, {now} during");
    assert!(
        now <= baseline + THREAD_SLACK,
        "{what}: {now} threads during the attack, {baseline} before"
    );
    drop(sub);
    probe.shutdown();
}

#[test]
fn a_slowloris_on_the_xmlrpc_port_does_not_lock_the_tools_out() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some((cell, _other)) = cell("serocs_slowloris") else {
        return;
    };
    let target = addr_of(cell.node.uri());
    let stop = Arc::new(AtomicBool::new(false));
    let go = Arc::new(AtomicBool::new(false));
    // 32 connections, each sending one byte of a request head about every second, reopened
    // when the server cuts them (as a real slowloris does). Bounded: 60 s at most.
    let attacker = {
        let (stop, go) = (stop.clone(), go.clone());
        std::thread::spawn(move || {
            while !go.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(5));
            }
            let connect = || TcpStream::connect_timeout(&target, Duration::from_secs(2)).ok();
            let mut conns: Vec<Option<TcpStream>> = (0..32).map(|_| connect()).collect();
            let head = b"POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\nX-Pad: ";
            let mut sent = [0usize; 32];
            let (mut cuts, t0) = (0u32, Instant::now());
            while !stop.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(60) {
                for (k, c) in conns.iter_mut().enumerate() {
                    let byte = head.get(sent[k]).copied().unwrap_or(b'a');
                    let ok = c.as_mut().is_some_and(|s| s.write_all(&[byte]).is_ok());
                    if ok {
                        sent[k] += 1;
                    } else {
                        cuts += 1;
                        *c = connect();
                        sent[k] = 0;
                    }
                }
                std::thread::sleep(Duration::from_millis(1000));
            }
            cuts
        })
    };
    std::thread::sleep(Duration::from_millis(200));
    let baseline = threads();
    go.store(true, Ordering::Relaxed);
    // Let the trickle get hold of the server first (before the fix: every slot).
    std::thread::sleep(Duration::from_secs(3));
    still_serves(&cell, baseline, "slowloris");
    stop.store(true, Ordering::Relaxed);
    let cuts = attacker.join().unwrap();
    eprintln!("slowloris: the server cut {cuts} trickling connections");
    assert!(cuts > 0, "no trickling connection was ever cut");
    let stats = cell.node.server_stats().xmlrpc.snapshot();
    eprintln!("slowloris: {stats:?}");
    assert!(
        stats.deadline + stats.evicted_busy > 0,
        "cuts are counted: {stats:?}"
    );
}

#[test]
fn five_hundred_idle_xmlrpc_connections_do_not_lock_the_tools_out() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some((cell, _other)) = cell("serocs_idle_xmlrpc") else {
        return;
    };
    let target = addr_of(cell.node.uri());
    let baseline = threads();
    let idle: Vec<TcpStream> = (0..500)
        .filter_map(|_| TcpStream::connect_timeout(&target, Duration::from_secs(3)).ok())
        .collect();
    assert!(idle.len() >= 450, "only {} connections opened", idle.len());
    still_serves(&cell, baseline, "500 idle XML-RPC connections");
    let stats = cell.node.server_stats().xmlrpc.snapshot();
    eprintln!("500 idle XML-RPC: {stats:?}");
    assert!(
        stats.evicted_idle >= 400,
        "evictions are counted: {stats:?}"
    );
    assert!(
        stats.open <= serocs_bridge::ros1::slave::MAX_XMLRPC_CONNECTIONS as u64,
        "{stats:?}"
    );
    drop(idle);
}

#[test]
fn three_hundred_idle_tcpros_connections_do_not_block_new_subscribers() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some((cell, _other)) = cell("serocs_idle_tcpros") else {
        return;
    };
    let uri = cell.node.rosrpc_uri();
    let target = addr_of(&uri);
    let baseline = threads();
    let idle: Vec<TcpStream> = (0..300)
        .filter_map(|_| TcpStream::connect_timeout(&target, Duration::from_secs(3)).ok())
        .collect();
    assert!(idle.len() >= 270, "only {} connections opened", idle.len());
    still_serves(&cell, baseline, "300 idle TCPROS connections");
    let stats = cell.node.server_stats().tcpros.snapshot();
    eprintln!("300 idle TCPROS: {stats:?}");
    assert!(
        stats.evicted_idle >= 200,
        "evictions are counted: {stats:?}"
    );
    drop(idle);
}
