//! `serocs predict-eval`: evaluates every predictor on held-out trials and writes the Table I /
//! Fig. 4 counterpart (docs/results/prediction.md + SVG figures).
//!
//! Data sets: the synthetic set (trained on 30 trajectories per motion by 6 subjects, tested on
//! 20 trials per motion, 80 in all, by 4 other subjects), and — when found — the real
//! human_assembly recordings with a subject-wise split in both directions. Custom CSV sets:
//! `--train-csv` (or `--models`) and `--test-csv`.

use super::train::{CommonArgs, load_spec, median_period, progress_bar};
use anyhow::{Context, bail};
use rayon::prelude::*;
use serocs_bridge::report::markdown::table;
use serocs_bridge::report::plot::{BandSeries, Labels, error_band_svg, spans_of};
use serocs_control::data::{self, Trajectory, human_assembly, synthetic};
use serocs_control::predict::{
    COVERAGE_K, Coverage, ErrorStats, PredictConfig, PredictorKind, TrainedModels, TrialResult,
    evaluate_set, train,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Environment variable naming the human_assembly directory.
const DATA_ENV: &str = "SEROCS_HUMAN_ASSEMBLY";

/// Arguments.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// human_assembly directory (else $SEROCS_HUMAN_ASSEMBLY, else `data/human_assembly` under
    /// the working directory, where the repository ships it; skipped if none exists).
    #[arg(long)]
    human_assembly: Option<PathBuf>,
    /// Skip the human_assembly set even if it is found.
    #[arg(long)]
    no_human_assembly: bool,
    /// Training CSV replacing the synthetic training split.
    #[arg(long)]
    train_csv: Option<PathBuf>,
    /// Test CSV replacing the synthetic test split.
    #[arg(long)]
    test_csv: Option<PathBuf>,
    /// Use this model file for the synthetic/CSV study instead of training.
    #[arg(long)]
    models: Option<PathBuf>,
    /// Markdown report to write (figures go next to it).
    #[arg(long, default_value = "docs/results/prediction.md")]
    out: PathBuf,
    /// Print the tables only; write no files.
    #[arg(long)]
    no_report: bool,
    #[command(flatten)]
    common: CommonArgs,
}

/// Test trajectories, their description, sample period and class naming.
type TestSet = (Vec<Trajectory>, String, f64, fn(u32) -> String);

/// One data set's results.
type KindResults = Vec<(PredictorKind, Vec<TrialResult>, ErrorStats)>;

struct Study {
    slug: String,
    title: String,
    train_desc: String,
    test_desc: String,
    class_name: fn(u32) -> String,
    results: KindResults,
}

fn motion_name(c: u32) -> String {
    format!(
        "{c} {}",
        synthetic::MOTION_NAMES
            .get(c as usize)
            .copied()
            .unwrap_or("?")
    )
}

fn task_name(c: u32) -> String {
    format!("Task{}", c + 1)
}

fn csv_class(c: u32) -> String {
    format!("a={c}")
}

fn evaluate_all(
    models: &TrainedModels,
    cfg: &PredictConfig,
    test: &[Trajectory],
) -> anyhow::Result<KindResults> {
    let mut test: Vec<Trajectory> = test.to_vec();
    test.sort_by(|a, b| (a.motion, &a.subject, a.trial).cmp(&(b.motion, &b.subject, b.trial)));
    PredictorKind::ALL
        .par_iter()
        .map(|&k| {
            let (trials, pooled) = evaluate_set(k, models, cfg, &test)?;
            Ok((k, trials, pooled))
        })
        .collect()
}

fn human_assembly_dir(args: &Args) -> Option<PathBuf> {
    if args.no_human_assembly {
        return None;
    }
    if let Some(d) = &args.human_assembly {
        return Some(d.clone());
    }
    if let Some(d) = std::env::var_os(DATA_ENV) {
        return Some(PathBuf::from(d));
    }
    // Relative to where serocs runs (the repository root, as documented), never to where it
    // was built: a copied or installed binary has no source tree.
    human_assembly::find_near(Path::new("."))
}

