//! The session's view of the controller link: what the latest controller state means for this
//! tick (fresh or stale, its velocity), whether the controller can move the arm, and how motion
//! resumes after a link fault ([`Resumption`]).
//!
//! The driver reports what it saw — the newest [`ControllerState`] with its receive time on the
//! session clock, and the link's [`LinkStatus`] — and [`LinkView::update`] turns it into a
//! [`LinkDecision`]. Nothing here reads a clock or a socket.
//!
//! ## Resumption
//! After any link fault ([`LinkFaultKind`]: a FAILURE reply, an ack timeout, a dropped
//! connection, a garbled frame, a stale state, an e-stop, drives off) the arm holds. Motion
//! resumes only after every step of this sequence, which [`Resumption`] runs:
//!
//! ```text
//!  Running ──fault──► Backoff ──cause gone, backoff over──► Resync ──hold point acked──► Running
//!     ▲                  │  ▲                                  │
//!     │                  │  └──────────── fault again ─────────┘
//!     │                  └─ FAILURE / same kind N× in the window / attempts used up /
//!     │                     mode "operator" ──► Latched ──ResetFault (cause gone)──► Backoff
//! ```
//!
//! - **Backoff**: the arm holds; an automatic retry waits `backoff_min · 2^(attempt−1)` (at most
//!   `backoff_max`) *and* for the cause to be gone: both connections up, a fresh state, no
//!   e-stop, drives on.
//! - **Resync**: the session asks the driver to clear the link's latched fault and commands a
//!   *hold point at the measured position* ([`super::MotionCommand::HoldAt`], zero velocity).
//!   The link counts as up only when the controller has acknowledged that point
//!   ([`LinkStatus::hold_acked`]): a TCP connect alone proves nothing (defect 2 of issue #12).
//! - **Running** again: the cell restarts from the measured joints; its first setpoint lies
//!   within [`RESYNC_BOUND`] of the measured arm.
//! - **Latched** ([`crate::telemetry::fault::FAULT_LATCHED`], which holds the arm through
//!   `CellInput::holds`): a FAILURE reply latches at once (the controller refuses the motion;
//!   retrying would loop), so does the same kind `repeat_limit` times within `repeat_window`,
//!   a fault after `max_attempts` retries without `stable_after` seconds of motion in between,
//!   and, in [`ResumeMode::Operator`], every fault. Only [`Resumption::reset`] (the operator's
//!   `ResetFault`) clears it, and it is refused while the cause is still present.

use crate::cell::MeasuredState;
use crate::robot::JointVector;
use crate::telemetry::{LinkFaultKind, LinkTelemetry};

/// The newest robot state the controller reported, as the driver received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerState {
    /// Joint positions, rad (URDF convention).
    pub q: JointVector,
    /// Joint velocities, rad/s, when the controller reports them (the KAREL driver does not:
    /// the session then estimates them from consecutive states).
    pub qd: Option<JointVector>,
    /// When the driver received the state, on the session clock, s. Its age at a tick is
    /// `now − received_at`.
    pub received_at: f64,
    /// Increases by one for each state the controller sent (the driver's counter). A tick that
    /// sees a new number answers a new state.
    pub seq: u64,
    /// The controller reports an e-stop.
    pub estop: bool,
    /// The controller reports the drives (servo power) off.
    pub drives_off: bool,
}

/// What the link itself reports about its connections and faults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkStatus {
    /// The motion (command) connection is up.
    pub motion_connected: bool,
    /// The state connection is up.
    pub state_connected: bool,
    /// The link has latched a fault and sent STOP; it stays latched until the driver clears it.
    pub fault_latched: bool,
    /// The kind of the fault the link latched (while `fault_latched`).
    pub fault_kind: Option<LinkFaultKind>,
    /// Faults the link latched since start: an increase is a new fault, however quickly the
    /// driver processes clears (a latch can outlive the tick that asked for its clear).
    pub faults_latched: u64,
    /// The id of the newest hold point ([`super::MotionCommand::HoldAt`]) the controller
    /// acknowledged.
    pub hold_acked: Option<u64>,
    /// Counters and health for telemetry (copied through).
    pub telemetry: LinkTelemetry,
}

