//! The run configuration of `serocs run`: one TOML file, overridable key by key.
//!
//! * [`RunConfig::default`] is the documented default of every field; docs/serocs.toml is an
//!   annotated copy of it (a test checks they are equal).
//! * [`RunConfig::load`] reads a file. Unknown sections and keys are errors, and every error
//!   names its key path and file position, e.g.
//!   `serocs.toml:14:9: ssa.d_min: must be > 0, got -0.1`.
//! * [`RunConfig::apply_override`] sets one key from a `--set key=value` flag; the value is
//!   TOML (`0.2`, `true`, `"text"`, `[0, 1]`), and a bare word is taken as a string.
//! * [`RunConfig::validate`] checks ranges, ports and cross-field rules; run it after the last
//!   override ([`RunConfig::from_sources`] does all three).
//!
//! Paths in the file are used as written (relative to the working directory of `serocs`).

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serocs_control::geometry::HumanRadii;
use serocs_control::predict::PredictorKind;

use crate::human_feed::PlacementKind;
use serocs_control::ssa::SsaParams;
use serocs_control::telemetry::MAX_PLAN_POINTS;

mod locate;
mod validate;

pub use validate::Issue;

/// Where the robot's joint states come from and its commands go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerMode {
    /// The built-in simulated controller (serves simple_message on `address`).
    Sim,
    /// A real FANUC controller running the ROS-Industrial KAREL servers.
    Fanuc,
}

/// Byte order of simple_message on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Endianness {
    /// Network order: what the FANUC KAREL servers speak (ROS-Industrial `use_bswap:=true`).
    Big,
    /// Little-endian (some non-FANUC simple_message servers).
    Little,
}

/// `[controller]`: the robot link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// `sim` or `fanuc`. Default `sim`.
    pub mode: ControllerMode,
    /// Controller IP address or host name. Default `127.0.0.1` (the simulator).
    pub address: String,
    /// simple_message motion (trajectory relay) port. Default 11000.
    pub motion_port: u16,
    /// simple_message state port. Default 11002.
    pub state_port: u16,
    /// Wire byte order. Default `big`.
    pub endianness: Endianness,
    /// FANUC J2/J3 coupling factor: `J3_fanuc = J3_urdf − factor·J2`. Default 1 (LR Mate
    /// 200iD/7L).
    pub j23_coupling: f64,
    /// Fraction of the planned speed sent to the controller, in (0, 1]. Default 1.
    pub speed_override: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            mode: ControllerMode::Sim,
            address: "127.0.0.1".into(),
            motion_port: 11000,
            state_port: 11002,
            endianness: Endianness::Big,
            j23_coupling: 1.0,
            speed_override: 1.0,
        }
    }
}

/// `[robot]`: the arm's kinematic and collision model.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF of the arm (a serial 6-DOF chain; expand a `.xacro` first). Its text is also the
    /// ROS `robot_description`. Default empty: the FANUC LR Mate 200iD/7L URDF compiled into
    /// the binary.
    pub urdf: PathBuf,
}

/// Where the human's wrist observations come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HumanSource {
    /// The built-in simulated human performing `motions`.
    Sim,
    /// A ROS topic (`geometry_msgs/PointStamped` on `topic`).
    Ros,
    /// An LCM channel (`channel`).
    Lcm,
    /// Recorded trajectories (`csv`: a CSV file or a human_assembly directory) replayed at
    /// their own timestamps through the simulated tracker, looping.
    Csv,
}

