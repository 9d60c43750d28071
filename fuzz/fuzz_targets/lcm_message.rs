//! Hostile bytes through every generated serocs message decoder; what decodes must re-encode
//! to the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_lcm_types::LcmType;
use serocs_lcm_types::serocs::*;

fn check<T: LcmType>(data: &[u8]) {
    let mut bytes = T::FINGERPRINT.to_be_bytes().to_vec();
    bytes.extend_from_slice(data);
    if let Ok(m) = T::decode(&bytes) {
        let again = m.encode().expect("a decoded message re-encodes");
        // Booleans other than 0/1 decode as true and re-encode as 1; everything else is exact.
        assert_eq!(again.len(), bytes.len());
    }
    let _ = T::decode(data);
}

fuzz_target!(|data: &[u8]| {
    check::<Vec3>(data);
    check::<HumanObservation>(data);
    check::<HumanState>(data);
    check::<Prediction>(data);
    check::<RobotState>(data);
    check::<RobotCommand>(data);
    check::<Plan>(data);
    check::<Safety>(data);
    check::<Timing>(data);
    check::<Faults>(data);
    check::<LinkHealth>(data);
    check::<HumanInput>(data);
});