impl LinkStatus {
    /// A healthy, connected link (simulation with an ideal controller link).
    pub fn healthy() -> Self {
        Self {
            motion_connected: true,
            state_connected: true,
            fault_latched: false,
            fault_kind: None,
            faults_latched: 0,
            hold_acked: None,
            telemetry: LinkTelemetry {
                connected: true,
                motion_possible: true,
                ..LinkTelemetry::default()
            },
        }
    }
}

/// The largest distance, rad per joint, between the measured arm and the first setpoint
/// streamed after the session (re)starts motion (at start-up and after every resumption).
pub const RESYNC_BOUND: f64 = 0.01;

/// How the session resumes after a link fault (`controller.resume`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResumeMode {
    /// Retries on its own, bounded by the [`ResumePolicy`], then latches.
    Auto,
    /// Every link fault latches: an operator resumes with `ResetFault`.
    Operator,
}

impl ResumeMode {
    /// The configuration's spelling (`"auto"`, `"operator"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Operator => "operator",
        }
    }
}

impl std::str::FromStr for ResumeMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "operator" => Ok(Self::Operator),
            other => Err(format!("{other:?}: expected \"auto\" or \"operator\"")),
        }
    }
}

/// Bounds of automatic resumption (defaults and their reasons: docs/faults.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResumePolicy {
    /// Automatic or operator resumption.
    pub mode: ResumeMode,
    /// Automatic retries allowed in one run of faults; the next fault latches.
    pub max_attempts: u32,
    /// Wait before the first retry, s; it doubles with each retry of the run.
    pub backoff_min: f64,
    /// Longest wait before a retry, s.
    pub backoff_max: f64,
    /// The same kind this many times within `repeat_window` latches at once.
    pub repeat_limit: u32,
    /// Window of `repeat_limit`, s.
    pub repeat_window: f64,
    /// Motion without a fault for this long ends a run of faults: the attempt count restarts.
    pub stable_after: f64,
}

impl Default for ResumePolicy {
    fn default() -> Self {
        Self {
            mode: ResumeMode::Auto,
            max_attempts: 5,
            backoff_min: 0.25,
            backoff_max: 4.0,
            repeat_limit: 3,
            repeat_window: 60.0,
            stable_after: 10.0,
        }
    }
}

/// Most occurrences of one kind remembered for the window rule.
const MAX_REPEAT: usize = 16;

/// Where the resumption is (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ResumePhase {
    /// Motion allowed since `since` (before the first fault: since start).
    Running {
        /// When motion last (re)started, s.
        since: f64,
    },
    /// Holding; a retry is due at `retry_at` once the cause is gone.
    Backoff {
        /// Earliest retry, s.
        retry_at: f64,
    },
    /// The link's fault was cleared and hold point `id` commanded; waiting for its ack.
    Resync {
        /// The hold point's id.
        id: u64,
    },
    /// Latched: only an operator's reset resumes.
    Latched,
}

/// The resumption state machine (module documentation).
#[derive(Debug, Clone)]
pub struct Resumption {
    policy: ResumePolicy,
    phase: ResumePhase,
    /// The fault being handled and when it began.
    fault: Option<(LinkFaultKind, f64)>,
    /// Retries in the current run of faults.
    attempts: u32,
    /// Recent times of each kind (a ring of the newest [`MAX_REPEAT`]).
    recent: [[f64; MAX_REPEAT]; LinkFaultKind::COUNT],
    recent_len: [usize; LinkFaultKind::COUNT],
    /// Faults handled, per kind.
    counts: [u64; LinkFaultKind::COUNT],
    /// The link's latch count already handled.
    seen_latches: u64,
    next_id: u64,
    /// Motion was possible once: from then on a lost condition is a fault, not start-up.
    started: bool,
}

