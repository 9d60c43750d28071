//! The one place where serocs' per-tick [`Telemetry`] becomes ROS 1 messages, all of
//! standard types so stock tools need no serocs package: `joint_states`
//! (sensor_msgs/JointState), `/diagnostics` (diagnostic_msgs/DiagnosticArray), MarkerArrays
//! for the human, the prediction and the CFS plan (visualization_msgs), and the human frames
//! on `/tf`. The robot's link frames come from the caller (forward kinematics lives in
//! control), as [`FrameTransform`]s.
//!
//! The mapping functions are pure (telemetry + stamp in, message out) so they are tested
//! without a network; [`TelemetryPublisher`] owns the publishers.

use super::node::{Node, NodeError};
use super::publisher::Publisher;
use super::server::{ServerSnapshot, ServerStats};
use super::tf::{FrameTransform, TfBroadcaster, advance_stamp};
use crate::sentinel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serocs_control::geometry::HumanRadii;
use serocs_control::telemetry::{RejectReason, Telemetry, fault};
use serocs_ros1_msgs::{
    Duration, Time, diagnostic_msgs as dm, geometry_msgs as gm, sensor_msgs, std_msgs,
    visualization_msgs as vm,
};

/// Frame ids and topic names of the telemetry mapping.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryConfig {
    /// The robot base frame every position in telemetry is expressed in.
    pub base_frame: String,
    /// URDF joint names, in the order of the telemetry joint vectors
    /// (`RobotModel::joint_names`).
    pub joint_names: Vec<String>,
    /// Child frame of the observed (raw) right wrist.
    pub wrist_frame: String,
    /// Child frame of the filtered right wrist.
    pub wrist_filtered_frame: String,
    /// Child frame of the elbow (when tracked).
    pub elbow_frame: String,
    /// `hardware_id` in diagnostics.
    pub hardware_id: String,
    /// Topic of the joint states (relative: follows `__ns`).
    pub joint_states_topic: String,
    /// Topic of the human markers.
    pub human_markers_topic: String,
    /// Topic of the prediction markers.
    pub prediction_markers_topic: String,
    /// Topic of the plan markers.
    pub plan_markers_topic: String,
    /// Topic of the planned joint setpoint streamed to the controller (sensor_msgs/JointState).
    pub command_topic: String,
    /// Chain link names, root first (`RobotModel::link_names`): `closest_link` in
    /// `/diagnostics` is named by them (the index when the list is too short).
    pub link_names: Vec<String>,
    /// Sizes the human markers are drawn with, the safety controller's own, so rviz shows
    /// the body SSA keeps `d_min` from rather than a symbol of it.
    pub body: BodyDrawing,
}

/// The sizes of the human as the safety layer models it, for the markers: the body-part radii
/// and `d_min` of `[ssa]`, and the multiple of the prediction's standard deviation the cell
/// adds around predicted positions ([`CellConfig::uncertainty_sigmas`]).
///
/// [`CellConfig::uncertainty_sigmas`]: serocs_control::cell::CellConfig::uncertainty_sigmas
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyDrawing {
    /// Wrist sphere and forearm capsule radii, m (`ssa.radii`).
    pub radii: HumanRadii,
    /// Minimum separation SSA keeps from the body, m (`ssa.d_min`): the safety zone's extra
    /// radius.
    pub d_min: f64,
    /// k in the predicted-wrist spheres' radius k·σ.
    pub uncertainty_sigmas: f64,
}

impl Default for BodyDrawing {
    fn default() -> Self {
        let cell = serocs_control::cell::CellConfig::default();
        Self {
            radii: cell.ssa.radii,
            d_min: cell.ssa.d_min,
            uncertainty_sigmas: cell.uncertainty_sigmas,
        }
    }
}

impl BodyDrawing {
    /// The drawing of `ssa` (radii and `d_min`) with the cell's default σ multiple.
    pub fn of(ssa: &serocs_control::ssa::SsaParams) -> Self {
        Self {
            radii: ssa.radii,
            d_min: ssa.d_min,
            ..Self::default()
        }
    }
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        Self {
            base_frame: "base_link".into(),
            joint_names: (1..=6).map(|i| format!("joint_{i}")).collect(),
            wrist_frame: "human_right_wrist".into(),
            wrist_filtered_frame: "human_right_wrist_filtered".into(),
            elbow_frame: "human_right_elbow".into(),
            hardware_id: "fanuc_lrmate200id7l".into(),
            joint_states_topic: "joint_states".into(),
            human_markers_topic: "~human_markers".into(),
            prediction_markers_topic: "~prediction_markers".into(),
            plan_markers_topic: "~plan_markers".into(),
            command_topic: "~command".into(),
            link_names: Vec::new(),
            body: BodyDrawing::default(),
        }
    }
}

