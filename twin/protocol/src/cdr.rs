//! A small, bounded CDR (OMG XCDR1, little endian, as ROS 2 writes it) reader and writer.
//!
//! Written here rather than taken from the `cdr` crate because that crate allocates a string's
//! or byte sequence's announced length before checking it against the input: a garbage length
//! from the network asks for up to 4 GiB. Here every length is checked against the bytes left
//! before anything is allocated, and encoding appends to a reused buffer without allocating.

use crate::error::DecodeError;

/// The ROS 2 encapsulation header: CDR, little endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Appends CDR to a buffer; alignment counts from the end of the encapsulation header.
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
    origin: usize,
}

impl<'a> Writer<'a> {
    /// Clears `buf` and writes the encapsulation header.
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&CDR_LE_HEADER);
        Writer { buf, origin: 4 }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - self.origin).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A fixed-size array (`float64[N]` in ROS IDL): no length prefix.
    pub fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }

    /// A sequence of doubles (`float64[]`): a u32 count, then the values.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        self.f64s(v);
    }

    /// A string: u32 length including the terminating NUL, the bytes, the NUL.
    pub fn str(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
}

/// Reads CDR from a byte slice, every read checked against what is left.
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Checks the encapsulation header (CDR little or big endian are named; only little endian
    /// is read, as every ROS 2 implementation writes on the hardware it runs on).
    pub fn new(bytes: &'a [u8]) -> Result<Self, DecodeError> {
        if bytes.len() < 4 {
            return Err(DecodeError::Truncated {
                at: 0,
                need: 4,
                left: bytes.len(),
            });
        }
        if bytes[0..2] != CDR_LE_HEADER[0..2] {
            return Err(DecodeError::Encapsulation([bytes[0], bytes[1]]));
        }
        Ok(Reader { bytes, pos: 4 })
    }

    /// Offset of the next byte to read, from the start of the input.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                at: self.pos,
                need: n,
                left: self.remaining(),
            });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn align(&mut self, n: usize) -> Result<(), DecodeError> {
        let pad = (n - (self.pos - 4) % n) % n;
        self.take(pad).map(|_| ())
    }

    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }

    pub fn bool(&mut self) -> Result<bool, DecodeError> {
        let at = self.pos;
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(DecodeError::InvalidBool { at, value }),
        }
    }

    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        self.align(4)?;
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(self.u32()? as i32)
    }

    pub fn u64(&mut self) -> Result<u64, DecodeError> {
        self.align(8)?;
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(self.u64()?))
    }

    /// A fixed-size array of doubles.
    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        for v in out.iter_mut() {
            *v = self.f64()?;
        }
        Ok(out)
    }

    /// A sequence count, checked against the bytes left for elements of at least `min_size`.
    pub fn seq_len(&mut self, min_size: usize) -> Result<usize, DecodeError> {
        let at = self.pos;
        let n = self.u32()? as usize;
        if n.saturating_mul(min_size.max(1)) > self.remaining() {
            return Err(DecodeError::Truncated {
                at,
                need: n.saturating_mul(min_size.max(1)),
                left: self.remaining(),
            });
        }
        Ok(n)
    }

    /// A sequence of doubles of exactly `N` entries (a JointState of the Panda's joints).
    pub fn f64_seq_exact<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[f64; N], DecodeError> {
        let at = self.pos;
        let n = self.seq_len(8)?;
        if n != N {
            return Err(DecodeError::Length {
                field,
                at,
                expected: N,
                got: n,
            });
        }
        self.f64s::<N>()
    }

    /// A string, borrowed from the input.
    pub fn str(&mut self) -> Result<&'a str, DecodeError> {
        let at = self.pos;
        let n = self.seq_len(1)?;
        if n == 0 {
            return Err(DecodeError::InvalidString { at });
        }
        let b = self.take(n)?;
        if b[n - 1] != 0 {
            return Err(DecodeError::InvalidString { at });
        }
        std::str::from_utf8(&b[..n - 1]).map_err(|_| DecodeError::InvalidString { at })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        let mut buf = Vec::new();
        let mut w = Writer::new(&mut buf);
        w.u8(7);
        w.f64(1.0);
        assert_eq!(buf.len(), 4 + 8 + 8);
        let mut r = Reader::new(&buf).unwrap();
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.f64().unwrap(), 1.0);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn a_huge_announced_length_is_refused_before_allocating() {
        let mut bytes = CDR_LE_HEADER.to_vec();
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        let mut r = Reader::new(&bytes).unwrap();
        assert!(matches!(r.str(), Err(DecodeError::Truncated { .. })));
    }
}
