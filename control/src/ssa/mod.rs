//! The safe set algorithm (SSA): the short-term safety controller, run every control cycle.
//!
//! The robot is a joint-velocity-controlled kinematic system, `q̇ = u`. For every robot capsule
//! and every human part (wrist sphere, forearm capsule) of every human state given (the current
//! observation and the M predicted positions, each inflated by its uncertainty margin), with
//! `d` the signed capsule distance, `n` the unit normal from human to robot, `J` the 3×6
//! Jacobian of the robot's closest point and `v_H` the human point velocity:
//!
//! ```text
//! ḋ(u)  = nᵀ (J u − v_H)
//! φ     = d_min² − d·|d| − k_φ · ḋ(u_prev)          (u_prev: the command of the last cycle)
//! ```
//!
//! (`d·|d|` equals `d²` whenever the shapes are apart and keeps φ increasing as they overlap.)
//! The constraint is the discrete-time form of `φ̇ ≤ −η`: predicting one cycle ahead with
//! `d(t+dt) ≈ d + dt·ḋ(u)`, `ḋ(t+dt) ≈ ḋ(u)` and dropping the `dt²·ḋ²` term (which only makes the
//! prediction of φ larger, i.e. conservative):
//!
//! ```text
//! φ(t+dt) ≈ d_min² − d·|d| − (2|d|·dt + k_φ) · ḋ(u)
//! φ(t+dt) − φ(t) ≤ −η·dt         when φ(t) ≥ 0
//! φ(t+dt)        ≤ 0             when φ(t) < 0 (keeps the safe set invariant; only added as a
//!                                row when u_ref would leave it)
//! ⇔ L u ≤ S,  L = −(2|d|dt + k_φ) nᵀJ,
//!             S = −η·dt − k_φ ḋ(u_prev) − (2|d|dt + k_φ) nᵀv_H     (φ ≥ 0 case)
//! ```
//!
//! The command is the projection `min (u − u_ref)ᵀ Q (u − u_ref)` subject to every row and to
//! the joint velocity limits and the position limits reached within one cycle: the one-row
//! closed form when it respects every row and limit, else the exact dual active-set method
//! (Goldfarb–Idnani, `active_set`), else — only when that method declines — clarabel. If no
//! command satisfies all rows, the controller retreats along the distance gradient of the
//! most critical pair, within the limits, and flags `fallback`.

mod active_set;
mod controller;
mod qp;

pub use controller::{ClosestPair, SafetyController, SsaOutput};

use nalgebra::{SMatrix, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::HumanRadii;
use crate::params::{ParamErrors, Range};
use crate::robot::DOF;

/// Most human states (current + predictions) one cycle considers (documented buffer limit).
pub const MAX_HUMAN_STATES: usize = 8;

/// Most safety rows in one projection QP: the rows with the largest φ are kept.
pub const MAX_SAFETY_ROWS: usize = 24;

/// Parameters of the safety controller, metres and seconds.
///
/// The serde form is the `[ssa]` section of the run configuration (docs/serocs.toml): every
/// key optional (a missing one keeps the default below), an unknown key an error. The ranges
/// are checked by [`SsaParams::validate`], the one set of rules, which
/// [`SafetyController::new`] applies too.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SsaParams {
    /// Minimum distance between surfaces, on top of the capsule radii and margins, m.
    /// Default 0.15 (notes §2.6 suggest 0.1–0.2 m for a camera-tracked human). Must be > 0.
    pub d_min: f64,
    /// Gain on the distance rate in φ, s·m (φ is in m²). Default 0.5; must be ≥ 0.
    pub k_phi: f64,
    /// Required decrease rate of φ when it is non-negative, m²/s. Default 0.3; must be > 0.
    pub eta: f64,
    /// Weighting of the projection; symmetric positive definite. Default identity. The file
    /// key is `q_weights`, the diagonal (J1…J6, each > 0): the paper's Q is diagonal, and a
    /// full Q (code only) has no file form.
    #[serde(rename = "q_weights", with = "q_diagonal")]
    pub q_weight: SMatrix<f64, DOF, DOF>,
    /// Radii of the human parts SSA keeps `d_min` from, m (each ≥ 0). Defaults
    /// [`HumanRadii::default`].
    pub radii: HumanRadii,
    /// Fraction of the URDF velocity limits the controller may command, (0, 1]. Default 1.
    pub velocity_scale: f64,
    /// Speed of the fallback retreat as a fraction of the velocity limits, (0, 1]. Default 0.2.
    pub retreat_scale: f64,
    /// Protective-stop distance, m, in [0, `d_min`]. Default 0.05. When the robot–human
    /// surface distance (the current human, with the stale-tracking margin) is below it, or
    /// negative (contact), the cell holds the arm (fault `protective_stop`, ISO/TS 15066 speed
    /// and separation monitoring): the SSA's steering is for `d_stop ≤ d < d_min`, below that
    /// there is no "safe" motion left to steer to. Not used by the projection itself.
    pub d_stop: f64,
    /// How long the distance must stay above `d_min` before a protective stop ends, s, ≥ 0.
    /// Default 1: a person who steps back and forth at the edge does not restart the arm
    /// at every step.
    pub resume_after_s: f64,
}

