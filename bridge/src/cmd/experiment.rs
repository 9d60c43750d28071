//! `serocs experiment`: the closed-loop study of §IV in simulation — every predictor and the
//! no-prediction baseline drive the same SERoCS robot next to the same simulated humans, 4
//! motions × 20 trials each (400 trials), scored with the metrics of §IV-E. Writes the Table II
//! counterpart, the Fig. 5 score map and a Fig. 4 counterpart to `docs/results/`.
//!
//! `--sweep` instead varies one parameter at a time (λ1, the horizon M, the control rate, the
//! sensing noise) over a smaller set of trials, and plots safety and efficiency against it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serocs_bridge::report::markdown;
use serocs_bridge::report::plot::{self, BandSeries, Labels, ScatterSeries};
use serocs_control::cell::CellConfig;
use serocs_control::data::synthetic::{
    MOTION_NAMES, MOTIONS, MotionPath, SubjectParams, paper_split,
};
use serocs_control::metrics::MeanVar;
use serocs_control::params::{CountRange, Range};
use serocs_control::predict::{PredictConfig, PredictorKind, TrainedModels, train};
use serocs_control::robot::RobotModel;
use serocs_control::sim::HumanMotion;
use serocs_control::sim::recorded::RecordedHuman;
use serocs_control::study::{
    Reference, StudyConfig, TrialResult, TrialSpec, reference_run, run_trial,
};
use serocs_control::workcell::Workcell;

use super::arg;
use super::train::progress_bar;

/// Arguments of `serocs experiment`. Every number is range-checked while parsing (exit 2).
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Trials per motion and condition (the paper: 20), in [1, 1000].
    #[arg(long, default_value_t = 20, value_parser = arg::count::<u32>(TRIALS))]
    trials: u32,
    /// Length of a trial, seconds, in (1, 3600].
    #[arg(long, default_value_t = 16.0, allow_negative_numbers = true,
          value_parser = arg::real(TRIAL_S))]
    duration: f64,
    /// Control loop rate, Hz (the paper's system ran at about 20 Hz), in [1, 1000].
    #[arg(long, default_value_t = 125.0, allow_negative_numbers = true,
          value_parser = arg::real(serocs_bridge::config::CONTROL_HZ))]
    rate_hz: f64,
    /// Per-axis tracker noise (standard deviation), metres, in [0, 1].
    #[arg(long, default_value_t = 0.015, allow_negative_numbers = true,
          value_parser = arg::real(NOISE_M))]
    noise: f64,
    /// Tracker latency, seconds, in [0, 1].
    #[arg(long, default_value_t = 0.06, allow_negative_numbers = true,
          value_parser = arg::real(LATENCY_S))]
    latency: f64,
    /// Base seed of the trials (every trial's own seed is derived from it and recorded).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Cell preset: `product` (uncertainty margins on) or `paper` (the paper's recipe: no
    /// uncertainty margin).
    #[arg(long, default_value = "product")]
    preset: String,
    /// A model file from `serocs train`; without it the models are trained on the shipped
    /// synthetic training set first.
    #[arg(long)]
    model: Option<PathBuf>,
    /// URDF of the arm.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Where to write the report (figures go beside it).
    #[arg(long, default_value = "docs/results/experiment.md")]
    out: PathBuf,
    /// Recorded humans instead of the synthetic ones: a CSV file in the documented format, or a
    /// human_assembly directory. Each trajectory is one trial per condition, placed into the
    /// robot frame by the documented transform (`control::sim::recorded`).
    #[arg(long)]
    recorded: Option<PathBuf>,
    /// Frame rate assumed for human_assembly recordings (undocumented upstream), Hz, in
    /// (0, 1000].
    #[arg(long, default_value_t = serocs_control::data::human_assembly::DEFAULT_FRAME_RATE_HZ,
          allow_negative_numbers = true, value_parser = arg::real(arg::DATA_RATE_HZ))]
    frame_rate: f64,
    /// Run the parameter sweep instead of the study.
    #[arg(long)]
    sweep: bool,
    /// Trials per motion in each sweep point, in [1, 1000].
    #[arg(long, default_value_t = 3, value_parser = arg::count::<u32>(TRIALS))]
    sweep_trials: u32,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

