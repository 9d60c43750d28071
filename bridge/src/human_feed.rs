//! Where `serocs run` gets the human from: one [`HumanFeed`] whatever the source, polled by the
//! control loop once per tick with `poll(t)`, never blocking.
//!
//! * `sim`: the configured synthetic motions one after another, each a fresh execution by one
//!   synthetic subject, repeating ([`SimHuman`]), seen through the simulated Kinect-like tracker
//!   ([`KinectSensor`]: rate, latency, noise).
//! * `csv`: recorded trajectories (a CSV file in the control crate's format, or a
//!   human_assembly directory), placed into `base_link` by
//!   [`Placement`] as `serocs experiment --recorded`
//!   does, played one after another and looping at the end ([`RecordedLoop`]), seen through the
//!   same simulated tracker as the sim human.
//! * `ros` / `lcm`: samples received by the ROS node or the LCM subscriber, popped from their
//!   bounded queues, each with its capture time: the tracker's stamp (ROS `header.stamp`,
//!   LCM `utime`) placed on the session clock by its age at receipt and corrected for a
//!   tracker clock running ahead ([`TrackerClock`], bounded by `human.max_clock_lead_s`).
//!
//! Every sample since the last poll is handed out (the newest ones, oldest first, when more
//! are waiting than the caller takes); the session's gate takes the newest as the current
//! observation and resamples them for the predictor. The feed also carries the transport's
//! rejection counters (malformed, fingerprint, wrong frame: [`HumanFeed::annotate`] adds them
//! to the published record) and logs each rejection reason at most once per second.

use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;
use serocs_control::cell::{FUTURE_TOLERANCE_S, HumanObservation};
use serocs_control::data::synthetic::{MotionPath, SubjectParams};
use serocs_control::data::{DataError, Trajectory};
use serocs_control::sim::HumanMotion;
use serocs_control::sim::recorded::{Placement, RecordedHuman};
use serocs_control::sim::sensing::{KinectSensor, Observation, SensorParams};

use serocs_control::telemetry::{HumanTelemetry, RejectReason};

use crate::human_clock::TrackerClock;
use crate::lcm::HumanInputSubscriber;
use crate::log_limit::Throttles;
use crate::queue::DropOldest;
use crate::ros1::bridge_thread::HumanSample as RosHumanSample;

/// A sequence of motions played one after another, repeating for ever: the whole cycle is the
/// sum of their durations, and time `t` maps to `t mod cycle`.
#[derive(Debug, Clone)]
pub struct MotionLoop<M> {
    motions: Vec<M>,
    cycle: f64,
}

impl<M: HumanMotion> MotionLoop<M> {
    /// Loops `motions` (at least one; `None` when empty).
    pub fn new(motions: Vec<M>) -> Option<Self> {
        if motions.is_empty() {
            return None;
        }
        let cycle = motions
            .iter()
            .map(|m| m.duration().max(0.0))
            .sum::<f64>()
            .max(1e-3);
        Some(Self { motions, cycle })
    }

    /// Length of one pass over every motion, s.
    pub fn cycle(&self) -> f64 {
        self.cycle
    }

    /// The motion playing at `t` and the time inside it.
    fn locate(&self, t: f64) -> (&M, f64) {
        let mut local = t.rem_euclid(self.cycle);
        for m in &self.motions {
            let d = m.duration().max(0.0);
            if local <= d {
                return (m, local);
            }
            local -= d;
        }
        let last = &self.motions[self.motions.len() - 1];
        (last, last.duration())
    }
}

impl<M: HumanMotion> HumanMotion for MotionLoop<M> {
    fn wrist(&self, t: f64) -> Vector3<f64> {
        let (m, local) = self.locate(t);
        m.wrist(local)
    }
    fn elbow(&self, t: f64) -> Option<Vector3<f64>> {
        let (m, local) = self.locate(t);
        m.elbow(local)
    }
    fn action(&self, t: f64) -> u32 {
        let (m, local) = self.locate(t);
        m.action(local)
    }
    fn duration(&self) -> f64 {
        f64::INFINITY
    }
}

