//! `serocs replay FILE.mcap`: republishes a recording to ROS 1 and LCM at recorded speed (or
//! faster), on the same topics, types and latching as recorded, so rviz, tf tools, rosbag,
//! lcm-spy and lcm-logger see the session again.
//!
//! ROS: each channel's schema name picks the message type; the bytes are decoded by the
//! generated type (which also checks them) and published through a typed publisher.
//! LCM: a channel with `lcm_channel` / `lcm_type` metadata (the `/lcm/…` topics, see
//! `serocs_bridge::lcm::mcap`) is decoded from its ROS 1 form into the LCM type, encoded as LCM
//! and published on the original LCM channel. A channel of a type serocs does not know is
//! skipped and counted.
//!
//! `--clock` also publishes `/clock` (rosgraph_msgs/Clock) with the recorded time, as
//! `rosbag play --clock` does, so rviz and tf listeners running with `use_sim_time` follow the
//! replay's time instead of the wall clock (the replayed stamps are the recording's).

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::Context as _;
use serocs_bridge::lcm::mcap::{
    LCM_CHANNEL_KEY, LCM_FINGERPRINT_KEY, LCM_TYPE_KEY, fingerprint_matches, lcm_from_ros1,
};
use serocs_bridge::lcm::{LcmSender, LcmUrl};
use serocs_bridge::record::{ReplayMessage, ReplayOptions, SystemClock, replay};
use serocs_bridge::ros1::msgs::{
    RosMessage, Time, diagnostic_msgs, geometry_msgs, rosgraph_msgs, sensor_msgs, std_msgs,
    tf2_msgs, visualization_msgs,
};
use serocs_bridge::ros1::{Node, NodeOptions};
use serocs_bridge::shutdown::Shutdown;

/// Arguments of `serocs replay`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The recording (written by `serocs run --record`).
    file: PathBuf,
    /// Playback speed factor, > 0 (1 = as recorded, 2 = twice as fast, inf = no waiting).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true,
          value_parser = super::arg::positive_or_inf)]
    speed: f64,
    /// Only these topics (repeatable); all when absent.
    #[arg(long = "topic")]
    topics: Vec<String>,
    /// ROS node name.
    #[arg(long, default_value = "serocs_replay")]
    name: String,
    /// LCM URL to publish the LCM telemetry on (default: `LCM_DEFAULT_URL`, else
    /// `udpm://239.255.76.67:7667?ttl=0`).
    #[arg(long)]
    lcm_url: Option<String>,
    /// Do not publish on LCM (the `/lcm/…` channels are skipped).
    #[arg(long)]
    no_lcm: bool,
    /// Do not start a ROS node (only the LCM channels are replayed).
    #[arg(long)]
    no_ros: bool,
    /// Only read the file and summarise it (complete or truncated at t, records and topics,
    /// records skipped and why); publish nothing. Exits non-zero when the file cannot be read
    /// at all.
    #[arg(long)]
    check: bool,
    /// Publish `/clock` (rosgraph_msgs/Clock) with the recorded time, for nodes running with
    /// `/use_sim_time` true: before each message whose log time is at least 10 ms after the
    /// last clock published, so the clock runs at most 100 Hz and at most 10 ms behind.
    #[arg(long)]
    clock: bool,
    /// ROS arguments: remappings `from:=to`, `__name:=`, `__ns:=`, `__master:=`, `__ip:=`.
    #[arg(value_name = "ROS_ARG", value_parser = super::arg::ros_arg)]
    ros_args: Vec<String>,
}

/// Shortest recorded time between two `/clock` messages, ns (rosbag play's default 100 Hz).
const CLOCK_STEP_NS: u64 = 10_000_000;

/// The ROS time of a recorded log time.
fn ros_time(ns: u64) -> Time {
    Time {
        sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
        nsec: (ns % 1_000_000_000) as u32,
    }
}

/// A publisher for one recorded channel, erased over the message type.
type Sink = Box<dyn Fn(&[u8]) -> Result<(), String>>;

fn sink_for<M: RosMessage>(node: &Node, topic: &str, latched: bool) -> Result<Sink, String> {
    let publisher = node
        .advertise::<M>(topic, latched)
        .map_err(|e| format!("advertising {topic}: {e}"))?;
    Ok(Box::new(move |bytes: &[u8]| {
        let m = M::from_bytes(bytes).map_err(|e| format!("{}: {e}", M::TYPE))?;
        publisher.publish(&m);
        Ok(())
    }))
}

fn make_sink(node: &Node, m: &ReplayMessage<'_>) -> Result<Option<Sink>, String> {
    let (t, l) = (m.topic, m.latching);
    Ok(Some(match m.schema_name {
        "sensor_msgs/JointState" => sink_for::<sensor_msgs::JointState>(node, t, l)?,
        "tf2_msgs/TFMessage" => sink_for::<tf2_msgs::TFMessage>(node, t, l)?,
        "visualization_msgs/MarkerArray" => {
            sink_for::<visualization_msgs::MarkerArray>(node, t, l)?
        }
        "visualization_msgs/Marker" => sink_for::<visualization_msgs::Marker>(node, t, l)?,
        "diagnostic_msgs/DiagnosticArray" => {
            sink_for::<diagnostic_msgs::DiagnosticArray>(node, t, l)?
        }
        "geometry_msgs/PointStamped" => sink_for::<geometry_msgs::PointStamped>(node, t, l)?,
        "std_msgs/String" => sink_for::<std_msgs::String>(node, t, l)?,
        _ => return Ok(None),
    }))
}

