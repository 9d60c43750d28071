//! The run configuration of `serocs run`: one TOML file, overridable key by key.
//!
//! * [`RunConfig::default`] is the documented default of every field; docs/serocs.toml is an
//!   annotated copy of it (a test checks they are equal, and another that every key in it
//!   changes what `serocs run` is built with).
//! * The `[ssa]` and `[cfs]` sections *are* the control crate's parameter structs
//!   ([`SsaParams`], [`CfsParams`]), and the predictor's window and RLS factors, the replan rule,
//!   the rates and the fault thresholds become the [`CellConfig`] in one place,
//!   [`RunConfig::cell_config`]. Their ranges are the control crate's, checked by
//!   [`CellConfig::validate`]; [`RunConfig::validate`] adds only the bridge's own keys (ports,
//!   URLs, names, paths, rates in Hz) and the rules between sections.
//! * [`RunConfig::load`] reads a file. Unknown sections and keys are errors, and every error
//!   names its key path and where it was set, e.g.
//!   `serocs.toml:14: ssa.d_min: must be > 0, got -0.1` or
//!   `--set: predictor.past: must be in [1, 16], got 17`.
//! * [`RunConfig::apply_override`] sets one key from a `--set key=value` flag; the value is
//!   TOML (`0.2`, `true`, `"text"`, `[0, 1]`), and a bare word is taken as a string.
//! * [`RunConfig::validate`] checks everything; run it after the last override
//!   ([`RunConfig::from_sources`] does all three and says which problems came from `--set`).
//! * `config::settings` builds what each component of `serocs run` is started with (the
//!   simulated controller, the FANUC client, the human feed, LCM, the ROS node, the recorder,
//!   the loop) from the configuration, without I/O.
//!
//! Paths in the file are used as written (relative to the working directory of `serocs`).

use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serocs_control::cell::CellConfig;
use serocs_control::cfs::CfsParams;
use serocs_control::params::{Bound, CountRange, Range};
use serocs_control::predict::{PredictConfig, PredictorKind};
use serocs_control::ssa::SsaParams;

use crate::human_feed::PlacementKind;

mod locate;
mod settings;
mod validate;

pub use settings::{ControllerLink, HumanFeedSpec, LoopSettings, RosSettings};
pub use validate::Issue;

/// Where the robot's joint states come from and its commands go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerMode {
    /// The built-in simulated controller (serves simple_message on loopback, on ports the
    /// kernel picks).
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
    /// IP address of the controller (mode `fanuc`). Default `127.0.0.1`. The embedded
    /// simulator (mode `sim`) always serves loopback on ephemeral ports.
    pub address: String,
    /// simple_message motion (trajectory relay) port of the controller (mode `fanuc`).
    /// Default 11000.
    pub motion_port: u16,
    /// simple_message state port of the controller (mode `fanuc`). Default 11002.
    pub state_port: u16,
    /// Wire byte order. Default `big`.
    pub endianness: Endianness,
    /// FANUC J2/J3 coupling factor: `J3_fanuc = J3_urdf − factor·J2`, in [−10, 10]
    /// ([`J23_COUPLING`]). Default 1 (LR Mate 200iD/7L).
    pub j23_coupling: f64,
    /// The controller's real speed, a fraction of the URDF velocity limits, in (0, 1].
    /// Default 1. The stock KAREL `ros_relay` ignores the streamed velocity and moves at its
    /// `move_speed` (20 %) times the pendant override: set that here (0.2) for a real
    /// controller. The cell commands for it (`CellConfig::speed_override`); the embedded
    /// simulator's own speed is `sim.speed_override`.
    pub speed_override: f64,
    /// How motion resumes after a link fault: `auto` (bounded retries, then latch) or
    /// `operator` (every fault latches until `reset_fault`). Default `auto`
    /// (docs/faults.md).
    pub resume: ResumeSetting,
}

/// `controller.resume` (the session's [`serocs_control::session::ResumeMode`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResumeSetting {
    /// Retry with a bounded count and backoff, then latch.
    Auto,
    /// Latch every link fault: an operator resets it.
    Operator,
}

/// Allowed J2/J3 coupling factors (`controller.j23_coupling`, `serocs sim-controller
/// --j23-factor`): FANUC arms use 0 or ±1; anything beyond ±10 is a typo, not an arm.
pub const J23_COUPLING: Range = Range::new(Bound::Inclusive(-10.0), Bound::Inclusive(10.0));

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
            resume: ResumeSetting::Auto,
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

/// The `robot.urdf` value that reads the URDF from the ROS parameter `robot_description`
/// instead of a file (a lab whose launch file loads its own URDF, xacro expanded, keeps one
/// copy of it). A file literally named `param` is given as `./param`.
pub const ROBOT_URDF_PARAM: &str = "param";

/// `[task]`: what the robot does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    /// A task file (docs/tasks/fetch.toml shows the format: ordered joint or Cartesian goals
    /// with dwell times, repeating or not). Default empty: the paper's fetching task, compiled
    /// into the binary.
    pub file: PathBuf,
    /// Where the robot's motion comes from: `file` (the task above) or `ros` (the lab's
    /// trajectories: the `joint_trajectory_action` action server and `joint_path_command`;
    /// the robot holds until one arrives). Default `file`.
    pub source: TaskSource,
    /// External trajectories: goal tolerance per joint when a goal gives none, rad.
    pub goal_tolerance_rad: f64,
    /// External trajectories: largest joint error to the path at which the trajectory's time
    /// still advances, rad.
    pub path_tolerance_rad: f64,
    /// External trajectories: longest the arm may wait off its path (a human in the way, a
    /// hold) before the trajectory is aborted, s.
    pub path_timeout_s: f64,
    /// External trajectories: how long after its end a trajectory may still reach its goal
    /// when the goal gives no goal_time_tolerance, s.
    pub goal_time_tolerance_s: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        let p = serocs_control::trajectory::FollowParams::default();
        Self {
            file: PathBuf::new(),
            source: TaskSource::File,
            goal_tolerance_rad: p.goal_tolerance,
            path_tolerance_rad: p.path_tolerance,
            path_timeout_s: p.path_timeout,
            goal_time_tolerance_s: p.goal_time_tolerance,
        }
    }
}

