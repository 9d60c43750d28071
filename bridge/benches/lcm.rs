//! LCM benchmarks: encode/decode throughput of every serocs message against lcm-gen's C code
//! (Debian liblcm 1.3.1) on the same bytes in the same run, and publish-to-receive latency on
//! loopback multicast against a plain UDP socket pair.
//!
//! `cargo bench -p serocs-bridge --bench lcm -- --warm-up-time 1 --measurement-time 3`
//!
//! Criterion measures the Rust side; a calibrated loop measures Rust and C the same way and
//! prints the ratio table quoted in docs/performance.md.

#![allow(missing_docs)]

use std::fmt::Write as _;
use std::hint::black_box;
use std::net::UdpSocket;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group};
use serocs_bridge::lcm::telemetry::TelemetryMessages;
use serocs_bridge::lcm::types::LcmType;
use serocs_bridge::lcm::types::serocs::*;
use serocs_bridge::lcm::{LcmReceiver, LcmSender, LcmUrl, PublisherStats};
use serocs_control::telemetry::{MAX_PLAN_POINTS, MAX_PREDICTION_STEPS, Telemetry};

fn joint_names() -> Vec<String> {
    (1..=6).map(|i| format!("joint_{i}")).collect()
}

fn record() -> Telemetry {
    let mut t = Telemetry::empty("semi-adaptive");
    t.t = 12.5;
    t.tick = 1562;
    t.human.elbow = Some(t.human.wrist_raw);
    t.prediction.valid = true;
    t.prediction.horizon = MAX_PREDICTION_STEPS;
    t.prediction.has_uncertainty = true;
    t.plan.len = MAX_PLAN_POINTS;
    for (i, q) in t.plan.q.iter_mut().enumerate() {
        for (j, v) in q.iter_mut().enumerate() {
            *v = i as f64 * 0.01 + j as f64;
        }
    }
    t
}

/// `(lcm type name, encoded bytes)` of one realistic message per type: the full mapping of a
/// tick with a 64-point plan and an 8-step prediction.
fn messages() -> Vec<(&'static str, Vec<u8>)> {
    let m =
        TelemetryMessages::from_telemetry(&record(), &joint_names(), &PublisherStats::default());
    let input = HumanInput {
        utime: 1,
        action: 2,
        ..Default::default()
    };
    vec![
        ("human_observation_t", m.human.encode().unwrap()),
        ("human_state_t", m.human_state.encode().unwrap()),
        ("prediction_t", m.prediction.encode().unwrap()),
        ("robot_state_t", m.robot_state.encode().unwrap()),
        ("robot_command_t", m.robot_command.encode().unwrap()),
        ("plan_t", m.plan.encode().unwrap()),
        ("safety_t", m.safety.encode().unwrap()),
        ("timing_t", m.timing.encode().unwrap()),
        ("faults_t", m.faults.encode().unwrap()),
        ("link_health_t", m.link.encode().unwrap()),
        ("human_input_t", input.encode().unwrap()),
    ]
}

/// ns per call of `f`, the median of 5 runs of about 100 ms each.
fn time_ns(mut f: impl FnMut()) -> f64 {
    let mut iters = 1u64;
    loop {
        let t = Instant::now();
        for _ in 0..iters {
            f();
        }
        if t.elapsed() > Duration::from_millis(20) {
            break;
        }
        iters *= 2;
    }
    iters *= 5;
    let mut runs: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..iters {
                f();
            }
            t.elapsed().as_nanos() as f64 / iters as f64
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[2]
}

fn rust_times<T: LcmType>(bytes: &[u8]) -> (f64, f64) {
    let msg = T::decode(bytes).unwrap();
    let mut buf = Vec::with_capacity(bytes.len());
    let enc = time_ns(|| {
        buf.clear();
        black_box(&msg).encode_into(&mut buf).unwrap();
        black_box(&buf);
    });
    let dec = time_ns(|| {
        black_box(T::decode(black_box(bytes)).unwrap());
    });
    (enc, dec)
}

fn rust_times_by_name(name: &str, bytes: &[u8]) -> (f64, f64) {
    match name {
        "human_observation_t" => rust_times::<HumanObservation>(bytes),
        "human_state_t" => rust_times::<HumanState>(bytes),
        "prediction_t" => rust_times::<Prediction>(bytes),
        "robot_state_t" => rust_times::<RobotState>(bytes),
        "robot_command_t" => rust_times::<RobotCommand>(bytes),
        "plan_t" => rust_times::<Plan>(bytes),
        "safety_t" => rust_times::<Safety>(bytes),
        "timing_t" => rust_times::<Timing>(bytes),
        "faults_t" => rust_times::<Faults>(bytes),
        "link_health_t" => rust_times::<LinkHealth>(bytes),
        "human_input_t" => rust_times::<HumanInput>(bytes),
        other => panic!("unknown type {other}"),
    }
}

