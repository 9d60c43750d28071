//! Recording a `serocs run` session to MCAP: the ROS topics serocs publishes, mapped from the
//! cell's telemetry by the same functions the ROS 1 node uses (`ros1::telemetry`), so the file
//! holds exactly what rviz and rostopic see, whether or not a ROS master is up; and the LCM
//! telemetry, mapped by the LCM publisher's own function (`lcm::telemetry`) and recorded in
//! its ROS 1 form on `/lcm/<channel>` topics (`lcm::mcap`), so `serocs replay` can publish it
//! on LCM again.
//!
//! The control thread offers each tick's [`TelemetryFrame`] to a bounded drop-oldest queue;
//! this module's thread maps and serialises it and hands the messages to the MCAP
//! [`Recorder`](crate::record::Recorder), which writes on its own thread.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serocs_control::robot::RobotModel;
use serocs_ros1_msgs::{RosMessage, Time, tf2_msgs};

use serocs_control::telemetry::Telemetry;

use crate::config::RunConfig;
use crate::lcm::PublisherStatsHandle;
use crate::lcm::mcap::TelemetryTopics;
use crate::lcm::telemetry::TelemetryMessages;
use crate::queue::{DropOldest, QueueStats};
use crate::record::{FailureFlag, RecordError, RecordItem, RecordReport, Recorder, TopicInfo};
use crate::ros1::bridge_thread::TelemetryFrame;
use crate::ros1::robot_frames;
use crate::ros1::telemetry::{self as map, TelemetryConfig};
use crate::ros1::tf::{FrameTransform, transform_stamped};

/// Telemetry frames waiting for the mapping thread (≈ 0.5 s at 125 Hz).
const QUEUE: usize = 64;

/// Topic names as the node resolves them with the default `serocs` name and no namespace.
const NODE: &str = "/serocs";

/// A running session recorder.
pub struct SessionRecorder {
    frames: DropOldest<TelemetryFrame>,
    failed: FailureFlag,
    thread: Option<JoinHandle<Result<RecordReport, RecordError>>>,
}

impl std::fmt::Debug for SessionRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SessionRecorder({:?})", self.frames.stats())
    }
}

struct Topics {
    joints: Arc<TopicInfo>,
    tf: Arc<TopicInfo>,
    tf_static: Arc<TopicInfo>,
    human: Arc<TopicInfo>,
    prediction: Arc<TopicInfo>,
    plan: Arc<TopicInfo>,
    diagnostics: Arc<TopicInfo>,
    command: Arc<TopicInfo>,
}

fn topic<M: RosMessage>(name: &str, latching: bool) -> Arc<TopicInfo> {
    let mut t = TopicInfo::new(name, M::TYPE, M::MD5SUM, M::DEFINITION);
    t.callerid = NODE.into();
    t.latching = latching;
    Arc::new(t)
}

