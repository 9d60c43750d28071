//! Scoring of the prediction against what happened (§IV-E.1 of the paper): each prediction of
//! the M next filtered wrist positions is compared, M samples later, with the M filtered
//! positions that were then observed. Two fixed rings, no allocation.

use nalgebra::Vector3;

use crate::predict::MAX_HORIZON;

/// Predictions and filtered positions kept for scoring (M ≤ [`MAX_HORIZON`], plus the current).
const SCORE_DEPTH: usize = MAX_HORIZON + 1;

/// The rings of predictions by the sample they were made at and of filtered positions.
#[derive(Debug, Clone)]
pub(super) struct PredictionScorer {
    samples: u64,
    past_predictions: [Option<[Vector3<f64>; MAX_HORIZON]>; SCORE_DEPTH],
    past_filtered: [Vector3<f64>; SCORE_DEPTH],
}

impl PredictionScorer {
    pub(super) fn new() -> Self {
        Self {
            samples: 0,
            past_predictions: [None; SCORE_DEPTH],
            past_filtered: [Vector3::zeros(); SCORE_DEPTH],
        }
    }

    /// Records the filtered position of a new sample, scores the prediction made `m` samples
    /// ago against the `m` filtered positions since (mean distance over the steps), and
    /// remembers `newest`, the prediction made at this sample.
    pub(super) fn score(
        &mut self,
        filtered: Vector3<f64>,
        m: usize,
        newest: Option<[Vector3<f64>; MAX_HORIZON]>,
    ) -> Option<f64> {
        let m = m.min(MAX_HORIZON);
        self.samples += 1;
        let k = self.samples as usize;
        self.past_filtered[k % SCORE_DEPTH] = filtered;
        let mut error = None;
        if m > 0
            && k > m
            && let Some(old) = self.past_predictions[(k - m) % SCORE_DEPTH]
        {
            let sum: f64 = (0..m)
                .map(|i| (old[i] - self.past_filtered[(k - m + 1 + i) % SCORE_DEPTH]).norm())
                .sum();
            error = Some(sum / m as f64);
        }
        self.past_predictions[k % SCORE_DEPTH] = newest;
        error
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prediction_is_scored_m_samples_later_against_the_positions_since() {
        let mut s = PredictionScorer::new();
        let p = |x: f64| Vector3::new(x, 0.0, 0.0);
        let mut pred = [Vector3::zeros(); MAX_HORIZON];
        // At sample 1 (x = 0) predict x = 1, 2, 3 for the next three samples.
        pred[..3].copy_from_slice(&[p(1.0), p(2.0), p(3.0)]);
        assert_eq!(s.score(p(0.0), 3, Some(pred)), None);
        assert_eq!(s.score(p(1.0), 3, None), None);
        assert_eq!(s.score(p(2.0), 3, None), None);
        // Sample 4 (x = 4): the positions since were 1, 2, 4 → errors 0, 0, 1.
        let e = s.score(p(4.0), 3, None).unwrap();
        assert!((e - 1.0 / 3.0).abs() < 1e-12);
        // No prediction was made at sample 2: nothing to score at sample 5.
        assert_eq!(s.score(p(5.0), 3, None), None);
    }
}
