//! What each component of `serocs run` is started with, built from a validated [`RunConfig`]
//! without any I/O: the simulated controller and the FANUC client, the human feed, LCM, the
//! ROS node, the recorder and the loop (the cell's is [`RunConfig::cell_config`]). These are
//! the only readers of the file's keys besides validation, which is what lets a test check
//! that every key docs/serocs.toml documents changes something `serocs run` runs with.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use nalgebra::Vector3;
use serocs_control::motion::{DOF, JointVector};
use serocs_control::session::{ResumeMode, ResumePolicy};
use serocs_control::sim::sensing::SensorParams;

use super::{
    ConfigError, ControllerMode, Endianness, HumanSource, Issue, ResumeSetting, RunConfig,
};
use crate::assets::ModelSource;
use crate::fanuc::client::FanucClientConfig;
use crate::fanuc::codec::ByteOrder;
use crate::fanuc::joints::JointConversion;
use crate::fanuc::sim::SimConfig;
use crate::human_feed::PlacementKind;
use crate::lcm::LcmUrl;
use crate::record::RecorderOptions;
use crate::ros1::NodeOptions;

/// How `serocs run` reaches the robot (`[controller]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerLink {
    /// The embedded simulated controller to start first (mode `sim`); `None` for a real
    /// controller (mode `fanuc`).
    pub sim: Option<SimConfig>,
    /// The client's settings. With the simulator its addresses are the ones asked for
    /// (loopback, port 0: the kernel picks); connect to the ones the started simulator
    /// reports, with [`ControllerLink::client_for`].
    pub client: FanucClientConfig,
    /// How the session resumes after a link fault (`controller.resume`).
    pub resume: ResumePolicy,
}

impl ControllerLink {
    /// The client settings for a simulator that listens at `motion` and `state`.
    pub fn client_for(&self, motion: SocketAddr, state: SocketAddr) -> FanucClientConfig {
        FanucClientConfig {
            motion_addr: motion,
            state_addr: state,
            ..self.client
        }
    }
}

/// Where the human's wrist observations come from (`[human]`, and `rates.human_hz` for the
/// simulated tracker).
#[derive(Debug, Clone, PartialEq)]
pub enum HumanFeedSpec {
    /// `human.source = "sim"`: the simulated human performing `motions`, seen through the
    /// simulated tracker.
    Sim {
        /// Action labels performed in order, repeating.
        motions: Vec<u8>,
        /// Seed of the human's variability.
        seed: u64,
        /// The simulated tracker.
        sensor: SensorParams,
        /// Seed of the tracker's noise.
        sensor_seed: u64,
    },
    /// `human.source = "csv"`: recorded trajectories, looping, seen through the simulated
    /// tracker.
    Recorded {
        /// A CSV trajectory file or a human_assembly directory.
        path: PathBuf,
        /// Frame rate of a human_assembly recording, Hz.
        frame_rate_hz: f64,
        /// How the recording is put into `base_link`.
        placement: PlacementKind,
        /// Where each trajectory's mean wrist is placed, m.
        anchor: Vector3<f64>,
        /// The simulated tracker.
        sensor: SensorParams,
        /// Seed of the tracker's noise.
        sensor_seed: u64,
    },
    /// `human.source = "ros"`: the samples the ROS node receives (topic and frame in
    /// [`RosSettings`]).
    Ros {
        /// The largest tracker clock lead corrected, s (`human.max_clock_lead_s`).
        max_clock_lead_s: f64,
    },
    /// `human.source = "lcm"`: `serocs.human_input_t` messages.
    Lcm {
        /// The LCM channel.
        channel: String,
        /// The LCM network (`lcm.url`).
        url: LcmUrl,
        /// The largest tracker clock lead corrected, s (`human.max_clock_lead_s`).
        max_clock_lead_s: f64,
    },
}

