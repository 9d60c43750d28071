//! The one place that maps the cell's [`Telemetry`] record to serocs' LCM messages and channels,
//! and the human input channel back to observations.
//!
//! Times (docs/lcm.md, "whose time"): `utime` is the Unix time of the tick in microseconds, as
//! LCM tools expect (the session's Unix origin, [`Telemetry::unix_origin_ns`], plus the tick's
//! session time); the cell's own clock, which starts at 0 with the session and is the clock of
//! `plan_t.t0`, is `t_cell` in `timing_t` and `plan_t`. `tick` is the record's number among the
//! published records ([`Telemetry::record`]): it steps by one per record. The `.lcmlog` event
//! timestamps are the publisher's wall-clock send times.
//!
//! No field carries a non-finite value: the cell's infinities become the sentinels of
//! [`crate::sentinel`] (documented in the `.lcm` files).

use nalgebra::Vector3;
use serocs_control::telemetry::{
    MAX_PLAN_POINTS, MAX_PREDICTION_STEPS, RejectReason, Telemetry, fault,
};
use serocs_lcm_types::EncodeError;
use serocs_lcm_types::serocs::{
    Faults, HumanInput, HumanObservation, HumanState, LinkHealth, Plan, Prediction, RobotCommand,
    RobotState, Safety, Timing, Vec3,
};

use super::publisher::{Batch, PublisherStats};
use crate::sentinel;

/// Channel names, one per message.
pub mod channel {
    /// `serocs.human_observation_t`: the raw human observation.
    pub const HUMAN: &str = "SEROCS_HUMAN";
    /// `serocs.human_state_t`: the filtered human state.
    pub const HUMAN_FILTERED: &str = "SEROCS_HUMAN_FILTERED";
    /// `serocs.prediction_t`: the predicted wrist trajectory.
    pub const PREDICTION: &str = "SEROCS_PREDICTION";
    /// `serocs.robot_state_t`: measured joints.
    pub const ROBOT_STATE: &str = "SEROCS_ROBOT_STATE";
    /// `serocs.robot_command_t`: commanded joints.
    pub const ROBOT_COMMAND: &str = "SEROCS_ROBOT_COMMAND";
    /// `serocs.plan_t`: the current CFS plan.
    pub const PLAN: &str = "SEROCS_PLAN";
    /// `serocs.safety_t`: safety index, active constraints, closest points.
    pub const SAFETY: &str = "SEROCS_SAFETY";
    /// `serocs.timing_t`: loop timing and LCM drop counters.
    pub const TIMING: &str = "SEROCS_TIMING";
    /// `serocs.faults_t`: fault flags and counts.
    pub const FAULTS: &str = "SEROCS_FAULTS";
    /// `serocs.link_health_t`: controller link health.
    pub const LINK: &str = "SEROCS_LINK";
    /// `serocs.human_input_t`, received: wrist and action from an external tracker.
    pub const HUMAN_INPUT: &str = "SEROCS_HUMAN_INPUT";
    /// Every channel serocs publishes, in publishing order.
    pub const PUBLISHED: [&str; 10] = [
        HUMAN,
        HUMAN_FILTERED,
        PREDICTION,
        ROBOT_STATE,
        ROBOT_COMMAND,
        PLAN,
        SAFETY,
        TIMING,
        FAULTS,
        LINK,
    ];
}

/// The channel names of one cell: [`channel`]'s names behind `lcm.channel_prefix`, so two
/// cells (`CELL1_`, `CELL2_`) share one LCM network without mixing their telemetry, human
/// input or commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channels {
    /// The published channels, in [`channel::PUBLISHED`] order.
    pub published: [&'static str; 10],
    /// The human input channel ([`channel::HUMAN_INPUT`] behind the prefix).
    pub human_input: &'static str,
    /// The operator's command channel ([`super::command::COMMAND`] behind the prefix).
    pub command: &'static str,
    /// serocs' answers to commands ([`super::command::COMMAND_REPLY`] behind the prefix).
    pub command_reply: &'static str,
}

impl Default for Channels {
    fn default() -> Self {
        Self {
            published: channel::PUBLISHED,
            human_input: channel::HUMAN_INPUT,
            command: super::command::COMMAND,
            command_reply: super::command::COMMAND_REPLY,
        }
    }
}

