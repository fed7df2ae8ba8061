//! Seidel's incremental algorithm in two dimensions (to be implemented).

use super::{Bounds, LpOutcome, Row};

/// Maximize `obj · v` subject to `rows` and `bounds`; `warm_start` rows (indices into `rows`,
/// `u16::MAX` = none) are processed first.
pub fn maximize(obj: [f64; 2], rows: &[Row], bounds: &Bounds, warm_start: [u16; 2]) -> LpOutcome {
    let _ = (obj, rows, bounds, warm_start);
    LpOutcome::Unbounded
}

/// Minimize `obj · v`: [`maximize`] of `-obj`, with `value` reported for `obj` itself.
pub fn minimize(obj: [f64; 2], rows: &[Row], bounds: &Bounds, warm_start: [u16; 2]) -> LpOutcome {
    let _ = (obj, rows, bounds, warm_start);
    LpOutcome::Unbounded
}

/// Permute `rows` in place with a deterministic generator seeded by `seed` (Fisher–Yates), for
/// Seidel's expected O(m) bound on adversarial row orders.
pub fn shuffle(rows: &mut [Row], seed: u64) {
    let _ = (rows, seed);
}
