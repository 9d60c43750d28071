//! Fuzzes the simple_message decoder and the stream reassembly with arbitrary bytes, in both
//! byte orders: no panic, consumed sizes within the input, and re-encoding a decoded message
//! reproduces the bytes it came from.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::fanuc_decode::run(data));
