//! A bounded TF buffer (sans-IO): the lab's `/tf` and `/tf_static` transforms as a tree of
//! frames, and the lookup of the transform between two frames at a stamp, the way tf2's
//! `BufferCore` answers it (ros/geometry2 tf2/src/buffer_core.cpp, tf2/src/cache.cpp), so a
//! tracker publishing in its camera frame can be used in the cell's base frame.
//!
//! What it keeps, and why it is bounded: the buffer is fed by any node on the ROS graph, so a
//! broken or hostile publisher (a flood of frame names, a 1 kHz stream) must not grow memory
//! or slow the bridge thread without limit.
//!
//! * At most [`TfLimits::max_frames`] frame names (parents and children together; default
//!   [`MAX_FRAMES`]). A transform that would need more is rejected
//!   ([`RejectReason::TooManyFrames`]); frames already known keep working.
//! * Per dynamic frame (from `/tf`), the newest [`TfLimits::history`] transforms (default
//!   [`HISTORY`]), kept sorted by stamp; the oldest is dropped when a newer one arrives.
//! * Per static frame (from `/tf_static`), one transform valid at every time (tf2's static
//!   cache). The last publisher of a child wins, static or dynamic, as in tf2.
//! * Frame names up to [`TfLimits::max_name_len`] bytes (default [`MAX_NAME_LEN`]).
//!
//! What it refuses, with a typed [`InsertError`] counted by [`RejectReason`] and never a panic:
//! what tf2's `setTransform` refuses (empty frame id, a frame that is its own parent, NaN or
//! infinite values, a quaternion with `| |q|² − 1 | ≥ 0.01`, zero included), a transform that
//! would close a loop in the tree (tf2 finds those only at lookup time; here the tree stays a
//! forest by construction), a repeated `(child, stamp)` (tf2's TF_REPEATED_DATA), and a
//! transform older than a full history.
//!
//! Lookup ([`TfBuffer::lookup`]): the transform is composed through the tree from both frames
//! up to their nearest common ancestor, so a point's frame may be below, above or beside the
//! target. Each dynamic link is evaluated at the stamp: translation interpolated linearly and
//! rotation by slerp between the two neighbouring transforms; a stamp outside a link's
//! history by at most [`TfLimits::tolerance_ns`] (default [`TOLERANCE`]) takes the nearest
//! end (no extrapolation), further out there is no transform ([`LookupError::Extrapolation`]).
//! Stamp zero means "the latest time every link of the chain has data for", as in tf2.
//! A parent change of a dynamic frame starts its history afresh (tf2 keeps the parent per
//! entry; serocs asks only for recent times, so the old parent's entries would not be asked
//! for).

use super::names::frame_id;
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serocs_ros1_msgs::{Time, geometry_msgs::TransformStamped, tf2_msgs::TFMessage};
use std::collections::{HashMap, VecDeque};
use std::time::Duration;

/// Default most frame names held (parents and children together).
pub const MAX_FRAMES: usize = 256;
/// Default transforms kept per dynamic frame (2.56 s of a 100 Hz `/tf`).
pub const HISTORY: usize = 256;
/// Default longest frame name, bytes.
pub const MAX_NAME_LEN: usize = 256;
/// Default how far outside a dynamic frame's history a stamp may be and still take the
/// nearest transform: long enough for a sample that arrives just before the `/tf` message of
/// its instant, short enough that a moving camera frame is not held for long.
pub const TOLERANCE: Duration = Duration::from_millis(50);
/// tf2's quaternion check: `| |q|² − 1 |` must stay below this (TF_DENORMALIZED_QUATERNION).
pub const QUATERNION_TOLERANCE: f64 = 0.01;

/// The bounds of a [`TfBuffer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TfLimits {
    /// Most frame names held.
    pub max_frames: usize,
    /// Transforms kept per dynamic frame (at least 1).
    pub history: usize,
    /// Longest frame name, bytes.
    pub max_name_len: usize,
    /// How far outside a dynamic frame's history a stamp may be, ns.
    pub tolerance_ns: u64,
}

impl Default for TfLimits {
    fn default() -> Self {
        Self {
            max_frames: MAX_FRAMES,
            history: HISTORY,
            max_name_len: MAX_NAME_LEN,
            tolerance_ns: TOLERANCE.as_nanos() as u64,
        }
    }
}

/// Why a transform was not stored (the counter index of [`TfStats::rejected`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectReason {
    /// The parent or child frame id is empty.
    EmptyFrameId,
    /// The child is its own parent.
    SelfTransform,
    /// A translation or rotation value is NaN or infinite.
    NonFinite,
    /// The quaternion is not of unit length (tf2's tolerance), zero included.
    Denormalized,
    /// A frame name is longer than [`TfLimits::max_name_len`].
    NameTooLong,
    /// Storing it would need more than [`TfLimits::max_frames`] frames.
    TooManyFrames,
    /// The child is an ancestor of the parent: it would close a loop.
    Loop,
    /// The child already has a transform at this stamp.
    Repeated,
    /// Older than every transform of a full history.
    OutOfHistory,
}

