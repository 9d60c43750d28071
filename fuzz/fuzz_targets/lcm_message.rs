//! Hostile bytes through every generated serocs message decoder; what decodes must re-encode
//! to the same bytes.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::lcm_message::run(data));