/// What the resumption decided for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResumeStep {
    /// Motion is allowed (phase Running).
    pub running: bool,
    /// Clear the link's latched fault and command this hold point (id, measured joints).
    pub hold_at: Option<(u64, JointVector)>,
    /// The fault is latched (hold with [`crate::telemetry::fault::FAULT_LATCHED`]).
    pub latched: bool,
    /// The fault being handled and since when.
    pub fault: Option<(LinkFaultKind, f64)>,
}

/// The conditions the resumption needs from one tick of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConditions {
    /// Both connections up.
    pub connected: bool,
    /// A state no older than `state_stale_after`.
    pub fresh: bool,
    /// The controller reports an e-stop.
    pub estop: bool,
    /// The controller reports the drives off.
    pub drives_off: bool,
}

impl LinkConditions {
    /// The cause that keeps motion impossible now, if any.
    pub fn cause(&self) -> Option<LinkFaultKind> {
        if self.estop {
            Some(LinkFaultKind::EStop)
        } else if self.drives_off {
            Some(LinkFaultKind::DrivesOff)
        } else if !self.connected {
            Some(LinkFaultKind::Dropped)
        } else if !self.fresh {
            Some(LinkFaultKind::StaleState)
        } else {
            None
        }
    }
}

impl Resumption {
    /// A resumption with `policy`, running (no fault yet).
    pub fn new(policy: ResumePolicy) -> Self {
        Self {
            policy,
            phase: ResumePhase::Running { since: 0.0 },
            fault: None,
            attempts: 0,
            recent: [[0.0; MAX_REPEAT]; LinkFaultKind::COUNT],
            recent_len: [0; LinkFaultKind::COUNT],
            counts: [0; LinkFaultKind::COUNT],
            seen_latches: 0,
            next_id: 0,
            started: false,
        }
    }

    /// The policy.
    pub fn policy(&self) -> &ResumePolicy {
        &self.policy
    }

    /// Replaces the policy (before the first tick: `controller.resume` and its bounds).
    pub fn set_policy(&mut self, policy: ResumePolicy) {
        self.policy = policy;
    }

    /// The phase now.
    pub fn phase(&self) -> ResumePhase {
        self.phase
    }

    /// Faults handled so far, per kind ([`LinkFaultKind::index`] order).
    pub fn counts(&self) -> [u64; LinkFaultKind::COUNT] {
        self.counts
    }

    /// Retries used in the current run of faults.
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// Wait before retry number `attempt` (1-based), s.
    pub fn backoff(&self, attempt: u32) -> f64 {
        let doublings = attempt.saturating_sub(1).min(30) as i32;
        (self.policy.backoff_min * 2f64.powi(doublings)).min(self.policy.backoff_max)
    }

    /// One tick at `now`: the link's report and conditions, and the measured joints.
    pub fn step(
        &mut self,
        now: f64,
        link: &LinkStatus,
        cond: &LinkConditions,
        measured: Option<JointVector>,
    ) -> ResumeStep {
        let new_latch = link.faults_latched > self.seen_latches;
        self.seen_latches = self.seen_latches.max(link.faults_latched);
        let link_kind = link.fault_kind.unwrap_or(LinkFaultKind::Dropped);
        let cause = cond.cause();
        let mut hold_at = None;
        match self.phase {
            ResumePhase::Running { since } => {
                // Running, the link has no fault: one latched now is new (however it is
                // counted).
                if new_latch || link.fault_latched {
                    self.on_fault(now, link_kind);
                } else if let Some(kind) = cause.filter(|_| self.started) {
                    self.on_fault(now, kind);
                } else if cause.is_none() && !link.fault_latched {
                    self.started = true;
                    if now - since >= self.policy.stable_after {
                        self.attempts = 0;
                    }
                    self.fault = None;
                }
            }
            ResumePhase::Resync { id } => {
                if new_latch {
                    self.on_fault(now, link_kind);
                } else if let Some(kind) = cause {
                    self.on_fault(now, kind);
                } else if link.hold_acked == Some(id) {
                    self.phase = ResumePhase::Running { since: now };
                    self.started = true;
                    self.fault = None;
                }
            }
            ResumePhase::Backoff { .. } | ResumePhase::Latched => {}
        }
        if let ResumePhase::Backoff { retry_at } = self.phase
            && now >= retry_at
            && cause.is_none()
            && let Some(q) = measured
        {
            self.next_id += 1;
            self.phase = ResumePhase::Resync { id: self.next_id };
            hold_at = Some((self.next_id, q));
        }
        ResumeStep {
            running: matches!(self.phase, ResumePhase::Running { .. }),
            hold_at,
            latched: self.phase == ResumePhase::Latched,
            fault: self.fault,
        }
    }

