//! Hostile bytes through every generated ROS 1 decoder of the serocs LCM types; what decodes
//! must re-encode to ROS 1 bytes of the same length and encode to LCM (the replay path).
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_lcm_types::serocs::*;
use serocs_lcm_types::Ros1Message;

fn check<T: Ros1Message>(data: &[u8]) {
    if let Ok(m) = T::from_ros1(data) {
        let again = m.to_ros1().expect("a decoded message re-encodes");
        assert_eq!(again.len(), data.len());
        m.encode().expect("a decoded message encodes to LCM");
    }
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