/// `[human]`: the human observation source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HumanConfig {
    /// `sim`, `ros`, `lcm` or `csv`. Default `sim`.
    pub source: HumanSource,
    /// ROS topic of the wrist point (source `ros`). Default `/human/right_wrist`.
    pub topic: String,
    /// Frame the observations are expressed in. Default `base_link`.
    pub frame: String,
    /// LCM channel of the tracker's `serocs.human_input_t` (source `lcm`). Default
    /// `SEROCS_HUMAN_INPUT`.
    pub channel: String,
    /// Recorded humans to replay (source `csv`): a CSV trajectory file (the control crate's
    /// format, `serocs_control::data::csv`) or a human_assembly directory. Default empty
    /// (required for `csv`).
    pub csv: PathBuf,
    /// How the recording is put into `base_link` (source `csv`): `auto` (a human_assembly
    /// directory is camera-facing-robot, a CSV keeps its axes), `camera-facing-robot` or
    /// `identity`. Default `auto`.
    pub placement: PlacementKind,
    /// Where each recorded trajectory's mean wrist is placed, `base_link`, m (source `csv`).
    /// Default the synthetic human's rest pose (0.95, −0.22, 0.12).
    pub anchor: [f64; 3],
    /// Frame rate of a human_assembly recording, Hz (undocumented upstream). Default 20.
    pub frame_rate_hz: f64,
    /// Action labels (0–3) the simulated human performs in order (source `sim`).
    /// Default `[0, 1, 2, 3]`.
    pub motions: Vec<u8>,
    /// Seed of the simulated human's variability. Default 0.
    pub seed: u64,
}

impl Default for HumanConfig {
    fn default() -> Self {
        Self {
            source: HumanSource::Sim,
            topic: "/human/right_wrist".into(),
            frame: "base_link".into(),
            channel: crate::lcm::channel::HUMAN_INPUT.into(),
            csv: PathBuf::new(),
            placement: PlacementKind::Auto,
            anchor: serocs_control::data::synthetic::REST.into(),
            frame_rate_hz: serocs_control::data::human_assembly::DEFAULT_FRAME_RATE_HZ,
            motions: vec![0, 1, 2, 3],
            seed: 0,
        }
    }
}

/// `predictor.kind` in the file: [`PredictorKind`] by its command-line name (`none`, `lr`,
/// `lr-rls`, `nn`, `semi-adaptive`, [`PredictorKind::name`]). The control crate's own serde
/// form (variant names) stays what model files use; the configuration speaks the names
/// `serocs run --predictor` takes.
mod predictor_kind_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use serocs_control::predict::PredictorKind;

    pub(super) fn serialize<S: Serializer>(k: &PredictorKind, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(k.name())
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<PredictorKind, D::Error> {
        const NAMES: [&str; 5] = ["none", "lr", "lr-rls", "nn", "semi-adaptive"];
        let name = String::deserialize(d)?;
        name.parse()
            .map_err(|_| serde::de::Error::unknown_variant(&name, &NAMES))
    }
}

/// `[predictor]`: human motion prediction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictorConfig {
    /// `none`, `lr`, `lr-rls`, `nn` or `semi-adaptive`. Default `semi-adaptive` (the paper's
    /// best model).
    #[serde(with = "predictor_kind_name")]
    pub kind: PredictorKind,
    /// Model file written by `serocs train`. Default empty: the pre-trained model shipped in
    /// the binary (N = M = 3 at 20 Hz), or a training at start-up when `train_at_start`.
    pub model: PathBuf,
    /// Train the models at start-up on the shipped synthetic set (13–19 s before the node is
    /// live) instead of using the shipped pre-trained model; needed when `past`, `future` or
    /// `rates.human_hz` differ from the shipped model's and no `model` file is given.
    /// Ignored when `model` is set. Default false.
    pub train_at_start: bool,
    /// Past observations N fed to the predictor, samples. Default 3 (the paper).
    pub past: usize,
    /// Predicted future steps M, samples, in [1, MAX_PREDICTION_STEPS = 8]. Default 3 (the paper).
    pub future: usize,
    /// RLS-PAA forgetting factor λ1, in (0, 1]. Default 0.998.
    pub lambda1: f64,
    /// RLS-PAA second forgetting factor λ2, > 0. Default 1.
    pub lambda2: f64,
}

