//! Loading a serial revolute arm from URDF (via urdf-rs) and validating it.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{DOF, JointVector, MAX_CAPSULES};

/// Why a URDF could not become a [`RobotModel`].
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read URDF {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// urdf-rs rejected the XML.
    #[error("URDF parse error: {0}")]
    Parse(String),
    /// The robot has no revolute joint at all. urdf-rs parses an unexpanded `.xacro` file as an
    /// empty robot without error, so this is the usual symptom of passing a xacro.
    #[error(
        "URDF robot '{robot}' has no movable joint ({links} links): is it an unexpanded .xacro? run `xacro` first"
    )]
    NoMovableJoints {
        /// The robot name.
        robot: String,
        /// Links found.
        links: usize,
    },
    /// More or fewer than [`DOF`] revolute joints on the chain.
    #[error("URDF chain has {found} movable joints, serocs needs exactly {DOF}")]
    WrongDof {
        /// Movable joints found.
        found: usize,
    },
    /// A link has two movable children, or the movable joints do not form one chain.
    #[error("URDF is not a serial chain: link '{link}' carries a second movable joint '{joint}'")]
    NotSerial {
        /// The branching link.
        link: String,
        /// The joint that made it branch.
        joint: String,
    },
    /// Zero, several roots, or a joint referring to an unknown link.
    #[error("URDF tree is malformed: {0}")]
    BadTree(String),
    /// Prismatic, floating, planar or spherical joints are not supported.
    #[error("joint '{joint}' has unsupported type {kind}")]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// The URDF type.
        kind: String,
    },
    /// Axis of zero length or non-finite.
    #[error("joint '{joint}' has an invalid axis {axis:?}")]
    BadAxis {
        /// Joint name.
        joint: String,
        /// The axis read.
        axis: [f64; 3],
    },
    /// Missing or inconsistent limits (lower ≥ upper, velocity ≤ 0 or non-finite).
    #[error(
        "joint '{joint}' has invalid limits: lower {lower}, upper {upper}, velocity {velocity}"
    )]
    BadLimits {
        /// Joint name.
        joint: String,
        /// Lower position limit read, rad.
        lower: f64,
        /// Upper position limit read, rad.
        upper: f64,
        /// Velocity limit read, rad/s.
        velocity: f64,
    },
    /// A collision element that cannot be a capsule (box, mesh) or with a bad size.
    #[error("link '{link}': collision {what}")]
    BadCollision {
        /// Link name.
        link: String,
        /// What is wrong.
        what: String,
    },
    /// More collision elements than [`MAX_CAPSULES`].
    #[error("URDF has {found} collision capsules, the limit is {MAX_CAPSULES}")]
    TooManyCapsules {
        /// Capsules found.
        found: usize,
    },
    /// A non-finite origin.
    #[error("element '{0}' has a non-finite origin")]
    BadOrigin(String),
}

/// Position and velocity limits of the joints, from the URDF `<limit>` elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limits, rad (−∞ for a continuous joint).
    pub lower: JointVector,
    /// Upper position limits, rad (+∞ for a continuous joint).
    pub upper: JointVector,
    /// Velocity limits (symmetric), rad/s, all > 0.
    pub velocity: JointVector,
}

impl JointLimits {
    /// True when every joint of `q` lies within the position limits (inclusive).
    pub fn contains(&self, q: &JointVector) -> bool {
        (0..DOF).all(|j| q[j] >= self.lower[j] && q[j] <= self.upper[j])
    }

    /// `q` clamped into the position limits.
    pub fn clamp(&self, q: &JointVector) -> JointVector {
        JointVector::from_fn(|j, _| q[j].clamp(self.lower[j], self.upper[j]))
    }

    /// `q` clamped into the limits shrunk by [`COMMAND_MARGIN`] on each side: the clamp for
    /// anything sent to a controller as a command (see [`clamp_command`]).
    pub fn clamp_command(&self, q: &JointVector) -> JointVector {
        clamp_command(&self.lower, &self.upper, q)
    }
}

