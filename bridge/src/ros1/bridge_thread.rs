//! The ROS 1 side of serocs on its own thread: the control loop pushes one
//! [`TelemetryFrame`] per tick into a bounded drop-oldest queue (a memcpy, no allocation, never
//! blocks), and takes human observations out of another. Everything that allocates or touches
//! a socket (mapping, serialising, the node) happens on the bridge thread.

use super::action_server::{TrajectoryCommand, TrajectoryInterface};
use super::human_input::HumanInput;
use super::node::{Node, NodeError, NodeOptions};
use super::telemetry::{TelemetryConfig, TelemetryPublisher};
use super::tf::{FrameTransform, Isometry3, Vector3};
use super::tf_buffer::TfLimits;
use super::tf_listener::TfListenerStats;
use super::xmlrpc::Value;
use crate::queue::DropOldest;
use crate::sync::lock;
use serocs_control::telemetry::RejectReason;
use serocs_control::telemetry::Telemetry;
use serocs_ros1_msgs::Time;
use serocs_ros1_msgs::industrial_msgs::RobotStatus;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Trajectory commands (goals, cancels) buffered for the control loop, which takes them all
/// every tick: more than this many between two ticks and the oldest are dropped.
pub const TRAJECTORY_COMMANDS: usize = 8;

/// Most robot link frames per tick (6 joints, flange, tool and spares).
pub const MAX_LINK_FRAMES: usize = 16;

/// One tick for the ROS side: the telemetry record plus the link poses from forward
/// kinematics, in the order of [`Ros1BridgeConfig::link_frames`].
#[derive(Debug, Clone)]
pub struct TelemetryFrame {
    /// The cell's telemetry of this tick.
    pub telemetry: Telemetry,
    /// Pose of each link frame in its parent.
    pub link_poses: [Isometry3<f64>; MAX_LINK_FRAMES],
    /// How many of `link_poses` are used.
    pub link_count: usize,
}

/// A human observation received from the lab's tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanSample {
    /// Header stamp of the wrist observation (the tracker's capture time, ROS time).
    pub stamp: Time,
    /// When the bridge thread took it from the subscriber.
    pub received: Instant,
    /// The node's ROS time at `received` minus `stamp`, s: how old the sample was then, on
    /// the tracker's clock as far as it agrees with ours (`crate::human_clock`).
    pub age_at_receipt: f64,
    /// Right wrist in the configured frame, metres.
    pub wrist: Vector3<f64>,
    /// The latest action label received so far.
    pub action: Option<u32>,
}

/// How to run the ROS 1 bridge.
#[derive(Debug, Clone)]
pub struct Ros1BridgeConfig {
    /// The node (name, master, remaps, addresses).
    pub node: NodeOptions,
    /// Frames and topics of the telemetry mapping.
    pub telemetry: TelemetryConfig,
    /// `(parent, child)` of each link pose of [`TelemetryFrame::link_poses`]; empty when the
    /// lab runs robot_state_publisher for the link frames.
    pub link_frames: Vec<(String, String)>,
    /// Fixed frames, published once, latched, on `/tf_static`.
    pub static_frames: Vec<FrameTransform>,
    /// The URDF to set as `robot_description` when the lab has none.
    pub robot_description: Option<String>,
    /// Wrist input topic (remappable).
    pub wrist_topic: String,
    /// Action-label input topic (remappable).
    pub action_topic: String,
    /// The frame the wrist is used in (points in other frames are transformed into it).
    pub wrist_frame: String,
    /// Run the TF listener (`/tf`, `/tf_static`) with these bounds, so wrist points in
    /// other frames are transformed; `None`: such points are rejected.
    pub tf: Option<TfLimits>,
    /// Capacity of the telemetry and human queues.
    pub queue: usize,
    /// Forward serocs' log (INFO and above) to `/rosout` ([`super::rosout`]).
    pub rosout: bool,
    /// Where the operator services `~stop`, `~resume`, `~reset_fault` hand their commands
    /// (none: not advertised).
    pub operator: Option<crate::operator::OperatorDesk>,
    /// Time between two `/diagnostics` messages (`ros.diagnostics_hz`).
    pub diagnostics_period: Duration,
    /// Serve the lab's trajectories (`joint_trajectory_action`, `joint_path_command`) for
    /// this robot, with this default goal tolerance, rad (`task.source = "ros"`).
    pub trajectories: Option<(serocs_control::robot::RobotModel, f64)>,
}