impl Default for PredictorConfig {
    fn default() -> Self {
        Self {
            kind: PredictorKind::SemiAdaptive,
            model: PathBuf::new(),
            train_at_start: false,
            past: 3,
            future: 3,
            lambda1: 0.998,
            lambda2: 1.0,
        }
    }
}

/// `[ssa]`: the safe set algorithm (short-term, every control tick). Defaults are
/// [`SsaParams::default`](serocs_control::ssa::SsaParams).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SsaConfig {
    /// Minimum distance between robot and human surfaces, m, > 0. Default 0.15.
    pub d_min: f64,
    /// Gain of the distance rate in the safety index φ = d_min² − d² − k_φ·ḋ, s·m, ≥ 0.
    /// Default 0.5.
    pub k_phi: f64,
    /// φ must decrease at least at η when non-negative, m²/s, > 0. Default 0.3.
    pub eta: f64,
    /// Per-joint weights (diagonal of Q) of the deviation from the nominal command, 6 values
    /// > 0. Default all 1.
    pub q_weights: [f64; 6],
    /// Radius of the sphere around the tracked wrist, m, ≥ 0. Default 0.08.
    pub wrist_radius: f64,
    /// Radius of the human forearm capsule, m, ≥ 0. Default 0.05.
    pub forearm_radius: f64,
    /// Fraction of the URDF velocity limits SSA may command, (0, 1]. Default 1.
    pub velocity_scale: f64,
    /// Speed of the fallback retreat as a fraction of the velocity limits, (0, 1]. Default 0.2.
    pub retreat_scale: f64,
}

impl Default for SsaConfig {
    fn default() -> Self {
        let p = SsaParams::default();
        let mut q_weights = [0.0; 6];
        for (i, w) in q_weights.iter_mut().enumerate() {
            *w = p.q_weight[(i, i)];
        }
        Self {
            d_min: p.d_min,
            k_phi: p.k_phi,
            eta: p.eta,
            q_weights,
            wrist_radius: p.radii.wrist,
            forearm_radius: p.radii.forearm,
            velocity_scale: p.velocity_scale,
            retreat_scale: p.retreat_scale,
        }
    }
}

impl SsaConfig {
    /// The safety controller parameters these settings mean (Q diagonal from `q_weights`).
    pub fn params(&self) -> SsaParams {
        SsaParams {
            d_min: self.d_min,
            k_phi: self.k_phi,
            eta: self.eta,
            q_weight: nalgebra::SMatrix::from_diagonal(&nalgebra::SVector::from(self.q_weights)),
            radii: HumanRadii {
                wrist: self.wrist_radius,
                forearm: self.forearm_radius,
            },
            velocity_scale: self.velocity_scale,
            retreat_scale: self.retreat_scale,
        }
    }
}

/// `[cfs]`: the convex feasible set planner (long-term, re-planned).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CfsConfig {
    /// Plan length, points, in [2, MAX_PLAN_POINTS = 64]. Default 30.
    pub horizon: usize,
    /// Time between plan points, s, > 0. Default 0.1.
    pub dt: f64,
    /// Most convex sub-problems per plan, ≥ 1. Default 10.
    pub max_iterations: usize,
    /// Convergence: stop when the plan moves less than this (rad, RMS per point), > 0.
    /// Default 0.001.
    pub tolerance: f64,
    /// Re-plan when the human–robot distance falls below this, m, > 0 (the paper's rule; a
    /// new goal always re-plans). Default 0.35.
    pub replan_distance: f64,
    /// Least time between distance-triggered re-plans, s, > 0. Default 0.5.
    pub replan_interval: f64,
    /// Solve re-plans inside the control tick, as the study does, instead of on the planner
    /// thread. Only for comparisons: a solve takes several 250 Hz periods. Default false.
    pub in_tick: bool,
}

impl Default for CfsConfig {
    fn default() -> Self {
        Self {
            horizon: 30.min(MAX_PLAN_POINTS),
            dt: 0.1,
            max_iterations: 10,
            tolerance: 1e-3,
            replan_distance: 0.35,
            replan_interval: 0.5,
            in_tick: false,
        }
    }
}