impl Default for SsaParams {
    fn default() -> Self {
        Self {
            d_min: 0.15,
            k_phi: 0.5,
            eta: 0.3,
            q_weight: SMatrix::identity(),
            radii: HumanRadii::default(),
            velocity_scale: 1.0,
            retreat_scale: 0.2,
            d_stop: 0.05,
            resume_after_s: 1.0,
        }
    }
}

/// `q_weights` in a file: the diagonal of Q.
mod q_diagonal {
    use nalgebra::{SMatrix, SVector};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use crate::robot::DOF;

    pub(super) fn serialize<S: Serializer>(
        q: &SMatrix<f64, DOF, DOF>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        if !super::is_diagonal(q) {
            return Err(serde::ser::Error::custom(
                "q_weights: Q is not diagonal, and a file holds only the diagonal",
            ));
        }
        let d: [f64; DOF] = std::array::from_fn(|i| q[(i, i)]);
        d.serialize(s)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<SMatrix<f64, DOF, DOF>, D::Error> {
        let w = <[f64; DOF]>::deserialize(d)?;
        Ok(SMatrix::from_diagonal(&SVector::from(w)))
    }
}

fn is_diagonal(q: &SMatrix<f64, DOF, DOF>) -> bool {
    (0..DOF).all(|i| (0..DOF).all(|j| i == j || q[(i, j)] == 0.0))
}

/// Invalid safety controller parameters: every problem found, each naming its key
/// (`d_min: must be > 0, got 0`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SsaParamError(pub ParamErrors);

impl From<ParamErrors> for SsaParamError {
    fn from(e: ParamErrors) -> Self {
        Self(e)
    }
}

/// Checks a weighting matrix is finite, symmetric and positive definite.
fn check_spd(q: &SMatrix<f64, DOF, DOF>) -> Result<(), String> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err("non-finite entry".into());
    }
    if (q - q.transpose()).abs().max() > 1e-12 * q.abs().max().max(1.0) {
        return Err("not symmetric".into());
    }
    if q.cholesky().is_none() {
        return Err("not positive definite".into());
    }
    Ok(())
}

impl SsaParams {
    /// Checks every field and reports every problem, keyed as in the serde form (`d_min`,
    /// `q_weights[2]`, `radii.wrist`). [`SafetyController::new`] calls this.
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut e = ParamErrors::new();
        e.check("d_min", self.d_min, Range::POSITIVE);
        e.check("k_phi", self.k_phi, Range::NON_NEGATIVE);
        e.check("eta", self.eta, Range::POSITIVE);
        if is_diagonal(&self.q_weight) {
            // Diagonal: positive definite exactly when every weight is > 0, so the message can
            // name the joint.
            for i in 0..DOF {
                e.check(
                    &format!("q_weights[{i}]"),
                    self.q_weight[(i, i)],
                    Range::POSITIVE,
                );
            }
        } else if let Err(why) = check_spd(&self.q_weight) {
            e.push(
                "q_weights",
                format!("Q must be symmetric positive definite ({why})"),
            );
        }
        e.nest("radii", self.radii.validate());
        e.check("velocity_scale", self.velocity_scale, Range::FRACTION);
        e.check("retreat_scale", self.retreat_scale, Range::FRACTION);
        e.check("d_stop", self.d_stop, Range::NON_NEGATIVE);
        if self.d_min > 0.0 && self.d_stop > self.d_min {
            e.push(
                "d_stop",
                format!(
                    "must be ≤ d_min ({}), got {}: the protective stop is the last step below \
                     the separation the SSA keeps",
                    self.d_min, self.d_stop
                ),
            );
        }
        e.check("resume_after_s", self.resume_after_s, Range::NON_NEGATIVE);
        e.into_result()
    }
}

/// One human state the controller protects: the current observation or a predicted one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanState {
    /// Right wrist position, m, robot root frame.
    pub wrist: Vector3<f64>,
    /// Right wrist velocity, m/s.
    pub wrist_velocity: Vector3<f64>,
    /// Right elbow position when tracked, m.
    pub elbow: Option<Vector3<f64>>,
    /// Right elbow velocity, m/s (ignored without elbow).
    pub elbow_velocity: Vector3<f64>,
    /// Uncertainty margin added to the part radii, m (e.g. 3σ of the prediction; 0 for the
    /// current observation). Negative values are treated as 0.
    pub margin: f64,
    /// How far ahead this state is, s (0 for the current observation). Only used to report
    /// `min_distance` for the current human.
    pub time_ahead: f64,
}

impl HumanState {
    /// A wrist-only state at rest.
    pub fn wrist_at(wrist: Vector3<f64>) -> Self {
        Self {
            wrist,
            wrist_velocity: Vector3::zeros(),
            elbow: None,
            elbow_velocity: Vector3::zeros(),
            margin: 0.0,
            time_ahead: 0.0,
        }
    }

    /// The body with the given radii, inflated by this state's margin.
    pub fn body(&self, radii: &HumanRadii) -> crate::geometry::HumanBody {
        let m = self.margin.max(0.0);
        crate::geometry::HumanBody {
            wrist: self.wrist,
            wrist_velocity: self.wrist_velocity,
            elbow: self.elbow,
            elbow_velocity: self.elbow_velocity,
            radii: HumanRadii {
                wrist: radii.wrist + m,
                forearm: radii.forearm + m,
            },
        }
    }
}