/// The simulated human of `serocs run`: the configured motions (action labels 0–3), one
/// synthetic subject, repeating.
pub type SimHuman = MotionLoop<MotionPath>;

/// The sim human performing `motions` in order; `seed` picks the subject and the executions.
pub fn sim_human(motions: &[u8], seed: u64) -> Option<SimHuman> {
    let subject = SubjectParams::sample(101 + seed % 4);
    MotionLoop::new(
        motions
            .iter()
            .enumerate()
            .map(|(i, &m)| MotionPath::new(u32::from(m), &subject, 1, seed * 97 + i as u64))
            .collect(),
    )
}

/// How long the wrist takes to move from the end of one recorded trajectory to the start of
/// the next (a straight line at constant speed), s. Recordings are placed independently, so
/// one ends where the next does not begin; a person would walk their hand over rather than
/// jump, and a jump would read as an impossible human velocity to the safety controller.
pub const RECORDED_TRANSITION_S: f64 = 1.0;

/// One piece of a [`RecordedLoop`]: a recording, or the move between two.
#[derive(Debug, Clone)]
pub enum RecordedPiece {
    /// A recorded trajectory.
    Recording(RecordedHuman),
    /// A straight move `from` → `to` over [`RECORDED_TRANSITION_S`], labelled with the action
    /// of the recording it leads into.
    Transition {
        /// Where the previous recording ended.
        from: Vector3<f64>,
        /// Where the next one starts.
        to: Vector3<f64>,
        /// The next recording's action label.
        action: u32,
    },
}

impl HumanMotion for RecordedPiece {
    fn wrist(&self, t: f64) -> Vector3<f64> {
        match self {
            RecordedPiece::Recording(r) => r.wrist(t),
            RecordedPiece::Transition { from, to, .. } => {
                let f = (t / RECORDED_TRANSITION_S).clamp(0.0, 1.0);
                from + (to - from) * f
            }
        }
    }
    fn action(&self, t: f64) -> u32 {
        match self {
            RecordedPiece::Recording(r) => r.action(t),
            RecordedPiece::Transition { action, .. } => *action,
        }
    }
    fn duration(&self) -> f64 {
        match self {
            RecordedPiece::Recording(r) => r.duration(),
            RecordedPiece::Transition { .. } => RECORDED_TRANSITION_S,
        }
    }
}

/// Recorded humans played one after another with a [`RECORDED_TRANSITION_S`] move between
/// consecutive ones (and from the last back to the first), looping at the end.
pub type RecordedLoop = MotionLoop<RecordedPiece>;

/// Loops `humans` in order (`None` when empty).
pub fn recorded_loop(humans: Vec<RecordedHuman>) -> Option<RecordedLoop> {
    let n = humans.len();
    let mut pieces = Vec::with_capacity(2 * n);
    for i in 0..n {
        let next = &humans[(i + 1) % n];
        let from = humans[i].wrist(humans[i].duration());
        let to = next.wrist(0.0);
        let action = next.action(0.0);
        pieces.push(RecordedPiece::Recording(humans[i].clone()));
        pieces.push(RecordedPiece::Transition { from, to, action });
    }
    MotionLoop::new(pieces)
}

/// How recordings are placed into `base_link` (`human.placement`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlacementKind {
    /// A human_assembly directory is in the camera's optical frame
    /// ([`Placement::camera_facing_robot`]); a CSV file keeps its axes
    /// ([`Placement::identity_rotation`]). What `serocs experiment --recorded` does.
    Auto,
    /// [`Placement::camera_facing_robot`] whatever the file.
    CameraFacingRobot,
    /// [`Placement::identity_rotation`] whatever the file.
    Identity,
}

/// Recorded humans loaded from disk, with a one-line description for reports.
#[derive(Debug, Clone)]
pub struct LoadedRecording {
    /// The trajectories with two or more samples, placed into `base_link`.
    pub humans: Vec<RecordedHuman>,
    /// What was loaded and how it was placed, for the report.
    pub description: String,
}

