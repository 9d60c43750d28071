//! The LCM wire encoding used by the generated types (`docs/content/lcm-type-ref.md`): big-endian
//! primitives, strings as an int32 length counting the NUL, arrays with no length prefix.
//!
//! [`Reader`] takes hostile input: every read is bounds-checked, array lengths are checked against
//! the bytes left before anything is allocated, nesting depth is capped, and every failure is a
//! [`DecodeError`] naming the field and byte offset — never a panic.

use thiserror::Error;

use crate::cursor::Cursor;

/// The deepest struct nesting [`Reader`] follows (guards self-recursive types against stack
/// exhaustion by a crafted message).
pub const MAX_NESTING_DEPTH: u32 = 64;

/// When an array's elements may take zero bytes each (rows whose inner dimension is a variable),
/// at most this many are accepted, so an absurd length cannot allocate unbounded memory.
pub const MAX_EMPTY_ELEMENTS: usize = 1 << 16;

/// Why a message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// The input ended inside a field.
    #[error("truncated at byte {offset} reading {field}: need {need} more bytes, {have} left")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Byte offset where the read started.
        offset: usize,
        /// Bytes the field needs.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// The first 8 bytes are not this type's fingerprint.
    #[error("fingerprint {found:#018x} is not {type_name} ({expected:#018x})")]
    WrongFingerprint {
        /// The type asked for.
        type_name: &'static str,
        /// Its fingerprint.
        expected: u64,
        /// What the message carried.
        found: u64,
    },
    /// An array length member is negative.
    #[error("array {field} at byte {offset} has negative length {len}")]
    NegativeLength {
        /// The array.
        field: &'static str,
        /// Where its elements start.
        offset: usize,
        /// The length read.
        len: i64,
    },
    /// An array or string claims more elements than the remaining bytes can hold.
    #[error(
        "{field} at byte {offset} claims {len} elements, more than the {have} bytes left allow"
    )]
    AbsurdLength {
        /// The array or string.
        field: &'static str,
        /// Where it starts.
        offset: usize,
        /// The claimed length.
        len: i64,
        /// Bytes left.
        have: usize,
    },
    /// A ROS 1 array's element count disagrees with the LCM length members it was flattened
    /// from (see [`crate::ros1`]).
    #[error(
        "array {field} at byte {offset} holds {count} elements, its length members say {expected}"
    )]
    CountMismatch {
        /// The array.
        field: &'static str,
        /// Where its count is.
        offset: usize,
        /// The count on the wire.
        count: u64,
        /// The product of its dimensions.
        expected: u64,
    },
    /// A string is not NUL-terminated, has length 0, or is not UTF-8.
    #[error("string {field} at byte {offset} is malformed: {why}")]
    BadString {
        /// The string member.
        field: &'static str,
        /// Where it starts.
        offset: usize,
        /// What is wrong.
        why: &'static str,
    },
    /// Nested structs deeper than [`MAX_NESTING_DEPTH`].
    #[error("{field} at byte {offset} nests deeper than {MAX_NESTING_DEPTH} structs")]
    TooDeep {
        /// The member that went too deep.
        field: &'static str,
        /// Where.
        offset: usize,
    },
    /// Bytes left over after the message.
    #[error("{type_name}: {extra} bytes left over after the message")]
    TrailingBytes {
        /// The type decoded.
        type_name: &'static str,
        /// How many bytes were left.
        extra: usize,
    },
}

/// Why a message could not be encoded (the Rust value breaks an LCM rule).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// A variable array's length differs from its length member.
    #[error("array {field} has {actual} elements but its length member says {expected}")]
    LengthMismatch {
        /// The array.
        field: &'static str,
        /// The length member's value.
        expected: i64,
        /// The array's length.
        actual: usize,
    },
    /// A string holds a NUL byte, which the wire format cannot carry.
    #[error("string {field} contains a NUL byte")]
    NulInString {
        /// The string member.
        field: &'static str,
    },
    /// A string (or, in the ROS 1 form, an array) longer than its length field can describe.
    #[error("string or array {field} is too long ({len} bytes or elements)")]
    StringTooLong {
        /// The string member.
        field: &'static str,
        /// Its length.
        len: usize,
    },
}