impl RejectReason {
    /// Number of reasons.
    pub const COUNT: usize = 9;
    /// Every reason, in counter order.
    pub const ALL: [RejectReason; Self::COUNT] = [
        Self::EmptyFrameId,
        Self::SelfTransform,
        Self::NonFinite,
        Self::Denormalized,
        Self::NameTooLong,
        Self::TooManyFrames,
        Self::Loop,
        Self::Repeated,
        Self::OutOfHistory,
    ];

    /// The counter index.
    pub fn index(self) -> usize {
        self as usize
    }

    /// A snake_case name for logs and diagnostics.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::EmptyFrameId => "empty_frame_id",
            Self::SelfTransform => "self_transform",
            Self::NonFinite => "non_finite",
            Self::Denormalized => "denormalized_quaternion",
            Self::NameTooLong => "name_too_long",
            Self::TooManyFrames => "too_many_frames",
            Self::Loop => "loop",
            Self::Repeated => "repeated_stamp",
            Self::OutOfHistory => "out_of_history",
        }
    }
}

/// Why a transform was not stored. Frame names in the error are the (bounded) names as
/// received, without a leading slash.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InsertError {
    /// The parent or child frame id is empty.
    #[error("transform with an empty frame id (parent `{parent}`, child `{child}`)")]
    EmptyFrameId {
        /// Parent frame id.
        parent: String,
        /// Child frame id.
        child: String,
    },
    /// The child is its own parent.
    #[error("frame `{frame}` is its own parent")]
    SelfTransform {
        /// The frame.
        frame: String,
    },
    /// A value is NaN or infinite.
    #[error("transform `{parent}` → `{child}` has a NaN or infinite value")]
    NonFinite {
        /// Parent frame id.
        parent: String,
        /// Child frame id.
        child: String,
    },
    /// The quaternion is not of unit length.
    #[error("transform `{parent}` → `{child}`: quaternion |q|² = {norm_squared}, not 1 ± 0.01")]
    Denormalized {
        /// Parent frame id.
        parent: String,
        /// Child frame id.
        child: String,
        /// `|q|²` as received.
        norm_squared: f64,
    },
    /// A frame name is too long (the name is not kept: it is the hostile part).
    #[error("frame name of {len} bytes exceeds the {max}-byte limit")]
    NameTooLong {
        /// Its length, bytes.
        len: usize,
        /// The limit, bytes.
        max: usize,
    },
    /// The frame table is full.
    #[error("transform `{parent}` → `{child}` needs a new frame, but {max} frames are held")]
    TooManyFrames {
        /// Parent frame id.
        parent: String,
        /// Child frame id.
        child: String,
        /// The limit.
        max: usize,
    },
    /// The child is an ancestor of the parent.
    #[error("transform `{parent}` → `{child}` would close a loop: `{child}` is above `{parent}`")]
    Loop {
        /// Parent frame id.
        parent: String,
        /// Child frame id.
        child: String,
    },
    /// A transform of the child at this stamp is already held.
    #[error("frame `{child}` already has a transform at {stamp_ns} ns")]
    Repeated {
        /// Child frame id.
        child: String,
        /// The stamp, ns.
        stamp_ns: u64,
    },
    /// Older than every transform of a full history.
    #[error("transform of `{child}` at {stamp_ns} ns is older than its full history")]
    OutOfHistory {
        /// Child frame id.
        child: String,
        /// The stamp, ns.
        stamp_ns: u64,
    },
}

impl InsertError {
    /// The counter this error is counted under.
    pub fn reason(&self) -> RejectReason {
        match self {
            Self::EmptyFrameId { .. } => RejectReason::EmptyFrameId,
            Self::SelfTransform { .. } => RejectReason::SelfTransform,
            Self::NonFinite { .. } => RejectReason::NonFinite,
            Self::Denormalized { .. } => RejectReason::Denormalized,
            Self::NameTooLong { .. } => RejectReason::NameTooLong,
            Self::TooManyFrames { .. } => RejectReason::TooManyFrames,
            Self::Loop { .. } => RejectReason::Loop,
            Self::Repeated { .. } => RejectReason::Repeated,
            Self::OutOfHistory { .. } => RejectReason::OutOfHistory,
        }
    }
}

