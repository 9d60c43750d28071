//! The study's report: the table on stdout, and the markdown with its figures (Table II, the
//! Fig. 5 score map, a Fig. 4 counterpart, the hypotheses against the measurements, the seeds).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context as _;
use serocs_bridge::report::markdown;
use serocs_bridge::report::plot::{self, BandSeries, Labels, ScatterSeries};
use serocs_control::data::synthetic::{MOTION_NAMES, MOTIONS};
use serocs_control::metrics::MeanVar;
use serocs_control::predict::PredictorKind;
use serocs_control::study::{Reference, StudyConfig, TrialResult};

use super::Args;
use super::study::{Summary, seeds};

pub(super) fn print_table(s: &[Summary]) {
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

pub(super) fn f4(v: f64) -> String {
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
    if !args.as_run {
        c.push_str(" --as-run false");
    } else if (args.solve_time - 0.0104).abs() > 1e-12 {
        let _ = write!(c, " --solve-time {}", args.solve_time);
    }
    if args.out != Path::new("docs/results/experiment.md") {
        let _ = write!(c, " --out {}", args.out.display());
    }
    c
}

/// The same study run through the link and planner models of `serocs run`.
pub(super) struct AsRun {
    /// Modelled solve time of a replan, s.
    pub(super) solve_time: f64,
    /// Per condition, as the ideal study's summaries.
    pub(super) summaries: Vec<Summary>,
    /// Wall time, s.
    pub(super) wall: f64,
}

/// Twice the standard error of the difference of two means: the trial-to-trial noise band a
/// difference is compared with.
fn two_se(a: &MeanVar, b: &MeanVar) -> f64 {
    2.0 * (a.variance / a.n.max(1) as f64 + b.variance / b.n.max(1) as f64).sqrt()
}

/// The "ideal" vs "as `serocs run`" section.
fn as_run_section(md: &mut String, ideal: &[Summary], run: &AsRun) {
    let _ = writeln!(
        md,
        "## Ideal vs as `serocs run`
"
    );
    let _ = writeln!(
        md,
        "The rows above drive the session core with the study's ideal models: the controller's \
         state every 24 ms with no transport delay, a setpoint taken the tick it is offered, and \
         CFS replans solved inside the tick. Here the same trials (same humans, same seeds) drive \
         the same `Session::tick` the way `serocs run` does: the FANUC client's one-slot mailbox \
         and acknowledgement pacing (state latency 1 ms, a point acknowledged 8 ms after the \
         controller took it), and replans on a modelled planner thread whose reply arrives {:.1} ms \
         after the solve started (`StudyConfig::as_run`). A difference is within the trial-to-trial \
         noise when it is smaller than twice the standard error of the difference (2·SE). Wall \
         time {:.1} s.\n",
        run.solve_time * 1e3,
        run.wall
    );
    let rows: Vec<Vec<String>> = ideal
        .iter()
        .zip(&run.summaries)
        .map(|(i, r)| {
            let ds = r.safety.mean - i.safety.mean;
            let de = r.efficiency.mean - i.efficiency.mean;
            let (ns, ne) = (
                two_se(&i.safety, &r.safety),
                two_se(&i.efficiency, &r.efficiency),
            );
            let verdict = |d: f64, n: f64| if d.abs() <= n { "within" } else { "outside" };
            vec![
                i.kind.paper_name().to_string(),
                format!("{} / {}", f4(i.safety.mean), f4(r.safety.mean)),
                format!("{:+.4} ({}, 2·SE {:.4})", ds, verdict(ds, ns), ns),
                format!("{} / {}", f4(i.efficiency.mean), f4(r.efficiency.mean)),
                format!("{:+.4} ({}, 2·SE {:.4})", de, verdict(de, ne), ne),
                format!(
                    "{:.2} / {:.2} %",
                    100.0 * i.below.mean,
                    100.0 * r.below.mean
                ),
                format!("{} / {}", i.completed, r.completed),
            ]
        })
        .collect();
    let outside = |f: &dyn Fn(&Summary) -> &MeanVar| {
        ideal
            .iter()
            .zip(&run.summaries)
            .filter(|(i, r)| (f(r).mean - f(i).mean).abs() > two_se(f(i), f(r)))
            .count()
    };
    let (s_out, e_out) = (outside(&|x| &x.safety), outside(&|x| &x.efficiency));
    let _ = writeln!(
        md,
        "Safety differs by more than the noise in {s_out} of {n} conditions, efficiency in \
         {e_out} of {n}.\n",
        n = ideal.len()
    );
    md.push_str(&markdown::table(
        &[
            "condition",
            "safety (m) ideal / as run",
            "Δ safety",
            "efficiency ideal / as run",
            "Δ efficiency",
            "time below d_min",
            "completed",
        ],
        &rows,
    ));
    let _ = writeln!(md);
}

#[allow(clippy::too_many_arguments)]
pub(super) fn write_report(
    args: &Args,
    cfg: &StudyConfig,
    reference: &Reference,
    results: &[TrialResult],
    summaries: &[Summary],
    wall: f64,
    humans_line: Option<&str>,
    as_run: Option<&AsRun>,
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
        cfg.link.state_period * 1e3,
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
                format!("{:.2} %", 100.0 * s.protective_stop.mean),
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
            "time in protective stop",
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

    if let Some(run) = as_run {
        as_run_section(&mut md, summaries, run);
    }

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
             as for the synthetic study (`seeds` in bridge/src/cmd/experiment/study.rs).",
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
}
