//! The TCPROS connection header (wiki.ros.org/ROS/Connection%20Header, notes §6.1):
//! `u32 total_len`, then repeated `u32 field_len` + `key=value`, little-endian. Each field is
//! split at its first `=`; values may contain `=` and may be empty.
//!
//! Bounded: a header over [`MAX_HEADER`] bytes is refused before anything is allocated.

use std::io::{self, Read, Write};

/// Largest connection header accepted (the longest `message_definition` serocs meets is ~4 KB).
pub const MAX_HEADER: usize = 256 * 1024;

/// Why a connection header was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HeaderError {
    /// The announced total length exceeds [`MAX_HEADER`].
    #[error("header length {0} exceeds {MAX_HEADER}")]
    TooLong(u32),
    /// A field runs past the end of the header.
    #[error("field at byte {offset} claims {len} bytes, only {remaining} left")]
    FieldOverrun {
        /// Where the field's length prefix is.
        offset: usize,
        /// Its claimed length.
        len: u32,
        /// Bytes after the prefix.
        remaining: usize,
    },
    /// Fewer than 4 bytes left for a field length.
    #[error("truncated field length at byte {0}")]
    Truncated(usize),
    /// A field without `=`.
    #[error("field at byte {0} has no '='")]
    NoEquals(usize),
    /// A field that is not UTF-8.
    #[error("field at byte {0} is not UTF-8")]
    NotUtf8(usize),
}

/// A decoded connection header: its fields in wire order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Header {
    /// `(key, value)` pairs.
    pub fields: Vec<(String, String)>,
}

impl Header {
    /// A header from pairs.
    pub fn new<K: Into<String>, V: Into<String>>(pairs: impl IntoIterator<Item = (K, V)>) -> Self {
        Self {
            fields: pairs
                .into_iter()
                .map(|(k, v)| (k.into(), v.into()))
                .collect(),
        }
    }

    /// The value of `key` (the last one when repeated).
    pub fn get(&self, key: &str) -> Option<&str> {
        self.fields
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Encodes with the total-length prefix.
    pub fn encode(&self) -> Vec<u8> {
        let body: usize = self
            .fields
            .iter()
            .map(|(k, v)| 4 + k.len() + 1 + v.len())
            .sum();
        let mut out = Vec::with_capacity(4 + body);
        out.extend_from_slice(&(body as u32).to_le_bytes());
        for (k, v) in &self.fields {
            out.extend_from_slice(&((k.len() + 1 + v.len()) as u32).to_le_bytes());
            out.extend_from_slice(k.as_bytes());
            out.push(b'=');
            out.extend_from_slice(v.as_bytes());
        }
        out
    }

    /// Decodes the fields after the total-length prefix.
    pub fn decode_body(body: &[u8]) -> Result<Self, HeaderError> {
        let mut fields = Vec::new();
        let mut pos = 0;
        while pos < body.len() {
            if body.len() - pos < 4 {
                return Err(HeaderError::Truncated(pos));
            }
            let len = u32::from_le_bytes(body[pos..pos + 4].try_into().expect("4 bytes"));
            let remaining = body.len() - pos - 4;
            if len as usize > remaining {
                return Err(HeaderError::FieldOverrun {
                    offset: pos,
                    len,
                    remaining,
                });
            }
            let field = &body[pos + 4..pos + 4 + len as usize];
            let eq = field
                .iter()
                .position(|&b| b == b'=')
                .ok_or(HeaderError::NoEquals(pos))?;
            let key = std::str::from_utf8(&field[..eq]).map_err(|_| HeaderError::NotUtf8(pos))?;
            let value =
                std::str::from_utf8(&field[eq + 1..]).map_err(|_| HeaderError::NotUtf8(pos))?;
            fields.push((key.to_string(), value.to_string()));
            pos += 4 + len as usize;
        }
        Ok(Self { fields })
    }

    /// Decodes a whole header, prefix included; returns the header and the bytes it used.
    pub fn decode(bytes: &[u8]) -> Result<(Self, usize), HeaderError> {
        if bytes.len() < 4 {
            return Err(HeaderError::Truncated(0));
        }
        let total = u32::from_le_bytes(bytes[..4].try_into().expect("4 bytes"));
        if total as usize > MAX_HEADER {
            return Err(HeaderError::TooLong(total));
        }
        let end = 4 + total as usize;
        if bytes.len() < end {
            return Err(HeaderError::FieldOverrun {
                offset: 0,
                len: total,
                remaining: bytes.len() - 4,
            });
        }
        Ok((Self::decode_body(&bytes[4..end])?, end))
    }

    /// Reads a header from a stream (bounded by [`MAX_HEADER`]).
    pub fn read_from(r: &mut impl Read) -> io::Result<Self> {
        let mut len = [0u8; 4];
        r.read_exact(&mut len)?;
        let total = u32::from_le_bytes(len);
        if total as usize > MAX_HEADER {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                HeaderError::TooLong(total),
            ));
        }
        let mut body = vec![0; total as usize];
        r.read_exact(&mut body)?;
        Self::decode_body(&body).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
    }

    /// Writes the encoded header.
    pub fn write_to(&self, w: &mut impl Write) -> io::Result<()> {
        w.write_all(&self.encode())?;
        w.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn golden_bytes_from_the_spec() {
        let h = Header::new([("topic", "/tf"), ("md5sum", "*")]);
        let bytes = h.encode();
        let mut want = vec![25, 0, 0, 0];
        want.extend_from_slice(&[9, 0, 0, 0]);
        want.extend_from_slice(b"topic=/tf");
        want.extend_from_slice(&[8, 0, 0, 0]);
        want.extend_from_slice(b"md5sum=*");
        assert_eq!(bytes, want);
        assert_eq!(Header::decode(&bytes).unwrap(), (h, bytes.len()));
    }

    #[test]
    fn splits_at_the_first_equals_and_keeps_empty_values() {
        let mut body = Vec::new();
        for f in [&b"message_definition="[..], b"error=a=b=c"] {
            body.extend_from_slice(&(f.len() as u32).to_le_bytes());
            body.extend_from_slice(f);
        }
        let h = Header::decode_body(&body).unwrap();
        assert_eq!(h.get("message_definition"), Some(""));
        assert_eq!(h.get("error"), Some("a=b=c"));
    }

    #[test]
    fn hostile_headers_are_errors() {
        assert_eq!(
            Header::decode(&u32::MAX.to_le_bytes()),
            Err(HeaderError::TooLong(u32::MAX))
        );
        let mut b = vec![8, 0, 0, 0, 100, 0, 0, 0, b'a', b'=', 0, 0];
        assert!(matches!(
            Header::decode(&b),
            Err(HeaderError::FieldOverrun { .. })
        ));
        b = vec![5, 0, 0, 0, 1, 0, 0, 0, b'a'];
        assert_eq!(Header::decode(&b), Err(HeaderError::NoEquals(0)));
        let mut r: &[u8] = &[0xff, 0xff, 0xff, 0x7f];
        assert!(Header::read_from(&mut r).is_err());
    }

    proptest! {
        #[test]
        fn round_trips(fields in prop::collection::vec(("[a-z_]{1,10}", "[ -~]{0,20}"), 0..8)) {
            let h = Header::new(fields);
            let bytes = h.encode();
            prop_assert_eq!(Header::decode(&bytes).unwrap(), (h, bytes.len()));
        }

        #[test]
        fn garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
            let _ = Header::decode(&bytes);
        }
    }
}
