//! Synthetic right-wrist trajectories of the paper's four predefined motions, in the robot frame
//! of the fetching cell (`base_link`, metres; see `docs/prediction.md` for why the parameters are
//! plausible).
//!
//! A trial is `repetitions` executions of one motion, each a chain of minimum-jerk point-to-point
//! sub-movements (Flash & Hogan 1985: `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`) through the motion's via
//! points, starting and ending at rest, with dwells at the targets. A subject scales speed and
//! amplitude, shifts everything by a body-position offset and adds a slow postural drift; each
//! trial jitters the via points and dwells; the sampled trajectory carries Kinect-like white
//! noise. [`MotionPath::position`] is the noise-free continuous ground truth at any time.
//!
//! The four motions (action labels; each crosses a robot fetching path at some point):
//! * 0 `reach-disk`: reach to the left, beside the Disk fixture (0.50, 0.38), and back;
//! * 1 `reach-ram`: reach to the right, beside the RAM fixture (0.50, −0.38), and back;
//! * 2 `sweep`: a lateral sweep right → left across the shared zone and back to rest;
//! * 3 `lift-place`: lift high, move forward over the table centre, place low, return.

use super::{Sample, Trajectory};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Number of motion classes.
pub const MOTIONS: u32 = 4;

/// Names of the motions, by action label.
pub const MOTION_NAMES: [&str; 4] = ["reach-disk", "reach-ram", "sweep", "lift-place"];

/// Rest position of the right wrist: on the table edge in front of the right shoulder
/// (1.20, −0.15, 0.45).
pub const REST: Vector3<f64> = Vector3::new(0.95, -0.22, 0.12);

/// Right shoulder (CELL.md); reach targets stay within ~0.65 m of it (an adult arm).
pub const SHOULDER: Vector3<f64> = Vector3::new(1.20, -0.15, 0.45);

/// The shared zone the wrist moves in (CELL.md): min and max corners.
pub const ZONE: (Vector3<f64>, Vector3<f64>) = (
    Vector3::new(0.45, -0.55, 0.05),
    Vector3::new(1.05, 0.45, 0.55),
);

/// Via points of a motion (after the rest start), and whether the hand dwells there.
fn via_points(motion: u32) -> &'static [([f64; 3], bool)] {
    match motion {
        0 => &[
            ([0.86, -0.06, 0.25], false),
            ([0.72, 0.18, 0.17], true),
            ([0.86, -0.06, 0.25], false),
        ],
        1 => &[([0.86, -0.30, 0.22], false), ([0.70, -0.42, 0.14], true)],
        2 => &[([0.78, -0.45, 0.20], true), ([0.75, 0.20, 0.20], true)],
        _ => &[
            ([0.95, -0.15, 0.50], false),
            ([0.70, -0.05, 0.40], false),
            ([0.75, 0.05, 0.12], true),
        ],
    }
}

/// Per-subject variation. [`SubjectParams::sample`] draws a plausible adult; see the module doc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectParams {
    /// Speed factor (1 = nominal durations; > 1 faster).
    pub speed: f64,
    /// Scale of every via point's displacement from rest.
    pub amplitude: f64,
    /// Constant offset of the whole motion (where the person stands), metres.
    pub offset: Vector3<f64>,
    /// Amplitude of the slow sinusoidal postural drift per axis, metres.
    pub drift_amplitude: Vector3<f64>,
    /// Period of the drift, seconds.
    pub drift_period: f64,
    /// Standard deviation of the tracker noise per axis, metres.
    pub noise_std: f64,
    /// Mean dwell at targets and at rest, seconds.
    pub dwell: f64,
}

impl SubjectParams {
    /// The nominal subject: no scaling, no offset, no drift, 6 mm noise, 0.4 s dwell.
    pub fn nominal() -> Self {
        SubjectParams {
            speed: 1.0,
            amplitude: 1.0,
            offset: Vector3::zeros(),
            drift_amplitude: Vector3::zeros(),
            drift_period: 15.0,
            noise_std: 0.006,
            dwell: 0.4,
        }
    }

