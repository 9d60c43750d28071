//! FANUC link benchmarks: codec encode/decode per message (criterion), and the round-trip
//! latency of one trajectory point over loopback (median and p99 of individual round trips,
//! printed), with a plain TCP echo of the same size as the baseline measured in the same run.
//!
//! `cargo bench -p serocs-bridge --bench fanuc -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::thread;
use std::time::{Duration, Instant};

use criterion::Criterion;
use serocs_bridge::fanuc::client::{FanucClient, FanucClientConfig};
use serocs_bridge::fanuc::codec::{ByteOrder, decode, encode};
use serocs_bridge::fanuc::message::{
    Body, CommType, JointPosition, JointTrajPt, Message, ReplyCode, RobotStatus, TriState,
};
use serocs_bridge::fanuc::motion_link::JointCommand;
use serocs_bridge::fanuc::sim::{SimConfig, SimController};
use serocs_control::motion::JointVector;

fn messages() -> [(&'static str, Message); 4] {
    let joints = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.0, 0.0, 0.0, 0.0];
    [
        (
            "joint_traj_pt",
            Message::trajectory_point(JointTrajPt {
                sequence: 7,
                joints,
                velocity: 0.3,
                duration: 0.008,
            }),
        ),
        (
            "joint_position",
            Message {
                comm: CommType::Topic,
                body: Body::JointPosition(JointPosition {
                    sequence: 0,
                    joints,
                }),
            },
        ),
        ("reply", Message::relay_reply(7, ReplyCode::Success)),
        (
            "status",
            Message {
                comm: CommType::Topic,
                body: Body::Status(RobotStatus {
                    drives_powered: TriState::True,
                    motion_possible: TriState::True,
                    ..RobotStatus::default()
                }),
            },
        ),
    ]
}

fn codec(c: &mut Criterion) {
    let mut g = c.benchmark_group("fanuc_codec");
    for (name, msg) in messages() {
        let mut buf = [0u8; 256];
        let n = encode(&msg, ByteOrder::BigEndian, &mut buf).unwrap();
        g.bench_function(format!("encode/{name}"), |b| {
            b.iter(|| encode(black_box(&msg), ByteOrder::BigEndian, &mut buf).unwrap())
        });
        let bytes = buf[..n].to_vec();
        g.bench_function(format!("decode/{name}"), |b| {
            b.iter(|| decode(black_box(&bytes), ByteOrder::BigEndian).unwrap())
        });
    }
    // Baseline in the same run: copying the 68 bytes of a point.
    let src = [0u8; 68];
    let mut dst = [0u8; 68];
    g.bench_function("baseline/copy_68_bytes", |b| {
        b.iter(|| dst.copy_from_slice(black_box(&src)))
    });
    g.finish();
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Prints median and p99; with a baseline, also each as a ratio to the baseline's own.
fn report(
    name: &str,
    mut samples: Vec<Duration>,
    baseline: Option<(Duration, Duration)>,
) -> (Duration, Duration) {
    samples.sort();
    let (median, p99) = (percentile(&samples, 0.5), percentile(&samples, 0.99));
    let ratio = baseline.map_or(String::new(), |(bm, bp)| {
        format!(
            "  (median {:.2}x, p99 {:.2}x the echo baseline)",
            median.as_secs_f64() / bm.as_secs_f64(),
            p99.as_secs_f64() / bp.as_secs_f64()
        )
    });
    println!(
        "fanuc_round_trip/{name}: n={} median={:.1} us p99={:.1} us{ratio}",
        samples.len(),
        median.as_secs_f64() * 1e6,
        p99.as_secs_f64() * 1e6
    );
    (median, p99)
}

const ROUND_TRIPS: usize = 2000;

/// Baseline: a 68-byte request and a 60-byte answer through a plain TCP echo thread.
fn echo_round_trips() -> Vec<Duration> {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let server = thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        s.set_nodelay(true).unwrap();
        let mut req = [0u8; 68];
        let reply = [0u8; 60];
        while s.read_exact(&mut req).is_ok() {
            if s.write_all(&reply).is_err() {
                break;
            }
        }
    });
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_nodelay(true).unwrap();
    let req = [0u8; 68];
    let mut reply = [0u8; 60];
    let samples = (0..ROUND_TRIPS)
        .map(|_| {
            let t = Instant::now();
            c.write_all(&req).unwrap();
            c.read_exact(&mut reply).unwrap();
            t.elapsed()
        })
        .collect();
    drop(c);
    server.join().unwrap();
    samples
}

/// A point to the simulated controller and its 60-byte ack, over a raw socket: the codec
/// plus the simulated `ros_relay` (the arm is already at the point, so it is latched at once).
fn sim_point_round_trips() -> Vec<Duration> {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let mut c = TcpStream::connect(sim.motion_addr()).unwrap();
    c.set_nodelay(true).unwrap();
    let mut out = [0u8; 68];
    let mut reply = [0u8; 60];
    (0..ROUND_TRIPS as i32)
        .map(|seq| {
            let t = Instant::now();
            let msg = Message::trajectory_point(JointTrajPt {
                sequence: seq,
                ..JointTrajPt::default()
            });
            let n = encode(&msg, ByteOrder::BigEndian, &mut out).unwrap();
            c.write_all(&out[..n]).unwrap();
            c.read_exact(&mut reply).unwrap();
            decode(&reply, ByteOrder::BigEndian).unwrap();
            t.elapsed()
        })
        .collect()
}

/// `FanucClient::command` until the ack shows in `health()`: mailbox, motion thread, reader
/// thread and the simulator.
fn client_point_round_trips() -> Vec<Duration> {
    let sim = SimController::spawn(SimConfig::ephemeral()).unwrap();
    let client = FanucClient::connect(FanucClientConfig::new(sim.motion_addr(), sim.state_addr()));
    let end = Instant::now() + Duration::from_secs(5);
    while !client.health().motion_connected {
        assert!(Instant::now() < end, "client did not connect");
        thread::sleep(Duration::from_millis(1));
    }
    let samples = (0..ROUND_TRIPS as u64)
        .map(|i| {
            let t = Instant::now();
            client.command(JointCommand {
                positions: JointVector::zeros(),
                velocities: None,
            });
            while client.health().counters.acks < i + 1 {
                // Yield, not spin: on a 2-core machine a spinning reader starves the link threads.
                thread::yield_now();
            }
            t.elapsed()
        })
        .collect();
    client.shutdown();
    samples
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    codec(&mut c);
    c.final_summary();
    let baseline = report("baseline_tcp_echo", echo_round_trips(), None);
    report("sim_raw_socket", sim_point_round_trips(), Some(baseline));
    report("fanuc_client", client_point_round_trips(), Some(baseline));
}
