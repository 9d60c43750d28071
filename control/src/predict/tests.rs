//! Tests of the online predictors against hand-checked cases and oracles.

// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::*;
use crate::data::{Sample, Trajectory};
use nalgebra::{DMatrix, Vector3};

fn cfg() -> PredictConfig {
    PredictConfig::paper()
}

/// Weights of the constant-velocity extrapolator `p(k+i) = p(k) + i·(p(k) − p(k−1))` on the
/// paper's regressor `[p(k-2); p(k-1); p(k); a]` (oracle written by hand).
fn constant_velocity() -> DMatrix<f64> {
    let mut w = DMatrix::zeros(9, 10);
    for i in 0..3 {
        let step = (i + 1) as f64;
        for ax in 0..3 {
            w[(3 * i + ax, 6 + ax)] = 1.0 + step; // p(k)
            w[(3 * i + ax, 3 + ax)] = -step; // p(k-1)
        }
    }
    w
}

fn models_with(linear: DMatrix<f64>, nn: Mlp) -> TrainedModels {
    TrainedModels {
        config: cfg(),
        normaliser: Normaliser::identity(10, 9),
        linear: LinearModel { weights: linear },
        nn,
        provenance: Provenance {
            sources: vec!["hand".into()],
            subjects: vec![],
            trajectories: 0,
            windows: 0,
        },
    }
}

fn line(k: usize) -> Vector3<f64> {
    Vector3::new(0.5 + 0.01 * k as f64, -0.2 + 0.02 * k as f64, 0.3)
}

#[test]
fn no_prediction_repeats_the_filtered_position() {
    let m = models_with(DMatrix::zeros(9, 10), Mlp::init(10, 40, 9, 1));
    let mut p = OnlinePredictor::new(PredictorKind::NoPrediction, &m, &cfg()).unwrap();
    assert_eq!(
        p.observe(0.0, Vector3::new(1.0, 1.0, 1.0), 0),
        ObserveOutcome::Filling { reset: false }
    );
    p.observe(0.05, Vector3::new(2.0, 1.0, 1.0), 0);
    assert!(p.prediction().is_none());
    assert!(matches!(
        p.observe(0.10, Vector3::new(2.0, 1.0, 1.0), 0),
        ObserveOutcome::Predicted { adapted: false }
    ));
    // p_s = 0.6·2 + 0.4·2 = 2 in x.
    let pr = p.prediction().unwrap();
    assert_eq!(pr.horizon, 3);
    for q in pr.points() {
        assert_eq!(*q, Vector3::new(2.0, 1.0, 1.0));
    }
    assert!(!pr.has_uncertainty);
}

#[test]
fn linear_model_hand_checked_extrapolation() {
    let m = models_with(constant_velocity(), Mlp::init(10, 40, 9, 1));
    let mut p = OnlinePredictor::new(PredictorKind::LinearSgd, &m, &cfg()).unwrap();
    for k in 0..5 {
        p.observe(0.05 * k as f64, line(k), 0);
    }
    // Filtered ramp: p_s(k) = 0.6 line(k-1) + 0.4 line(k) = line(k) − 0.6·v, v = (0.01, 0.02, 0).
    let v = Vector3::new(0.01, 0.02, 0.0);
    let pr = p.prediction().unwrap();
    for i in 0..3 {
        let expect = line(4 + i + 1) - v * 0.6;
        assert!(
            (pr.points[i] - expect).norm() < 1e-12,
            "step {i}: {:?} vs {expect:?}",
            pr.points[i]
        );
    }
    assert_eq!(p.counters().adaptations, 0);
}