/// What the ROS 1 node of `serocs run` is started with (`[ros]`, `human.topic`,
/// `human.frame`).
#[derive(Debug, Clone)]
pub struct RosSettings {
    /// Name, namespace, master, remappings: the ROS command-line arguments first, then the
    /// environment (`ROS_MASTER_URI`, `ROS_NAMESPACE`, …), then `[ros]`.
    pub node: NodeOptions,
    /// The wrist topic it subscribes to.
    pub wrist_topic: String,
    /// The frame wrist points must be in.
    pub wrist_frame: String,
    /// Time between two `/diagnostics` messages (`ros.diagnostics_hz`).
    pub diagnostics_period: Duration,
    /// Who publishes the robot's link frames (`ros.tf_links`).
    pub tf_links: super::TfLinks,
}

/// Where and how `serocs run` publishes its LCM telemetry (`[lcm]`).
#[derive(Debug, Clone, PartialEq)]
pub struct LcmSettings {
    /// The network ([`RunConfig::lcm_url`]).
    pub url: LcmUrl,
    /// The channel names behind `lcm.channel_prefix`.
    pub channels: crate::lcm::Channels,
    /// The `.lcmlog` to write (`lcm.log_path`), if any.
    pub log_path: Option<PathBuf>,
}

/// The control loop's own settings (`rates.control_hz`, `[run]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Period of the tick.
    pub period: Duration,
    /// Stop after this long; `None` runs until Ctrl-C (`run.duration_s = 0`).
    pub duration: Option<Duration>,
    /// Print the status line.
    pub status_line: bool,
    /// SCHED_FIFO priority of the control thread; `None` keeps it time-shared.
    pub realtime_priority: Option<u8>,
}

fn invalid(key: &str, message: String) -> ConfigError {
    ConfigError::Invalid(vec![Issue {
        key: key.into(),
        message,
        location: None,
    }])
}

impl RunConfig {
    /// The controller link: the simulator (mode `sim`, its arm starting at `initial`) or the
    /// configured controller's address and ports (mode `fanuc`), with the byte order and the
    /// J2/J3 coupling for both.
    pub fn controller_link(&self, initial: JointVector) -> Result<ControllerLink, ConfigError> {
        let c = &self.controller;
        let byte_order = match c.endianness {
            Endianness::Big => ByteOrder::BigEndian,
            Endianness::Little => ByteOrder::LittleEndian,
        };
        let conversion = JointConversion {
            j23_factor: c.j23_coupling,
        };
        let (sim, mut client) = match c.mode {
            ControllerMode::Sim => {
                let mut sim = SimConfig {
                    initial_positions: initial,
                    byte_order,
                    conversion,
                    speed_override: self.sim.speed_override,
                    ..SimConfig::ephemeral()
                };
                // `sim.joint_range_scale`: soft limits around the start pose.
                let scale = self.sim.joint_range_scale;
                for j in 0..DOF {
                    let q0 = initial[j].clamp(sim.limits.lower[j], sim.limits.upper[j]);
                    sim.limits.lower[j] = q0 - scale * (q0 - sim.limits.lower[j]);
                    sim.limits.upper[j] = q0 + scale * (sim.limits.upper[j] - q0);
                }
                let client = FanucClientConfig::new(
                    SocketAddr::new(sim.bind, sim.motion_port),
                    SocketAddr::new(sim.bind, sim.state_port),
                );
                (Some(sim), client)
            }
            ControllerMode::Fanuc => {
                let ip: std::net::IpAddr = c.address.parse().map_err(|_| {
                    invalid(
                        "controller.address",
                        format!("`{}` is not an IP address", c.address),
                    )
                })?;
                let client = FanucClientConfig::new(
                    SocketAddr::new(ip, c.motion_port),
                    SocketAddr::new(ip, c.state_port),
                );
                (None, client)
            }
        };
        client.byte_order = byte_order;
        client.motion.conversion = conversion;
        Ok(ControllerLink {
            sim,
            client,
            resume: self.resume_policy(),
        })
    }

