//! Benchmarks of the planners: the SSA safety controller per cycle, the CFS replan at H = 30
//! and 50, and the same CFS problem solved by SciPy's SLSQP (a general-purpose NLP solver)
//! through `benches/slsqp_compare.py`, in the same run.
//!
//! `cargo bench -p serocs-control --bench planners -- --warm-up-time 1 --measurement-time 3`
//! Criterion reports medians; the custom loops below add p99 and allocation counts. The SLSQP
//! comparison runs when `.peers/nlp/bin/python` exists (see docs/performance.md) or
//! `SEROCS_NLP_PYTHON` names a Python with numpy and scipy.

// A counting global allocator is the only unsafe code: it forwards to `System` and counts, to
// show how many allocations a steady-state SSA cycle makes.
#![allow(unsafe_code)]
#![allow(missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use serocs_control::cfs::{CfsParams, CfsPlanner};
use serocs_control::geometry::{BoxObstacle, Capsule, capsule_capsule};
use serocs_control::robot::{JointVector, RobotModel};
use serocs_control::ssa::{HumanState, SafetyController, SsaParams};
use serocs_control::workcell::Workcell;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn urdf_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("urdf/lrmate200id7l.urdf")
}

fn model() -> RobotModel {
    RobotModel::from_urdf_path(urdf_path()).expect("URDF")
}

