//! Fuzzes the TCPROS connection-header decoder and the message decoders fed by it.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::ros1_header::run(data));
