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
}