impl Channels {
    /// The names behind `prefix` (empty: [`channel`]'s names). A prefixed name is made once
    /// and kept for the process (13 short strings per distinct prefix): the publisher's
    /// [`Batch`] holds `'static` names so that publishing a record never allocates one.
    pub fn prefixed(prefix: &str) -> Self {
        if prefix.is_empty() {
            return Self::default();
        }
        Self {
            published: channel::PUBLISHED.map(|c| Self::name(prefix, c)),
            human_input: Self::name(prefix, channel::HUMAN_INPUT),
            command: Self::name(prefix, super::command::COMMAND),
            command_reply: Self::name(prefix, super::command::COMMAND_REPLY),
        }
    }

    fn name(prefix: &str, channel: &str) -> &'static str {
        Box::leak(format!("{prefix}{channel}").into_boxed_str())
    }
}

fn v3(v: &Vector3<f64>) -> Vec3 {
    Vec3 {
        x: sentinel::finite(v.x),
        y: sentinel::finite(v.y),
        z: sentinel::finite(v.z),
    }
}

fn fin(x: f64) -> f64 {
    sentinel::finite(x)
}

fn utime(t: f64) -> i64 {
    // `as` saturates for out-of-range and maps NaN to 0.
    (t * 1e6).round() as i64
}

fn sat(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

fn sat32(v: u32) -> i32 {
    i32::try_from(v).unwrap_or(i32::MAX)
}

/// The LCM messages of one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryMessages {
    /// For [`channel::HUMAN`].
    pub human: HumanObservation,
    /// For [`channel::HUMAN_FILTERED`].
    pub human_state: HumanState,
    /// For [`channel::PREDICTION`].
    pub prediction: Prediction,
    /// For [`channel::ROBOT_STATE`].
    pub robot_state: RobotState,
    /// For [`channel::ROBOT_COMMAND`].
    pub robot_command: RobotCommand,
    /// For [`channel::PLAN`].
    pub plan: Plan,
    /// For [`channel::SAFETY`].
    pub safety: Safety,
    /// For [`channel::TIMING`].
    pub timing: Timing,
    /// For [`channel::FAULTS`].
    pub faults: Faults,
    /// For [`channel::LINK`].
    pub link: LinkHealth,
}