/// Why there is no transform between two frames.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LookupError {
    /// No transform names this frame.
    #[error("frame `{frame}` is not in the TF tree")]
    UnknownFrame {
        /// The frame.
        frame: String,
    },
    /// Both frames are known, in different trees.
    #[error("frames `{source_frame}` and `{target}` are not connected in the TF tree")]
    NotConnected {
        /// The point's frame.
        source_frame: String,
        /// The wanted frame.
        target: String,
    },
    /// A dynamic link on the way has no transform near the stamp.
    #[error(
        "no transform of `{frame}` at {stamp_ns} ns: its history spans {oldest_ns}..={newest_ns} ns (± tolerance)"
    )]
    Extrapolation {
        /// The child frame of the link.
        frame: String,
        /// The stamp asked for, ns.
        stamp_ns: u64,
        /// Its oldest transform, ns.
        oldest_ns: u64,
        /// Its newest transform, ns.
        newest_ns: u64,
    },
}

/// Counters of a [`TfBuffer`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TfStats {
    /// Transforms stored since start.
    pub stored: u64,
    /// Transforms refused since start, by [`RejectReason::index`].
    pub rejected: [u64; RejectReason::COUNT],
    /// Frame names held now.
    pub frames: usize,
}

impl TfStats {
    /// Transforms refused since start, every reason.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// Transforms refused for `reason`.
    pub fn rejected_for(&self, reason: RejectReason) -> u64 {
        self.rejected[reason.index()]
    }
}

/// A ROS time as nanoseconds since the epoch (a hostile `nsec` ≥ 1e9 cannot overflow).
pub fn stamp_ns(t: Time) -> u64 {
    u64::from(t.sec) * 1_000_000_000 + u64::from(t.nsec)
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    stamp: u64,
    pose: Isometry3<f64>,
}

#[derive(Debug, Clone)]
enum Link {
    /// A frame only ever named as a parent.
    Root,
    Static(Isometry3<f64>),
    /// Sorted by stamp, oldest first, never empty.
    Dynamic(VecDeque<Sample>),
}

#[derive(Debug, Clone)]
struct Frame {
    name: String,
    parent: Option<usize>,
    link: Link,
}

/// The lab's transforms, bounded ([module docs](self)).
#[derive(Debug, Clone)]
pub struct TfBuffer {
    limits: TfLimits,
    index: HashMap<String, usize>,
    frames: Vec<Frame>,
    stats: TfStats,
}

impl Default for TfBuffer {
    fn default() -> Self {
        Self::new(TfLimits::default())
    }
}

impl TfBuffer {
    /// An empty buffer with these bounds (a history of 0 is taken as 1).
    pub fn new(limits: TfLimits) -> Self {
        Self {
            limits: TfLimits {
                history: limits.history.max(1),
                ..limits
            },
            index: HashMap::new(),
            frames: Vec::new(),
            stats: TfStats::default(),
        }
    }

    /// The bounds.
    pub fn limits(&self) -> TfLimits {
        self.limits
    }

    /// Counters.
    pub fn stats(&self) -> TfStats {
        TfStats {
            frames: self.frames.len(),
            ..self.stats
        }
    }

    /// Whether a frame of this name is held.
    pub fn has_frame(&self, frame: &str) -> bool {
        self.index.contains_key(frame_id(frame))
    }

    /// Stores every transform of a `/tf` (`is_static = false`) or `/tf_static` message;
    /// returns the errors of the ones refused (each counted).
    pub fn insert_message(&mut self, msg: &TFMessage, is_static: bool) -> Vec<InsertError> {
        msg.transforms
            .iter()
            .filter_map(|t| self.insert(t, is_static).err())
            .collect()
    }

    /// Stores one transform (`header.frame_id` is the parent, `child_frame_id` the child),
    /// or refuses it with a counted error.
    pub fn insert(&mut self, t: &TransformStamped, is_static: bool) -> Result<(), InsertError> {
        let result = self.try_insert(t, is_static);
        match &result {
            Ok(()) => self.stats.stored += 1,
            Err(e) => self.stats.rejected[e.reason().index()] += 1,
        }
        result
    }