/// Runs the command.
pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut studies = Vec::new();
    let mut notes = Vec::new();

    // 1. Synthetic (or custom CSV) study.
    let (test, test_desc, period, class_name): TestSet = match &args.test_csv {
        Some(p) => {
            let d = data::csv::load(p)?;
            let period = median_period(&d).context("test CSV has no consecutive samples")?;
            (d, format!("CSV {}", p.display()), period, csv_class)
        }
        None => {
            let (_, test) = synthetic::paper_split(args.common.synthetic_rate);
            let desc = format!(
                "synthetic test split: 20 trials per motion (80), held-out subjects syn101–syn104, {} Hz",
                args.common.synthetic_rate
            );
            (test, desc, 1.0 / args.common.synthetic_rate, motion_name)
        }
    };
    let cfg = args.common.config(period)?;
    let (models, train_desc) = match (&args.models, &args.train_csv) {
        (Some(m), _) => {
            let models = TrainedModels::load(m)?;
            let desc = format!(
                "model file {} (trained on: {})",
                m.display(),
                models.provenance.sources.join("; ")
            );
            (models, desc)
        }
        (None, Some(p)) => {
            let d = data::csv::load(p)?;
            let models = train(&d, &cfg, &mut progress_bar("csv", args.common.quiet))?;
            (
                models,
                format!("CSV {} ({} trajectories)", p.display(), d.len()),
            )
        }
        (None, None) => {
            if args.test_csv.is_some() {
                bail!("--test-csv needs --train-csv or --models");
            }
            let (train_set, _, desc) = load_spec("synthetic", &args.common)?;
            (
                train(
                    &train_set,
                    &cfg,
                    &mut progress_bar("synthetic", args.common.quiet),
                )?,
                desc,
            )
        }
    };
    let (slug, title) = if args.test_csv.is_some() {
        ("csv", "CSV data set")
    } else {
        ("synthetic", "Synthetic four-motion set")
    };
    studies.push(Study {
        slug: slug.into(),
        title: title.into(),
        train_desc,
        test_desc,
        class_name,
        results: evaluate_all(&models, &cfg, &test)?,
    });

    // 2. human_assembly, subject-wise, both ways.
    match human_assembly_dir(&args) {
        Some(dir) if dir.is_dir() => {
            // Shown as given (relative to where serocs runs when found by default): a report
            // names no path of the machine that wrote it.
            let dir = dir.strip_prefix(".").map(Path::to_path_buf).unwrap_or(dir);
            let set = human_assembly::load(&dir, args.common.frame_rate)?;
            let cfg = args.common.config(1.0 / args.common.frame_rate)?;
            let mut subjects: Vec<String> = set.trajectories.iter().map(|t| t.subject.clone()).collect();
            subjects.sort();
            subjects.dedup();
            if subjects.len() < 2 {
                bail!("{}: a subject-wise split needs two subjects, found {subjects:?}", dir.display());
            }
            notes.push(format!(
                "human_assembly: {} ({} recordings, {} frames, {} frames with a missed right-wrist detection dropped; \
                 **frame rate {} Hz assumed** — the set does not document it; the metric is per step, so the rate \
                 only sets the time stamps and the gap test)",
                dir.display(),
                set.trajectories.len(),
                set.frames,
                set.missing_frames,
                args.common.frame_rate
            ));
            let pairs: Vec<(String, String)> =
                vec![(subjects[0].clone(), subjects[1].clone()), (subjects[1].clone(), subjects[0].clone())];
            let trained: Vec<anyhow::Result<Study>> = pairs
                .par_iter()
                .map(|(tr, te)| {
                    let train_set: Vec<Trajectory> = set.trajectories.iter().filter(|t| &t.subject == tr).cloned().collect();
                    let test_set: Vec<Trajectory> = set.trajectories.iter().filter(|t| &t.subject == te).cloned().collect();
                    let models = train(&train_set, &cfg, &mut progress_bar(&format!("{tr}→{te}"), args.common.quiet))?;
                    Ok(Study {
                        slug: format!("human_assembly_{}_to_{}", tr.to_lowercase(), te.to_lowercase()),
                        title: format!("human_assembly, train {tr} → test {te}"),
                        train_desc: format!("{} recordings of {tr} ({} windows)", train_set.len(), models.provenance.windows),
                        test_desc: format!("{} recordings of {te}, classes = assembly task", test_set.len()),
                        class_name: task_name,
                        results: evaluate_all(&models, &cfg, &test_set)?,
                    })
                })
                .collect();
            for s in trained {
                studies.push(s?);
            }
        }
        Some(dir) => notes.push(format!("human_assembly: {} does not exist — **real set skipped**", dir.display())),
        None => notes.push(format!(
            "human_assembly: not found (no --human-assembly, no ${DATA_ENV}, no ./data/human_assembly) — **real set skipped**"
        )),
    }
    let elapsed = started.elapsed().as_secs_f64();

    // Console tables.
    for s in &studies {
        println!(
            "\n{}\n  train: {}\n  test:  {}",
            s.title, s.train_desc, s.test_desc
        );
        print!("{}", results_table(s));
        if let Some(t) = coverage_table(s) {
            print!("  uncertainty coverage (true position within k·σ of the prediction):\n{t}");
        }
        for line in hypothesis(s) {
            println!("  {line}");
        }
    }
    for n in &notes {
        println!("{n}");
    }
    println!("({elapsed:.1} s)");
    if args.no_report {
        return Ok(());
    }
    write_report(&args, &cfg, &studies, &notes, elapsed)
}

