//! ROS 1 serialisation of the builtin types (wiki.ros.org/msg): little-endian, no padding,
//! `u32` length prefixes for strings and variable arrays.

/// Why a message body could not be decoded. Offsets are from the start of the body.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The body ended inside a value.
    #[error("truncated at byte {offset} in field `{field}`: needed {needed} more bytes")]
    Truncated {
        /// Where the value started.
        offset: usize,
        /// The field being read (innermost).
        field: &'static str,
        /// Bytes missing.
        needed: usize,
    },
    /// A length prefix claims more elements than bytes remain.
    #[error("length {len} at byte {offset} in field `{field}` exceeds the {remaining} bytes left")]
    BadLength {
        /// Where the prefix is.
        offset: usize,
        /// The field being read.
        field: &'static str,
        /// The claimed count.
        len: u32,
        /// Bytes left after the prefix.
        remaining: usize,
    },
    /// A `string` is not UTF-8 (Rust strings must be).
    #[error("field `{field}` at byte {offset} is not UTF-8")]
    NotUtf8 {
        /// Where the string bytes start.
        offset: usize,
        /// The field being read.
        field: &'static str,
    },
    /// Bytes left over after the whole message.
    #[error("{extra} trailing bytes after the message")]
    Trailing {
        /// How many.
        extra: usize,
    },
}

/// A cursor over a message body that remembers which field it is in, for error messages.
#[derive(Debug)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    field: &'static str,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            pos: 0,
            field: "",
        }
    }

    /// Bytes not consumed yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    /// Reads a named field with `read`, so errors name the innermost field.
    pub fn field<T>(
        &mut self,
        name: &'static str,
        read: impl FnOnce(&mut Self) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        self.field = name;
        read(self)
    }

    /// Takes the next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                field: self.field,
                needed: n - self.remaining(),
            });
        }
        let slice = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(slice)
    }

    /// Reads a `u32` element count and checks that at least `count * min_size` bytes remain.
    pub fn count(&mut self, min_size: usize) -> Result<usize, DecodeError> {
        let offset = self.pos;
        let len = u32::read(self)?;
        let need = (len as usize).saturating_mul(min_size.max(1));
        if need > self.remaining() {
            return Err(DecodeError::BadLength {
                offset,
                field: self.field,
                len,
                remaining: self.remaining(),
            });
        }
        Ok(len as usize)
    }

    /// Fails unless every byte was consumed.
    pub fn finish(&self) -> Result<(), DecodeError> {
        match self.remaining() {
            0 => Ok(()),
            extra => Err(DecodeError::Trailing { extra }),
        }
    }
}

/// ROS 1 serialisation of one value. Generated message structs implement it field by field.
pub trait Wire: Sized {
    /// Encoded size in bytes.
    fn wire_len(&self) -> usize;
    /// Appends the encoding to `out`.
    fn write(&self, out: &mut Vec<u8>);
    /// Decodes one value.
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    /// The smallest encoding of this type, used to bound array counts before allocating.
    const MIN_LEN: usize = 1;
}

macro_rules! wire_number {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn wire_len(&self) -> usize { std::mem::size_of::<$t>() }
            fn write(&self, out: &mut Vec<u8>) { out.extend_from_slice(&self.to_le_bytes()); }
            fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
                let b = r.take(std::mem::size_of::<$t>())?;
                Ok(<$t>::from_le_bytes(b.try_into().expect("length checked")))
            }
            const MIN_LEN: usize = std::mem::size_of::<$t>();
        }
    )*};
}
wire_number!(i8, u8, i16, u16, i32, u32, i64, u64, f32, f64);

impl Wire for bool {
    fn wire_len(&self) -> usize {
        1
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.push(u8::from(*self));
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(r.take(1)?[0] != 0)
    }
}

impl Wire for String {
    fn wire_len(&self) -> usize {
        4 + self.len()
    }
    fn write(&self, out: &mut Vec<u8>) {
        (self.len() as u32).write(out);
        out.extend_from_slice(self.as_bytes());
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let len = r.count(1)?;
        let offset = r.pos;
        let bytes = r.take(len)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| DecodeError::NotUtf8 {
            offset,
            field: r.field,
        })
    }
    const MIN_LEN: usize = 4;
}

impl<T: Wire> Wire for Vec<T> {
    fn wire_len(&self) -> usize {
        4 + self.iter().map(Wire::wire_len).sum::<usize>()
    }
    fn write(&self, out: &mut Vec<u8>) {
        (self.len() as u32).write(out);
        for item in self {
            item.write(out);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let count = r.count(T::MIN_LEN)?;
        let mut items = Vec::with_capacity(count);
        for _ in 0..count {
            items.push(T::read(r)?);
        }
        Ok(items)
    }
    const MIN_LEN: usize = 4;
}

impl<T: Wire + Default + Copy, const N: usize> Wire for [T; N] {
    fn wire_len(&self) -> usize {
        self.iter().map(Wire::wire_len).sum()
    }
    fn write(&self, out: &mut Vec<u8>) {
        for item in self {
            item.write(out);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let mut items = [T::default(); N];
        for item in &mut items {
            *item = T::read(r)?;
        }
        Ok(items)
    }
}

/// ROS `time`: seconds and nanoseconds since the Unix epoch (or since sim start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds, below 1e9.
    pub nsec: u32,
}

impl Time {
    /// The time `seconds` after the epoch (negative clamps to 0).
    pub fn from_secs_f64(seconds: f64) -> Self {
        let s = seconds.max(0.0);
        let sec = s.floor();
        let nsec = ((s - sec) * 1e9).round().min(999_999_999.0);
        Self {
            sec: sec as u32,
            nsec: nsec as u32,
        }
    }

    /// Seconds as a float.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nsec) * 1e-9
    }
}

/// ROS `duration`: signed seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nsec: i32,
}

impl Wire for Time {
    fn wire_len(&self) -> usize {
        8
    }
    fn write(&self, out: &mut Vec<u8>) {
        self.sec.write(out);
        self.nsec.write(out);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            sec: u32::read(r)?,
            nsec: u32::read(r)?,
        })
    }
    const MIN_LEN: usize = 8;
}

impl Wire for Duration {
    fn wire_len(&self) -> usize {
        8
    }
    fn write(&self, out: &mut Vec<u8>) {
        self.sec.write(out);
        self.nsec.write(out);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            sec: i32::read(r)?,
            nsec: i32::read(r)?,
        })
    }
    const MIN_LEN: usize = 8;
}