/// `[rates]`: loop rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RatesConfig {
    /// Control loop, Hz, > 0. Default 125.
    pub control_hz: f64,
    /// Human tracking, Hz, in (0, control_hz]. Default 20.
    pub human_hz: f64,
}

impl Default for RatesConfig {
    fn default() -> Self {
        Self {
            control_hz: 125.0,
            human_hz: 20.0,
        }
    }
}

/// `[lcm]`: LCM telemetry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LcmConfig {
    /// Publish telemetry on LCM. Default true.
    pub enabled: bool,
    /// LCM provider URL. Default `udpm://239.255.76.67:7667?ttl=0` (multicast, this host only).
    pub url: String,
}

impl Default for LcmConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            url: "udpm://239.255.76.67:7667?ttl=0".into(),
        }
    }
}

/// `[ros]`: the ROS 1 node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RosConfig {
    /// Run the ROS 1 node. Default true.
    pub enabled: bool,
    /// The ROS master. Default `http://127.0.0.1:11311`.
    pub master_uri: String,
    /// Node name. Default `serocs`.
    pub node_name: String,
    /// Namespace the node's relative names resolve in. Default `/`.
    pub namespace: String,
}

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            master_uri: "http://127.0.0.1:11311".into(),
            node_name: "serocs".into(),
            namespace: "/".into(),
        }
    }
}

/// `[record]`: MCAP recording (see docs/recording.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecordConfig {
    /// Record the run. Default false.
    pub enabled: bool,
    /// Output file (overwritten). Default `serocs.mcap`.
    pub path: PathBuf,
    /// Target chunk size, KiB, in [1, 65536]. Default 256.
    pub chunk_size_kib: u64,
    /// Close a chunk at least this often, s, > 0 (bounds the loss on a crash). Default 1.
    pub flush_interval_s: f64,
    /// Messages buffered in front of the recording thread, ≥ 1. Default 8192.
    pub queue_capacity: usize,
    /// lz4-compress chunks. Default true.
    pub compress: bool,
}

impl Default for RecordConfig {
    fn default() -> Self {
        let o = crate::record::RecorderOptions::default();
        Self {
            enabled: false,
            path: PathBuf::from("serocs.mcap"),
            chunk_size_kib: o.chunk_size / 1024,
            flush_interval_s: o.flush_interval.as_secs_f64(),
            queue_capacity: o.queue_capacity,
            compress: o.compress,
        }
    }
}

impl RecordConfig {
    /// The recorder options these settings mean (validate first).
    pub fn recorder_options(&self) -> crate::record::RecorderOptions {
        crate::record::RecorderOptions {
            chunk_size: self.chunk_size_kib.saturating_mul(1024),
            flush_interval: std::time::Duration::from_secs_f64(
                self.flush_interval_s.clamp(1e-3, 3600.0),
            ),
            queue_capacity: self.queue_capacity,
            compress: self.compress,
            ..crate::record::RecorderOptions::default()
        }
    }
}

/// `[faults]`: when tracking or state counts as lost, and the fault drills of the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultsConfig {
    /// Human tracking older than this is stale: the human is held at the last position with
    /// a margin growing at the human speed bound, s, > 0. Default 0.25.
    pub human_stale_after_s: f64,
    /// Human tracking older than this is lost: the robot stops, s, ≥ human_stale_after_s.
    /// Default 1.0.
    pub human_lost_after_s: f64,
    /// A robot state older than this is stale: the robot holds until a fresh one, s, > 0.
    /// Default 0.1.
    pub state_stale_after_s: f64,
    /// Fault drills, each `KIND@T[+DUR]` in seconds of session time (see docs/faults.md).
    /// Default none.
    pub inject: Vec<String>,
}

impl Default for FaultsConfig {
    fn default() -> Self {
        Self {
            human_stale_after_s: 0.25,
            human_lost_after_s: 1.0,
            state_stale_after_s: 0.1,
            inject: Vec::new(),
        }
    }
}