/// Where the robot's motion comes from (`task.source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TaskSource {
    /// The task file (or the built-in fetching task).
    #[default]
    File,
    /// The lab's trajectories over ROS 1.
    Ros,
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
    /// ROS topic of the wrist point (source `ros`). Default `human/right_wrist`: relative, so
    /// it follows the node's namespace (`<node ns=...>`) and roslaunch remaps of
    /// `human/right_wrist` apply to it, like `human/action` (an absolute default escaped both).
    pub topic: String,
    /// Frame the ROS wrist points are used in: points in another frame are transformed with
    /// the lab's `/tf` and `/tf_static`, and rejected only when no transform exists. Default
    /// `base_link`.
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
    /// Frame rate of a human_assembly recording, Hz, in (0, 1000] ([`RATE_HZ`]; undocumented
    /// upstream). Default 20.
    pub frame_rate_hz: f64,
    /// Action labels (0–3) the simulated human performs in order (source `sim`), at most
    /// [`MAX_MOTIONS`]. Default `[0, 1, 2, 3]`.
    pub motions: Vec<u8>,
    /// Lower corner of the box every observation must lie in, `base_link`, m
    /// ([`CellConfig::human_workspace_min`]). Default (−2, −2, −1.5).
    pub workspace_min: [f64; 3],
    /// Upper corner of that box, m ([`CellConfig::human_workspace_max`]). Default (3, 2, 2.5).
    pub workspace_max: [f64; 3],
    /// Fastest plausible wrist motion between two observations, m/s, > 0
    /// ([`CellConfig::human_max_speed`]). Default 3.
    pub max_speed_mps: f64,
    /// Tracker noise allowed on top of the speed bound between two observations, m, ≥ 0
    /// ([`CellConfig::human_jump_tolerance`]). Default 0.05.
    pub jump_tolerance_m: f64,
    /// Largest lead of a tracker's clock over serocs' that is estimated and corrected, s,
    /// in [0, 1] (sources `ros`, `lcm`; `serocs_bridge::human_clock`). Default 0.05.
    pub max_clock_lead_s: f64,
    /// Seed of the simulated human's variability. Default 0.
    pub seed: u64,
}

impl Default for HumanConfig {
    fn default() -> Self {
        let cell = CellConfig::default();
        Self {
            source: HumanSource::Sim,
            topic: crate::ros1::human_input::WRIST_TOPIC.into(),
            frame: "base_link".into(),
            channel: crate::lcm::channel::HUMAN_INPUT.into(),
            csv: PathBuf::new(),
            placement: PlacementKind::Auto,
            anchor: serocs_control::data::synthetic::REST.into(),
            frame_rate_hz: serocs_control::data::human_assembly::DEFAULT_FRAME_RATE_HZ,
            motions: vec![0, 1, 2, 3],
            seed: 0,
            workspace_min: cell.human_workspace_min,
            workspace_max: cell.human_workspace_max,
            max_speed_mps: cell.human_max_speed,
            jump_tolerance_m: cell.human_jump_tolerance,
            max_clock_lead_s: crate::human_feed::MAX_CLOCK_LEAD_S,
        }
    }
}

/// `[predictor]`: human motion prediction. `past`, `future`, `lambda1` and `lambda2` become
/// the control crate's [`PredictConfig`] (the λ pair for both RLS-PAA filters) in
/// [`RunConfig::cell_config`], whose ranges they must meet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictorConfig {
    /// `none`, `lr`, `lr-rls`, `nn` or `semi-adaptive`. Default `semi-adaptive` (the paper's
    /// best model).
    #[serde(with = "serocs_control::predict::kind_by_name")]
    pub kind: PredictorKind,
    /// Model file written by `serocs train`. Default empty: the pre-trained model shipped in
    /// the binary (N = M = 3 at 20 Hz), or a training at start-up when `train_at_start`.
    pub model: PathBuf,
    /// Train the models at start-up on the shipped synthetic set instead of using the shipped
    /// pre-trained model (13–19 s of training on a start-up thread while the node is already
    /// live, publishing the robot and holding it); needed when `past`, `future` or
    /// `rates.human_hz` differ from the shipped model's and no `model` file is given.
    /// Ignored when `model` is set. Default false.
    pub train_at_start: bool,
    /// Past observations N fed to the predictor, samples, in [1, 16]
    /// ([`PredictConfig::PAST`]). Default 3 (the paper).
    pub past: usize,
    /// Predicted future steps M, samples, in [1, 8] ([`PredictConfig::FUTURE`]). Default 3
    /// (the paper).
    pub future: usize,
    /// RLS-PAA forgetting factor λ1, in (0, 1] ([`RlsConfig::LAMBDA1`](serocs_control::predict::RlsConfig::LAMBDA1)). Default 0.998.
    pub lambda1: f64,
    /// RLS-PAA gain weight λ2, in [0, 2) ([`RlsConfig::LAMBDA2`](serocs_control::predict::RlsConfig::LAMBDA2)); 0 with λ1 = 1 is the
    /// paper's constant adaptation gain. Default 1.
    pub lambda2: f64,
}

impl Default for PredictorConfig {
    fn default() -> Self {
        let p = PredictConfig::paper();
        Self {
            kind: PredictorKind::SemiAdaptive,
            model: PathBuf::new(),
            train_at_start: false,
            past: p.past,
            future: p.future,
            lambda1: p.nn_rls.lambda1,
            lambda2: p.nn_rls.lambda2,
        }
    }
}

/// `[replan]`: when the cell re-plans with CFS, and where the solve runs. The first two
/// become [`CellConfig::replan_distance`] and [`CellConfig::replan_interval`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplanConfig {
    /// Re-plan when the human–robot distance falls below this, m, ≥ 0 (the paper's rule; a
    /// new goal or a spent plan always re-plans, so 0 leaves only those and contact).
    /// Default 0.35.
    pub distance: f64,
    /// Least time between distance-triggered re-plans, s, > 0. Default 0.5.
    pub interval: f64,
    /// Solve re-plans inside the control tick, as the study does, instead of on the planner
    /// thread. Only for comparisons: a solve takes several 250 Hz periods. Default false.
    pub in_tick: bool,
}

