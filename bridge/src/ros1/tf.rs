//! Broadcasting TF the way tf2 listeners and rviz accept it (notes §13.1): moving frames on
//! `/tf` with strictly increasing stamps, every static frame together in one latched
//! `/tf_static` message (as tf2_ros' StaticTransformBroadcaster does, keyed by child frame),
//! frame ids without a leading slash, and never a transform tf2 would reject (self
//! transform, empty id, NaN, unnormalised quaternion) — those are dropped here and counted.
//!
//! The inputs are generic `(parent, child, pose)` triples, so the robot's forward kinematics
//! and the human frames are computed elsewhere.

use super::names::frame_id;
use super::node::{Node, NodeError};
use super::publisher::Publisher;
/// The geometry types of this API (nalgebra), re-exported so callers need no version match.
pub use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serocs_ros1_msgs::{Time, geometry_msgs, std_msgs, tf2_msgs::TFMessage};
use std::collections::BTreeMap;

/// One transform to broadcast: `parent` → `child` is `pose` (child frame expressed in parent).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTransform {
    /// Parent frame id.
    pub parent: String,
    /// Child frame id.
    pub child: String,
    /// Pose of the child in the parent.
    pub pose: Isometry3<f64>,
}

impl FrameTransform {
    /// A transform from names and a pose.
    pub fn new(parent: &str, child: &str, pose: Isometry3<f64>) -> Self {
        Self {
            parent: parent.into(),
            child: child.into(),
            pose,
        }
    }
}

