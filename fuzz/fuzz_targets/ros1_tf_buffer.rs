//! Fuzzes the TF buffer with hostile `/tf` and `/tf_static` input: the bytes as a TFMessage
//! (the wire form the listener decodes), then as a stream of transforms over a small set of
//! frame names with special values (NaN, inf, zero and non-unit quaternions, self parents,
//! loops, repeated and out-of-order stamps), followed by every lookup between held frames.
//! It must never panic, the frame table and histories stay within their limits, and every
//! stored-or-refused transform is counted.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::ros1_tf_buffer::run(data));