impl Default for ReplanConfig {
    fn default() -> Self {
        let c = CellConfig::default();
        Self {
            distance: c.replan_distance,
            interval: c.replan_interval,
            // `serocs run` plans on its planner thread; the cell's own default (in the tick)
            // is the study's.
            in_tick: false,
        }
    }
}

/// `[rates]`: loop rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RatesConfig {
    /// Control loop, Hz, in [1, 1000] ([`CONTROL_HZ`]). Default 125.
    pub control_hz: f64,
    /// Human tracking, Hz, in (0, 1000] ([`RATE_HZ`]) and ≤ control_hz. Default 20.
    pub human_hz: f64,
}

/// Allowed control rates, Hz (`rates.control_hz`, `serocs experiment --rate-hz`): below 1 Hz
/// the safety controller's one-period look-ahead spans more than a human reach, and above
/// 1 kHz the loop only re-sends the same setpoint between controller states (every 24 ms).
pub const CONTROL_HZ: Range = Range::new(Bound::Inclusive(1.0), Bound::Inclusive(1000.0));

/// Allowed rates of a human source, Hz (`rates.human_hz`, which is also ≤ `rates.control_hz`,
/// and `human.frame_rate_hz`): above 1 kHz no tracker delivers a wrist and the predictor's
/// sample period would be below the control loop's; a rate must be > 0.
pub const RATE_HZ: Range = Range::new(Bound::Exclusive(0.0), Bound::Inclusive(1000.0));

/// Longest `human.motions` list: the simulated human cycles through it, so a list longer than
/// this repeats itself; the bound keeps the configuration's own memory small.
pub const MAX_MOTIONS: usize = 1024;

/// Most `faults.inject` drills (plus the `--inject` flags, checked when the drills are built):
/// every drill is checked every tick.
pub const MAX_INJECTIONS: usize = 256;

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
    /// LCM provider URL. Default empty: `LCM_DEFAULT_URL` from the environment, else
    /// `udpm://239.255.76.67:7667?ttl=0` (multicast, this host only). A value here (file or
    /// `--set`) wins over the environment.
    pub url: String,
    /// Prefix of every channel serocs publishes or receives (`CELL2_` gives
    /// `CELL2_SEROCS_ROBOT_STATE`), so several cells share one LCM network. Default empty.
    pub channel_prefix: String,
    /// `.lcmlog` file every published message is also written to, as lcm-logger would (by the
    /// publisher's thread, behind its drop-oldest queue). Default empty: no log.
    pub log_path: PathBuf,
}

impl Default for LcmConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            url: String::new(),
            channel_prefix: String::new(),
            log_path: PathBuf::new(),
        }
    }
}

/// `[ros]`: the ROS 1 node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RosConfig {
    /// Run the ROS 1 node. Default true.
    pub enabled: bool,
    /// The ROS master. Default empty: `ROS_MASTER_URI` from the environment, else
    /// `http://127.0.0.1:11311`. A value here (file or `--set`) wins over the environment;
    /// `__master:=` wins over both.
    pub master_uri: String,
    /// Node name. Default `serocs`.
    pub node_name: String,
    /// Namespace the node's relative names resolve in. Default `/`.
    pub namespace: String,
    /// Rate of `/diagnostics`, Hz, in [1, 10]. Default 2 (diagnostic_aggregator's rate;
    /// at the control rate it would be most of a bag's bytes).
    pub diagnostics_hz: f64,
    /// Who publishes the robot's link frames on `/tf`. Default `serocs`.
    pub tf_links: TfLinks,
}

/// `ros.tf_links`: the one publisher of the robot's link frames. Two publishers of the same
/// child frames make tf2 jump between them, so a lab that runs its own
/// `robot_state_publisher` (from `robot_description` and serocs' `/joint_states`) turns
/// serocs' link frames off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TfLinks {
    /// serocs publishes every link frame (forward kinematics of the measured joints) on `/tf`
    /// and the URDF's fixed frames on `/tf_static`.
    #[default]
    Serocs,
    /// serocs publishes no robot frame on `/tf` or `/tf_static`, only `/joint_states` (and
    /// the human frames); the lab's robot_state_publisher turns them and the URDF into the
    /// link frames and the fixed frames.
    RobotStatePublisher,
}

/// The ROS master when neither the configuration nor `ROS_MASTER_URI` names one.
pub const DEFAULT_MASTER_URI: &str = "http://127.0.0.1:11311";

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            master_uri: String::new(),
            node_name: "serocs".into(),
            namespace: "/".into(),
            diagnostics_hz: 2.0,
            tf_links: TfLinks::Serocs,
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
    /// Target chunk size, KiB, in [1, 65536] ([`CHUNK_SIZE_KIB`]). Default 4096.
    pub chunk_size_kib: u64,
    /// Close a chunk at least this often, s, in [0.001, 3600] ([`FLUSH_INTERVAL_S`]; bounds
    /// the loss on a crash). Default 1.
    pub flush_interval_s: f64,
    /// Messages buffered in front of the recording thread, in [1, 1048576]
    /// ([`RECORD_QUEUE`]). Default 8192.
    pub queue_capacity: usize,
    /// lz4-compress chunks. Default true.
    pub compress: bool,
}

/// Allowed MCAP chunk sizes, KiB: a chunk is held in memory until it is written, so 64 MiB
/// bounds that buffer.
pub const CHUNK_SIZE_KIB: CountRange = CountRange::new(1, 65536);

/// Allowed chunk flush intervals, s: what [`RecordConfig::recorder_options`] can represent
/// (the recorder checks its clock at millisecond resolution; an hour is the longest loss on a
/// crash worth allowing).
pub const FLUSH_INTERVAL_S: Range = Range::new(Bound::Inclusive(1e-3), Bound::Inclusive(3600.0));

