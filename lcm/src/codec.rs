//! LCM's binary encoding: big-endian primitives, a message prefixed by its
//! 64-bit fingerprint, nested structs without theirs, arrays as their
//! elements in row-major order (a variable dimension's length is an
//! earlier member), strings as an int32 length that counts the closing NUL,
//! the bytes, and the NUL; booleans as one byte.

/// Why bytes could not be decoded. Each variant is a counter's reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("message ends early (needed {needed} more bytes at offset {at})")]
    /// The message ends before a value.
    Truncated {
        /// Where the value starts (bytes).
        at: usize,
        /// How many more bytes it needs.
        needed: usize,
    },
    #[error("fingerprint {found:#018x} is not this type's {expected:#018x}")]
    /// Another type's message (or garbage).
    Fingerprint {
        /// This type's fingerprint.
        expected: u64,
        /// The message's first 8 bytes.
        found: u64,
    },
    #[error("negative length {0}")]
    /// A length member below zero.
    NegativeLength(i64),
    #[error("length {0} exceeds what the message can hold")]
    /// A length member that claims more elements than the bytes left can hold.
    LengthTooLarge(i64),
    #[error("string without its closing NUL")]
    /// A string whose length is 0 or whose last byte is not NUL.
    StringWithoutNul,
    #[error("string is not UTF-8")]
    /// A string that is not UTF-8.
    StringNotUtf8,
    #[error("{0} trailing bytes after the message")]
    /// Bytes left over after the message.
    Trailing(usize),
    #[error("arrays that share a length member disagree")]
    /// Arrays that share a length member disagree on it.
    LengthMismatch,
}

/// The longest string an LCM message carries (its length counts the NUL).
const MAX_STRING: usize = i32::MAX as usize - 1;

/// Appends LCM-encoded values to a buffer (reused: no allocation once it
/// has grown to a message's size).
#[derive(Debug)]
pub struct Encoder<'a> {
    /// The buffer values are appended to.
    pub buf: &'a mut Vec<u8>,
}

impl Encoder<'_> {
    /// An `int8_t`.
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    /// A `byte`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// An `int16_t`, big-endian.
    pub fn i16(&mut self, v: i16) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// An `int32_t`, big-endian.
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// An `int64_t`, big-endian.
    pub fn i64(&mut self, v: i64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// A fingerprint (64 bits, big-endian).
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// A `float`, big-endian IEEE 754.
    pub fn f32(&mut self, v: f32) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// A `double`, big-endian IEEE 754.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// A `boolean`: one byte, 0 or 1.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }
    /// Doubles in order (an array; its length is written elsewhere).
    pub fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
    /// A `string`: int32 length counting the NUL, the bytes, the NUL.
    ///
    /// A string longer than the int32 length can count (2 GiB) is cut to
    /// the longest that fits, at a character boundary, so the message
    /// stays one a decoder reads.
    pub fn string(&mut self, s: &str) {
        let mut n = s.len().min(MAX_STRING);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.i32(i32::try_from(n + 1).unwrap_or(i32::MAX));
        self.buf.extend_from_slice(&s.as_bytes()[..n]);
        self.buf.push(0);
    }
}

