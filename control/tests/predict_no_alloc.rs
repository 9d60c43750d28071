//! The online step (observe → adapt → predict) of every predictor does not allocate: a counting
//! global allocator wraps the system one for this test binary.

mod counting_alloc;

use serocs_control::data::synthetic;
use serocs_control::predict::{OnlinePredictor, PredictConfig, PredictorKind, train};

#[test]
fn observe_does_not_allocate() {
    let subj = synthetic::SubjectParams::sample(2);
    let data: Vec<_> = (0..4)
        .map(|m| synthetic::generate(m, &subj, "s", m, 1, 20.0))
        .collect();
    let mut cfg = PredictConfig::paper();
    cfg.linear_sgd.epochs = 2;
    cfg.nn_sgd.epochs = 2;
    let models = train(&data, &cfg, &mut |_| {}).unwrap();
    let samples = &data[2].samples;
    for kind in PredictorKind::ALL {
        let mut p = OnlinePredictor::new(kind, &models, &cfg).unwrap();
        let ((), allocs) = counting_alloc::allocations_in(|| {
            for (i, s) in samples.iter().enumerate() {
                // include a bad sample and a gap: the rejection and reset paths must not allocate either
                let t = if i > 50 { s.t + 1.0 } else { s.t };
                p.observe(t, s.wrist, s.action);
                if i == 20 {
                    p.observe(t, nalgebra::Vector3::new(f64::NAN, 0.0, 0.0), 0);
                }
            }
        });
        let c = p.counters();
        assert!(
            c.predictions > 100 && c.window_resets == 1 && c.rejected_non_finite == 1,
            "{c:?}"
        );
        assert_eq!(allocs, 0, "{kind} allocated in observe");
    }
}