impl FaultsConfig {
    /// The drills of `inject`, parsed (validate first; an entry that does not parse is an
    /// error naming its index).
    pub fn injections(&self) -> Result<Vec<crate::drill::Injection>, ConfigError> {
        self.inject
            .iter()
            .enumerate()
            .map(|(i, s)| {
                s.parse().map_err(|e: crate::drill::DrillError| {
                    ConfigError::Invalid(vec![Issue {
                        key: format!("faults.inject[{i}]"),
                        message: e.to_string(),
                        location: None,
                    }])
                })
            })
            .collect()
    }
}

/// `[run]`: the run itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSection {
    /// Stop after this long, s, ≥ 0; 0 runs until Ctrl-C. Default 0.
    pub duration_s: f64,
    /// Print a one-line status on stderr while running. Default true.
    pub status_line: bool,
    /// SCHED_FIFO priority of the control thread, 1–99; 0 keeps it time-shared. Without the
    /// permission the run warns and goes on time-shared. Default 40.
    pub realtime_priority: u8,
}

impl Default for RunSection {
    fn default() -> Self {
        Self {
            duration_s: 0.0,
            status_line: true,
            realtime_priority: 40,
        }
    }
}

/// The whole configuration of `serocs run`. Every section and field is optional in the file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[robot]`.
    pub robot: RobotConfig,
    /// `[human]`.
    pub human: HumanConfig,
    /// `[predictor]`.
    pub predictor: PredictorConfig,
    /// `[ssa]`.
    pub ssa: SsaConfig,
    /// `[cfs]`.
    pub cfs: CfsConfig,
    /// `[rates]`.
    pub rates: RatesConfig,
    /// `[lcm]`.
    pub lcm: LcmConfig,
    /// `[ros]`.
    pub ros: RosConfig,
    /// `[record]`.
    pub record: RecordConfig,
    /// `[faults]`.
    pub faults: FaultsConfig,
    /// `[run]`.
    pub run: RunSection,
}

/// A configuration problem; the message names the key and, for files, where it is.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown key or a value of the wrong type.
    #[error("{}{}{message}", location_prefix(.origin, .line, .column), key_prefix(.key))]
    Parse {
        /// The file (or `--set` for an override).
        origin: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// 1-based column, when known.
        column: Option<usize>,
        /// The key path (`ssa.d_min`), when it could be told.
        key: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A `--set` flag that is not `key=value`, or names no field.
    #[error("--set {flag}: {message}")]
    BadOverride {
        /// The flag as given.
        flag: String,
        /// What is wrong.
        message: String,
    },
    /// Values that parse but are out of range or inconsistent (one line per problem).
    #[error("{}", Issues(.0))]
    Invalid(Vec<Issue>),
}

struct Issues<'a>(&'a [Issue]);

impl fmt::Display for Issues<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, issue) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{issue}")?;
        }
        Ok(())
    }
}

fn location_prefix(origin: &str, line: &Option<usize>, column: &Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!("{origin}:{l}:{c}: "),
        (Some(l), None) => format!("{origin}:{l}: "),
        _ => format!("{origin}: "),
    }
}

fn key_prefix(key: &Option<String>) -> String {
    key.as_ref().map(|k| format!("{k}: ")).unwrap_or_default()
}