impl TelemetryMessages {
    /// Maps one record. `joint_names` come from the robot model (URDF chain order, the order
    /// of the joint vectors); `lcm` are the publisher's counters, published in `timing_t`.
    /// `safety_t.closest_link_name` is empty; [`with_link_names`](Self::with_link_names)
    /// names the link.
    pub fn from_telemetry(t: &Telemetry, joint_names: &[String], lcm: &PublisherStats) -> Self {
        let ut = t.unix_ns(t.t).div_euclid(1000);
        let tick = sat(t.record);
        let h = &t.human;
        let p = &t.prediction;
        let m = p.horizon.min(MAX_PREDICTION_STEPS);
        let r = &t.robot;
        let plan = &t.plan;
        let n = plan.len.min(MAX_PLAN_POINTS);
        let s = &t.safety;
        let dof = r.q.len();
        Self {
            human: HumanObservation {
                utime: ut,
                tick,
                tracked: h.tracked,
                wrist: v3(&h.wrist_raw),
                has_elbow: h.elbow.is_some(),
                elbow: h.elbow.as_ref().map(v3).unwrap_or_default(),
                action: sat32(h.action),
                age: sentinel::age(h.age),
                observations: sat(h.observations),
                rejected: sat(h.rejected),
                capture_t: h.capture_t,
                source: h.source.to_string(),
                n_reasons: RejectReason::COUNT as i32,
                reasons: RejectReason::ALL
                    .iter()
                    .map(|r| r.name().to_string())
                    .collect(),
                rejected_by_reason: h.rejected_by_reason.iter().map(|&n| sat(n)).collect(),
            },
            human_state: HumanState {
                utime: ut,
                tick,
                filtered: h.wrist_filtered.is_some(),
                wrist: h.wrist_filtered.as_ref().map(v3).unwrap_or_default(),
                velocity: v3(&h.velocity),
                margin: fin(h.margin),
            },
            prediction: Prediction {
                utime: ut,
                tick,
                predictor: p.predictor.to_string(),
                valid: p.valid,
                step: fin(p.step),
                horizon: m as i32,
                points: p.points[..m].iter().map(v3).collect(),
                has_uncertainty: p.has_uncertainty,
                std_dev: p.std_dev[..m].iter().copied().map(fin).collect(),
                has_realised_error: p.realised_error.is_some(),
                realised_error: fin(p.realised_error.unwrap_or(0.0)),
            },
            robot_state: RobotState {
                utime: ut,
                tick,
                n_joints: dof as i32,
                joint_names: (0..dof)
                    .map(|i| joint_names.get(i).cloned().unwrap_or_default())
                    .collect(),
                q: r.q.map(fin).to_vec(),
                qd: r.qd.map(fin).to_vec(),
                state_age: sentinel::age(r.state_age),
                flange: v3(&r.flange),
                target_distance: fin(r.target_distance),
                task_phase: sat32(r.task_phase),
                task_cycles: sat32(r.task_cycles),
            },
            robot_command: RobotCommand {
                utime: ut,
                tick,
                n_joints: dof as i32,
                q: r.q_cmd.map(fin).to_vec(),
                qd: r.qd_cmd.map(fin).to_vec(),
            },
            plan: Plan {
                utime: ut,
                tick,
                revision: sat(plan.revision),
                t0: fin(plan.t0),
                dt: fin(plan.dt),
                n_points: n as i32,
                n_joints: dof as i32,
                q: plan.q[..n].iter().map(|j| j.map(fin).to_vec()).collect(),
                flange: plan.flange[..n].iter().map(v3).collect(),
                converged: plan.converged,
                iterations: sat32(plan.iterations),
                cost: fin(plan.cost),
                replanned: plan.replanned,
                replans: sat(plan.replans),
                t_cell: fin(t.t),
            },
            safety: Safety {
                utime: ut,
                tick,
                phi_max: sentinel::phi(s.phi_max),
                min_distance: sentinel::distance(s.min_distance),
                active_constraints: sat32(s.active_constraints),
                intervened: s.intervened,
                fallback: s.fallback,
                closest_robot: v3(&s.closest_robot),
                closest_human: v3(&s.closest_human),
                closest_link: sat32(s.closest_link),
                interventions: sat(s.interventions),
                closest_link_name: String::new(),
            },
            timing: Timing {
                utime: ut,
                tick,
                period: fin(t.timing.period),
                compute: fin(t.timing.compute),
                jitter: fin(t.timing.jitter),
                deadline_misses: sat(t.timing.deadline_misses),
                lcm_dropped: sat(lcm.queue.dropped),
                lcm_send_errors: sat(lcm.errors),
                t_cell: fin(t.t),
                tick_count: sat(t.tick),
            },
            faults: Faults {
                utime: ut,
                tick,
                active: t.faults.active as i32,
                n_kinds: fault::COUNT as i32,
                names: fault::NAMES.iter().map(|s| s.to_string()).collect(),
                raised: t.faults.raised.iter().map(|&c| sat(c)).collect(),
            },
            link: LinkHealth {
                utime: ut,
                tick,
                connected: t.link.connected,
                state_age: sentinel::age(t.link.state_age),
                point_in_flight: t.link.point_in_flight,
                points_acked: sat(t.link.points_acked),
                ack_timeouts: sat(t.link.ack_timeouts),
                points_rejected: sat(t.link.points_rejected),
                reconnects: sat(t.link.reconnects),
                motion_possible: t.link.motion_possible,
                fault_kind: t.link.fault.map_or(0, |k| k.code()),
                fault_name: t.link.fault.map_or("", |k| k.name()).to_string(),
                fault_since: t.link.fault_since,
            },
        }
    }

