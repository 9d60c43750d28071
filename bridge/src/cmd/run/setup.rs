//! Set-up of `serocs run`: from the configuration to running components — the controller link
//! (embedded simulator or a real controller), the telemetry paths (LCM, ROS 1, MCAP), the human
//! feed, the planner thread, and the background work that must not delay the first tick (the
//! predictor models and the human-free efficiency reference).

use std::sync::Arc;
use std::sync::mpsc;

use anyhow::Context as _;
use nalgebra::Vector3;
use serocs_bridge::assets::{self, ModelSource};
use serocs_bridge::config::{ControllerMode, Endianness, HumanSource, RunConfig};
use serocs_bridge::fanuc::client::{FanucClient, FanucClientConfig};
use serocs_bridge::fanuc::codec::ByteOrder;
use serocs_bridge::fanuc::joints::JointConversion;
use serocs_bridge::fanuc::sim::{SimConfig, SimController};
use serocs_bridge::human_feed::{self, HumanFeed};
use serocs_bridge::lcm::{LcmUrl, TelemetryPublisher};
use serocs_bridge::ros1::bridge_thread::Ros1Bridge;
use serocs_control::cell::CellConfig;
use serocs_control::predict::TrainedModels;
use serocs_control::robot::RobotModel;
use serocs_control::session::EfficiencyReference;
use serocs_control::sim::sensing::SensorParams;
use serocs_control::study::{StudyConfig, reference_run};
use serocs_control::workcell::Workcell;

use crate::cmd::train::progress_bar;

/// What the background start-up thread hands to the control loop, in this order.
pub(super) enum Background {
    /// The predictor models are ready.
    Models(Box<TrainedModels>),
    /// The human-free reference run of eq. 12 is computed.
    Reference(Arc<EfficiencyReference>),
    /// Loading or training failed (the run ends with this error).
    Failed(String),
}

/// The predictor models that are at hand at once (a model file, or the model shipped in the
/// binary; a mismatch between the shipped model and the configuration is an error now, before
/// anything starts), or `None` when `predictor.train_at_start` asks for a training.
pub(super) fn ready_models(
    cfg: &RunConfig,
    cell: &CellConfig,
) -> anyhow::Result<Option<TrainedModels>> {
    let source = ModelSource::of(&cfg.predictor.model, cfg.predictor.train_at_start);
    if matches!(source, ModelSource::Train) {
        return Ok(None);
    }
    Ok(Some(assets::load_models(
        source,
        "predictor.model",
        &cell.predict,
        &mut |_| {},
    )?))
}

/// Starts what must not delay the first tick on a thread of its own: the training when asked
/// (`trained` is `None`) and the human-free efficiency reference, so the node is live
/// (publishing the measured robot, holding it) while they are prepared.
pub(super) fn start_background(
    model: &RobotModel,
    workcell: &Workcell,
    cell: &CellConfig,
    cfg: &RunConfig,
    trained: Option<TrainedModels>,
    quiet: bool,
) -> anyhow::Result<mpsc::Receiver<Background>> {
    let (tx, rx) = mpsc::channel();
    let model = model.clone();
    let workcell = workcell.clone();
    let cell = cell.clone();
    let duration = if cfg.run.duration_s > 0.0 {
        cfg.run.duration_s
    } else {
        120.0
    };
    std::thread::Builder::new()
        .name("serocs-startup".into())
        .spawn(move || {
            let trained = match trained {
                Some(m) => m,
                None => match assets::load_models(
                    ModelSource::Train,
                    "predictor.train_at_start",
                    &cell.predict,
                    &mut progress_bar("training", quiet),
                ) {
                    Ok(m) => {
                        let _ = tx.send(Background::Models(Box::new(m.clone())));
                        m
                    }
                    Err(e) => {
                        let _ = tx.send(Background::Failed(format!("{e:#}")));
                        return;
                    }
                },
            };
            // Efficiency needs the human-free reference of the same task (eq. 12): simulate it.
            let mut study = StudyConfig::new(cell.clone());
            study.duration = duration;
            match reference_run(&model, &workcell, &trained, &study) {
                Ok(r) => {
                    let _ = tx.send(Background::Reference(Arc::new(r.efficiency(cell.period))));
                }
                Err(e) => {
                    let _ = tx.send(Background::Failed(format!("efficiency reference: {e}")));
                }
            }
        })
        .context("starting the start-up thread")?;
    Ok(rx)
}

