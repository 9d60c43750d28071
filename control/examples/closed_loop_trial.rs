//! One closed-loop trial per predictor on the synthetic human, printing the §IV-E metrics.
//!
//! ```text
//! cargo run --release -p serocs-control --example closed_loop_trial [motion] [trial]
//! ```

use std::time::Instant;

use serocs_control::cell::CellConfig;
use serocs_control::data::synthetic::{MotionPath, SubjectParams, paper_split};
use serocs_control::predict::{PredictConfig, PredictorKind, train};
use serocs_control::robot::RobotModel;
use serocs_control::study::{StudyConfig, TrialSpec, reference_run, run_trial};
use serocs_control::workcell::Workcell;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let motion: u32 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(0);
    let trial: u32 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(0);

    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/lrmate200id7l.urdf");
    let model = RobotModel::from_urdf_path(urdf)?;
    let workcell = Workcell::experiment(&model)?;
    let t0 = Instant::now();
    let (train_set, _) = paper_split(20.0);
    let models = train(&train_set, &PredictConfig::default(), &mut |_| {})?;
    println!("trained in {:.2} s", t0.elapsed().as_secs_f64());

    let cfg = StudyConfig::new(CellConfig::default());
    let reference = reference_run(&model, &workcell, &models, &cfg)?;
    println!(
        "human-free: D_RT {:.3} m, first cycle {:?} s, cycles {}",
        reference.d_rt, reference.result.completion_time, reference.result.task_cycles
    );
    let subject = SubjectParams::sample(101 + u64::from(trial / 5));
    let path = MotionPath::new(motion, &subject, 8, 1000 + u64::from(trial));
    for kind in PredictorKind::ALL {
        let t = Instant::now();
        let r = run_trial(
            TrialSpec {
                predictor: kind,
                motion,
                trial,
                seed: 7 + u64::from(trial),
            },
            &path,
            &model,
            &workcell,
            &models,
            &cfg,
            &reference,
        )?;
        let m = r.metrics;
        println!(
            "{:>14}: safety {:.3} m  efficiency {:.3}  pred err {:>6}  min {:.3} m  <dmin {:>5.1}%  interv {:>5.1}%  replans {:>3}  cycles {}  fallbacks {}  ({:.2} s)",
            kind.name(),
            m.safety,
            m.efficiency.unwrap_or(f64::NAN),
            m.prediction_error
                .map(|e| format!("{e:.3}"))
                .unwrap_or("-".into()),
            m.min_distance,
            100.0 * m.share_below_dmin,
            100.0 * m.intervention_rate,
            r.replans,
            r.task_cycles,
            r.fallbacks,
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