fn point(v: &Vector3<f64>) -> gm::Point {
    gm::Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn header(stamp: Time, frame: &str) -> std_msgs::Header {
    std_msgs::Header {
        seq: 0,
        stamp,
        frame_id: frame.to_string(),
    }
}

fn marker(stamp: Time, frame: &str, ns: &str, id: i32, kind: u8) -> vm::Marker {
    let mut m = vm::Marker {
        header: header(stamp, frame),
        ns: ns.to_string(),
        id,
        type_: i32::from(kind),
        action: i32::from(vm::Marker::ADD),
        ..Default::default()
    };
    m.pose.orientation.w = 1.0;
    // Markers outlive one tick by a little so a stalled serocs clears them from rviz.
    m.lifetime = Duration { sec: 1, nsec: 0 };
    m
}

fn delete_all(stamp: Time, frame: &str, ns: &str) -> vm::Marker {
    let mut m = marker(stamp, frame, ns, 0, vm::Marker::SPHERE);
    m.action = i32::from(vm::Marker::DELETEALL);
    m
}

fn sphere(
    stamp: Time,
    frame: &str,
    ns: &str,
    id: i32,
    at: &Vector3<f64>,
    diameter: f64,
    c: std_msgs::ColorRGBA,
) -> vm::Marker {
    let mut m = marker(stamp, frame, ns, id, vm::Marker::SPHERE);
    m.pose.position = point(at);
    m.scale = gm::Vector3 {
        x: diameter,
        y: diameter,
        z: diameter,
    };
    m.color = c;
    m
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `sensor_msgs/JointState` of the measured joints, URDF names and order. Only as many joints
/// as there are names are sent, so `len(name) == len(position)` as robot_state_publisher needs.
pub fn joint_state(stamp: Time, cfg: &TelemetryConfig, t: &Telemetry) -> sensor_msgs::JointState {
    joints(stamp, cfg, &t.robot.q, &t.robot.qd)
}

/// `sensor_msgs/JointState` of the setpoint streamed to the controller this tick (`~command`):
/// what serocs asked for, beside what the arm did on `joint_states`.
pub fn command_state(stamp: Time, cfg: &TelemetryConfig, t: &Telemetry) -> sensor_msgs::JointState {
    joints(stamp, cfg, &t.robot.q_cmd, &t.robot.qd_cmd)
}

fn joints(stamp: Time, cfg: &TelemetryConfig, q: &[f64], qd: &[f64]) -> sensor_msgs::JointState {
    let n = cfg.joint_names.len().min(q.len());
    sensor_msgs::JointState {
        header: header(stamp, ""),
        name: cfg.joint_names[..n].to_vec(),
        position: q[..n].iter().copied().map(sentinel::finite).collect(),
        velocity: qd[..n].iter().copied().map(sentinel::finite).collect(),
        effort: Vec::new(),
    }
}

/// ROS time (Unix time) of session time `t_s` in the record's clock, or `fallback` when the
/// record has no Unix origin (a session in virtual time, a hand-made record).
pub fn stamp_of(t: &Telemetry, t_s: f64, fallback: Time) -> Time {
    if t.unix_origin_ns == 0 {
        return fallback;
    }
    let ns = t.unix_ns(t_s).max(0);
    Time {
        sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
        nsec: (ns % 1_000_000_000) as u32,
    }
}

/// Which ROS messages one record gives, and their stamps: the rule both the node and the
/// recorder follow, so a bag and a recording hold the same stream.
///
/// - the measured joints (`joint_states`) and the robot's link frames on `/tf`: once per
///   **new controller state** (a new [`RobotTelemetry::state_seq`]), stamped with the time
///   serocs received that state — the controller reports about every 24 ms and a tick every
///   8 ms would otherwise repeat each state 3× with new stamps, skewing every velocity
///   estimate downstream;
/// - `~command`, the human frames and the markers: every record, stamped with the tick;
/// - `/diagnostics`: at `ros.diagnostics_hz`, by the record's own clock.
///
/// [`RobotTelemetry::state_seq`]: serocs_control::telemetry::RobotTelemetry::state_seq
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSchedule {
    diagnostics_period: f64,
    last_state_seq: u64,
    next_diagnostics: Option<f64>,
}

/// What [`OutputSchedule::next`] decided for one record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// Stamp of this tick (`~command`, human frames, markers, diagnostics).
    pub tick: Time,
    /// Stamp of the new controller state to publish (`joint_states`, robot `/tf`), if any.
    pub robot_state: Option<Time>,
    /// Whether `/diagnostics` is due.
    pub diagnostics: bool,
}

impl OutputSchedule {
    /// A schedule sending `/diagnostics` every `diagnostics_period` seconds.
    pub fn new(diagnostics_period: std::time::Duration) -> Self {
        Self {
            diagnostics_period: diagnostics_period.as_secs_f64(),
            last_state_seq: 0,
            next_diagnostics: None,
        }
    }

    /// The outputs of record `t`; `now` stamps records without a Unix origin.
    pub fn next(&mut self, t: &Telemetry, now: Time) -> Outputs {
        let tick = stamp_of(t, t.t, now);
        let seq = t.robot.state_seq;
        let robot_state = (seq != 0 && seq != self.last_state_seq).then(|| {
            self.last_state_seq = seq;
            stamp_of(t, t.robot.state_received_at, now)
        });
        let diagnostics = match self.next_diagnostics {
            Some(due) if t.t < due => false,
            _ => {
                // The next one a period after this one's due time (no drift), but never in
                // the past after a pause.
                let due = self.next_diagnostics.unwrap_or(t.t) + self.diagnostics_period;
                self.next_diagnostics = Some(if due <= t.t {
                    t.t + self.diagnostics_period
                } else {
                    due
                });
                true
            }
        };
        Outputs {
            tick,
            robot_state,
            diagnostics,
        }
    }
}

/// The marker colour scheme (docs/ros1.md, section "rviz"): one hue per thing, chosen to
/// stay apart from the FANUC yellow and dark grey of the robot model and from the red, green
/// and blue of rviz's TF axes, so each is told apart at a glance and by a pixel count.
pub mod palette {
    use serocs_ros1_msgs::std_msgs::ColorRGBA;
    /// The human's body (wrist sphere, forearm capsule): violet.
    pub const HUMAN: ColorRGBA = ColorRGBA {
        r: 0.75,
        g: 0.2,
        b: 0.85,
        a: 0.9,
    };
    /// The `d_min` safety zone around the body: the human's violet, nearly transparent.
    pub const SAFETY_ZONE: ColorRGBA = ColorRGBA {
        r: 0.75,
        g: 0.2,
        b: 0.85,
        a: 0.15,
    };
    /// The filtered wrist (what the predictor is fed): a small white dot inside the body.
    pub const FILTERED: ColorRGBA = ColorRGBA {
        r: 1.0,
        g: 1.0,
        b: 1.0,
        a: 0.9,
    };
    /// The predicted wrist positions and the line through them: light blue, alpha falling
    /// with lookahead (see [`super::prediction_markers`]).
    pub const PREDICTION: ColorRGBA = ColorRGBA {
        r: 0.2,
        g: 0.5,
        b: 1.0,
        a: 0.9,
    };
    /// The CFS plan (flange path): green.
    pub const PLAN: ColorRGBA = ColorRGBA {
        r: 0.1,
        g: 0.8,
        b: 0.2,
        a: 0.9,
    };
    /// Text labels: white.
    pub const LABEL: ColorRGBA = ColorRGBA {
        r: 1.0,
        g: 1.0,
        b: 1.0,
        a: 1.0,
    };
}

/// A CYLINDER marker from `a` to `b` (its z axis along `b − a`, length `|b − a|`) of radius
/// `radius`; `None` when the points coincide (no direction to draw along).
fn cylinder_between(
    stamp: Time,
    frame: &str,
    ns: &str,
    id: i32,
    (a, b): (&Vector3<f64>, &Vector3<f64>),
    radius: f64,
    c: std_msgs::ColorRGBA,
) -> Option<vm::Marker> {
    let axis = b - a;
    let length = axis.norm();
    if !length.is_finite() || length <= 1e-6 {
        return None;
    }
    // rotation_between has no answer for exactly opposite vectors: the arm pointing straight
    // down is a half turn about x.
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let mut m = marker(stamp, frame, ns, id, vm::Marker::CYLINDER);
    m.pose.position = point(&((a + b) * 0.5));
    m.pose.orientation = gm::Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    };
    m.scale = gm::Vector3 {
        x: 2.0 * radius,
        y: 2.0 * radius,
        z: length,
    };
    m.color = c;
    Some(m)
}

