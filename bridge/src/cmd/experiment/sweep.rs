//! `serocs experiment --sweep`: one parameter at a time (λ1, the horizon M, the control rate,
//! the sensing noise) over a smaller set of trials, each point against the no-prediction
//! baseline, with a plot of safety and efficiency against the parameter.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Context as _;
use serocs_bridge::report::markdown;
use serocs_bridge::report::plot::{self, Labels, ScatterSeries};
use serocs_control::cell::CellConfig;
use serocs_control::data::synthetic::MOTIONS;
use serocs_control::predict::PredictorKind;
use serocs_control::study::{StudyConfig, reference_run};

use super::report::f4;
use super::study::{bar, run_all, summarise};
use super::{Args, Setup, models};

/// One sweep: a named parameter and its values, each applied to a copy of the base config.
struct Sweep {
    name: &'static str,
    unit: &'static str,
    values: Vec<f64>,
}

pub(super) fn sweep(args: &Args, setup: &Setup, cell: CellConfig) -> anyhow::Result<()> {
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
