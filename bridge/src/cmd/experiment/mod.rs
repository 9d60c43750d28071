//! `serocs experiment`: the closed-loop study of §IV in simulation — every predictor and the
//! no-prediction baseline drive the same SERoCS robot next to the same simulated humans, 4
//! motions × 20 trials each (400 trials), scored with the metrics of §IV-E. Writes the Table II
//! counterpart, the Fig. 5 score map and a Fig. 4 counterpart to `docs/results/`.
//!
//! `--sweep` instead varies one parameter at a time (λ1, the horizon M, the control rate, the
//! sensing noise) over a smaller set of trials, and plots safety and efficiency against it.

mod report;
mod study;
mod sweep;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serocs_bridge::assets::{self, ModelSource, RobotAsset};
use serocs_control::cell::CellConfig;
use serocs_control::data::synthetic::MOTIONS;
use serocs_control::params::{CountRange, Range};
use serocs_control::predict::{PredictConfig, PredictorKind, TrainedModels};
use serocs_control::robot::RobotModel;
use serocs_control::sim::recorded::RecordedHuman;
use serocs_control::study::{Reference, StudyConfig, TrialResult, reference_run};
use serocs_control::workcell::Workcell;

use super::arg;
use super::train::progress_bar;
use report::{print_table, write_report};
use study::{Summary, bar, run_all, summarise};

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
    /// A model file from `serocs train`; without it the shipped pre-trained model, or for
    /// other training settings (a sweep's horizon M) a training on the shipped synthetic set.
    #[arg(long)]
    model: Option<PathBuf>,
    /// URDF of the arm (default: the LR Mate 200iD/7L compiled into the binary).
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
    /// Also run every condition "as `serocs run`" — the FANUC client's link (state latency,
    /// acknowledgement pacing, one-slot mailbox) and replans on a planner thread taking
    /// `--solve-time` — and report it beside the ideal study (default on; `--as-run false`
    /// skips it).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    as_run: bool,
    /// Modelled solve time of a CFS replan on the planner thread, s (docs/performance.md:
    /// 10.4 ms median at H = 30 under load), in [0, 1].
    #[arg(long, default_value_t = 0.0104, allow_negative_numbers = true,
          value_parser = arg::real(SOLVE_TIME_S))]
    solve_time: f64,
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
/// Allowed modelled replan solve times, s: beyond 1 s a plan would be older than most of the
/// human's motions.
const SOLVE_TIME_S: Range = arg::closed(0.0, 1.0);

/// One study's outcome: its human-free reference, every trial, the summaries, the wall time.
struct StudyOutcome {
    reference: Reference,
    results: Vec<TrialResult>,
    summaries: Vec<Summary>,
    wall: f64,
}

/// Runs every condition of a study under `cfg` (reference run included), with a progress bar.
fn study(
    args: &Args,
    setup: &Setup,
    cfg: &StudyConfig,
    label: &str,
) -> anyhow::Result<StudyOutcome> {
    let started = Instant::now();
    let reference = reference_run(&setup.model, &setup.workcell, &setup.models, cfg)?;
    let total = PredictorKind::ALL.len() as u64 * u64::from(MOTIONS) * u64::from(args.trials);
    let pb = bar(total, label, args.quiet);
    let results = run_all(
        setup,
        cfg,
        &reference,
        &PredictorKind::ALL,
        args.trials,
        args.seed,
        &pb,
    )?;
    pb.finish_and_clear();
    let summaries = PredictorKind::ALL
        .iter()
        .map(|&k| summarise(&results, k))
        .collect();
    Ok(StudyOutcome {
        reference,
        results,
        summaries,
        wall: started.elapsed().as_secs_f64(),
    })
}

/// Models from a file (`--model`); else the shipped pre-trained model when a training with
/// `cfg` would give exactly it (its training settings are the shipped model's: the study's
/// default, which then needs no 13–19 s training and gives the same numbers); else trained on
/// the shipped synthetic set with a progress bar (another horizon M in the sweep).
fn models(path: Option<&Path>, cfg: &PredictConfig, quiet: bool) -> anyhow::Result<TrainedModels> {
    if let Some(p) = path {
        return Ok(assets::load_models(
            ModelSource::File(p),
            "--model",
            cfg,
            &mut |_| {},
        )?);
    }
    let shipped = assets::shipped_models()?;
    if assets::training_differences(&shipped.config, cfg).is_empty() {
        return Ok(shipped);
    }
    Ok(assets::load_models(
        ModelSource::Train,
        "--model",
        cfg,
        &mut progress_bar("training", quiet),
    )?)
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

/// Runs the command.
pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let model = RobotAsset::load(args.urdf.as_deref().unwrap_or(Path::new("")), "--urdf")?.model;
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
        return sweep::sweep(&args, &setup, cell);
    }
    let cfg = study_config(&args, cell);
    let ideal = study(&args, &setup, &cfg, "study")?;
    print_table(&ideal.summaries);
    eprintln!(
        "{} trials in {:.1} s on {} threads ({:.1} trials/s)",
        ideal.results.len(),
        ideal.wall,
        rayon::current_num_threads(),
        ideal.results.len() as f64 / ideal.wall
    );
    let (reference, results, summaries, wall) =
        (ideal.reference, ideal.results, ideal.summaries, ideal.wall);
    // The same trials through the link and planner models of `serocs run`.
    let as_run = if args.as_run {
        let run = study(
            &args,
            &setup,
            &cfg.clone().as_run(args.solve_time),
            "as serocs run",
        )?;
        eprintln!("as serocs run ({:.1} s):", run.wall);
        print_table(&run.summaries);
        Some(report::AsRun {
            solve_time: args.solve_time,
            summaries: run.summaries,
            wall: run.wall,
        })
    } else {
        None
    };
    write_report(
        &args,
        &cfg,
        &reference,
        &results,
        &summaries,
        wall,
        humans_line.as_deref(),
        as_run.as_ref(),
    )?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