/// How far inside the position limits a commanded joint is kept, rad (1e-4 rad ≈ 0.006°).
///
/// A command clamped to *exactly* the limit does not stay inside it on the wire: the point
/// is narrowed to f32 (a limit such as 190° = 3.3161256 rad rounds to the nearest f32, half
/// the time outward by up to 1.2e-7 rad), and on FANUC's simple_message path J3 is sent as
/// `J3 − J2` and added back by the controller in f32 arithmetic, so J3 at its limit lands
/// outside it for some J2. ros_relay then answers FAILURE and disconnects (docs/fanuc.md).
/// The margin is three orders of magnitude above those errors and far below anything a task
/// or the controller's own accuracy can tell apart.
pub const COMMAND_MARGIN: f64 = 1e-4;

/// `q` clamped into `[lower + COMMAND_MARGIN, upper − COMMAND_MARGIN]` per joint: the one
/// command clamp, used by the cell's setpoint, the FANUC client's last check before
/// encoding, and every other place that limits a command ([`COMMAND_MARGIN`] says why).
/// A joint whose range is narrower than twice the margin is held at its mid-range; an
/// infinite (continuous) limit stays infinite.
pub fn clamp_command(lower: &JointVector, upper: &JointVector, q: &JointVector) -> JointVector {
    JointVector::from_fn(|j, _| {
        let (lo, hi) = (lower[j] + COMMAND_MARGIN, upper[j] - COMMAND_MARGIN);
        if lo > hi {
            0.5 * (lower[j] + upper[j])
        } else {
            q[j].clamp(lo, hi)
        }
    })
}

/// A collision capsule fixed to a chain link, in that link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCapsule {
    /// Chain link index: 0 is the root link, `i` is the child of joint `i` (1-based).
    pub link: usize,
    /// Name of the URDF link that carries the collision element.
    pub link_name: String,
    /// First end of the capsule axis, link frame, m.
    pub a: Point3<f64>,
    /// Second end of the capsule axis, link frame, m.
    pub b: Point3<f64>,
    /// Radius, m.
    pub radius: f64,
}

/// A named frame rigidly attached to a chain link (every URDF link, including those hung off
/// the chain by fixed joints such as `flange` and `tool0`).
#[derive(Debug, Clone, PartialEq)]
struct NamedFrame {
    name: String,
    link: usize,
    offset: Isometry3<f64>,
}

/// A serial 6-DOF revolute arm: kinematics, limits and collision capsules read from a URDF.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub(super) name: String,
    pub(super) joint_names: [String; DOF],
    pub(super) link_names: [String; DOF + 1],
    /// Joint frame at q = 0, relative to the parent chain link frame.
    pub(super) joint_origins: [Isometry3<f64>; DOF],
    /// Joint axis in the joint frame.
    pub(super) joint_axes: [Unit<Vector3<f64>>; DOF],
    pub(super) limits: JointLimits,
    pub(super) capsules: Vec<LinkCapsule>,
    frames: Vec<NamedFrame>,
}

fn pose_to_iso(pose: &urdf_rs::Pose, what: &str) -> Result<Isometry3<f64>, ModelError> {
    let [x, y, z] = *pose.xyz;
    let [r, p, yw] = *pose.rpy;
    if ![x, y, z, r, p, yw].iter().all(|v| v.is_finite()) {
        return Err(ModelError::BadOrigin(what.to_string()));
    }
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yw),
    ))
}

