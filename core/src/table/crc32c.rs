//! CRC-32C (Castagnoli), the checksum of the table file.
//!
//! Parameters (the `CRC-32/ISCSI` entry of the CRC catalogue, RFC 3720 §B.4): polynomial
//! `0x1EDC6F41` (reflected `0x82F63B78`), initial value and final XOR `0xFFFF_FFFF`, input and
//! output reflected. Check value: `crc32c(b"123456789") == 0xE306_9283`.
//!
//! Table-driven, slicing-by-16 (16 × 256 `u32` = 16 KiB of `const` tables, computed at compile
//! time): sixteen bytes per step, about 1.4× slicing-by-8 and 5× the byte-wise loop. That matters because the
//! checksum is most of the cost of [`super::TableView::parse`]. No `unsafe`, no intrinsics, the
//! same result on every target.

/// The reflected Castagnoli polynomial.
const POLY_REFLECTED: u32 = 0x82F6_3B78;

/// `TABLES[0]` is the byte-wise table; `TABLES[t][b]` is the CRC of byte `b` followed by `t`
/// zero bytes (slicing-by-16).
const TABLES: [[u32; 256]; 16] = make_tables();

const fn make_tables() -> [[u32; 256]; 16] {
    let mut t = [[0u32; 256]; 16];
    let mut b = 0;
    while b < 256 {
        let mut crc = b as u32;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ POLY_REFLECTED
            } else {
                crc >> 1
            };
            bit += 1;
        }
        t[0][b] = crc;
        b += 1;
    }
    let mut k = 1;
    while k < 16 {
        let mut b = 0;
        while b < 256 {
            let prev = t[k - 1][b];
            t[k][b] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            b += 1;
        }
        k += 1;
    }
    t
}

/// A running CRC-32C, for checksums over several pieces (the table's CRC skips its own field).
///
/// ```
/// use toptrack_core::table::Crc32c;
/// let mut c = Crc32c::new();
/// c.update(b"1234");
/// c.update(b"56789");
/// assert_eq!(c.finish(), 0xE306_9283);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc32c {
    /// The register, before the final XOR.
    state: u32,
}

impl Default for Crc32c {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc32c {
    /// A fresh checksum (register `0xFFFF_FFFF`).
    pub const fn new() -> Self {
        Crc32c { state: !0 }
    }

    /// Feed `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut crc = self.state;
        let (words, rest) = bytes.as_chunks::<16>();
        for w in words {
            // Four word loads, bytes by shifts: fewer loads than indexing each byte.
            let word = |i: usize| u32::from_le_bytes([w[i], w[i + 1], w[i + 2], w[i + 3]]);
            let (a, b, c, d) = (crc ^ word(0), word(4), word(8), word(12));
            let t = |k: usize, v: u32, sh: u32| TABLES[k][((v >> sh) & 0xFF) as usize];
            crc = t(15, a, 0)
                ^ t(14, a, 8)
                ^ t(13, a, 16)
                ^ t(12, a, 24)
                ^ t(11, b, 0)
                ^ t(10, b, 8)
                ^ t(9, b, 16)
                ^ t(8, b, 24)
                ^ t(7, c, 0)
                ^ t(6, c, 8)
                ^ t(5, c, 16)
                ^ t(4, c, 24)
                ^ t(3, d, 0)
                ^ t(2, d, 8)
                ^ t(1, d, 16)
                ^ t(0, d, 24);
        }
        for &b in rest {
            crc = (crc >> 8) ^ TABLES[0][((crc ^ u32::from(b)) & 0xFF) as usize];
        }
        self.state = crc;
    }

    /// The checksum of everything fed so far.
    pub const fn finish(&self) -> u32 {
        !self.state
    }
}

/// CRC-32C of `bytes` in one call.
///
/// ```
/// assert_eq!(toptrack_core::table::crc32c(b"123456789"), 0xE306_9283);
/// ```
pub fn crc32c(bytes: &[u8]) -> u32 {
    let mut c = Crc32c::new();
    c.update(bytes);
    c.finish()
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    /// The bit-at-a-time definition, as the reference for the tables.
    fn bitwise(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ POLY_REFLECTED
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    #[test]
    fn known_answers() {
        // Catalogue check value.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
        // RFC 3720 §B.4 test vectors.
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
        let inc: Vec<u8> = (0u8..32).collect();
        assert_eq!(crc32c(&inc), 0x46DD_794E);
        let dec: Vec<u8> = (0u8..32).rev().collect();
        assert_eq!(crc32c(&dec), 0x113F_DB5C);
    }

    #[test]
    fn slicing_matches_bitwise_and_streaming() {
        let mut x = 0x1234_5678_9abc_def0u64;
        let data: Vec<u8> = (0..1031)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect();
        for len in [0, 1, 7, 8, 9, 15, 16, 17, 100, 1031] {
            let d = &data[..len];
            assert_eq!(crc32c(d), bitwise(d), "len {len}");
            for split in [0, len / 3, len / 2, len] {
                let mut c = Crc32c::new();
                c.update(&d[..split]);
                c.update(&d[split..]);
                assert_eq!(c.finish(), bitwise(d), "len {len} split {split}");
            }
        }
    }
}
