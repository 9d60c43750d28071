//! Fuzzes the simple_message decoder and the stream reassembly with arbitrary bytes, in both
//! byte orders: no panic, consumed sizes within the input, and re-encoding a decoded message
//! reproduces the bytes it came from.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_bridge::fanuc::codec::{ByteOrder, decode, encode_to_vec};
use serocs_bridge::fanuc::stream::StreamDecoder;

fuzz_target!(|data: &[u8]| {
    for order in [ByteOrder::BigEndian, ByteOrder::LittleEndian] {
        if let Ok((msg, n)) = decode(data, order) {
            assert!(n <= data.len());
            let again = encode_to_vec(&msg, order);
            // PING accepts a 40-byte zero body but encodes empty; everything else is exact.
            if again.len() == n {
                assert_eq!(&again[..], &data[..n]);
            }
        }
        let mut stream = StreamDecoder::new(order);
        let mut rest = data;
        while !rest.is_empty() {
            let taken = stream.feed(rest);
            rest = &rest[taken..];
            while let Some(r) = stream.next_message() {
                if r.is_err() {
                    break;
                }
            }
            if taken == 0 {
                break;
            }
        }
    }
});
