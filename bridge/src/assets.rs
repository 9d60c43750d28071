//! What `serocs` needs at run time besides its configuration: the robot model and the offline
//! prediction models.
//!
//! Both have a default compiled into the binary, so a copied or `cargo install`ed `serocs`
//! runs without its source tree, and `serocs run` is live without training first:
//!
//! * the robot: [`RobotAsset::load`] — the URDF named by `robot.urdf`, or the embedded FANUC LR
//!   Mate 200iD/7L ([`serocs_control::robot::LRMATE200ID7L_URDF`]); its text is the ROS
//!   `robot_description`, so the node describes the arm it actually controls;
//! * the models: [`load_models`] — a model file (`predictor.model`), a training on the shipped
//!   synthetic set (`predictor.train_at_start`), or the shipped pre-trained model
//!   ([`SHIPPED_MODEL_JSON`], `bridge/models/default.json`), which is exactly what that training
//!   gives for the default set-up (`serocs train` regenerates it; a test retrains and compares).

use std::path::{Path, PathBuf};

use serocs_control::data::synthetic::paper_split;
use serocs_control::predict::{
    ModelFileError, PredictConfig, PredictError, TrainProgress, TrainedModels, train,
};
use serocs_control::robot::{LRMATE200ID7L_URDF, ModelError, RobotModel};

/// The shipped pre-trained model file: models 1 and 3 of the paper's recipe (N = M = 3, 20 Hz,
/// `PredictConfig::paper`) trained on the synthetic training split, as `serocs run` needs
/// them by default. Written by [`SHIPPED_MODEL_COMMAND`].
pub const SHIPPED_MODEL_JSON: &str = include_str!("../models/default.json");

/// Where the shipped model lives in the repository (names it in messages).
pub const SHIPPED_MODEL_PATH: &str = "bridge/models/default.json";

/// The command that regenerates [`SHIPPED_MODEL_JSON`] from the repository root. Documented in
/// docs/prediction.md, bridge/models/README.md and the README; the bin crate's test runs the
/// training these arguments ask for and compares the result with the shipped file byte by byte.
pub const SHIPPED_MODEL_COMMAND: &str =
    "cargo run --release -- train --out bridge/models/default.json";

/// Why a run-time asset could not be had. Each message names the configuration key (or flag)
/// and the file at fault.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// The URDF file could not be read.
    #[error("{key}: cannot read `{path}`: {source}")]
    UrdfRead {
        /// The key or flag that named the file (`robot.urdf`, `--urdf`).
        key: String,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The URDF was read but is not a model serocs can use.
    #[error("{key}: `{path}` is not a usable URDF: {source}")]
    Urdf {
        /// The key or flag that named the file.
        key: String,
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: ModelError,
    },
    /// A model file could not be read (the error names the file).
    #[error("{key}: {source}")]
    ModelFile {
        /// The key or flag that named the file (`predictor.model`, `--model`).
        key: String,
        /// The cause, with the file.
        source: ModelFileError,
    },
    /// The configuration asks for settings the shipped model was not trained with.
    #[error(
        "the shipped pre-trained model ({SHIPPED_MODEL_PATH}) was trained for {}, the configuration asks {}: \
         set predictor.train_at_start = true to train at start-up, or give predictor.model a file \
         written by `serocs train` for these settings",
        .trained.join(", "),
        .wanted.join(", ")
    )]
    ShippedModelMismatch {
        /// `key = value` of the shipped model, for each setting that differs.
        trained: Vec<String>,
        /// `key = value` of the configuration, same order.
        wanted: Vec<String>,
    },
    /// Training failed (no windows, diverged, invalid settings).
    #[error("training the models on the shipped synthetic set: {0}")]
    Training(#[from] PredictError),
}

/// The robot model in use and the URDF text it came from.
#[derive(Debug, Clone)]
pub struct RobotAsset {
    /// The parsed and validated model.
    pub model: RobotModel,
    /// The URDF text, published as the ROS `robot_description`.
    pub urdf: String,
    /// Where it came from: the file, or `embedded LR Mate 200iD/7L` (for the start-up line).
    pub origin: String,
}

impl RobotAsset {
    /// The FANUC LR Mate 200iD/7L compiled into the binary.
    pub fn embedded() -> Self {
        RobotAsset {
            model: RobotModel::lrmate200id7l(),
            urdf: LRMATE200ID7L_URDF.to_string(),
            origin: "embedded LR Mate 200iD/7L".into(),
        }
    }