/// The sink's error: a message that would not decode or a topic that would not advertise.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct SinkError(String);

/// Where one recorded channel goes.
enum Route {
    /// A typed ROS publisher.
    Ros(Sink),
    /// LCM channel and type of a recorded LCM channel.
    Lcm { channel: String, lcm_type: String },
    /// Not replayed (unknown type, or its transport is off); counted.
    Skip,
}

fn route(node: Option<&Node>, lcm_on: bool, m: &ReplayMessage<'_>) -> Result<Route, SinkError> {
    if let (Some(channel), Some(lcm_type)) = (
        m.metadata.get(LCM_CHANNEL_KEY),
        m.metadata.get(LCM_TYPE_KEY),
    ) {
        let recorded = m.metadata.get(LCM_FINGERPRINT_KEY);
        if let Some(fp) = recorded
            && fingerprint_matches(lcm_type, fp) == Some(false)
        {
            tracing::warn!(
                "{}: recorded with another version of {lcm_type} (fingerprint {fp}); skipped",
                m.topic
            );
            return Ok(Route::Skip);
        }
        return Ok(if lcm_on {
            Route::Lcm {
                channel: channel.clone(),
                lcm_type: lcm_type.clone(),
            }
        } else {
            Route::Skip
        });
    }
    let Some(node) = node else {
        return Ok(Route::Skip);
    };
    Ok(match make_sink(node, m).map_err(SinkError)? {
        Some(s) => Route::Ros(s),
        None => {
            tracing::warn!(
                "{}: type {} is not known to serocs; skipped",
                m.topic,
                m.schema_name
            );
            Route::Skip
        }
    })
}

/// `--check`: the summary of [`serocs_bridge::record::scan::check`], no node, no socket.
fn check(file: &std::path::Path) -> anyhow::Result<()> {
    let f = std::fs::File::open(file).with_context(|| format!("opening {}", file.display()))?;
    let report = serocs_bridge::record::scan::check(
        std::io::BufReader::with_capacity(256 * 1024, f),
        serocs_bridge::record::ScanOptions::default(),
    )
    .with_context(|| format!("{}", file.display()))?;
    print!("{}: {report}", file.display());
    if !report.readable() {
        anyhow::bail!("{}: no readable MCAP Header record", file.display());
    }
    Ok(())
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    if args.check {
        return check(&args.file);
    }
    let shutdown = Shutdown::new();
    let _signals = shutdown.install_signal_handlers()?;
    let node = if args.no_ros {
        None
    } else {
        Some(
            Node::start(NodeOptions::from_env(&args.name, &args.ros_args))
                .context("starting the ROS 1 node")?,
        )
    };
    let mut lcm = if args.no_lcm {
        None
    } else {
        let url = match &args.lcm_url {
            Some(u) => LcmUrl::parse(u),
            None => LcmUrl::from_env(),
        }
        .map_err(|e| anyhow::anyhow!("--lcm-url: {e}"))?;
        Some(LcmSender::new(&url).context("opening the LCM socket")?)
    };
    let lcm_on = lcm.is_some();
    let clock = match (&node, args.clock) {
        (Some(node), true) => Some(
            node.advertise::<rosgraph_msgs::Clock>("/clock", false)
                .context("advertising /clock")?,
        ),
        (None, true) => anyhow::bail!("--clock needs the ROS node (drop --no-ros)"),
        _ => None,
    };
    let mut last_clock: Option<u64> = None;
    let mut routes: HashMap<String, Route> = HashMap::new();
    let (mut skipped, mut lcm_sent) = (0u64, 0u64);
    let options = ReplayOptions {
        speed: args.speed,
        topics: args.topics.clone(),
        ..ReplayOptions::default()
    };
    let mut wall = SystemClock::new(Some(shutdown.clone()));
    let report = replay(&args.file, &options, &mut wall, |m| {
        if let Some(publisher) = &clock
            && last_clock.is_none_or(|c| m.log_time_ns >= c.saturating_add(CLOCK_STEP_NS))
        {
            publisher.publish(&rosgraph_msgs::Clock {
                clock: ros_time(m.log_time_ns),
            });
            last_clock = Some(m.log_time_ns);
        }
        if !routes.contains_key(m.topic) {
            let r = route(node.as_ref(), lcm_on, m)?;
            routes.insert(m.topic.to_string(), r);
        }
        match routes.get(m.topic) {
            Some(Route::Ros(sink)) => sink(m.data).map_err(SinkError),
            Some(Route::Lcm { channel, lcm_type }) => {
                let bytes = lcm_from_ros1(lcm_type, m.data)
                    .map_err(|e| SinkError(format!("{}: {e}", m.topic)))?;
                if let Some(sender) = lcm.as_mut() {
                    sender
                        .publish(channel, &bytes)
                        .map_err(|e| SinkError(format!("publishing {channel} on LCM: {e}")))?;
                    lcm_sent += 1;
                }
                Ok(())
            }
            Some(Route::Skip) | None => {
                skipped += 1;
                Ok(())
            }
        }
    })
    .with_context(|| format!("replaying {}", args.file.display()))?;
    println!(
        "replayed {} messages from {} ({} on LCM, {} skipped{}{})",
        report.messages,
        args.file.display(),
        lcm_sent,
        report.skipped + skipped,
        if report.stopped {
            ", stopped early"
        } else {
            ""
        },
        report
            .truncated
            .map(|t| format!(", file truncated: {t}"))
            .unwrap_or_default()
    );
    if let Some(node) = node {
        node.shutdown();
    }
    Ok(())
}
