//! Reassembling simple_message frames from a TCP byte stream, in a fixed buffer.
//!
//! simple_message has no sync marker: frames are found by byte counting alone, so after a bad
//! length field the stream cannot be resynchronised and the caller must drop the connection.
//! A frame with a sane length but an unknown type is skipped; every other decode error is
//! reported and the decoder refuses further input until [`StreamDecoder::reset`].

use super::codec::{ByteOrder, DecodeError, MAX_PACKET, decode, frame_len};
use super::message::Message;

/// Buffer size: one whole maximal packet plus a full read's worth.
const CAPACITY: usize = 2 * MAX_PACKET;

/// Frame reassembly over a fixed `2 × MAX_PACKET` buffer (no allocation after construction).
pub struct StreamDecoder {
    buf: Box<[u8; CAPACITY]>,
    len: usize,
    order: ByteOrder,
    failed: bool,
    skipped: u64,
}

impl StreamDecoder {
    /// An empty decoder for `order`.
    pub fn new(order: ByteOrder) -> Self {
        Self {
            buf: Box::new([0; CAPACITY]),
            len: 0,
            order,
            failed: false,
            skipped: 0,
        }
    }

    /// Forgets buffered bytes and a past error (on a new connection).
    pub fn reset(&mut self) {
        self.len = 0;
        self.failed = false;
    }

    /// Frames of unknown type skipped so far.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The free tail of the buffer to read into; pass the count to [`filled`](Self::filled).
    /// Empty after an error.
    pub fn space(&mut self) -> &mut [u8] {
        if self.failed {
            return &mut [];
        }
        &mut self.buf[self.len..]
    }

    /// Marks `n` bytes of [`space`](Self::space) as received.
    pub fn filled(&mut self, n: usize) {
        self.len = (self.len + n).min(CAPACITY);
    }

    /// Feeds bytes by copying (for tests and in-memory use); returns how many were taken.
    pub fn feed(&mut self, bytes: &[u8]) -> usize {
        let space = self.space();
        let n = space.len().min(bytes.len());
        space[..n].copy_from_slice(&bytes[..n]);
        self.filled(n);
        n
    }

    /// The next whole message, `None` when more bytes are needed, or the error that ends this
    /// stream.
    pub fn next_message(&mut self) -> Option<Result<Message, DecodeError>> {
        loop {
            if self.failed {
                return None;
            }
            let data = &self.buf[..self.len];
            match decode(data, self.order) {
                Ok((msg, n)) => {
                    self.consume(n);
                    return Some(Ok(msg));
                }
                Err(e) if e.is_truncated() => return None,
                Err(DecodeError::UnknownMessageType { .. }) => {
                    let n = frame_len(data, self.order).expect("decode read the length");
                    self.consume(n);
                    self.skipped += 1;
                }
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }

    fn consume(&mut self, n: usize) {
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fanuc::codec::encode_to_vec;
    use crate::fanuc::message::{Body, CommType, JointPosition, Message, ReplyCode};

    #[test]
    fn reassembles_split_and_merged_frames_and_skips_unknown_types() {
        let order = ByteOrder::BigEndian;
        let a = encode_to_vec(&Message::relay_reply(3, ReplyCode::Success), order);
        let mut unknown = encode_to_vec(&Message::stop_trajectory(), order);
        unknown[7] = 77;
        let b = encode_to_vec(
            &Message {
                comm: CommType::Topic,
                body: Body::JointPosition(JointPosition::default()),
            },
            order,
        );
        let stream: Vec<u8> = [a.clone(), unknown, b.clone()].concat();
        let mut d = StreamDecoder::new(order);
        let mut got = Vec::new();
        for chunk in stream.chunks(7) {
            assert_eq!(d.feed(chunk), chunk.len());
            while let Some(m) = d.next_message() {
                got.push(m.unwrap());
            }
        }
        assert_eq!(got.len(), 2);
        assert_eq!(encode_to_vec(&got[0], order), a);
        assert_eq!(encode_to_vec(&got[1], order), b);
        assert_eq!(d.skipped(), 1);
    }

    #[test]
    fn a_2_gib_length_fails_at_once_and_stops_the_stream() {
        let mut d = StreamDecoder::new(ByteOrder::BigEndian);
        d.feed(&[0x7F, 0xFF, 0xFF, 0xFF, 0, 0, 0, 10]);
        assert!(matches!(
            d.next_message(),
            Some(Err(DecodeError::LengthOutOfRange { .. }))
        ));
        assert!(d.next_message().is_none());
        assert!(d.space().is_empty());
        d.reset();
        assert!(!d.space().is_empty());
    }
}