/// Why recorded humans could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file or directory did not load.
    #[error(transparent)]
    Data(#[from] DataError),
    /// It loaded but holds no usable trajectory.
    #[error("{0}: no trajectory with two or more samples")]
    Empty(String),
}

/// Loads recorded humans: a directory is a human_assembly set (at `frame_rate_hz`, which the
/// set does not document), a file a CSV trajectory set. The mean wrist of each trajectory is
/// put on `anchor` (see [`Placement`]).
pub fn load_recording(
    path: &Path,
    frame_rate_hz: f64,
    placement: PlacementKind,
    anchor: Vector3<f64>,
) -> Result<LoadedRecording, RecordingError> {
    let dir = path.is_dir();
    let (trajectories, what): (Vec<Trajectory>, String) = if dir {
        let set = serocs_control::data::human_assembly::load(path, frame_rate_hz)?;
        (
            set.trajectories,
            format!(
                "human_assembly at {frame_rate_hz} Hz (assumed: undocumented upstream), {} missed frames dropped",
                set.missing_frames
            ),
        )
    } else {
        (serocs_control::data::csv::load(path)?, "CSV".to_string())
    };
    let (mut p, how) = match (placement, dir) {
        (PlacementKind::CameraFacingRobot, _) | (PlacementKind::Auto, true) => (
            Placement::camera_facing_robot(),
            "camera-facing-robot placement",
        ),
        (PlacementKind::Identity, _) | (PlacementKind::Auto, false) => {
            (Placement::identity_rotation(), "axes kept")
        }
    };
    p.anchor = anchor;
    let humans: Vec<RecordedHuman> = trajectories
        .iter()
        .filter_map(|t| RecordedHuman::new(t, &p))
        .collect();
    if humans.is_empty() {
        return Err(RecordingError::Empty(path.display().to_string()));
    }
    let description = format!(
        "{} recorded trajectories from `{}` ({what}; {how}; mean wrist placed at ({:.3}, {:.3}, {:.3}), docs in control/src/sim/recorded.rs)",
        humans.len(),
        path.display(),
        anchor.x,
        anchor.y,
        anchor.z
    );
    Ok(LoadedRecording {
        humans,
        description,
    })
}

enum Source {
    Sensed {
        motion: Box<dyn HumanMotion + Send>,
        // Boxed: the tracker's RNG state is large, the other variants are handles.
        sensor: Box<KinectSensor>,
    },
    Ros(DropOldest<RosHumanSample>),
    Lcm(HumanInputSubscriber),
}

/// Reads a transport's rejection counters by [`RejectReason`] from another thread.
pub type RejectionCounts = Box<dyn Fn() -> [u64; RejectReason::COUNT] + Send>;

/// The default bound of the tracker clock lead the feed corrects, s (`human.max_clock_lead_s`).
pub const MAX_CLOCK_LEAD_S: f64 = 0.05;

/// The human observation source of `serocs run` (see the module docs).
pub struct HumanFeed {
    source: Source,
    name: &'static str,
    /// The instant of session time 0.
    origin: Instant,
    clock: TrackerClock,
    transport: Option<RejectionCounts>,
    /// Rejections already logged, by reason (cell and transport together).
    logged: [u64; RejectReason::COUNT],
    throttles: Throttles<{ RejectReason::COUNT }>,
    observations: u64,
    superseded: u64,
    /// A received sample captured after the tick that polled it (see [`poll`](Self::poll)),
    /// kept for the next tick. One slot: the queue behind it keeps its order.
    held: Option<HumanObservation>,
}

impl std::fmt::Debug for HumanFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "HumanFeed({}, {} observations)",
            self.name, self.observations
        )
    }
}

fn from_observation(o: Observation) -> HumanObservation {
    HumanObservation {
        t_capture: o.t_capture,
        wrist: o.wrist,
        elbow: o.elbow,
        action: o.action,
    }
}