    /// The URDF at `path`, or [`RobotAsset::embedded`] when `path` is empty. `key` is the
    /// configuration key or flag that named the path, for the error message.
    pub fn load(path: &Path, key: &str) -> Result<Self, AssetError> {
        if path.as_os_str().is_empty() {
            return Ok(Self::embedded());
        }
        let urdf = std::fs::read_to_string(path).map_err(|source| AssetError::UrdfRead {
            key: key.into(),
            path: path.into(),
            source,
        })?;
        Self::from_text(urdf, key, &path.display().to_string())
    }

    /// A URDF given as text (the ROS `robot_description` parameter with
    /// `robot.urdf = "param"`); `origin` says where it came from, in errors and the start-up
    /// line (`/robot_description on http://lab-pc:11311/`).
    pub fn from_text(urdf: String, key: &str, origin: &str) -> Result<Self, AssetError> {
        let model = RobotModel::from_urdf_str(&urdf).map_err(|source| AssetError::Urdf {
            key: key.into(),
            path: origin.into(),
            source,
        })?;
        Ok(RobotAsset {
            model,
            urdf,
            origin: origin.to_string(),
        })
    }
}

/// Where the offline models come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelSource<'a> {
    /// A model file written by `serocs train`.
    File(&'a Path),
    /// The shipped pre-trained model ([`SHIPPED_MODEL_JSON`]).
    Shipped,
    /// A training on the shipped synthetic set, now.
    Train,
}

impl<'a> ModelSource<'a> {
    /// What `predictor.model` and `predictor.train_at_start` ask for: a named file wins, then
    /// the training, else the shipped model.
    pub fn of(model: &'a Path, train_at_start: bool) -> Self {
        if !model.as_os_str().is_empty() {
            ModelSource::File(model)
        } else if train_at_start {
            ModelSource::Train
        } else {
            ModelSource::Shipped
        }
    }
}

/// The shipped pre-trained model, parsed.
pub fn shipped_models() -> Result<TrainedModels, ModelFileError> {
    TrainedModels::from_json(SHIPPED_MODEL_JSON, SHIPPED_MODEL_PATH)
}

