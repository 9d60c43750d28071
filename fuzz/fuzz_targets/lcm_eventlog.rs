//! Hostile `.lcmlog` bytes through the event-log reader: resync, bounds, no panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_bridge::lcm::EventLogReader;

fuzz_target!(|data: &[u8]| {
    let mut r = EventLogReader::with_max_data(data, 1 << 20);
    let mut n = 0usize;
    for e in r.by_ref() {
        let e = e.expect("reading a slice cannot fail");
        assert!(!e.channel.is_empty() && e.data.len() <= 1 << 20);
        n += 28 + e.channel.len() + e.data.len();
    }
    assert_eq!(n as u64 + r.skipped_bytes(), data.len() as u64);
});