/// Reads LCM-encoded values from a byte slice, never past its end.
#[derive(Debug)]
pub struct Decoder<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Decoder<'a> {
    /// Read `data` from its start.
    pub fn new(data: &'a [u8]) -> Self {
        Decoder { data, pos: 0 }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let end = self.pos.checked_add(N).filter(|e| *e <= self.data.len());
        let Some(end) = end else {
            return Err(DecodeError::Truncated { at: self.pos, needed: N - self.remaining() });
        };
        let mut out = [0u8; N];
        out.copy_from_slice(&self.data[self.pos..end]);
        self.pos = end;
        Ok(out)
    }

    /// An `int8_t`.
    pub fn i8(&mut self) -> Result<i8, DecodeError> {
        Ok(self.take::<1>()?[0] as i8)
    }
    /// A `byte`.
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take::<1>()?[0])
    }
    /// An `int16_t`.
    pub fn i16(&mut self) -> Result<i16, DecodeError> {
        Ok(i16::from_be_bytes(self.take()?))
    }
    /// An `int32_t`.
    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_be_bytes(self.take()?))
    }
    /// An `int64_t`.
    pub fn i64(&mut self) -> Result<i64, DecodeError> {
        Ok(i64::from_be_bytes(self.take()?))
    }
    /// A fingerprint.
    pub fn u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_be_bytes(self.take()?))
    }
    /// A `float`.
    pub fn f32(&mut self) -> Result<f32, DecodeError> {
        Ok(f32::from_be_bytes(self.take()?))
    }
    /// A `double`.
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_be_bytes(self.take()?))
    }
    /// Any non-zero byte is true (as LCM's own decoders read it).
    pub fn bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.take::<1>()?[0] != 0)
    }

    /// A length member: non-negative, and no more elements of `elem_size`
    /// bytes than the rest of the message could hold.
    pub fn length(&mut self, n: i64, elem_size: usize) -> Result<usize, DecodeError> {
        if n < 0 {
            return Err(DecodeError::NegativeLength(n));
        }
        let n_us = usize::try_from(n).map_err(|_| DecodeError::LengthTooLarge(n))?;
        if n_us.checked_mul(elem_size.max(1)).is_none_or(|b| b > self.remaining()) {
            return Err(DecodeError::LengthTooLarge(n));
        }
        Ok(n_us)
    }

    /// `n` doubles into `out` (cleared; its capacity is reused).
    pub fn f64s_into(&mut self, n: usize, out: &mut Vec<f64>) -> Result<(), DecodeError> {
        out.clear();
        out.reserve(n);
        for _ in 0..n {
            out.push(self.f64()?);
        }
        Ok(())
    }

    /// A fixed array of `N` doubles.
    pub fn f64_array<const N: usize>(&mut self) -> Result<[f64; N], DecodeError> {
        let mut a = [0.0; N];
        for x in &mut a {
            *x = self.f64()?;
        }
        Ok(a)
    }

    /// A string into `out` (cleared; capacity reused).
    pub fn string_into(&mut self, out: &mut String) -> Result<(), DecodeError> {
        let n = self.i32()? as i64;
        if n <= 0 {
            return Err(if n == 0 { DecodeError::StringWithoutNul } else { DecodeError::NegativeLength(n) });
        }
        let n = self.length(n, 1)?;
        let bytes = &self.data[self.pos..self.pos + n];
        self.pos += n;
        let (body, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(DecodeError::StringWithoutNul);
        }
        let s = std::str::from_utf8(body).map_err(|_| DecodeError::StringNotUtf8)?;
        out.clear();
        out.push_str(s);
        Ok(())
    }

    /// Require that nothing is left.
    pub fn finish(&self) -> Result<(), DecodeError> {
        match self.remaining() {
            0 => Ok(()),
            n => Err(DecodeError::Trailing(n)),
        }
    }
}

/// A message type with an LCM encoding.
pub trait LcmType: Sized {
    /// The type's full LCM name (`package.name`).
    const NAME: &'static str;
    /// The 64-bit fingerprint (lcm-gen's `_get_hash_recursive([])`).
    fn fingerprint() -> u64;
    /// Encode the body (no fingerprint).
    fn encode_body(&self, e: &mut Encoder<'_>);
    /// Decode a body into `self`, reusing its buffers.
    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError>;

    /// The whole message: fingerprint, then body, appended to `buf`.
    fn encode(&self, buf: &mut Vec<u8>) {
        let mut e = Encoder { buf };
        e.u64(Self::fingerprint());
        self.encode_body(&mut e);
    }

    /// Encode into a new vector.
    fn to_bytes(&self) -> Vec<u8> {
        let mut v = Vec::new();
        self.encode(&mut v);
        v
    }

    /// Decode a whole message into `self` (its buffers reused); on error
    /// `self` may be partly overwritten but is never used by callers that
    /// check the result.
    fn decode_into(&mut self, data: &[u8]) -> Result<(), DecodeError> {
        let mut d = Decoder::new(data);
        let found = d.u64()?;
        if found != Self::fingerprint() {
            return Err(DecodeError::Fingerprint { expected: Self::fingerprint(), found });
        }
        self.decode_body_into(&mut d)?;
        d.finish()
    }
}

/// Decode a whole message into a fresh value.
pub fn decode<T: LcmType + Default>(data: &[u8]) -> Result<T, DecodeError> {
    let mut t = T::default();
    t.decode_into(data)?;
    Ok(t)
}