impl HumanFeed {
    /// A ground-truth motion (the sim human, a recorded loop) seen through the simulated
    /// tracker with `sensor` parameters and noise `seed`; its frames carry the simulated
    /// tracker's own capture times.
    pub fn sensed(motion: Box<dyn HumanMotion + Send>, sensor: SensorParams, seed: u64) -> Self {
        Self::with(
            Source::Sensed {
                motion,
                sensor: Box::new(KinectSensor::new(sensor, seed)),
            },
            "sim",
        )
    }

    /// Samples the ROS node received (its bounded queue).
    pub fn ros(queue: DropOldest<RosHumanSample>) -> Self {
        Self::with(Source::Ros(queue), "ros")
    }

    /// Samples the LCM subscriber received; its refusals (malformed, fingerprint, non-finite)
    /// are the feed's transport counters.
    pub fn lcm(subscriber: HumanInputSubscriber) -> Self {
        Self::with(Source::Lcm(subscriber), "lcm")
    }

    fn with(source: Source, name: &'static str) -> Self {
        Self {
            source,
            name,
            origin: Instant::now(),
            clock: TrackerClock::new(MAX_CLOCK_LEAD_S),
            transport: None,
            logged: [0; RejectReason::COUNT],
            throttles: Throttles::default(),
            observations: 0,
            superseded: 0,
            held: None,
        }
    }

    /// Names the source in telemetry (`sim`, `csv`, `ros`, `lcm`; default from the
    /// constructor: a sensed feed is `sim`).
    pub fn named(mut self, name: &'static str) -> Self {
        self.name = name;
        self
    }

    /// The transport's rejection counters (the ROS wrist input's wrong frame, non-finite and
    /// malformed counts), added to the record by [`annotate`](Self::annotate).
    pub fn with_transport_rejections(mut self, counts: RejectionCounts) -> Self {
        self.transport = Some(counts);
        self
    }

    /// The bound of the tracker clock lead that is corrected (module docs; default
    /// [`MAX_CLOCK_LEAD_S`]).
    pub fn with_max_clock_lead(mut self, seconds: f64) -> Self {
        self.clock = TrackerClock::new(seconds);
        self
    }

    /// Session time 0 is `origin` (the loop's first deadline); received samples are placed on
    /// that clock. Until called, the feed's construction is time 0.
    pub fn set_origin(&mut self, origin: Instant) {
        self.origin = origin;
    }

    /// The source's name in telemetry.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Session time of `at`, s (negative before the origin).
    fn session_time(&self, at: Instant) -> f64 {
        match at.checked_duration_since(self.origin) {
            Some(d) => d.as_secs_f64(),
            None => -self.origin.duration_since(at).as_secs_f64(),
        }
    }

    /// A received sample on the session clock: received at `received`, `age` old then.
    fn received(&mut self, received: Instant, age: f64) -> f64 {
        let receive = self.session_time(received);
        self.clock.map(receive - age, receive)
    }

    /// The oldest observation not handed out yet that became available by cell time `t`
    /// (for the simulated tracker: its newest frame), if any. Never blocks. An unknown action
    /// label becomes 0.
    ///
    /// A tick runs a little after its time `t` (jitter, an event tick's bookkeeping), so a
    /// fast tracker's sample captured after `t` may already be waiting. It belongs to a later
    /// tick: it is held (one slot, the queue behind it keeps its order) until the tick time
    /// reaches its capture time, instead of reaching the gate as `future` (a 250 Hz tracker
    /// was rejected once in a few runs under load). A capture time beyond the present
    /// itself is not held: that is a tracker clock running ahead, which the gate rejects.
    pub fn poll(&mut self, t: f64) -> Option<HumanObservation> {
        let present = self.session_time(Instant::now());
        self.poll_at(t, present)
    }

