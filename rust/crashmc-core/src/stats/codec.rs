//! Little-endian bytes of counters and floats, for the core's saved states: a writer, and a
//! reader that refuses truncated input instead of panicking.

/// Appends little-endian words and floats to a buffer that starts with a format's magic.
pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn new(magic: &[u8]) -> Writer {
        Writer(magic.to_vec())
    }
    pub fn word(&mut self, w: u64) -> &mut Self {
        self.0.extend_from_slice(&w.to_le_bytes());
        self
    }
    pub fn float(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn floats(&mut self, xs: &[f64]) -> &mut Self {
        xs.iter().for_each(|&v| {
            self.float(v);
        });
        self
    }
    pub fn words(&mut self, ws: &[u64]) -> &mut Self {
        ws.iter().for_each(|&w| {
            self.word(w);
        });
        self
    }
    pub fn wides(&mut self, ws: &[u128]) -> &mut Self {
        ws.iter().for_each(|&w| {
            self.wide(w);
        });
        self
    }
    pub fn signed(&mut self, v: i64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn wide(&mut self, v: u128) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
}

/// Why bytes could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// not this format (its magic is missing)
    NotThisFormat,
    /// shorter than its contents say
    Truncated,
    /// longer than its contents say, or with a value out of its range
    Damaged,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DecodeError::NotThisFormat => "not this format",
            DecodeError::Truncated => "truncated",
            DecodeError::Damaged => "damaged",
        })
    }
}

/// Reads what a [`Writer`] wrote, in the same order.
pub struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// A reader past `magic`, or [`DecodeError::NotThisFormat`].
    pub fn new(bytes: &'a [u8], magic: &[u8]) -> Result<Reader<'a>, DecodeError> {
        let rest = bytes.strip_prefix(magic).ok_or(DecodeError::NotThisFormat)?;
        Ok(Reader { rest })
    }
    fn take<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let (head, tail) = self.rest.split_first_chunk::<N>().ok_or(DecodeError::Truncated)?;
        self.rest = tail;
        Ok(*head)
    }
    pub fn word(&mut self) -> Result<u64, DecodeError> {
        self.take().map(u64::from_le_bytes)
    }
    pub fn signed(&mut self) -> Result<i64, DecodeError> {
        self.take().map(i64::from_le_bytes)
    }
    pub fn wide(&mut self) -> Result<u128, DecodeError> {
        self.take().map(u128::from_le_bytes)
    }
    pub fn float(&mut self) -> Result<f64, DecodeError> {
        self.take().map(f64::from_le_bytes)
    }
    /// Fills `out` with the next words.
    pub fn words_into(&mut self, out: &mut [u64]) -> Result<(), DecodeError> {
        out.iter_mut().try_for_each(|w| {
            *w = self.word()?;
            Ok(())
        })
    }
    pub fn floats(&mut self, n: usize) -> Result<Vec<f64>, DecodeError> {
        if self.rest.len() / 8 < n {
            return Err(DecodeError::Truncated);
        }
        (0..n).map(|_| self.float()).collect()
    }
    /// A count that must be at most `max` (a damaged count is refused before it allocates).
    pub fn count(&mut self, max: usize) -> Result<usize, DecodeError> {
        let n = self.word()?;
        if n > max as u64 {
            return Err(DecodeError::Damaged);
        }
        Ok(n as usize)
    }
    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.rest.len()
    }
    /// Every byte was read.
    pub fn finish(self) -> Result<(), DecodeError> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(DecodeError::Damaged)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_refusals() {
        let mut w = Writer::new(b"M\n");
        w.word(7).float(-0.5).floats(&[1.0, f64::NAN]);
        let bytes = w.0;
        let mut r = Reader::new(&bytes, b"M\n").unwrap();
        assert_eq!(r.word(), Ok(7));
        assert_eq!(r.float(), Ok(-0.5));
        let xs = r.floats(2).unwrap();
        assert!(xs[0] == 1.0 && xs[1].is_nan());
        assert_eq!(r.finish(), Ok(()));
        assert!(matches!(Reader::new(&bytes, b"N\n"), Err(DecodeError::NotThisFormat)));
        let mut short = Reader::new(&bytes[..bytes.len() - 3], b"M\n").unwrap();
        assert_eq!(short.word(), Ok(7));
        assert_eq!(short.floats(3), Err(DecodeError::Truncated));
        let mut long = Reader::new(&bytes, b"M\n").unwrap();
        long.word().unwrap();
        assert_eq!(long.finish(), Err(DecodeError::Damaged));
    }
}