/// Allowed trials per motion: 1000 per motion is already 20 000 trials over the five
/// conditions.
const TRIALS: CountRange = CountRange::new(1, 1000);
/// Allowed trial lengths, s: a trial must outlast the tracker's start-up (the cell first needs
/// N samples), and an hour is far beyond the task's 16 s.
const TRIAL_S: Range = arg::open_closed(1.0, 3600.0);
/// Allowed per-axis tracker noise, m (the Kinect model: 0.015): a standard deviation beyond
/// 1 m is no longer a tracker.
const NOISE_M: Range = arg::closed(0.0, 1.0);
/// Allowed tracker latency, s (the Kinect model: 0.06): beyond 1 s the 0.15 s prediction
/// horizon only predicts the past.
const LATENCY_S: Range = arg::closed(0.0, 1.0);

/// The URDF shipped with the workspace.
pub(crate) fn default_urdf() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../control/urdf/lrmate200id7l.urdf"
    ))
}

/// Models from a file, or trained on the shipped synthetic set with a progress bar.
pub(crate) fn models(
    path: Option<&Path>,
    cfg: &PredictConfig,
    quiet: bool,
) -> anyhow::Result<TrainedModels> {
    if let Some(p) = path {
        return TrainedModels::load(p)
            .with_context(|| format!("loading models from {}", p.display()));
    }
    let (train_set, _) = paper_split(1.0 / cfg.sample_period);
    let mut progress = progress_bar("training", quiet);
    Ok(train(&train_set, cfg, &mut progress)?)
}