#[test]
fn network_hand_checked_forward_through_the_predictor() {
    // U: one active neuron = x of the newest position (input 6) ; second neuron always 0.
    let mut u = DMatrix::zeros(2, 11);
    u[(0, 6)] = 1.0;
    u[(1, 10)] = -1.0;
    // W: every output = 2·h0 + 0.1 (bias column 2).
    let mut w = DMatrix::zeros(9, 3);
    for r in 0..9 {
        w[(r, 0)] = 2.0;
        w[(r, 2)] = 0.1;
    }
    let m = models_with(DMatrix::zeros(9, 10), Mlp { u, w });
    let mut c = cfg();
    c.hidden = 2;
    let mut mm = m.clone();
    mm.config.hidden = 2;
    let mut p = OnlinePredictor::new(PredictorKind::NeuralNet, &mm, &c).unwrap();
    for k in 0..3 {
        p.observe(0.05 * k as f64, Vector3::new(1.0, 0.0, 0.0), 0);
    }
    let pr = p.prediction().unwrap();
    assert!((pr.points[0] - Vector3::new(2.1, 2.1, 2.1)).norm() < 1e-12);
}

#[test]
fn adaptive_linear_learns_constant_velocity_from_a_wrong_start() {
    let m = models_with(DMatrix::zeros(9, 10), Mlp::init(10, 40, 9, 1));
    let mut p = OnlinePredictor::new(PredictorKind::LinearRls, &m, &cfg()).unwrap();
    // A non-degenerate path (the regressor must excite every direction): a helix.
    let path = |k: usize| {
        let s = k as f64 * 0.15;
        Vector3::new(0.7 + 0.1 * s.cos(), 0.1 * s.sin(), 0.3 + 0.01 * k as f64)
    };
    let mut oracle = RlsPaa::new(
        DMatrix::zeros(9, 10),
        0.998,
        1.0,
        1000.0,
        WindupGuard::DEFAULT,
    );
    let mut hist: Vec<Vector3<f64>> = Vec::new();
    let mut f = PreFilter::new();
    for k in 0..200 {
        let out = p.observe(0.05 * k as f64, path(k), 1);
        hist.push(f.push(path(k)));
        if k >= 5 {
            // Oracle: the pair (x*(k−3), x(k−2..=k)) from the filtered history, fed to RlsPaa.
            let mut x = Vec::new();
            for j in (k - 5)..=(k - 3) {
                x.extend_from_slice(hist[j].as_slice());
            }
            x.push(1.0);
            let mut y = Vec::new();
            for j in (k - 2)..=k {
                y.extend_from_slice(hist[j].as_slice());
            }
            oracle.update(&x, &y);
            assert_eq!(out, ObserveOutcome::Predicted { adapted: true });
        }
    }
    assert_eq!(p.counters().adaptations, 195);
    // Same model as the oracle filter: prediction = W x*(k).
    let mut x = Vec::new();
    for h in &hist[197..200] {
        x.extend_from_slice(h.as_slice());
    }
    x.push(1.0);
    let mut y = [0.0; 9];
    oracle.predict(&x, &mut y);
    let pr = *p.prediction().unwrap();
    for i in 0..3 {
        assert!((pr.points[i] - Vector3::new(y[3 * i], y[3 * i + 1], y[3 * i + 2])).norm() < 1e-12);
    }
    // And it predicts the smooth path well (oracle: the true filtered future).
    let mut f2 = PreFilter::new();
    let truth: Vec<_> = (0..203).map(|k| f2.push(path(k))).collect();
    let err = prediction_error(&pr, &truth[200..203]).unwrap();
    assert!(err < 0.002, "error {err}");
    assert!(pr.has_uncertainty && pr.std_dev[0] > 0.0 && pr.std_dev[0] < 0.01);
}