/// Builds lcm-gen's C code for the same types and a timing harness with the same method, runs
/// it on the same bytes, and returns `name → (encode ns, decode ns)`.
fn c_times(msgs: &[(&'static str, Vec<u8>)]) -> Option<Vec<(String, f64, f64)>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().ok()?;
    let c = dir.path().join("c");
    std::fs::create_dir_all(&c).ok()?;
    let mut files: Vec<_> = std::fs::read_dir(root.join("lcm_types/lcm"))
        .ok()?
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let ok = Command::new("lcm-gen")
        .arg("-c")
        .arg("--c-cpath")
        .arg(&c)
        .arg("--c-hpath")
        .arg(&c)
        .args(&files)
        .status();
    if !ok.is_ok_and(|s| s.success()) {
        eprintln!("lcm bench: lcm-gen failed or is missing");
        return None;
    }
    let mut prog = String::from(
        "#include <stdio.h>\n#include <stdlib.h>\n#include <time.h>\n\
         static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }\n\
         static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }\n\
         static unsigned char buf[1 << 20], out[1 << 20]; volatile unsigned char sink;\n",
    );
    for (name, _) in msgs {
        let _ = writeln!(prog, "#include \"serocs_{name}.h\"");
    }
    // The same method as time_ns: double until 20 ms, x5, median of 5 runs.
    prog.push_str(
        "#define TIME(RESULT, BODY) do { long it = 1; for (;;) { double t0 = now(); for (long i = 0; i < it; i++) { BODY; } \\\n\
           if (now() - t0 > 20e6) break; it *= 2; } it *= 5; double r[5]; \\\n\
           for (int k = 0; k < 5; k++) { double t0 = now(); for (long i = 0; i < it; i++) { BODY; } r[k] = (now() - t0) / it; } \\\n\
           qsort(r, 5, sizeof r[0], cmp); RESULT = r[2]; } while (0)\n\
         int main(int argc, char **argv) { (void)argc; char path[4096];\n",
    );
    for (name, _) in msgs {
        let _ = write!(
            prog,
            "  {{ snprintf(path, sizeof path, \"%s/{name}.bin\", argv[1]); FILE *f = fopen(path, \"rb\"); int n = (int)fread(buf, 1, sizeof buf, f); fclose(f);\n\
             serocs_{name} m; if (serocs_{name}_decode(buf, 0, n, &m) != n) return 1; double e, d;\n\
             TIME(e, serocs_{name}_encode(out, 0, sizeof out, &m); sink = out[n - 1]);\n\
             TIME(d, serocs_{name} m2; serocs_{name}_decode(buf, 0, n, &m2); sink = *(volatile unsigned char *)&m2; serocs_{name}_decode_cleanup(&m2));\n\
             printf(\"{name} %.1f %.1f\\n\", e, d); serocs_{name}_decode_cleanup(&m); }}\n"
        );
    }
    prog.push_str("  return 0; }\n");
    std::fs::write(dir.path().join("bench.c"), prog).ok()?;
    for (name, bytes) in msgs {
        std::fs::write(dir.path().join(format!("{name}.bin")), bytes).ok()?;
    }
    let exe = dir.path().join("bench");
    let mut cc = Command::new("gcc");
    cc.arg("-O2")
        .arg("-o")
        .arg(&exe)
        .arg(dir.path().join("bench.c"))
        .arg("-I")
        .arg(&c);
    for entry in std::fs::read_dir(&c).ok()? {
        let path = entry.ok()?.path();
        if path.extension().is_some_and(|x| x == "c") {
            cc.arg(path);
        }
    }
    if !cc.arg("-llcm").status().is_ok_and(|s| s.success()) {
        eprintln!("lcm bench: the C baseline did not build");
        return None;
    }
    let out = Command::new(&exe).arg(dir.path()).output().ok()?;
    Some(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                let mut it = l.split_whitespace();
                Some((
                    it.next()?.to_string(),
                    it.next()?.parse().ok()?,
                    it.next()?.parse().ok()?,
                ))
            })
            .collect(),
    )
}

