//! Hostile MCAP bytes into `record::replay_from`: must return (possibly an error), never panic
//! nor allocate past the record limit.
#![no_main]

use std::io::Cursor;
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use serocs_bridge::record::{ReplayOptions, SimClock, replay_from};

fuzz_target!(|data: &[u8]| {
    let options = ReplayOptions {
        speed: f64::INFINITY,
        ..ReplayOptions::default()
    };
    let _ = replay_from(
        Cursor::new(data),
        Path::new("fuzz.mcap"),
        &options,
        &mut SimClock::default(),
        |m| {
            let _ = (m.topic.len(), m.data.len(), m.definition.len());
            Ok::<(), std::io::Error>(())
        },
    );
});