    /// [`poll`](Self::poll) with the session time of the present given.
    fn poll_at(&mut self, t: f64, present: f64) -> Option<HumanObservation> {
        let due = |o: &HumanObservation| o.t_capture <= t + FUTURE_TOLERANCE_S;
        if let Some(h) = self.held {
            if !due(&h) {
                return None;
            }
            self.held = None;
            self.observations += 1;
            return Some(h);
        }
        let (o, received) = match &mut self.source {
            Source::Sensed { motion, sensor } => {
                (sensor.poll(t, motion.as_ref()).map(from_observation), None)
            }
            Source::Ros(q) => match q.try_pop() {
                Some(h) => (
                    Some(HumanObservation {
                        t_capture: 0.0,
                        wrist: h.wrist,
                        elbow: None,
                        action: h.action.unwrap_or(0),
                    }),
                    Some((h.received, h.age_at_receipt)),
                ),
                None => (None, None),
            },
            Source::Lcm(s) => match s.try_recv_received() {
                Some(r) => (
                    Some(from_observation(r.sample.to_observation(0))),
                    Some((r.received, r.age_at_receipt)),
                ),
                None => (None, None),
            },
        };
        let mut o = o?;
        if let Some((at, age)) = received {
            o.t_capture = self.received(at, age);
            if !due(&o) && o.t_capture <= present + FUTURE_TOLERANCE_S {
                self.held = Some(o);
                return None;
            }
        }
        self.observations += 1;
        Some(o)
    }

    /// The observations that became available by cell time `t`, oldest first, written to the
    /// front of `out`; returns how many. Never blocks. When more are waiting than `out`
    /// holds, the newest `out.len()` are handed out and the older ones counted as
    /// [`superseded`](Self::superseded): the session wants the newest, not a backlog.
    pub fn poll_into(&mut self, t: f64, out: &mut [HumanObservation]) -> usize {
        let cap = out.len();
        if cap == 0 {
            return 0;
        }
        let mut n = 0usize;
        while let Some(o) = self.poll(t) {
            if n == cap {
                out.rotate_left(1);
                out[cap - 1] = o;
                self.superseded += 1;
            } else {
                out[n] = o;
                n += 1;
            }
            if matches!(self.source, Source::Sensed { .. }) {
                break;
            }
        }
        n
    }

    /// The transport's rejections by reason so far (zero for the simulated sources).
    pub fn transport_rejections(&self) -> [u64; RejectReason::COUNT] {
        match (&self.source, &self.transport) {
            (_, Some(f)) => f(),
            (Source::Lcm(s), None) => s.stats().rejected_by_reason(),
            _ => [0; RejectReason::COUNT],
        }
    }

    /// Completes the cell's human record for publishing: names the source, adds the
    /// transport's rejections, and logs each reason whose count grew (at most once per reason
    /// per second, with the count held back).
    pub fn annotate(&mut self, human: &mut HumanTelemetry) {
        human.source = self.name;
        human.add_rejections(&self.transport_rejections());
        let now = Instant::now();
        for reason in RejectReason::ALL {
            let i = reason.index();
            let count = human.rejected_by_reason[i];
            if count > self.logged[i] {
                let new = count - self.logged[i];
                self.logged[i] = count;
                if let Some(held_back) = self.throttles.check(i, now) {
                    tracing::warn!(
                        source = self.name,
                        reason = reason.name(),
                        new,
                        total = count,
                        held_back,
                        "human observations rejected ({})",
                        reason.name()
                    );
                }
            }
        }
    }

    /// Received samples that a newer one replaced within the same poll.
    pub fn superseded(&self) -> u64 {
        self.superseded
    }