/// The controller link: the embedded simulator (and its address) unless a real controller is
/// configured.
pub(super) fn controller(
    cfg: &RunConfig,
    workcell: &Workcell,
) -> anyhow::Result<(Option<SimController>, FanucClient)> {
    let byte_order = match cfg.controller.endianness {
        Endianness::Big => ByteOrder::BigEndian,
        Endianness::Little => ByteOrder::LittleEndian,
    };
    let conversion = JointConversion {
        j23_factor: cfg.controller.j23_coupling,
    };
    let (sim, mut client_cfg) = match cfg.controller.mode {
        ControllerMode::Sim => {
            let mut sc = SimConfig::ephemeral();
            sc.initial_positions = workcell.task.idle.q;
            sc.byte_order = byte_order;
            sc.conversion = conversion;
            let sim = SimController::spawn(sc).context("starting the simulated controller")?;
            let c = FanucClientConfig::new(sim.motion_addr(), sim.state_addr());
            (Some(sim), c)
        }
        ControllerMode::Fanuc => {
            let ip: std::net::IpAddr = cfg.controller.address.parse().with_context(|| {
                format!(
                    "controller.address: `{}` is not an IP address",
                    cfg.controller.address
                )
            })?;
            let mut c = FanucClientConfig::for_controller(ip);
            c.motion_addr.set_port(cfg.controller.motion_port);
            c.state_addr.set_port(cfg.controller.state_port);
            (None, c)
        }
    };
    client_cfg.byte_order = byte_order;
    client_cfg.motion.conversion = conversion;
    Ok((sim, FanucClient::connect(client_cfg)))
}

/// The LCM publisher, when enabled (a failure to open it is a warning and a raised fault).
pub(super) fn lcm(
    cfg: &RunConfig,
    url: &LcmUrl,
    joint_names: &[String],
) -> Option<TelemetryPublisher> {
    if !cfg.lcm.enabled {
        return None;
    }
    match TelemetryPublisher::spawn_telemetry(url, 64, joint_names) {
        Ok(p) => Some(p),
        Err(e) => {
            tracing::warn!("LCM disabled: {e}");
            None
        }
    }
}

/// The configured human source. Loading errors name the key (`human.csv: …`).
pub(super) fn human_feed(
    cfg: &RunConfig,
    lcm_url: &LcmUrl,
    ros: Option<&Ros1Bridge>,
) -> anyhow::Result<HumanFeed> {
    let h = &cfg.human;
    let sensor = SensorParams {
        rate_hz: cfg.rates.human_hz,
        ..SensorParams::default()
    };
    let seed = h.seed ^ 0x5e;
    Ok(match h.source {
        HumanSource::Sim => {
            let motion = human_feed::sim_human(&h.motions, h.seed)
                .context("human.motions: at least one motion")?;
            HumanFeed::sensed(Box::new(motion), sensor, seed)
        }
        HumanSource::Csv => {
            let loaded = human_feed::load_recording(
                &h.csv,
                h.frame_rate_hz,
                h.placement,
                Vector3::from(h.anchor),
            )
            .map_err(|e| anyhow::anyhow!("human.csv: {e}"))?;
            eprintln!("serocs run: human: {}", loaded.description);
            let motion = human_feed::recorded_loop(loaded.humans)
                .context("human.csv: no trajectory to replay")?;
            HumanFeed::sensed(Box::new(motion), sensor, seed)
        }
        HumanSource::Ros => {
            let ros = ros.context(
                "human.source = \"ros\" needs the ROS node (ros.enabled = true and a node that starts)",
            )?;
            HumanFeed::ros(ros.human_receiver())
        }
        HumanSource::Lcm => HumanFeed::lcm(
            serocs_bridge::lcm::HumanInputSubscriber::spawn_on(lcm_url, &h.channel, 64, 0)
                .map_err(|e| anyhow::anyhow!("human.source = \"lcm\": {e}"))?,
        ),
    })
}

/// The ROS 1 node, when enabled and it starts (a failure is a warning: control goes on).
pub(super) fn ros(
    cfg: &RunConfig,
    model: &RobotModel,
    robot_description: &str,
) -> Option<Ros1Bridge> {
    use serocs_bridge::ros1::bridge_thread::Ros1BridgeConfig;
    use serocs_bridge::ros1::node::NodeOptions;
    if !cfg.ros.enabled {
        return None;
    }
    let args: Vec<String> = std::env::args().filter(|a| a.contains(":=")).collect();
    let mut node = NodeOptions::from_env(&cfg.ros.node_name, &args);
    if !cfg.ros.master_uri.is_empty() && std::env::var_os("ROS_MASTER_URI").is_none() {
        node.master_uri = cfg.ros.master_uri.clone();
    }
    if !cfg.ros.namespace.is_empty() && node.namespace == "/" {
        node.namespace = cfg.ros.namespace.clone();
    }
    let mut bc = Ros1BridgeConfig::new(node);
    bc.telemetry.joint_names = model.joint_names().to_vec();
    bc.link_frames = serocs_bridge::ros1::robot_frames::link_frames(model);
    bc.static_frames = serocs_bridge::ros1::robot_frames::fixed_frames(model);
    bc.robot_description = Some(robot_description.to_string());
    bc.wrist_topic = cfg.human.topic.clone();
    bc.wrist_frame = cfg.human.frame.clone();
    match Ros1Bridge::start(bc) {
        Ok(b) => Some(b),
        Err(e) => {
            tracing::warn!("ROS 1 node not started: {e}");
            None
        }
    }
}
