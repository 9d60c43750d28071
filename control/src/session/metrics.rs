//! The session's running safety and efficiency figures (§IV-E of the paper), kept by the
//! session itself so `serocs run` and the study score the same way.
//!
//! Safety (eq. 11) and the prediction error need nothing but the frames. Efficiency (eq. 12)
//! needs the human-free reference run of the same task ([`EfficiencyReference`]): its `D_RT`
//! and the target the reference pursued at each instant. `serocs run` computes that reference on
//! a thread of its own while the session already runs, so until it arrives the flange
//! positions of the frames wait in a buffer of fixed capacity ([`PENDING_FRAMES`]), allocated
//! once at construction; frames beyond it are counted and left out of the efficiency only.

use std::sync::Arc;

use nalgebra::Vector3;

use crate::metrics::{Frame, TrialAccumulator, TrialMetrics};

/// Frames whose efficiency term can wait for the reference (≈ 2 min at 250 Hz).
pub const PENDING_FRAMES: usize = 1 << 15;

/// The human-free reference of eq. 12.
#[derive(Debug, Clone, PartialEq)]
pub struct EfficiencyReference {
    /// Mean flange–target distance of the human-free run, m (`D_RT`).
    pub d_rt: f64,
    /// Tick period of the reference run, s.
    pub period: f64,
    /// Flange position of the goal the reference pursued at each of its ticks, m.
    pub targets: Vec<Vector3<f64>>,
}

impl EfficiencyReference {
    /// The target the reference pursued at session time `t` (the last one past its end).
    pub fn target_at(&self, t: f64) -> Option<Vector3<f64>> {
        let last = self.targets.len().checked_sub(1)?;
        let k = (t / self.period).round();
        let k = if k.is_finite() && k > 0.0 {
            (k as usize).min(last)
        } else {
            0
        };
        Some(self.targets[k])
    }
}

/// Running metrics of one session (see the module documentation).
#[derive(Debug, Clone)]
pub struct SessionMetrics {
    d_min: f64,
    /// Every frame as pushed: eq. 11, the prediction error, and the distance to the session's
    /// own goal (eq. 12's denominator comes from the reference, below).
    acc: TrialAccumulator,
    reference: Option<Arc<EfficiencyReference>>,
    sum_target_distance: f64,
    target_frames: u64,
    pending: Vec<(f64, Vector3<f64>)>,
    pending_dropped: u64,
}

impl SessionMetrics {
    /// Empty metrics; the share below `d_min` is taken against `d_min`.
    pub fn new(d_min: f64, reference: Option<Arc<EfficiencyReference>>) -> Self {
        Self {
            d_min,
            acc: TrialAccumulator::new(),
            reference,
            sum_target_distance: 0.0,
            target_frames: 0,
            pending: Vec::with_capacity(PENDING_FRAMES),
            pending_dropped: 0,
        }
    }

    /// Gives the efficiency reference; frames that waited for it are scored now.
    pub fn set_reference(&mut self, reference: Arc<EfficiencyReference>) {
        for &(t, flange) in &self.pending {
            if let Some(target) = reference.target_at(t) {
                self.sum_target_distance += (flange - target).norm();
                self.target_frames += 1;
            }
        }
        self.pending.clear();
        self.reference = Some(reference);
    }

    /// Whether the efficiency reference is known.
    pub fn has_reference(&self) -> bool {
        self.reference.is_some()
    }

    /// Adds one frame at session time `t` with the flange at `flange`. The frame's own
    /// `target_distance` (to the goal the session pursues) is kept apart
    /// ([`own_target_distance`](Self::own_target_distance)); eq. 12 takes its target from the
    /// reference. Never allocates.
    pub fn push(&mut self, t: f64, flange: Vector3<f64>, frame: Frame) {
        self.acc.push(frame, self.d_min);
        match &self.reference {
            Some(r) => {
                if let Some(target) = r.target_at(t) {
                    self.sum_target_distance += (flange - target).norm();
                    self.target_frames += 1;
                }
            }
            None if self.pending.len() < self.pending.capacity() => self.pending.push((t, flange)),
            None => self.pending_dropped += 1,
        }
    }

    /// Mean distance from the flange to the goal the session itself pursued, m: `D_RT` when
    /// the session is the human-free reference run.
    pub fn own_target_distance(&self) -> f64 {
        let m = self.acc.finish(None);
        if m.frames == 0 {
            f64::NAN
        } else {
            m.mean_target_distance
        }
    }

    /// Frames left out of the efficiency because the reference came too late.
    pub fn frames_without_reference(&self) -> u64 {
        self.pending_dropped
            + if self.reference.is_none() {
                self.pending.len() as u64
            } else {
                0
            }
    }

    /// The metrics so far: eq. 11 over every frame, eq. 12 over the frames with a target.
    pub fn finish(&self) -> TrialMetrics {
        let mut m = self.acc.finish(None);
        if self.target_frames > 0 {
            m.mean_target_distance = self.sum_target_distance / self.target_frames as f64;
            m.efficiency = self
                .reference
                .as_ref()
                .map(|r| r.d_rt / m.mean_target_distance);
        } else {
            m.mean_target_distance = f64::NAN;
            m.efficiency = None;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(d: f64) -> Frame {
        Frame {
            min_distance: d,
            margin: 0.0,
            target_distance: 99.0,
            intervened: false,
            prediction_error: None,
            robot: Default::default(),
        }
    }

    fn reference() -> Arc<EfficiencyReference> {
        Arc::new(EfficiencyReference {
            d_rt: 0.1,
            period: 0.01,
            targets: vec![Vector3::zeros(), Vector3::x(), Vector3::x()],
        })
    }

    #[test]
    fn efficiency_is_the_same_whether_the_reference_came_first_or_late() {
        let mut early = SessionMetrics::new(0.15, Some(reference()));
        let mut late = SessionMetrics::new(0.15, None);
        for k in 0..5 {
            let t = k as f64 * 0.01;
            let flange = Vector3::new(0.2 * k as f64, 0.0, 0.0);
            early.push(t, flange, frame(0.5));
            late.push(t, flange, frame(0.5));
        }
        assert_eq!(late.finish().efficiency, None);
        assert_eq!(late.frames_without_reference(), 5);
        late.set_reference(reference());
        let (a, b) = (early.finish(), late.finish());
        assert_eq!(a, b);
        // Targets 0, x, x, x (clamped), x; flanges 0, .2, .4, .6, .8 → distances 0 .8 .6 .4 .2.
        assert!((a.mean_target_distance - 0.4).abs() < 1e-12);
        assert!((a.efficiency.unwrap() - 0.25).abs() < 1e-12);
        assert!((a.safety - 0.5).abs() < 1e-12);
        assert_eq!(late.frames_without_reference(), 0);
    }

    #[test]
    fn frames_beyond_the_pending_capacity_are_counted_not_stored() {
        let mut m = SessionMetrics::new(0.15, None);
        for k in 0..PENDING_FRAMES + 3 {
            m.push(k as f64 * 0.01, Vector3::zeros(), frame(1.0));
        }
        assert_eq!(m.frames_without_reference(), PENDING_FRAMES as u64 + 3);
        m.set_reference(reference());
        assert_eq!(m.frames_without_reference(), 3);
        assert_eq!(m.finish().frames, PENDING_FRAMES as u64 + 3);
    }
}