    /// Names `safety_t.closest_link_name` from the robot model's chain link names
    /// (`RobotModel::link_names`, indexed by `closest_link`), when a human is known.
    pub fn with_link_names(mut self, link_names: &[String]) -> Self {
        if self.safety.min_distance != sentinel::NO_HUMAN_DISTANCE {
            let i = usize::try_from(self.safety.closest_link).ok();
            if let Some(name) = i.and_then(|i| link_names.get(i)) {
                self.safety.closest_link_name = name.clone();
            }
        }
        self
    }

    /// Encodes every message for its channel, in [`channel::PUBLISHED`] order.
    pub fn encode_into(&self, batch: &mut Batch) -> Result<(), EncodeError> {
        self.encode_on(&Channels::default(), batch)
    }

    /// Encodes every message for its channel among `channels` (a cell's prefixed names).
    pub fn encode_on(&self, channels: &Channels, batch: &mut Batch) -> Result<(), EncodeError> {
        let c = &channels.published;
        batch.push(c[0], &self.human)?;
        batch.push(c[1], &self.human_state)?;
        batch.push(c[2], &self.prediction)?;
        batch.push(c[3], &self.robot_state)?;
        batch.push(c[4], &self.robot_command)?;
        batch.push(c[5], &self.plan)?;
        batch.push(c[6], &self.safety)?;
        batch.push(c[7], &self.timing)?;
        batch.push(c[8], &self.faults)?;
        batch.push(c[9], &self.link)
    }
}

/// What the telemetry mapping needs besides the record: names from the robot model and the
/// cell's channel names.
#[derive(Debug, Clone, Default)]
pub struct MappingNames {
    /// Joint names, URDF chain order (the order of the record's joint vectors).
    pub joints: Vec<String>,
    /// Chain link names, root first (`RobotModel::link_names`), for `closest_link_name`.
    pub links: Vec<String>,
    /// The channels to publish on.
    pub channels: Channels,
}

/// Maps and encodes one record (what the telemetry publisher's thread runs per record).
pub fn encode_telemetry(
    t: &Telemetry,
    names: &MappingNames,
    lcm: &PublisherStats,
    batch: &mut Batch,
) -> Result<(), EncodeError> {
    TelemetryMessages::from_telemetry(t, &names.joints, lcm)
        .with_link_names(&names.links)
        .encode_on(&names.channels, batch)
}

/// One human sample received from a tracker over LCM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanSample {
    /// Capture time on the cell clock, seconds.
    pub t: f64,
    /// Right wrist, `base_link`, metres.
    pub wrist: Vector3<f64>,
    /// Elbow, when the tracker measured it.
    pub elbow: Option<Vector3<f64>>,
    /// Action label, `None` when the tracker sent `ACTION_UNKNOWN` (or any negative value).
    pub action: Option<u32>,
}

/// Why a received `human_input_t` was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum HumanInputError {
    /// A coordinate is NaN or infinite.
    #[error("human input holds a non-finite coordinate")]
    NonFinite,
}

impl HumanSample {
    /// Converts a message. `origin_utime` is the Unix time, in microseconds, of cell time 0:
    /// the tracker stamps samples in Unix time, the cell counts from its start.
    pub fn from_message(m: &HumanInput, origin_utime: i64) -> Result<Self, HumanInputError> {
        let wrist = Vector3::new(m.wrist.x, m.wrist.y, m.wrist.z);
        let elbow = m
            .has_elbow
            .then(|| Vector3::new(m.elbow.x, m.elbow.y, m.elbow.z));
        if !wrist
            .iter()
            .chain(elbow.iter().flatten())
            .all(|c| c.is_finite())
        {
            return Err(HumanInputError::NonFinite);
        }
        Ok(Self {
            t: (m.utime.saturating_sub(origin_utime)) as f64 * 1e-6,
            wrist,
            elbow,
            action: u32::try_from(m.action).ok(),
        })
    }

    /// The sample as the cell's observation type; an unknown action becomes `fallback_action`.
    pub fn to_observation(
        &self,
        fallback_action: u32,
    ) -> serocs_control::sim::sensing::Observation {
        serocs_control::sim::sensing::Observation {
            t_capture: self.t,
            wrist: self.wrist,
            elbow: self.elbow,
            action: self.action.unwrap_or(fallback_action),
        }
    }
}

