//! A recorded human (a CSV trajectory or a human_assembly recording) as the ground truth of a
//! simulated trial, placed in the robot's frame.
//!
//! ## Placement transform
//! Recordings come in their sensor's frame. human_assembly is in the RealSense camera's optical
//! frame (x right in the image, y down, z along the view) with an undocumented camera pose; a
//! CSV may be in any frame. [`Placement`] maps a recording into `base_link` as
//! `p_base = R · p_rec + t`, where
//! - `R` is a fixed rotation chosen from what the recording's frame is:
//!   [`Placement::camera_facing_robot`] assumes the camera stands behind the robot looking
//!   across the table at the person (camera z → base +x, camera x → base −y, camera y → base
//!   −z); [`Placement::identity_rotation`] for data already in a z-up frame with x towards the
//!   robot's workspace;
//! - `t` is chosen so that the **mean** right-wrist position of the recording lands on an
//!   anchor, by default [`crate::data::synthetic::REST`] (the synthetic human's rest pose in the
//!   shared zone), so a recorded person works where the synthetic one does.
//!
//! The frame rate of human_assembly is not documented either; it is the loader's parameter
//! (default 20 Hz) and reports state it.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::HumanMotion;
use crate::data::Trajectory;

/// How a recording is placed into `base_link`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation from the recording's frame into `base_link`.
    pub rotation: Rotation3<f64>,
    /// Where the recording's mean wrist position is put, `base_link`, m.
    pub anchor: Vector3<f64>,
}

impl Placement {
    /// A camera optical frame (x right, y down, z forward) facing the robot across the table.
    pub fn camera_facing_robot() -> Self {
        // Columns: images of camera x, y, z in base coordinates.
        let m = Matrix3::new(
            0.0, 0.0, 1.0, //
            -1.0, 0.0, 0.0, //
            0.0, -1.0, 0.0,
        );
        Self {
            rotation: Rotation3::from_matrix_unchecked(m),
            anchor: crate::data::synthetic::REST,
        }
    }

    /// Keep the recording's axes; only translate it onto the anchor.
    pub fn identity_rotation() -> Self {
        Self {
            rotation: Rotation3::identity(),
            anchor: crate::data::synthetic::REST,
        }
    }
}

/// A recorded trajectory replayed as ground truth, linearly interpolated between samples.
#[derive(Debug, Clone)]
pub struct RecordedHuman {
    t: Vec<f64>,
    p: Vec<Vector3<f64>>,
    motion: u32,
}

impl RecordedHuman {
    /// Places `trajectory` with `placement`; time starts at 0 at its first sample.
    /// Returns `None` for a trajectory with fewer than two samples.
    pub fn new(trajectory: &Trajectory, placement: &Placement) -> Option<Self> {
        let s = &trajectory.samples;
        if s.len() < 2 {
            return None;
        }
        let mean = s.iter().map(|x| x.wrist).sum::<Vector3<f64>>() / s.len() as f64;
        let shift = placement.anchor - placement.rotation * mean;
        let t0 = s[0].t;
        Some(Self {
            t: s.iter().map(|x| x.t - t0).collect(),
            p: s.iter()
                .map(|x| placement.rotation * x.wrist + shift)
                .collect(),
            motion: trajectory.motion,
        })
    }
}

impl HumanMotion for RecordedHuman {
    fn wrist(&self, t: f64) -> Vector3<f64> {
        let i = self.t.partition_point(|&ti| ti <= t);
        if i == 0 {
            return self.p[0];
        }
        if i >= self.t.len() {
            return self.p[self.p.len() - 1];
        }
        let (ta, tb) = (self.t[i - 1], self.t[i]);
        let f = if tb > ta { (t - ta) / (tb - ta) } else { 0.0 };
        self.p[i - 1] + (self.p[i] - self.p[i - 1]) * f
    }

    fn action(&self, _t: f64) -> u32 {
        self.motion
    }

    fn duration(&self) -> f64 {
        self.t[self.t.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Sample;

    fn traj(points: &[(f64, [f64; 3])]) -> Trajectory {
        Trajectory {
            samples: points
                .iter()
                .map(|&(t, p)| Sample {
                    t,
                    wrist: Vector3::from(p),
                    action: 2,
                })
                .collect(),
            subject: "s".into(),
            trial: 0,
            motion: 2,
            source: "test".into(),
        }
    }

    #[test]
    fn mean_lands_on_the_anchor_and_camera_axes_map_as_documented() {
        let t = traj(&[(10.0, [0.0, 0.0, 1.0]), (10.5, [0.2, 0.0, 1.0])]);
        let pl = Placement::camera_facing_robot();
        let h = RecordedHuman::new(&t, &pl).unwrap();
        let mean = (h.wrist(0.0) + h.wrist(0.5)) / 2.0;
        assert!((mean - pl.anchor).norm() < 1e-12);
        // Moving right in the image (camera +x) is moving towards base −y.
        let d = h.wrist(0.5) - h.wrist(0.0);
        assert!((d - Vector3::new(0.0, -0.2, 0.0)).norm() < 1e-12);
        assert!((pl.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!((pl.rotation * Vector3::y() + Vector3::z()).norm() < 1e-12);
        assert!((pl.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        assert_eq!(h.action(0.2), 2);
        assert_eq!(h.duration(), 0.5);
    }

    #[test]
    fn interpolates_and_clamps() {
        let t = traj(&[(0.0, [0.0, 0.0, 0.0]), (1.0, [1.0, 0.0, 0.0])]);
        let mut pl = Placement::identity_rotation();
        pl.anchor = Vector3::new(0.5, 0.0, 0.0);
        let h = RecordedHuman::new(&t, &pl).unwrap();
        assert!((h.wrist(0.25).x - 0.25).abs() < 1e-12);
        assert_eq!(h.wrist(-1.0), h.wrist(0.0));
        assert_eq!(h.wrist(5.0), h.wrist(1.0));
        assert!(RecordedHuman::new(&traj(&[(0.0, [0.0; 3])]), &pl).is_none());
    }
}
