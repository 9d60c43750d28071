//! Commands at the joint limits survive the wire (issue #12, defect 3).
//!
//! A setpoint is encoded by the FANUC client exactly as it is streamed (the motion link's last
//! clamp, f32 narrowing, J3 sent as J3 − J2) and then checked by the simulated controller's own
//! range check (`SimConfig::check_range`, what `ros_relay`'s `J_IN_RANGE` does in the
//! simulator). A point it refuses is answered FAILURE and the connection is dropped, so every
//! command the client can send must pass.
//!
//! The first test shows why a margin is needed: clamping to *exactly* the limit, the way the
//! client did before `COMMAND_MARGIN`, is refused for several limits and for J3 at its lower
//! limit in a good share of random poses.

use std::time::Instant;

use serocs_bridge::fanuc::joints::JointConversion;
use serocs_bridge::fanuc::message::{Body, Message, WireJoints};
use serocs_bridge::fanuc::motion_link::{JointCommand, MotionLink, MotionLinkConfig};
use serocs_bridge::fanuc::sim::SimConfig;
use serocs_control::motion::{DOF, JointVector, MotionLimits};
use serocs_control::robot::COMMAND_MARGIN;

/// The wire joints the client streams for `q`.
fn streamed(q: JointVector) -> WireJoints {
    let t0 = Instant::now();
    let mut link = MotionLink::new(MotionLinkConfig::default());
    link.on_connected(t0);
    link.set_command(
        t0,
        JointCommand {
            positions: q,
            velocities: None,
        },
    );
    match link.poll_transmit(t0) {
        Some(Message {
            body: Body::JointTrajPt(p),
            ..
        }) => p.joints,
        other => panic!("expected a trajectory point, got {other:?}"),
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (splitmix64): reproducible poses.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A pose with every joint uniform within its limits.
    fn pose(&mut self, l: &MotionLimits) -> JointVector {
        JointVector::from_fn(|j, _| l.lower[j] + (l.upper[j] - l.lower[j]) * self.next())
    }
}

/// The poses at each limit of each joint (the others at `base`), named `J2 lower` etc.
fn at_each_limit(l: &MotionLimits, base: JointVector) -> Vec<(String, JointVector)> {
    let mut out = Vec::new();
    for j in 0..DOF {
        for (side, v) in [("lower", l.lower[j]), ("upper", l.upper[j])] {
            let mut q = base;
            q[j] = v;
            out.push((format!("J{} {side}", j + 1), q));
        }
    }
    out
}

#[test]
fn clamping_to_exactly_the_limit_is_refused_by_the_controller() {
    // What the client sent before the margin: clamped to the limit, then encoded.
    let sim = SimConfig::default();
    let conv = JointConversion::default();
    let l = sim.limits;
    // The others at zero, so J3 − J2 is exact: only the f32 rounding of the limits shows.
    let refused: Vec<String> = at_each_limit(&l, JointVector::zeros())
        .into_iter()
        .filter(|(_, q)| sim.check_range(&conv.to_wire(&l.clamp(q))).is_err())
        .map(|(name, _)| name)
        .collect();
    assert_eq!(
        refused,
        [
            "J2 lower", "J4 lower", "J4 upper", "J5 lower", "J5 upper", "J6 lower", "J6 upper"
        ],
        "the f32 rounding of the limits (the reason for COMMAND_MARGIN)"
    );
    let mut rng = Uniform(12);
    let j3_refused = (0..40)
        .filter(|_| {
            let mut q = rng.pose(&l);
            q[2] = l.lower[2];
            sim.check_range(&conv.to_wire(&q)).is_err()
        })
        .count();
    assert!(
        j3_refused >= 10,
        "J3 at its lower limit refused in {j3_refused} of 40 random poses"
    );
}

#[test]
fn every_joint_at_both_limits_is_accepted_after_encoding() {
    let sim = SimConfig::default();
    let l = sim.limits;
    // The others at zero and mid-range (J3 − J2 then rounds too).
    let mut poses = at_each_limit(&l, JointVector::zeros());
    poses.extend(at_each_limit(&l, (l.lower + l.upper) * 0.5));
    for (name, q) in poses {
        // At the limit, and beyond it (a setpoint that overshoots is clamped the same way).
        for beyond in [0.0, 1e-6, 0.5] {
            let mut q = q;
            for j in 0..DOF {
                if q[j] == l.lower[j] {
                    q[j] -= beyond;
                } else if q[j] == l.upper[j] {
                    q[j] += beyond;
                }
            }
            let w = streamed(q);
            let accepted = sim.check_range(&w);
            assert!(
                accepted.is_ok(),
                "{name} (+{beyond} rad beyond): refused at joint {:?}",
                accepted.err()
            );
            // And it is the limit, to within the margin and the f32 step: no more is lost.
            let back = JointConversion::default().from_wire(&w);
            for j in 0..DOF {
                let expected = q[j].clamp(l.lower[j], l.upper[j]);
                assert!(
                    (back[j] - expected).abs() <= COMMAND_MARGIN + 1e-6,
                    "{name}: joint {} streamed as {} for {expected}",
                    j + 1,
                    back[j]
                );
            }
        }
    }
}

#[test]
fn ten_thousand_random_poses_with_j3_at_its_coupled_limits_are_accepted() {
    // On the wire J3 is J3 − J2, so whether J3 at its limit survives the rounding depends on
    // J2: every pose is tried with J3 at both of its limits, J2 and the rest random.
    let sim = SimConfig::default();
    let l = sim.limits;
    let mut rng = Uniform(2001_09550);
    for trial in 0..10_000 {
        let pose = rng.pose(&l);
        for limit in [l.lower[2], l.upper[2]] {
            let mut q = pose;
            q[2] = limit;
            let r = sim.check_range(&streamed(q));
            assert!(r.is_ok(), "trial {trial}: {q:?} refused at {:?}", r.err());
        }
    }
}

#[test]
fn the_coupling_of_other_arms_survives_too() {
    // J23 factor −1 (a few FANUC arms) and 0 (no coupling): same margin, same result.
    for factor in [-1.0, 0.0] {
        let conversion = JointConversion { j23_factor: factor };
        let sim = SimConfig {
            conversion,
            ..SimConfig::default()
        };
        let l = sim.limits;
        let mut rng = Uniform(7);
        for trial in 0..2_000 {
            let mut q = rng.pose(&l);
            q[2] = if trial % 2 == 0 {
                l.lower[2]
            } else {
                l.upper[2]
            };
            let t0 = Instant::now();
            let mut link = MotionLink::new(MotionLinkConfig {
                conversion,
                ..MotionLinkConfig::default()
            });
            link.on_connected(t0);
            link.set_command(
                t0,
                JointCommand {
                    positions: q,
                    velocities: None,
                },
            );
            let Some(Message {
                body: Body::JointTrajPt(p),
                ..
            }) = link.poll_transmit(t0)
            else {
                panic!("no point streamed");
            };
            let r = sim.check_range(&p.joints);
            assert!(
                r.is_ok(),
                "factor {factor}, trial {trial}: refused at {:?}",
                r.err()
            );
        }
    }
}
