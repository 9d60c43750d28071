//! Set-up of `serocs run`: from the configuration to running components — the controller link
//! (embedded simulator or a real controller), the telemetry paths (LCM, ROS 1, MCAP), the human
//! feed, the planner thread, and the background work that must not delay the first tick (the
//! predictor models and the human-free efficiency reference).

use std::sync::Arc;
use std::sync::mpsc;

use anyhow::Context as _;
use serocs_bridge::assets::{self, ModelSource, RobotAsset};
use serocs_bridge::config::HumanFeedSpec;
use serocs_bridge::config::RunConfig;
use serocs_bridge::fanuc::client::FanucClient;
use serocs_bridge::fanuc::sim::SimController;
use serocs_bridge::human_feed::{self, HumanFeed};
use serocs_bridge::lcm::TelemetryPublisher;
use serocs_bridge::ros1::bridge_thread::Ros1Bridge;
use serocs_bridge::ros1::master::MasterClient;
use serocs_bridge::ros1::names::{self, Names};
use serocs_bridge::ros1::params::{self, ParamError, PrivateParam};
use serocs_bridge::ros1::rpc::RpcError;
use serocs_bridge::ros1::xmlrpc::Value;
use serocs_control::cell::CellConfig;
use serocs_control::predict::TrainedModels;
use serocs_control::robot::RobotModel;
use serocs_control::session::EfficiencyReference;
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
    let source = cfg.model_source();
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
    let duration = cfg
        .loop_settings()
        .duration
        .map_or(120.0, |d| d.as_secs_f64());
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
/// configured ([`RunConfig::controller_link`]).
pub(super) fn controller(
    cfg: &RunConfig,
    workcell: &Workcell,
) -> anyhow::Result<(Option<SimController>, FanucClient)> {
    let link = cfg.controller_link(workcell.task.idle.q)?;
    let (sim, client_cfg) = match &link.sim {
        Some(sc) => {
            let sim = SimController::spawn(*sc).context("starting the simulated controller")?;
            let c = link.client_for(sim.motion_addr(), sim.state_addr());
            (Some(sim), c)
        }
        None => (None, link.client),
    };
    Ok((sim, FanucClient::connect(client_cfg)))
}

/// The Unix time, in nanoseconds, of the monotonic instant `at` (the session's time 0): the
/// wall clock now minus the time since `at`. Read once at the start, so a later wall-clock step
/// (NTP) does not bend the session's times; 0 should the wall clock be before 1970.
pub(super) fn unix_ns_of(at: std::time::Instant) -> i64 {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let origin = now.saturating_sub(at.elapsed());
    i64::try_from(origin.as_nanos()).unwrap_or(i64::MAX)
}

/// The LCM publisher, when enabled ([`RunConfig::lcm_telemetry`]; a failure to open it is a
/// warning and a raised fault).
pub(super) fn lcm(
    cfg: &RunConfig,
    model: &RobotModel,
) -> anyhow::Result<Option<TelemetryPublisher>> {
    let Some(l) = cfg.lcm_telemetry()? else {
        return Ok(None);
    };
    let config = serocs_bridge::lcm::PublisherConfig {
        url: Some(l.url),
        capacity: 64,
        log_path: l.log_path.clone(),
    };
    let names = serocs_bridge::lcm::MappingNames {
        joints: model.joint_names().to_vec(),
        links: model.link_names().to_vec(),
        channels: l.channels,
    };
    Ok(
        match TelemetryPublisher::spawn_telemetry_named(config, names) {
            Ok(p) => Some(p),
            Err(e) => {
                tracing::warn!("LCM disabled: {e}");
                None
            }
        },
    )
}

/// The LCM command channel (`SEROCS_COMMAND`, answered on `SEROCS_COMMAND_REPLY`) on the
/// telemetry's network, when LCM is enabled; a failure to open it is a warning.
pub(super) fn lcm_commands(
    cfg: &RunConfig,
    desk: &serocs_bridge::operator::OperatorDesk,
) -> anyhow::Result<Option<serocs_bridge::lcm::CommandServer>> {
    let Some(lcm) = cfg.lcm_telemetry()? else {
        return Ok(None);
    };
    let (command, reply) = (lcm.channels.command, lcm.channels.command_reply);
    Ok(
        match serocs_bridge::lcm::CommandServer::spawn_on(&lcm.url, command, reply, desk.clone()) {
            Ok(s) => Some(s),
            Err(e) => {
                tracing::warn!("LCM command channel disabled: {e}");
                None
            }
        },
    )
}

/// The configured human source ([`RunConfig::human_feed`]). Loading errors name the key
/// (`human.csv: …`).
pub(super) fn human_feed(cfg: &RunConfig, ros: Option<&Ros1Bridge>) -> anyhow::Result<HumanFeed> {
    Ok(match cfg.human_feed()? {
        HumanFeedSpec::Sim {
            motions,
            seed,
            sensor,
            sensor_seed,
        } => {
            let motion = human_feed::sim_human(&motions, seed)
                .context("human.motions: at least one motion")?;
            HumanFeed::sensed(Box::new(motion), sensor, sensor_seed)
        }
        HumanFeedSpec::Recorded {
            path,
            frame_rate_hz,
            placement,
            anchor,
            sensor,
            sensor_seed,
        } => {
            let loaded = human_feed::load_recording(&path, frame_rate_hz, placement, anchor)
                .map_err(|e| anyhow::anyhow!("human.csv: {e}"))?;
            eprintln!("serocs run: human: {}", loaded.description);
            let motion = human_feed::recorded_loop(loaded.humans)
                .context("human.csv: no trajectory to replay")?;
            HumanFeed::sensed(Box::new(motion), sensor, sensor_seed).named("csv")
        }
        HumanFeedSpec::Ros { max_clock_lead_s } => {
            let ros = ros.context(
                "human.source = \"ros\" needs the ROS node (ros.enabled = true and a node that starts)",
            )?;
            HumanFeed::ros(ros.human_receiver())
                .with_transport_rejections(Box::new(ros.human_rejected_source()))
                .with_max_clock_lead(max_clock_lead_s)
        }
        HumanFeedSpec::Lcm {
            channel,
            url,
            max_clock_lead_s,
        } => HumanFeed::lcm(
            serocs_bridge::lcm::HumanInputSubscriber::spawn_on(&url, &channel, 64, 0)
                .map_err(|e| anyhow::anyhow!("human.source = \"lcm\": {e}"))?,
        )
        .with_max_clock_lead(max_clock_lead_s),
    })
}