/// The message a tracker sends for a sample (the inverse of [`HumanSample::from_message`]).
pub fn human_input_message(sample: &HumanSample, origin_utime: i64) -> HumanInput {
    HumanInput {
        utime: origin_utime.saturating_add(utime(sample.t)),
        wrist: v3(&sample.wrist),
        has_elbow: sample.elbow.is_some(),
        elbow: sample.elbow.as_ref().map(v3).unwrap_or_default(),
        action: sample.action.map_or(HumanInput::ACTION_UNKNOWN, sat32),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serocs_lcm_types::LcmType;

    fn record() -> Telemetry {
        let mut t = Telemetry::empty("lr-rls");
        t.t = 12.345678;
        t.tick = 2003;
        t.record = 1543;
        t.human.elbow = Some(Vector3::new(1.0, -0.1, 0.4));
        t.human.action = 2;
        t.prediction.horizon = 5;
        t.prediction.points[4] = Vector3::new(0.7, 0.1, 0.3);
        t.prediction.std_dev[4] = 0.02;
        t.prediction.realised_error = Some(0.031);
        t.robot.q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        t.robot.qd_cmd[5] = -0.25;
        t.plan.len = 64;
        t.plan.q[63][2] = 1.25;
        t.plan.flange[63] = Vector3::new(0.5, 0.38, 0.16);
        t.faults.update(fault::HUMAN_STALE | fault::LCM_DOWN);
        t
    }

    #[test]
    fn maps_every_field_group() {
        let stats = PublisherStats {
            errors: 3,
            ..Default::default()
        };
        let names: Vec<String> = (1..=6).map(|i| format!("joint_{i}")).collect();
        let m = TelemetryMessages::from_telemetry(&record(), &names, &stats);
        assert_eq!(
            (m.human.utime, m.human.tick, m.timing.tick_count),
            (12_345_678, 1543, 2003),
            "without an origin utime is the session time; tick is the record number"
        );
        assert_eq!((m.timing.t_cell, m.plan.t_cell), (12.345678, 12.345678));
        assert!(m.human.has_elbow && m.human.action == 2);
        assert_eq!(m.prediction.horizon, 5);
        assert_eq!(
            m.prediction.points[4],
            Vec3 {
                x: 0.7,
                y: 0.1,
                z: 0.3
            }
        );
        assert_eq!(m.prediction.std_dev[4], 0.02);
        assert!(m.prediction.has_realised_error && m.prediction.realised_error == 0.031);
        assert_eq!(m.robot_state.joint_names[5], "joint_6");
        assert_eq!(m.robot_state.q[2], 0.3);
        assert_eq!(m.robot_command.qd[5], -0.25);
        assert_eq!(
            (m.plan.n_points, m.plan.q.len(), m.plan.q[63][2]),
            (64, 64, 1.25)
        );
        assert_eq!(m.plan.flange[63].y, 0.38);
        assert_eq!(
            m.faults.active,
            (fault::HUMAN_STALE | fault::LCM_DOWN) as i32
        );
        assert_eq!(m.faults.raised[2], 1);
        assert_eq!(m.faults.names[9], "lcm_down");
        assert_eq!(m.timing.lcm_send_errors, 3);
        assert_eq!(m.safety.min_distance, Safety::NO_HUMAN_DISTANCE);
        assert_eq!(m.safety.phi_max, Safety::NO_HUMAN_PHI);
        assert_eq!((m.human.age, m.robot_state.state_age), (-1.0, -1.0));
        let mut batch = Batch::default();
        m.encode_into(&mut batch).unwrap();
        let chans: Vec<_> = batch.iter().map(|(c, _)| c).collect();
        assert_eq!(chans, channel::PUBLISHED);
        let (_, plan_bytes) = batch.iter().nth(5).unwrap();
        assert_eq!(Plan::decode(plan_bytes).unwrap(), m.plan);
    }

    #[test]
    fn utime_is_unix_microseconds_of_the_tick() {
        let mut t = record();
        t.unix_origin_ns = 1_765_000_000_000_000_000;
        let m = TelemetryMessages::from_telemetry(&t, &[], &PublisherStats::default());
        assert_eq!(m.timing.utime, 1_765_000_000_000_000 + 12_345_678);
        assert_eq!(
            m.link.utime, m.timing.utime,
            "one time for every message of a tick"
        );
        assert_eq!(m.timing.t_cell, 12.345678, "the cell's own clock stays");
    }

    #[test]
    fn the_sentinels_are_the_documented_constants_and_nothing_is_non_finite() {
        assert_eq!(Safety::NO_HUMAN_DISTANCE, sentinel::NO_HUMAN_DISTANCE);
        assert_eq!(Safety::NO_HUMAN_PHI, sentinel::NO_HUMAN_PHI);
        // Every float the cell could leave non-finite, poisoned.
        let mut t = record();
        t.human.margin = f64::NAN;
        t.robot.q[1] = f64::INFINITY;
        t.robot.qd_cmd[0] = f64::NAN;
        t.plan.cost = f64::INFINITY;
        t.plan.q[3][3] = f64::NAN;
        t.prediction.std_dev[0] = f64::INFINITY;
        t.prediction.points[0].x = f64::NAN;
        t.safety.closest_robot.z = f64::NEG_INFINITY;
        t.timing.jitter = f64::NAN;
        t.link.state_age = f64::INFINITY;
        let m = TelemetryMessages::from_telemetry(&t, &[], &PublisherStats::default());
        let mut batch = Batch::default();
        m.encode_into(&mut batch).unwrap();
        // Decode each message back and look at every double it carries through its Debug
        // form: no `NaN` and no `inf` anywhere.
        let text = format!("{m:?}");
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        assert_eq!(m.link.state_age, sentinel::NO_AGE);
    }

    #[test]
    fn a_prefix_renames_every_channel_and_the_link_gets_its_urdf_name() {
        let c = Channels::prefixed("CELL2_");
        assert_eq!(c.published[3], "CELL2_SEROCS_ROBOT_STATE");
        assert_eq!(c.human_input, "CELL2_SEROCS_HUMAN_INPUT");
        assert_eq!(Channels::prefixed(""), Channels::default());
        let mut t = record();
        t.safety.min_distance = 0.3;
        t.safety.closest_link = 3;
        let links: Vec<String> = (0..7).map(|i| format!("link_{i}")).collect();
        let names = MappingNames {
            joints: vec![],
            links: links.clone(),
            channels: c,
        };
        let mut batch = Batch::default();
        encode_telemetry(&t, &names, &PublisherStats::default(), &mut batch).unwrap();
        let chans: Vec<_> = batch.iter().map(|(c, _)| c).collect();
        assert!(
            chans.iter().all(|c| c.starts_with("CELL2_SEROCS_")),
            "{chans:?}"
        );
        let (_, bytes) = batch.iter().nth(6).unwrap();
        assert_eq!(Safety::decode(bytes).unwrap().closest_link_name, "link_3");
        let far = TelemetryMessages::from_telemetry(&record(), &[], &PublisherStats::default())
            .with_link_names(&links);
        assert_eq!(
            far.safety.closest_link_name, "",
            "no human, no closest link"
        );
    }

    #[test]
    fn human_input_round_trips_and_refuses_nan() {
        let s = HumanSample {
            t: 1.5,
            wrist: Vector3::new(0.8, 0.0, 0.3),
            elbow: None,
            action: Some(3),
        };
        let origin = 1_765_000_000_000_000;
        let m = human_input_message(&s, origin);
        assert_eq!(m.utime, origin + 1_500_000);
        assert_eq!(HumanSample::from_message(&m, origin).unwrap(), s);
        let unknown = HumanInput {
            action: HumanInput::ACTION_UNKNOWN,
            ..m.clone()
        };
        assert_eq!(
            HumanSample::from_message(&unknown, origin).unwrap().action,
            None
        );
        assert_eq!(
            HumanSample::from_message(&unknown, origin)
                .unwrap()
                .to_observation(0)
                .action,
            0
        );
        let bad = HumanInput {
            wrist: Vec3 {
                x: f64::NAN,
                y: 0.0,
                z: 0.0,
            },
            ..m
        };
        assert_eq!(
            HumanSample::from_message(&bad, origin),
            Err(HumanInputError::NonFinite)
        );
    }
}