    fn try_insert(&mut self, t: &TransformStamped, is_static: bool) -> Result<(), InsertError> {
        let max = self.limits.max_name_len;
        let (parent, child) = (frame_id(&t.header.frame_id), frame_id(&t.child_frame_id));
        for name in [parent, child] {
            if name.len() > max {
                return Err(InsertError::NameTooLong {
                    len: name.len(),
                    max,
                });
            }
        }
        let names = || (parent.to_string(), child.to_string());
        if parent.is_empty() || child.is_empty() {
            let (parent, child) = names();
            return Err(InsertError::EmptyFrameId { parent, child });
        }
        if parent == child {
            return Err(InsertError::SelfTransform {
                frame: child.to_string(),
            });
        }
        let (v, q) = (&t.transform.translation, &t.transform.rotation);
        if ![v.x, v.y, v.z, q.x, q.y, q.z, q.w]
            .iter()
            .all(|x| x.is_finite())
        {
            let (parent, child) = names();
            return Err(InsertError::NonFinite { parent, child });
        }
        let q = Quaternion::new(q.w, q.x, q.y, q.z);
        let norm_squared = q.norm_squared();
        if (norm_squared - 1.0).abs() >= QUATERNION_TOLERANCE {
            let (parent, child) = names();
            return Err(InsertError::Denormalized {
                parent,
                child,
                norm_squared,
            });
        }
        let pose = Isometry3::from_parts(
            Translation3::new(v.x, v.y, v.z),
            UnitQuaternion::from_quaternion(q),
        );
        let needed = usize::from(!self.index.contains_key(parent))
            + usize::from(!self.index.contains_key(child));
        if self.frames.len() + needed > self.limits.max_frames {
            let (parent, child) = names();
            return Err(InsertError::TooManyFrames {
                parent,
                child,
                max: self.limits.max_frames,
            });
        }
        if let (Some(&c), Some(&p)) = (self.index.get(child), self.index.get(parent))
            && self.is_ancestor(c, p)
        {
            let (parent, child) = names();
            return Err(InsertError::Loop { parent, child });
        }
        let p = self.intern(parent);
        let c = self.intern(child);
        let stamp = stamp_ns(t.header.stamp);
        let history = self.limits.history;
        let frame = &mut self.frames[c];
        let same_parent = frame.parent == Some(p);
        frame.parent = Some(p);
        match (&mut frame.link, is_static) {
            (link, true) => *link = Link::Static(pose),
            (Link::Dynamic(samples), false) if same_parent => {
                let at = match samples.binary_search_by_key(&stamp, |s| s.stamp) {
                    Ok(_) => {
                        return Err(InsertError::Repeated {
                            child: child.to_string(),
                            stamp_ns: stamp,
                        });
                    }
                    Err(at) => at,
                };
                if samples.len() >= history {
                    if at == 0 {
                        return Err(InsertError::OutOfHistory {
                            child: child.to_string(),
                            stamp_ns: stamp,
                        });
                    }
                    samples.pop_front();
                    samples.insert(at - 1, Sample { stamp, pose });
                } else {
                    samples.insert(at, Sample { stamp, pose });
                }
            }
            (link, false) => {
                let mut samples = VecDeque::with_capacity(history.min(16));
                samples.push_back(Sample { stamp, pose });
                *link = Link::Dynamic(samples);
            }
        }
        Ok(())
    }

    /// Whether `a` is `b` or one of its ancestors (bounded walk: the tree is acyclic, and
    /// the walk stops after as many steps as there are frames anyway).
    fn is_ancestor(&self, a: usize, b: usize) -> bool {
        let mut f = Some(b);
        for _ in 0..=self.frames.len() {
            match f {
                Some(i) if i == a => return true,
                Some(i) => f = self.frames[i].parent,
                None => return false,
            }
        }
        true
    }

    fn intern(&mut self, name: &str) -> usize {
        if let Some(&i) = self.index.get(name) {
            return i;
        }
        let i = self.frames.len();
        self.frames.push(Frame {
            name: name.to_string(),
            parent: None,
            link: Link::Root,
        });
        self.index.insert(name.to_string(), i);
        i
    }

    fn find(&self, frame: &str) -> Result<usize, LookupError> {
        let frame = frame_id(frame);
        self.index
            .get(frame)
            .copied()
            .ok_or_else(|| LookupError::UnknownFrame {
                frame: frame.to_string(),
            })
    }

    /// `frame` and its ancestors up to the root, nearest first.
    fn path(&self, frame: usize) -> Vec<usize> {
        let mut path = vec![frame];
        let mut f = self.frames[frame].parent;
        while let Some(i) = f {
            if path.len() > self.frames.len() {
                break;
            }
            path.push(i);
            f = self.frames[i].parent;
        }
        path
    }

