//! The bounds-checked position in an input slice that both decoders (LCM's big-endian
//! [`Reader`](crate::Reader) and ROS 1's little-endian [`Ros1Reader`](crate::Ros1Reader)) read
//! through, so "truncated" and "absurd length" mean the same, with the same offsets, in both.

use crate::codec::{DecodeError, MAX_EMPTY_ELEMENTS};

/// A read position in a byte slice.
#[derive(Debug, Clone)]
pub(crate) struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    /// At the first byte of `buf`.
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    /// Bytes consumed so far.
    pub(crate) fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not yet consumed.
    pub(crate) fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// The next `n` bytes, or [`DecodeError::Truncated`] naming `field`.
    pub(crate) fn take(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                field,
                offset: self.pos,
                need: n,
                have: self.remaining(),
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// Checks an element count before anything is allocated for it: negative is an error, and
    /// `len` elements of at least `min_element_size` bytes must fit in what is left (elements
    /// that may take no bytes are capped at [`MAX_EMPTY_ELEMENTS`]).
    pub(crate) fn array_len(
        &self,
        field: &'static str,
        len: i64,
        min_element_size: usize,
    ) -> Result<usize, DecodeError> {
        let offset = self.pos;
        if len < 0 {
            return Err(DecodeError::NegativeLength { field, offset, len });
        }
        let n = usize::try_from(len).map_err(|_| DecodeError::AbsurdLength {
            field,
            offset,
            len,
            have: self.remaining(),
        })?;
        let fits = if min_element_size == 0 {
            n <= MAX_EMPTY_ELEMENTS.max(self.remaining())
        } else {
            n.checked_mul(min_element_size)
                .is_some_and(|b| b <= self.remaining())
        };
        if fits {
            Ok(n)
        } else {
            Err(DecodeError::AbsurdLength {
                field,
                offset,
                len,
                have: self.remaining(),
            })
        }
    }
}