/// Current wrist + elbow and M = 3 predictions at 20 Hz with growing margins.
fn humans(wrist: Vector3<f64>, vel: Vector3<f64>) -> [HumanState; 4] {
    std::array::from_fn(|k| {
        let ahead = 0.05 * k as f64;
        HumanState {
            wrist: wrist + vel * ahead,
            wrist_velocity: vel,
            elbow: Some(wrist + vel * ahead + Vector3::new(0.25, -0.05, 0.05)),
            elbow_velocity: vel * 0.6,
            margin: 0.01 * k as f64,
            time_ahead: ahead,
        }
    })
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// The SSA scenario: the arm sweeping across the shared zone, the wrist approaching the forearm.
struct SsaScenario {
    model: RobotModel,
    ssa: SafetyController,
    q_mid: JointVector,
    wrist: Vector3<f64>,
}

impl SsaScenario {
    fn new() -> Self {
        let model = model();
        let cell = Workcell::experiment(&model).unwrap();
        let q_mid = (cell.task.disk.q + cell.task.ram.q) * 0.5;
        let (fl, off) = model.flange();
        let wrist = model
            .frame_pose(&model.fk(&q_mid), fl, &off)
            .translation
            .vector
            + Vector3::new(0.25, 0.0, 0.05);
        let ssa = SafetyController::new(&model, SsaParams::default()).unwrap();
        Self {
            model,
            ssa,
            q_mid,
            wrist,
        }
    }

    /// Inputs of cycle `i`: the arm oscillating around q_mid, the human approaching and leaving.
    fn inputs(&self, i: usize) -> (JointVector, JointVector, [HumanState; 4]) {
        let phase = i as f64 * 0.008;
        let q = self.q_mid + JointVector::from_fn(|j, _| 0.3 * (phase + j as f64).sin());
        let u_ref = JointVector::from_fn(|j, _| 0.6 * (phase + j as f64).cos());
        let vel = Vector3::new(-0.4 * (0.7 * phase).cos(), 0.1, 0.0);
        let wrist = self.wrist + Vector3::new(0.15 * (0.7 * phase).sin(), 0.0, 0.0);
        (q, u_ref, humans(wrist, vel))
    }
}

fn geometry_pass(model: &RobotModel, q: &JointVector, hs: &[HumanState]) -> f64 {
    let poses = model.fk(q);
    let mut best = f64::INFINITY;
    let radii = SsaParams::default().radii;
    for h in hs {
        for part in h.body(&radii).parts().iter().flatten() {
            for c in poses.capsules() {
                best = best.min(capsule_capsule(c, &part.capsule).distance);
            }
        }
    }
    best
}

fn bench_ssa(c: &mut Criterion) {
    let mut sc = SsaScenario::new();
    let mut g = c.benchmark_group("ssa");
    let mut i = 0usize;
    g.bench_function("project_7caps_x_wrist_forearm_x_1plus3", |b| {
        b.iter(|| {
            let (q, u, hs) = sc.inputs(i);
            i += 1;
            black_box(sc.ssa.project(&q, &u, &hs, 0.008))
        })
    });
    let model = sc.model.clone();
    let mut k = 0usize;
    g.bench_function("baseline_fk_and_distances_only", |b| {
        b.iter(|| {
            let (q, _, hs) = sc.inputs(k);
            k += 1;
            black_box(geometry_pass(&model, &q, &hs))
        })
    });
    g.finish();

    // Capsule pair: parry's segment–segment routine vs parry's generic convex path.
    let mut g = c.benchmark_group("capsule_pair");
    let c1 = Capsule {
        a: Vector3::new(0.1, 0.2, 0.3),
        b: Vector3::new(0.5, 0.1, 0.4),
        radius: 0.05,
    };
    let c2 = Capsule {
        a: Vector3::new(0.4, -0.3, 0.2),
        b: Vector3::new(0.6, 0.3, 0.5),
        radius: 0.08,
    };
    g.bench_function("segment_segment", |b| {
        b.iter(|| black_box(capsule_capsule(black_box(&c1), black_box(&c2)).distance))
    });
    let to = |v: Vector3<f64>| glamx::DVec3::from(v);
    let p1 = parry3d_f64::shape::Capsule::new(to(c1.a), to(c1.b), c1.radius);
    let p2 = parry3d_f64::shape::Capsule::new(to(c2.a), to(c2.b), c2.radius);
    let id = parry3d_f64::math::Pose::IDENTITY;
    g.bench_function("generic_convex_distance", |b| {
        b.iter(|| {
            black_box(parry3d_f64::query::distance(
                &id,
                black_box(&p1),
                &id,
                black_box(&p2),
            ))
        })
    });
    g.finish();

    // p99 and allocations per cycle: a custom loop of 20 000 cycles (160 s of control).
    let n = 20_000;
    let mut times = Vec::with_capacity(n);
    let mut base = Vec::with_capacity(n);
    let (mut active, mut intervened, mut fallback, mut qp_cycles, mut qp_iters) =
        (0usize, 0usize, 0usize, 0usize, 0u64);
    let (mut as_cycles, mut as_steps) = (0usize, 0u64);
    for i in 0..2_000 {
        let (q, u, hs) = sc.inputs(i);
        black_box(sc.ssa.project(&q, &u, &hs, 0.008));
    }
    let allocs_before = ALLOCS.load(Ordering::Relaxed);
    for i in 0..n {
        let (q, u, hs) = sc.inputs(i);
        let t0 = Instant::now();
        let out = sc.ssa.project(&q, &u, &hs, 0.008);
        times.push(t0.elapsed());
        black_box(&out);
        active += usize::from(out.active > 0);
        intervened += usize::from(out.intervened);
        fallback += usize::from(out.fallback);
        qp_cycles += usize::from(out.qp_iterations > 0);
        qp_iters += u64::from(out.qp_iterations);
        as_cycles += usize::from(out.active_set_steps > 0);
        as_steps += u64::from(out.active_set_steps);
    }
    let allocs = ALLOCS.load(Ordering::Relaxed) - allocs_before;
    for i in 0..n {
        let (q, _, hs) = sc.inputs(i);
        let t0 = Instant::now();
        black_box(geometry_pass(&sc.model, &q, &hs));
        base.push(t0.elapsed());
    }
    times.sort();
    base.sort();
    let (med, p99) = (percentile(&times, 0.5), percentile(&times, 0.99));
    println!(
        "SSA_CYCLE n={n} median_us={:.2} p99_us={:.2} max_us={:.2} baseline_median_us={:.2} \
         baseline_p99_us={:.2} ratio_median={:.1} cycles_with_rows={:.1}% intervened={:.1}% \
         fallback={:.1}% active_set_cycles={:.1}% active_set_steps_per_call={:.1} \
         clarabel_cycles={:.2}% ({qp_cycles} of {n}) clarabel_iterations_per_call={:.1} \
         allocations_per_cycle={:.4}",
        med.as_secs_f64() * 1e6,
        p99.as_secs_f64() * 1e6,
        times[n - 1].as_secs_f64() * 1e6,
        percentile(&base, 0.5).as_secs_f64() * 1e6,
        percentile(&base, 0.99).as_secs_f64() * 1e6,
        med.as_secs_f64() / percentile(&base, 0.5).as_secs_f64(),
        100.0 * active as f64 / n as f64,
        100.0 * intervened as f64 / n as f64,
        100.0 * fallback as f64 / n as f64,
        100.0 * as_cycles as f64 / n as f64,
        as_steps as f64 / as_cycles.max(1) as f64,
        100.0 * qp_cycles as f64 / n as f64,
        qp_iters as f64 / qp_cycles.max(1) as f64,
        allocs as f64 / n as f64,
    );
}

/// The CFS benchmark problem: Disk → RAM across the shared zone, a static human (wrist +
/// forearm, 1 + 3 samples with growing margins) on the straight line, over a table slab.
struct CfsCase {
    model: RobotModel,
    obstacles: Vec<BoxObstacle>,
    q0: JointVector,
    goal: JointVector,
    occupancy: Vec<(f64, HumanState)>,
}

impl CfsCase {
    fn new() -> Self {
        let model = model();
        let cell = Workcell::experiment(&model).unwrap();
        let (q0, goal) = (cell.task.disk.q, cell.task.ram.q);
        let (fl, off) = model.flange();
        let mid = q0 + (goal - q0) * 0.5;
        let wrist = model
            .frame_pose(&model.fk(&mid), fl, &off)
            .translation
            .vector;
        let occupancy = humans(wrist, Vector3::zeros())
            .iter()
            .map(|h| (h.time_ahead, *h))
            .collect();
        // A table slab wide enough that its top face is always the closest feature, so the
        // SLSQP script can use the exact plane distance.
        let mut table = BoxObstacle::new("table", [0.0, 0.0, -0.025], [20.0, 20.0, 0.05]);
        table.ignore_links = 1;
        Self {
            model,
            obstacles: vec![table],
            q0,
            goal,
            occupancy,
        }
    }

    fn params(h: usize) -> CfsParams {
        CfsParams {
            horizon: h,
            dt: 4.0 / h as f64,
            ..CfsParams::default()
        }
    }
}

fn bench_cfs(c: &mut Criterion) {
    let case = CfsCase::new();
    let mut g = c.benchmark_group("cfs");
    g.sample_size(10);
    let mut summary = Vec::new();
    for h in [30usize, 50] {
        let params = CfsCase::params(h);
        let mut planner = CfsPlanner::new(&case.model, &case.obstacles, params.clone()).unwrap();
        let qd0 = JointVector::zeros();
        let out = planner.plan(0.0, &case.q0, &qd0, &case.goal, &case.occupancy);
        g.bench_function(format!("replan_h{h}"), |b| {
            b.iter(|| {
                planner.reset();
                black_box(planner.plan(0.0, &case.q0, &qd0, &case.goal, &case.occupancy))
            })
        });
        // Own timing for the comparison (criterion's estimate is printed above).
        let mut times: Vec<f64> = (0..15)
            .map(|_| {
                planner.reset();
                let t0 = Instant::now();
                black_box(planner.plan(0.0, &case.q0, &qd0, &case.goal, &case.occupancy));
                t0.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        // Warm replans, as in the running cell: 0.2 s later along the plan in force, the human
        // 5 cm further, the previous plan as the first iterate.
        let moved: Vec<(f64, HumanState)> = case
            .occupancy
            .iter()
            .map(|(t, h)| {
                let mut h = *h;
                h.wrist += Vector3::new(0.05, 0.0, 0.0);
                h.elbow = h.elbow.map(|e| e + Vector3::new(0.05, 0.0, 0.0));
                (t + 0.2, h)
            })
            .collect();
        let mut warm: Vec<(f64, usize, usize)> = (0..15)
            .map(|_| {
                planner.reset();
                let first = planner.plan(0.0, &case.q0, &qd0, &case.goal, &case.occupancy);
                let (q, qd) = first.plan.sample(0.2);
                let t0 = Instant::now();
                let o = black_box(planner.plan(0.2, &q, &qd, &case.goal, &moved));
                (t0.elapsed().as_secs_f64(), o.iterations, o.qp_solves)
            })
            .collect();
        warm.sort_by(|a, b| a.0.total_cmp(&b.0));
        println!(
            "CFS_REPLAN_WARM h={h} median_ms={:.2} iterations={} qp_solves={}",
            warm[warm.len() / 2].0 * 1e3,
            warm[warm.len() / 2].1,
            warm[warm.len() / 2].2
        );
        // Baseline in the same run: the same planner with every row in every QP.
        let mut full = CfsPlanner::new(&case.model, &case.obstacles, params.clone()).unwrap();
        full.set_row_pruning(false);
        let mut full_times: Vec<(f64, serocs_control::cfs::PlanOutcome)> = (0..7)
            .map(|_| {
                full.reset();
                let t0 = Instant::now();
                let o = black_box(full.plan(0.0, &case.q0, &qd0, &case.goal, &case.occupancy));
                (t0.elapsed().as_secs_f64(), o)
            })
            .collect();
        full_times.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (full_median, full_out) = full_times[full_times.len() / 2];
        let x: Vec<f64> = out.plan.points()[1..]
            .iter()
            .flat_map(|q| q.iter().copied().collect::<Vec<_>>())
            .collect();
        println!(
            "CFS_REPLAN h={h} median_ms={:.2} iterations={} qp_solves={} source={:?} cost={:.6} \
             min_human_m={:.4} full_qp_median_ms={:.2} full_qp_iterations={} full_qp_cost={:.6} \
             full_over_pruned={:.1}x",
            median * 1e3,
            out.iterations,
            out.qp_solves,
            out.source,
            out.plan.cost,
            out.plan.min_human_distance,
            full_median * 1e3,
            full_out.iterations,
            full_out.plan.cost,
            full_median / median,
        );
        summary.push((h, params, planner, out, x, median));
    }
    g.finish();
    compare_with_slsqp(&case, &summary);
}

/// A human part as the script reads it: axis ends and radius.
type Part = ([f64; 3], [f64; 3], f64);

type Summary = (
    usize,
    CfsParams,
    CfsPlanner,
    serocs_control::cfs::PlanOutcome,
    Vec<f64>,
    f64,
);

fn compare_with_slsqp(case: &CfsCase, summary: &[Summary]) {
    let python = std::env::var("SEROCS_NLP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.peers/nlp/bin/python")
        });
    if !python.exists() {
        println!(
            "SLSQP comparison skipped: {} not found (see docs/performance.md)",
            python.display()
        );
        return;
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/slsqp_compare.py");
    let lim = case.model.limits();
    let radii = CfsParams::default().radii;
    for (h, params, planner, out, cfs_x, cfs_median) in summary {
        let human_parts: Vec<Vec<Part>> = (0..*h)
            .map(|s| {
                let tau = (s + 1) as f64 * params.dt;
                let hs = case
                    .occupancy
                    .iter()
                    .rev()
                    .find(|(t, _)| *t <= tau)
                    .unwrap_or(&case.occupancy[0])
                    .1;
                hs.body(&radii)
                    .parts()
                    .iter()
                    .flatten()
                    .map(|p| (p.capsule.a.into(), p.capsule.b.into(), p.capsule.radius))
                    .collect()
            })
            .collect();
        let x0 = planner.straight_line(&case.q0, &case.goal);
        let spec = serde_json::json!({
            "urdf": urdf_path(),
            "horizon": h,
            "dt": params.dt,
            "weights": {"goal": params.w_goal, "terminal": params.w_terminal, "vel": params.w_vel, "acc": params.w_acc},
            "q0": case.q0.as_slice(), "qd0": vec![0.0; 6], "goal": case.goal.as_slice(),
            "lower": lim.lower.as_slice(), "upper": lim.upper.as_slice(),
            "velocity": lim.velocity.as_slice(), "velocity_scale": params.velocity_scale,
            "human_parts": human_parts,
            "human_clearance": (0..*h).map(|s| planner.human_clearance_at(s)).collect::<Vec<_>>(),
            "table_top": 0.0,
            "static_clearance": params.static_clearance,
            "x0": x0,
            "cfs_x": cfs_x,
            "repeats": 1,
        });
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("cfs_h{h}.json"));
        std::fs::write(&path, spec.to_string()).unwrap();
        let res = std::process::Command::new(&python)
            .arg(&script)
            .arg(&path)
            .output()
            .unwrap();
        if !res.status.success() {
            println!(
                "SLSQP h={h} failed: {}",
                String::from_utf8_lossy(&res.stderr)
            );
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&res.stdout).unwrap();
        let t = v["slsqp_time_s"].as_f64().unwrap();
        println!(
            "CFS_VS_SLSQP h={h} cfs_ms={:.2} cfs_iterations={} cfs_cost={:.6} cfs_cost_python={:.6} \
             cfs_violation_python={:.2e} slsqp_ms={:.1} slsqp_iterations={} slsqp_cost={:.6} \
             slsqp_violation={:.2e} slsqp_success={} speedup={:.1}x ({})",
            cfs_median * 1e3,
            out.iterations,
            out.plan.cost,
            v["cfs_cost_python"].as_f64().unwrap(),
            v["cfs_max_violation_python"].as_f64().unwrap(),
            t * 1e3,
            v["slsqp_iterations"],
            v["slsqp_cost"].as_f64().unwrap(),
            v["slsqp_max_violation"].as_f64().unwrap(),
            v["slsqp_success"],
            t / cfs_median,
            v["slsqp_message"].as_str().unwrap_or(""),
        );
    }
}

criterion_group!(benches, bench_ssa, bench_cfs);
criterion_main!(benches);
