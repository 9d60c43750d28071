//! The sensor pre-filter of §IV-C.

use nalgebra::Vector3;

/// Two-tap smoothing filter `p_s(k) = 0.6 p(k-1) + 0.4 p(k)`, where `p(k)` is the raw measured
/// position at step `k`.
///
/// The paper's prose around this formula is inconsistent: it calls `p(k-1)` and `p(k-2)` the
/// averaged samples and names them "estimates" `p̂`. We implement the **formula as printed**: a
/// non-recursive (FIR) weighted average of the current and the previous *raw* sample. It delays
/// the signal by 0.6 samples (30 ms at 20 Hz) and halves white noise power to 0.52.
/// The first sample after a reset passes through unchanged (`p_s = p`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PreFilter {
    previous: Option<Vector3<f64>>,
}

impl PreFilter {
    /// Weight of the previous raw sample.
    pub const W_PREVIOUS: f64 = 0.6;
    /// Weight of the current raw sample.
    pub const W_CURRENT: f64 = 0.4;

    /// A filter with no history.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds raw sample `p(k)`, returns `p_s(k)`.
    pub fn push(&mut self, raw: Vector3<f64>) -> Vector3<f64> {
        let out = match self.previous {
            Some(prev) => prev * Self::W_PREVIOUS + raw * Self::W_CURRENT,
            None => raw,
        };
        self.previous = Some(raw);
        out
    }

    /// Forgets the previous sample (after a time gap).
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// Filters a whole sequence (batch tools use this so online and offline agree exactly).
    pub fn filter_all(raw: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let mut f = PreFilter::new();
        raw.iter().map(|p| f.push(*p)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_checked_values() {
        let mut f = PreFilter::new();
        assert_eq!(
            f.push(Vector3::new(1.0, 0.0, 0.0)),
            Vector3::new(1.0, 0.0, 0.0)
        );
        // 0.6·1 + 0.4·2 = 1.4 ; 0.6·0 + 0.4·(-1) = -0.4
        let y = f.push(Vector3::new(2.0, -1.0, 5.0));
        assert!((y - Vector3::new(1.4, -0.4, 2.0)).norm() < 1e-15);
        // non-recursive: uses raw 2.0, not the filtered 1.4
        let y = f.push(Vector3::new(2.0, -1.0, 5.0));
        assert!((y - Vector3::new(2.0, -1.0, 5.0)).norm() < 1e-15);
        f.reset();
        assert_eq!(
            f.push(Vector3::new(7.0, 7.0, 7.0)),
            Vector3::new(7.0, 7.0, 7.0)
        );
    }
}
