//! Stable 64-bit fingerprints of data (FNV-1a): the same bytes give the same 16 hex digits
//! in every build and on every machine, so files written by one process (shard manifests,
//! optimiser checkpoints) can say what they were made from and another process can check it.
//! Not a cryptographic hash: it catches edits and mix-ups, not tampering.

/// An FNV-1a hash fed in pieces.
#[derive(Clone, Debug)]
pub struct Fingerprint(u64);

impl Default for Fingerprint {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fingerprint {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `bytes` as they are (pieces fed one after another hash as their concatenation).
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }

    /// Adds `bytes` after their length, so that no two lists of pieces hash alike by
    /// running into each other.
    pub fn piece(&mut self, bytes: &[u8]) -> &mut Self {
        self.bytes(&(bytes.len() as u64).to_le_bytes()).bytes(bytes)
    }

    /// Adds a whole number.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Adds floats by bit pattern (−0.0 and 0.0 differ, as they would in a file), after
    /// their count.
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        self.u64(v.len() as u64);
        for x in v {
            self.u64(x.to_bits());
        }
        self
    }

    /// The hash as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// A reader that fingerprints every byte read through it.
pub struct FingerprintedReader<R> {
    inner: R,
    read: Fingerprint,
}

impl<R> FingerprintedReader<R> {
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            read: Fingerprint::new(),
        }
    }

    /// The fingerprint of the bytes read so far, as 16 hex digits.
    pub fn fingerprint(&self) -> String {
        self.read.hex()
    }
}

impl<R: std::io::Read> std::io::Read for FingerprintedReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read.bytes(&buf[..n]);
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values_and_piece_boundaries() {
        // FNV-1a 64 test vectors (the empty string and "a").
        assert_eq!(Fingerprint::new().hex(), "cbf29ce484222325");
        assert_eq!(Fingerprint::new().bytes(b"a").hex(), "af63dc4c8601ec8c");
        let fed = |parts: &[&[u8]]| {
            let mut h = Fingerprint::new();
            parts.iter().for_each(|p| {
                h.piece(p);
            });
            h.hex()
        };
        assert_ne!(fed(&[b"ab", b"c"]), fed(&[b"a", b"bc"]));
        let mut split = Fingerprint::new();
        split.bytes(b"ab").bytes(b"c");
        assert_eq!(split.hex(), Fingerprint::new().bytes(b"abc").hex());
        let mut reader = FingerprintedReader::new(&b"abc"[..]);
        std::io::copy(&mut reader, &mut std::io::sink()).unwrap();
        assert_eq!(reader.fingerprint(), split.hex());
    }
}
