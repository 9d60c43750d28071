//! Fuzzes the TCPROS connection-header decoder and the message decoders fed by it.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_bridge::ros1::header::Header;
use serocs_ros1_msgs::{RosMessage, sensor_msgs, tf2_msgs, visualization_msgs};

fuzz_target!(|data: &[u8]| {
    if let Ok((header, used)) = Header::decode(data) {
        let again = header.encode();
        assert_eq!(Header::decode(&again).map(|(h, _)| h), Ok(header));
        assert!(used <= data.len());
    }
    let _ = tf2_msgs::TFMessage::from_bytes(data);
    let _ = sensor_msgs::JointState::from_bytes(data);
    let _ = visualization_msgs::MarkerArray::from_bytes(data);
});
