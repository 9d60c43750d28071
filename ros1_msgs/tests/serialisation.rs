//! Serialisation against golden bytes observed on the wire (notes §6.2, §8) and round trips.

use proptest::prelude::*;
use serocs_ros1_msgs::{
    DecodeError, RosMessage, Time, geometry_msgs, sensor_msgs, std_msgs, tf2_msgs,
};

#[test]
fn string_hello_matches_the_observed_frame_body() {
    let m = std_msgs::String {
        data: "hello".into(),
    };
    assert_eq!(m.to_bytes(), [0x05, 0, 0, 0, b'h', b'e', b'l', b'l', b'o']);
}

#[test]
fn tf_static_frame_matches_static_transform_publisher() {
    let mut t = geometry_msgs::TransformStamped::default();
    t.header.stamp = Time {
        sec: 0x6b1e5c55,
        nsec: 0x1b2a75bc,
    };
    t.header.frame_id = "world".into();
    t.child_frame_id = "robot_base".into();
    t.transform.translation = geometry_msgs::Vector3 {
        x: 1.0,
        y: 2.0,
        z: 3.0,
    };
    t.transform.rotation.w = 1.0;
    let bytes = tf2_msgs::TFMessage {
        transforms: vec![t.clone()],
    }
    .to_bytes();
    assert_eq!(bytes.len(), 95);
    let mut head = vec![
        1, 0, 0, 0, 0, 0, 0, 0, 0x55, 0x5c, 0x1e, 0x6b, 0xbc, 0x75, 0x2a, 0x1b,
    ];
    head.extend_from_slice(&[5, 0, 0, 0]);
    head.extend_from_slice(b"world");
    head.extend_from_slice(&[10, 0, 0, 0]);
    head.extend_from_slice(b"robot_base");
    assert_eq!(&bytes[..head.len()], &head[..]);
    assert_eq!(&bytes[head.len()..head.len() + 8], &1.0f64.to_le_bytes());
    let back = tf2_msgs::TFMessage::from_bytes(&bytes).unwrap();
    assert_eq!(back.transforms, vec![t]);
}

#[test]
fn hostile_counts_are_rejected_without_allocating() {
    // A JointState claiming 2^32-1 names in a 20-byte body.
    let mut body = vec![0u8; 16];
    body.extend_from_slice(&u32::MAX.to_le_bytes());
    let err = sensor_msgs::JointState::from_bytes(&body).unwrap_err();
    assert!(
        matches!(err, DecodeError::BadLength { field: "name", .. }),
        "{err:?}"
    );
    assert!(matches!(
        std_msgs::String::from_bytes(&[1, 0, 0]),
        Err(DecodeError::Truncated { .. })
    ));
    assert!(matches!(
        std_msgs::String::from_bytes(&[0, 0, 0, 0, 9]),
        Err(DecodeError::Trailing { extra: 1 })
    ));
    assert!(matches!(
        std_msgs::String::from_bytes(&[1, 0, 0, 0, 0xff]),
        Err(DecodeError::NotUtf8 { .. })
    ));
}

proptest! {
    #[test]
    fn joint_state_round_trips(
        seq in any::<u32>(), sec in any::<u32>(), frame in "[a-z_/]{0,12}",
        names in prop::collection::vec("[a-z0-9_]{1,8}", 0..8),
        pos in prop::collection::vec(any::<f64>().prop_filter("no NaN", |v| !v.is_nan()), 0..8),
    ) {
        let mut m = sensor_msgs::JointState::default();
        m.header.seq = seq;
        m.header.stamp.sec = sec;
        m.header.frame_id = frame;
        m.name = names;
        m.velocity = pos.clone();
        m.position = pos;
        let bytes = m.to_bytes();
        prop_assert_eq!(bytes.len(), serocs_ros1_msgs::Wire::wire_len(&m));
        prop_assert_eq!(sensor_msgs::JointState::from_bytes(&bytes).unwrap(), m);
    }

    #[test]
    fn decoding_garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = tf2_msgs::TFMessage::from_bytes(&bytes);
        let _ = sensor_msgs::JointState::from_bytes(&bytes);
    }
}
