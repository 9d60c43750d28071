//! Per-step cost of the online predictors, and the reduced vs full-matrix RLS-PAA step.
//!
//! `cargo bench -p serocs-control --bench predict -- --warm-up-time 1 --measurement-time 3`

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use serocs_control::data::synthetic;
use serocs_control::predict::rls::{NaiveRls, RlsPaa, WindupGuard};
use serocs_control::predict::{
    Mlp, OnlinePredictor, PredictConfig, PredictorKind, TrainedModels, train,
};
use std::hint::black_box;

fn quick_models() -> TrainedModels {
    let subj = synthetic::SubjectParams::sample(1);
    let data: Vec<_> = (0..4)
        .map(|m| synthetic::generate(m, &subj, "b", m, 3, 20.0))
        .collect();
    let mut cfg = PredictConfig::paper();
    cfg.linear_sgd.epochs = 3;
    cfg.nn_sgd.epochs = 3;
    train(&data, &cfg, &mut |_| {}).expect("trains")
}

fn bench_steps(c: &mut Criterion) {
    let models = quick_models();
    let cfg = PredictConfig::paper();
    let path = synthetic::MotionPath::new(2, &synthetic::SubjectParams::sample(5), 2, 9);
    let samples = path.sample(20.0, 1);
    let mut g = c.benchmark_group("predict_step");
    for kind in PredictorKind::ALL {
        let mut p = OnlinePredictor::new(kind, &models, &cfg).expect("builds");
        let mut i = 0usize;
        let mut t = 0.0;
        g.bench_function(kind.name(), |b| {
            b.iter(|| {
                let s = &samples[i % samples.len()];
                i += 1;
                t += 0.05;
                black_box(p.observe(t, black_box(s.wrist), s.action))
            })
        });
    }
    g.finish();
}

fn bench_rls(c: &mut Criterion) {
    // The semi-adaptable network's last layer: m = 9 outputs, n = 41 features (40 ReLU + bias).
    let net = Mlp::init(10, 40, 9, 2);
    let mut h = vec![0.0; 41];
    let inputs: Vec<Vec<f64>> = (0..64)
        .map(|k| {
            let p = Vector3::new(0.7 + 0.01 * k as f64, -0.1, 0.3);
            let x: Vec<f64> = (0..3)
                .flat_map(|_| p.iter().copied())
                .chain([1.0])
                .collect();
            net.features(&x, &mut h);
            h.clone()
        })
        .collect();
    let y: Vec<f64> = (0..9).map(|i| 0.5 + 0.01 * i as f64).collect();
    let mut g = c.benchmark_group("semi_adaptive_rls_update_n41_m9");
    let mut fast = RlsPaa::new(net.w.clone(), 0.998, 1.0, 1000.0, WindupGuard::DEFAULT);
    let mut i = 0usize;
    g.bench_function("reduced_P_41x41", |b| {
        b.iter(|| {
            i += 1;
            black_box(fast.update(black_box(&inputs[i % 64]), black_box(&y))[0])
        })
    });
    let mut naive = NaiveRls::new(&net.w, 0.998, 1.0, 1000.0);
    g.bench_function("naive_F_369x369", |b| {
        b.iter(|| {
            i += 1;
            naive.update(black_box(&inputs[i % 64]), black_box(&y));
        })
    });
    g.finish();
}

criterion_group!(benches, bench_steps, bench_rls);
criterion_main!(benches);