    /// An operator's reset at `now`: accepted (and a resync follows on this tick) only while
    /// latched and with the cause gone. The message says why, in an operator's words.
    pub fn reset(&mut self, now: f64, cond: &LinkConditions) -> Result<&'static str, &'static str> {
        if self.phase != ResumePhase::Latched {
            return Err("no fault is latched");
        }
        match cond.cause() {
            Some(LinkFaultKind::EStop) => Err("refused: the e-stop is still pressed"),
            Some(LinkFaultKind::DrivesOff) => Err("refused: the drives are still off"),
            Some(LinkFaultKind::StaleState) => Err("refused: no fresh controller state"),
            Some(_) => Err("refused: the controller link is still down"),
            None => {
                self.attempts = 0;
                self.recent_len = [0; LinkFaultKind::COUNT];
                self.phase = ResumePhase::Backoff { retry_at: now };
                Ok("fault reset: the robot resynchronises to its measured position, then resumes")
            }
        }
    }

    /// A new fault of `kind` at `now`: counted, then backed off or latched.
    fn on_fault(&mut self, now: f64, kind: LinkFaultKind) {
        let i = kind.index();
        self.counts[i] += 1;
        self.fault = Some((kind, now));
        // The window rule: this occurrence and the earlier ones within the window.
        let ring = &mut self.recent[i];
        let len = &mut self.recent_len[i];
        ring[*len % MAX_REPEAT] = now;
        *len += 1;
        let window = self.policy.repeat_window;
        let in_window = ring[..(*len).min(MAX_REPEAT)]
            .iter()
            .filter(|&&t| now - t <= window)
            .count() as u32;
        self.attempts += 1;
        let latch = self.policy.mode == ResumeMode::Operator
            || kind == LinkFaultKind::ControllerFailure
            || in_window >= self.policy.repeat_limit
            || self.attempts > self.policy.max_attempts;
        self.phase = if latch {
            ResumePhase::Latched
        } else {
            ResumePhase::Backoff {
                retry_at: now + self.backoff(self.attempts),
            }
        };
    }
}

/// What the link means for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkDecision {
    /// The measured state for the cell (velocity filled in, age at `now`), if any arrived.
    pub measured: Option<MeasuredState>,
    /// The controller can move the arm: link up, state fresh, no latched fault, no e-stop,
    /// drives on, and the resumption running (not backing off or resynchronising). While the
    /// resumption is latched this reports the link alone: the arm then holds by
    /// [`Self::latched`] (fault `fault_latched`), so the telemetry does not also say
    /// `link_lost` for a link that is up.
    pub motion_possible: bool,
    /// The controller reports an e-stop.
    pub estop: bool,
    /// Ask the driver to clear the link's latched fault (with [`Self::hold_at`]).
    pub clear_fault: bool,
    /// Command this hold point at the measured joints (id, joints): the resumption's resync.
    pub hold_at: Option<(u64, JointVector)>,
    /// The resumption has latched a fault.
    pub latched: bool,
    /// The fault the resumption handles and since when.
    pub fault: Option<(LinkFaultKind, f64)>,
    /// The state's sequence number when this tick is the first to see it.
    pub new_state: Option<u64>,
}

