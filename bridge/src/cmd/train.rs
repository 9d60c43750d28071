//! `serocs train`: trains models 1 (linear, SGD) and 3 (network, SGD) on a data set and writes the
//! versioned model file (models 2 and 4 start from them online).

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serocs_control::data::{self, Trajectory, human_assembly, synthetic};
use serocs_control::predict::{
    NormalisationMode, PredictConfig, RlsConfig, SgdConfig, TrainPart, TrainProgress, TrainedModels,
};
use std::path::{Path, PathBuf};

use super::arg;

/// Arguments.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Training data: `synthetic` (the generator's 30 trajectories per motion), a CSV file in the
    /// documented format, or a human_assembly directory. Repeatable.
    #[arg(long, default_value = "synthetic")]
    pub(crate) data: Vec<String>,
    /// Keep only these subject ids (e.g. `Human1`). Repeatable.
    #[arg(long)]
    pub(crate) subject: Vec<String>,
    /// Model file to write.
    #[arg(long, default_value = "serocs-models.json")]
    pub(crate) out: PathBuf,
    #[command(flatten)]
    pub(crate) common: CommonArgs,
}

/// Options shared by `train` and `predict-eval`.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct CommonArgs {
    /// Frame rate assumed for human_assembly (undocumented upstream), Hz, in (0, 1000].
    #[arg(long, default_value_t = human_assembly::DEFAULT_FRAME_RATE_HZ,
          allow_negative_numbers = true, value_parser = arg::real(arg::DATA_RATE_HZ))]
    pub(crate) frame_rate: f64,
    /// Sample rate of the synthetic set, Hz (the paper's Kinect runs at 20 Hz), in (0, 1000].
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true,
          value_parser = arg::real(arg::DATA_RATE_HZ))]
    pub(crate) synthetic_rate: f64,
    /// Override the SGD epochs of both models (paper: 100), ≥ 1.
    #[arg(long, value_parser = arg::count::<usize>(SgdConfig::EPOCHS))]
    pub(crate) epochs: Option<usize>,
    /// Override the SGD learning rate of both models (paper: 0.001), > 0.
    #[arg(long, allow_negative_numbers = true,
          value_parser = arg::real(SgdConfig::LEARNING_RATE))]
    pub(crate) learning_rate: Option<f64>,
    /// Input normalisation: `none` (paper) or `standardise`.
    #[arg(long, default_value = "none", value_parser = parse_norm)]
    pub(crate) normalisation: NormalisationMode,
    /// Override λ1 of both RLS-PAA filters (paper: 0.998), in (0, 1].
    #[arg(long, allow_negative_numbers = true, value_parser = arg::real(RlsConfig::LAMBDA1))]
    pub(crate) lambda1: Option<f64>,
    /// Override F0 = c·I of both RLS-PAA filters (paper: 1000), > 0.
    #[arg(long, allow_negative_numbers = true,
          value_parser = arg::real(RlsConfig::INITIAL_GAIN))]
    pub(crate) initial_gain: Option<f64>,
    /// Hide progress bars.
    #[arg(long)]
    pub(crate) quiet: bool,
}

fn parse_norm(s: &str) -> Result<NormalisationMode, String> {
    match s {
        "none" => Ok(NormalisationMode::None),
        "standardise" | "standardize" => Ok(NormalisationMode::Standardise),
        _ => Err(format!("{s:?}: expected none or standardise")),
    }
}

impl CommonArgs {
    /// The paper configuration with the command-line overrides applied.
    pub(crate) fn config(&self, sample_period: f64) -> anyhow::Result<PredictConfig> {
        let mut c = PredictConfig::paper();
        c.sample_period = sample_period;
        if let Some(e) = self.epochs {
            c.linear_sgd.epochs = e;
            c.nn_sgd.epochs = e;
        }
        if let Some(lr) = self.learning_rate {
            c.linear_sgd.learning_rate = lr;
            c.nn_sgd.learning_rate = lr;
        }
        if let Some(l) = self.lambda1 {
            c.linear_rls.lambda1 = l;
            c.nn_rls.lambda1 = l;
        }
        if let Some(g) = self.initial_gain {
            c.linear_rls.initial_gain = g;
            c.nn_rls.initial_gain = g;
        }
        c.normalisation = self.normalisation;
        c.validate()?;
        Ok(c)
    }
}

/// Loads one data spec (see [`Args::data`]); returns the trajectories and a provenance line.
pub(crate) fn load_spec(
    spec: &str,
    common: &CommonArgs,
) -> anyhow::Result<(Vec<Trajectory>, f64, String)> {
    if spec == "synthetic" {
        let (train, _) = synthetic::paper_split(common.synthetic_rate);
        return Ok((
            train,
            1.0 / common.synthetic_rate,
            format!(
                "synthetic training split (30 per motion, subjects syn1–syn6, {} Hz)",
                common.synthetic_rate
            ),
        ));
    }
    let p = Path::new(spec);
    if p.is_dir() {
        let set = human_assembly::load(p, common.frame_rate)?;
        let line = format!(
            "human_assembly {} ({} files, {} frames, {} missed-detection frames dropped, frame rate {} Hz ASSUMED)",
            p.display(),
            set.trajectories.len(),
            set.frames,
            set.missing_frames,
            common.frame_rate
        );
        return Ok((set.trajectories, 1.0 / common.frame_rate, line));
    }
    let d = data::csv::load(p)?;
    let period =
        median_period(&d).with_context(|| format!("{spec}: cannot infer the sample period"))?;
    Ok((
        d,
        period,
        format!("CSV {spec} (median sample period {period:.4} s)"),
    ))
}