/// The parameter server `serocs run`'s node will use: the master and the node's names as the
/// node will have them (ROS arguments, environment, `[ros]`). `None` when `ros.enabled =
/// false` or the names are invalid (the node then does not start either, with a warning).
pub(super) struct ParamServer {
    master: MasterClient,
    names: Names,
}

/// The [`ParamServer`] of `cfg` and `ros_args`.
pub(super) fn param_server(cfg: &RunConfig, ros_args: &[String]) -> Option<ParamServer> {
    let settings = cfg.ros_settings(ros_args, |k| std::env::var(k).ok())?;
    let node = settings.node;
    let names = Names::new(&node.namespace, &node.name, &node.remaps).ok()?;
    Some(ParamServer {
        master: MasterClient {
            uri: node.master_uri,
            caller_id: names.node_name().to_string(),
            caller_api: String::new(),
        },
        names,
    })
}

/// The node's `~` private parameters (the parameter server's, then the `_key:=value`
/// arguments), as configuration keys (`serocs_bridge::ros1::params`). A master that does not
/// answer has none: serocs starts without ROS as it always does, and says so.
pub(super) fn private_params(
    server: &ParamServer,
    ros_args: &[String],
) -> anyhow::Result<Vec<PrivateParam>> {
    let node = server.names.node_name();
    let mut out = match params::fetch(&server.master, node) {
        Ok(p) => p,
        Err(ParamError::Master { source, .. }) if matches!(*source, RpcError::Transport { .. }) => {
            tracing::info!(
                master = %server.master.uri,
                "ROS master not reachable: no ROS private parameters read"
            );
            Vec::new()
        }
        Err(e) => return Err(e.into()),
    };
    out.extend(params::from_arguments(
        node,
        &names::parse_args(ros_args).params,
    ));
    Ok(out)
}

/// The robot of `robot.urdf = "param"`: the URDF text of the ROS parameter
/// `robot_description`, resolved in the node's namespace (and remapped) as roscpp's
/// `robot_model_loader` does. Errors say which parameter on which master.
pub(super) fn robot_from_param(server: Option<&ParamServer>) -> anyhow::Result<RobotAsset> {
    let key = "robot.urdf = \"param\"";
    let server = server
        .with_context(|| format!("{key} reads robot_description: needs ros.enabled = true"))?;
    let name = server
        .names
        .resolve("robot_description")
        .with_context(|| format!("{key}: robot_description"))?;
    let origin = format!("{name} on {}", server.master.uri);
    match server
        .master
        .get_param(&name)
        .with_context(|| format!("{key}: reading {origin}"))?
    {
        Some(Value::Str(urdf)) => Ok(RobotAsset::from_text(urdf, key, &origin)?),
        Some(_) => anyhow::bail!("{key}: {origin} is not a string"),
        None => anyhow::bail!(
            "{key}: {origin} is not set (load the URDF first, e.g. \
             <param name=\"robot_description\" textfile=\"arm.urdf\"/> in the launch file)"
        ),
    }
}

/// The ROS 1 node, when enabled and it starts ([`RunConfig::ros_settings`]: the ROS
/// command-line arguments, then the environment, then `[ros]`), serving the operator
/// services through `desk`; a failure is a warning: control goes on.
pub(super) fn ros(
    cfg: &RunConfig,
    ros_args: &[String],
    model: &RobotModel,
    robot_description: &str,
    desk: &serocs_bridge::operator::OperatorDesk,
) -> Option<Ros1Bridge> {
    use serocs_bridge::ros1::bridge_thread::Ros1BridgeConfig;
    let settings = cfg.ros_settings(ros_args, |k| std::env::var(k).ok())?;
    let mut bc = Ros1BridgeConfig::new(settings.node);
    bc.telemetry.joint_names = model.joint_names().to_vec();
    bc.telemetry.body = serocs_bridge::ros1::telemetry::BodyDrawing::of(&cfg.ssa);
    (bc.link_frames, bc.static_frames) =
        serocs_bridge::ros1::robot_frames::published_frames(model, settings.tf_links);
    bc.robot_description = Some(robot_description.to_string());
    bc.wrist_topic = settings.wrist_topic;
    bc.wrist_frame = settings.wrist_frame;
    bc.operator = Some(desk.clone());
    bc.rosout = true;
    // The TF listener only serves the ROS wrist: no /tf traffic is decoded for other sources.
    bc.tf = (cfg.human.source == serocs_bridge::config::HumanSource::Ros)
        .then(serocs_bridge::ros1::tf_buffer::TfLimits::default);
    bc.diagnostics_period = settings.diagnostics_period;
    bc.telemetry.link_names = model.link_names().to_vec();
    bc.trajectories = cfg
        .trajectory_following()
        .map(|p| (model.clone(), p.goal_tolerance));
    match Ros1Bridge::start(bc) {
        Ok(b) => Some(b),
        Err(e) => {
            tracing::warn!("ROS 1 node not started: {e}");
            None
        }
    }
}