/// Tracks consecutive controller states and runs the [`Resumption`] (module documentation).
#[derive(Debug, Clone)]
pub struct LinkView {
    state_stale_after: f64,
    last: Option<(u64, f64, JointVector)>,
    qd_estimate: JointVector,
    seen_seq: Option<u64>,
    resumption: Resumption,
    conditions: LinkConditions,
}

impl LinkView {
    /// A view that counts a state older than `state_stale_after` seconds as stale, resuming
    /// by the default [`ResumePolicy`].
    pub fn new(state_stale_after: f64) -> Self {
        Self {
            state_stale_after,
            last: None,
            qd_estimate: JointVector::zeros(),
            seen_seq: None,
            resumption: Resumption::new(ResumePolicy::default()),
            conditions: LinkConditions {
                connected: false,
                fresh: false,
                estop: false,
                drives_off: false,
            },
        }
    }

    /// The resumption.
    pub fn resumption(&self) -> &Resumption {
        &self.resumption
    }

    /// Replaces the resumption policy.
    pub fn set_policy(&mut self, policy: ResumePolicy) {
        self.resumption.set_policy(policy);
    }

    /// An operator's reset of a latched fault, judged on the last tick's conditions.
    pub fn reset(&mut self, now: f64) -> Result<&'static str, &'static str> {
        self.resumption.reset(now, &self.conditions)
    }

