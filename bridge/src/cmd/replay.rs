//! `serocs replay FILE.mcap`: republishes a recording to ROS 1 at recorded speed (or faster),
//! on the same topics, types and latching as recorded, so rviz, tf tools and rosbag see the
//! session again.
//!
//! Each channel's schema name picks the message type; the bytes are decoded by the generated
//! type (which also checks them) and published through a typed publisher. A channel of a type
//! serocs does not know is skipped and counted.

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::Context as _;
use serocs_bridge::record::{ReplayMessage, ReplayOptions, SystemClock, replay};
use serocs_bridge::ros1::msgs::{
    RosMessage, diagnostic_msgs, geometry_msgs, sensor_msgs, std_msgs, tf2_msgs, visualization_msgs,
};
use serocs_bridge::ros1::{Node, NodeOptions};
use serocs_bridge::shutdown::Shutdown;

/// Arguments of `serocs replay`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The recording (written by `serocs run --record`).
    file: PathBuf,
    /// Playback speed factor (1 = as recorded, 2 = twice as fast).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Only these topics (repeatable); all when absent.
    #[arg(long = "topic")]
    topics: Vec<String>,
    /// ROS node name.
    #[arg(long, default_value = "serocs_replay")]
    name: String,
    /// ROS arguments: remappings `from:=to`, `__name:=`, `__ns:=`, `__master:=`, `__ip:=`.
    #[arg(value_name = "ROS_ARG", value_parser = ros_arg)]
    ros_args: Vec<String>,
}

/// Accepts only `name:=value` ROS arguments as positionals.
fn ros_arg(s: &str) -> Result<String, String> {
    if s.contains(":=") {
        Ok(s.to_string())
    } else {
        Err(format!("`{s}` is not a ROS argument (name:=value)"))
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

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let shutdown = Shutdown::new();
    let _signals = shutdown.install_signal_handlers()?;
    let ros_args: Vec<String> = std::env::args().filter(|a| a.contains(":=")).collect();
    let node = Node::start(NodeOptions::from_env(&args.name, &ros_args))
        .context("starting the ROS 1 node")?;
    let mut sinks: HashMap<String, Option<Sink>> = HashMap::new();
    let mut unknown = 0u64;
    let options = ReplayOptions {
        speed: args.speed,
        topics: args.topics.clone(),
        ..ReplayOptions::default()
    };
    let mut clock = SystemClock::new(Some(shutdown.clone()));
    let report = replay(&args.file, &options, &mut clock, |m| {
        if !sinks.contains_key(m.topic) {
            let s = make_sink(&node, m).map_err(SinkError)?;
            if s.is_none() {
                tracing::warn!(
                    "{}: type {} is not known to serocs; skipped",
                    m.topic,
                    m.schema_name
                );
            }
            sinks.insert(m.topic.to_string(), s);
        }
        match sinks.get(m.topic).and_then(|s| s.as_ref()) {
            Some(sink) => sink(m.data).map_err(SinkError),
            None => {
                unknown += 1;
                Ok(())
            }
        }
    })
    .with_context(|| format!("replaying {}", args.file.display()))?;
    println!(
        "replayed {} messages from {} ({} skipped{}{})",
        report.messages,
        args.file.display(),
        report.skipped + unknown,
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
    node.shutdown();
    Ok(())
}