struct Builder<'a> {
    robot: &'a urdf_rs::Robot,
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    joints: [Option<(&'a urdf_rs::Joint, Isometry3<f64>)>; DOF],
    link_names: [Option<String>; DOF + 1],
    capsules: Vec<LinkCapsule>,
    frames: Vec<NamedFrame>,
}

impl<'a> Builder<'a> {
    fn visit(
        &mut self,
        link: &'a str,
        chain: usize,
        offset: Isometry3<f64>,
        depth: usize,
    ) -> Result<(), ModelError> {
        if depth > 1024 {
            return Err(ModelError::BadTree(
                "link tree deeper than 1024 (cycle?)".into(),
            ));
        }
        self.frames.push(NamedFrame {
            name: link.to_string(),
            link: chain,
            offset,
        });
        let ulink = self
            .robot
            .links
            .iter()
            .find(|l| l.name == link)
            .ok_or_else(|| ModelError::BadTree(format!("joint refers to unknown link '{link}'")))?;
        for col in &ulink.collision {
            let local = offset * pose_to_iso(&col.origin, link)?;
            let bad = |what: String| ModelError::BadCollision {
                link: link.to_string(),
                what,
            };
            let (radius, half) = match col.geometry {
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => (radius, 0.5 * length),
                urdf_rs::Geometry::Sphere { radius } => (radius, 0.0),
                urdf_rs::Geometry::Box { .. } => {
                    return Err(bad("is a box; use a cylinder, capsule or sphere".into()));
                }
                urdf_rs::Geometry::Mesh { ref filename, .. } => {
                    return Err(bad(format!(
                        "is a mesh ({filename}); use a cylinder, capsule or sphere"
                    )));
                }
            };
            if !(radius.is_finite() && radius > 0.0) {
                return Err(bad(format!("radius {radius} must be finite and > 0")));
            }
            if !(half.is_finite() && half >= 0.0) {
                return Err(bad(format!(
                    "length {} must be finite and >= 0",
                    2.0 * half
                )));
            }
            self.capsules.push(LinkCapsule {
                link: chain,
                link_name: link.to_string(),
                a: local * Point3::new(0.0, 0.0, -half),
                b: local * Point3::new(0.0, 0.0, half),
                radius,
            });
        }
        let kids = self.children.get(link).cloned().unwrap_or_default();
        for joint in kids {
            let origin = pose_to_iso(&joint.origin, &joint.name)?;
            match joint.joint_type {
                urdf_rs::JointType::Fixed => {
                    self.visit(&joint.child.link, chain, offset * origin, depth + 1)?;
                }
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    if chain >= DOF {
                        return Err(ModelError::WrongDof { found: chain + 1 });
                    }
                    if self.joints[chain].is_some() {
                        return Err(ModelError::NotSerial {
                            link: link.to_string(),
                            joint: joint.name.clone(),
                        });
                    }
                    self.joints[chain] = Some((joint, offset * origin));
                    self.link_names[chain + 1] = Some(joint.child.link.clone());
                    self.visit(
                        &joint.child.link,
                        chain + 1,
                        Isometry3::identity(),
                        depth + 1,
                    )?;
                }
                ref other => {
                    return Err(ModelError::UnsupportedJoint {
                        joint: joint.name.clone(),
                        kind: format!("{other:?}"),
                    });
                }
            }
        }
        Ok(())
    }
}

impl RobotModel {
    /// Reads and validates a URDF file. A `.xacro` must be expanded first (see
    /// [`ModelError::NoMovableJoints`]).
    pub fn from_urdf_path(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_urdf_str(&text)
    }

    /// The FANUC LR Mate 200iD/7L of the experiment, from the embedded
    /// [`LRMATE200ID7L_URDF`](super::LRMATE200ID7L_URDF).
    ///
    /// # Panics
    /// Never in a build whose tests pass: the embedded URDF is fixed at compile time and
    /// `lrmate200id7l_loads` parses it, so a failure here is a broken build, not bad input.
    pub fn lrmate200id7l() -> Self {
        Self::from_urdf_str(super::LRMATE200ID7L_URDF)
            .expect("the embedded LR Mate 200iD/7L URDF is valid (tested)")
    }

