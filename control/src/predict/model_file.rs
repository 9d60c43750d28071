//! The versioned model file (JSON).
//!
//! ```json
//! { "format": "serocs-predict-models", "version": 1,
//!   "config": { PredictConfig: N, M, sample_period, SGD and RLS settings, ... },
//!   "architecture": { "past": 3, "future": 3, "regressor": 10, "hidden": 40, "outputs": 9 },
//!   "normaliser": { "mode": "None" | "Standardise", "offset": [10], "scale": [10],
//!                   "out_offset": [9], "out_scale": [9] },
//!   "linear": { "rows": 9, "cols": 10, "data": [row-major θᵀ] },
//!   "nn": { "u": { "rows": 40, "cols": 11, ... }, "w": { "rows": 9, "cols": 41, ... } },
//!   "provenance": { "sources": [...], "subjects": [...], "trajectories": 120, "windows": 20000 } }
//! ```
//! A file of another format, version or shape is rejected with a [`ModelFileError`].

use super::linear::LinearModel;
use super::nn::Mlp;
use super::training::{Normaliser, TrainedModels};
use super::{NormalisationMode, PredictConfig};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` field of every model file.
pub const MODEL_FILE_FORMAT: &str = "serocs-predict-models";
/// The version this build reads and writes.
pub const MODEL_FILE_VERSION: u32 = 1;

/// Where the training data came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// Data sources (file paths or generator descriptions, with frame rate).
    pub sources: Vec<String>,
    /// Subject ids trained on.
    pub subjects: Vec<String>,
    /// Trajectories used.
    pub trajectories: usize,
    /// Window pairs formed.
    pub windows: usize,
}

/// Errors reading or writing a model file.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Not valid JSON of the expected structure.
    #[error("{path}: not a serocs model file: {source}")]
    Json {
        /// File.
        path: String,
        /// Cause.
        source: serde_json::Error,
    },
    /// Wrong format tag or version.
    #[error(
        "{path}: {found:?} version {version}, this build reads {MODEL_FILE_FORMAT:?} version {MODEL_FILE_VERSION}"
    )]
    Version {
        /// File.
        path: String,
        /// Format tag found.
        found: String,
        /// Version found.
        version: u32,
    },
    /// Shapes inconsistent with the architecture.
    #[error("{path}: shape error: {what}")]
    Shape {
        /// File.
        path: String,
        /// What does not fit.
        what: String,
    },
}

#[derive(Serialize, Deserialize)]
struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Matrix {
    fn from(m: &DMatrix<f64>) -> Self {
        Matrix {
            rows: m.nrows(),
            cols: m.ncols(),
            data: m.transpose().iter().copied().collect(),
        }
    }
    fn to(&self, name: &str, rows: usize, cols: usize) -> Result<DMatrix<f64>, String> {
        if self.rows != rows || self.cols != cols || self.data.len() != rows * cols {
            return Err(format!(
                "{name} is {}×{} with {} values, architecture needs {rows}×{cols}",
                self.rows,
                self.cols,
                self.data.len()
            ));
        }
        if self.data.iter().any(|v| !v.is_finite()) {
            return Err(format!("{name} holds a non-finite value"));
        }
        Ok(DMatrix::from_row_slice(rows, cols, &self.data))
    }
}

#[derive(Serialize, Deserialize)]
struct Architecture {
    past: usize,
    future: usize,
    regressor: usize,
    hidden: usize,
    outputs: usize,
}

#[derive(Serialize, Deserialize)]
struct NormaliserFile {
    mode: NormalisationMode,
    offset: Vec<f64>,
    scale: Vec<f64>,
    /// Output normalisation; absent in files written before it existed (identity then, which
    /// is what those models were trained with).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    out_offset: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    out_scale: Option<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
struct NetFile {
    u: Matrix,
    w: Matrix,
}

#[derive(Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
}

#[derive(Serialize, Deserialize)]
struct FileV1 {
    format: String,
    version: u32,
    config: PredictConfig,
    architecture: Architecture,
    normaliser: NormaliserFile,
    linear: Matrix,
    nn: NetFile,
    provenance: Provenance,
}

impl TrainedModels {
    /// Serialises to the versioned JSON text.
    pub fn to_json(&self) -> String {
        let f = FileV1 {
            format: MODEL_FILE_FORMAT.into(),
            version: MODEL_FILE_VERSION,
            config: self.config.clone(),
            architecture: Architecture {
                past: self.config.past,
                future: self.config.future,
                regressor: self.linear.weights.ncols(),
                hidden: self.nn.hidden(),
                outputs: self.linear.weights.nrows(),
            },
            normaliser: NormaliserFile {
                mode: self.normaliser.mode,
                offset: self.normaliser.offset.clone(),
                scale: self.normaliser.scale.clone(),
                out_offset: Some(self.normaliser.out_offset.clone()),
                out_scale: Some(self.normaliser.out_scale.clone()),
            },
            linear: Matrix::from(&self.linear.weights),
            nn: NetFile {
                u: Matrix::from(&self.nn.u),
                w: Matrix::from(&self.nn.w),
            },
            provenance: self.provenance.clone(),
        };
        serde_json::to_string_pretty(&f).expect("plain data serialises")
    }

    /// Parses the JSON text; `path` only names the source in errors.
    pub fn from_json(text: &str, path: &str) -> Result<Self, ModelFileError> {
        let json = |source| ModelFileError::Json {
            path: path.into(),
            source,
        };
        let header: Header = serde_json::from_str(text).map_err(json)?;
        if header.format != MODEL_FILE_FORMAT || header.version != MODEL_FILE_VERSION {
            return Err(ModelFileError::Version {
                path: path.into(),
                found: header.format,
                version: header.version,
            });
        }
        let f: FileV1 = serde_json::from_str(text).map_err(json)?;
        let shape = |what: String| ModelFileError::Shape {
            path: path.into(),
            what,
        };
        let a = &f.architecture;
        if a.past != f.config.past
            || a.future != f.config.future
            || a.regressor != 3 * a.past + 1
            || a.outputs != 3 * a.future
            || a.hidden != f.config.hidden
        {
            return Err(shape(
                "architecture disagrees with the configuration (regressor = 3N+1, outputs = 3M)"
                    .into(),
            ));
        }
        f.config.validate().map_err(|e| shape(e.to_string()))?;
        let linear = f
            .linear
            .to("linear", a.outputs, a.regressor)
            .map_err(shape)?;
        let u =
            f.nn.u
                .to("nn.u", a.hidden, a.regressor + 1)
                .map_err(shape)?;
        let w = f.nn.w.to("nn.w", a.outputs, a.hidden + 1).map_err(shape)?;
        let n = &f.normaliser;
        if n.offset.len() != a.regressor || n.scale.len() != a.regressor {
            return Err(shape(format!(
                "normaliser has {}/{} values, needs {}",
                n.offset.len(),
                n.scale.len(),
                a.regressor
            )));
        }
        let out_offset = n.out_offset.clone().unwrap_or(vec![0.0; a.outputs]);
        let out_scale = n.out_scale.clone().unwrap_or(vec![1.0; a.outputs]);
        if out_offset.len() != a.outputs || out_scale.len() != a.outputs {
            return Err(shape(format!(
                "normaliser has {}/{} output values, needs {}",
                out_offset.len(),
                out_scale.len(),
                a.outputs
            )));
        }
        if n.scale
            .iter()
            .chain(&out_scale)
            .any(|s| !(s.is_finite() && *s > 0.0))
            || n.offset.iter().chain(&out_offset).any(|o| !o.is_finite())
        {
            return Err(shape("normaliser scale must be finite and > 0".into()));
        }
        Ok(TrainedModels {
            config: f.config,
            normaliser: Normaliser {
                mode: n.mode,
                offset: n.offset.clone(),
                scale: n.scale.clone(),
                out_offset,
                out_scale,
            },
            linear: LinearModel { weights: linear },
            nn: Mlp { u, w },
            provenance: f.provenance,
        })
    }

    /// Writes the model file.
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        std::fs::write(path, self.to_json()).map_err(|source| ModelFileError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Reads a model file written by [`TrainedModels::save`] of the same version.
    pub fn load(path: &Path) -> Result<Self, ModelFileError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ModelFileError::Io {
            path: p.clone(),
            source,
        })?;
        Self::from_json(&text, &p)
    }
}
