//! Fuzzes the XML-RPC call/response parser and the HTTP framing in front of it.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_bridge::ros1::{http, xmlrpc};

fuzz_target!(|data: &[u8]| {
    if let Ok(call) = xmlrpc::parse_call(data) {
        let doc = xmlrpc::encode_call(&call.method, &call.params);
        assert!(xmlrpc::parse_call(doc.as_bytes()).is_ok());
    }
    let _ = xmlrpc::parse_response(data);
    let _ = http::read_message(&mut std::io::BufReader::new(data));
});