fn stats_of(s: &Study, k: PredictorKind) -> &ErrorStats {
    &s.results
        .iter()
        .find(|r| r.0 == k)
        .expect("all kinds evaluated")
        .2
}

fn results_table(s: &Study) -> String {
    let rows: Vec<Vec<String>> = s
        .results
        .iter()
        .map(|(k, trials, st)| {
            vec![
                format!("`{k}`"),
                k.paper_name().to_string(),
                format!("{:.4}", st.mean()),
                format!("{:.6}", st.variance()),
                format!("{:.4}", st.std_dev()),
                format!("{}", st.count()),
                format!("{}", trials.len()),
            ]
        })
        .collect();
    table(
        &[
            "model",
            "paper name",
            "error mean (m)",
            "error variance (m²)",
            "std (m)",
            "predictions",
            "trials",
        ],
        &rows,
    )
}

/// Coverage per model that reports an uncertainty, or `None` when none does.
fn coverage_table(s: &Study) -> Option<String> {
    let rows: Vec<Vec<String>> = s
        .results
        .iter()
        .filter_map(|(k, trials, _)| {
            let mut c = Coverage::new();
            for t in trials {
                c.merge(&t.coverage);
            }
            (c.points > 0).then(|| {
                let mut row = vec![format!("`{k}`")];
                row.extend(
                    (0..COVERAGE_K.len()).map(|i| format!("{:.3}", c.fraction(i).unwrap_or(0.0))),
                );
                row.push(c.points.to_string());
                row
            })
        })
        .collect();
    (!rows.is_empty()).then(|| {
        table(
            &["model", "within 1σ", "within 2σ", "within 3σ", "points"],
            &rows,
        )
    })
}

fn verdict(holds: bool) -> &'static str {
    if holds { "holds" } else { "does NOT hold" }
}

