//! Hostile bytes through every generated ROS 1 decoder of the serocs LCM types; what decodes
//! must re-encode to ROS 1 bytes of the same length and encode to LCM (the replay path).
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::lcm_ros1::run(data));