    /// How the session resumes after a link fault: `controller.resume` with the documented
    /// bounds (docs/faults.md).
    pub fn resume_policy(&self) -> ResumePolicy {
        ResumePolicy {
            mode: match self.controller.resume {
                ResumeSetting::Auto => ResumeMode::Auto,
                ResumeSetting::Operator => ResumeMode::Operator,
            },
            ..ResumePolicy::default()
        }
    }

    /// The human source.
    pub fn human_feed(&self) -> Result<HumanFeedSpec, ConfigError> {
        let h = &self.human;
        let sensor = SensorParams {
            rate_hz: self.rates.human_hz,
            ..SensorParams::default()
        };
        // The tracker's noise must not repeat the human's variability.
        let sensor_seed = h.seed ^ 0x5e;
        Ok(match h.source {
            HumanSource::Sim => HumanFeedSpec::Sim {
                motions: h.motions.clone(),
                seed: h.seed,
                sensor,
                sensor_seed,
            },
            HumanSource::Csv => HumanFeedSpec::Recorded {
                path: h.csv.clone(),
                frame_rate_hz: h.frame_rate_hz,
                placement: h.placement,
                anchor: Vector3::from(h.anchor),
                sensor,
                sensor_seed,
            },
            HumanSource::Ros => HumanFeedSpec::Ros {
                max_clock_lead_s: h.max_clock_lead_s,
            },
            HumanSource::Lcm => HumanFeedSpec::Lcm {
                channel: format!("{}{}", self.lcm.channel_prefix, h.channel),
                url: self.lcm_url()?,
                max_clock_lead_s: h.max_clock_lead_s,
            },
        })
    }

    /// The LCM network, whether or not telemetry is published on it: `lcm.url` (the file or
    /// `--set`), else `LCM_DEFAULT_URL` from the process environment, else liblcm's default.
    pub fn lcm_url(&self) -> Result<LcmUrl, ConfigError> {
        self.lcm_url_with(|k| std::env::var(k).ok())
    }

    /// [`lcm_url`](Self::lcm_url) with `env` looking up the environment. Precedence:
    /// `--set` > config file (both are `lcm.url`) > `LCM_DEFAULT_URL` > the default.
    pub fn lcm_url_with(
        &self,
        env: impl Fn(&str) -> Option<String>,
    ) -> Result<LcmUrl, ConfigError> {
        if !self.lcm.url.is_empty() {
            return LcmUrl::parse(&self.lcm.url).map_err(|e| invalid("lcm.url", e.to_string()));
        }
        match env(crate::lcm::url::URL_ENV).filter(|v| !v.is_empty()) {
            Some(u) => LcmUrl::parse(&u).map_err(|e| {
                invalid(
                    "lcm.url",
                    format!("empty, so {} applies: {e}", crate::lcm::url::URL_ENV),
                )
            }),
            None => Ok(LcmUrl::default()),
        }
    }

    /// Where the telemetry goes on LCM; `None` when `lcm.enabled = false`.
    pub fn lcm_telemetry(&self) -> Result<Option<LcmSettings>, ConfigError> {
        self.lcm_telemetry_with(|k| std::env::var(k).ok())
    }

    /// [`lcm_telemetry`](Self::lcm_telemetry) with `env` looking up the environment.
    pub fn lcm_telemetry_with(
        &self,
        env: impl Fn(&str) -> Option<String>,
    ) -> Result<Option<LcmSettings>, ConfigError> {
        if !self.lcm.enabled {
            return Ok(None);
        }
        let l = &self.lcm;
        Ok(Some(LcmSettings {
            url: self.lcm_url_with(env)?,
            channels: crate::lcm::Channels::prefixed(&l.channel_prefix),
            log_path: (!l.log_path.as_os_str().is_empty()).then(|| l.log_path.clone()),
        }))
    }

