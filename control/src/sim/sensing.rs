//! A Kinect-like skeleton tracker: samples the true wrist at a fixed rate, adds noise, and
//! delivers each observation after a latency.
//!
//! Why these defaults: the paper's Kinect tracked the right wrist at about 20 Hz (§IV-A). Kinect
//! v2 skeleton joints jitter by roughly 1–2 cm at 1–2 m range and arrive 50–100 ms after
//! capture (a frame of exposure plus skeleton fitting plus transport); we take σ = 1.5 cm per axis
//! and 60 ms. Both are parameters and the study sweeps the noise.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::HumanMotion;

/// Sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Capture rate, Hz (20 for the paper's Kinect).
    pub rate_hz: f64,
    /// Standard deviation of the per-axis position noise, metres.
    pub noise_std: f64,
    /// Delay from capture to delivery, seconds.
    pub latency: f64,
    /// Probability that a frame is lost (tracking dropout), in [0, 1).
    pub dropout: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            rate_hz: 20.0,
            noise_std: 0.015,
            latency: 0.06,
            dropout: 0.0,
        }
    }
}

/// One skeleton observation as the tracker delivers it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Capture time, seconds (what the predictor is stamped with).
    pub t_capture: f64,
    /// Observed right wrist, metres.
    pub wrist: Vector3<f64>,
    /// Observed elbow, when tracked.
    pub elbow: Option<Vector3<f64>>,
    /// Action label at capture.
    pub action: u32,
}

/// The simulated tracker. Deterministic for a given seed.
#[derive(Debug, Clone)]
pub struct KinectSensor {
    params: SensorParams,
    rng: ChaCha8Rng,
    noise: Normal<f64>,
    next_frame: u64,
}

impl KinectSensor {
    /// A tracker whose first frame is captured at t = 0.
    ///
    /// # Panics
    /// When `rate_hz` is not positive or `noise_std` is negative (a programming error: the
    /// configuration layer validates user input before it gets here).
    pub fn new(params: SensorParams, seed: u64) -> Self {
        assert!(params.rate_hz > 0.0, "sensor rate must be positive");
        let noise = Normal::new(0.0, params.noise_std).expect("noise_std must be ≥ 0 and finite");
        Self {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise,
            next_frame: 0,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// Returns the newest observation that has arrived by time `t` and was not returned yet.
    /// Frames that arrived together (a slow caller) are superseded by the newest, as a real
    /// tracker's latest-value topic would; the skipped frames show up as a time gap.
    pub fn poll(&mut self, t: f64, human: &dyn HumanMotion) -> Option<Observation> {
        let period = 1.0 / self.params.rate_hz;
        let mut newest = None;
        loop {
            let t_capture = self.next_frame as f64 * period;
            if t_capture + self.params.latency > t + 1e-12 {
                break;
            }
            self.next_frame += 1;
            // Draw the noise even for dropped frames so a dropout does not shift the noise
            // sequence of later frames (keeps sweeps over the dropout rate comparable).
            let n = Vector3::new(
                self.noise.sample(&mut self.rng),
                self.noise.sample(&mut self.rng),
                self.noise.sample(&mut self.rng),
            );
            let lost = self.params.dropout > 0.0 && self.rng.random::<f64>() < self.params.dropout;
            if lost {
                continue;
            }
            newest = Some(Observation {
                t_capture,
                wrist: human.wrist(t_capture) + n,
                elbow: human.elbow(t_capture).map(|e| e + n),
                action: human.action(t_capture),
            });
        }
        newest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Still(Vector3<f64>);
    impl HumanMotion for Still {
        fn wrist(&self, _t: f64) -> Vector3<f64> {
            self.0
        }
        fn action(&self, _t: f64) -> u32 {
            2
        }
        fn duration(&self) -> f64 {
            10.0
        }
    }

    #[test]
    fn frames_arrive_at_rate_after_latency() {
        let p = SensorParams {
            noise_std: 0.0,
            ..SensorParams::default()
        };
        let mut s = KinectSensor::new(p, 1);
        let h = Still(Vector3::new(1.0, 2.0, 3.0));
        let mut got = Vec::new();
        let dt = 0.008;
        for k in 0..=125 {
            if let Some(o) = s.poll(k as f64 * dt, &h) {
                got.push(o);
            }
        }
        // By t = 1.0 s, frames captured at 0, 0.05, …, 0.90 have arrived (0.90 + 0.06 ≤ 1.0).
        assert_eq!(got.len(), 19);
        assert_eq!(got[0].t_capture, 0.0);
        assert!((got[18].t_capture - 0.90).abs() < 1e-9);
        assert!(got.iter().all(|o| o.wrist == h.0 && o.action == 2));
    }

    #[test]
    fn same_seed_same_noise_and_noise_has_the_set_spread() {
        let h = Still(Vector3::zeros());
        let run = |seed| {
            let mut s = KinectSensor::new(SensorParams::default(), seed);
            (0..4000)
                .filter_map(|k| s.poll(k as f64 * 0.05 + 0.06, &h))
                .map(|o| o.wrist.x)
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let var = a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64;
        assert!((var.sqrt() - 0.015).abs() < 0.001, "std {}", var.sqrt());
    }

    #[test]
    fn slow_caller_gets_newest_frame() {
        let p = SensorParams {
            noise_std: 0.0,
            ..SensorParams::default()
        };
        let mut s = KinectSensor::new(p, 1);
        let o = s.poll(0.5, &Still(Vector3::zeros())).unwrap();
        assert!((o.t_capture - 0.40).abs() < 1e-9);
        assert!(s.poll(0.5, &Still(Vector3::zeros())).is_none());
    }

    #[test]
    fn dropout_loses_frames() {
        let p = SensorParams {
            dropout: 0.5,
            ..SensorParams::default()
        };
        let mut s = KinectSensor::new(p, 3);
        let h = Still(Vector3::zeros());
        let n = (0..2000)
            .filter(|k| s.poll(*k as f64 * 0.05 + 0.06, &h).is_some())
            .count();
        assert!((800..1200).contains(&n), "{n}");
    }
}