    /// Interprets the driver's report at `now`.
    pub fn update(
        &mut self,
        now: f64,
        state: Option<&ControllerState>,
        link: &LinkStatus,
    ) -> LinkDecision {
        let mut new_state = None;
        let measured = state.map(|s| {
            if self.seen_seq != Some(s.seq) {
                self.seen_seq = Some(s.seq);
                new_state = Some(s.seq);
            }
            let qd = match s.qd {
                Some(v) => v,
                None => {
                    // Finite difference between consecutive distinct states, by receive time.
                    if let Some((seq, at, q)) = self.last
                        && seq != s.seq
                        && s.received_at > at
                    {
                        self.qd_estimate = (s.q - q) / (s.received_at - at);
                    }
                    self.qd_estimate
                }
            };
            if self
                .last
                .is_none_or(|(seq, at, _)| seq != s.seq && s.received_at > at)
            {
                self.last = Some((s.seq, s.received_at, s.q));
            }
            MeasuredState {
                q: s.q,
                qd,
                age: (now - s.received_at).max(0.0),
            }
        });
        let estop = state.is_some_and(|s| s.estop);
        let drives_off = state.is_some_and(|s| s.drives_off);
        let connected = link.motion_connected && link.state_connected;
        let fresh = measured.is_some_and(|m| m.age <= self.state_stale_after);
        self.conditions = LinkConditions {
            connected,
            fresh,
            estop,
            drives_off,
        };
        let step = self
            .resumption
            .step(now, link, &self.conditions, measured.map(|m| m.q));
        let link_ok = connected && fresh && !estop && !drives_off;
        LinkDecision {
            measured,
            // While latched the arm holds by `fault_latched`; the link itself may be fine.
            motion_possible: link_ok && (step.latched || (step.running && !link.fault_latched)),
            estop,
            clear_fault: step.hold_at.is_some(),
            hold_at: step.hold_at,
            latched: step.latched,
            fault: step.fault,
            new_state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(seq: u64, at: f64, q0: f64) -> ControllerState {
        ControllerState {
            q: JointVector::repeat(q0),
            qd: None,
            received_at: at,
            seq,
            estop: false,
            drives_off: false,
        }
    }

    #[test]
    fn velocity_is_estimated_between_distinct_states_only() {
        let mut v = LinkView::new(0.1);
        let link = LinkStatus::healthy();
        let d = v.update(0.0, Some(&state(1, 0.0, 0.0)), &link);
        assert_eq!(d.new_state, Some(1));
        assert_eq!(d.measured.unwrap().qd, JointVector::zeros());
        // The same state seen again: no new state, the estimate is kept.
        let d = v.update(0.008, Some(&state(1, 0.0, 0.0)), &link);
        assert_eq!(d.new_state, None);
        assert!((d.measured.unwrap().age - 0.008).abs() < 1e-12);
        let d = v.update(0.024, Some(&state(2, 0.024, 0.024)), &link);
        assert_eq!(d.new_state, Some(2));
        assert!((d.measured.unwrap().qd[0] - 1.0).abs() < 1e-9);
        let d = v.update(0.03, Some(&state(2, 0.024, 0.024)), &link);
        assert!((d.measured.unwrap().qd[0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn motion_needs_a_fresh_state_an_unfaulted_link_and_no_estop() {
        let mut v = LinkView::new(0.1);
        let link = LinkStatus::healthy();
        assert!(!v.update(0.0, None, &link).motion_possible);
        assert!(
            v.update(0.05, Some(&state(1, 0.0, 0.0)), &link)
                .motion_possible
        );
        assert!(
            !v.update(0.2, Some(&state(1, 0.0, 0.0)), &link)
                .motion_possible,
            "stale"
        );
        let mut s = state(2, 0.2, 0.0);
        s.estop = true;
        let d = v.update(0.2, Some(&s), &link);
        assert!(!d.motion_possible && d.estop);
        s.estop = false;
        s.drives_off = true;
        assert!(!v.update(0.2, Some(&s), &link).motion_possible);
    }

    /// Drives a view at `now` with a state received now (fresh) or at 0 (stale by then).
    struct Rig {
        v: LinkView,
        link: LinkStatus,
        seq: u64,
        fresh: bool,
        estop: bool,
    }

    impl Rig {
        fn new(policy: ResumePolicy) -> Self {
            let mut v = LinkView::new(0.1);
            v.set_policy(policy);
            Self {
                v,
                link: LinkStatus::healthy(),
                seq: 0,
                fresh: true,
                estop: false,
            }
        }

        fn tick(&mut self, now: f64) -> LinkDecision {
            self.seq += 1;
            let mut s = state(self.seq, if self.fresh { now } else { -1.0 }, 0.5);
            s.estop = self.estop;
            self.v.update(now, Some(&s), &self.link)
        }

        /// The link latches a fault of `kind` (as the FANUC link does), connection down.
        fn latch(&mut self, kind: LinkFaultKind) {
            self.link.fault_latched = true;
            self.link.fault_kind = Some(kind);
            self.link.faults_latched += 1;
        }

        /// The driver carries out a resync: clears the latch and the controller acks `id`.
        fn resync(&mut self, d: &LinkDecision) -> u64 {
            let (id, q) = d.hold_at.expect("a hold point");
            assert!(d.clear_fault);
            assert_eq!(
                q,
                JointVector::repeat(0.5),
                "the hold point is the measured arm"
            );
            self.link.fault_latched = false;
            self.link.fault_kind = None;
            id
        }

        fn phase(&self) -> ResumePhase {
            self.v.resumption().phase()
        }
    }

    fn fast() -> ResumePolicy {
        ResumePolicy {
            backoff_min: 0.2,
            backoff_max: 0.8,
            ..ResumePolicy::default()
        }
    }

    #[test]
    fn start_up_without_a_state_is_not_a_fault() {
        let mut r = Rig::new(fast());
        r.link.motion_connected = false;
        let d = r.v.update(0.0, None, &r.link);
        assert!(!d.motion_possible && d.fault.is_none());
        r.link.motion_connected = true;
        assert!(r.tick(0.1).motion_possible);
        assert_eq!(r.v.resumption().counts(), [0; LinkFaultKind::COUNT]);
    }

    #[test]
    fn a_fault_holds_backs_off_and_resumes_only_on_the_hold_points_ack() {
        let mut r = Rig::new(fast());
        assert!(r.tick(0.0).motion_possible);
        r.latch(LinkFaultKind::Dropped);
        r.link.motion_connected = false;
        let d = r.tick(1.0);
        assert!(!d.motion_possible && d.hold_at.is_none());
        assert_eq!(d.fault, Some((LinkFaultKind::Dropped, 1.0)));
        assert_eq!(r.phase(), ResumePhase::Backoff { retry_at: 1.2 });
        // Backoff over but the link is still down: no retry.
        assert!(r.tick(1.3).hold_at.is_none());
        // Up again (TCP connected): still no motion, a resync instead.
        r.link.motion_connected = true;
        let d = r.tick(1.35);
        assert!(!d.motion_possible);
        let id = r.resync(&d);
        assert_eq!(r.phase(), ResumePhase::Resync { id });
        // Connected and fresh, the latch cleared, but the hold point is not acknowledged.
        for k in 0..10 {
            let d = r.tick(1.36 + 0.01 * k as f64);
            assert!(!d.motion_possible && d.hold_at.is_none() && !d.clear_fault);
        }
        r.link.hold_acked = Some(id - 1);
        assert!(!r.tick(1.5).motion_possible, "an older hold point's ack");
        r.link.hold_acked = Some(id);
        let d = r.tick(1.51);
        assert!(d.motion_possible && d.fault.is_none());
        assert_eq!(r.phase(), ResumePhase::Running { since: 1.51 });
        assert_eq!(r.v.resumption().counts()[LinkFaultKind::Dropped.index()], 1);
    }

    #[test]
    fn backoff_doubles_up_to_its_maximum() {
        let r = Resumption::new(ResumePolicy::default());
        let waits: Vec<f64> = (1..=6).map(|a| r.backoff(a)).collect();
        assert_eq!(waits, vec![0.25, 0.5, 1.0, 2.0, 4.0, 4.0]);
    }

    #[test]
    fn a_controller_failure_latches_at_once_and_reset_waits_for_the_cause() {
        let mut r = Rig::new(fast());
        r.tick(0.0);
        r.latch(LinkFaultKind::ControllerFailure);
        let d = r.tick(0.1);
        // The link itself is fine again (reconnected): the latch alone holds the arm.
        assert!(d.latched && d.hold_at.is_none());
        assert_eq!(r.phase(), ResumePhase::Latched);
        // Latched: no automatic retry, however long, even with the link fine.
        for k in 1..50 {
            let d = r.tick(0.1 + k as f64);
            assert!(d.latched && d.hold_at.is_none());
        }
        // The cause present: refused, with the reason.
        r.estop = true;
        r.tick(60.0);
        assert_eq!(r.v.reset(60.0), Err("refused: the e-stop is still pressed"));
        r.estop = false;
        r.fresh = false;
        r.tick(61.0);
        assert_eq!(r.v.reset(61.0), Err("refused: no fresh controller state"));
        r.fresh = true;
        r.link.state_connected = false;
        r.tick(62.0);
        assert_eq!(
            r.v.reset(62.0),
            Err("refused: the controller link is still down")
        );
        r.link.state_connected = true;
        r.tick(63.0);
        assert!(r.v.reset(63.0).is_ok());
        assert_eq!(r.v.reset(63.0), Err("no fault is latched"));
        let d = r.tick(63.0);
        let id = r.resync(&d);
        r.link.hold_acked = Some(id);
        assert!(r.tick(63.1).motion_possible);
    }

    #[test]
    fn the_same_kind_n_times_in_the_window_latches() {
        let policy = ResumePolicy {
            repeat_limit: 3,
            repeat_window: 10.0,
            max_attempts: 100,
            ..fast()
        };
        // One fault of `kind` at `t`, recovered through a resync.
        fn fault_at(r: &mut Rig, t: f64, kind: LinkFaultKind) -> LinkDecision {
            r.latch(kind);
            let d = r.tick(t);
            if r.phase() != ResumePhase::Latched {
                let d = r.tick(t + 1.0);
                let id = r.resync(&d);
                r.link.hold_acked = Some(id);
                assert!(r.tick(t + 1.1).motion_possible);
            }
            d
        }
        let mut r = Rig::new(policy);
        r.tick(0.0);
        // Two ack timeouts in the window, spread out: retried.
        assert!(!fault_at(&mut r, 1.0, LinkFaultKind::AckTimeout).latched);
        assert!(!fault_at(&mut r, 5.0, LinkFaultKind::AckTimeout).latched);
        // Another kind does not count toward the ack timeouts.
        assert!(!fault_at(&mut r, 7.0, LinkFaultKind::GarbledFrame).latched);
        // The third ack timeout within 10 s latches.
        assert!(fault_at(&mut r, 9.0, LinkFaultKind::AckTimeout).latched);
        // Outside the window: two old ones do not count.
        let mut r = Rig::new(policy);
        r.tick(0.0);
        fault_at(&mut r, 1.0, LinkFaultKind::AckTimeout);
        fault_at(&mut r, 2.0, LinkFaultKind::AckTimeout);
        assert!(!fault_at(&mut r, 30.0, LinkFaultKind::AckTimeout).latched);
    }

    #[test]
    fn attempts_are_bounded_and_restart_after_stable_motion() {
        let policy = ResumePolicy {
            max_attempts: 2,
            repeat_limit: 100,
            stable_after: 5.0,
            ..fast()
        };
        let mut r = Rig::new(policy);
        r.tick(0.0);
        let mut t = 1.0;
        let recover = |r: &mut Rig, t: &mut f64| -> bool {
            r.latch(LinkFaultKind::Dropped);
            let d = r.tick(*t);
            if d.latched {
                return true;
            }
            let d = r.tick(*t + 1.0);
            let id = r.resync(&d);
            r.link.hold_acked = Some(id);
            assert!(r.tick(*t + 1.1).motion_possible);
            *t += 2.0;
            false
        };
        assert!(!recover(&mut r, &mut t));
        assert!(!recover(&mut r, &mut t));
        assert_eq!(r.v.resumption().attempts(), 2);
        // Six seconds of motion: the run of faults is over.
        r.tick(t + 6.0);
        assert_eq!(r.v.resumption().attempts(), 0);
        t += 7.0;
        assert!(!recover(&mut r, &mut t));
        assert!(!recover(&mut r, &mut t));
        assert!(recover(&mut r, &mut t), "the third fault in a row latches");
    }

    #[test]
    fn a_fault_during_the_resync_backs_off_again_with_a_longer_wait() {
        let mut r = Rig::new(fast());
        r.tick(0.0);
        r.latch(LinkFaultKind::Dropped);
        r.tick(1.0);
        let d = r.tick(1.2);
        r.resync(&d);
        // The hold point is not acknowledged in time: the link latches an ack timeout.
        r.latch(LinkFaultKind::AckTimeout);
        let d = r.tick(3.2);
        assert_eq!(d.fault, Some((LinkFaultKind::AckTimeout, 3.2)));
        assert_eq!(r.phase(), ResumePhase::Backoff { retry_at: 3.6 });
    }

    #[test]
    fn operator_mode_latches_every_fault() {
        let mut r = Rig::new(ResumePolicy {
            mode: ResumeMode::Operator,
            ..fast()
        });
        r.tick(0.0);
        r.fresh = false;
        let d = r.tick(0.5);
        assert!(d.latched);
        assert_eq!(d.fault, Some((LinkFaultKind::StaleState, 0.5)));
        r.fresh = true;
        for k in 0..20 {
            assert!(r.tick(1.0 + k as f64).hold_at.is_none());
        }
        assert!(r.v.reset(30.0).is_ok());
        assert!(r.tick(30.0).hold_at.is_some());
    }

    #[test]
    fn an_estop_is_a_fault_and_its_release_resumes_through_a_resync() {
        let mut r = Rig::new(fast());
        r.tick(0.0);
        r.estop = true;
        let d = r.tick(1.0);
        assert!(d.estop && !d.motion_possible);
        assert_eq!(d.fault, Some((LinkFaultKind::EStop, 1.0)));
        assert!(r.tick(2.0).hold_at.is_none(), "pressed: no retry");
        r.estop = false;
        let d = r.tick(2.1);
        let id = r.resync(&d);
        r.link.hold_acked = Some(id);
        assert!(r.tick(2.2).motion_possible);
    }
}