fn ratio_table() {
    let msgs = messages();
    let Some(c) = c_times(&msgs) else {
        eprintln!("lcm bench: no C baseline (needs lcm-gen, gcc and liblcm-dev)");
        return;
    };
    println!(
        "\n| type | bytes | Rust encode ns | C encode ns | enc ratio Rust/C | Rust decode ns | C decode ns | dec ratio Rust/C |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for ((name, bytes), (cname, ce, cd)) in msgs.iter().zip(&c) {
        assert_eq!(name, cname);
        let (re, rd) = rust_times_by_name(name, bytes);
        println!(
            "| {name} | {} | {re:.0} | {ce:.0} | {:.2} | {rd:.0} | {cd:.0} | {:.2} |",
            bytes.len(),
            re / ce,
            rd / cd
        );
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Round trips: publish on LCM and receive on a joined socket in the same thread, against a
/// plain unicast UDP socket pair on 127.0.0.1 with the same payload.
fn latency_table() {
    let url = LcmUrl::parse("udpm://239.255.76.67:7699?ttl=0&recv_buf_size=4194304").unwrap();
    let (Ok(mut tx), Ok(mut rx)) = (LcmSender::new(&url), LcmReceiver::new(&url)) else {
        eprintln!("lcm bench: no multicast on this host: no latency figures");
        return;
    };
    let udp_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let udp_tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    udp_rx
        .set_read_timeout(Some(Duration::from_secs(1)))
        .unwrap();
    let dest = udp_rx.local_addr().unwrap();
    let msgs = messages();
    let robot = msgs
        .iter()
        .find(|(n, _)| *n == "robot_state_t")
        .unwrap()
        .1
        .clone();
    let plan64 = msgs.iter().find(|(n, _)| *n == "plan_t").unwrap().1.clone();
    let mut big = Plan::decode(&plan64).unwrap();
    big.n_points = 3000;
    big.q = vec![vec![0.5; 6]; 3000];
    big.flange = vec![Vec3::default(); 3000];
    let big = big.encode().unwrap();
    println!(
        "\n| message | bytes | datagrams | LCM median µs | LCM p99 µs | unicast UDP median µs | ratio LCM/UDP |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let mut buf = vec![0u8; 65536];
    for (label, payload) in [
        ("robot_state_t", &robot),
        ("plan_t 64 points", &plan64),
        ("plan_t 3000 points", &big),
    ] {
        let mut lcm_us = Vec::new();
        let mut datagrams = 0;
        for _ in 0..500 {
            let t = Instant::now();
            datagrams = tx.publish("BENCH", payload).unwrap();
            let m = rx
                .recv_timeout(Duration::from_secs(1))
                .unwrap()
                .expect("lost on loopback");
            lcm_us.push(t.elapsed().as_secs_f64() * 1e6);
            black_box(m);
        }
        lcm_us.sort_by(f64::total_cmp);
        let udp_median = if payload.len() <= 65_000 {
            let mut v = Vec::new();
            for _ in 0..500 {
                let t = Instant::now();
                udp_tx.send_to(payload, dest).unwrap();
                let _ = udp_rx.recv_from(&mut buf).unwrap();
                v.push(t.elapsed().as_secs_f64() * 1e6);
            }
            v.sort_by(f64::total_cmp);
            Some(percentile(&v, 0.5))
        } else {
            None
        };
        let (m, p99) = (percentile(&lcm_us, 0.5), percentile(&lcm_us, 0.99));
        match udp_median {
            Some(u) => println!(
                "| {label} | {} | {datagrams} | {m:.1} | {p99:.1} | {u:.1} | {:.2} |",
                payload.len(),
                m / u
            ),
            None => println!(
                "| {label} | {} | {datagrams} | {m:.1} | {p99:.1} | (one datagram cannot hold it) | – |",
                payload.len()
            ),
        }
    }
}

fn criterion_codec(c: &mut Criterion) {
    let msgs = messages();
    let mut g = c.benchmark_group("lcm_codec");
    for (name, bytes) in &msgs {
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        match *name {
            "plan_t" => {
                let m = Plan::decode(bytes).unwrap();
                let mut buf = Vec::new();
                g.bench_function("plan_t/encode", |b| {
                    b.iter(|| {
                        buf.clear();
                        m.encode_into(&mut buf).unwrap();
                    })
                });
                g.bench_function("plan_t/decode", |b| {
                    b.iter(|| Plan::decode(black_box(bytes)).unwrap())
                });
            }
            "prediction_t" => {
                let m = Prediction::decode(bytes).unwrap();
                let mut buf = Vec::new();
                g.bench_function("prediction_t/encode", |b| {
                    b.iter(|| {
                        buf.clear();
                        m.encode_into(&mut buf).unwrap();
                    })
                });
                g.bench_function("prediction_t/decode", |b| {
                    b.iter(|| Prediction::decode(black_box(bytes)).unwrap())
                });
            }
            "robot_state_t" => {
                let m = RobotState::decode(bytes).unwrap();
                let mut buf = Vec::new();
                g.bench_function("robot_state_t/encode", |b| {
                    b.iter(|| {
                        buf.clear();
                        m.encode_into(&mut buf).unwrap();
                    })
                });
                g.bench_function("robot_state_t/decode", |b| {
                    b.iter(|| RobotState::decode(black_box(bytes)).unwrap())
                });
            }
            _ => {}
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = criterion_codec
}

fn main() {
    benches();
    ratio_table();
    latency_table();
    Criterion::default().configure_from_args().final_summary();
}
