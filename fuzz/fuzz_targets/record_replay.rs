//! Hostile MCAP bytes into `record::replay_from`: must return (possibly an error), never panic
//! nor allocate past the record limit.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::record_replay::run(data));