/// Seeds of trial `trial` of `motion`: the human's and the sensor's. The same for every
/// condition, so the predictors face identical humans and identical noise.
fn seeds(base: u64, motion: u32, trial: u32) -> (u64, u64) {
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

struct Setup {
    model: RobotModel,
    workcell: Workcell,
    models: TrainedModels,
    /// Recorded humans (one trial each), or `None` for the synthetic subjects.
    recorded: Option<Vec<RecordedHuman>>,
}

/// Loads recorded humans: a directory is a human_assembly set (camera optical frame), a file
/// a CSV trajectory set (already z-up). Returns the humans and a line for the report.
fn load_recorded(path: &Path, frame_rate: f64) -> anyhow::Result<(Vec<RecordedHuman>, String)> {
    let loaded = serocs_bridge::human_feed::load_recording(
        path,
        frame_rate,
        serocs_bridge::human_feed::PlacementKind::Auto,
        serocs_control::data::synthetic::REST,
    )?;
    Ok((loaded.humans, format!("Humans: {}.", loaded.description)))
}

fn study_config(args: &Args, cell: CellConfig) -> StudyConfig {
    let mut cfg = StudyConfig::new(cell);
    cfg.duration = args.duration;
    cfg.cell.period = 1.0 / args.rate_hz;
    cfg.sensor.noise_std = args.noise;
    cfg.sensor.latency = args.latency;
    cfg
}

fn cell_preset(name: &str) -> anyhow::Result<CellConfig> {
    match name {
        "product" => Ok(CellConfig::default()),
        "paper" => Ok(CellConfig {
            uncertainty_sigmas: 0.0,
            ..CellConfig::default()
        }),
        other => anyhow::bail!("--preset: unknown preset `{other}` (known: product, paper)"),
    }
}

fn bar(n: u64, label: &str, quiet: bool) -> ProgressBar {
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
fn run_all(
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
struct Summary {
    kind: PredictorKind,
    safety: MeanVar,
    efficiency: MeanVar,
    prediction: MeanVar,
    min_distance: MeanVar,
    below: MeanVar,
    intervention: MeanVar,
    replans: MeanVar,
    completed: usize,
    completion: MeanVar,
    trials: usize,
}

fn summarise(results: &[TrialResult], kind: PredictorKind) -> Summary {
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
        intervention: of(&|r| Some(r.metrics.intervention_rate)),
        replans: of(&|r| Some(r.replans as f64)),
        completed: mine.iter().filter(|r| r.completion_time.is_some()).count(),
        completion: of(&|r| r.completion_time),
        trials: mine.len(),
    }
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.trials > 0, "--trials must be at least 1");
    anyhow::ensure!(
        args.rate_hz > 0.0,
        "--rate-hz must be > 0, got {}",
        args.rate_hz
    );
    anyhow::ensure!(
        args.duration > 1.0,
        "--duration must be > 1 s, got {}",
        args.duration
    );
    let urdf = args.urdf.clone().unwrap_or_else(default_urdf);
    let model =
        RobotModel::from_urdf_path(&urdf).with_context(|| format!("loading {}", urdf.display()))?;
    let workcell = Workcell::experiment(&model)?;
    let cell = cell_preset(&args.preset)?;
    let models = models(args.model.as_deref(), &cell.predict, args.quiet)?;
    let (recorded, humans_line) = match &args.recorded {
        Some(p) => {
            let (h, line) = load_recorded(p, args.frame_rate)?;
            (Some(h), Some(line))
        }
        None => (None, None),
    };
    let setup = Setup {
        model,
        workcell,
        models,
        recorded,
    };
    if args.sweep {
        return sweep(&args, &setup, cell);
    }
    let cfg = study_config(&args, cell);
    let started = Instant::now();
    let reference = reference_run(&setup.model, &setup.workcell, &setup.models, &cfg)?;
    let total = PredictorKind::ALL.len() as u64 * u64::from(MOTIONS) * u64::from(args.trials); // set exactly in run_all
    let pb = bar(total, "study", args.quiet);
    let results = run_all(
        &setup,
        &cfg,
        &reference,
        &PredictorKind::ALL,
        args.trials,
        args.seed,
        &pb,
    )?;
    pb.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let summaries: Vec<Summary> = PredictorKind::ALL
        .iter()
        .map(|&k| summarise(&results, k))
        .collect();
    print_table(&summaries);
    eprintln!(
        "{} trials in {wall:.1} s on {} threads ({:.1} trials/s)",
        results.len(),
        rayon::current_num_threads(),
        results.len() as f64 / wall
    );
    write_report(
        &args,
        &cfg,
        &reference,
        &results,
        &summaries,
        wall,
        humans_line.as_deref(),
    )?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn print_table(s: &[Summary]) {
    println!(
        "{:<16} {:>12} {:>10} {:>12} {:>10} {:>12}",
        "condition", "safety mean", "safety var", "effic. mean", "effic. var", "pred. error"
    );
    for x in s {
        println!(
            "{:<16} {:>12.4} {:>10.4} {:>12.4} {:>10.4} {:>12.4}",
            x.kind.paper_name(),
            x.safety.mean,
            x.safety.variance,
            x.efficiency.mean,
            x.efficiency.variance,
            x.prediction.mean
        );
    }
}

fn f4(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "–".into()
    }
}

/// Welch's t statistic of the difference of two means (a > b when positive).
fn welch_t(a: &MeanVar, b: &MeanVar) -> f64 {
    let se = (a.variance / a.n as f64 + b.variance / b.n as f64).sqrt();
    if se > 0.0 {
        (a.mean - b.mean) / se
    } else {
        f64::NAN
    }
}

/// Spearman rank correlation of two equally long samples (no tie correction: values are
/// continuous means).
fn spearman(x: &[f64], y: &[f64]) -> f64 {
    fn ranks(v: &[f64]) -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        for (rank, &i) in idx.iter().enumerate() {
            r[i] = rank as f64;
        }
        r
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let n = x.len() as f64;
    let d2: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - b).powi(2)).sum();
    1.0 - 6.0 * d2 / (n * (n * n - 1.0))
}

