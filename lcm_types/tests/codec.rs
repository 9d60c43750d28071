//! The generated codec against golden bytes from the LCM notes (encoded by lcm-gen 1.5.3's
//! Python, decoded by Debian 1.3.1's C), plus hostile-input and round-trip properties.

#![allow(missing_docs, unreachable_pub)]

use proptest::prelude::*;
use serocs_lcm_types::serocs::{Plan, Prediction, RobotState, Vec3};
use serocs_lcm_types::{DecodeError, EncodeError, LcmType};

mod fixtures {
    #![allow(missing_docs, unreachable_pub)]
    include!(concat!(env!("OUT_DIR"), "/fixture_types.rs"));
}
use fixtures::hrc;
use fixtures::rec_test::Node;

const GOLDEN: &str = "5f2604b701685a57 0000011f71fb04cb 00000005636f726500 01 01 fffe 00000007 \
    3f000000 01020304 3ff0000000000000 4000000000000000 4008000000000000 00000003 \
    3fb999999999999a 3fc999999999999a 3fd3333333333333 \
    3f800000 40000000 40400000 40800000 40a00000 40c00000";

fn hex(s: &str) -> Vec<u8> {
    let s: String = s.split_whitespace().collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn golden_message() -> hrc::Telemetry {
    hrc::Telemetry {
        utime: 1234567890123,
        source: "core".into(),
        estop: true,
        mode: hrc::Telemetry::MODE_RUN,
        flags: -2,
        seq: 7,
        speed_scale: 0.5,
        raw: [1, 2, 3, 4],
        tcp_pos: hrc::Vec3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        },
        njoints: 3,
        q: vec![0.1, 0.2, 0.3],
        wrench: [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
    }
}

#[test]
fn constants_carry_their_values() {
    assert_eq!(
        (hrc::Telemetry::MODE_IDLE, hrc::Telemetry::MODE_RUN),
        (0, 1)
    );
}

#[test]
fn encodes_the_notes_golden_bytes() {
    let bytes = golden_message().encode().unwrap();
    assert_eq!(bytes.len(), 117);
    assert_eq!(bytes, hex(GOLDEN));
    assert_eq!(golden_message().encoded_size(), 117);
    assert_eq!(hrc::Telemetry::FINGERPRINT, 0x5f2604b701685a57);
    assert_eq!(hrc::Vec3::FINGERPRINT, 0xae7e5fba5eeca11e);
}

#[test]
fn decodes_the_notes_golden_bytes() {
    assert_eq!(
        hrc::Telemetry::decode(&hex(GOLDEN)).unwrap(),
        golden_message()
    );
}

#[test]
fn every_truncation_is_an_error_not_a_panic() {
    let bytes = hex(GOLDEN);
    for n in 0..bytes.len() {
        assert!(hrc::Telemetry::decode(&bytes[..n]).is_err(), "prefix {n}");
    }
    let mut long = bytes.clone();
    long.push(0);
    assert_eq!(
        hrc::Telemetry::decode(&long),
        Err(DecodeError::TrailingBytes {
            type_name: "hrc.telemetry_t",
            extra: 1
        })
    );
}

#[test]
fn wrong_fingerprint_and_absurd_lengths_are_rejected() {
    let mut bytes = hex(GOLDEN);
    bytes[0] ^= 1;
    assert!(matches!(
        hrc::Telemetry::decode(&bytes),
        Err(DecodeError::WrongFingerprint { .. })
    ));
    let mut bytes = hex(GOLDEN);
    // njoints is at offset 8+8+9+1+1+2+4+4+4+24 = 65.
    bytes[65..69].copy_from_slice(&0x7fff_ffffi32.to_be_bytes());
    assert!(matches!(
        hrc::Telemetry::decode(&bytes),
        Err(DecodeError::AbsurdLength { .. })
    ));
    bytes[65..69].copy_from_slice(&(-1i32).to_be_bytes());
    assert!(matches!(
        hrc::Telemetry::decode(&bytes),
        Err(DecodeError::NegativeLength { .. })
    ));
}

#[test]
fn encode_refuses_a_length_member_that_disagrees() {
    let mut m = golden_message();
    m.njoints = 4;
    assert_eq!(
        m.encode(),
        Err(EncodeError::LengthMismatch {
            field: "hrc.telemetry_t.q",
            expected: 4,
            actual: 3
        })
    );
}

#[test]
fn self_recursive_types_round_trip_and_deep_nesting_is_bounded() {
    let leaf = Node {
        tags: ["a".into(), "bc".into()],
        ..Default::default()
    };
    let tree = Node {
        count: 2,
        children: vec![
            leaf.clone(),
            Node {
                rows: 1,
                cols: 2,
                grid: vec![vec![1.5, -2.0]],
                ..leaf.clone()
            },
        ],
        rows: 2,
        cols: 1,
        grid: vec![vec![3.0], vec![4.0]],
        tags: [String::new(), "x".into()],
    };
    let bytes = tree.encode().unwrap();
    assert_eq!(bytes.len(), tree.encoded_size());
    assert_eq!(Node::decode(&bytes).unwrap(), tree);

    // A chain nested far deeper than MAX_NESTING_DEPTH: an error, not a stack overflow.
    let mut chain = leaf;
    for _ in 0..200 {
        chain = Node {
            count: 1,
            children: vec![chain],
            ..Default::default()
        };
    }
    let bytes = chain.encode().unwrap();
    assert!(matches!(
        Node::decode(&bytes),
        Err(DecodeError::TooDeep { .. })
    ));
}

fn vec3() -> impl Strategy<Value = Vec3> {
    (any::<f64>(), any::<f64>(), any::<f64>()).prop_map(|(x, y, z)| Vec3 { x, y, z })
}

fn same_bits(a: &[u8], b: &[u8]) -> bool {
    a == b
}

proptest! {
    #[test]
    fn plans_round_trip(n in 0usize..40, j in 0usize..8, seed in any::<u64>(), name in "[a-z_]{0,12}") {
        let f = |i: usize| (seed.wrapping_mul(i as u64 + 1) % 10_000) as f64 * 1e-3 - 5.0;
        let plan = Plan {
            utime: seed as i64, tick: 3, revision: 9, t0: 1.0, dt: 0.05,
            n_points: n as i32, n_joints: j as i32,
            q: (0..n).map(|p| (0..j).map(|k| f(p * 8 + k)).collect()).collect(),
            flange: (0..n).map(|p| Vec3 { x: f(p), y: f(p + 1), z: f(p + 2) }).collect(),
            converged: true, iterations: 4, cost: f(7), replanned: false, replans: 2, t_cell: 0.5,
        };
        let bytes = plan.encode().unwrap();
        prop_assert_eq!(bytes.len(), plan.encoded_size());
        prop_assert_eq!(Plan::decode(&bytes).unwrap(), plan);
        let state = RobotState { n_joints: 1, joint_names: vec![name], q: vec![1.0], qd: vec![2.0], ..Default::default() };
        prop_assert_eq!(RobotState::decode(&state.encode().unwrap()).unwrap(), state);
    }

    #[test]
    fn predictions_round_trip_bit_exactly(points in proptest::collection::vec(vec3(), 0..10)) {
        let p = Prediction {
            predictor: "semi-adaptive".into(), valid: true, step: 0.05,
            horizon: points.len() as i32, std_dev: points.iter().map(|v| v.x).collect(), points,
            ..Default::default()
        };
        let bytes = p.encode().unwrap();
        let back = Prediction::decode(&bytes).unwrap();
        // NaNs make PartialEq fail, so compare the re-encoding instead.
        prop_assert!(same_bits(&back.encode().unwrap(), &bytes));
    }

    #[test]
    fn arbitrary_bytes_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = hrc::Telemetry::decode(&bytes);
        if bytes.len() >= 8 {
            bytes[..8].copy_from_slice(&Plan::FINGERPRINT.to_be_bytes());
            let _ = Plan::decode(&bytes);
            bytes[..8].copy_from_slice(&Node::FINGERPRINT.to_be_bytes());
            let _ = Node::decode(&bytes);
        }
    }
}