#[test]
fn semi_adaptive_equals_rls_on_the_hidden_features() {
    let net = Mlp::init(10, 40, 9, 4);
    let m = models_with(DMatrix::zeros(9, 10), net.clone());
    let mut p = OnlinePredictor::new(PredictorKind::SemiAdaptive, &m, &cfg()).unwrap();
    let mut oracle = RlsPaa::new(net.w.clone(), 0.998, 1.0, 1000.0, WindupGuard::DEFAULT);
    let mut f = PreFilter::new();
    let mut hist = Vec::new();
    let mut h = vec![0.0; 41];
    for k in 0..60 {
        let raw = line(k) + Vector3::new(0.0, 0.0, 0.02 * (k as f64 * 0.3).sin());
        p.observe(0.05 * k as f64, raw, 2);
        hist.push(f.push(raw));
        if k >= 5 {
            let mut x: Vec<f64> = hist[k - 5..=k - 3]
                .iter()
                .flat_map(|v| v.iter().copied())
                .collect();
            x.push(2.0);
            let y: Vec<f64> = hist[k - 2..=k]
                .iter()
                .flat_map(|v| v.iter().copied())
                .collect();
            net.features(&x, &mut h);
            oracle.update(&h, &y);
        }
    }
    let mut x: Vec<f64> = hist[57..60]
        .iter()
        .flat_map(|v| v.iter().copied())
        .collect();
    x.push(2.0);
    net.features(&x, &mut h);
    let mut y = [0.0; 9];
    oracle.predict(&h, &mut y);
    let pr = p.prediction().unwrap();
    assert!((pr.points[2] - Vector3::new(y[6], y[7], y[8])).norm() < 1e-12);
    assert!(pr.has_uncertainty);
}

#[test]
fn bad_samples_are_dropped_without_touching_the_model() {
    let m = models_with(DMatrix::zeros(9, 10), Mlp::init(10, 40, 9, 1));
    let mut p = OnlinePredictor::new(PredictorKind::LinearRls, &m, &cfg()).unwrap();
    for k in 0..10 {
        p.observe(0.05 * k as f64, line(k), 0);
    }
    let before = *p.prediction().unwrap();
    let c0 = p.counters();
    assert_eq!(
        p.observe(0.5, Vector3::new(f64::NAN, 0.0, 0.0), 0),
        ObserveOutcome::Rejected
    );
    assert_eq!(
        p.observe(0.5, Vector3::new(0.0, f64::INFINITY, 0.0), 0),
        ObserveOutcome::Rejected
    );
    assert_eq!(p.observe(f64::NAN, line(10), 0), ObserveOutcome::Rejected);
    assert_eq!(
        p.observe(0.45, line(10), 0),
        ObserveOutcome::Rejected,
        "time went backwards"
    );
    assert_eq!(
        p.observe(0.40, line(10), 0),
        ObserveOutcome::Rejected,
        "repeated time"
    );
    let c = p.counters();
    assert_eq!(c.rejected_non_finite, 3);
    assert_eq!(c.rejected_time, 2);
    assert_eq!(
        (c.adaptations, c.accepted, c.predictions),
        (c0.adaptations, c0.accepted, c0.predictions)
    );
    assert_eq!(*p.prediction().unwrap(), before);
    // The next good sample continues exactly as if the bad ones never came.
    let mut q = OnlinePredictor::new(PredictorKind::LinearRls, &m, &cfg()).unwrap();
    for k in 0..11 {
        q.observe(0.05 * k as f64, line(k), 0);
    }
    p.observe(0.5, line(10), 0);
    assert_eq!(p.prediction(), q.prediction());
}

#[test]
fn a_time_gap_restarts_the_window() {
    let m = models_with(constant_velocity(), Mlp::init(10, 40, 9, 1));
    let mut p = OnlinePredictor::new(PredictorKind::LinearSgd, &m, &cfg()).unwrap();
    for k in 0..5 {
        p.observe(0.05 * k as f64, line(k), 0);
    }
    assert!(p.prediction().is_some());
    // Three frames missed: 0.20 → 0.40 s.
    assert_eq!(
        p.observe(0.40, line(8), 0),
        ObserveOutcome::Filling { reset: true }
    );
    assert!(p.prediction().is_none());
    assert_eq!(p.counters().window_resets, 1);
    p.observe(0.45, line(9), 0);
    p.observe(0.50, line(10), 0);
    // The filter restarted at line(8) (passes through), so p_s = [line 8, line 9 − 0.6v, line 10 − 0.6v]:
    // the prediction uses only post-gap samples: 2 p_s(10) − ... checked against a fresh predictor.
    let mut fresh = OnlinePredictor::new(PredictorKind::LinearSgd, &m, &cfg()).unwrap();
    for k in 8..11 {
        fresh.observe(0.05 * k as f64, line(k), 0);
    }
    assert_eq!(
        p.prediction().unwrap().points,
        fresh.prediction().unwrap().points
    );
}