/// Median time step of a data set.
pub(crate) fn median_period(d: &[Trajectory]) -> Option<f64> {
    let mut dts: Vec<f64> = d
        .iter()
        .flat_map(|t| t.samples.windows(2).map(|w| w[1].t - w[0].t))
        .collect();
    if dts.is_empty() {
        return None;
    }
    dts.sort_by(f64::total_cmp);
    Some(dts[dts.len() / 2])
}

/// A progress callback drawing an indicatif bar per model (epoch, loss).
pub(crate) fn progress_bar(label: &str, quiet: bool) -> impl FnMut(TrainProgress) {
    let label = label.to_owned();
    let mut bar: Option<(TrainPart, ProgressBar)> = None;
    move |p: TrainProgress| {
        if quiet {
            return;
        }
        if bar.as_ref().map(|b| b.0) != Some(p.part) {
            if let Some((_, b)) = bar.take() {
                b.finish();
            }
            let b = ProgressBar::new(p.epochs as u64);
            b.set_style(
                ProgressStyle::with_template("{prefix:>28} [{bar:30}] epoch {pos}/{len} {msg}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            let name = match p.part {
                TrainPart::Linear => "linear",
                TrainPart::NeuralNet => "network",
            };
            b.set_prefix(format!("{label} {name}"));
            bar = Some((p.part, b));
        }
        if let Some((_, b)) = &bar {
            b.set_position(p.epoch as u64);
            b.set_message(format!("loss {:.3e} m²", p.loss));
            if p.epoch == p.epochs {
                b.finish();
            }
        }
    }
}

/// Runs the command.
pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let models = train_models(&args)?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    models.save(&args.out)?;
    let back = TrainedModels::load(&args.out)?;
    anyhow::ensure!(back == models, "model file did not read back identically");
    println!(
        "wrote {} ({} trajectories, {} windows, subjects {})",
        args.out.display(),
        models.provenance.trajectories,
        models.provenance.windows,
        models.provenance.subjects.join(",")
    );
    Ok(())
}

/// The models `args` ask for (everything but writing them), so that a test can retrain the
/// shipped model with the arguments of its documented command.
fn train_models(args: &Args) -> anyhow::Result<TrainedModels> {
    let mut all = Vec::new();
    let mut sources = Vec::new();
    let mut period = None;
    for spec in &args.data {
        let (d, p, line) = load_spec(spec, &args.common)?;
        period.get_or_insert(p);
        sources.push(line);
        all.extend(d);
    }
    if !args.subject.is_empty() {
        all.retain(|t| args.subject.contains(&t.subject));
    }
    if all.is_empty() {
        bail!("no training trajectories (check --data and --subject)");
    }
    let cfg = args.common.config(period.unwrap_or(0.05))?;
    let mut models =
        serocs_control::predict::train(&all, &cfg, &mut progress_bar("train", args.common.quiet))?;
    models.provenance.sources = sources;
    Ok(models)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser as _;
    use serocs_bridge::assets::{SHIPPED_MODEL_COMMAND, SHIPPED_MODEL_JSON};

    #[derive(clap::Parser)]
    struct TrainCli {
        #[command(flatten)]
        args: Args,
    }

    /// The shipped model is regenerated by a documented command; this retrains with exactly
    /// that command's arguments and compares the file text, so a change to training, to the
    /// synthetic data or to the file format that is not followed by a regeneration fails here
    /// (a full training: about 20 s of one core in the test profile).
    #[test]
    fn the_shipped_model_is_what_its_command_trains() {
        let words: Vec<&str> = SHIPPED_MODEL_COMMAND.split_whitespace().collect();
        let at = words
            .iter()
            .position(|w| *w == "train")
            .expect("a train command");
        let argv = std::iter::once("serocs-train")
            .chain(words[at + 1..].iter().copied())
            .chain(["--quiet"]);
        let cli = TrainCli::try_parse_from(argv).expect("the documented command parses");
        let fresh = train_models(&cli.args).unwrap().to_json();
        assert!(
            fresh == SHIPPED_MODEL_JSON,
            "bridge/models/default.json is stale: regenerate it with `{SHIPPED_MODEL_COMMAND}`"
        );
    }

    #[test]
    fn the_documented_regeneration_command_is_the_tested_one() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        for doc in ["docs/prediction.md", "bridge/models/README.md", "README.md"] {
            let text = std::fs::read_to_string(root.join(doc)).unwrap();
            assert!(
                text.contains(SHIPPED_MODEL_COMMAND),
                "{doc} does not give `{SHIPPED_MODEL_COMMAND}`"
            );
        }
    }
}