    /// The ROS node, `None` when `ros.enabled = false`. `ros_args` are the ROS command-line
    /// arguments (`__name:=`, `__ns:=`, `__master:=`, remappings) and `env` looks up the
    /// environment (`|k| std::env::var(k).ok()`); `ros.master_uri` and `ros.namespace` apply
    /// when neither sets them, `ros.node_name` when `__name:=` does not.
    pub fn ros_settings<S: AsRef<str>>(
        &self,
        ros_args: &[S],
        env: impl Fn(&str) -> Option<String>,
    ) -> Option<RosSettings> {
        let r = &self.ros;
        if !r.enabled {
            return None;
        }
        // `ros.master_uri` set (file or `--set`) wins over `ROS_MASTER_URI`, which wins over
        // the default; `__master:=` in `ros_args` wins over all (NodeOptions applies it).
        let node = NodeOptions::from_env_with(&r.node_name, ros_args, |k| {
            let env = env(k).filter(|v| !v.is_empty());
            match k {
                "ROS_MASTER_URI" => Some(if r.master_uri.is_empty() {
                    env.unwrap_or_else(|| super::DEFAULT_MASTER_URI.to_string())
                } else {
                    r.master_uri.clone()
                }),
                "ROS_NAMESPACE" => env.or_else(|| Some(r.namespace.clone())),
                _ => env,
            }
        });
        Some(RosSettings {
            node,
            wrist_topic: self.human.topic.clone(),
            wrist_frame: self.human.frame.clone(),
            diagnostics_period: Duration::from_secs_f64(1.0 / r.diagnostics_hz),
            tf_links: r.tf_links,
        })
    }

    /// The recording: its file and the recorder's options; `None` when
    /// `record.enabled = false`.
    pub fn recording(&self) -> Option<(PathBuf, RecorderOptions)> {
        self.record
            .enabled
            .then(|| (self.record.path.clone(), self.record.recorder_options()))
    }