/// The human as the safety controller sees it ([`palette`]): the wrist sphere and, when an
/// elbow is tracked, the forearm capsule (a cylinder from elbow to wrist and a sphere at the
/// elbow), each with the configured radius plus the stale-tracking margin; around them the
/// `d_min` safety zone, the same shapes `d_min` larger and nearly transparent; the filtered
/// wrist as a small dot; and the action label as text. Empty (a DELETEALL only) until the
/// human is tracked.
pub fn human_markers(stamp: Time, cfg: &TelemetryConfig, t: &Telemetry) -> vm::MarkerArray {
    let f = cfg.base_frame.as_str();
    let ns = "serocs_human";
    let mut markers = vec![delete_all(stamp, f, ns)];
    let h = &t.human;
    if !h.tracked || !finite(&h.wrist_raw) {
        return vm::MarkerArray { markers };
    }
    let body = &cfg.body;
    // A non-finite margin (never expected) draws the bare body rather than nothing.
    let margin = if h.margin.is_finite() {
        h.margin.max(0.0)
    } else {
        0.0
    };
    let wrist_r = body.radii.wrist + margin;
    let forearm_r = body.radii.forearm + margin;
    let zone = body.d_min.max(0.0);
    let w = &h.wrist_raw;
    markers.push(sphere(stamp, f, ns, 1, w, 2.0 * wrist_r, palette::HUMAN));
    markers.push(sphere(
        stamp,
        f,
        ns,
        6,
        w,
        2.0 * (wrist_r + zone),
        palette::SAFETY_ZONE,
    ));
    if let Some(wf) = h.wrist_filtered.filter(finite) {
        markers.push(sphere(stamp, f, ns, 2, &wf, 0.03, palette::FILTERED));
    }
    if let Some(e) = h.elbow.filter(finite) {
        markers.push(sphere(stamp, f, ns, 3, &e, 2.0 * forearm_r, palette::HUMAN));
        markers.extend(cylinder_between(
            stamp,
            f,
            ns,
            4,
            (&e, w),
            forearm_r,
            palette::HUMAN,
        ));
        markers.push(sphere(
            stamp,
            f,
            ns,
            7,
            &e,
            2.0 * (forearm_r + zone),
            palette::SAFETY_ZONE,
        ));
        markers.extend(cylinder_between(
            stamp,
            f,
            ns,
            8,
            (&e, w),
            forearm_r + zone,
            palette::SAFETY_ZONE,
        ));
    }
    let mut label = marker(stamp, f, ns, 5, vm::Marker::TEXT_VIEW_FACING);
    label.pose.position = point(&(w + Vector3::new(0.0, 0.0, wrist_r + zone + 0.05)));
    label.scale.z = 0.05;
    label.color = palette::LABEL;
    label.text = format!("action {}", h.action);
    markers.push(label);
    vm::MarkerArray { markers }
}

