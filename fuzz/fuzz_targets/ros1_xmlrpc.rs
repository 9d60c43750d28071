//! Fuzzes the XML-RPC call/response parser and the HTTP framing in front of it.
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::ros1_xmlrpc::run(data));