/// The training settings of `wanted` that differ from those `trained` was trained with, as
/// (`trained`, `wanted`) pairs of `key = value`, keyed by the `serocs run` configuration where
/// one exists. Empty: a training with `wanted` gives exactly the models trained with `trained`
/// (on the same data). The online settings (RLS-PAA λ1, λ2, F0, the uncertainty forgetting)
/// are not compared: the predictor takes them from the configuration, not from the model.
pub fn training_differences(
    trained: &PredictConfig,
    wanted: &PredictConfig,
) -> Vec<(String, String)> {
    let text = |key: &str, a: String, b: String| {
        (a != b).then(|| (format!("{key} = {a}"), format!("{key} = {b}")))
    };
    // Periods are compared (what training uses) and shown as the rate the key holds.
    let rate = (trained.sample_period != wanted.sample_period).then(|| {
        (
            format!("rates.human_hz = {}", rate_of(trained.sample_period)),
            format!("rates.human_hz = {}", rate_of(wanted.sample_period)),
        )
    });
    [
        text(
            "predictor.past",
            trained.past.to_string(),
            wanted.past.to_string(),
        ),
        text(
            "predictor.future",
            trained.future.to_string(),
            wanted.future.to_string(),
        ),
        rate,
        text(
            "gap_factor",
            trained.gap_factor.to_string(),
            wanted.gap_factor.to_string(),
        ),
        text(
            "hidden",
            trained.hidden.to_string(),
            wanted.hidden.to_string(),
        ),
        text(
            "linear_sgd",
            format!("{:?}", trained.linear_sgd),
            format!("{:?}", wanted.linear_sgd),
        ),
        text(
            "nn_sgd",
            format!("{:?}", trained.nn_sgd),
            format!("{:?}", wanted.nn_sgd),
        ),
        text(
            "normalisation",
            format!("{:?}", trained.normalisation),
            format!("{:?}", wanted.normalisation),
        ),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// `1 / period` as a person wrote the rate: `30`, not `30.000000000000004`.
fn rate_of(period: f64) -> String {
    let hz = 1.0 / period;
    if (hz - hz.round()).abs() < 1e-9 * hz.abs().max(1.0) {
        format!("{}", hz.round())
    } else {
        format!("{hz}")
    }
}

/// Trains models 1 and 3 on the shipped synthetic training split, sampled at the rate of
/// `cfg` (what `serocs run` did at every start-up before the model was shipped).
pub fn train_synthetic(
    cfg: &PredictConfig,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<TrainedModels, PredictError> {
    let (train_set, _) = paper_split(1.0 / cfg.sample_period);
    train(&train_set, cfg, progress)
}

/// The offline models for predictor settings `cfg`. `key` names the setting that gave a file
/// (`predictor.model`, `--model`) in errors; `progress` sees each epoch of a training.
/// [`ModelSource::Shipped`] fails with [`AssetError::ShippedModelMismatch`] when `cfg` asks for
/// training settings the shipped model was not trained with.
pub fn load_models(
    source: ModelSource<'_>,
    key: &str,
    cfg: &PredictConfig,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<TrainedModels, AssetError> {
    match source {
        ModelSource::File(p) => TrainedModels::load(p).map_err(|source| AssetError::ModelFile {
            key: key.into(),
            source,
        }),
        ModelSource::Train => Ok(train_synthetic(cfg, progress)?),
        ModelSource::Shipped => {
            let shipped = shipped_models().map_err(|source| AssetError::ModelFile {
                key: "shipped model".into(),
                source,
            })?;
            let diff = training_differences(&shipped.config, cfg);
            if diff.is_empty() {
                Ok(shipped)
            } else {
                let (trained, wanted) = diff.into_iter().unzip();
                Err(AssetError::ShippedModelMismatch { trained, wanted })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_robot_is_the_lr_mate_and_a_file_is_read_as_given() {
        let e = RobotAsset::load(Path::new(""), "robot.urdf").unwrap();
        assert_eq!(e.urdf, LRMATE200ID7L_URDF);
        assert_eq!(e.model.joint_names()[0], "joint_1");
        // A lab's own URDF: its text, not the embedded one, is the robot_description.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("mine.urdf");
        let text = LRMATE200ID7L_URDF.replace("fanuc_lrmate200id7l", "lab_arm");
        std::fs::write(&p, &text).unwrap();
        let own = RobotAsset::load(&p, "robot.urdf").unwrap();
        assert_eq!(own.urdf, text);
        assert_eq!(own.origin, p.display().to_string());
    }

    #[test]
    fn urdf_errors_name_the_key_and_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("gone.urdf");
        let e = RobotAsset::load(&missing, "robot.urdf")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!(
                "robot.urdf: cannot read `{}`: ",
                missing.display()
            )),
            "{e}"
        );
        let xacro = dir.path().join("arm.urdf.xacro");
        std::fs::write(&xacro, "<robot name=\"arm\"></robot>").unwrap();
        let e = RobotAsset::load(&xacro, "--urdf").unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "--urdf: `{}` is not a usable URDF: ",
                xacro.display()
            )),
            "{e}"
        );
        assert!(e.contains("xacro"), "the cause is kept: {e}");
    }

    #[test]
    fn the_shipped_model_fits_the_default_configuration() {
        let shipped = shipped_models().unwrap();
        // The semi-adaptable default of `serocs run`: the paper's recipe at the default
        // human rate (checked against run.rs's mapping by the bin crate's tests).
        let mut cfg = PredictConfig::paper();
        cfg.sample_period = 1.0 / crate::config::RunConfig::default().rates.human_hz;
        assert_eq!(training_differences(&shipped.config, &cfg), vec![]);
        let m = load_models(ModelSource::Shipped, "predictor.model", &cfg, &mut |_| {
            panic!("the shipped model is not trained")
        })
        .unwrap();
        assert_eq!(m, shipped);
        // Online settings are the configuration's, not the model's: they do not refuse it.
        cfg.nn_rls.lambda1 = 0.99;
        cfg.linear_rls.lambda2 = 0.5;
        assert_eq!(training_differences(&shipped.config, &cfg), vec![]);
    }

    #[test]
    fn other_training_settings_refuse_the_shipped_model_and_say_what_to_do() {
        let mut cfg = PredictConfig::paper();
        cfg.past = 5;
        cfg.sample_period = 1.0 / 30.0;
        let e = load_models(ModelSource::Shipped, "predictor.model", &cfg, &mut |_| {})
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("trained for predictor.past = 3, rates.human_hz = 20"),
            "{e}"
        );
        assert!(
            e.contains("asks predictor.past = 5, rates.human_hz = 30"),
            "{e}"
        );
        assert!(e.contains("predictor.train_at_start = true"), "{e}");
        assert!(e.contains("predictor.model"), "{e}");
    }

    #[test]
    fn a_model_file_error_names_the_key_and_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.json");
        std::fs::write(&p, "{}").unwrap();
        let e = load_models(
            ModelSource::File(&p),
            "predictor.model",
            &PredictConfig::paper(),
            &mut |_| {},
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with(&format!("predictor.model: {}: ", p.display())),
            "{e}"
        );
    }

    #[test]
    fn the_source_follows_the_two_keys() {
        let f = Path::new("m.json");
        assert_eq!(ModelSource::of(f, true), ModelSource::File(f));
        assert_eq!(ModelSource::of(Path::new(""), true), ModelSource::Train);
        assert_eq!(ModelSource::of(Path::new(""), false), ModelSource::Shipped);
    }
}