/// The predicted wrist trajectory ([`palette::PREDICTION`]): a LINE_STRIP from the filtered
/// wrist through every predicted step, and one SPHERE per step of radius k·σ (k =
/// [`BodyDrawing::uncertainty_sigmas`], the margin the cell adds around that step; at least
/// 1 cm, so a model without uncertainty still shows its points), fading with lookahead.
pub fn prediction_markers(stamp: Time, cfg: &TelemetryConfig, t: &Telemetry) -> vm::MarkerArray {
    let f = cfg.base_frame.as_str();
    let ns = "serocs_prediction";
    let mut markers = vec![delete_all(stamp, f, ns)];
    let p = &t.prediction;
    let n = p.horizon.min(p.points.len());
    if !p.valid || n == 0 {
        return vm::MarkerArray { markers };
    }
    let mut line = marker(stamp, f, ns, 0, vm::Marker::LINE_STRIP);
    line.scale.x = 0.01;
    line.color = palette::PREDICTION;
    if let Some(w) = t.human.wrist_filtered.filter(finite) {
        line.points.push(point(&w));
    }
    let k_sigma = cfg.body.uncertainty_sigmas;
    for (k, (at, sd)) in p.points[..n].iter().zip(&p.std_dev[..n]).enumerate() {
        if !finite(at) {
            continue;
        }
        line.points.push(point(at));
        let radius = if sd.is_finite() && k_sigma.is_finite() {
            (k_sigma * sd).max(0.01)
        } else {
            0.01
        };
        let fade = 1.0 - 0.7 * (k as f32) / (n as f32);
        let mut c = palette::PREDICTION;
        c.a = 0.6 * fade;
        markers.push(sphere(stamp, f, ns, 1 + k as i32, at, 2.0 * radius, c));
    }
    if line.points.len() >= 2 {
        markers.push(line);
    }
    vm::MarkerArray { markers }
}

/// The CFS plan as the flange path: a LINE_STRIP and a SPHERE_LIST of its points.
pub fn plan_markers(stamp: Time, cfg: &TelemetryConfig, t: &Telemetry) -> vm::MarkerArray {
    let f = cfg.base_frame.as_str();
    let ns = "serocs_plan";
    let mut markers = vec![delete_all(stamp, f, ns)];
    let n = t.plan.len.min(t.plan.flange.len());
    let points: Vec<gm::Point> = t.plan.flange[..n]
        .iter()
        .filter(|v| finite(v))
        .map(point)
        .collect();
    if points.len() >= 2 {
        let mut line = marker(stamp, f, ns, 0, vm::Marker::LINE_STRIP);
        line.scale.x = 0.008;
        line.color = palette::PLAN;
        line.points = points.clone();
        markers.push(line);
    }
    if !points.is_empty() {
        let mut dots = marker(stamp, f, ns, 1, vm::Marker::SPHERE_LIST);
        dots.scale = gm::Vector3 {
            x: 0.015,
            y: 0.015,
            z: 0.015,
        };
        dots.color = palette::PLAN;
        dots.points = points;
        markers.push(dots);
    }
    vm::MarkerArray { markers }
}

