//! Publish-to-receive latency and throughput of `/tf` (a 7-link TFMessage) and
//! `/joint_states` (6 joints) through a real rosmaster on loopback: serocs' publisher against
//! a rospy publisher of the same messages, both received by the same serocs subscriber in the
//! same run, so the ratio is what the docs quote.
//!
//! Latency is `receive time − header.stamp` (both wall clock, one host). Throughput is the
//! receive rate from a publisher sending as fast as it can. Needs `/usr/bin/rosmaster` and
//! Debian's rospy (scripts/install/10-ros1.sh); skips loudly without them.
//!
//! `cargo bench -p serocs-bridge --bench ros1 -- --warm-up-time 1 --measurement-time 3`

#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{Criterion, criterion_group, criterion_main};
use serocs_bridge::ros1::msgs::{RosMessage, Time, geometry_msgs, sensor_msgs, tf2_msgs};
use serocs_bridge::ros1::{Node, NodeOptions, Subscriber};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

fn wall() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

fn now() -> Time {
    Time::from_secs_f64(wall())
}

fn joint_states() -> sensor_msgs::JointState {
    sensor_msgs::JointState {
        header: Default::default(),
        name: (1..=6).map(|i| format!("joint_{i}")).collect(),
        position: vec![0.1; 6],
        velocity: vec![0.0; 6],
        effort: vec![],
    }
}

fn tf() -> tf2_msgs::TFMessage {
    let mut parent = "base_link".to_string();
    let mut transforms = Vec::new();
    for child in (1..=6)
        .map(|i| format!("link_{i}"))
        .chain(["tool0".to_string()])
    {
        let mut t = geometry_msgs::TransformStamped::default();
        t.header.frame_id = parent.clone();
        t.child_frame_id = child.clone();
        t.transform.translation.z = 0.1;
        t.transform.rotation.w = 1.0;
        transforms.push(t);
        parent = child;
    }
    tf2_msgs::TFMessage { transforms }
}

trait Stamped: RosMessage {
    fn stamp(&self) -> Time;
    fn set_stamp(&mut self, t: Time);
}
impl Stamped for sensor_msgs::JointState {
    fn stamp(&self) -> Time {
        self.header.stamp
    }
    fn set_stamp(&mut self, t: Time) {
        self.header.stamp = t;
    }
}
impl Stamped for tf2_msgs::TFMessage {
    fn stamp(&self) -> Time {
        self.transforms[0].header.stamp
    }
    fn set_stamp(&mut self, t: Time) {
        for x in &mut self.transforms {
            x.header.stamp = t;
        }
    }
}

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.0.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

struct Rig {
    master_uri: String,
    home: std::path::PathBuf,
    _master: Killed,
}

impl Rig {
    fn start() -> Option<Self> {
        if !std::path::Path::new("/usr/bin/rosmaster").exists() {
            eprintln!(
                "*** SKIPPED ros1 bench: /usr/bin/rosmaster missing (scripts/install/10-ros1.sh) ***"
            );
            return None;
        }
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let home = std::env::temp_dir().join(format!("serocs-ros1-bench-{}", std::process::id()));
        std::fs::create_dir_all(&home).unwrap();
        let master = Command::new("/usr/bin/rosmaster")
            .args(["--core", "-p", &port.to_string()])
            .env("ROS_HOME", &home)
            .env("ROS_IP", "127.0.0.1")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            std::thread::sleep(Duration::from_millis(50));
        }
        Some(Self {
            master_uri: format!("http://127.0.0.1:{port}/"),
            home,
            _master: Killed(master),
        })
    }

    fn node(&self, name: &str) -> Node {
        let mut o = NodeOptions::loopback(&self.master_uri, name);
        o.publisher_queue = 1024;
        o.rosout = false;
        Node::start(o).unwrap()
    }

    fn rospy(&self, kind: &str, topic: &str, rate: f64) -> Killed {
        let script = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../tests/scripts/ros1_bench_pub.py"
        );
        Killed(
            Command::new("/usr/bin/python3")
                .args([script, kind, topic, &rate.to_string()])
                .env("ROS_MASTER_URI", &self.master_uri)
                .env("ROS_IP", "127.0.0.1")
                .env("ROS_HOME", &self.home)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        )
    }
}