    /// Parses and validates URDF text.
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        let robot =
            urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
        Self::from_urdf(&robot)
    }

    /// Builds the model from an already parsed urdf-rs robot.
    pub fn from_urdf(robot: &urdf_rs::Robot) -> Result<Self, ModelError> {
        let movable = robot
            .joints
            .iter()
            .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
            .count();
        if movable == 0 {
            return Err(ModelError::NoMovableJoints {
                robot: robot.name.clone(),
                links: robot.links.len(),
            });
        }
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|name| !robot.joints.iter().any(|j| j.child.link == *name))
            .collect();
        let root = match roots.as_slice() {
            [one] => *one,
            [] => return Err(ModelError::BadTree("no root link (cycle?)".into())),
            many => {
                return Err(ModelError::BadTree(format!("several root links: {many:?}")));
            }
        };
        let mut b = Builder {
            robot,
            children,
            joints: Default::default(),
            link_names: Default::default(),
            capsules: Vec::new(),
            frames: Vec::new(),
        };
        b.link_names[0] = Some(root.to_string());
        b.visit(root, 0, Isometry3::identity(), 0)?;
        let found = b.joints.iter().filter(|j| j.is_some()).count();
        if found != DOF || movable != DOF {
            return Err(ModelError::WrongDof {
                found: found.max(movable),
            });
        }
        if b.capsules.len() > MAX_CAPSULES {
            return Err(ModelError::TooManyCapsules {
                found: b.capsules.len(),
            });
        }
        let mut limits = JointLimits {
            lower: JointVector::zeros(),
            upper: JointVector::zeros(),
            velocity: JointVector::zeros(),
        };
        let mut axes = [Vector3::z_axis(); DOF];
        let mut origins = [Isometry3::identity(); DOF];
        let mut names: [String; DOF] = Default::default();
        for (i, slot) in b.joints.iter().enumerate() {
            let (joint, origin) = slot.expect("all DOF joints found");
            let [ax, ay, az] = *joint.axis.xyz;
            let axis = Vector3::new(ax, ay, az);
            if !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-9) {
                return Err(ModelError::BadAxis {
                    joint: joint.name.clone(),
                    axis: [ax, ay, az],
                });
            }
            axes[i] = Unit::new_normalize(axis);
            origins[i] = origin;
            names[i] = joint.name.clone();
            let l = &joint.limit;
            let (lower, upper) = match joint.joint_type {
                urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                _ => (l.lower, l.upper),
            };
            let ok_pos = matches!(joint.joint_type, urdf_rs::JointType::Continuous)
                || (lower.is_finite() && upper.is_finite() && lower < upper);
            if !(ok_pos && l.velocity.is_finite() && l.velocity > 0.0) {
                return Err(ModelError::BadLimits {
                    joint: joint.name.clone(),
                    lower,
                    upper,
                    velocity: l.velocity,
                });
            }
            limits.lower[i] = lower;
            limits.upper[i] = upper;
            limits.velocity[i] = l.velocity;
        }
        let link_names = b.link_names.map(|n| n.unwrap_or_default());
        Ok(Self {
            name: robot.name.clone(),
            joint_names: names,
            link_names,
            joint_origins: origins,
            joint_axes: axes,
            limits,
            capsules: b.capsules,
            frames: b.frames,
        })
    }

    /// The robot name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of joints (always [`DOF`]).
    pub fn dof(&self) -> usize {
        DOF
    }

    /// Joint names in chain order (base to tip).
    pub fn joint_names(&self) -> &[String; DOF] {
        &self.joint_names
    }

    /// Chain link names: index 0 is the root link, index `i` the child of joint `i`.
    pub fn link_names(&self) -> &[String; DOF + 1] {
        &self.link_names
    }

    /// Joint position and velocity limits.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The collision capsules, in link frames (at most [`MAX_CAPSULES`]).
    pub fn capsules(&self) -> &[LinkCapsule] {
        &self.capsules
    }

    /// Looks up any URDF link (including fixed children such as `flange` or `tool0`):
    /// returns the chain link it is attached to and its constant offset in that link's frame.
    pub fn frame(&self, name: &str) -> Option<(usize, Isometry3<f64>)> {
        self.frames
            .iter()
            .find(|f| f.name == name)
            .map(|f| (f.link, f.offset))
    }

    /// The flange frame: the URDF link `flange` if present, else the tip link of the chain.
    pub fn flange(&self) -> (usize, Isometry3<f64>) {
        self.frame("flange").unwrap_or((DOF, Isometry3::identity()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lrmate200id7l_loads() {
        // `RobotModel::lrmate200id7l` panics on a broken embedded URDF: this is the check that
        // keeps that panic unreachable.
        let m = RobotModel::lrmate200id7l();
        assert_eq!(m.joint_names()[DOF - 1], "joint_6");
        assert_eq!(m.joint_names()[0], "joint_1");
        assert_eq!(m.frame("tool0").map(|f| f.0), Some(DOF));
    }
}