    /// Where the predictor's offline models come from (`predictor.model`,
    /// `predictor.train_at_start`): a model file, the shipped model, or a training at start-up.
    pub fn model_source(&self) -> ModelSource<'_> {
        ModelSource::of(&self.predictor.model, self.predictor.train_at_start)
    }

    /// The task the robot performs (`task.file`): a lab's task file, or `None` for the
    /// paper's fetching task compiled into the binary.
    pub fn task_file(&self) -> Option<&Path> {
        (!self.task.file.as_os_str().is_empty()).then_some(self.task.file.as_path())
    }

    /// How external trajectories are followed, when `task.source = "ros"`; `None`: the robot
    /// does its task.
    pub fn trajectory_following(&self) -> Option<serocs_control::trajectory::FollowParams> {
        (self.task.source == crate::config::TaskSource::Ros).then(|| {
            serocs_control::trajectory::FollowParams {
                goal_tolerance: self.task.goal_tolerance_rad,
                path_tolerance: self.task.path_tolerance_rad,
                path_timeout: self.task.path_timeout_s,
                goal_time_tolerance: self.task.goal_time_tolerance_s,
                ..serocs_control::trajectory::FollowParams::default()
            }
        })
    }

    /// The URDF of the robot (`robot.urdf`); empty: the LR Mate 200iD/7L in the binary.
    pub fn robot_urdf(&self) -> &Path {
        &self.robot.urdf
    }

    /// `robot.urdf = "param"` ([`super::ROBOT_URDF_PARAM`]): the URDF is the ROS parameter
    /// `robot_description` (in the node's namespace), read from the parameter server at start.
    pub fn robot_urdf_from_param(&self) -> bool {
        self.robot.urdf.as_os_str() == super::ROBOT_URDF_PARAM
    }

    /// The loop's period, length, status line and real-time priority.
    pub fn loop_settings(&self) -> LoopSettings {
        LoopSettings {
            period: Duration::from_secs_f64(1.0 / self.rates.control_hz),
            duration: (self.run.duration_s > 0.0)
                .then(|| Duration::from_secs_f64(self.run.duration_s)),
            status_line: self.run.status_line,
            realtime_priority: (self.run.realtime_priority > 0)
                .then_some(self.run.realtime_priority),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_simulator_or_the_configured_controller() {
        let q0 = JointVector::from([0.1, 0.2, 0.3, 0.0, 0.0, 0.0]);
        let mut c = RunConfig::default();
        c.controller.j23_coupling = 0.0;
        c.controller.endianness = Endianness::Little;
        let link = c.controller_link(q0).unwrap();
        let sim = link.sim.expect("mode sim starts the simulator");
        assert_eq!(sim.initial_positions, q0);
        assert_eq!(sim.byte_order, ByteOrder::LittleEndian);
        assert_eq!(sim.conversion.j23_factor, 0.0);
        assert_eq!((sim.motion_port, sim.state_port), (0, 0), "ephemeral ports");
        assert_eq!(link.client.byte_order, ByteOrder::LittleEndian);
        assert_eq!(link.client.motion.conversion.j23_factor, 0.0);
        let m: SocketAddr = "127.0.0.1:40000".parse().unwrap();
        let s: SocketAddr = "127.0.0.1:40002".parse().unwrap();
        let client = link.client_for(m, s);
        assert_eq!((client.motion_addr, client.state_addr), (m, s));
        assert_eq!(client.byte_order, ByteOrder::LittleEndian);

        c.controller.mode = ControllerMode::Fanuc;
        c.controller.address = "192.168.1.7".into();
        c.controller.motion_port = 12000;
        let link = c.controller_link(q0).unwrap();
        assert!(link.sim.is_none());
        assert_eq!(
            link.client.motion_addr,
            "192.168.1.7:12000".parse().unwrap()
        );
        assert_eq!(link.client.state_addr, "192.168.1.7:11002".parse().unwrap());
        c.controller.address = "robot.lab".into();
        let e = c.controller_link(q0).unwrap_err().to_string();
        assert_eq!(e, "controller.address: `robot.lab` is not an IP address");
    }

    #[test]
    fn ros_arguments_then_environment_then_the_file() {
        let mut c = RunConfig::default();
        c.ros.master_uri = "http://10.0.0.2:11311".into();
        c.ros.namespace = "/lab".into();
        c.ros.node_name = "arm".into();
        let none = |_: &str| None::<String>;
        let s = c.ros_settings::<&str>(&[], none).unwrap();
        assert_eq!(s.node.master_uri, "http://10.0.0.2:11311");
        assert_eq!(s.node.namespace, "/lab");
        assert_eq!(s.node.name, "arm");
        assert_eq!(s.wrist_topic, c.human.topic);
        let env = |k: &str| (k == "ROS_MASTER_URI").then(|| "http://env:11311".to_string());
        let s = c.ros_settings::<&str>(&[], env).unwrap();
        assert_eq!(
            s.node.master_uri, "http://10.0.0.2:11311",
            "the configuration (file or --set) wins over the environment"
        );
        let s = c
            .ros_settings(&["__master:=http://arg:11311", "__ns:=/cli"], env)
            .unwrap();
        assert_eq!(s.diagnostics_period, Duration::from_millis(500));
        assert_eq!(s.node.master_uri, "http://arg:11311", "the arguments win");
        assert_eq!(s.node.namespace, "/cli");
        c.ros.enabled = false;
        assert!(c.ros_settings::<&str>(&[], none).is_none());
    }

    #[test]
    fn set_beats_the_file_beats_the_environment_beats_the_default() {
        use std::io::Write as _;
        let lcm_env = |k: &str| (k == "LCM_DEFAULT_URL").then(|| "udpm://239.1.1.1:7001".into());
        let ros_env = |k: &str| (k == "ROS_MASTER_URI").then(|| "http://env:11311".to_string());
        let none = |_: &str| None::<String>;
        let master = |c: &RunConfig, env: &dyn Fn(&str) -> Option<String>| {
            c.ros_settings::<&str>(&[], env).unwrap().node.master_uri
        };
        // The default.
        let d = RunConfig::default();
        assert_eq!(d.lcm_url_with(none).unwrap(), LcmUrl::default());
        assert_eq!(master(&d, &none), crate::config::DEFAULT_MASTER_URI);
        // The environment over the default.
        assert_eq!(
            d.lcm_url_with(lcm_env).unwrap().to_string(),
            "udpm://239.1.1.1:7001?ttl=0"
        );
        assert_eq!(master(&d, &ros_env), "http://env:11311");
        let bad = |_: &str| Some("tcp://nope".to_string());
        let e = d.lcm_url_with(bad).unwrap_err().to_string();
        assert!(
            e.contains("lcm.url") && e.contains("LCM_DEFAULT_URL"),
            "{e}"
        );
        // The file over the environment.
        let mut file = tempfile::NamedTempFile::new().unwrap();
        writeln!(
            file,
            "[lcm]\nurl = \"udpm://239.2.2.2:7002\"\n[ros]\nmaster_uri = \"http://file:11311\""
        )
        .unwrap();
        let f = RunConfig::from_sources::<&str>(Some(file.path()), &[]).unwrap();
        assert_eq!(
            f.lcm_url_with(lcm_env).unwrap().to_string(),
            "udpm://239.2.2.2:7002?ttl=0"
        );
        assert_eq!(master(&f, &ros_env), "http://file:11311");
        // `--set` over the file.
        let s = RunConfig::from_sources(
            Some(file.path()),
            &[
                "lcm.url=udpm://239.3.3.3:7003",
                "ros.master_uri=http://set:11311",
            ],
        )
        .unwrap();
        assert_eq!(
            s.lcm_url_with(lcm_env).unwrap().to_string(),
            "udpm://239.3.3.3:7003?ttl=0"
        );
        assert_eq!(master(&s, &ros_env), "http://set:11311");
    }

    #[test]
    fn the_lcm_prefix_and_log_reach_the_publisher_and_the_human_channel() {
        let mut c = RunConfig::default();
        c.lcm.channel_prefix = "CELL2_".into();
        c.lcm.log_path = "run.lcmlog".into();
        c.human.source = HumanSource::Lcm;
        let l = c.lcm_telemetry_with(|_| None).unwrap().unwrap();
        assert_eq!(l.channels.published[3], "CELL2_SEROCS_ROBOT_STATE");
        assert_eq!(l.log_path, Some(PathBuf::from("run.lcmlog")));
        match c.human_feed().unwrap() {
            HumanFeedSpec::Lcm { channel, .. } => assert_eq!(channel, "CELL2_SEROCS_HUMAN_INPUT"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn loop_recording_and_model() {
        let mut c = RunConfig::default();
        let l = c.loop_settings();
        assert_eq!(l.period, Duration::from_millis(8));
        assert_eq!(l.duration, None, "0 runs until Ctrl-C");
        assert_eq!(l.realtime_priority, Some(40));
        c.run.realtime_priority = 0;
        c.run.duration_s = 2.5;
        let l = c.loop_settings();
        assert_eq!(l.realtime_priority, None);
        assert_eq!(l.duration, Some(Duration::from_millis(2500)));
        assert!(c.recording().is_none());
        c.record.enabled = true;
        assert_eq!(c.recording().unwrap().0, PathBuf::from("serocs.mcap"));
        assert_eq!(c.model_source(), ModelSource::Shipped);
        c.predictor.train_at_start = true;
        assert_eq!(c.model_source(), ModelSource::Train);
        c.predictor.model = "m.json".into();
        assert_eq!(c.model_source(), ModelSource::File(Path::new("m.json")));
        assert_eq!(c.robot_urdf(), Path::new(""));
        assert_eq!(c.task_file(), None);
        c.task.file = "lab.toml".into();
        assert_eq!(c.task_file(), Some(Path::new("lab.toml")));
    }
}