    /// A random subject (deterministic in `seed`): speed U(0.8, 1.25), amplitude U(0.88, 1.12),
    /// offset N(0, 3 cm) in x/y and N(0, 1.5 cm) in z, drift amplitude U(0, 2 cm) per axis with
    /// period U(8, 25) s, noise σ U(4, 8) mm, dwell U(0.25, 0.6) s.
    pub fn sample(seed: u64) -> Self {
        let mut r =
            ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5eb1_ec75);
        let n3 = Normal::new(0.0, 0.03).expect("finite");
        let n15 = Normal::new(0.0, 0.015).expect("finite");
        SubjectParams {
            speed: r.random_range(0.8..1.25),
            amplitude: r.random_range(0.88..1.12),
            offset: Vector3::new(n3.sample(&mut r), n3.sample(&mut r), n15.sample(&mut r)),
            drift_amplitude: Vector3::new(
                r.random_range(0.0..0.02),
                r.random_range(0.0..0.02),
                r.random_range(0.0..0.02),
            ),
            drift_period: r.random_range(8.0..25.0),
            noise_std: r.random_range(0.004..0.008),
            dwell: r.random_range(0.25..0.6),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    t0: f64,
    t1: f64,
    p0: Vector3<f64>,
    p1: Vector3<f64>,
}

/// The continuous noise-free path of one trial.
#[derive(Debug, Clone)]
pub struct MotionPath {
    motion: u32,
    segments: Vec<Segment>,
    drift_amplitude: Vector3<f64>,
    drift_omega: f64,
    drift_phase: Vector3<f64>,
    noise_std: f64,
    duration: f64,
}

/// Duration of a minimum-jerk sub-movement of length `d` at nominal speed: 0.35 s + d / 0.55 m/s
/// (average speed ≈ 0.4–0.5 m/s, peak = 1.875 × average, as measured for unhurried reaches).
fn nominal_duration(d: f64) -> f64 {
    0.35 + d / 0.55
}

/// Minimum-jerk position profile on τ ∈ [0, 1].
fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

impl MotionPath {
    /// Builds the path of `motion` (0..4) for `subject`, with `repetitions` executions; `seed`
    /// draws the per-trial jitter (via points N(0, 1 cm), durations ±8 %, dwells ±30 %, drift
    /// phase).
    pub fn new(motion: u32, subject: &SubjectParams, repetitions: u32, seed: u64) -> Self {
        let mut r =
            ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ u64::from(motion));
        let jitter = Normal::new(0.0, 0.01).expect("finite");
        let rest = REST + subject.offset;
        let mut segments = Vec::new();
        let mut t = 0.0;
        let mut at = rest;
        let dwell = |r: &mut ChaCha8Rng, t: &mut f64, at: Vector3<f64>, segs: &mut Vec<Segment>| {
            let d = subject.dwell * r.random_range(0.7..1.3);
            segs.push(Segment {
                t0: *t,
                t1: *t + d,
                p0: at,
                p1: at,
            });
            *t += d;
        };
        dwell(&mut r, &mut t, at, &mut segments);
        for _ in 0..repetitions.max(1) {
            let mut targets: Vec<(Vector3<f64>, bool)> = via_points(motion)
                .iter()
                .map(|(p, hold)| {
                    let v = Vector3::from(*p);
                    let q = REST + (v - REST) * subject.amplitude + subject.offset;
                    let q = q + Vector3::new(
                        jitter.sample(&mut r),
                        jitter.sample(&mut r),
                        jitter.sample(&mut r),
                    );
                    (
                        q.sup(&(ZONE.0 + Vector3::repeat(0.02)))
                            .inf(&(ZONE.1 - Vector3::repeat(0.02))),
                        *hold,
                    )
                })
                .collect();
            targets.push((rest, true));
            for (q, hold) in targets {
                let d =
                    nominal_duration((q - at).norm()) / subject.speed * r.random_range(0.92..1.08);
                segments.push(Segment {
                    t0: t,
                    t1: t + d,
                    p0: at,
                    p1: q,
                });
                t += d;
                at = q;
                if hold {
                    dwell(&mut r, &mut t, at, &mut segments);
                }
            }
        }
        MotionPath {
            motion,
            segments,
            drift_amplitude: subject.drift_amplitude,
            drift_omega: std::f64::consts::TAU / subject.drift_period,
            drift_phase: Vector3::new(
                r.random_range(0.0..std::f64::consts::TAU),
                r.random_range(0.0..std::f64::consts::TAU),
                r.random_range(0.0..std::f64::consts::TAU),
            ),
            noise_std: subject.noise_std,
            duration: t,
        }
    }

