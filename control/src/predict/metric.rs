//! The prediction-error metric of §IV-E: average distance between predicted and true future
//! positions over the horizon.

use super::Prediction;
use nalgebra::Vector3;

/// Mean Euclidean distance (metres) between `pred.points[i]` and `truth[i]` over the first
/// `min(pred.horizon, truth.len())` steps; `None` if that is zero steps.
pub fn prediction_error(pred: &Prediction, truth: &[Vector3<f64>]) -> Option<f64> {
    let n = pred.horizon.min(truth.len());
    if n == 0 {
        return None;
    }
    Some(
        pred.points[..n]
            .iter()
            .zip(truth)
            .map(|(p, q)| (p - q).norm())
            .sum::<f64>()
            / n as f64,
    )
}

/// Multiples `k` of the predicted σ at which [`Coverage`] counts.
pub const COVERAGE_K: [f64; 3] = [1.0, 2.0, 3.0];

/// How often the true future position lies inside the predicted `k·σ` sphere, for each `k` of
/// [`COVERAGE_K`]: the check that a predictor's uncertainty (the σ the safety controller's
/// margin is built from) means what it says. Only predictions that carry an uncertainty count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Coverage {
    /// Predicted points scored (each horizon step of each prediction is one).
    pub points: u64,
    /// Of those, how many lay within `k·σ` of the truth, per `k`.
    pub within: [u64; COVERAGE_K.len()],
}

impl Coverage {
    /// Empty counts.
    pub fn new() -> Self {
        Self::default()
    }

    /// Scores the first `min(pred.horizon, truth.len())` steps of a prediction that has an
    /// uncertainty (`has_uncertainty` and a finite σ ≥ 0 per step); others are skipped.
    pub fn push(&mut self, pred: &Prediction, truth: &[Vector3<f64>]) {
        if !pred.has_uncertainty {
            return;
        }
        let n = pred.horizon.min(truth.len());
        for ((p, q), sigma) in pred.points[..n].iter().zip(truth).zip(&pred.std_dev[..n]) {
            if !(sigma.is_finite() && *sigma >= 0.0) {
                continue;
            }
            let d = (p - q).norm();
            self.points += 1;
            for (w, k) in self.within.iter_mut().zip(COVERAGE_K) {
                if d <= k * sigma {
                    *w += 1;
                }
            }
        }
    }

    /// Adds another count.
    pub fn merge(&mut self, o: &Coverage) {
        self.points += o.points;
        for (a, b) in self.within.iter_mut().zip(o.within) {
            *a += b;
        }
    }

    /// The fraction within `COVERAGE_K[i]·σ`; `None` when nothing was scored.
    pub fn fraction(&self, i: usize) -> Option<f64> {
        (self.points > 0).then(|| self.within[i] as f64 / self.points as f64)
    }
}

/// Running mean and (population) variance by Welford's algorithm; mergeable.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorStats {
    count: u64,
    mean: f64,
    m2: f64,
}

impl ErrorStats {
    /// Empty statistics.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one value.
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let d = x - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (x - self.mean);
    }

    /// Adds all values of another accumulator (Chan et al.).
    pub fn merge(&mut self, o: &ErrorStats) {
        if o.count == 0 {
            return;
        }
        let n = self.count + o.count;
        let d = o.mean - self.mean;
        self.m2 += o.m2 + d * d * (self.count as f64) * (o.count as f64) / n as f64;
        self.mean += d * o.count as f64 / n as f64;
        self.count = n;
    }

    /// Values seen.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean (0 when empty).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Population variance (0 when fewer than 1 value).
    pub fn variance(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.m2 / self.count as f64
        }
    }

    /// Population standard deviation.
    pub fn std_dev(&self) -> f64 {
        self.variance().sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_and_stats_hand_checked() {
        let mut p = Prediction::empty(2);
        p.points[0] = Vector3::new(3.0, 4.0, 0.0);
        p.points[1] = Vector3::new(0.0, 0.0, 1.0);
        let truth = [Vector3::zeros(), Vector3::zeros(), Vector3::zeros()];
        assert_eq!(prediction_error(&p, &truth), Some(3.0)); // (5 + 1) / 2
        assert_eq!(prediction_error(&p, &truth[..1]), Some(5.0));
        assert_eq!(prediction_error(&p, &[]), None);
        let mut a = ErrorStats::new();
        let mut b = ErrorStats::new();
        for x in [1.0, 2.0] {
            a.push(x);
        }
        for x in [3.0, 4.0, 10.0] {
            b.push(x);
        }
        a.merge(&b);
        // values 1 2 3 4 10: mean 4, population variance (9+4+1+0+36)/5 = 10
        assert_eq!(a.count(), 5);
        assert!((a.mean() - 4.0).abs() < 1e-12);
        assert!((a.variance() - 10.0).abs() < 1e-12);
    }

    #[test]
    fn coverage_counts_points_inside_each_sigma_sphere() {
        let mut p = Prediction::empty(3);
        p.points[0] = Vector3::new(0.5, 0.0, 0.0); // 0.5σ off
        p.points[1] = Vector3::new(0.0, 1.5, 0.0); // 1.5σ off
        p.points[2] = Vector3::new(0.0, 0.0, 2.5); // 2.5σ off
        p.std_dev[..3].copy_from_slice(&[1.0, 1.0, 1.0]);
        let truth = [Vector3::zeros(); 3];
        let mut c = Coverage::new();
        c.push(&p, &truth);
        assert_eq!(c.points, 0, "no uncertainty: not scored");
        p.has_uncertainty = true;
        c.push(&p, &truth);
        assert_eq!((c.points, c.within), (3, [1, 2, 3]));
        let mut d = Coverage::new();
        p.std_dev[0] = f64::NAN;
        d.push(&p, &truth[..2]);
        assert_eq!(
            (d.points, d.within),
            (1, [0, 1, 1]),
            "NaN σ and missing truth skipped"
        );
        c.merge(&d);
        assert_eq!(c.fraction(1), Some(0.75));
        assert_eq!(Coverage::new().fraction(0), None);
    }
}
