//! Fuzzes the TF buffer with hostile `/tf` and `/tf_static` input: the bytes as a TFMessage
//! (the wire form the listener decodes), then as a stream of transforms over a small set of
//! frame names with special values (NaN, inf, zero and non-unit quaternions, self parents,
//! loops, repeated and out-of-order stamps), followed by every lookup between held frames.
//! It must never panic, the frame table and histories stay within their limits, and every
//! stored-or-refused transform is counted.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_bridge::ros1::tf_buffer::{TfBuffer, TfLimits};
use serocs_ros1_msgs::{RosMessage, Time, geometry_msgs, std_msgs, tf2_msgs::TFMessage};

const NAMES: [&str; 6] = ["", "base_link", "/base_link", "camera_link", "a", "b"];

fn value(b: u8, raw: i8) -> f64 {
    match b % 8 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 0.0,
        4 => 1e300,
        _ => f64::from(raw) / 64.0,
    }
}

fuzz_target!(|data: &[u8]| {
    let limits = TfLimits {
        max_frames: 8,
        history: 4,
        max_name_len: 16,
        ..TfLimits::default()
    };
    let mut buffer = TfBuffer::new(limits);
    let mut offered = 0u64;
    if let Ok(msg) = TFMessage::from_bytes(data) {
        offered += msg.transforms.len() as u64;
        buffer.insert_message(&msg, data.first().is_some_and(|b| b & 1 == 1));
    }
    for op in data.chunks_exact(12) {
        let t = geometry_msgs::TransformStamped {
            header: std_msgs::Header {
                seq: 0,
                stamp: Time {
                    sec: u32::from(op[2] % 16),
                    nsec: u32::from(op[3]) * 10_000_000,
                },
                frame_id: NAMES[usize::from(op[0]) % NAMES.len()].into(),
            },
            child_frame_id: NAMES[usize::from(op[1]) % NAMES.len()].into(),
            transform: geometry_msgs::Transform {
                translation: geometry_msgs::Vector3 {
                    x: value(op[4], op[5] as i8),
                    y: value(op[5], op[6] as i8),
                    z: value(op[6], op[7] as i8),
                },
                rotation: geometry_msgs::Quaternion {
                    x: value(op[8], op[8] as i8),
                    y: value(op[9], op[9] as i8),
                    z: value(op[10], op[10] as i8),
                    w: value(op[11], op[11] as i8),
                },
            },
        };
        offered += 1;
        let _ = buffer.insert(&t, op[4] & 0x80 != 0);
    }
    let stats = buffer.stats();
    assert!(stats.frames <= limits.max_frames);
    assert_eq!(stats.stored + stats.rejected_total(), offered);
    for target in NAMES {
        for source in NAMES {
            for stamp in [0, 1_000_000_000, 15_500_000_000] {
                if let Ok(t) = buffer.lookup(target, source, stamp) {
                    assert!(t.rotation.coords.iter().all(|v| v.is_finite()));
                }
            }
        }
    }
});
