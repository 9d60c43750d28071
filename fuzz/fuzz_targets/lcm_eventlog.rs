//! Hostile `.lcmlog` bytes through the event-log reader: resync, bounds, no panic.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::lcm_eventlog::run(data));