impl RunConfig {
    /// Reads and parses a file, then validates it. Errors name the key and its line.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let origin = path.display().to_string();
        let config = Self::parse(&text, &origin)?;
        config
            .validate()
            .map_err(|e| locate::place_issues(e, &text, &origin))?;
        Ok(config)
    }

    /// Parses TOML text (`origin` names it in errors) without validating.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| {
            let (line, column, key) = match e.span() {
                Some(span) => {
                    let (l, c) = locate::line_col(text, span.start);
                    (Some(l), Some(c), locate::key_at(text, span.start))
                }
                None => (None, None, None),
            };
            ConfigError::Parse {
                origin: origin.to_string(),
                line,
                column,
                key,
                message: e.message().trim().to_string(),
            }
        })
    }

    /// Sets one key (`section.field`) from a `--set` value. The value is parsed as TOML; a
    /// bare word (`ros`, `/tmp/run.mcap`) is taken as a string. Does not validate: call
    /// [`validate`](Self::validate) after the last override.
    pub fn apply_override(&mut self, key: &str, value: &str) -> Result<(), ConfigError> {
        let bad = |message: String| ConfigError::BadOverride {
            flag: format!("{key}={value}"),
            message,
        };
        let (section, field) = key
            .split_once('.')
            .ok_or_else(|| bad("the key must be `section.field`, e.g. `ssa.d_min`".into()))?;
        let table = toml::Table::try_from(&*self).map_err(|e| bad(e.to_string()))?;
        let Some(toml::Value::Table(sect)) = table.get(section) else {
            return Err(bad(format!(
                "unknown section `{section}` (sections: {})",
                SECTIONS.join(", ")
            )));
        };
        if !sect.contains_key(field) {
            let mut known: Vec<_> = sect.keys().map(String::as_str).collect();
            known.sort_unstable();
            return Err(bad(format!(
                "unknown key `{field}` in [{section}] (keys: {})",
                known.join(", ")
            )));
        }
        let candidates = override_values(value);
        // The TOML reading's complaint is the telling one (`70000` for a u16 says "integer
        // 70000", not "expected u16, got a string").
        let mut first_error: Option<String> = None;
        for candidate in candidates {
            let mut attempt = table.clone();
            if let Some(toml::Value::Table(sect)) = attempt.get_mut(section) {
                sect.insert(field.to_string(), candidate);
            }
            match RunConfig::deserialize(toml::Value::Table(attempt)) {
                Ok(updated) => {
                    *self = updated;
                    return Ok(());
                }
                Err(e) => {
                    first_error.get_or_insert_with(|| e.message().trim().to_string());
                }
            }
        }
        Err(ConfigError::Parse {
            origin: "--set".into(),
            line: None,
            column: None,
            key: Some(key.to_string()),
            message: first_error.unwrap_or_default(),
        })
    }

    /// Applies `key=value` flags in order.
    pub fn apply_overrides<S: AsRef<str>>(&mut self, flags: &[S]) -> Result<(), ConfigError> {
        for flag in flags {
            let flag = flag.as_ref();
            let (k, v) = flag
                .split_once('=')
                .ok_or_else(|| ConfigError::BadOverride {
                    flag: flag.to_string(),
                    message: "expected key=value".into(),
                })?;
            self.apply_override(k.trim(), v.trim())?;
        }
        Ok(())
    }

    /// The file (or the defaults when `path` is `None`), then the `--set` flags, then
    /// validation: what `serocs run --config FILE --set k=v…` uses.
    pub fn from_sources<S: AsRef<str>>(
        path: Option<&Path>,
        flags: &[S],
    ) -> Result<Self, ConfigError> {
        let (mut config, text) = match path {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Io {
                    path: p.to_path_buf(),
                    source,
                })?;
                (
                    Self::parse(&text, &p.display().to_string())?,
                    Some((text, p.display().to_string())),
                )
            }
            None => (Self::default(), None),
        };
        config.apply_overrides(flags)?;
        config.validate().map_err(|e| match &text {
            Some((t, origin)) => locate::place_issues(e, t, origin),
            None => e,
        })?;
        Ok(config)
    }

    /// Checks every range and cross-field rule; reports all problems at once, each naming its
    /// key (`ssa.d_min: must be > 0, got -0.1`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let issues = validate::issues(self);
        if issues.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid(issues))
        }
    }
}

/// The section names, in file order.
pub const SECTIONS: [&str; 12] = [
    "controller",
    "robot",
    "human",
    "predictor",
    "ssa",
    "cfs",
    "rates",
    "lcm",
    "ros",
    "record",
    "faults",
    "run",
];

