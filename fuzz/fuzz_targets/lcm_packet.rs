//! Hostile datagrams through the LC02/LC03 parser and the bounded reassembler.
#![no_main]

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use libfuzzer_sys::fuzz_target;
use serocs_bridge::lcm::packet::Packet;
use serocs_bridge::lcm::reassembly::{Reassembler, ReassemblyLimits};

fuzz_target!(|data: &[u8]| {
    let limits = ReassemblyLimits { max_total_bytes: 1 << 20, max_message_size: 1 << 20, ..Default::default() };
    let mut r = Reassembler::new(limits);
    let t0 = Instant::now();
    // Treat the input as a sequence of length-prefixed datagrams from a few senders.
    let mut rest = data;
    let mut i = 0u64;
    while rest.len() >= 3 {
        let n = usize::from(u16::from_be_bytes([rest[0], rest[1]])).min(rest.len() - 3);
        let sender = SocketAddr::from(([127, 0, 0, 1], u16::from(rest[2] % 4)));
        let dg = &rest[3..3 + n];
        if let Ok(Packet::Fragment(f)) = Packet::parse(dg) {
            let _ = r.push(sender, &f, t0 + Duration::from_millis(i * 100));
        }
        assert!(r.held_bytes() <= 1 << 20);
        rest = &rest[3 + n..];
        i += 1;
    }
});