/// Allowed recorder queue lengths, messages: the queue is allocated up front.
pub const RECORD_QUEUE: CountRange = CountRange::new(1, 1 << 20);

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
    /// a margin growing at the human speed bound, s, in (0, 60] ([`CellConfig::human_stale_after`]).
    /// Default 0.25.
    pub human_stale_after_s: f64,
    /// Human tracking older than this is lost: the robot stops, s, in (0, 60], ≥ human_stale_after_s
    /// ([`CellConfig::human_lost_after`]). Default 1.0.
    pub human_lost_after_s: f64,
    /// A robot state older than this is stale: the robot holds until a fresh one, s, in (0, 1]
    /// ([`CellConfig::state_stale_after`]). Default 0.1.
    pub state_stale_after_s: f64,
    /// Fault drills, each `KIND@T[+DUR]` in seconds of session time (see docs/faults.md), at
    /// most [`MAX_INJECTIONS`]. Default none.
    pub inject: Vec<String>,
}

impl Default for FaultsConfig {
    fn default() -> Self {
        let c = CellConfig::default();
        Self {
            human_stale_after_s: c.human_stale_after,
            human_lost_after_s: c.human_lost_after,
            state_stale_after_s: c.state_stale_after,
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
    /// Stop after this long, s, in [0, 31536000] ([`DURATION_S`]); 0 runs until Ctrl-C.
    /// Default 0.
    pub duration_s: f64,
    /// Print a one-line status on stderr while running. Default true.
    pub status_line: bool,
    /// SCHED_FIFO priority of the control thread, 1–99; 0 keeps it time-shared. Without the
    /// permission the run warns and goes on time-shared. Default 40.
    pub realtime_priority: u8,
}

/// Allowed session lengths, s (`run.duration_s`, `serocs run --duration`, `serocs
/// sim-controller --duration`): a year, which a `Duration` holds and no session needs.
pub const DURATION_S: Range = Range::new(Bound::Inclusive(0.0), Bound::Inclusive(31_536_000.0));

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
    /// `[task]`.
    pub task: TaskConfig,
    /// `[human]`.
    pub human: HumanConfig,
    /// `[predictor]`.
    pub predictor: PredictorConfig,
    /// `[ssa]`: the safety controller's parameters, as the control crate defines them.
    pub ssa: SsaParams,
    /// `[cfs]`: the planner's parameters, as the control crate defines them.
    pub cfs: CfsParams,
    /// `[replan]`.
    pub replan: ReplanConfig,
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
    /// `[sim]`: the embedded simulated controller (mode `sim`).
    pub sim: SimSection,
}

/// `[sim]`: how the embedded simulated controller differs from the URDF's arm, to rehearse a
/// real controller's behaviour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSection {
    /// The fraction of each joint's URDF range the simulated controller accepts, around the
    /// start pose, in (0, 1] ([`JOINT_RANGE_SCALE`]): below 1 it behaves as a controller with
    /// user soft limits tighter than the URDF, answering FAILURE to a point outside them.
    /// Default 1.
    pub joint_range_scale: f64,
    /// The simulated controller's real speed, a fraction of the URDF velocity limits, in
    /// (0, 1]: 0.2 is the stock KAREL driver's fixed 20 %. Independent of
    /// `controller.speed_override` (what the cell commands for), so a mismatch can be
    /// rehearsed. Default 1.
    pub speed_override: f64,
}

impl Default for SimSection {
    fn default() -> Self {
        Self {
            joint_range_scale: 1.0,
            speed_override: 1.0,
        }
    }
}