/// The TOML readings of a `--set` value to try, in order: as TOML, then as a plain string.
fn override_values(value: &str) -> Vec<toml::Value> {
    let mut out = Vec::with_capacity(2);
    if let Ok(mut t) = toml::from_str::<toml::Table>(&format!("v = {value}"))
        && let Some(v) = t.remove("v")
    {
        out.push(v);
    }
    out.push(toml::Value::String(value.to_string()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_default() {
        assert_eq!(
            RunConfig::parse("", "x.toml").unwrap(),
            RunConfig::default()
        );
        RunConfig::default().validate().unwrap();
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let text = "[ssa]\nd_min = 0.2\nd_mni = 0.3\n";
        let e = RunConfig::parse(text, "serocs.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("serocs.toml:3:1: ssa.d_mni: unknown field `d_mni`"),
            "{e}"
        );
    }

    #[test]
    fn unknown_section_is_named() {
        let e = RunConfig::parse("[planner]\nx = 1\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.toml:1:"), "{e}");
        assert!(e.contains("planner"), "{e}");
    }

    #[test]
    fn wrong_type_is_named_with_its_line() {
        let text = "# c\n[rates]\ncontrol_hz = \"fast\"\n";
        let e = RunConfig::parse(text, "f.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("f.toml:3:14: rates.control_hz: invalid type"),
            "{e}"
        );
    }

    #[test]
    fn unknown_enum_name_is_named() {
        let text = "[predictor]\nkind = \"lstm\"\n";
        let e = RunConfig::parse(text, "f.toml").unwrap_err().to_string();
        assert!(e.contains("predictor.kind: unknown variant `lstm`"), "{e}");
    }

    #[test]
    fn predictor_kind_is_the_control_type_by_its_cli_name() {
        for k in PredictorKind::ALL {
            let text = format!("[predictor]\nkind = \"{}\"\n", k.name());
            assert_eq!(RunConfig::parse(&text, "f.toml").unwrap().predictor.kind, k);
            let mut c = RunConfig::default();
            c.apply_override("predictor.kind", k.name()).unwrap();
            assert_eq!(c.predictor.kind, k);
        }
        let shown = toml::to_string(&RunConfig::default()).unwrap();
        assert!(shown.contains("kind = \"semi-adaptive\""), "{shown}");
    }

    #[test]
    fn syntax_error_has_a_line() {
        let e = RunConfig::parse("[ssa]\nd_min = = 1\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.toml:2:"), "{e}");
    }

    #[test]
    fn invalid_values_are_named_with_their_line_on_load() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("serocs.toml");
        std::fs::write(&p, "[rates]\nhuman_hz = 20.0\n\n[ssa]\n  d_min = -0.1\n").unwrap();
        let e = RunConfig::load(&p).unwrap_err().to_string();
        assert_eq!(
            e,
            format!("{}:5: ssa.d_min: must be > 0, got -0.1", p.display())
        );
    }

    #[test]
    fn overrides_parse_toml_or_bare_strings() {
        let mut c = RunConfig::default();
        c.apply_override("ssa.d_min", "0.2").unwrap();
        c.apply_override("ssa.q_weights", "[1, 1, 2, 1, 1, 0.5]")
            .unwrap();
        c.apply_override("cfs.horizon", "40").unwrap();
        c.apply_override("human.source", "ros").unwrap();
        c.apply_override("human.topic", "/vision/wrist").unwrap();
        c.apply_override("record.path", "/tmp/run 1.mcap").unwrap();
        c.apply_override("record.enabled", "true").unwrap();
        c.apply_override("human.motions", "[3, 2]").unwrap();
        c.apply_override("rates.control_hz", "250").unwrap(); // integer for a float
        c.apply_override("controller.address", "\"10.0.0.5\"")
            .unwrap();
        assert_eq!(c.ssa.d_min, 0.2);
        assert_eq!(c.ssa.params().q_weight[(2, 2)], 2.0);
        assert_eq!(c.ssa.params().q_weight[(5, 5)], 0.5);
        assert_eq!(c.ssa.params().q_weight[(0, 1)], 0.0);
        assert_eq!(c.cfs.horizon, 40);
        assert_eq!(c.human.source, HumanSource::Ros);
        assert_eq!(c.human.topic, "/vision/wrist");
        assert_eq!(c.record.path, PathBuf::from("/tmp/run 1.mcap"));
        assert!(c.record.enabled);
        assert_eq!(c.human.motions, vec![3, 2]);
        assert_eq!(c.rates.control_hz, 250.0);
        assert_eq!(c.controller.address, "10.0.0.5");
        c.validate().unwrap();
    }

    #[test]
    fn bad_overrides_name_the_key() {
        let mut c = RunConfig::default();
        let e = c.apply_override("ssa.dmin", "0.2").unwrap_err().to_string();
        assert!(
            e.starts_with("--set ssa.dmin=0.2: unknown key `dmin` in [ssa]"),
            "{e}"
        );
        let e = c.apply_override("sa.d_min", "0.2").unwrap_err().to_string();
        assert!(e.contains("unknown section `sa`"), "{e}");
        let e = c.apply_override("d_min", "0.2").unwrap_err().to_string();
        assert!(e.contains("section.field"), "{e}");
        let e = c
            .apply_override("ssa.d_min", "near")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--set: ssa.d_min: invalid type"), "{e}");
        let e = c
            .apply_override("controller.motion_port", "70000")
            .unwrap_err();
        assert!(e.to_string().contains("controller.motion_port"), "{e}");
        let e = c.apply_overrides(&["ssa.d_min"]).unwrap_err().to_string();
        assert!(e.contains("expected key=value"), "{e}");
        assert_eq!(c, RunConfig::default(), "failed overrides change nothing");
    }

    #[test]
    fn from_sources_applies_file_then_flags_then_validates() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(&p, "[ssa]\nd_min = 0.3\n[rates]\ncontrol_hz = 100\n").unwrap();
        let c = RunConfig::from_sources(Some(&p), &["ssa.eta=0.7"]).unwrap();
        assert_eq!(
            (c.ssa.d_min, c.ssa.eta, c.rates.control_hz),
            (0.3, 0.7, 100.0)
        );
        let e = RunConfig::from_sources(Some(&p), &["rates.human_hz=200"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rates.human_hz: must be ≤ rates.control_hz (100), got 200"),
            "{e}"
        );
        let e = RunConfig::from_sources(None::<&Path>, &["ssa.d_min=0"])
            .unwrap_err()
            .to_string();
        assert_eq!(e, "ssa.d_min: must be > 0, got 0");
    }

    #[test]
    fn default_ssa_section_is_the_controllers_default() {
        assert_eq!(SsaConfig::default().params(), SsaParams::default());
        let mut c = RunConfig::default();
        c.ssa.eta = 0.0;
        c.ssa.retreat_scale = 2.0;
        // The control crate's own validation agrees with ours.
        assert!(c.ssa.params().validate().is_err());
        let keys: Vec<_> = validate::issues(&c).into_iter().map(|i| i.key).collect();
        assert_eq!(keys, ["ssa.eta", "ssa.retreat_scale"]);
    }

    #[test]
    fn recorder_options_follow_the_record_section() {
        let mut c = RunConfig::default();
        c.record.chunk_size_kib = 64;
        c.record.flush_interval_s = 0.25;
        c.record.queue_capacity = 100;
        let o = c.record.recorder_options();
        assert_eq!(o.chunk_size, 64 * 1024);
        assert_eq!(o.flush_interval, std::time::Duration::from_millis(250));
        assert_eq!(o.queue_capacity, 100);
        assert_eq!(
            RunConfig::default().record.recorder_options(),
            crate::record::RecorderOptions::default()
        );
    }
}