    /// The transform taking coordinates in `source` to coordinates in `target` at
    /// `stamp_ns` (0: the latest time the whole chain has data for): the pose of `source`
    /// in `target`, so `p_target = T · p_source`.
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        stamp_ns: u64,
    ) -> Result<Isometry3<f64>, LookupError> {
        if frame_id(target) == frame_id(source) {
            return Ok(Isometry3::identity());
        }
        let (t, s) = (self.find(target)?, self.find(source)?);
        let (from_source, from_target) = (self.path(s), self.path(t));
        let Some((up_t, ancestor)) = from_target
            .iter()
            .enumerate()
            .find(|(_, f)| from_source.contains(f))
        else {
            return Err(LookupError::NotConnected {
                source_frame: frame_id(source).to_string(),
                target: frame_id(target).to_string(),
            });
        };
        let up_s = from_source
            .iter()
            .position(|f| f == ancestor)
            .unwrap_or(from_source.len());
        let links = from_source[..up_s].iter().chain(&from_target[..up_t]);
        let stamp = if stamp_ns == 0 {
            links
                .clone()
                .filter_map(|&f| match &self.frames[f].link {
                    Link::Dynamic(d) => d.back().map(|s| s.stamp),
                    _ => None,
                })
                .min()
                .unwrap_or(0)
        } else {
            stamp_ns
        };
        let compose = |chain: &[usize]| -> Result<Isometry3<f64>, LookupError> {
            let mut acc = Isometry3::identity();
            for &f in chain {
                acc = self.link_at(f, stamp)? * acc;
            }
            Ok(acc)
        };
        let ancestor_source = compose(&from_source[..up_s])?;
        let ancestor_target = compose(&from_target[..up_t])?;
        Ok(ancestor_target.inverse() * ancestor_source)
    }

    /// [`lookup`](Self::lookup) applied to a point: `p` in `source` expressed in `target`.
    pub fn transform_point(
        &self,
        target: &str,
        source: &str,
        stamp: Time,
        p: &Vector3<f64>,
    ) -> Result<Vector3<f64>, LookupError> {
        let t = self.lookup(target, source, stamp_ns(stamp))?;
        Ok(t.transform_point(&Point3::from(*p)).coords)
    }

    /// The pose of frame `f` in its parent at `stamp`.
    fn link_at(&self, f: usize, stamp: u64) -> Result<Isometry3<f64>, LookupError> {
        let frame = &self.frames[f];
        let samples = match &frame.link {
            Link::Root => return Ok(Isometry3::identity()),
            Link::Static(pose) => return Ok(*pose),
            Link::Dynamic(samples) => samples,
        };
        let (Some(first), Some(last)) = (samples.front(), samples.back()) else {
            return Ok(Isometry3::identity());
        };
        let tol = self.limits.tolerance_ns;
        if stamp <= first.stamp {
            if first.stamp - stamp <= tol {
                return Ok(first.pose);
            }
        } else if stamp >= last.stamp {
            if stamp - last.stamp <= tol {
                return Ok(last.pose);
            }
        } else {
            let after = samples.partition_point(|s| s.stamp <= stamp);
            let (a, b) = (&samples[after - 1], &samples[after]);
            let r = (stamp - a.stamp) as f64 / (b.stamp - a.stamp) as f64;
            return Ok(interpolate(&a.pose, &b.pose, r));
        }
        Err(LookupError::Extrapolation {
            frame: frame.name.clone(),
            stamp_ns: stamp,
            oldest_ns: first.stamp,
            newest_ns: last.stamp,
        })
    }
}