fn wait_ready(node: &Node, sub_has_link: impl Fn() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !(node.registered() && sub_has_link()) {
        assert!(Instant::now() < deadline, "bench rig did not connect");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn drain<M: RosMessage>(s: &Subscriber<M>) {
    while s.try_recv().is_some() {}
}

fn latency_from_stamps<M: Stamped>(sub: &Subscriber<M>, iters: u64) -> Duration {
    drain(sub);
    let mut total = 0.0;
    for _ in 0..iters {
        let m = sub.recv_timeout(Duration::from_secs(5)).expect("message");
        total += (wall() - m.stamp().as_secs_f64()).max(0.0);
    }
    Duration::from_secs_f64(total)
}

fn bench_kind<M: Stamped>(c: &mut Criterion, rig: &Rig, kind: &str, make: fn() -> M) {
    let rx = rig.node(&format!("bench_rx_{kind}"));
    let tx = rig.node(&format!("bench_tx_{kind}"));
    let ours = format!("/bench/serocs_{kind}");
    let theirs = format!("/bench/rospy_{kind}");
    let flat = format!("/bench/rospy_flat_{kind}");
    let sub_ours = rx.subscribe::<M>(&ours, 4096).unwrap();
    let sub_theirs = rx.subscribe::<M>(&theirs, 4096).unwrap();
    let sub_flat = rx.subscribe::<M>(&flat, 4096).unwrap();
    let publisher = tx.advertise::<M>(&ours, false).unwrap();
    let _py = rig.rospy(kind, &theirs, 500.0);
    let _py_flat = rig.rospy(kind, &flat, 0.0);
    wait_ready(&tx, || {
        sub_ours.stats().connected_links > 0
            && sub_theirs.stats().connected_links > 0
            && sub_flat.stats().connected_links > 0
    });

    let mut g = c.benchmark_group(format!("ros1_latency_{kind}"));
    let mut msg = make();
    g.bench_function("serocs_publisher", |b| {
        b.iter_custom(|iters| {
            drain(&sub_ours);
            let mut total = 0.0;
            for _ in 0..iters {
                msg.set_stamp(now());
                publisher.publish(&msg);
                let m = sub_ours
                    .recv_timeout(Duration::from_secs(5))
                    .expect("own message");
                total += (wall() - m.stamp().as_secs_f64()).max(0.0);
            }
            Duration::from_secs_f64(total)
        })
    });
    g.bench_function("rospy_publisher", |b| {
        b.iter_custom(|iters| latency_from_stamps(&sub_theirs, iters))
    });
    g.finish();

    let mut g = c.benchmark_group(format!("ros1_throughput_{kind}"));
    g.throughput(criterion::Throughput::Elements(1));
    g.bench_function("serocs_publisher", |b| {
        b.iter_custom(|iters| {
            drain(&sub_ours);
            let start = Instant::now();
            let mut received = 0;
            let mut sent = 0u64;
            while received < iters {
                // Flat out, but never more than the subscriber's queue ahead.
                while sent < iters && sent - received < 512 {
                    publisher.publish(&msg);
                    sent += 1;
                }
                if sub_ours.recv_timeout(Duration::from_secs(5)).is_some() {
                    received += 1;
                } else {
                    sent = received; // frames dropped; resend
                }
            }
            start.elapsed()
        })
    });
    g.bench_function("rospy_publisher", |b| {
        b.iter_custom(|iters| {
            drain(&sub_flat);
            let start = Instant::now();
            for _ in 0..iters {
                sub_flat
                    .recv_timeout(Duration::from_secs(5))
                    .expect("rospy message");
            }
            start.elapsed()
        })
    });
    g.finish();
    tx.shutdown();
    rx.shutdown();
}

fn ros1(c: &mut Criterion) {
    let Some(rig) = Rig::start() else { return };
    bench_kind(c, &rig, "tf", tf);
    bench_kind(c, &rig, "joint_states", joint_states);
    let _ = std::fs::remove_dir_all(&rig.home);
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3)).sample_size(20);
    targets = ros1
}
criterion_main!(benches);
