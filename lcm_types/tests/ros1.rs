//! The generated ROS 1 form: golden bytes written by hand from the ROS 1 wire rules
//! (little-endian, u32-length strings without NUL, u32-counted variable arrays, fixed arrays
//! bare, multi-dimensional arrays flattened row-major), hostile input, and round trips through
//! ROS 1 back to the same LCM bytes.

#![allow(missing_docs, unreachable_pub)]

use proptest::prelude::*;
use serocs_lcm_types::serocs::{Faults, Plan, Vec3};
use serocs_lcm_types::{DecodeError, EncodeError, LcmType, Ros1Message};

mod fixtures {
    #![allow(missing_docs, unreachable_pub, dead_code)]
    include!(concat!(env!("OUT_DIR"), "/fixture_types.rs"));
}
use fixtures::hrc;

fn hex(s: &str) -> Vec<u8> {
    let s: String = s.split_whitespace().collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

/// The notes' example message (lcm.md §6) in its ROS 1 form.
const GOLDEN_ROS1: &str = "cb04fb711f010000 04000000636f7265 01 01 feff 07000000 0000003f 01020304 \
    000000000000f03f 0000000000000040 0000000000000840 03000000 \
    03000000 9a9999999999b93f 9a9999999999c93f 333333333333d33f \
    0000803f 00000040 00004040 00008040 0000a040 0000c040";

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
fn encodes_and_decodes_the_golden_ros1_bytes() {
    let m = golden_message();
    assert_eq!(m.to_ros1().unwrap(), hex(GOLDEN_ROS1));
    assert_eq!(hrc::Telemetry::from_ros1(&hex(GOLDEN_ROS1)).unwrap(), m);
}

#[test]
fn the_definition_follows_the_type_mapping() {
    let d = hrc::Telemetry::ROS1_DEFINITION;
    assert_eq!(hrc::Telemetry::ROS1_TYPE, "hrc/telemetry_t");
    for line in [
        "int64 utime",
        "string source",
        "bool estop",
        "int8 mode",
        "int16 flags",
        "float32 speed_scale",
        "uint8[4] raw",
        "hrc/vec3_t tcp_pos",
        "int32 njoints",
        "float64[] q",
        "float32[6] wrench",
        "int8 MODE_IDLE=0",
        "int8 MODE_RUN=1",
    ] {
        assert!(d.lines().any(|l| l == line), "no `{line}` in\n{d}");
    }
    let sep = "=".repeat(80);
    assert!(d.contains(&format!("\n{sep}\nMSG: hrc/vec3_t\n")), "{d}");
    assert_eq!(Plan::ROS1_TYPE, "serocs/plan_t");
    assert!(Plan::ROS1_DEFINITION.contains("\nfloat64[] q\n"));
    assert!(Plan::ROS1_DEFINITION.contains("\nserocs/vec3_t[] flange\n"));
    assert_eq!(Plan::ROS1_MD5SUM.len(), 32);
}

#[test]
fn hostile_ros1_input_is_refused_with_the_field() {
    let good = hex(GOLDEN_ROS1);
    for cut in 0..good.len() {
        assert!(
            hrc::Telemetry::from_ros1(&good[..cut]).is_err(),
            "cut {cut}"
        );
    }
    let mut extra = good.clone();
    extra.push(0);
    assert!(matches!(
        hrc::Telemetry::from_ros1(&extra),
        Err(DecodeError::TrailingBytes { extra: 1, .. })
    ));
    // q's count (offset 60) disagrees with njoints = 3.
    let mut bad = good.clone();
    bad[60] = 2;
    assert!(matches!(
        hrc::Telemetry::from_ros1(&bad),
        Err(DecodeError::CountMismatch {
            field: "hrc.telemetry_t.q",
            count: 2,
            expected: 3,
            ..
        })
    ));
    // A huge string length is refused before allocating.
    let mut huge = good.clone();
    huge[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        hrc::Telemetry::from_ros1(&huge),
        Err(DecodeError::AbsurdLength { .. })
    ));
    // A negative length member.
    let mut neg = good;
    neg[56..60].copy_from_slice(&(-1i32).to_le_bytes());
    assert!(hrc::Telemetry::from_ros1(&neg).is_err());
}

#[test]
fn a_length_member_disagreeing_with_its_vector_is_an_encode_error() {
    let mut m = golden_message();
    m.njoints = 4;
    assert!(matches!(
        m.to_ros1(),
        Err(EncodeError::LengthMismatch {
            expected: 4,
            actual: 3,
            ..
        })
    ));
}

fn plan_strategy() -> impl Strategy<Value = Plan> {
    (0usize..5, 0usize..7, any::<i64>(), any::<bool>()).prop_flat_map(|(n, j, rev, conv)| {
        (
            prop::collection::vec(prop::collection::vec(any::<f64>(), j), n),
            prop::collection::vec(any::<(f64, f64, f64)>(), n),
        )
            .prop_map(move |(q, f)| Plan {
                utime: rev.wrapping_mul(3),
                tick: rev,
                revision: rev,
                t0: 1.5,
                dt: 0.1,
                n_points: n as i32,
                n_joints: j as i32,
                q,
                flange: f.into_iter().map(|(x, y, z)| Vec3 { x, y, z }).collect(),
                converged: conv,
                iterations: 3,
                cost: -0.25,
                replanned: !conv,
                replans: 9,
                t_cell: 1.25,
            })
    })
}

proptest! {
    /// LCM bytes → value → ROS 1 → value → LCM bytes is the identity (NaN payloads included,
    /// compared as bytes).
    #[test]
    fn plans_round_trip_through_ros1(p in plan_strategy()) {
        let lcm = p.encode().unwrap();
        let back = Plan::from_ros1(&p.to_ros1().unwrap()).unwrap();
        prop_assert_eq!(back.encode().unwrap(), lcm);
    }

    #[test]
    fn faults_round_trip_through_ros1(names in prop::collection::vec("[a-z_]{0,12}", 0..6)) {
        let f = Faults {
            utime: 1,
            tick: 2,
            active: 5,
            n_kinds: names.len() as i32,
            raised: (0..names.len() as i64).collect(),
            names,
        };
        prop_assert_eq!(Faults::from_ros1(&f.to_ros1().unwrap()).unwrap(), f);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = Plan::from_ros1(&bytes);
        let _ = hrc::Telemetry::from_ros1(&bytes);
    }
}