#[test]
fn reset_restores_the_offline_model() {
    let m = models_with(DMatrix::zeros(9, 10), Mlp::init(10, 40, 9, 1));
    let mut p = OnlinePredictor::new(PredictorKind::LinearRls, &m, &cfg()).unwrap();
    let mut fresh = OnlinePredictor::new(PredictorKind::LinearRls, &m, &cfg()).unwrap();
    for k in 0..30 {
        p.observe(0.05 * k as f64, line(k), 0);
    }
    p.reset();
    assert!(p.prediction().is_none() && p.filtered().is_none());
    for k in 0..4 {
        p.observe(0.05 * k as f64, line(k), 0);
        fresh.observe(0.05 * k as f64, line(k), 0);
    }
    assert_eq!(p.prediction(), fresh.prediction());
}

#[test]
fn config_and_kind_checks() {
    let m = models_with(DMatrix::zeros(9, 10), Mlp::init(10, 40, 9, 1));
    let mut c = cfg();
    c.future = MAX_HORIZON + 1;
    assert!(matches!(
        OnlinePredictor::new(PredictorKind::LinearSgd, &m, &c),
        Err(PredictError::Config(_))
    ));
    let mut c = cfg();
    c.future = 4;
    assert!(matches!(
        OnlinePredictor::new(PredictorKind::LinearSgd, &m, &c),
        Err(PredictError::Mismatch(_))
    ));
    for k in PredictorKind::ALL {
        assert_eq!(k.to_string().parse::<PredictorKind>().unwrap(), k);
    }
    assert!("rnn".parse::<PredictorKind>().is_err());
}

fn small_training_data() -> Vec<Trajectory> {
    let subj = crate::data::synthetic::SubjectParams::sample(1);
    (0..4)
        .map(|m| crate::data::synthetic::generate(m, &subj, "s", m, 7, 20.0))
        .collect()
}

