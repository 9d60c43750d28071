//! Distances and closest points through parry3d-f64.

use glamx::DVec3;
use nalgebra::Vector3;
use parry3d_f64::query::details::closest_points_segment_segment_with_locations_nD;
use parry3d_f64::shape::{Capsule as PCapsule, Cuboid, SegmentPointLocation};

use super::{BoxObstacle, Capsule};

/// The separation between two convex shapes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    /// Signed distance between the surfaces, m (negative when they overlap).
    pub distance: f64,
    /// Closest point on the first shape's axis (for a capsule, its segment), m.
    pub point_a: Vector3<f64>,
    /// Closest point on the second shape's axis (capsule) or surface (box), m.
    pub point_b: Vector3<f64>,
    /// Unit normal from the second shape to the first: moving the first shape along it
    /// increases the distance at rate 1.
    pub normal: Vector3<f64>,
    /// Axis parameter of `point_a` on the first capsule, in [0, 1].
    pub t_a: f64,
    /// Axis parameter of `point_b` on the second capsule, in [0, 1] (0 for a box).
    pub t_b: f64,
}

impl Separation {
    /// Closest point on the first shape's surface.
    pub fn surface_a(&self, radius_a: f64) -> Vector3<f64> {
        self.point_a - self.normal * radius_a
    }

    /// Closest point on the second shape's surface (for a capsule of `radius_b`).
    pub fn surface_b(&self, radius_b: f64) -> Vector3<f64> {
        self.point_b + self.normal * radius_b
    }
}

#[inline]
fn g(v: &Vector3<f64>) -> DVec3 {
    DVec3::from(*v)
}

#[inline]
fn n(v: DVec3) -> Vector3<f64> {
    Vector3::from(v)
}

fn loc_param(loc: SegmentPointLocation) -> f64 {
    match loc {
        SegmentPointLocation::OnVertex(0) => 0.0,
        SegmentPointLocation::OnVertex(_) => 1.0,
        SegmentPointLocation::OnEdge([_, s]) => s,
    }
}

/// Parameters `(s, t)` of the closest points of segments `a0–a1` and `b0–b1`, from parry's
/// specialised segment–segment routine (Ericson's clamped solution; degenerate segments are
/// points).
#[inline]
pub fn segment_closest_params(
    a0: &Vector3<f64>,
    a1: &Vector3<f64>,
    b0: &Vector3<f64>,
    b1: &Vector3<f64>,
) -> (f64, f64) {
    let (la, lb) =
        closest_points_segment_segment_with_locations_nD((&g(a0), &g(a1)), (&g(b0), &g(b1)));
    (loc_param(la), loc_param(lb))
}

/// A unit vector perpendicular-ish to the capsules' setting when the axes touch: the direction
/// between the capsule midpoints, else +z. Only used for exactly overlapping axes.
fn fallback_normal(c1: &Capsule, c2: &Capsule) -> Vector3<f64> {
    let d = (c1.a + c1.b - c2.a - c2.b) * 0.5;
    let len = d.norm();
    if len > 1e-12 { d / len } else { Vector3::z() }
}

/// Distance and closest points between two capsules (either may be a sphere).
#[inline]
pub fn capsule_capsule(c1: &Capsule, c2: &Capsule) -> Separation {
    let (s, t) = segment_closest_params(&c1.a, &c1.b, &c2.a, &c2.b);
    let pa = c1.axis_point(s);
    let pb = c2.axis_point(t);
    let diff = pa - pb;
    let axis_dist = diff.norm();
    let normal = if axis_dist > 1e-12 {
        diff / axis_dist
    } else {
        fallback_normal(c1, c2)
    };
    Separation {
        distance: axis_dist - c1.radius - c2.radius,
        point_a: pa,
        point_b: pb,
        normal,
        t_a: s,
        t_b: t,
    }
}

