//! Deterministic random row order for Seidel's expected O(m) bound (Seidel 1991, §2: the
//! expected work is O(m) when the rows come in random order).

use super::Row;

/// SplitMix64 (Steele, Lea & Flood 2014): one 64-bit state, full period, good mixing.
struct SplitMix64(u64);

impl SplitMix64 {
    #[inline]
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` for `n ≥ 1` (Lemire's multiply-shift; the bias is below 2⁻⁵⁰ for the
    /// row counts of interest).
    #[inline]
    fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next()) * n as u128) >> 64) as usize
    }
}

/// Permute `rows` in place with a deterministic generator seeded by `seed` (Fisher–Yates), for
/// Seidel's expected O(m) bound on adversarial row orders.
///
/// The same `seed` always gives the same permutation. Indices reported by
/// [`maximize`](super::maximize) then refer to the shuffled slice.
/// ```
/// use toptrack_core::lp2d::{shuffle, Row};
/// let mut a: [Row; 5] = core::array::from_fn(|i| Row::new(i as f64, 0.0, 0.0));
/// let mut b = a;
/// shuffle(&mut a, 42);
/// shuffle(&mut b, 42);
/// assert_eq!(a, b);
/// let mut seen: [f64; 5] = core::array::from_fn(|i| a[i].a);
/// seen.sort_by(f64::total_cmp);
/// assert_eq!(seen, [0.0, 1.0, 2.0, 3.0, 4.0]);
/// ```
pub fn shuffle(rows: &mut [Row], seed: u64) {
    let mut rng = SplitMix64(seed);
    for i in (1..rows.len()).rev() {
        let j = rng.below(i + 1);
        rows.swap(i, j);
    }
}
