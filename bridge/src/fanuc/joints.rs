//! URDF joint vectors ↔ the wire's joint arrays: the one place where the J2/J3 coupling and
//! the f64 → f32 narrowing happen.
//!
//! FANUC measures J3 against the horizontal; the URDF measures it against link 2. On the
//! simple_message path the conversion is done on the PC (ros-industrial/fanuc
//! `fanuc_utils.cpp`): command `J3_fanuc = J3_urdf − f·J2`, state `J3_urdf = J3_fanuc + f·J2`,
//! with `f = J23_factor` (1 for the LR Mate 200iD/7L). Velocities transform the same way.

use serocs_control::motion::{DOF, JointVector};

use super::message::{MAX_JOINTS, WireJoints};

/// The joint convention of one controller link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointConversion {
    /// `J23_factor`: 1 for the LR Mate 200iD/7L on simple_message, −1 on a few FANUC arms,
    /// 0 for none (e.g. a controller that already speaks the URDF convention).
    pub j23_factor: f64,
}

impl Default for JointConversion {
    /// `J23_factor` = 1, the LR Mate 200iD/7L default.
    fn default() -> Self {
        Self { j23_factor: 1.0 }
    }
}

impl JointConversion {
    /// URDF positions → wire array (controller convention, slots 6..9 = 0).
    pub fn to_wire(&self, q: &JointVector) -> WireJoints {
        let mut w = [0.0; MAX_JOINTS];
        for i in 0..DOF {
            w[i] = q[i] as f32;
        }
        w[2] = (q[2] - self.j23_factor * q[1]) as f32;
        w
    }

    /// Wire array (controller convention) → URDF positions; slots 6..9 are ignored.
    pub fn from_wire(&self, w: &WireJoints) -> JointVector {
        let mut q = JointVector::from_fn(|i, _| f64::from(w[i]));
        q[2] += self.j23_factor * q[1];
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_fanuc_experimental_17_example() {
        // TP J3 = −33.342° with J2 ≈ 31.3° gives joint_states J3 ≈ −2.0°.
        let c = JointConversion::default();
        let mut w = [0.0; MAX_JOINTS];
        w[1] = 31.3f32.to_radians();
        w[2] = (-33.342f32).to_radians();
        let q = c.from_wire(&w);
        assert!(
            (q[2].to_degrees() - (-2.042)).abs() < 1e-3,
            "{}",
            q[2].to_degrees()
        );
        assert_eq!(c.to_wire(&q)[2], w[2]);
    }

    #[test]
    fn factor_sign_and_zero() {
        let q = JointVector::from([0.1, 0.5, 0.2, 0.0, 0.0, 0.0]);
        let plus = JointConversion { j23_factor: 1.0 }.to_wire(&q);
        let minus = JointConversion { j23_factor: -1.0 }.to_wire(&q);
        let none = JointConversion { j23_factor: 0.0 }.to_wire(&q);
        assert_eq!(plus[2], (0.2f64 - 0.5) as f32);
        assert_eq!(minus[2], (0.2f64 + 0.5) as f32);
        assert_eq!(none[2], 0.2);
        assert_eq!(&plus[6..], &[0.0; 4]);
        assert_eq!(plus[1], 0.5);
    }
}