/// Signed distance and closest points between a capsule and a box, through parry's generic
/// convex contact query (GJK/EPA). Returns `None` only if parry reports no result.
pub fn capsule_box(c: &Capsule, b: &BoxObstacle) -> Option<Separation> {
    let cap = PCapsule::new(g(&c.a), g(&c.b), c.radius);
    let cuboid = Cuboid::new(g(&(b.size * 0.5)));
    let pos1 = parry3d_f64::math::Pose::IDENTITY;
    let pos2 = parry3d_f64::math::Pose::from_translation(g(&b.center));
    let contact = parry3d_f64::query::contact(&pos1, &cap, &pos2, &cuboid, 1.0e6).ok()??;
    let normal = -n(contact.normal1);
    let p1 = n(contact.point1);
    let axis_point = p1 + normal * c.radius;
    let seg = c.b - c.a;
    let len2 = seg.norm_squared();
    let t_a = if len2 > 1e-18 {
        ((axis_point - c.a).dot(&seg) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Some(Separation {
        distance: contact.dist,
        point_a: axis_point,
        point_b: n(contact.point2),
        normal,
        t_a,
        t_b: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Analytic oracle, independent of Ericson's clamping: the minimum over the interior
    /// stationary point (if inside the square) and the four point–segment projections of the
    /// end points.
    fn oracle_segment_distance(
        a0: Vector3<f64>,
        a1: Vector3<f64>,
        b0: Vector3<f64>,
        b1: Vector3<f64>,
    ) -> f64 {
        fn point_seg(p: Vector3<f64>, s0: Vector3<f64>, s1: Vector3<f64>) -> f64 {
            let d = s1 - s0;
            let l2 = d.norm_squared();
            let t = if l2 == 0.0 {
                0.0
            } else {
                ((p - s0).dot(&d) / l2).clamp(0.0, 1.0)
            };
            (p - (s0 + d * t)).norm()
        }
        let mut best = point_seg(a0, b0, b1)
            .min(point_seg(a1, b0, b1))
            .min(point_seg(b0, a0, a1))
            .min(point_seg(b1, a0, a1));
        let u = a1 - a0;
        let v = b1 - b0;
        let w = a0 - b0;
        let (a, b, c, d, e) = (u.dot(&u), u.dot(&v), v.dot(&v), u.dot(&w), v.dot(&w));
        let den = a * c - b * b;
        if den > 1e-12 {
            let s = (b * e - c * d) / den;
            let t = (a * e - b * d) / den;
            if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
                best = best.min((a0 + u * s - b0 - v * t).norm());
            }
        }
        best
    }

    fn v3() -> impl Strategy<Value = Vector3<f64>> {
        proptest::array::uniform3(-1.0f64..1.0).prop_map(Vector3::from)
    }

    proptest! {
        #[test]
        fn capsule_distance_matches_analytic_oracle(
            a0 in v3(), a1 in v3(), b0 in v3(), b1 in v3(),
            r1 in 0.0f64..0.2, r2 in 0.0f64..0.2,
        ) {
            let c1 = Capsule { a: a0, b: a1, radius: r1 };
            let c2 = Capsule { a: b0, b: b1, radius: r2 };
            let sep = capsule_capsule(&c1, &c2);
            let want = oracle_segment_distance(a0, a1, b0, b1) - r1 - r2;
            prop_assert!((sep.distance - want).abs() < 1e-9, "{} vs {}", sep.distance, want);
            // The reported points are on the axes and realise the distance.
            prop_assert!((sep.point_a - c1.axis_point(sep.t_a)).norm() < 1e-12);
            prop_assert!(((sep.point_a - sep.point_b).norm() - r1 - r2 - sep.distance).abs() < 1e-9);
        }

        #[test]
        fn sphere_is_a_degenerate_capsule(c in v3(), b0 in v3(), b1 in v3()) {
            let s = Capsule::sphere(c, 0.1);
            let cap = Capsule { a: b0, b: b1, radius: 0.05 };
            let sep = capsule_capsule(&cap, &s);
            let want = oracle_segment_distance(c, c, b0, b1) - 0.15;
            prop_assert!((sep.distance - want).abs() < 1e-9);
        }

        #[test]
        fn capsule_box_distance_matches_clamping_oracle(
            a0 in v3(), a1 in v3(), r in 0.01f64..0.1,
        ) {
            // Box [0.2,0.6]×[-0.1,0.3]×[-0.5,-0.3]; oracle: min over a dense sampling of the
            // segment of the point–box distance (exact clamping), minus the radius.
            let b = BoxObstacle::new("b", [0.4, 0.1, -0.4], [0.4, 0.4, 0.2]);
            let lo = b.center - b.size * 0.5;
            let hi = b.center + b.size * 0.5;
            let point_box = |p: Vector3<f64>| {
                let q = Vector3::new(p.x.clamp(lo.x, hi.x), p.y.clamp(lo.y, hi.y), p.z.clamp(lo.z, hi.z));
                (p - q).norm()
            };
            let mut oracle = f64::INFINITY;
            for i in 0..=4000 {
                let t = i as f64 / 4000.0;
                oracle = oracle.min(point_box(a0 + (a1 - a0) * t));
            }
            prop_assume!(oracle > 1e-3); // separated: penetration depth is tested below
            let c = Capsule { a: a0, b: a1, radius: r };
            let sep = capsule_box(&c, &b).unwrap();
            let want = oracle - r;
            prop_assert!((sep.distance - want).abs() < 2e-4, "{} vs {}", sep.distance, want);
            prop_assert!((sep.normal.norm() - 1.0).abs() < 1e-9);
            prop_assert!((point_box(sep.point_b)) < 1e-6, "point_b on the box");
        }
    }

    #[test]
    fn capsule_box_penetration_is_negative() {
        let b = BoxObstacle::new("table", [0.0, 0.0, -0.025], [2.0, 2.0, 0.05]);
        let c = Capsule {
            a: Vector3::new(0.0, 0.0, 0.02),
            b: Vector3::new(0.3, 0.0, 0.02),
            radius: 0.05,
        };
        let sep = capsule_box(&c, &b).unwrap();
        assert!((sep.distance + 0.03).abs() < 1e-6, "{}", sep.distance);
        assert!((sep.normal - Vector3::z()).norm() < 1e-6);
    }
}