fn hypothesis(s: &Study) -> Vec<String> {
    let m = |k| stats_of(s, k).mean();
    use PredictorKind::*;
    let adapt_lin = m(LinearRls) < m(LinearSgd);
    let adapt_nn = m(SemiAdaptive) < m(NeuralNet);
    let nl_off = m(NeuralNet) < m(LinearSgd);
    let nl_on = m(SemiAdaptive) < m(LinearRls);
    let best = PredictorKind::ALL
        .into_iter()
        .min_by(|a, b| m(*a).total_cmp(&m(*b)))
        .expect("non-empty");
    vec![
        format!(
            "H1a (online adaptation improves accuracy): {} — lr-rls {:.4} vs lr {:.4} m; semi-adaptive {:.4} vs nn {:.4} m",
            verdict(adapt_lin && adapt_nn),
            m(LinearRls),
            m(LinearSgd),
            m(SemiAdaptive),
            m(NeuralNet)
        ),
        format!(
            "H1b (nonlinear features improve accuracy): {} — nn {:.4} vs lr {:.4} m; semi-adaptive {:.4} vs lr-rls {:.4} m",
            verdict(nl_off && nl_on),
            m(NeuralNet),
            m(LinearSgd),
            m(SemiAdaptive),
            m(LinearRls)
        ),
        format!(
            "Best model: `{best}` ({:.4} m); no-prediction baseline {:.4} m",
            m(best),
            m(NoPrediction)
        ),
    ]
}