    /// Motion class.
    pub fn motion(&self) -> u32 {
        self.motion
    }

    /// Length of the trial, seconds.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Noise-free wrist position at time `t` (clamped to `[0, duration]`), O(log segments).
    pub fn position(&self, t: f64) -> Vector3<f64> {
        let t = t.clamp(0.0, self.duration);
        let i = self
            .segments
            .partition_point(|s| s.t1 < t)
            .min(self.segments.len() - 1);
        let s = &self.segments[i];
        let tau = if s.t1 > s.t0 {
            (t - s.t0) / (s.t1 - s.t0)
        } else {
            1.0
        };
        let base = s.p0 + (s.p1 - s.p0) * min_jerk(tau);
        let w = self.drift_omega * t;
        base + Vector3::new(
            self.drift_amplitude.x * ((w + self.drift_phase.x).sin() - self.drift_phase.x.sin()),
            self.drift_amplitude.y * ((w + self.drift_phase.y).sin() - self.drift_phase.y.sin()),
            self.drift_amplitude.z * ((w + self.drift_phase.z).sin() - self.drift_phase.z.sin()),
        )
    }

    /// Samples the path at `rate_hz` from t = 0 to the end, adding white Gaussian tracker noise
    /// of the subject's σ (seeded by `noise_seed`).
    pub fn sample(&self, rate_hz: f64, noise_seed: u64) -> Vec<Sample> {
        let mut r = ChaCha8Rng::seed_from_u64(noise_seed);
        let noise = Normal::new(0.0, self.noise_std.max(0.0)).expect("finite σ");
        let n = (self.duration * rate_hz).floor() as usize + 1;
        (0..n)
            .map(|k| {
                let t = k as f64 / rate_hz;
                let e = Vector3::new(
                    noise.sample(&mut r),
                    noise.sample(&mut r),
                    noise.sample(&mut r),
                );
                Sample {
                    t,
                    wrist: self.position(t) + e,
                    action: self.motion,
                }
            })
            .collect()
    }
}

/// One trial as a [`Trajectory`]: `motion` by `subject` (id `subject_id`), trial `trial`,
/// `seed` for jitter and noise, sampled at `rate_hz` (20 Hz is the paper's tracker).
pub fn generate(
    motion: u32,
    subject: &SubjectParams,
    subject_id: &str,
    trial: u32,
    seed: u64,
    rate_hz: f64,
) -> Trajectory {
    let path = MotionPath::new(motion, subject, 2, seed);
    Trajectory {
        samples: path.sample(rate_hz, seed ^ 0xa11ce),
        subject: subject_id.into(),
        trial,
        motion,
        source: format!(
            "synthetic {} (seed {seed}, {rate_hz} Hz)",
            MOTION_NAMES[motion as usize % 4]
        ),
    }
}

