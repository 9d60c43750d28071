//! # serocs-lcm-types
//!
//! serocs' LCM message types. The `.lcm` files in `lcm_types/lcm/` (package `serocs`) are the
//! source of truth: `build.rs` parses them with `serocs-lcm-gen`, computes each fingerprint with
//! lcm-gen's algorithm and emits the structs in [`serocs`] with their encode/decode. The same files
//! feed lcm-gen for other languages (`scripts/lcm-spy-jar` builds lcm-spy's Java jar from them).
//! Every type also has a ROS 1 form ([`Ros1Message`]: genmsg definition, md5sum, little-endian
//! serialisation), which is how the telemetry is recorded into MCAP on the `ros1` profile.
//!
//! ```
//! use serocs_lcm_types::{LcmType, serocs::{HumanInput, Vec3}};
//! let msg = HumanInput { utime: 1, wrist: Vec3 { x: 0.8, y: 0.1, z: 0.3 }, action: 2, ..Default::default() };
//! let bytes = msg.encode().unwrap();
//! assert_eq!(&bytes[..8], &HumanInput::FINGERPRINT.to_be_bytes());
//! assert_eq!(HumanInput::decode(&bytes).unwrap(), msg);
//! ```

extern crate self as serocs_lcm_types;

pub mod codec;
mod cursor;
pub mod message;
pub mod ros1;

pub use codec::{DecodeError, EncodeError, Reader, Writer};
pub use message::{LcmType, fingerprint_of};
pub use ros1::{Ros1Message, Ros1Reader, Ros1Writer};

include!(concat!(env!("OUT_DIR"), "/serocs_types.rs"));

/// Every serocs type as `(full LCM name, fingerprint)`, for dispatch and for checking the
/// fingerprints against lcm-gen's.
pub const ALL_TYPES: &[(&str, u64)] = &[
    (serocs::Vec3::TYPE_NAME, serocs::Vec3::FINGERPRINT),
    (
        serocs::HumanObservation::TYPE_NAME,
        serocs::HumanObservation::FINGERPRINT,
    ),
    (
        serocs::HumanState::TYPE_NAME,
        serocs::HumanState::FINGERPRINT,
    ),
    (
        serocs::Prediction::TYPE_NAME,
        serocs::Prediction::FINGERPRINT,
    ),
    (
        serocs::RobotState::TYPE_NAME,
        serocs::RobotState::FINGERPRINT,
    ),
    (
        serocs::RobotCommand::TYPE_NAME,
        serocs::RobotCommand::FINGERPRINT,
    ),
    (serocs::Plan::TYPE_NAME, serocs::Plan::FINGERPRINT),
    (serocs::Safety::TYPE_NAME, serocs::Safety::FINGERPRINT),
    (serocs::Timing::TYPE_NAME, serocs::Timing::FINGERPRINT),
    (serocs::Faults::TYPE_NAME, serocs::Faults::FINGERPRINT),
    (
        serocs::LinkHealth::TYPE_NAME,
        serocs::LinkHealth::FINGERPRINT,
    ),
    (
        serocs::HumanInput::TYPE_NAME,
        serocs::HumanInput::FINGERPRINT,
    ),
    (serocs::Command::TYPE_NAME, serocs::Command::FINGERPRINT),
    (
        serocs::CommandReply::TYPE_NAME,
        serocs::CommandReply::FINGERPRINT,
    ),
];