fn kv(key: &str, value: impl std::fmt::Display) -> dm::KeyValue {
    dm::KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

fn status(
    level: i8,
    name: &str,
    message: &str,
    hw: &str,
    values: Vec<dm::KeyValue>,
) -> dm::DiagnosticStatus {
    dm::DiagnosticStatus {
        level,
        name: format!("serocs: {name}"),
        message: message.to_string(),
        hardware_id: hw.to_string(),
        values,
    }
}

/// `/diagnostics`: safety (index, minimum distance, interventions), human tracking,
/// prediction, controller link health, loop timing, plan and faults, one status each.
/// `ros_master_up` is this node's own view of the master.
pub fn diagnostics(
    stamp: Time,
    cfg: &TelemetryConfig,
    t: &Telemetry,
    ros_master_up: bool,
) -> dm::DiagnosticArray {
    use dm::DiagnosticStatus as S;
    let hw = cfg.hardware_id.as_str();
    let s = &t.safety;
    let (level, msg) = if s.fallback {
        (S::ERROR, "no feasible command: fallback")
    } else if s.intervened {
        (S::WARN, "safety controller intervened")
    } else {
        (S::OK, "nominal")
    };
    let safety = status(
        level,
        "safety",
        msg,
        hw,
        vec![
            kv("safety_index_max", sentinel::phi(s.phi_max)),
            kv("min_distance_m", sentinel::distance(s.min_distance)),
            kv("active_constraints", s.active_constraints),
            kv("intervened", s.intervened),
            kv("fallback", s.fallback),
            kv("interventions_total", s.interventions),
            kv("closest_link", closest_link_name(cfg, t)),
            kv("closest_link_index", s.closest_link),
        ],
    );
    let h = &t.human;
    let (level, msg) = if t.faults.is_active(fault::HUMAN_LOST) {
        (S::ERROR, "human lost: robot stopped")
    } else if t.faults.is_active(fault::HUMAN_STALE) || !h.tracked {
        (S::WARN, "human tracking stale")
    } else {
        (S::OK, "tracking")
    };
    let mut values = vec![
        kv("tracked", h.tracked),
        kv("age_s", sentinel::age(h.age)),
        kv("action", h.action),
        kv("margin_m", h.margin),
        kv("observations", h.observations),
        kv("rejected", h.rejected),
        kv("source", h.source),
        kv("capture_t_s", h.capture_t),
    ];
    // One counter per rejection reason, always present, so a monitor can watch each.
    values.extend(RejectReason::ALL.iter().map(|r| {
        kv(
            &format!("rejected_{}", r.name()),
            h.rejected_by_reason[r.index()],
        )
    }));
    let human = status(level, "human tracking", msg, hw, values);
    let p = &t.prediction;
    let prediction = status(
        if t.faults.is_active(fault::PREDICTION_INVALID) {
            S::WARN
        } else {
            S::OK
        },
        "prediction",
        p.predictor,
        hw,
        vec![
            kv("predictor", p.predictor),
            kv("valid", p.valid),
            kv("horizon", p.horizon),
            kv("step_s", p.step),
            kv(
                "realised_error_m",
                p.realised_error
                    .map_or("n/a".to_string(), |e| e.to_string()),
            ),
        ],
    );
    let l = &t.link;
    let link_message = match (l.fault, l.connected) {
        (Some(kind), _) if t.faults.is_active(fault::FAULT_LATCHED) => {
            format!("latched: {} (reset_fault to resume)", kind.name())
        }
        (Some(kind), _) => format!("holding: {}", kind.name()),
        (None, true) => "connected".to_string(),
        (None, false) => "disconnected".to_string(),
    };
    let link = status(
        if l.fault.is_some() || !l.connected {
            S::ERROR
        } else {
            S::OK
        },
        "controller link",
        &link_message,
        hw,
        vec![
            kv("fault_kind", l.fault.map_or("none", |k| k.name())),
            kv("fault_since_s", l.fault_since),
            kv("connected", l.connected),
            kv("motion_possible", l.motion_possible),
            kv("state_age_s", sentinel::age(l.state_age)),
            kv("points_acked", l.points_acked),
            kv("ack_timeouts", l.ack_timeouts),
            kv("points_rejected", l.points_rejected),
            kv("reconnects", l.reconnects),
            kv("ros_master_up", ros_master_up),
        ],
    );
    let tm = &t.timing;
    let timing = status(
        if t.faults.is_active(fault::DEADLINE_MISSED) {
            S::WARN
        } else {
            S::OK
        },
        "control loop",
        "timing",
        hw,
        vec![
            kv("period_s", tm.period),
            kv("compute_s", tm.compute),
            kv("jitter_s", tm.jitter),
            kv("deadline_misses", tm.deadline_misses),
            kv("tick", t.record),
            kv("ticks_run", t.tick),
        ],
    );
    let pl = &t.plan;
    let plan = status(
        if pl.converged || pl.len == 0 {
            S::OK
        } else {
            S::WARN
        },
        "plan",
        if pl.converged {
            "converged"
        } else {
            "not converged"
        },
        hw,
        vec![
            kv("revision", pl.revision),
            kv("points", pl.len),
            kv("converged", pl.converged),
            kv("iterations", pl.iterations),
            kv("cost", pl.cost),
            kv("replans", pl.replans),
        ],
    );
    let active: Vec<&str> = t.faults.active_names().collect();
    let mut values = vec![kv("active", active.join(","))];
    for (name, count) in fault::NAMES.iter().zip(t.faults.raised) {
        values.push(kv(name, count));
    }
    let faults = status(
        if active.is_empty() { S::OK } else { S::WARN },
        "faults",
        if active.is_empty() { "none" } else { "active" },
        hw,
        values,
    );
    dm::DiagnosticArray {
        header: header(stamp, ""),
        status: vec![safety, human, prediction, link, timing, plan, faults],
    }
}

/// The `/diagnostics` status of the node's own servers: connections held, and every
/// connection closed or refused by the XML-RPC and TCPROS servers by reason (a flood or a
/// slowloris peer shows here, while the tools keep working). WARN once anything was refused.
pub fn ros_servers_status(
    hw: &str,
    xmlrpc: &ServerSnapshot,
    tcpros: &ServerSnapshot,
) -> dm::DiagnosticStatus {
    use dm::DiagnosticStatus as S;
    let refused = xmlrpc.refusals() + tcpros.refusals();
    let mut values = Vec::with_capacity(18);
    for (server, c) in [("xmlrpc", xmlrpc), ("tcpros", tcpros)] {
        values.extend([
            kv(&format!("{server}_open"), c.open),
            kv(&format!("{server}_accepted"), c.accepted),
            kv(&format!("{server}_evicted_idle"), c.evicted_idle),
            kv(&format!("{server}_evicted_busy"), c.evicted_busy),
            kv(&format!("{server}_deadline"), c.deadline),
            kv(&format!("{server}_idle_timeout"), c.idle_timeout),
            kv(&format!("{server}_malformed"), c.malformed),
            kv(&format!("{server}_refused"), c.refused),
        ]);
    }
    values.push(kv("refusals_total", refused));
    status(
        if refused == 0 { S::OK } else { S::WARN },
        "ros node servers",
        if refused == 0 {
            "ok"
        } else {
            "connections refused or cut"
        },
        hw,
        values,
    )
}

/// The URDF name of the link closest to the human (`""` while no human is known; the index
/// as text when `cfg.link_names` does not cover it).
pub fn closest_link_name(cfg: &TelemetryConfig, t: &Telemetry) -> String {
    if !t.safety.min_distance.is_finite() {
        return String::new();
    }
    let i = t.safety.closest_link as usize;
    cfg.link_names
        .get(i)
        .cloned()
        .unwrap_or_else(|| i.to_string())
}

/// The human frames for `/tf` (identity rotation, base frame parent), when tracked.
pub fn human_transforms(cfg: &TelemetryConfig, t: &Telemetry) -> Vec<FrameTransform> {
    let at = |v: &Vector3<f64>| {
        Isometry3::from_parts(Translation3::from(*v), UnitQuaternion::identity())
    };
    let mut out = Vec::new();
    if !t.human.tracked {
        return out;
    }
    out.push(FrameTransform::new(
        &cfg.base_frame,
        &cfg.wrist_frame,
        at(&t.human.wrist_raw),
    ));
    if let Some(w) = t.human.wrist_filtered {
        out.push(FrameTransform::new(
            &cfg.base_frame,
            &cfg.wrist_filtered_frame,
            at(&w),
        ));
    }
    if let Some(e) = t.human.elbow {
        out.push(FrameTransform::new(
            &cfg.base_frame,
            &cfg.elbow_frame,
            at(&e),
        ));
    }
    out.retain(|f| f.pose.translation.vector.iter().all(|x| x.is_finite()));
    out
}

/// All serocs telemetry publishers of one node.
#[derive(Debug)]
pub struct TelemetryPublisher {
    cfg: TelemetryConfig,
    joints: Publisher<sensor_msgs::JointState>,
    diagnostics: Publisher<dm::DiagnosticArray>,
    human: Publisher<vm::MarkerArray>,
    prediction: Publisher<vm::MarkerArray>,
    plan: Publisher<vm::MarkerArray>,
    command: Publisher<sensor_msgs::JointState>,
    tf: TfBroadcaster,
    schedule: OutputSchedule,
    last_tick: Option<Time>,
    last_state: Option<Time>,
    seq: u32,
    command_seq: u32,
    servers: std::sync::Arc<ServerStats>,
}

impl TelemetryPublisher {
    /// Advertises every telemetry topic on `node` and latches the static frames;
    /// `/diagnostics` goes out every `diagnostics_period`.
    pub fn new(
        node: &Node,
        cfg: TelemetryConfig,
        static_frames: &[FrameTransform],
        diagnostics_period: std::time::Duration,
    ) -> Result<Self, NodeError> {
        let mut tf = TfBroadcaster::new(node)?;
        tf.send_static(node.now(), static_frames);
        Ok(Self {
            joints: node.advertise(&cfg.joint_states_topic, false)?,
            diagnostics: node.advertise("/diagnostics", false)?,
            human: node.advertise(&cfg.human_markers_topic, false)?,
            prediction: node.advertise(&cfg.prediction_markers_topic, false)?,
            plan: node.advertise(&cfg.plan_markers_topic, false)?,
            command: node.advertise(&cfg.command_topic, false)?,
            tf,
            cfg,
            schedule: OutputSchedule::new(diagnostics_period),
            last_tick: None,
            last_state: None,
            seq: 0,
            command_seq: 0,
            servers: node.server_stats(),
        })
    }

    /// Publishes one record as [`OutputSchedule`] says: joint states and the robot's link
    /// frames when it carries a new controller state (at that state's receive time),
    /// `~command`, human frames and markers (at the tick's time), diagnostics when due. `now`
    /// stamps a record without a Unix origin. Stamps strictly increase on each topic. Never
    /// blocks; allocates the messages (run it off the control thread).
    pub fn publish(
        &mut self,
        now: Time,
        t: &Telemetry,
        link_frames: &[FrameTransform],
        ros_master_up: bool,
    ) {
        let out = self.schedule.next(t, now);
        let stamp = advance_stamp(self.last_tick, out.tick);
        self.last_tick = Some(stamp);
        if let Some(state_stamp) = out.robot_state {
            let state_stamp = advance_stamp(self.last_state, state_stamp);
            self.last_state = Some(state_stamp);
            self.seq = self.seq.wrapping_add(1);
            let mut js = joint_state(state_stamp, &self.cfg, t);
            js.header.seq = self.seq;
            self.joints.publish(&js);
            self.tf.send(state_stamp, link_frames);
        }
        self.command_seq = self.command_seq.wrapping_add(1);
        let mut cmd = command_state(stamp, &self.cfg, t);
        cmd.header.seq = self.command_seq;
        self.command.publish(&cmd);
        let human = human_transforms(&self.cfg, t);
        if !human.is_empty() {
            self.tf.send(stamp, &human);
        }
        self.human.publish(&human_markers(stamp, &self.cfg, t));
        self.prediction
            .publish(&prediction_markers(stamp, &self.cfg, t));
        self.plan.publish(&plan_markers(stamp, &self.cfg, t));
        if out.diagnostics {
            let mut d = diagnostics(stamp, &self.cfg, t, ros_master_up);
            d.status.push(ros_servers_status(
                &self.cfg.hardware_id,
                &self.servers.xmlrpc.snapshot(),
                &self.servers.tcpros.snapshot(),
            ));
            self.diagnostics.publish(&d);
        }
    }

    /// Replaces or adds static frames (republished together, latched).
    pub fn send_static(&mut self, stamp: Time, frames: &[FrameTransform]) {
        self.tf.send_static(stamp, frames);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: [&str; 6] = [
        "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
    ];

    fn sample() -> Telemetry {
        let mut t = Telemetry::empty("lr");
        t.human.tracked = true;
        t.human.wrist_raw = Vector3::new(0.8, -0.1, 0.3);
        t.human.wrist_filtered = Some(Vector3::new(0.79, -0.1, 0.3));
        t.human.action = 2;
        t.prediction.valid = true;
        t.prediction.horizon = 3;
        for k in 0..3 {
            t.prediction.points[k] = Vector3::new(0.78 - 0.01 * k as f64, -0.1, 0.3);
            t.prediction.std_dev[k] = 0.02 * (k + 1) as f64;
        }
        t.plan.len = 4;
        for k in 0..4 {
            t.plan.flange[k] = Vector3::new(0.5, 0.1 * k as f64, 0.2);
        }
        t.robot.q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        t.safety.phi_max = 0.3;
        t.safety.min_distance = 0.25;
        t.safety.intervened = true;
        t
    }

    #[test]
    fn prediction_spheres_grow_with_uncertainty_and_the_line_joins_them() {
        let t = sample();
        let m = prediction_markers(Time::default(), &TelemetryConfig::default(), &t).markers;
        assert_eq!(m[0].action, i32::from(vm::Marker::DELETEALL));
        let spheres: Vec<f64> = m
            .iter()
            .filter(|m| {
                m.type_ == i32::from(vm::Marker::SPHERE) && m.action == i32::from(vm::Marker::ADD)
            })
            .map(|m| m.scale.x)
            .collect();
        assert_eq!(spheres.len(), 3);
        // Radius k·σ with the default k = 2 and σ = 0.02, 0.04, 0.06: diameters 4σ.
        for (got, want) in spheres.iter().zip([0.08, 0.16, 0.24]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        let alphas: Vec<f32> = m
            .iter()
            .filter(|m| {
                m.type_ == i32::from(vm::Marker::SPHERE) && m.action == i32::from(vm::Marker::ADD)
            })
            .map(|m| m.color.a)
            .collect();
        assert!(alphas.windows(2).all(|a| a[1] < a[0]), "fading: {alphas:?}");
        let line = m
            .iter()
            .find(|m| m.type_ == i32::from(vm::Marker::LINE_STRIP))
            .unwrap();
        assert_eq!(line.points.len(), 4, "filtered wrist + 3 steps");
        assert!(line.scale.x > 0.0 && m.iter().all(|m| m.pose.orientation.w == 1.0));
    }

    #[test]
    fn the_human_is_drawn_as_the_body_ssa_keeps_d_min_from() {
        let cfg = TelemetryConfig {
            body: BodyDrawing {
                radii: HumanRadii {
                    wrist: 0.08,
                    forearm: 0.05,
                },
                d_min: 0.2,
                uncertainty_sigmas: 2.0,
            },
            ..TelemetryConfig::default()
        };
        let mut t = sample();
        t.human.margin = 0.01;
        // No elbow: the wrist sphere, its zone, the filtered dot and the label.
        let m = human_markers(Time::default(), &cfg, &t).markers;
        let by_id = |m: &[vm::Marker], id: i32| m.iter().find(|x| x.id == id).cloned().unwrap();
        let wrist = by_id(&m, 1);
        assert_eq!(wrist.type_, i32::from(vm::Marker::SPHERE));
        assert!(
            (wrist.scale.x - 2.0 * 0.09).abs() < 1e-12,
            "{}",
            wrist.scale.x
        );
        assert_eq!(wrist.color, palette::HUMAN);
        let zone = by_id(&m, 6);
        assert!(
            (zone.scale.x - 2.0 * 0.29).abs() < 1e-12,
            "{}",
            zone.scale.x
        );
        assert!(zone.color.a < 0.3);
        assert!(!m.iter().any(|x| x.type_ == i32::from(vm::Marker::CYLINDER)));

        // An elbow straight above the wrist (a hand hanging down): the forearm capsule points
        // down, the one direction rotation_between has no answer for, centred between the two.
        t.human.elbow = Some(t.human.wrist_raw + Vector3::new(0.0, 0.0, 0.3));
        let m = human_markers(Time::default(), &cfg, &t).markers;
        let arm = by_id(&m, 4);
        assert_eq!(arm.type_, i32::from(vm::Marker::CYLINDER));
        assert!((arm.scale.z - 0.3).abs() < 1e-9 && (arm.scale.x - 0.12).abs() < 1e-12);
        assert!(
            (arm.pose.position.z - 0.45).abs() < 1e-9,
            "{:?}",
            arm.pose.position
        );
        let o = &arm.pose.orientation;
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
        let axis = q * Vector3::z();
        assert!(
            (axis - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9,
            "{axis:?}"
        );
        assert!((by_id(&m, 8).scale.x - 2.0 * 0.26).abs() < 1e-12);
        // An elbow at an angle: the cylinder's z axis runs from the elbow to the wrist.
        t.human.elbow = Some(t.human.wrist_raw - Vector3::new(0.2, 0.1, 0.05));
        let arm = by_id(&human_markers(Time::default(), &cfg, &t).markers, 4);
        let o = &arm.pose.orientation;
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
        let want = Vector3::new(0.2, 0.1, 0.05).normalize();
        assert!((q * Vector3::z() - want).norm() < 1e-9);
        // An elbow on the wrist has no direction: no cylinder, the rest is still drawn.
        t.human.elbow = Some(t.human.wrist_raw);
        let m = human_markers(Time::default(), &cfg, &t).markers;
        assert!(!m.iter().any(|x| x.type_ == i32::from(vm::Marker::CYLINDER)));
        assert!(m.iter().any(|x| x.id == 3));
    }

    #[test]
    fn joint_state_uses_urdf_names_and_diagnostics_carry_safety() {
        let t = sample();
        let js = joint_state(Time { sec: 1, nsec: 0 }, &TelemetryConfig::default(), &t);
        assert_eq!(js.name, NAMES);
        assert_eq!(js.position.len(), js.name.len());
        let d = diagnostics(Time::default(), &TelemetryConfig::default(), &t, true);
        let safety = &d.status[0];
        assert_eq!(safety.level, dm::DiagnosticStatus::WARN);
        assert!(
            safety
                .values
                .iter()
                .any(|kv| kv.key == "min_distance_m" && kv.value == "0.25")
        );
        assert!(
            safety
                .values
                .iter()
                .any(|kv| kv.key == "safety_index_max" && kv.value == "0.3")
        );
    }

    #[test]
    fn joint_states_once_per_new_state_at_its_receive_time_and_diagnostics_at_their_rate() {
        let mut schedule = OutputSchedule::new(std::time::Duration::from_millis(500));
        let now = Time { sec: 7, nsec: 0 };
        let mut t = sample();
        t.unix_origin_ns = 1_765_000_000_000_000_000;
        let (mut states, mut diagnostics, mut stamps) = (Vec::new(), 0, Vec::new());
        let mut received = Vec::new();
        // 10 s at 125 Hz, a controller state every 24 ms received 2 ms before its tick.
        for k in 0..1250u64 {
            t.t = k as f64 * 0.008;
            let seq = (t.t / 0.024).floor() as u64 + 1;
            if seq != t.robot.state_seq {
                t.robot.state_seq = seq;
                t.robot.state_received_at = t.t - 0.002;
                received.push(stamp_of(&t, t.robot.state_received_at, now));
            }
            let out = schedule.next(&t, now);
            stamps.push(out.tick);
            if let Some(at) = out.robot_state {
                states.push((seq, at));
            }
            diagnostics += usize::from(out.diagnostics);
        }
        assert!(
            (416..=418).contains(&states.len()),
            "one per state, not one per tick: {}",
            states.len()
        );
        assert!(
            states
                .windows(2)
                .all(|w| w[0].0 < w[1].0 && w[0].1 < w[1].1)
        );
        let at: Vec<Time> = states.iter().map(|s| s.1).collect();
        assert_eq!(at, received, "each stamped with its own receive time");
        assert!(
            at[10].sec > 1_700_000_000,
            "Unix time, not the session's: {at:?}"
        );
        assert_eq!(diagnostics, 20, "2 Hz over 10 s");
        assert!(stamps.windows(2).all(|w| w[0] < w[1]));
        // Without a Unix origin (a hand-made record) the caller's clock stamps.
        let mut hand = sample();
        hand.robot.state_seq = 1;
        let out = OutputSchedule::new(std::time::Duration::from_secs(1)).next(&hand, now);
        assert_eq!((out.tick, out.robot_state), (now, Some(now)));
    }

    #[test]
    fn nothing_non_finite_reaches_a_ros_message_and_the_link_has_its_urdf_name() {
        let mut t = Telemetry::empty("none");
        t.robot.q[2] = f64::NAN;
        t.robot.qd_cmd[0] = f64::INFINITY;
        let mut cfg = TelemetryConfig::default();
        let d = diagnostics(Time::default(), &cfg, &t, true);
        let text = format!(
            "{d:?} {:?} {:?}",
            joint_state(Time::default(), &cfg, &t),
            command_state(Time::default(), &cfg, &t)
        );
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        assert_eq!(closest_link_name(&cfg, &t), "", "no human");
        t.safety.min_distance = 0.2;
        t.safety.closest_link = 4;
        cfg.link_names = (0..7).map(|i| format!("link_{i}")).collect();
        let d = diagnostics(Time::default(), &cfg, &t, true);
        assert!(
            d.status[0]
                .values
                .iter()
                .any(|kv| kv.key == "closest_link" && kv.value == "link_4")
        );
    }

    #[test]
    fn untracked_human_gives_no_frames_and_only_a_delete_all() {
        let t = Telemetry::empty("none");
        let cfg = TelemetryConfig::default();
        assert!(human_transforms(&cfg, &t).is_empty());
        assert_eq!(human_markers(Time::default(), &cfg, &t).markers.len(), 1);
        assert_eq!(plan_markers(Time::default(), &cfg, &t).markers.len(), 1);
    }

    #[test]
    fn the_servers_status_counts_every_refusal_and_warns_once_any() {
        use dm::DiagnosticStatus as S;
        let quiet = ServerSnapshot {
            open: 2,
            accepted: 7,
            ..ServerSnapshot::default()
        };
        let ok = ros_servers_status("hw", &quiet, &quiet);
        assert_eq!(ok.level, S::OK);
        assert_eq!(ok.name, "serocs: ros node servers");
        let flooded = ServerSnapshot {
            evicted_idle: 468,
            deadline: 3,
            ..quiet
        };
        let tcpros = ServerSnapshot {
            malformed: 2,
            ..quiet
        };
        let warn = ros_servers_status("hw", &flooded, &tcpros);
        assert_eq!(warn.level, S::WARN);
        let get = |k: &str| {
            warn.values
                .iter()
                .find(|v| v.key == k)
                .map(|v| v.value.clone())
                .unwrap_or_else(|| panic!("no {k}"))
        };
        assert_eq!(get("xmlrpc_evicted_idle"), "468");
        assert_eq!(get("xmlrpc_deadline"), "3");
        assert_eq!(get("xmlrpc_open"), "2");
        assert_eq!(get("tcpros_malformed"), "2");
        assert_eq!(get("refusals_total"), "473");
    }
}