/// The pose a fraction `r` ∈ [0, 1] of the way from `a` to `b`: translation linear, rotation
/// by slerp along the shorter arc. Never panics (nalgebra's `slerp` does for opposite
/// quaternions); nearly equal rotations are interpolated linearly and renormalised.
pub fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, r: f64) -> Isometry3<f64> {
    let r = if r.is_finite() {
        r.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let translation = a.translation.vector.lerp(&b.translation.vector, r);
    let qa = a.rotation.coords;
    let mut qb = b.rotation.coords;
    let mut dot = qa.dot(&qb);
    if dot < 0.0 {
        qb = -qb;
        dot = -dot;
    }
    let q = if dot > 0.9995 {
        qa.lerp(&qb, r)
    } else {
        let theta = dot.min(1.0).acos();
        let s = theta.sin();
        qa * (((1.0 - r) * theta).sin() / s) + qb * ((r * theta).sin() / s)
    };
    let rotation = UnitQuaternion::try_new(Quaternion::from(q), 1e-12).unwrap_or(a.rotation);
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use serocs_ros1_msgs::{geometry_msgs, std_msgs};

    fn ts(parent: &str, child: &str, sec: f64, pose: &Isometry3<f64>) -> TransformStamped {
        let (v, q) = (pose.translation.vector, pose.rotation.coords);
        raw(
            parent,
            child,
            sec,
            [v.x, v.y, v.z],
            [q[0], q[1], q[2], q[3]],
        )
    }

    fn raw(parent: &str, child: &str, sec: f64, v: [f64; 3], q: [f64; 4]) -> TransformStamped {
        TransformStamped {
            header: std_msgs::Header {
                seq: 0,
                stamp: Time::from_secs_f64(sec),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: geometry_msgs::Transform {
                translation: geometry_msgs::Vector3 {
                    x: v[0],
                    y: v[1],
                    z: v[2],
                },
                rotation: geometry_msgs::Quaternion {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                    w: q[3],
                },
            },
        }
    }

    fn pose(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    fn close(a: &Isometry3<f64>, b: &Isometry3<f64>, eps: f64) -> bool {
        (a.translation.vector - b.translation.vector).norm() < eps
            && a.rotation.angle_to(&b.rotation) < eps
    }

    fn secs(s: f64) -> u64 {
        stamp_ns(Time::from_secs_f64(s))
    }

    #[test]
    fn a_camera_point_reaches_the_base_frame_through_a_static_chain() {
        let mut b = TfBuffer::default();
        // base_link → camera_mount (static) → camera_link (static), rotated 90° about z.
        let mount = pose(1.0, 0.0, 0.5, 0.0, 0.0, 0.0);
        let cam = pose(0.0, 0.2, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2);
        b.insert(&ts("/base_link", "camera_mount", 1.0, &mount), true)
            .unwrap();
        b.insert(&ts("camera_mount", "camera_link", 1.0, &cam), true)
            .unwrap();
        // (1, 0, 0) in the camera is (0, 1, 0) in the mount, offset by (1, 0.2, 0.5).
        let p = b
            .transform_point(
                "base_link",
                "/camera_link",
                Time::from_secs_f64(500.0),
                &Vector3::new(1.0, 0.0, 0.0),
            )
            .unwrap();
        assert!((p - Vector3::new(1.0, 1.2, 0.5)).norm() < 1e-12, "{p}");
        // And back.
        let q = b
            .transform_point("camera_link", "base_link", Time::default(), &p)
            .unwrap();
        assert!((q - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{q}");
        assert_eq!(b.stats().frames, 3);
        assert_eq!(b.stats().stored, 2);
    }

    #[test]
    fn dynamic_links_interpolate_and_refuse_to_extrapolate() {
        let mut b = TfBuffer::default();
        let a = pose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let c = pose(2.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        b.insert(&ts("world", "cam", 10.0, &a), false).unwrap();
        b.insert(&ts("world", "cam", 11.0, &c), false).unwrap();
        let mid = b.lookup("world", "cam", secs(10.5)).unwrap();
        assert!((mid.translation.x - 1.0).abs() < 1e-9);
        assert!((mid.rotation.angle() - 0.5).abs() < 1e-9);
        // Stamp zero: the newest.
        assert!(close(&b.lookup("world", "cam", 0).unwrap(), &c, 1e-12));
        // Within the tolerance outside the history: the nearest end.
        assert!(close(
            &b.lookup("world", "cam", secs(11.04)).unwrap(),
            &c,
            1e-12
        ));
        assert!(close(
            &b.lookup("world", "cam", secs(9.96)).unwrap(),
            &a,
            1e-12
        ));
        // Beyond it: no transform, naming the frame.
        match b.lookup("world", "cam", secs(11.2)) {
            Err(LookupError::Extrapolation { frame, .. }) => assert_eq!(frame, "cam"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            b.lookup("world", "cam", secs(9.0)),
            Err(LookupError::Extrapolation { .. })
        ));
    }

    #[test]
    fn latest_common_time_of_a_chain() {
        let mut b = TfBuffer::default();
        for k in 0..=10 {
            let t = 100.0 + f64::from(k) * 0.1;
            b.insert(
                &ts("world", "a", t, &pose(t - 100.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
                false,
            )
            .unwrap();
            if k <= 5 {
                b.insert(
                    &ts("a", "b", t, &pose(0.0, t - 100.0, 0.0, 0.0, 0.0, 0.0)),
                    false,
                )
                .unwrap();
            }
        }
        // b's newest is 100.5: the chain is evaluated there, not at a's newest (101.0).
        let t = b.lookup("world", "b", 0).unwrap();
        assert!((t.translation.vector - Vector3::new(0.5, 0.5, 0.0)).norm() < 1e-6);
    }

    #[test]
    fn hostile_transforms_are_refused_and_counted() {
        let mut b = TfBuffer::new(TfLimits {
            max_frames: 4,
            history: 2,
            max_name_len: 8,
            ..TfLimits::default()
        });
        let id = [0.0, 0.0, 0.0, 1.0];
        let z = [0.0; 3];
        let cases: [(TransformStamped, RejectReason); 7] = [
            (raw("", "a", 1.0, z, id), RejectReason::EmptyFrameId),
            (raw("a", "/a", 1.0, z, id), RejectReason::SelfTransform),
            (
                raw("w", "a", 1.0, [f64::NAN, 0.0, 0.0], id),
                RejectReason::NonFinite,
            ),
            (
                raw("w", "a", 1.0, z, [0.0, 0.0, 0.0, f64::INFINITY]),
                RejectReason::NonFinite,
            ),
            (raw("w", "a", 1.0, z, [0.0; 4]), RejectReason::Denormalized),
            (
                raw("w", "a", 1.0, z, [0.0, 0.0, 0.0, 1.2]),
                RejectReason::Denormalized,
            ),
            (
                raw("w", "averylongname", 1.0, z, id),
                RejectReason::NameTooLong,
            ),
        ];
        for (t, reason) in &cases {
            let e = b.insert(t, false).unwrap_err();
            assert_eq!(e.reason(), *reason, "{e}");
        }
        // Slightly off unit (within tf2's tolerance) is accepted and normalised.
        b.insert(&raw("w", "a", 1.0, z, [0.0, 0.0, 0.0, 1.004]), false)
            .unwrap();
        assert!((b.lookup("w", "a", 0).unwrap().rotation.norm() - 1.0).abs() < 1e-12);
        // A loop: w → a → b, then b → w.
        b.insert(&raw("a", "b", 1.0, z, id), true).unwrap();
        let e = b.insert(&raw("b", "w", 1.0, z, id), true).unwrap_err();
        assert_eq!(e.reason(), RejectReason::Loop);
        // Repeated stamp, then a full history refusing an older one.
        let e = b
            .insert(&raw("w", "a", 1.0, [1.0, 0.0, 0.0], id), false)
            .unwrap_err();
        assert_eq!(e.reason(), RejectReason::Repeated);
        b.insert(&raw("w", "a", 2.0, z, id), false).unwrap();
        let e = b.insert(&raw("w", "a", 0.5, z, id), false).unwrap_err();
        assert_eq!(e.reason(), RejectReason::OutOfHistory);
        // A newer one drops the oldest; an in-between one is kept sorted.
        b.insert(&raw("w", "a", 3.0, z, id), false).unwrap();
        b.insert(&raw("w", "a", 2.5, z, id), false).unwrap();
        assert!(matches!(
            b.lookup("w", "a", secs(1.9)),
            Err(LookupError::Extrapolation { oldest_ns, newest_ns, .. })
                if oldest_ns == secs(2.5) && newest_ns == secs(3.0)
        ));
        // The frame table is full at 4 (w, a, b, c); a fifth name is refused, known ones work.
        b.insert(&raw("b", "c", 1.0, z, id), true).unwrap();
        let e = b.insert(&raw("c", "d", 1.0, z, id), true).unwrap_err();
        assert_eq!(e.reason(), RejectReason::TooManyFrames);
        assert!(b.lookup("c", "w", 0).is_ok());
        let s = b.stats();
        assert_eq!(s.frames, 4);
        assert_eq!(s.rejected_for(RejectReason::NonFinite), 2);
        assert_eq!(s.rejected_for(RejectReason::Denormalized), 2);
        assert_eq!(s.rejected_total(), 11);
        assert_eq!(s.stored, 6);
    }

    #[test]
    fn unknown_and_unconnected_frames_are_errors() {
        let mut b = TfBuffer::default();
        let id = Isometry3::identity();
        b.insert(&ts("world", "a", 1.0, &id), true).unwrap();
        b.insert(&ts("other", "b", 1.0, &id), true).unwrap();
        assert!(matches!(
            b.lookup("world", "camera_link", 0),
            Err(LookupError::UnknownFrame { frame }) if frame == "camera_link"
        ));
        assert!(matches!(
            b.lookup("a", "b", 0),
            Err(LookupError::NotConnected { .. })
        ));
        assert_eq!(b.lookup("x", "/x", 0).unwrap(), id);
    }

    #[test]
    fn a_frame_switching_from_static_to_dynamic_and_parent() {
        let mut b = TfBuffer::default();
        let one = pose(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let two = pose(2.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        b.insert(&ts("w", "cam", 1.0, &one), true).unwrap();
        b.insert(&ts("w", "cam", 5.0, &two), false).unwrap();
        assert!(close(
            &b.lookup("w", "cam", secs(5.0)).unwrap(),
            &two,
            1e-12
        ));
        // Re-parented: history starts afresh under the new parent.
        b.insert(&ts("w", "v", 1.0, &one), true).unwrap();
        b.insert(&ts("v", "cam", 6.0, &one), false).unwrap();
        assert!(matches!(
            b.lookup("w", "cam", secs(5.0)),
            Err(LookupError::Extrapolation { .. })
        ));
        assert!(close(
            &b.lookup("w", "cam", secs(6.0)).unwrap(),
            &two,
            1e-12
        ));
    }

    #[test]
    fn opposite_quaternions_interpolate_without_panicking() {
        let a = Isometry3::identity();
        let b = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::new_unchecked(Quaternion::new(-1.0, 0.0, 0.0, 0.0)),
        );
        // The same rotation written with the opposite sign: no motion in between.
        assert!(interpolate(&a, &b, 0.5).rotation.angle() < 1e-12);
        let half_turn = pose(0.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::PI);
        let m = interpolate(&a, &half_turn, 0.5);
        assert!((m.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert_eq!(interpolate(&a, &half_turn, f64::NAN), a);
    }

    fn any_pose() -> impl Strategy<Value = Isometry3<f64>> {
        (
            prop::array::uniform3(-5.0..5.0f64),
            prop::array::uniform3(-4.0..4.0f64),
        )
            .prop_map(|(v, r)| pose(v[0], v[1], v[2], r[0], r[1], r[2]))
    }

    proptest! {
        #[test]
        fn composition_and_inverse(ab in any_pose(), bc in any_pose(), ad in any_pose(), static_ in any::<bool>()) {
            let mut b = TfBuffer::default();
            b.insert(&ts("a", "b", 7.0, &ab), static_).unwrap();
            b.insert(&ts("b", "c", 7.0, &bc), static_).unwrap();
            b.insert(&ts("a", "d", 7.0, &ad), static_).unwrap();
            let at = secs(7.0);
            let t_ac = b.lookup("a", "c", at).unwrap();
            prop_assert!(close(&t_ac, &(ab * bc), 1e-9));
            prop_assert!(close(&(b.lookup("a", "b", at).unwrap() * b.lookup("b", "c", at).unwrap()), &t_ac, 1e-9));
            prop_assert!(close(&b.lookup("c", "a", at).unwrap(), &t_ac.inverse(), 1e-9));
            // Beside each other: c to d through their common ancestor a.
            let t_dc = b.lookup("d", "c", at).unwrap();
            prop_assert!(close(&t_dc, &(ad.inverse() * ab * bc), 1e-9));
            prop_assert!(close(&(b.lookup("d", "b", at).unwrap() * b.lookup("b", "c", at).unwrap()), &t_dc, 1e-9));
        }

        #[test]
        fn interpolation_hits_its_endpoints(p in any_pose(), q in any_pose(), t0 in 1.0..1000.0f64, dt in 0.001..1.0f64, r in 0.0..1.0f64) {
            let mut b = TfBuffer::default();
            b.insert(&ts("w", "x", t0, &p), false).unwrap();
            b.insert(&ts("w", "x", t0 + dt, &q), false).unwrap();
            let (s0, s1) = (secs(t0), secs(t0 + dt));
            prop_assert!(close(&b.lookup("w", "x", s0).unwrap(), &p, 1e-9));
            prop_assert!(close(&b.lookup("w", "x", s1).unwrap(), &q, 1e-9));
            // In between: on the straight line and the rotation arc, never beyond either end.
            let s = s0 + ((s1 - s0) as f64 * r) as u64;
            let m = b.lookup("w", "x", s).unwrap();
            let total = p.rotation.angle_to(&q.rotation);
            prop_assert!(m.rotation.angle_to(&p.rotation) <= total + 1e-9);
            prop_assert!(m.rotation.angle_to(&q.rotation) <= total + 1e-9);
            let seg = q.translation.vector - p.translation.vector;
            let off = m.translation.vector - p.translation.vector;
            prop_assert!(off.cross(&seg).norm() <= 1e-9 * (1.0 + seg.norm_squared()));
        }

        #[test]
        fn hostile_streams_stay_bounded_and_acyclic(
            ops in prop::collection::vec(
                (0..12usize, 0..12usize, any::<bool>(), 0..50u32,
                 prop::array::uniform3(prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(1e300), -1e6..1e6f64]),
                 prop::array::uniform4(prop_oneof![Just(0.0), Just(f64::NAN), -1.5..1.5f64])),
                0..200),
        ) {
            let limits = TfLimits { max_frames: 6, history: 4, ..TfLimits::default() };
            let mut b = TfBuffer::new(limits);
            let name = |i: usize| if i == 11 { String::new() } else { format!("f{i}") };
            for (p, c, s, sec, v, q) in &ops {
                let t = raw(&name(*p), &name(*c), f64::from(*sec), *v, *q);
                let _ = b.insert(&t, *s);
            }
            let st = b.stats();
            prop_assert!(st.frames <= limits.max_frames);
            prop_assert_eq!(st.stored + st.rejected_total(), ops.len() as u64);
            for f in &b.frames {
                if let Link::Dynamic(d) = &f.link {
                    prop_assert!(!d.is_empty() && d.len() <= limits.history);
                    prop_assert!(d.iter().zip(d.iter().skip(1)).all(|(a, b)| a.stamp < b.stamp));
                }
            }
            for i in 0..b.frames.len() {
                prop_assert!(b.path(i).len() <= b.frames.len());
                for j in 0..b.frames.len() {
                    let (x, y) = (b.frames[i].name.clone(), b.frames[j].name.clone());
                    for at in [0, secs(10.0)] {
                        if let Ok(t) = b.lookup(&x, &y, at) {
                            prop_assert!(t.translation.vector.iter().chain(t.rotation.coords.iter()).all(|v| v.is_finite()));
                        }
                    }
                }
            }
        }
    }
}