impl Ros1BridgeConfig {
    /// Defaults around the given node options.
    pub fn new(node: NodeOptions) -> Self {
        Self {
            node,
            telemetry: TelemetryConfig::default(),
            link_frames: Vec::new(),
            static_frames: Vec::new(),
            robot_description: None,
            wrist_topic: super::human_input::WRIST_TOPIC.into(),
            action_topic: super::human_input::ACTION_TOPIC.into(),
            wrist_frame: "base_link".into(),
            tf: Some(TfLimits::default()),
            queue: 8,
            operator: None,
            rosout: false,
            diagnostics_period: Duration::from_millis(500),
            trajectories: None,
        }
    }
}

/// The running bridge thread and its node.
pub struct Ros1Bridge {
    node: Arc<Node>,
    rosout: Option<super::rosout::RosoutForwarder>,
    telemetry: DropOldest<TelemetryFrame>,
    human: DropOldest<HumanSample>,
    trajectory_commands: DropOldest<TrajectoryCommand>,
    tf_stats: Arc<Mutex<Option<TfListenerStats>>>,
    human_rejected: Arc<[AtomicU64; RejectReason::COUNT]>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Ros1Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Ros1Bridge({:?})", self.node)
    }
}

impl Ros1Bridge {
    /// Starts the node (master absent is fine) and the bridge thread.
    pub fn start(cfg: Ros1BridgeConfig) -> Result<Self, NodeError> {
        let node = Arc::new(Node::start(cfg.node.clone())?);
        if let Some(urdf) = &cfg.robot_description {
            node.set_param_if_absent("robot_description", Value::str(urdf))?;
        }
        if let Some(desk) = &cfg.operator {
            super::operator_services::advertise(&node, desk)?;
        }
        let mut publisher = TelemetryPublisher::new(
            &node,
            cfg.telemetry.clone(),
            &cfg.static_frames,
            cfg.diagnostics_period,
        )?;
        let status_pub = node.advertise::<RobotStatus>(super::robot_status::TOPIC, false)?;
        let mut input =
            HumanInput::new(&node, &cfg.wrist_topic, &cfg.action_topic, &cfg.wrist_frame)?;
        if let Some(limits) = cfg.tf {
            input.listen_tf(&node, limits)?;
        }
        let mut trajectories = match &cfg.trajectories {
            Some((model, tolerance)) => {
                Some(TrajectoryInterface::new(&node, model.clone(), *tolerance)?)
            }
            None => None,
        };
        let trajectory_commands: DropOldest<TrajectoryCommand> =
            DropOldest::new(TRAJECTORY_COMMANDS);
        let tf_stats = Arc::new(Mutex::new(input.tf_stats()));
        let telemetry: DropOldest<TelemetryFrame> = DropOldest::new(cfg.queue);
        let human = DropOldest::new(cfg.queue);
        let human_rejected: Arc<[AtomicU64; RejectReason::COUNT]> =
            Arc::new(std::array::from_fn(|_| AtomicU64::new(0)));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (node, telemetry, human, stop) =
                (node.clone(), telemetry.clone(), human.clone(), stop.clone());
            let commands = trajectory_commands.clone();
            let started = Instant::now();
            let tf_stats = Arc::clone(&tf_stats);
            let rejected = human_rejected.clone();
            let links = cfg.link_frames.clone();
            std::thread::Builder::new()
                .name("ros1-bridge".into())
                .spawn(move || {
                    let mut frames: Vec<FrameTransform> = links
                        .iter()
                        .map(|(p, c)| FrameTransform::new(p, c, Isometry3::identity()))
                        .collect();
                    let mut status_schedule = super::robot_status::StatusSchedule::default();
                    while !stop.load(Ordering::Relaxed) {
                        let frame = telemetry.pop_timeout(Duration::from_millis(10));
                        if let Some(iface) = trajectories.as_mut() {
                            iface.poll(
                                started.elapsed().as_secs_f64(),
                                node.now(),
                                frame.as_ref().map(|f| &f.telemetry.trajectory),
                                |c| {
                                    commands.push(c);
                                },
                            );
                        }
                        if let Some(frame) = frame {
                            let now = node.now();
                            let status = super::robot_status::robot_status(&frame.telemetry, now);
                            if status_schedule.due(now.as_secs_f64(), &status) {
                                status_pub.publish(&status);
                            }
                            let n = frame.link_count.min(frames.len());
                            for (f, pose) in frames.iter_mut().zip(&frame.link_poses[..n]) {
                                f.pose = *pose;
                            }
                            publisher.publish(
                                node.now(),
                                &frame.telemetry,
                                &frames[..n],
                                node.master_connected(),
                            );
                        }
                        while let Some(w) = input.poll_wrist() {
                            let action = input.poll_action();
                            let received = Instant::now();
                            let ros_now = node.now().as_secs_f64();
                            human.push(HumanSample {
                                stamp: w.stamp,
                                received,
                                age_at_receipt: ros_now - w.stamp.as_secs_f64(),
                                wrist: w.position,
                                action,
                            });
                        }
                        if let Some(stats) = input.tf_stats() {
                            *lock(&tf_stats) = Some(stats);
                        }
                        for (c, n) in rejected.iter().zip(input.rejected_by_reason()) {
                            c.store(n, Ordering::Relaxed);
                        }
                    }
                })?
        };
        let rosout = if cfg.rosout {
            Some(super::rosout::RosoutForwarder::start(Arc::clone(&node))?)
        } else {
            None
        };
        Ok(Self {
            node,
            rosout,
            telemetry,
            human,
            trajectory_commands,
            tf_stats,
            human_rejected,
            stop,
            thread: Some(thread),
        })
    }

    /// The queue the control loop pushes telemetry into (push never blocks).
    pub fn telemetry_sender(&self) -> DropOldest<TelemetryFrame> {
        self.telemetry.clone()
    }

    /// The queue the control loop takes the lab's trajectory commands from (`try_pop`; empty
    /// unless [`Ros1BridgeConfig::trajectories`] is set).
    pub fn trajectory_receiver(&self) -> DropOldest<TrajectoryCommand> {
        self.trajectory_commands.clone()
    }

    /// The queue the control loop takes human observations from (`try_pop`).
    pub fn human_receiver(&self) -> DropOldest<HumanSample> {
        self.human.clone()
    }

    /// Counters of the TF listener as of the bridge thread's last pass (`None` when it does
    /// not run): transforms stored and refused, points transformed and unresolved.
    pub fn tf_stats(&self) -> Option<TfListenerStats> {
        *lock(&self.tf_stats)
    }

    /// The wrist input's rejections so far by [`RejectReason`] (wrong frame, non-finite,
    /// malformed), as the bridge thread last counted them.
    pub fn human_rejected(&self) -> [u64; RejectReason::COUNT] {
        std::array::from_fn(|i| self.human_rejected[i].load(Ordering::Relaxed))
    }

    /// A handle reading [`human_rejected`](Self::human_rejected) from another thread.
    pub fn human_rejected_source(
        &self,
    ) -> impl Fn() -> [u64; RejectReason::COUNT] + Send + 'static {
        let counts = self.human_rejected.clone();
        move || std::array::from_fn(|i| counts[i].load(Ordering::Relaxed))
    }

    /// The node (master state, parameters, extra topics).
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// Stops the thread, then the node (unregistering from the master).
    pub fn shutdown(mut self) {
        self.stop_thread();
    }

    fn stop_thread(&mut self) {
        // The log of the stop itself still goes out while the node is up.
        self.rosout.take();
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.telemetry.close();
        self.human.close();
        self.trajectory_commands.close();
    }
}

impl Drop for Ros1Bridge {
    fn drop(&mut self) {
        self.stop_thread();
    }
}
