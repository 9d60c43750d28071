//! Running the trials of the study: the per-trial seeds, the simulated humans and the parallel
//! run of every (condition, motion, trial), and the per-condition summary the report prints.

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serocs_control::data::synthetic::{MOTIONS, MotionPath, SubjectParams};
use serocs_control::metrics::MeanVar;
use serocs_control::predict::PredictorKind;
use serocs_control::sim::HumanMotion;
use serocs_control::study::{Reference, StudyConfig, TrialResult, TrialSpec, run_trial};

use super::Setup;

/// Seeds of trial `trial` of `motion`: the human's and the sensor's. The same for every
/// condition, so the predictors face identical humans and identical noise.
pub(super) fn seeds(base: u64, motion: u32, trial: u32) -> (u64, u64) {
    let k = base
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add(u64::from(motion) * 1_000 + u64::from(trial));
    (k ^ 0x4855_4d41_4e00_0000, k ^ 0x5345_4e53_4f52_0000)
}

/// The simulated human of a trial: held-out subjects 101–104 (never seen in training), five
/// trials each, like the test split of the prediction study.
fn human_of(motion: u32, trial: u32, base: u64, duration: f64) -> MotionPath {
    let subject = SubjectParams::sample(101 + u64::from(trial / 5) % 4);
    let (h, _) = seeds(base, motion, trial);
    // Enough repetitions to cover the trial.
    let mut reps = 1;
    loop {
        let p = MotionPath::new(motion, &subject, reps, h);
        if p.duration() >= duration || reps >= 64 {
            return p;
        }
        reps += 1;
    }
}

pub(super) fn bar(n: u64, label: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(n);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>12} [{bar:40}] {pos}/{len} trials {elapsed} eta {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_prefix(label.to_string());
    pb
}

/// Runs every (condition, motion, trial) in parallel.
pub(super) fn run_all(
    setup: &Setup,
    cfg: &StudyConfig,
    reference: &Reference,
    conditions: &[PredictorKind],
    trials: u32,
    base_seed: u64,
    pb: &ProgressBar,
) -> anyhow::Result<Vec<TrialResult>> {
    let specs: Vec<TrialSpec> = match &setup.recorded {
        Some(rec) => conditions
            .iter()
            .flat_map(|&predictor| {
                rec.iter().enumerate().map(move |(i, h)| TrialSpec {
                    predictor,
                    motion: h.action(0.0),
                    trial: i as u32,
                    seed: seeds(base_seed, h.action(0.0), i as u32).1,
                })
            })
            .collect(),
        None => conditions
            .iter()
            .flat_map(|&predictor| {
                (0..MOTIONS).flat_map(move |motion| {
                    (0..trials).map(move |trial| TrialSpec {
                        predictor,
                        motion,
                        trial,
                        seed: seeds(base_seed, motion, trial).1,
                    })
                })
            })
            .collect(),
    };
    pb.set_length(specs.len() as u64);
    let results: Result<Vec<_>, _> = specs
        .par_iter()
        .map(|spec| {
            let synthetic;
            let human: &dyn HumanMotion = match &setup.recorded {
                Some(rec) => &rec[spec.trial as usize],
                None => {
                    synthetic = human_of(spec.motion, spec.trial, base_seed, cfg.duration);
                    &synthetic
                }
            };
            let r = run_trial(
                *spec,
                human,
                &setup.model,
                &setup.workcell,
                &setup.models,
                cfg,
                reference,
            );
            pb.inc(1);
            r
        })
        .collect();
    Ok(results?)
}

/// Per-condition summary of the study.
pub(super) struct Summary {
    pub(super) kind: PredictorKind,
    pub(super) safety: MeanVar,
    pub(super) efficiency: MeanVar,
    pub(super) prediction: MeanVar,
    pub(super) min_distance: MeanVar,
    pub(super) below: MeanVar,
    /// Share of the trial's time in protective stop (fault `protective_stop`).
    pub(super) protective_stop: MeanVar,
    pub(super) intervention: MeanVar,
    pub(super) replans: MeanVar,
    pub(super) completed: usize,
    pub(super) completion: MeanVar,
    pub(super) trials: usize,
}

pub(super) fn summarise(results: &[TrialResult], kind: PredictorKind) -> Summary {
    let of = |f: &dyn Fn(&TrialResult) -> Option<f64>| {
        let v: Vec<f64> = results
            .iter()
            .filter(|r| r.spec.predictor == kind)
            .filter_map(f)
            .collect();
        MeanVar::of(&v)
    };
    let mine: Vec<&TrialResult> = results
        .iter()
        .filter(|r| r.spec.predictor == kind)
        .collect();
    Summary {
        kind,
        safety: of(&|r| Some(r.metrics.safety)),
        efficiency: of(&|r| r.metrics.efficiency),
        prediction: of(&|r| r.metrics.prediction_error),
        min_distance: of(&|r| Some(r.metrics.min_distance)),
        below: of(&|r| Some(r.metrics.share_below_dmin)),
        protective_stop: of(&|r| Some(r.metrics.share_protective_stop)),
        intervention: of(&|r| Some(r.metrics.intervention_rate)),
        replans: of(&|r| Some(r.replans as f64)),
        completed: mine.iter().filter(|r| r.completion_time.is_some()).count(),
        completion: of(&|r| r.completion_time),
        trials: mine.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_distinct_per_trial_and_stable() {
        let mut all = std::collections::HashSet::new();
        for m in 0..4 {
            for t in 0..20 {
                let (h, s) = seeds(1, m, t);
                assert!(all.insert(h) && all.insert(s));
            }
        }
        assert_eq!(seeds(1, 2, 3), seeds(1, 2, 3));
    }
}