/// Allowed `sim.joint_range_scale`.
pub const JOINT_RANGE_SCALE: Range = Range::new(Bound::Exclusive(0.0), Bound::Inclusive(1.0));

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
        Self::from_sources::<&str>(Some(path), &[])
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
            let mut message = e.message().trim().to_string();
            if let Some(hint) = key.as_deref().and_then(moved) {
                message.push_str(&format!(" ({hint})"));
            }
            ConfigError::Parse {
                origin: origin.to_string(),
                line,
                column,
                key,
                message,
            }
        })
    }

    /// Sets one key (`section.field`, or deeper: `ssa.radii.wrist`) from a `--set` value. The
    /// value is parsed as TOML; a bare word (`ros`, `/tmp/run.mcap`) is taken as a string.
    /// Does not validate: call [`validate`](Self::validate) after the last override.
    pub fn apply_override(&mut self, key: &str, value: &str) -> Result<(), ConfigError> {
        let bad = |message: String| ConfigError::BadOverride {
            flag: format!("{key}={value}"),
            message,
        };
        let path: Vec<&str> = key.split('.').collect();
        if path.len() < 2 || path.iter().any(|p| p.is_empty()) {
            return Err(bad(
                "the key must be `section.field`, e.g. `ssa.d_min` or `ssa.radii.wrist`".into(),
            ));
        }
        let table = toml::Table::try_from(&*self).map_err(|e| bad(e.to_string()))?;
        let Some(toml::Value::Table(first)) = table.get(path[0]) else {
            return Err(bad(format!(
                "unknown section `{}` (sections: {})",
                path[0],
                SECTIONS.join(", ")
            )));
        };
        let mut current: &toml::Table = first;
        for (depth, field) in path.iter().enumerate().skip(1) {
            let here = path[..depth].join(".");
            match current.get(*field) {
                None => {
                    let mut known: Vec<_> = current.keys().map(String::as_str).collect();
                    known.sort_unstable();
                    let hint = moved(key).map(|h| format!("; {h}")).unwrap_or_default();
                    return Err(bad(format!(
                        "unknown key `{field}` in [{here}] (keys: {}){hint}",
                        known.join(", ")
                    )));
                }
                Some(toml::Value::Table(t)) if depth + 1 < path.len() => current = t,
                Some(_) if depth + 1 < path.len() => {
                    return Err(bad(format!("`{here}.{field}` is a value, not a table")));
                }
                Some(_) => {}
            }
        }
        // The TOML reading's complaint is the telling one (`70000` for a u16 says "integer
        // 70000", not "expected u16, got a string").
        let mut first_error: Option<String> = None;
        for candidate in override_values(value) {
            let mut attempt = table.clone();
            set_path(&mut attempt, &path, candidate);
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
            let (k, v) = split_flag(flag.as_ref())?;
            self.apply_override(k, v)?;
        }
        Ok(())
    }

    /// The file (or the defaults when `path` is `None`), then the `--set` flags, then
    /// validation: what `serocs run --config FILE --set k=v…` uses. A problem with a key a flag
    /// set is reported at `--set`, one with a key of the file at its `file:line`.
    pub fn from_sources<S: AsRef<str>>(
        path: Option<&Path>,
        flags: &[S],
    ) -> Result<Self, ConfigError> {
        let (mut config, file) = match path {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Io {
                    path: p.to_path_buf(),
                    source,
                })?;
                let origin = p.display().to_string();
                (Self::parse(&text, &origin)?, Some((text, origin)))
            }
            None => (Self::default(), None),
        };
        config.apply_overrides(flags)?;
        let set: Vec<String> = flags
            .iter()
            .filter_map(|f| split_flag(f.as_ref()).ok())
            .map(|(k, _)| k.to_string())
            .collect();
        config.validate().map_err(|e| {
            let file = file.as_ref().map(|(t, o)| (t.as_str(), o.as_str()));
            locate::place_issues(e, file, &set)
        })?;
        Ok(config)
    }

    /// Checks every range and cross-field rule; reports all problems at once, each naming its
    /// key (`ssa.d_min: must be > 0, got -0.1`), in file order. The bridge's own keys are
    /// checked here; everything that becomes the [`CellConfig`] is checked by
    /// [`CellConfig::validate`] on what [`cell_config`](Self::cell_config) builds, its keys
    /// named as in this file.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut issues = validate::issues(self);
        let mut reported: BTreeSet<String> = issues.iter().map(|i| i.key.clone()).collect();
        if let Err(errors) = self.cell_config(self.predictor.kind).validate() {
            for e in errors {
                let key = file_key(&e.key);
                // A key the bridge already faulted (a rate, in Hz, becomes a period) or the
                // λ pair reported for both RLS filters is named once.
                if reported.insert(key.clone()) {
                    issues.push(Issue {
                        key,
                        message: rename_keys(&e.message),
                        location: None,
                    });
                }
            }
        }
        issues.sort_by_key(|i| section_index(&i.key));
        if issues.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid(issues))
        }
    }

    /// The cell configuration these settings mean, for predictor `kind` (the
    /// `predictor.kind` key, or the `--predictor` flag that overrides it). The one place the
    /// file's keys become the control crate's [`CellConfig`]; [`CELL_KEYS`] names, for the
    /// messages, which file key each field comes from. Everything the file does not set
    /// keeps the cell's default.
    pub fn cell_config(&self, kind: PredictorKind) -> CellConfig {
        let mut c = CellConfig {
            period: 1.0 / self.rates.control_hz,
            predictor: kind,
            ssa: self.ssa.clone(),
            cfs: self.cfs.clone(),
            replan_distance: self.replan.distance,
            replan_interval: self.replan.interval,
            plan_in_tick: self.replan.in_tick,
            human_stale_after: self.faults.human_stale_after_s,
            human_lost_after: self.faults.human_lost_after_s,
            state_stale_after: self.faults.state_stale_after_s,
            human_workspace_min: self.human.workspace_min,
            human_workspace_max: self.human.workspace_max,
            human_max_speed: self.human.max_speed_mps,
            human_jump_tolerance: self.human.jump_tolerance_m,
            speed_override: self.controller.speed_override,
            ..CellConfig::default()
        };
        let p = &mut c.predict;
        p.past = self.predictor.past;
        p.future = self.predictor.future;
        p.sample_period = 1.0 / self.rates.human_hz;
        for rls in [&mut p.linear_rls, &mut p.nn_rls] {
            rls.lambda1 = self.predictor.lambda1;
            rls.lambda2 = self.predictor.lambda2;
        }
        c
    }
}

/// Where [`RunConfig::cell_config`] takes each [`CellConfig`] key from, when it is not the
/// same path (`ssa.…` and `cfs.…` are the file's sections as they are): the cell key, then
/// the file key. A problem [`CellConfig::validate`] finds is reported under the file key.
pub const CELL_KEYS: [(&str, &str); 18] = [
    ("period", "rates.control_hz"),
    ("predictor", "predictor.kind"),
    ("predict.past", "predictor.past"),
    ("predict.future", "predictor.future"),
    ("predict.sample_period", "rates.human_hz"),
    ("predict.linear_rls.lambda1", "predictor.lambda1"),
    ("predict.nn_rls.lambda1", "predictor.lambda1"),
    ("predict.linear_rls.lambda2", "predictor.lambda2"),
    ("predict.nn_rls.lambda2", "predictor.lambda2"),
    ("replan_distance", "replan.distance"),
    ("replan_interval", "replan.interval"),
    ("human_stale_after", "faults.human_stale_after_s"),
    ("human_lost_after", "faults.human_lost_after_s"),
    ("state_stale_after", "faults.state_stale_after_s"),
    ("human_workspace_min", "human.workspace_min"),
    ("human_workspace_max", "human.workspace_max"),
    ("human_max_speed", "human.max_speed_mps"),
    ("human_jump_tolerance", "human.jump_tolerance_m"),
];

/// The file key of cell key `cell_key` (`predict.past` → `predictor.past`; `ssa.d_min` stays).
/// A key the file cannot set (a fixed cell setting) is shown as `cell.<key>`.
fn file_key(cell_key: &str) -> String {
    // An element of an array key (`human_workspace_max[2]`) keeps its index.
    let (base, index) = cell_key.split_at(cell_key.find('[').unwrap_or(cell_key.len()));
    if let Some((_, f)) = CELL_KEYS.iter().find(|(c, _)| *c == base) {
        return format!("{f}{index}");
    }
    if cell_key.starts_with("ssa.") || cell_key.starts_with("cfs.") {
        return cell_key.to_string();
    }
    format!("cell.{cell_key}")
}