fn write_report(
    args: &Args,
    cfg: &PredictConfig,
    studies: &[Study],
    notes: &[String],
    elapsed: f64,
) -> anyhow::Result<()> {
    let dir = args
        .out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let command: Vec<String> = std::env::args().skip(1).collect();
    let mut md = String::new();
    md.push_str("# Prediction accuracy (Table I and Fig. 4 counterpart)\n\n");
    md.push_str("Generated by `serocs predict-eval`; do not edit by hand.\n\n");
    let _ = writeln!(
        md,
        "Command: `cargo run --release -- {}`\n",
        command.join(" ")
    );
    let _ = writeln!(
        md,
        "Metric (§IV-E): for each prediction `x̂(k+1|k)`, the mean over the M = {} future steps of the Euclidean \
         distance to the pre-filtered positions observed at k+1..k+M; mean and (population) variance over all \
         predictions of all test trials. Each test trial starts from the offline-trained models; the adaptive models \
         adapt within the trial. N = {}, M = {}, SGD lr {} × {} epochs (batch {}), RLS λ1 = {}, λ2 = {}, F0 = {}·I, \
         input normalisation {:?}. Wall time of the run: {elapsed:.1} s.\n",
        cfg.future,
        cfg.past,
        cfg.future,
        cfg.nn_sgd.learning_rate,
        cfg.nn_sgd.epochs,
        cfg.nn_sgd.batch_size,
        cfg.nn_rls.lambda1,
        cfg.nn_rls.lambda2,
        cfg.nn_rls.initial_gain,
        cfg.normalisation
    );
    for n in notes {
        let _ = writeln!(md, "- {n}");
    }
    md.push('\n');
    md.push_str("Paper (Table I, real Kinect data): RLS w NN 0.1209 m / 0.0002 m²; RLS w/o NN 0.1447 / 0.0032; NN 0.2304 / 0.0021; LTM 0.4678 / 0.0012.\n\n");
    md.push_str(
        "How to read: compare rankings, not magnitudes. Our errors are an order of magnitude below Table I: the synthetic \
         wrist follows smooth minimum-jerk reaches, and the human_assembly wrist moves about 4.5 mm per frame, so M = 3 \
         steps ahead it has moved only centimetres. The paper's 0.12–0.47 m suggest faster motion, a longer effective \
         horizon or a different error definition, which its text does not let us recover. Hypothesis 1 (online \
         adaptation improves accuracy; nonlinear models are more accurate) is judged per data set below as H1a and H1b, \
         from the mean errors.\n\n",
    );
    for s in studies {
        let _ = writeln!(md, "## {}\n", s.title);
        let _ = writeln!(md, "- train: {}\n- test: {}\n", s.train_desc, s.test_desc);
        md.push_str(&results_table(s));
        if let Some(t) = coverage_table(s) {
            md.push_str(
                "\nUncertainty coverage: the fraction of predicted points whose true position lies \
                 within k·σ of the prediction (σ is the model's own per-step estimate of the RMS \
                 error norm, the one the safety margin uses). Were the error an isotropic 3-D \
                 Gaussian, the fractions would be 0.61 / 0.99 / 1.00; lower values mean σ is \
                 optimistic:\n\n",
            );
            md.push_str(&t);
        }
        md.push('\n');
        for line in hypothesis(s) {
            let _ = writeln!(md, "- {line}");
        }
        let svg = format!("prediction_{}.svg", s.slug);
        let first = &s.results[0].1;
        let classes: Vec<u32> = first.iter().map(|t| t.motion).collect();
        let series: Vec<BandSeries> = s
            .results
            .iter()
            .map(|(k, trials, _)| BandSeries {
                label: k.name().to_string(),
                mean: trials.iter().map(|t| t.errors.mean()).collect(),
                std: trials.iter().map(|t| t.errors.std_dev()).collect(),
            })
            .collect();
        error_band_svg(
            &dir.join(&svg),
            &Labels {
                title: format!("Per-trial prediction error — {}", s.title),
                x: "test trial (grouped by class)".into(),
                y: "mean prediction error ± 1 std (m)".into(),
            },
            &series,
            &spans_of(&classes, s.class_name),
        )?;
        let _ = writeln!(md, "\n![per-trial error, {}]({svg})\n", s.title);
    }
    std::fs::write(&args.out, md).with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::train;

    fn common() -> CommonArgs {
        CommonArgs {
            frame_rate: 20.0,
            synthetic_rate: 20.0,
            epochs: Some(2),
            learning_rate: None,
            normalisation: serocs_control::predict::NormalisationMode::None,
            lambda1: None,
            initial_gain: None,
            quiet: true,
        }
    }

    #[test]
    fn csv_files_drive_train_and_predict_eval() {
        let dir = tempfile::tempdir().unwrap();
        let subj = synthetic::SubjectParams::sample(7);
        let train_set: Vec<Trajectory> = (0..4)
            .map(|m| synthetic::generate(m, &subj, "a", m, 1, 20.0))
            .collect();
        let test_set: Vec<Trajectory> = (0..4)
            .map(|m| synthetic::generate(m, &subj, "b", m, 2, 20.0))
            .collect();
        let (tr, te) = (dir.path().join("train.csv"), dir.path().join("test.csv"));
        data::csv::save(&tr, &train_set).unwrap();
        data::csv::save(&te, &test_set).unwrap();
        let models = dir.path().join("m.json");
        train::run(train::Args {
            data: vec![tr.display().to_string()],
            subject: vec![],
            out: models.clone(),
            common: common(),
        })
        .unwrap();
        let loaded = TrainedModels::load(&models).unwrap();
        assert_eq!(loaded.provenance.trajectories, 4);
        assert!(loaded.provenance.sources[0].contains("train.csv"));
        let out = dir.path().join("report/prediction.md");
        run(Args {
            human_assembly: None,
            no_human_assembly: true,
            train_csv: None,
            test_csv: Some(te),
            models: Some(models),
            out: out.clone(),
            no_report: false,
            common: common(),
        })
        .unwrap();
        let md = std::fs::read_to_string(&out).unwrap();
        assert!(
            md.contains("| `semi-adaptive` |")
                && md.contains("real set skipped")
                && md.contains("H1a")
        );
        assert!(dir.path().join("report/prediction_csv.svg").is_file());
    }

    #[test]
    fn a_bad_csv_row_is_reported_with_its_position() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.csv");
        std::fs::write(
            &p,
            "t,x,y,z,action,trial,subject\n0,1,2,3,0,1,s\n0.05,1,2,oops,0,1,s\n",
        )
        .unwrap();
        let e = train::run(train::Args {
            data: vec![p.display().to_string()],
            subject: vec![],
            out: dir.path().join("m.json"),
            common: common(),
        })
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("bad.csv:3:4"), "{msg}");
    }
}