fn command_line(args: &Args) -> String {
    let mut c = format!(
        "cargo run --release -- experiment --trials {} --duration {} --rate-hz {} --noise {} --latency {} --seed {} --preset {}",
        args.trials, args.duration, args.rate_hz, args.noise, args.latency, args.seed, args.preset
    );
    if let Some(m) = &args.model {
        let _ = write!(c, " --model {}", m.display());
    }
    if let Some(r) = &args.recorded {
        let _ = write!(
            c,
            " --recorded {} --frame-rate {}",
            r.display(),
            args.frame_rate
        );
    }
    if args.out != Path::new("docs/results/experiment.md") {
        let _ = write!(c, " --out {}", args.out.display());
    }
    c
}

fn write_report(
    args: &Args,
    cfg: &StudyConfig,
    reference: &Reference,
    results: &[TrialResult],
    summaries: &[Summary],
    wall: f64,
    humans_line: Option<&str>,
) -> anyhow::Result<()> {
    let dir = args.out.parent().unwrap_or(Path::new(".")).to_path_buf();
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let stem = args
        .out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("experiment")
        .to_string();
    let fig5 = dir.join(format!("{stem}-fig5-score-map.svg"));
    let fig4 = dir.join(format!("{stem}-fig4-prediction-error.svg"));
    let fig_safety = dir.join(format!("{stem}-safety-per-trial.svg"));

    // Fig. 5: safety vs efficiency per trial, a colour per condition.
    let series: Vec<ScatterSeries> = PredictorKind::ALL
        .iter()
        .map(|&k| ScatterSeries {
            label: k.paper_name().to_string(),
            points: results
                .iter()
                .filter(|r| r.spec.predictor == k)
                .map(|r| (r.metrics.safety, r.metrics.efficiency.unwrap_or(f64::NAN)))
                .collect(),
        })
        .collect();
    plot::scatter_svg(
        &fig5,
        &Labels {
            title: "Safety and efficiency per trial (Fig. 5 counterpart)".into(),
            x: "safety (eq. 11), m".into(),
            y: "efficiency (eq. 12)".into(),
        },
        &series,
    )?;

    // Fig. 4: per-trial prediction error ± 1 std, trials ordered by motion.
    let ordered = |k: PredictorKind| {
        let mut v: Vec<&TrialResult> = results.iter().filter(|r| r.spec.predictor == k).collect();
        v.sort_by_key(|r| (r.spec.motion, r.spec.trial));
        v
    };
    let predictors: Vec<PredictorKind> = PredictorKind::ALL
        .into_iter()
        .filter(|k| *k != PredictorKind::NoPrediction)
        .collect();
    let bands: Vec<BandSeries> = predictors
        .iter()
        .map(|&k| {
            let v = ordered(k);
            BandSeries {
                label: k.paper_name().to_string(),
                mean: v
                    .iter()
                    .map(|r| r.metrics.prediction_error.unwrap_or(f64::NAN))
                    .collect(),
                std: v
                    .iter()
                    .map(|r| r.metrics.prediction_error_std.unwrap_or(0.0))
                    .collect(),
            }
        })
        .collect();
    let classes: Vec<u32> = ordered(predictors[0])
        .iter()
        .map(|r| r.spec.motion)
        .collect();
    let spans = plot::spans_of(&classes, |c| {
        MOTION_NAMES
            .get(c as usize)
            .map_or_else(|| format!("class {c}"), |n| n.to_string())
    });
    plot::error_band_svg(
        &fig4,
        &Labels {
            title: "Closed-loop prediction error per trial (Fig. 4 counterpart)".into(),
            x: "trial (grouped by motion)".into(),
            y: "mean prediction error over M steps, m".into(),
        },
        &bands,
        &spans,
    )?;
    // Safety per trial for every condition, same layout.
    let safety: Vec<BandSeries> = PredictorKind::ALL
        .iter()
        .map(|&k| {
            let v = ordered(k);
            BandSeries {
                label: k.paper_name().to_string(),
                mean: v.iter().map(|r| r.metrics.safety).collect(),
                std: vec![0.0; v.len()],
            }
        })
        .collect();
    plot::error_band_svg(
        &fig_safety,
        &Labels {
            title: "Safety per trial".into(),
            x: "trial (grouped by motion)".into(),
            y: "safety (eq. 11), m".into(),
        },
        &safety,
        &spans,
    )?;

    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Closed-loop study (Table II and Fig. 5 counterparts)\n"
    );
    let robot = "Every predictor and the no-prediction baseline drive the same SERoCS robot (CFS \
                 long-term planner + SSA safety controller, FANUC LR Mate 200iD/7L URDF, the shared \
                 joint motion model of the simulated controller)";
    match humans_line {
        None => {
            let _ = writeln!(
                md,
                "{robot} next to the same simulated humans: {} motions × {} trials per condition, {} \
                 trials in all. The humans are the held-out synthetic subjects 101–104 (never seen \
                 in training) performing the four predefined right-wrist motions; each trial has \
                 its own human seed and sensor seed, identical across conditions.\n",
                MOTIONS,
                args.trials,
                results.len()
            );
        }
        Some(line) => {
            let _ = writeln!(
                md,
                "{robot} next to the same recorded humans, {} trials in all. {line} Each trial has \
                 its own sensor seed, identical across conditions; the per-motion figures group \
                 trials by the recording's class label.\n",
                results.len()
            );
        }
    }
    let _ = writeln!(
        md,
        "Command (from the repository root, release build):\n\n```bash\n{}\n```\n",
        command_line(args)
    );
    let _ = writeln!(
        md,
        "Set-up: control loop {:.0} Hz, tracker {:.0} Hz with σ = {:.3} m per axis and {:.0} ms latency, \
         controller state every {:.0} ms, trial length {:.1} s, preset `{}` (uncertainty margin {} σ), \
         d_min = {:.2} m, CFS horizon {} × {:.2} s, replan below {:.2} m. Human-free reference: \
         D_RT = {:.4} m, first pass of the fetching task done at {}.\n",
        1.0 / cfg.cell.period,
        cfg.sensor.rate_hz,
        cfg.sensor.noise_std,
        cfg.sensor.latency * 1e3,
        cfg.state_period * 1e3,
        cfg.duration,
        args.preset,
        cfg.cell.uncertainty_sigmas,
        cfg.cell.ssa.d_min,
        cfg.cell.cfs.horizon,
        cfg.cell.cfs.dt,
        cfg.cell.replan_distance,
        reference.d_rt,
        reference
            .result
            .completion_time
            .map(|t| format!("{t:.2} s"))
            .unwrap_or("— (not within the trial)".into()),
    );
    let _ = writeln!(
        md,
        "Wall time of the study: {wall:.1} s on {} threads.\n",
        rayon::current_num_threads()
    );

    let _ = writeln!(md, "## Table II counterpart\n");
    let _ = writeln!(
        md,
        "Mean and (sample) variance over the {} trials of each condition.\n",
        summaries[0].trials
    );
    let rows: Vec<Vec<String>> = summaries
        .iter()
        .map(|s| {
            vec![
                s.kind.paper_name().to_string(),
                f4(s.safety.mean),
                f4(s.safety.variance),
                f4(s.efficiency.mean),
                f4(s.efficiency.variance),
            ]
        })
        .collect();
    md.push_str(&markdown::table(
        &[
            "condition",
            "safety mean (m)",
            "safety variance (m²)",
            "efficiency mean",
            "efficiency variance",
        ],
        &rows,
    ));
    let _ = writeln!(md, "\n## Further metrics\n");
    let rows: Vec<Vec<String>> = summaries
        .iter()
        .map(|s| {
            vec![
                s.kind.paper_name().to_string(),
                format!(
                    "{} ± {}",
                    f4(s.prediction.mean),
                    f4(s.prediction.variance.sqrt())
                ),
                f4(s.min_distance.mean),
                format!("{:.2} %", 100.0 * s.below.mean),
                format!("{:.1} %", 100.0 * s.intervention.mean),
                format!("{:.1}", s.replans.mean),
                format!("{}/{}", s.completed, s.trials),
                if s.completed > 0 {
                    format!("{:.2}", s.completion.mean)
                } else {
                    "–".into()
                },
            ]
        })
        .collect();
    md.push_str(&markdown::table(
        &[
            "condition",
            "prediction error (m, mean ± std over trials)",
            "min distance (m, mean of trial minima)",
            "time below d_min",
            "SSA intervention rate",
            "replans per trial",
            "trials that completed the task",
            "completion time (s)",
        ],
        &rows,
    ));
    let _ = writeln!(
        md,
        "\nThe no-prediction baseline predicts \"the wrist stays where it was last seen\"; its \
         prediction error is what that assumption costs.\n"
    );

    let _ = writeln!(md, "## Figures\n");
    for (title, path) in [
        ("Fig. 5 counterpart: safety vs efficiency per trial", &fig5),
        (
            "Fig. 4 counterpart: per-trial closed-loop prediction error (±1 std over the trial)",
            &fig4,
        ),
        ("Safety per trial", &fig_safety),
    ] {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let _ = writeln!(md, "**{title}**\n\n![{title}]({name})\n");
    }

    // Hypotheses, against what was measured.
    let none = &summaries[0];
    debug_assert_eq!(none.kind, PredictorKind::NoPrediction);
    let _ = writeln!(md, "## Hypotheses 2 and 3 against the measurements\n");
    let _ = writeln!(
        md,
        "**Hypothesis 2 (prediction improves safety).** Safety of each predictor against the \
         no-prediction baseline (Welch's t of the difference of means; |t| > 2 is roughly \
         significant at 5 %):\n"
    );
    let mut h2_holds = 0;
    for s in &summaries[1..] {
        let t = welch_t(&s.safety, &none.safety);
        if t > 2.0 {
            h2_holds += 1;
        }
        let _ = writeln!(
            md,
            "- {}: {} m vs {} m (Δ = {:+.4} m, t = {:.2}); time below d_min {:.2} % vs {:.2} %.",
            s.kind.paper_name(),
            f4(s.safety.mean),
            f4(none.safety.mean),
            s.safety.mean - none.safety.mean,
            t,
            100.0 * s.below.mean,
            100.0 * none.below.mean
        );
    }
    let _ = writeln!(
        md,
        "\nVerdict: {} of 4 predictors are significantly safer than no prediction here. {}\n",
        h2_holds,
        if h2_holds == 4 {
            "Hypothesis 2 holds in this simulation."
        } else if h2_holds == 0 {
            "Hypothesis 2 does not hold in this simulation (see the discussion below)."
        } else {
            "Hypothesis 2 holds only in part in this simulation (see the discussion below)."
        }
    );
    let preds = &summaries[1..];
    let err: Vec<f64> = preds.iter().map(|s| s.prediction.mean).collect();
    let eff: Vec<f64> = preds.iter().map(|s| s.efficiency.mean).collect();
    let rho = spearman(&err, &eff);
    let _ = writeln!(
        md,
        "**Hypothesis 3 (more accurate prediction, higher efficiency).** Across the four \
         predictors, Spearman's rank correlation between mean prediction error and mean \
         efficiency is ρ = {rho:.2} (Hypothesis 3 predicts a negative ρ; with four conditions only \
         ρ = −1 or −0.8 is meaningful). Efficiency per predictor: {}.\n",
        preds
            .iter()
            .map(|s| format!(
                "{} {} (error {})",
                s.kind.paper_name(),
                f4(s.efficiency.mean),
                f4(s.prediction.mean)
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        md,
        "Verdict: {}\n",
        if rho <= -0.8 {
            "Hypothesis 3 holds in this simulation."
        } else {
            "Hypothesis 3 does not hold in this simulation (see the discussion below)."
        }
    );
    if humans_line.is_some() {
        let _ = writeln!(
            md,
            "## Seeds\n\nBase seed {}; trial i of class c uses the sensor seed derived from (c, i) \
             as for the synthetic study (`seeds` in bridge/src/cmd/experiment.rs).",
            args.seed
        );
        std::fs::write(&args.out, md).with_context(|| format!("writing {}", args.out.display()))?;
        return Ok(());
    }
    let _ = writeln!(md, "## Seeds\n");
    let _ = writeln!(
        md,
        "Base seed {}. Trial (motion m, trial i) uses the human seed and sensor seed below, \
         identical for every condition; the human subject is 101 + (i / 5) mod 4.\n",
        args.seed
    );
    let mut rows = Vec::new();
    for motion in 0..MOTIONS {
        for trial in 0..args.trials {
            let (h, s) = seeds(args.seed, motion, trial);
            rows.push(vec![
                MOTION_NAMES[motion as usize].to_string(),
                trial.to_string(),
                format!("{h:#018x}"),
                format!("{s:#018x}"),
            ]);
        }
    }
    md.push_str(&markdown::table(
        &["motion", "trial", "human seed", "sensor seed"],
        &rows,
    ));
    std::fs::write(&args.out, md).with_context(|| format!("writing {}", args.out.display()))?;
    Ok(())
}

/// One sweep: a named parameter and its values, each applied to a copy of the base config.
struct Sweep {
    name: &'static str,
    unit: &'static str,
    values: Vec<f64>,
}

fn sweep(args: &Args, setup: &Setup, cell: CellConfig) -> anyhow::Result<()> {
    let sweeps = [
        Sweep {
            name: "lambda1",
            unit: "",
            values: vec![0.95, 0.98, 0.99, 0.998, 1.0],
        },
        Sweep {
            name: "horizon M",
            unit: "steps",
            values: vec![1.0, 3.0, 5.0, 8.0],
        },
        Sweep {
            name: "control rate",
            unit: "Hz",
            values: vec![20.0, 50.0, 125.0, 250.0],
        },
        Sweep {
            name: "sensing noise",
            unit: "m",
            values: vec![0.0, 0.01, 0.015, 0.03, 0.05],
        },
    ];
    let conditions = [PredictorKind::NoPrediction, PredictorKind::SemiAdaptive];
    let started = Instant::now();
    let mut md = String::new();
    let _ = writeln!(md, "# Parameter sweep of the closed-loop study\n");
    let _ = writeln!(
        md,
        "Each point runs {} trials per motion ({} per condition) of the semi-adaptable network \
         and of the no-prediction baseline, one parameter changed from the study's defaults.\n\n\
         Command:\n\n```bash\ncargo run --release -- experiment --sweep --sweep-trials {} --duration {} --seed {} --preset {}\n```\n",
        args.sweep_trials,
        MOTIONS * args.sweep_trials,
        args.sweep_trials,
        args.duration,
        args.seed,
        args.preset
    );
    let dir = args.out.parent().unwrap_or(Path::new(".")).to_path_buf();
    std::fs::create_dir_all(&dir)?;
    for sw in &sweeps {
        let mut rows = Vec::new();
        let mut safety: Vec<(PredictorKind, Vec<(f64, f64)>)> =
            conditions.iter().map(|&k| (k, Vec::new())).collect();
        let mut efficiency = safety.clone();
        for &v in &sw.values {
            let mut c = cell.clone();
            let mut a = StudyArgs::from(args);
            let mut retrain = false;
            match sw.name {
                "lambda1" => c.predict.nn_rls.lambda1 = v,
                "horizon M" => {
                    c.predict.future = v as usize;
                    retrain = true;
                }
                "control rate" => a.rate_hz = v,
                "sensing noise" => a.noise = v,
                _ => unreachable!(),
            }
            let models = if retrain {
                models(None, &c.predict, true)?
            } else {
                setup.models.clone()
            };
            let local = Setup {
                model: setup.model.clone(),
                workcell: setup.workcell.clone(),
                models,
                recorded: setup.recorded.clone(),
            };
            let mut cfg = StudyConfig::new(c);
            cfg.duration = args.duration;
            cfg.cell.period = 1.0 / a.rate_hz;
            cfg.sensor.noise_std = a.noise;
            cfg.sensor.latency = args.latency;
            let reference = reference_run(&local.model, &local.workcell, &local.models, &cfg)?;
            let pb = bar(
                conditions.len() as u64 * u64::from(MOTIONS) * u64::from(args.sweep_trials),
                &format!("{} {v}", sw.name),
                args.quiet,
            );
            let results = run_all(
                &local,
                &cfg,
                &reference,
                &conditions,
                args.sweep_trials,
                args.seed,
                &pb,
            )?;
            pb.finish_and_clear();
            for (i, &k) in conditions.iter().enumerate() {
                let s = summarise(&results, k);
                safety[i].1.push((v, s.safety.mean));
                efficiency[i].1.push((v, s.efficiency.mean));
                rows.push(vec![
                    format!("{v}"),
                    k.paper_name().to_string(),
                    f4(s.safety.mean),
                    f4(s.efficiency.mean),
                    f4(s.prediction.mean),
                    format!("{:.2} %", 100.0 * s.below.mean),
                ]);
            }
        }
        let slug = sw.name.replace(' ', "-");
        let stem = args
            .out
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("experiment");
        let fig = dir.join(format!("{stem}-sweep-{slug}.svg"));
        let mut series = Vec::new();
        for (k, pts) in &safety {
            series.push(ScatterSeries {
                label: format!("safety, {}", k.paper_name()),
                points: pts.clone(),
            });
        }
        for (k, pts) in &efficiency {
            series.push(ScatterSeries {
                label: format!("efficiency, {}", k.paper_name()),
                points: pts.clone(),
            });
        }
        plot::line_svg(
            &fig,
            &Labels {
                title: format!("Safety and efficiency vs {}", sw.name),
                x: if sw.unit.is_empty() {
                    sw.name.to_string()
                } else {
                    format!("{} ({})", sw.name, sw.unit)
                },
                y: "safety (m) / efficiency".into(),
            },
            &series,
        )?;
        let _ = writeln!(md, "## {}\n", sw.name);
        md.push_str(&markdown::table(
            &[
                sw.name,
                "condition",
                "safety (m)",
                "efficiency",
                "prediction error (m)",
                "time below d_min",
            ],
            &rows,
        ));
        let name = fig.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let _ = writeln!(md, "\n![{}]({name})\n", sw.name);
    }
    let _ = writeln!(
        md,
        "Wall time of the sweep: {:.1} s.",
        started.elapsed().as_secs_f64()
    );
    let out = dir.join(format!(
        "{}-sweep.md",
        args.out
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("experiment")
    ));
    std::fs::write(&out, md).with_context(|| format!("writing {}", out.display()))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// The per-point overrides of a sweep.
struct StudyArgs {
    rate_hz: f64,
    noise: f64,
}

impl From<&Args> for StudyArgs {
    fn from(a: &Args) -> Self {
        Self {
            rate_hz: a.rate_hz,
            noise: a.noise,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_perfect_orders() {
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 30.0, 40.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn welch_t_hand_case() {
        let a = MeanVar {
            mean: 1.0,
            variance: 0.5,
            n: 50,
        };
        let b = MeanVar {
            mean: 0.8,
            variance: 0.5,
            n: 50,
        };
        assert!((welch_t(&a, &b) - 0.2 / (0.02f64).sqrt()).abs() < 1e-12);
    }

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
