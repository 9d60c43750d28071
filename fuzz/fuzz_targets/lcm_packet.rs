//! Hostile datagrams through the LC02/LC03 parser and the bounded reassembler.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::lcm_packet::run(data));