/// Appends big-endian LCM values to a byte vector.
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// A writer appending to `buf`.
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        Self { buf }
    }
    /// Writes an `int8_t`.
    pub fn i8(&mut self, v: i8) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes an `int16_t`.
    pub fn i16(&mut self, v: i16) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes an `int32_t`.
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes an `int64_t`.
    pub fn i64(&mut self, v: i64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes a `float`.
    pub fn f32(&mut self, v: f32) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes a `double`.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes a `boolean` (0 or 1).
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// Writes a `byte`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Writes an array of `int8_t`.
    pub fn i8_slice(&mut self, v: &[i8]) {
        self.buf.extend(v.iter().map(|&x| x as u8));
    }
    /// Writes an array of `int16_t`.
    pub fn i16_slice(&mut self, v: &[i16]) {
        self.buf.reserve(v.len() * 2);
        v.iter()
            .for_each(|x| self.buf.extend_from_slice(&x.to_be_bytes()));
    }
    /// Writes an array of `int32_t`.
    pub fn i32_slice(&mut self, v: &[i32]) {
        self.buf.reserve(v.len() * 4);
        v.iter()
            .for_each(|x| self.buf.extend_from_slice(&x.to_be_bytes()));
    }
    /// Writes an array of `int64_t`.
    pub fn i64_slice(&mut self, v: &[i64]) {
        self.buf.reserve(v.len() * 8);
        v.iter()
            .for_each(|x| self.buf.extend_from_slice(&x.to_be_bytes()));
    }
    /// Writes an array of `float`.
    pub fn f32_slice(&mut self, v: &[f32]) {
        self.buf.reserve(v.len() * 4);
        v.iter()
            .for_each(|x| self.buf.extend_from_slice(&x.to_be_bytes()));
    }
    /// Writes an array of `double`.
    pub fn f64_slice(&mut self, v: &[f64]) {
        self.buf.reserve(v.len() * 8);
        v.iter()
            .for_each(|x| self.buf.extend_from_slice(&x.to_be_bytes()));
    }
    /// Writes an array of `byte`.
    pub fn u8_slice(&mut self, v: &[u8]) {
        self.buf.extend_from_slice(v);
    }
    /// Writes an array of `boolean`.
    pub fn bool_slice(&mut self, v: &[bool]) {
        self.buf.extend(v.iter().map(|&x| u8::from(x)));
    }
    /// Writes a `string`: int32 length including the NUL, the bytes, the NUL.
    pub fn string(&mut self, field: &'static str, s: &str) -> Result<(), EncodeError> {
        if s.as_bytes().contains(&0) {
            return Err(EncodeError::NulInString { field });
        }
        let len = i32::try_from(s.len() + 1).map_err(|_| EncodeError::StringTooLong {
            field,
            len: s.len(),
        })?;
        self.i32(len);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        Ok(())
    }
    /// Checks that a variable array has as many elements as its length member says.
    pub fn check_len(
        &mut self,
        field: &'static str,
        expected: i64,
        actual: usize,
    ) -> Result<(), EncodeError> {
        if usize::try_from(expected).ok() == Some(actual) {
            Ok(())
        } else {
            Err(EncodeError::LengthMismatch {
                field,
                expected,
                actual,
            })
        }
    }
}

/// Reads big-endian LCM values from a byte slice, bounds-checked.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    cur: Cursor<'a>,
    depth: u32,
}

macro_rules! read_be {
    ($name:ident, $t:ty, $n:expr, $doc:expr) => {
        #[doc = $doc]
        pub fn $name(&mut self, field: &'static str) -> Result<$t, DecodeError> {
            let b = self.cur.take(field, $n)?;
            let mut a = [0u8; $n];
            a.copy_from_slice(b);
            Ok(<$t>::from_be_bytes(a))
        }
    };
}