/// Resolves the telemetry config's relative (`x`) and private (`~x`) names for the default node.
fn resolve(name: &str) -> String {
    if let Some(private) = name.strip_prefix('~') {
        format!("{NODE}/{private}")
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("/{name}")
    }
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn stamp_of(ns: u64) -> Time {
    Time {
        sec: (ns / 1_000_000_000) as u32,
        nsec: (ns % 1_000_000_000) as u32,
    }
}

fn item<M: RosMessage>(topic: &Arc<TopicInfo>, ns: u64, msg: &M) -> RecordItem {
    RecordItem {
        topic: Arc::clone(topic),
        log_time_ns: ns,
        publish_time_ns: ns,
        data: msg.to_bytes(),
    }
}

fn tf_message(stamp: Time, frames: &[FrameTransform]) -> tf2_msgs::TFMessage {
    tf2_msgs::TFMessage {
        transforms: frames
            .iter()
            .filter_map(|f| transform_stamped(stamp, f))
            .collect(),
    }
}

impl SessionRecorder {
    /// Opens `cfg.record.path` and starts recording; the fixed frames of `model` are written
    /// once on the latched `/tf_static`. `lcm` reads the LCM publisher's counters, which
    /// `timing_t` carries (zero without one).
    pub fn start(
        cfg: &RunConfig,
        model: &RobotModel,
        lcm: Option<PublisherStatsHandle<Telemetry>>,
    ) -> Result<Self, RecordError> {
        let recorder = Recorder::start(&cfg.record.path, &cfg.record.recorder_options())?;
        let failed = recorder.failure_flag();
        let stop_mapping = failed.clone();
        let tcfg = TelemetryConfig {
            joint_names: model.joint_names().to_vec(),
            link_names: model.link_names().to_vec(),
            body: map::BodyDrawing::of(&cfg.ssa),
            ..TelemetryConfig::default()
        };
        // The node's rule for what each record gives (new states only, diagnostics at their
        // rate), so the recording holds what a bag of the live topics would.
        let mut schedule = map::OutputSchedule::new(std::time::Duration::from_secs_f64(
            1.0 / cfg.ros.diagnostics_hz,
        ));
        let topics = Topics {
            joints: topic::<serocs_ros1_msgs::sensor_msgs::JointState>(
                &resolve(&tcfg.joint_states_topic),
                false,
            ),
            tf: topic::<tf2_msgs::TFMessage>("/tf", false),
            tf_static: topic::<tf2_msgs::TFMessage>("/tf_static", true),
            human: topic::<serocs_ros1_msgs::visualization_msgs::MarkerArray>(
                &resolve(&tcfg.human_markers_topic),
                false,
            ),
            prediction: topic::<serocs_ros1_msgs::visualization_msgs::MarkerArray>(
                &resolve(&tcfg.prediction_markers_topic),
                false,
            ),
            plan: topic::<serocs_ros1_msgs::visualization_msgs::MarkerArray>(
                &resolve(&tcfg.plan_markers_topic),
                false,
            ),
            diagnostics: topic::<serocs_ros1_msgs::diagnostic_msgs::DiagnosticArray>(
                "/diagnostics",
                false,
            ),
            command: topic::<serocs_ros1_msgs::sensor_msgs::JointState>(
                &resolve(&tcfg.command_topic),
                false,
            ),
        };
        let lcm_topics = TelemetryTopics::new(NODE);
        let joint_names = model.joint_names().to_vec();
        let link_chain = model.link_names().to_vec();
        let link_names = robot_frames::link_frames(model);
        let fixed = robot_frames::fixed_frames(model);
        let ns = now_ns();
        recorder.push(item(
            &topics.tf_static,
            ns,
            &tf_message(stamp_of(ns), &fixed),
        ));
        let frames: DropOldest<TelemetryFrame> = DropOldest::new(QUEUE);
        let rx = frames.clone();
        let thread = std::thread::Builder::new()
            .name("record-map".into())
            .spawn(move || {
                let mut links: Vec<FrameTransform> = link_names
                    .iter()
                    .map(|(p, c)| FrameTransform::new(p, c, nalgebra::Isometry3::identity()))
                    .collect();
                let mut last = 0u64;
                loop {
                    let Some(frame) = rx.pop_timeout(Duration::from_millis(50)) else {
                        if rx.is_closed() {
                            break;
                        }
                        continue;
                    };
                    if stop_mapping.failed() {
                        // The recording stopped on a write error: nothing to map for.
                        continue;
                    }
                    // Log times strictly increase; stamps are the node's (the tick's time,
                    // the state's receive time for the robot).
                    let ns = now_ns().max(last + 1);
                    last = ns;
                    let t = &frame.telemetry;
                    let out = schedule.next(t, stamp_of(ns));
                    let stamp = out.tick;
                    let n = frame.link_count.min(links.len());
                    for (l, pose) in links.iter_mut().zip(&frame.link_poses[..n]) {
                        l.pose = *pose;
                    }
                    if let Some(at) = out.robot_state {
                        recorder.push(item(&topics.joints, ns, &map::joint_state(at, &tcfg, t)));
                        recorder.push(item(&topics.tf, ns, &tf_message(at, &links[..n])));
                    }
                    recorder.push(item(
                        &topics.command,
                        ns,
                        &map::command_state(stamp, &tcfg, t),
                    ));
                    let human = map::human_transforms(&tcfg, t);
                    if !human.is_empty() {
                        recorder.push(item(&topics.tf, ns, &tf_message(stamp, &human)));
                    }
                    recorder.push(item(
                        &topics.human,
                        ns,
                        &map::human_markers(stamp, &tcfg, t),
                    ));
                    recorder.push(item(
                        &topics.prediction,
                        ns,
                        &map::prediction_markers(stamp, &tcfg, t),
                    ));
                    recorder.push(item(&topics.plan, ns, &map::plan_markers(stamp, &tcfg, t)));
                    if out.diagnostics {
                        recorder.push(item(
                            &topics.diagnostics,
                            ns,
                            &map::diagnostics(stamp, &tcfg, t, true),
                        ));
                    }
                    let stats = lcm.as_ref().map(|h| h.get()).unwrap_or_default();
                    let messages = TelemetryMessages::from_telemetry(t, &joint_names, &stats)
                        .with_link_names(&link_chain);
                    match lcm_topics.items(&messages, ns) {
                        Ok(items) => items.into_iter().for_each(|i| recorder.push(i)),
                        Err(e) => tracing::warn!("LCM telemetry not recorded: {e}"),
                    }
                }
                recorder.finish()
            })
            .map_err(RecordError::Io)?;
        Ok(Self {
            frames,
            failed,
            thread: Some(thread),
        })
    }

    /// Offers one tick's frame; never blocks (the oldest waiting frame is dropped when full).
    pub fn offer(&self, frame: TelemetryFrame) {
        self.frames.push(frame);
    }

    /// Whether a write error stopped the recording (fault `record_failed`); one atomic load,
    /// for the control loop's every tick.
    pub fn failed(&self) -> bool {
        self.failed.failed()
    }

    /// Counters of the frame queue (drops are ticks the mapping thread could not keep up with).
    pub fn queue_stats(&self) -> QueueStats {
        self.frames.stats()
    }

    /// Drains what is queued, finishes the file and reports what was written.
    pub fn finish(mut self) -> Result<RecordReport, RecordError> {
        self.frames.close();
        match self.thread.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RecordError::Io(std::io::Error::other(
                "the recording thread panicked",
            ))),
            None => unreachable!("finish consumes the recorder"),
        }
    }
}