/// A synthetic set: `subjects` random subjects (seeds `seed + i`), each doing
/// `trials_per_motion` trials of each of the 4 motions. Subject ids are `syn{seed+i}`.
pub fn dataset(
    first_subject_seed: u64,
    subjects: u64,
    trials_per_motion: u32,
    rate_hz: f64,
) -> Vec<Trajectory> {
    let mut out = Vec::new();
    for s in first_subject_seed..first_subject_seed + subjects {
        let params = SubjectParams::sample(s);
        let id = format!("syn{s}");
        for motion in 0..MOTIONS {
            for k in 0..trials_per_motion {
                let trial = motion * 1000 + k;
                let seed = s.wrapping_mul(1_000_003) ^ u64::from(trial).wrapping_mul(7919);
                out.push(generate(motion, &params, &id, trial, seed, rate_hz));
            }
        }
    }
    out.sort_by_key(|t| t.motion);
    out
}

/// The paper-sized split: training = 30 trajectories per motion (6 subjects × 5 trials, subject
/// seeds 1–6), test = 20 trials per motion, 80 in all, by 4 held-out subjects (seeds 101–104).
pub fn paper_split(rate_hz: f64) -> (Vec<Trajectory>, Vec<Trajectory>) {
    (dataset(1, 6, 5, rate_hz), dataset(101, 4, 5, rate_hz))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_continuous_bounded_and_humanly_fast() {
        for seed in 0..6 {
            let subj = SubjectParams::sample(seed);
            for motion in 0..MOTIONS {
                let p = MotionPath::new(motion, &subj, 2, seed);
                assert!(
                    (4.0..20.0).contains(&p.duration()),
                    "duration {}",
                    p.duration()
                );
                let dt = 0.002;
                let mut vmax: f64 = 0.0;
                let mut far: f64 = 0.0;
                let mut prev = p.position(0.0);
                let mut t = dt;
                while t <= p.duration() {
                    let q = p.position(t);
                    vmax = vmax.max((q - prev).norm() / dt);
                    far = far.max((q - SHOULDER).norm());
                    for k in 0..3 {
                        assert!(
                            q[k] > ZONE.0[k] - 0.1 && q[k] < ZONE.1[k] + 0.1,
                            "{q:?} outside the shared zone"
                        );
                    }
                    prev = q;
                    t += dt;
                }
                assert!(vmax > 0.4 && vmax < 2.0, "peak speed {vmax} m/s");
                assert!(far < 0.8, "reach {far} m from the shoulder");
                assert!(
                    (p.position(0.0) - p.position(p.duration())).norm() < 0.1,
                    "returns near rest"
                );
            }
        }
    }

    #[test]
    fn deterministic_and_sampled_at_any_rate() {
        let s = SubjectParams::sample(3);
        let a = generate(2, &s, "x", 1, 42, 20.0);
        let b = generate(2, &s, "x", 1, 42, 20.0);
        assert_eq!(a, b);
        let c = generate(2, &s, "x", 1, 42, 125.0);
        assert!((c.samples[1].t - 0.008).abs() < 1e-12);
        assert!((c.samples.len() as f64 / a.samples.len() as f64 - 6.25).abs() < 0.1);
        let (train, test) = paper_split(20.0);
        assert_eq!(train.len(), 120);
        assert_eq!(test.len(), 80);
        for m in 0..MOTIONS {
            assert_eq!(train.iter().filter(|t| t.motion == m).count(), 30);
            assert_eq!(test.iter().filter(|t| t.motion == m).count(), 20);
        }
        assert!(
            train
                .iter()
                .all(|t| test.iter().all(|u| u.subject != t.subject))
        );
    }

    #[test]
    fn noise_matches_the_subject_sigma() {
        let mut s = SubjectParams::nominal();
        s.noise_std = 0.006;
        let p = MotionPath::new(1, &s, 2, 5);
        let smp = p.sample(20.0, 9);
        let n = smp.len() as f64 * 3.0;
        let var: f64 = smp
            .iter()
            .map(|x| (x.wrist - p.position(x.t)).norm_squared())
            .sum::<f64>()
            / n;
        assert!((var.sqrt() - 0.006).abs() < 0.001, "σ {}", var.sqrt());
    }
}