/// A control message that names another cell key (`must be ≥ human_stale_after (0.25)`)
/// names the file key instead.
fn rename_keys(message: &str) -> String {
    let is_word = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '.';
    let mut out = message.to_string();
    // Only identifiers: "period" or "predictor" are also plain words of a message.
    for (cell, file) in CELL_KEYS.iter().filter(|(c, _)| c.contains('_')) {
        let mut from = 0;
        while let Some(pos) = out[from..].find(cell).map(|p| p + from) {
            let end = pos + cell.len();
            let before = out[..pos].chars().next_back().is_some_and(is_word);
            let after = out[end..].chars().next().is_some_and(is_word);
            if before || after {
                from = end;
            } else {
                out.replace_range(pos..end, file);
                from = pos + file.len();
            }
        }
    }
    out
}

/// Keys an older configuration may still use, and what became of them.
const MOVED: [(&str, &str); 5] = [
    (
        "ssa.wrist_radius",
        "now `radii = { wrist = …, forearm = … }` in [ssa], --set ssa.radii.wrist=…",
    ),
    (
        "ssa.forearm_radius",
        "now `radii = { wrist = …, forearm = … }` in [ssa], --set ssa.radii.forearm=…",
    ),
    ("cfs.replan_distance", "now `distance` in [replan]"),
    ("cfs.replan_interval", "now `interval` in [replan]"),
    ("cfs.in_tick", "now `in_tick` in [replan]"),
];

fn moved(key: &str) -> Option<&'static str> {
    MOVED.iter().find(|(k, _)| *k == key).map(|(_, h)| *h)
}

/// The section names, in file order.
pub const SECTIONS: [&str; 14] = [
    "controller",
    "robot",
    "task",
    "human",
    "predictor",
    "ssa",
    "cfs",
    "replan",
    "rates",
    "lcm",
    "ros",
    "record",
    "faults",
    "run",
];

/// Position of a key's section in the file (unknown sections last), to report in file order.
fn section_index(key: &str) -> usize {
    let section = key.split(['.', '[']).next().unwrap_or(key);
    SECTIONS
        .iter()
        .position(|s| *s == section)
        .unwrap_or(SECTIONS.len())
}

/// `key=value` of a `--set` flag, trimmed.
fn split_flag(flag: &str) -> Result<(&str, &str), ConfigError> {
    flag.split_once('=')
        .map(|(k, v)| (k.trim(), v.trim()))
        .ok_or_else(|| ConfigError::BadOverride {
            flag: flag.to_string(),
            message: "expected key=value".into(),
        })
}