#[test]
fn sgd_training_recovers_a_known_linear_map() {
    // Oracle: targets generated by a known θ from random regressors.
    use rand::{Rng, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let w_true = DMatrix::from_fn(9, 10, |_, _| r.random_range(-0.5..0.5));
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for _ in 0..400 {
        let x: Vec<f64> = (0..10).map(|_| r.random_range(-1.0..1.0)).collect();
        let y = &w_true * nalgebra::DVector::from_column_slice(&x);
        xs.extend(x);
        ys.extend(y.iter().copied());
    }
    let set = TrainingSet::from_rows(10, 9, xs, ys);
    let sgd = SgdConfig {
        learning_rate: 0.01,
        epochs: 100,
        batch_size: 1,
        seed: 3,
    };
    let mut losses = Vec::new();
    let lm = LinearModel::train(&set, &sgd, &mut |p| losses.push(p.loss)).unwrap();
    assert_eq!(losses.len(), 100);
    assert!((&lm.weights - &w_true).norm() / w_true.norm() < 1e-3);
}

#[test]
fn training_end_to_end_and_file_round_trip() {
    let data = small_training_data();
    let mut c = cfg();
    c.linear_sgd.epochs = 5;
    c.nn_sgd.epochs = 5;
    let mut seen = Vec::new();
    let models = train(&data, &c, &mut |p| seen.push((p.part, p.epoch, p.loss))).unwrap();
    assert_eq!(seen.len(), 10);
    let nn_losses: Vec<f64> = seen
        .iter()
        .filter(|s| s.0 == TrainPart::NeuralNet)
        .map(|s| s.2)
        .collect();
    assert!(
        nn_losses[4] < nn_losses[0],
        "network loss falls: {nn_losses:?}"
    );
    assert_eq!(models.provenance.trajectories, 4);
    assert!(models.provenance.windows > 300);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    models.save(&path).unwrap();
    let back = TrainedModels::load(&path).unwrap();
    assert_eq!(back, models);

    let text = std::fs::read_to_string(&path).unwrap();
    let other = text.replacen("\"version\": 1", "\"version\": 2", 1);
    assert!(matches!(
        TrainedModels::from_json(&other, "x"),
        Err(ModelFileError::Version { version: 2, .. })
    ));
    let other = text.replacen(MODEL_FILE_FORMAT, "something-else", 1);
    assert!(matches!(
        TrainedModels::from_json(&other, "x"),
        Err(ModelFileError::Version { .. })
    ));
    let other = text.replacen("\"hidden\": 40", "\"hidden\": 39", 2);
    assert!(matches!(
        TrainedModels::from_json(&other, "x"),
        Err(ModelFileError::Shape { .. })
    ));
    let other = text.replacen("\"rows\": 40", "\"rows\": 41", 1);
    let e = TrainedModels::from_json(&other, "x").unwrap_err();
    assert!(matches!(e, ModelFileError::Shape { .. }), "{e}");
    assert!(matches!(
        TrainedModels::from_json("{not json", "x"),
        Err(ModelFileError::Json { .. })
    ));
    assert!(matches!(
        TrainedModels::load(&dir.path().join("absent.json")),
        Err(ModelFileError::Io { .. })
    ));
}

#[test]
fn standardised_training_set_has_zero_mean_unit_variance() {
    let mut set = TrainingSet::from_trajectories(&small_training_data(), &cfg());
    let n = Normaliser::fit(&set, NormalisationMode::Standardise);
    set.normalise(&n);
    for j in 0..9 {
        let col: Vec<f64> = (0..set.len()).map(|i| set.input(i)[j]).collect();
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        let var = col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64;
        assert!(mean.abs() < 1e-9 && (var - 1.0).abs() < 1e-9);
    }
}

#[test]
fn training_windows_split_at_gaps_and_bad_samples() {
    let mk = |t: f64| Sample {
        t,
        wrist: Vector3::new(t, 0.0, 0.0),
        action: 0,
    };
    let mut samples: Vec<Sample> = (0..6).map(|k| mk(0.05 * k as f64)).collect();
    samples.extend((10..16).map(|k| mk(0.05 * k as f64))); // gap 0.25 → 0.50
    samples[8].wrist.y = f64::NAN; // splits the second run into 2 + 3
    let tr = Trajectory {
        samples,
        subject: "s".into(),
        trial: 0,
        motion: 0,
        source: "t".into(),
    };
    // First run: 6 samples → 6 − 6 + 1 = 1 window; second: runs of 2 and 3 → none.
    let set = TrainingSet::from_trajectories(&[tr], &cfg());
    assert_eq!(set.len(), 1);
    // x* = [p_s(0), p_s(1), p_s(2)], p_s(1) = 0.4·0.05 ; future starts at p_s(3) = 0.6·0.10 + 0.4·0.15.
    assert_eq!(set.input(0)[0], 0.0);
    assert!((set.input(0)[3] - 0.02).abs() < 1e-12);
    assert!((set.target(0)[0] - 0.12).abs() < 1e-12);
}

/// Affine least squares `y ≈ A x + b` on raw rows (the oracle of the standardised model, which
/// has no bias term but sees centred inputs and outputs).
fn affine_least_squares(set: &TrainingSet) -> DMatrix<f64> {
    let (n, n_in, n_out) = (set.len(), set.input_len(), set.output_len());
    let x = DMatrix::from_fn(
        n,
        n_in + 1,
        |i, j| {
            if j < n_in { set.input(i)[j] } else { 1.0 }
        },
    );
    let y = DMatrix::from_fn(n, n_out, |i, j| set.target(i)[j]);
    let sol = x.clone().svd(true, true).solve(&y, 1e-12).unwrap();
    sol.transpose() // n_out × (n_in + 1)
}

#[test]
fn the_standardised_linear_model_equals_least_squares() {
    // Regressors far from the origin with unequal spreads (as wrist positions in base_link
    // are), an action label, targets an affine map of them plus noise.
    use rand::{Rng, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let a_true = DMatrix::from_fn(9, 10, |_, _| r.random_range(-0.5..0.5));
    let b_true: Vec<f64> = (0..9).map(|_| r.random_range(0.2..0.8)).collect();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for _ in 0..300 {
        let mut x: Vec<f64> = (0..9)
            .map(|j| 0.6 + 0.1 * j as f64 + r.random_range(-0.05..0.05) * (1 + j % 3) as f64)
            .collect();
        x.push(f64::from(r.random_range(0..4u32)));
        let y = &a_true * nalgebra::DVector::from_column_slice(&x);
        xs.extend(&x);
        ys.extend(
            y.iter()
                .zip(&b_true)
                .map(|(v, b)| v + b + r.random_range(-1e-3..1e-3)),
        );
    }
    let raw = TrainingSet::from_rows(10, 9, xs, ys);
    let norm = Normaliser::fit(&raw, NormalisationMode::Standardise);
    let mut set = raw.clone();
    set.normalise(&norm);
    // Full-batch gradient descent on well-conditioned (standardised) features converges to
    // the least-squares solution.
    let sgd = SgdConfig {
        learning_rate: 0.2,
        epochs: 3000,
        batch_size: set.len(),
        seed: 1,
    };
    let lm = LinearModel::train(&set, &sgd, &mut |_| {}).unwrap();
    let ls = affine_least_squares(&raw);
    let mut worst: f64 = 0.0;
    for i in 0..raw.len() {
        let mut x = raw.input(i).to_vec();
        norm.apply(&mut x);
        let mut out = vec![0.0; 9];
        lm.predict(&x, &mut out);
        norm.restore_output(&mut out);
        for (k, o) in out.iter().enumerate() {
            let oracle: f64 =
                (0..10).map(|j| ls[(k, j)] * raw.input(i)[j]).sum::<f64>() + ls[(k, 10)];
            worst = worst.max((o - oracle).abs());
        }
    }
    assert!(
        worst < 1e-6,
        "standardised model vs least squares: {worst:e}"
    );
}

#[test]
fn standardisation_keeps_every_model_in_metres() {
    // Trained with and without standardisation, each model predicts the training motions
    // about equally well; inputs-only standardisation was 0.9 m off for the linear model.
    let data = small_training_data();
    let mean_error = |mode: NormalisationMode, kind: PredictorKind| {
        let mut c = cfg();
        c.normalisation = mode;
        c.linear_sgd.epochs = 20;
        c.nn_sgd.epochs = 20;
        let models = train(&data, &c, &mut |_| {}).unwrap();
        let mut p = OnlinePredictor::new(kind, &models, &c).unwrap();
        let (mut sum, mut n) = (0.0, 0);
        for tr in &data {
            p.reset();
            let s = &tr.samples;
            for (k, sample) in s.iter().enumerate() {
                p.observe(sample.t, sample.wrist, sample.action);
                if let (Some(pred), Some(next)) = (p.prediction(), s.get(k + 1)) {
                    sum += (pred.points[0] - next.wrist).norm();
                    n += 1;
                }
            }
        }
        sum / n as f64
    };
    for kind in [
        PredictorKind::NoPrediction,
        PredictorKind::LinearSgd,
        PredictorKind::LinearRls,
        PredictorKind::NeuralNet,
        PredictorKind::SemiAdaptive,
    ] {
        let plain = mean_error(NormalisationMode::None, kind);
        let standard = mean_error(NormalisationMode::Standardise, kind);
        assert!(
            standard < 0.05 && standard < 2.0 * plain + 0.005,
            "{kind}: standardised {standard:.4} m vs plain {plain:.4} m"
        );
        if kind == PredictorKind::NoPrediction {
            assert!(
                (standard - plain).abs() < 1e-12,
                "no prediction is untouched"
            );
        }
    }
}