macro_rules! read_be_array {
    ($vec:ident, $arr:ident, $t:ty, $n:expr, $what:expr) => {
        #[doc = concat!("Reads `n` ", $what, " values, bounds-checked once.")]
        pub fn $vec(&mut self, field: &'static str, n: usize) -> Result<Vec<$t>, DecodeError> {
            let bytes = n.checked_mul($n).ok_or(DecodeError::AbsurdLength {
                field,
                offset: self.cur.position(),
                len: n as i64,
                have: self.remaining(),
            })?;
            let b = self.cur.take(field, bytes)?;
            Ok(b.chunks_exact($n)
                .map(|c| {
                    let mut a = [0u8; $n];
                    a.copy_from_slice(c);
                    <$t>::from_be_bytes(a)
                })
                .collect())
        }

        #[doc = concat!("Reads a fixed array of ", $what, " values, bounds-checked once.")]
        pub fn $arr<const N: usize>(
            &mut self,
            field: &'static str,
        ) -> Result<[$t; N], DecodeError> {
            let b = self.cur.take(field, N * $n)?;
            let mut out = [<$t>::default(); N];
            for (o, c) in out.iter_mut().zip(b.chunks_exact($n)) {
                let mut a = [0u8; $n];
                a.copy_from_slice(c);
                *o = <$t>::from_be_bytes(a);
            }
            Ok(out)
        }
    };
}

impl<'a> Reader<'a> {
    /// A reader over `buf`, starting at its first byte.
    pub fn new(buf: &'a [u8]) -> Self {
        Self {
            cur: Cursor::new(buf),
            depth: 0,
        }
    }

    /// Bytes consumed so far.
    pub fn position(&self) -> usize {
        self.cur.position()
    }

    /// Bytes not yet consumed.
    pub fn remaining(&self) -> usize {
        self.cur.remaining()
    }

    read_be!(i8, i8, 1, "Reads an `int8_t`.");
    read_be!(i16, i16, 2, "Reads an `int16_t`.");
    read_be!(i32, i32, 4, "Reads an `int32_t`.");
    read_be!(i64, i64, 8, "Reads an `int64_t`.");
    read_be!(
        u64,
        u64,
        8,
        "Reads 8 bytes as an unsigned integer (a fingerprint)."
    );
    read_be!(f32, f32, 4, "Reads a `float`.");
    read_be!(f64, f64, 8, "Reads a `double`.");
    read_be!(u8, u8, 1, "Reads a `byte`.");

    read_be_array!(i8_vec, i8_array, i8, 1, "`int8_t`");
    read_be_array!(i16_vec, i16_array, i16, 2, "`int16_t`");
    read_be_array!(i32_vec, i32_array, i32, 4, "`int32_t`");
    read_be_array!(i64_vec, i64_array, i64, 8, "`int64_t`");
    read_be_array!(f32_vec, f32_array, f32, 4, "`float`");
    read_be_array!(f64_vec, f64_array, f64, 8, "`double`");
    read_be_array!(u8_vec, u8_array, u8, 1, "`byte`");

    /// Reads `n` `boolean`s (non-zero is true).
    pub fn bool_vec(&mut self, field: &'static str, n: usize) -> Result<Vec<bool>, DecodeError> {
        Ok(self.u8_vec(field, n)?.into_iter().map(|b| b != 0).collect())
    }

    /// Reads `N` `boolean`s (non-zero is true).
    pub fn bool_array<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[bool; N], DecodeError> {
        Ok(self.u8_array::<N>(field)?.map(|b| b != 0))
    }

    /// Reads a `boolean`. Any non-zero byte is true, as liblcm's C decoder treats it.
    pub fn bool(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        Ok(self.u8(field)? != 0)
    }