/// The `TransformStamped` tf2 would accept for `t` at `stamp`, or `None` when tf2 would
/// reject it (self transform, empty frame id, non-finite value, bad quaternion).
pub fn transform_stamped(
    stamp: Time,
    t: &FrameTransform,
) -> Option<geometry_msgs::TransformStamped> {
    let parent = frame_id(&t.parent);
    let child = frame_id(&t.child);
    if parent.is_empty() || child.is_empty() || parent == child {
        return None;
    }
    let v = t.pose.translation.vector;
    let q = t.pose.rotation.coords;
    if !v.iter().chain(q.iter()).all(|x| x.is_finite()) || (q.norm_squared() - 1.0).abs() >= 0.01 {
        return None;
    }
    let q = q / q.norm();
    Some(geometry_msgs::TransformStamped {
        header: std_msgs::Header {
            seq: 0,
            stamp,
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        transform: geometry_msgs::Transform {
            translation: geometry_msgs::Vector3 {
                x: v.x,
                y: v.y,
                z: v.z,
            },
            rotation: geometry_msgs::Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    })
}

/// The next stamp after `last` that is at least `wanted`: tf2 drops a repeated
/// `(child, stamp)` (TF_REPEATED_DATA), so stamps on `/tf` must strictly increase.
pub fn advance_stamp(last: Option<Time>, wanted: Time) -> Time {
    match last {
        Some(last) if wanted <= last => {
            if last.nsec >= 999_999_999 {
                Time {
                    sec: last.sec + 1,
                    nsec: 0,
                }
            } else {
                Time {
                    sec: last.sec,
                    nsec: last.nsec + 1,
                }
            }
        }
        _ => wanted,
    }
}

/// Publishes `/tf` and the latched `/tf_static`.
#[derive(Debug)]
pub struct TfBroadcaster {
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    statics: BTreeMap<String, geometry_msgs::TransformStamped>,
    /// The last stamp sent for each child frame: tf2 needs them to increase per child, and
    /// frames of different origins (the robot at its state's time, the human at the tick's)
    /// must not push each other's stamps forward.
    last_stamps: BTreeMap<String, Time>,
    /// `header.seq` of the last `/tf` message (every transform in a message carries it).
    seq: u32,
    rejected: u64,
}

impl TfBroadcaster {
    /// Advertises `/tf` and latched `/tf_static` on `node`.
    pub fn new(node: &Node) -> Result<Self, NodeError> {
        Ok(Self {
            tf: node.advertise("/tf", false)?,
            tf_static: node.advertise("/tf_static", true)?,
            statics: BTreeMap::new(),
            last_stamps: BTreeMap::new(),
            seq: 0,
            rejected: 0,
        })
    }

    /// Adds or replaces static frames (keyed by child) and republishes the whole set as one
    /// latched message.
    pub fn send_static(&mut self, stamp: Time, transforms: &[FrameTransform]) {
        for t in transforms {
            match transform_stamped(stamp, t) {
                Some(ts) => {
                    self.statics.insert(ts.child_frame_id.clone(), ts);
                }
                None => self.rejected += 1,
            }
        }
        self.tf_static.publish(&TFMessage {
            transforms: self.statics.values().cloned().collect(),
        });
    }

    /// Publishes moving frames at `stamp` (for a child frame whose last stamp is not older,
    /// advanced just past it), with the next `header.seq`; returns the latest stamp used.
    pub fn send(&mut self, stamp: Time, transforms: &[FrameTransform]) -> Time {
        let msg = self.message(stamp, transforms);
        let latest = msg
            .transforms
            .iter()
            .map(|t| t.header.stamp)
            .max()
            .unwrap_or(stamp);
        if !msg.transforms.is_empty() {
            self.tf.publish(&msg);
        }
        latest
    }

    /// The `/tf` message [`send`](Self::send) publishes (and the stamps and seq it takes).
    fn message(&mut self, stamp: Time, transforms: &[FrameTransform]) -> TFMessage {
        let mut msg = TFMessage {
            transforms: Vec::with_capacity(transforms.len()),
        };
        for t in transforms {
            let last = self.last_stamps.get(frame_id(&t.child)).copied();
            match transform_stamped(advance_stamp(last, stamp), t) {
                Some(ts) => {
                    match self.last_stamps.get_mut(&ts.child_frame_id) {
                        Some(l) => *l = ts.header.stamp,
                        None => {
                            self.last_stamps
                                .insert(ts.child_frame_id.clone(), ts.header.stamp);
                        }
                    }
                    msg.transforms.push(ts);
                }
                None => self.rejected += 1,
            }
        }
        if !msg.transforms.is_empty() {
            self.seq = self.seq.wrapping_add(1);
            for ts in &mut msg.transforms {
                ts.header.seq = self.seq;
            }
        }
        msg
    }

    /// Transforms dropped because tf2 would have rejected them.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn rejects_what_tf2_rejects_and_strips_slashes() {
        let ok = FrameTransform::new("/world", "base_link", Isometry3::identity());
        let ts = transform_stamped(Time::default(), &ok).unwrap();
        assert_eq!(ts.header.frame_id, "world");
        assert_eq!(ts.transform.rotation.w, 1.0);
        assert!(
            transform_stamped(
                Time::default(),
                &FrameTransform::new("a", "/a", Isometry3::identity())
            )
            .is_none()
        );
        assert!(
            transform_stamped(
                Time::default(),
                &FrameTransform::new("", "a", Isometry3::identity())
            )
            .is_none()
        );
        let nan = Isometry3::from_parts(
            Translation3::new(f64::NAN, 0.0, 0.0),
            UnitQuaternion::identity(),
        );
        assert!(transform_stamped(Time::default(), &FrameTransform::new("a", "b", nan)).is_none());
    }

    #[test]
    fn rotation_matches_the_quaternion_convention() {
        // 90° about z: (x, y, z, w) = (0, 0, sin 45°, cos 45°).
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::z_axis(),
                std::f64::consts::FRAC_PI_2,
            ),
        );
        let ts = transform_stamped(Time::default(), &FrameTransform::new("a", "b", pose)).unwrap();
        let r = ts.transform.rotation;
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((r.z - h).abs() < 1e-12 && (r.w - h).abs() < 1e-12 && r.x == 0.0 && r.y == 0.0);
        assert_eq!(ts.transform.translation.y, 2.0);
    }

    #[test]
    fn stamps_strictly_increase() {
        let t = Time { sec: 5, nsec: 10 };
        assert_eq!(advance_stamp(None, t), t);
        assert_eq!(advance_stamp(Some(t), t), Time { sec: 5, nsec: 11 });
        assert_eq!(
            advance_stamp(
                Some(Time {
                    sec: 5,
                    nsec: 999_999_999
                }),
                t
            ),
            Time { sec: 6, nsec: 0 }
        );
        assert_eq!(
            advance_stamp(Some(t), Time { sec: 6, nsec: 0 }),
            Time { sec: 6, nsec: 0 }
        );
    }
}
