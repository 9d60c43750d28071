//! The trait every generated LCM type implements.

use crate::codec::{DecodeError, EncodeError, Reader, Writer};

/// An LCM struct with its generated codec. A top-level message is the 8-byte big-endian
/// [`FINGERPRINT`](Self::FINGERPRINT) followed by the body; nested structs have no fingerprint.
pub trait LcmType: Sized {
    /// `package.name`, e.g. `serocs.plan_t`.
    const TYPE_NAME: &'static str;
    /// The struct's own hash before nested types are folded in (lcm-gen's C base constant).
    const BASE_HASH: u64;
    /// lcm-gen's recursive fingerprint, the first 8 bytes of a message.
    const FINGERPRINT: u64;
    /// The fewest bytes a body can take (all variable arrays empty, strings empty).
    const MIN_BODY_SIZE: usize;

    /// Appends the members without the fingerprint.
    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError>;
    /// Reads the members without the fingerprint.
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    /// The body's size in bytes.
    fn body_size(&self) -> usize;

    /// The whole message's size: fingerprint plus body.
    fn encoded_size(&self) -> usize {
        8 + self.body_size()
    }

    /// Appends the whole message (fingerprint and body) to `out`. On error `out` is left as it was.
    fn encode_into(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let start = out.len();
        out.reserve(self.encoded_size());
        out.extend_from_slice(&Self::FINGERPRINT.to_be_bytes());
        let r = self.encode_body(&mut Writer::new(out));
        if r.is_err() {
            out.truncate(start);
        }
        r
    }

    /// The whole message as a new vector.
    fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut out = Vec::with_capacity(self.encoded_size());
        self.encode_into(&mut out)?;
        Ok(out)
    }

    /// Decodes a whole message, checking the fingerprint and that no bytes are left over.
    fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(bytes);
        let found = r.u64("fingerprint")?;
        if found != Self::FINGERPRINT {
            return Err(DecodeError::WrongFingerprint {
                type_name: Self::TYPE_NAME,
                expected: Self::FINGERPRINT,
                found,
            });
        }
        let v = Self::decode_body(&mut r)?;
        if r.remaining() != 0 {
            return Err(DecodeError::TrailingBytes {
                type_name: Self::TYPE_NAME,
                extra: r.remaining(),
            });
        }
        Ok(v)
    }
}

/// The fingerprint a message starts with, if it has 8 bytes (for dispatching on type).
pub fn fingerprint_of(message: &[u8]) -> Option<u64> {
    let b: [u8; 8] = message.get(..8)?.try_into().ok()?;
    Some(u64::from_be_bytes(b))
}