/// Puts `value` at `path` in `table` (every table on the way exists: checked by the caller).
fn set_path(table: &mut toml::Table, path: &[&str], value: toml::Value) {
    match path {
        [] => {}
        [last] => {
            table.insert((*last).to_string(), value);
        }
        [first, rest @ ..] => {
            if let Some(toml::Value::Table(t)) = table.get_mut(*first) {
                set_path(t, rest, value);
            }
        }
    }
}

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
        let text = "[ssa]\nradii = { wrist = \"big\" }\n";
        let e = RunConfig::parse(text, "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml:2:"), "{e}");
        assert!(e.contains("ssa.radii: invalid type"), "{e}");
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
        c.apply_override("ssa.radii.wrist", "0.1").unwrap();
        c.apply_override("cfs.radii", "{ wrist = 0.12, forearm = 0.07 }")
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
        assert_eq!(c.ssa.q_weight[(2, 2)], 2.0);
        assert_eq!(c.ssa.q_weight[(5, 5)], 0.5);
        assert_eq!(c.ssa.q_weight[(0, 1)], 0.0);
        assert_eq!(c.ssa.radii.wrist, 0.1);
        assert_eq!(c.cfs.radii.forearm, 0.07);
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
            .apply_override("ssa.radii.elbow", "0.1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown key `elbow` in [ssa.radii]"), "{e}");
        let e = c
            .apply_override("ssa.d_min.x", "0.1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`ssa.d_min` is a value, not a table"), "{e}");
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
    fn keys_that_moved_or_went_say_so() {
        let mut c = RunConfig::default();
        let e = c
            .apply_override("cfs.in_tick", "true")
            .unwrap_err()
            .to_string();
        assert!(e.contains("now `in_tick` in [replan]"), "{e}");
        let e = RunConfig::parse("[ssa]\nwrist_radius = 0.1\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("f.toml:2:1: ssa.wrist_radius: unknown field `wrist_radius`"),
            "{e}"
        );
        assert!(e.contains("radii = { wrist"), "{e}");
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
        assert_eq!(
            e,
            "--set: rates.human_hz: must be ≤ rates.control_hz (100), got 200"
        );
        let e = RunConfig::from_sources(None::<&Path>, &["ssa.d_min=0"])
            .unwrap_err()
            .to_string();
        assert_eq!(e, "--set: ssa.d_min: must be > 0, got 0");
        // A flag overriding a key of the file is where the value came from.
        let e = RunConfig::from_sources(Some(&p), &["ssa.d_min=-1"])
            .unwrap_err()
            .to_string();
        assert_eq!(e, "--set: ssa.d_min: must be > 0, got -1");
    }

    /// The disagreements of issue #11: each one answered once, by the control crate's rule,
    /// with the key and where it was set.
    #[test]
    fn the_config_accepts_exactly_what_control_accepts() {
        let set = |flag: &str| RunConfig::from_sources(None::<&Path>, &[flag]);
        let err = |flag: &str| set(flag).unwrap_err().to_string();
        // cfs.horizon: the planner's 63, not the telemetry's 64.
        assert!(set("cfs.horizon=63").is_ok());
        assert_eq!(
            err("cfs.horizon=64"),
            "--set: cfs.horizon: must be in [2, 63], got 64"
        );
        // predictor.past: the predictor's 16, one message style for every bad value.
        assert!(set("predictor.past=16").is_ok());
        assert_eq!(
            err("predictor.past=17"),
            "--set: predictor.past: must be in [1, 16], got 17"
        );
        assert_eq!(
            err("predictor.past=1001"),
            "--set: predictor.past: must be in [1, 16], got 1001"
        );
        // predictor.lambda2: the paper's constant gain (0) is accepted, 2 and 3 are not; the
        // pair set for both RLS filters is reported once.
        let c = RunConfig::from_sources(
            None::<&Path>,
            &["predictor.lambda1=1", "predictor.lambda2=0"],
        )
        .unwrap();
        let cell = c.cell_config(c.predictor.kind);
        assert_eq!(
            cell.predict.nn_rls,
            serocs_control::predict::RlsConfig::CONSTANT_GAIN
        );
        assert_eq!(cell.predict.linear_rls.lambda2, 0.0);
        for bad in ["2", "3"] {
            assert_eq!(
                err(&format!("predictor.lambda2={bad}")),
                format!("--set: predictor.lambda2: must be in [0, 2), got {bad}")
            );
        }
        // And what control refused after the models were trained is refused at once.
        assert_eq!(
            err("predictor.future=9"),
            "--set: predictor.future: must be in [1, 8], got 9"
        );
    }

    #[test]
    fn every_cell_key_is_reported_under_its_file_key() {
        let cases = [
            ("predictor.past", "0"),
            ("predictor.future", "0"),
            ("predictor.lambda1", "1.5"),
            ("predictor.lambda2", "-1"),
            ("replan.distance", "-1"),
            ("replan.interval", "0"),
            ("faults.human_stale_after_s", "0"),
            ("faults.human_lost_after_s", "-1"),
            ("faults.state_stale_after_s", "0"),
            ("ssa.radii.wrist", "-1"),
            ("ssa.q_weights", "[1, 1, 0, 1, 1, 1]"),
            ("cfs.tolerance", "0"),
            ("cfs.radii.forearm", "nan"),
        ];
        for (key, bad) in cases {
            let mut c = RunConfig::default();
            c.apply_override(key, bad).unwrap();
            let Err(ConfigError::Invalid(issues)) = c.validate() else {
                panic!("{key} = {bad} was accepted");
            };
            let keys: Vec<_> = issues.iter().map(|i| i.key.as_str()).collect();
            let want = if key == "ssa.q_weights" {
                "ssa.q_weights[2]"
            } else {
                key
            };
            assert_eq!(keys, [want], "{key} = {bad}");
        }
        // Every mapped file key exists in the file's form, and every mapping is one a test
        // above or `the_config_accepts_exactly_what_control_accepts` exercises.
        let table = toml::Table::try_from(RunConfig::default()).unwrap();
        for (cell, file) in CELL_KEYS {
            let (section, field) = file.split_once('.').unwrap();
            assert!(
                table[section].as_table().unwrap().contains_key(field),
                "{cell} → {file}"
            );
        }
        // A cross-field message names the file's keys.
        let mut c = RunConfig::default();
        c.faults.human_lost_after_s = 0.1;
        assert_eq!(
            c.validate().unwrap_err().to_string(),
            "faults.human_lost_after_s: must be ≥ faults.human_stale_after_s (0.25), got 0.1"
        );
    }

    #[test]
    fn problems_from_the_file_and_the_flags_come_in_file_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(
            &p,
            "[cfs]\ndt = 0.1\nhorizon = 64\n[run]\nduration_s = -1\n",
        )
        .unwrap();
        let e = RunConfig::from_sources(Some(&p), &["predictor.past=17"])
            .unwrap_err()
            .to_string();
        let f = p.display();
        assert_eq!(
            e,
            format!(
                "--set: predictor.past: must be in [1, 16], got 17\n\
                 {f}:3: cfs.horizon: must be in [2, 63], got 64\n\
                 {f}:5: run.duration_s: must be in [0, 31536000], got -1"
            )
        );
    }

    #[test]
    fn cell_config_is_what_the_file_says_and_the_cells_defaults_otherwise() {
        let d = RunConfig::default();
        let cell = CellConfig::default();
        let c = d.cell_config(PredictorKind::LinearRls);
        assert_eq!(c.predictor, PredictorKind::LinearRls);
        assert_eq!(c.period, 1.0 / d.rates.control_hz);
        assert_eq!(c.predict.sample_period, 1.0 / d.rates.human_hz);
        assert_eq!(c.ssa, d.ssa);
        assert_eq!(c.cfs, d.cfs);
        assert!(!c.plan_in_tick, "serocs run plans on its planner thread");
        // Everything else is the cell's and the predictor's default: one default per value.
        let c = CellConfig {
            plan_in_tick: cell.plan_in_tick,
            period: cell.period,
            predictor: cell.predictor,
            ..c
        };
        assert_eq!(c, cell);

        let mut r = RunConfig::default();
        r.rates.control_hz = 250.0;
        r.rates.human_hz = 10.0;
        r.predictor.lambda1 = 0.99;
        r.predictor.lambda2 = 0.5;
        r.replan.distance = 0.4;
        r.faults.state_stale_after_s = 0.2;
        let c = r.cell_config(PredictorKind::SemiAdaptive);
        assert_eq!(c.period, 0.004);
        assert_eq!(c.predict.sample_period, 0.1);
        assert_eq!(
            (c.predict.linear_rls.lambda1, c.predict.nn_rls.lambda2),
            (0.99, 0.5)
        );
        assert_eq!(c.replan_distance, 0.4);
        assert_eq!(c.state_stale_after, 0.2);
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

    /// Keys that take any finite value of their sign without costing memory or time, and
    /// why; every other numeric key refuses an absurd value (issue #17, defect 5).
    const UNBOUNDED_ABOVE: [(&str, &str); 24] = [
        ("human.seed", "a seed: every value is a valid one"),
        (
            "human.max_speed_mps",
            "the gate's speed bound: larger lets more through, costs nothing",
        ),
        (
            "human.jump_tolerance_m",
            "the gate's noise allowance: larger lets more through, costs nothing",
        ),
        ("ssa.d_min", "larger only keeps the arm farther away"),
        (
            "ssa.k_phi",
            "larger only makes the safety index more cautious",
        ),
        (
            "ssa.eta",
            "larger only makes the safety controller step in sooner",
        ),
        ("ssa.q_weights", "a metric weight: scale-free"),
        ("ssa.radii.wrist", "larger only keeps the arm farther away"),
        (
            "ssa.radii.forearm",
            "larger only keeps the arm farther away",
        ),
        (
            "ssa.resume_after_s",
            "larger only keeps a protective stop longer",
        ),
        (
            "cfs.dt",
            "the plan's step: the horizon (bounded) fixes the work",
        ),
        ("cfs.w_goal", "a cost weight: scale-free"),
        ("cfs.w_terminal", "a cost weight: scale-free"),
        ("cfs.w_vel", "a cost weight: scale-free"),
        ("cfs.w_acc", "a cost weight: scale-free"),
        (
            "cfs.static_clearance",
            "larger only keeps the plan farther from obstacles",
        ),
        (
            "cfs.human_clearance",
            "larger only keeps the plan farther from the human",
        ),
        (
            "cfs.radii.wrist",
            "larger only keeps the plan farther from the human",
        ),
        (
            "cfs.radii.forearm",
            "larger only keeps the plan farther from the human",
        ),
        (
            "cfs.separation_speed",
            "a rate the clearance may grow at: larger costs nothing",
        ),
        (
            "cfs.tolerance",
            "larger only stops the iterations (bounded) sooner",
        ),
        (
            "cfs.cost_tolerance",
            "larger only stops the iterations (bounded) sooner",
        ),
        (
            "replan.distance",
            "larger replans at every replan.interval, no more often",
        ),
        ("replan.interval", "larger replans less often"),
    ];

    /// Every numeric leaf key of the file (array keys by their first element).
    fn numeric_keys() -> Vec<(String, bool)> {
        fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<(String, bool)>) {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(inner) => walk(&key, inner, out),
                    toml::Value::Integer(_) => out.push((key, true)),
                    toml::Value::Float(_) => out.push((key, false)),
                    toml::Value::Array(a) => match a.first() {
                        Some(toml::Value::Integer(_)) => out.push((key, true)),
                        Some(toml::Value::Float(_)) => out.push((key, false)),
                        _ => {}
                    },
                    _ => {}
                }
            }
        }
        let mut out = Vec::new();
        walk(
            "",
            &toml::Table::try_from(RunConfig::default()).unwrap(),
            &mut out,
        );
        out
    }

    /// The `--set` value of `key` with `absurd` in place of its (first) element.
    fn with_value(key: &str, absurd: &str) -> String {
        let table = toml::Table::try_from(RunConfig::default()).unwrap();
        let mut v = &toml::Value::Table(table);
        for part in key.split('.') {
            v = &v[part];
        }
        match v.as_array() {
            Some(a) => {
                let rest: Vec<String> = a.iter().skip(1).map(|x| x.to_string()).collect();
                format!("[{}]", [vec![absurd.to_string()], rest].concat().join(", "))
            }
            None => absurd.to_string(),
        }
    }

    /// Issue #17, defect 5, as a table over every numeric key: an absurd value (±1e12) is
    /// refused, by its type or its range, with a message naming the key and the value; only
    /// the keys of `UNBOUNDED_ABOVE` take a huge value of their sign, each for a stated reason.
    #[test]
    fn every_numeric_key_refuses_absurd_values() {
        let keys = numeric_keys();
        assert!(keys.len() > 50, "{keys:?}");
        let mut accepted = Vec::new();
        for (key, integer) in &keys {
            for big in ["1e12", "-1e12"] {
                let absurd = match (integer, big) {
                    (true, "1e12") => "1000000000000",
                    (true, _) => "-1000000000000",
                    (false, b) => b,
                };
                let value = with_value(key, absurd);
                let mut c = RunConfig::default();
                let why = match c.apply_override(key, &value) {
                    // Refused by its type (a port is a u16): the message names the key.
                    Err(e) => e.to_string(),
                    Ok(()) => match c.validate() {
                        Ok(()) => {
                            accepted.push(format!("{key} = {value}"));
                            continue;
                        }
                        Err(e) => e.to_string(),
                    },
                };
                // 1e12 is shown as 1000000000000 (or, by the TOML reader, as written).
                assert!(
                    why.contains(key.as_str())
                        && (why.contains("1000000000000") || why.contains("1e12")),
                    "{key} = {value}: the refusal names neither key nor value: {why}"
                );
                assert!(
                    why.contains("must") || why.contains("invalid") || why.contains("out of range"),
                    "{key} = {value}: the refusal gives no range: {why}"
                );
            }
        }
        let allowed: Vec<String> = keys
            .iter()
            .filter(|(k, _)| UNBOUNDED_ABOVE.iter().any(|(u, _)| u == k))
            .map(|(k, i)| {
                format!(
                    "{k} = {}",
                    with_value(k, if *i { "1000000000000" } else { "1e12" })
                )
            })
            .collect();
        let unlisted: Vec<_> = accepted.iter().filter(|a| !allowed.contains(*a)).collect();
        assert_eq!(unlisted, Vec::<&String>::new(), "absurd values accepted");
        // The list names only real keys, and every bound it does not list is real.
        for (u, _) in UNBOUNDED_ABOVE {
            assert!(keys.iter().any(|(k, _)| k == u), "{u} is not a key");
        }
    }

    /// The issue's own case: refused at once, naming the key, the value and the range.
    #[test]
    fn a_control_rate_of_1e9_is_refused() {
        let e = RunConfig::from_sources(None::<&Path>, &["rates.control_hz=1e9"])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "--set: rates.control_hz: must be in [1, 1000], got 1000000000"
        );
    }

    #[test]
    fn lists_are_bounded() {
        let mut c = RunConfig::default();
        c.human.motions = vec![0; MAX_MOTIONS + 1];
        c.faults.inject = vec!["estop@1".into(); MAX_INJECTIONS + 1];
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("human.motions: must list at most 1024 motions, got 1025"),
            "{e}"
        );
        assert!(
            e.contains("faults.inject: must list at most 256 drills, got 257"),
            "{e}"
        );
        c.human.motions = vec![3; MAX_MOTIONS];
        c.faults.inject = vec!["estop@1".into(); MAX_INJECTIONS];
        c.validate().unwrap();
    }
}