    /// Reads a `string`, requiring the NUL terminator and UTF-8.
    pub fn string(&mut self, field: &'static str) -> Result<String, DecodeError> {
        let offset = self.cur.position();
        let len = self.i32(field)?;
        if len <= 0 {
            return Err(DecodeError::BadString {
                field,
                offset,
                why: "length is not positive",
            });
        }
        let len = len as usize;
        if len > self.remaining() {
            return Err(DecodeError::AbsurdLength {
                field,
                offset,
                len: len as i64,
                have: self.remaining(),
            });
        }
        let bytes = self.cur.take(field, len)?;
        let (text, nul) = bytes.split_at(len - 1);
        if nul != [0] {
            return Err(DecodeError::BadString {
                field,
                offset,
                why: "no NUL terminator",
            });
        }
        if text.contains(&0) {
            return Err(DecodeError::BadString {
                field,
                offset,
                why: "NUL inside the string",
            });
        }
        String::from_utf8(text.to_vec()).map_err(|_| DecodeError::BadString {
            field,
            offset,
            why: "not UTF-8",
        })
    }

    /// Validates a variable array length read earlier, before its elements are allocated:
    /// non-negative, and not more elements than the remaining bytes can hold at `min_element_size`
    /// bytes each (or [`MAX_EMPTY_ELEMENTS`] when elements may be empty).
    pub fn array_len(
        &mut self,
        field: &'static str,
        len: i64,
        min_element_size: usize,
    ) -> Result<usize, DecodeError> {
        self.cur.array_len(field, len, min_element_size)
    }

    /// Decodes a nested struct with `f`, counting the nesting depth.
    pub fn nested<T>(
        &mut self,
        field: &'static str,
        f: impl FnOnce(&mut Self) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        if self.depth >= MAX_NESTING_DEPTH {
            return Err(DecodeError::TooDeep {
                field,
                offset: self.cur.position(),
            });
        }
        self.depth += 1;
        let r = f(self);
        self.depth -= 1;
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_follow_the_length_with_nul_rule() {
        let mut buf = Vec::new();
        Writer::new(&mut buf).string("s", "core").unwrap();
        assert_eq!(buf, [0, 0, 0, 5, b'c', b'o', b'r', b'e', 0]);
        assert_eq!(Reader::new(&buf).string("s").unwrap(), "core");
        assert!(matches!(
            Reader::new(&buf[..8]).string("s"),
            Err(DecodeError::AbsurdLength { .. })
        ));
        let mut no_nul = buf.clone();
        no_nul[8] = b'!';
        assert!(matches!(
            Reader::new(&no_nul).string("s"),
            Err(DecodeError::BadString { .. })
        ));
        assert!(matches!(
            Reader::new(&[0, 0, 0, 0]).string("s"),
            Err(DecodeError::BadString { .. })
        ));
        assert_eq!(
            Writer::new(&mut Vec::new()).string("s", "a\0b"),
            Err(EncodeError::NulInString { field: "s" })
        );
    }

    #[test]
    fn array_lengths_are_bounded_by_the_input() {
        let mut r = Reader::new(&[0u8; 16]);
        assert_eq!(r.array_len("a", 2, 8), Ok(2));
        assert!(matches!(
            r.array_len("a", 3, 8),
            Err(DecodeError::AbsurdLength { .. })
        ));
        assert!(matches!(
            r.array_len("a", -1, 8),
            Err(DecodeError::NegativeLength { .. })
        ));
        assert!(matches!(
            r.array_len("a", i64::MAX, 8),
            Err(DecodeError::AbsurdLength { .. })
        ));
        assert_eq!(r.array_len("a", 1000, 0), Ok(1000));
        assert!(r.array_len("a", 1 << 40, 0).is_err());
    }

    #[test]
    fn truncation_names_field_and_offset() {
        let mut r = Reader::new(&[1, 2, 3]);
        assert_eq!(r.i16("x").unwrap(), 0x0102);
        assert_eq!(
            r.i32("y"),
            Err(DecodeError::Truncated {
                field: "y",
                offset: 2,
                need: 4,
                have: 1
            })
        );
    }
}
