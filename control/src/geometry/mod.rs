//! Collision geometry and distances: robot link capsules, the tracked human (right-wrist sphere
//! plus a forearm capsule when the elbow is tracked), and static workcell boxes.
//!
//! Distances go through parry3d-f64 (converted at this boundary with glamx's nalgebra
//! conversion). Capsule pairs use parry's specialised segment–segment closest-point routine;
//! the generic convex-shape path (GJK) is about 15× slower for this case and is used only for
//! capsule–box pairs, which only the planner evaluates.

mod distance;

pub use distance::{Separation, capsule_box, capsule_capsule, segment_closest_params};

use nalgebra::Vector3;

use crate::params::{ParamErrors, Range};

/// A capsule: the set of points within `radius` of the segment `a`–`b` (m, in whatever frame
/// the caller uses, usually the robot root frame). `a == b` is a sphere.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Capsule {
    /// First end of the axis segment.
    pub a: Vector3<f64>,
    /// Second end of the axis segment.
    pub b: Vector3<f64>,
    /// Radius, m (≥ 0).
    pub radius: f64,
}

impl Capsule {
    /// A sphere of `radius` at `c`.
    pub fn sphere(c: Vector3<f64>, radius: f64) -> Self {
        Self { a: c, b: c, radius }
    }

    /// The point of the axis at parameter `t ∈ [0, 1]`.
    pub fn axis_point(&self, t: f64) -> Vector3<f64> {
        self.a + (self.b - self.a) * t
    }
}

/// Radii of the human body parts, m. Defaults: wrist sphere 0.08 m (a hand around the wrist),
/// forearm capsule 0.05 m. In a file: `radii = { wrist = 0.08, forearm = 0.05 }`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HumanRadii {
    /// Radius of the sphere around the tracked right wrist, m.
    pub wrist: f64,
    /// Radius of the forearm capsule (elbow–wrist), m.
    pub forearm: f64,
}

impl Default for HumanRadii {
    fn default() -> Self {
        Self {
            wrist: 0.08,
            forearm: 0.05,
        }
    }
}

impl HumanRadii {
    /// Checks the radii are finite and ≥ 0 (keys `wrist`, `forearm`).
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check("wrist", self.wrist, Range::NON_NEGATIVE);
        e.check("forearm", self.forearm, Range::NON_NEGATIVE);
        e.into_result()
    }
}

/// The tracked human: a sphere at the right wrist and, when the elbow is tracked, a forearm
/// capsule from elbow to wrist; with the velocities of both points (m/s) so the safety index can
/// use the relative velocity. The velocity of a point along the forearm is interpolated
/// linearly between elbow and wrist (exact for a rigid forearm translating, and first-order
/// otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanBody {
    /// Right wrist position, m.
    pub wrist: Vector3<f64>,
    /// Right wrist velocity, m/s.
    pub wrist_velocity: Vector3<f64>,
    /// Right elbow position when tracked, m.
    pub elbow: Option<Vector3<f64>>,
    /// Right elbow velocity (ignored without an elbow), m/s.
    pub elbow_velocity: Vector3<f64>,
    /// Body-part radii, m, already including any uncertainty margin.
    pub radii: HumanRadii,
}

/// One convex part of the human: which part, its capsule, and the velocities at its two ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanPart {
    /// The part's capsule (the wrist part is a sphere, `a == b`).
    pub capsule: Capsule,
    /// Velocity at `capsule.a`, m/s.
    pub velocity_a: Vector3<f64>,
    /// Velocity at `capsule.b`, m/s.
    pub velocity_b: Vector3<f64>,
}

impl HumanPart {
    /// Velocity of the point at axis parameter `t`.
    pub fn velocity_at(&self, t: f64) -> Vector3<f64> {
        self.velocity_a + (self.velocity_b - self.velocity_a) * t
    }
}

impl HumanBody {
    /// The convex parts: `[wrist sphere, forearm capsule]`, the second `None` without elbow.
    pub fn parts(&self) -> [Option<HumanPart>; 2] {
        let wrist = HumanPart {
            capsule: Capsule::sphere(self.wrist, self.radii.wrist),
            velocity_a: self.wrist_velocity,
            velocity_b: self.wrist_velocity,
        };
        let forearm = self.elbow.map(|e| HumanPart {
            capsule: Capsule {
                a: e,
                b: self.wrist,
                radius: self.radii.forearm,
            },
            velocity_a: self.elbow_velocity,
            velocity_b: self.wrist_velocity,
        });
        [Some(wrist), forearm]
    }
}

/// A static, axis-aligned box obstacle of the workcell (table, fixtures).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxObstacle {
    /// Name, for reports.
    pub name: String,
    /// Centre, m, robot root frame.
    pub center: Vector3<f64>,
    /// Full size along x, y, z, m (all > 0).
    pub size: Vector3<f64>,
    /// Bit `i` set: chain link `i`'s capsules are not checked against this box (a robot base
    /// bolted to the table touches it by design).
    pub ignore_links: u32,
}

impl BoxObstacle {
    /// A box with every link checked.
    pub fn new(name: &str, center: [f64; 3], size: [f64; 3]) -> Self {
        Self {
            name: name.to_string(),
            center: Vector3::from(center),
            size: Vector3::from(size),
            ignore_links: 0,
        }
    }

    /// Whether capsules of chain link `link` are checked against this box.
    pub fn checks_link(&self, link: usize) -> bool {
        link >= 32 || self.ignore_links & (1 << link) == 0
    }

    /// Checks the size is finite and positive.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.center.iter().all(|v| v.is_finite())
            && self.size.iter().all(|v| v.is_finite() && *v > 0.0))
        {
            return Err(format!(
                "box '{}' needs a finite centre and a positive size, got {:?} / {:?}",
                self.name, self.center, self.size
            ));
        }
        Ok(())
    }
}