    /// Observations handed out so far.
    pub fn observations(&self) -> u64 {
        self.observations
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serocs_control::data::Sample;

    #[test]
    fn received_samples_carry_their_capture_time_and_the_newest_are_handed_out() {
        let queue = DropOldest::new(8);
        let origin = Instant::now();
        let mut feed = HumanFeed::ros(queue.clone());
        feed.set_origin(origin);
        // Five samples received 0.5 s into the session, captured 40, 30, 20, 10 and 5 ms
        // before that.
        let at = origin + std::time::Duration::from_millis(500);
        for (i, age) in [0.040, 0.030, 0.020, 0.010, 0.005].into_iter().enumerate() {
            queue.push(RosHumanSample {
                stamp: Default::default(),
                received: at,
                age_at_receipt: age,
                wrist: Vector3::new(1.0, 0.0, i as f64 * 0.1),
                action: Some(2),
            });
        }
        let mut out = [HumanObservation {
            t_capture: 0.0,
            wrist: Vector3::zeros(),
            elbow: None,
            action: 0,
        }; 3];
        assert_eq!(feed.poll_into(0.51, &mut out), 3);
        let z: Vec<f64> = out.iter().map(|o| o.wrist.z).collect();
        assert!(
            (z[0] - 0.2).abs() < 1e-12 && (z[2] - 0.4).abs() < 1e-12,
            "the newest three, oldest first: {z:?}"
        );
        for (o, age) in out.iter().zip([0.020, 0.010, 0.005]) {
            assert!(
                (o.t_capture - (0.5 - age)).abs() < 1e-9,
                "{} for age {age}",
                o.t_capture
            );
            assert_eq!(o.action, 2);
        }
        assert_eq!(feed.superseded(), 2);
        assert_eq!(feed.poll_into(0.6, &mut out), 0, "the queue was drained");
        // A sample "captured" 30 ms after it was received: the tracker's clock is ahead and
        // is corrected (within the bound), so the capture precedes the receipt.
        queue.push(RosHumanSample {
            stamp: Default::default(),
            received: origin + std::time::Duration::from_millis(700),
            age_at_receipt: -0.030,
            wrist: Vector3::new(1.0, 0.0, 0.0),
            action: None,
        });
        let o = feed.poll(0.71).unwrap();
        assert!(o.t_capture <= 0.7 + 1e-9, "{}", o.t_capture);
    }

    #[test]
    fn a_sample_captured_after_the_tick_waits_for_the_next_and_a_future_one_does_not() {
        let queue = DropOldest::new(8);
        let origin = Instant::now();
        let mut feed = HumanFeed::ros(queue.clone());
        feed.set_origin(origin);
        // Received 1.010 s into the session, captured at 1.000, 1.004 and 1.008 s.
        let at = origin + std::time::Duration::from_millis(1010);
        for (i, age) in [0.010, 0.006, 0.002].into_iter().enumerate() {
            queue.push(RosHumanSample {
                stamp: Default::default(),
                received: at,
                age_at_receipt: age,
                wrist: Vector3::new(1.0, 0.0, i as f64),
                action: None,
            });
        }
        // The tick of t = 1.000 runs late, at 1.011: it gets the first sample only.
        let o = feed.poll_at(1.000, 1.011).unwrap();
        assert!((o.t_capture - 1.000).abs() < 1e-9);
        assert!(feed.poll_at(1.000, 1.011).is_none(), "1.004 s is held");
        assert_eq!(feed.observations(), 1);
        // The next tick, t = 1.008, gets both in order.
        let a = feed.poll_at(1.008, 1.012).unwrap();
        let b = feed.poll_at(1.008, 1.012).unwrap();
        assert_eq!((a.wrist.z, b.wrist.z), (1.0, 2.0));
        assert!(feed.poll_at(1.008, 1.012).is_none());
        // A capture time beyond the present (a tracker clock further ahead than the
        // correction bound) is not held back until it looks fresh: the gate rejects it.
        queue.push(RosHumanSample {
            stamp: Default::default(),
            received: origin + std::time::Duration::from_millis(1100),
            age_at_receipt: -1.0,
            wrist: Vector3::new(1.0, 0.0, 3.0),
            action: None,
        });
        let f = feed.poll_at(1.100, 1.101).unwrap();
        assert!(f.t_capture > 1.101 + FUTURE_TOLERANCE_S, "{}", f.t_capture);
    }

    #[test]
    fn annotate_names_the_source_and_adds_the_transport_counts() {
        let queue = DropOldest::new(8);
        let mut counts = [0; RejectReason::COUNT];
        counts[RejectReason::WrongFrame.index()] = 4;
        let mut feed = HumanFeed::ros(queue).with_transport_rejections(Box::new(move || counts));
        let mut t = serocs_control::telemetry::Telemetry::empty("none");
        t.human.count_rejection(RejectReason::TooFast);
        feed.annotate(&mut t.human);
        assert_eq!(t.human.source, "ros");
        assert_eq!(t.human.rejected, 5);
        assert_eq!(
            t.human.rejected_by_reason[RejectReason::WrongFrame.index()],
            4
        );
        assert_eq!(t.human.rejected_by_reason[RejectReason::TooFast.index()], 1);
    }

    fn trajectory(motion: u32, points: &[(f64, [f64; 3])]) -> Trajectory {
        Trajectory {
            samples: points
                .iter()
                .map(|&(t, p)| Sample {
                    t,
                    wrist: Vector3::from(p),
                    action: motion,
                })
                .collect(),
            subject: "s".into(),
            trial: motion,
            motion,
            source: "test".into(),
        }
    }

    fn exact_sensor() -> SensorParams {
        SensorParams {
            rate_hz: 20.0,
            noise_std: 0.0,
            latency: 0.0,
            dropout: 0.0,
        }
    }

    #[test]
    fn a_csv_file_replays_through_the_tracker_and_loops() {
        // Two trials, 1 s each, in a CSV file written in the control crate's format.
        let a = trajectory(1, &[(0.0, [0.0, 0.0, 0.0]), (1.0, [0.2, 0.0, 0.0])]);
        let b = trajectory(3, &[(5.0, [0.0, 0.0, 0.0]), (6.0, [0.0, 0.4, 0.0])]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.csv");
        serocs_control::data::csv::save(&path, &[a, b]).unwrap();
        let anchor = Vector3::new(0.8, -0.1, 0.3);
        let loaded = load_recording(&path, 20.0, PlacementKind::Auto, anchor).unwrap();
        assert_eq!(loaded.humans.len(), 2);
        assert!(
            loaded.description.contains("axes kept"),
            "{}",
            loaded.description
        );
        let motion = recorded_loop(loaded.humans).unwrap();
        // 1 s + 1 s transition + 1 s + 1 s transition.
        assert!((motion.cycle() - 4.0).abs() < 1e-12);
        let mut feed = HumanFeed::sensed(Box::new(motion), exact_sensor(), 7);
        let mut seen = Vec::new();
        let mut t = 0.0;
        while t < 8.0 + 1e-9 {
            if let Some(o) = feed.poll(t) {
                seen.push(o);
            }
            t += 0.008; // 125 Hz ticks
        }
        // One observation per 50 ms frame, captured on the frame grid.
        assert_eq!(seen.len() as u64, feed.observations());
        assert!((seen.len() as i64 - 161).abs() <= 1, "{}", seen.len());
        let at = |tc: f64| {
            seen.iter()
                .find(|o| (o.t_capture - tc).abs() < 1e-9)
                .unwrap_or_else(|| panic!("no frame at {tc}"))
        };
        // Trial a: mean (0.1, 0, 0) on the anchor, moving along +x.
        assert!((at(0.0).wrist - (anchor + Vector3::new(-0.1, 0.0, 0.0))).norm() < 1e-9);
        assert!((at(0.5).wrist - anchor).norm() < 1e-9);
        assert_eq!(at(0.5).action, 1);
        // Transition a → b: halfway between a's end and b's start, labelled with b's action.
        let a_end = anchor + Vector3::new(0.1, 0.0, 0.0);
        let b_start = anchor + Vector3::new(0.0, -0.2, 0.0);
        assert!((at(1.5).wrist - (a_end + b_start) / 2.0).norm() < 1e-9);
        assert_eq!(at(1.5).action, 3);
        // Trial b, then the loop starts again at trial a.
        assert!((at(2.5).wrist - anchor).norm() < 1e-9);
        assert_eq!(at(2.5).action, 3);
        assert!((at(4.0).wrist - at(0.0).wrist).norm() < 1e-9);
        assert!((at(6.5).wrist - at(2.5).wrist).norm() < 1e-9);
        // Never a jump larger than the fastest recorded step (0.4 m/s · 50 ms, plus margin).
        for w in seen.windows(2) {
            assert!((w[1].wrist - w[0].wrist).norm() < 0.021, "{w:?}");
        }
    }

    #[test]
    fn placement_is_chosen_by_the_key() {
        let a = trajectory(0, &[(0.0, [0.0, 0.0, 1.0]), (1.0, [0.2, 0.0, 1.0])]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("one.csv");
        serocs_control::data::csv::save(&path, &[a]).unwrap();
        let anchor = Vector3::new(0.9, 0.0, 0.2);
        let cam = load_recording(&path, 20.0, PlacementKind::CameraFacingRobot, anchor).unwrap();
        let h = &cam.humans[0];
        // Camera +x (right in the image) is base −y.
        let d = h.wrist(1.0) - h.wrist(0.0);
        assert!((d - Vector3::new(0.0, -0.2, 0.0)).norm() < 1e-12);
        let empty = dir.path().join("empty.csv");
        std::fs::write(&empty, "t,x,y,z,action,trial,subject\n0,1,2,3,0,1,s\n").unwrap();
        assert!(matches!(
            load_recording(&empty, 20.0, PlacementKind::Auto, anchor),
            Err(RecordingError::Empty(_))
        ));
        assert!(matches!(
            load_recording(
                &dir.path().join("none.csv"),
                20.0,
                PlacementKind::Auto,
                anchor
            ),
            Err(RecordingError::Data(DataError::Io { .. }))
        ));
    }

    #[test]
    fn a_human_assembly_directory_is_camera_placed_at_its_frame_rate() {
        // Task2/Human1/trial3.txt: 18 values per frame, right wrist in columns 4–6, one `nan`.
        let dir = tempfile::tempdir().unwrap();
        let trial = dir.path().join("Task2/Human1");
        std::fs::create_dir_all(&trial).unwrap();
        let frame = |x: f64| {
            let mut v = vec!["0.5".to_string(); 18];
            v[3] = format!("{x}");
            v[4] = "0.0".into();
            v[5] = "1.0".into();
            v.join(" ")
        };
        let mut text = String::new();
        for i in 0..10 {
            text.push_str(&if i == 4 {
                frame(0.0).replacen("0.5 0.5 0.5 0", "0.5 0.5 0.5 nan", 1)
            } else {
                frame(0.01 * f64::from(i))
            });
            text.push('\n');
        }
        std::fs::write(trial.join("trial3.txt"), text).unwrap();
        let anchor = Vector3::new(0.9, -0.1, 0.2);
        let loaded = load_recording(dir.path(), 10.0, PlacementKind::Auto, anchor).unwrap();
        assert!(
            loaded.description.contains("1 missed frames dropped")
                && loaded.description.contains("camera-facing-robot"),
            "{}",
            loaded.description
        );
        let h = &loaded.humans[0];
        // 10 frames at 10 Hz: 0.9 s; camera +x (image right) is base −y; task 2 is action 1.
        assert!((h.duration() - 0.9).abs() < 1e-12);
        let d = h.wrist(0.9) - h.wrist(0.0);
        assert!((d - Vector3::new(0.0, -0.09, 0.0)).norm() < 1e-12, "{d}");
        assert_eq!(h.action(0.0), 1);
    }

    #[test]
    fn the_sim_human_cycles_through_its_motions() {
        let h = sim_human(&[0, 2], 0).unwrap();
        assert_eq!(h.action(0.1), 0);
        assert!(sim_human(&[], 0).is_none());
        let d0 = h.motions[0].duration();
        assert_eq!(h.action(d0 + 0.1), 2);
        assert_eq!(h.action(h.cycle() + 0.1), 0);
        assert!((h.wrist(h.cycle() + 0.3) - h.wrist(0.3)).norm() < 1e-9);
    }
}
