//! From a runtime joint count to the core's const generics.
//!
//! The core sizes everything at compile time. The host tools instantiate it for a list of
//! capacities and pick the smallest that fits; extra joints are padded with zero path
//! coefficients and unbounded limits, which the core treats as inert rows.

/// The capacities instantiated (joint counts); a problem with `dof` joints runs in the
/// smallest capacity ≥ `dof`.
pub const CAPACITIES: [usize; 11] = [1, 2, 3, 4, 5, 6, 7, 8, 14, 16, 32];

/// Evaluate `$body` with `const $D: usize` set to the smallest capacity ≥ `$dof`, or `$none`
/// when the largest is too small. The second form also sets `const $R: usize = 2 * $D`: row
/// capacity for two kinds of joint rows (torques and accelerations).
#[macro_export]
macro_rules! with_dof_capacity {
    ($dof:expr, $D:ident, $R:ident => $body:expr, else $none:expr) => {{
        let dof: usize = $dof;
        if dof <= 1 {
            const $D: usize = 1;
            const $R: usize = 2;
            $body
        } else if dof <= 2 {
            const $D: usize = 2;
            const $R: usize = 4;
            $body
        } else if dof <= 3 {
            const $D: usize = 3;
            const $R: usize = 6;
            $body
        } else if dof <= 4 {
            const $D: usize = 4;
            const $R: usize = 8;
            $body
        } else if dof <= 5 {
            const $D: usize = 5;
            const $R: usize = 10;
            $body
        } else if dof <= 6 {
            const $D: usize = 6;
            const $R: usize = 12;
            $body
        } else if dof <= 7 {
            const $D: usize = 7;
            const $R: usize = 14;
            $body
        } else if dof <= 8 {
            const $D: usize = 8;
            const $R: usize = 16;
            $body
        } else if dof <= 14 {
            const $D: usize = 14;
            const $R: usize = 28;
            $body
        } else if dof <= 16 {
            const $D: usize = 16;
            const $R: usize = 32;
            $body
        } else if dof <= 32 {
            const $D: usize = 32;
            const $R: usize = 64;
            $body
        } else {
            $none
        }
    }};
    ($dof:expr, $D:ident => $body:expr, else $none:expr) => {{
        let dof: usize = $dof;
        if dof <= 1 {
            const $D: usize = 1;
            $body
        } else if dof <= 2 {
            const $D: usize = 2;
            $body
        } else if dof <= 3 {
            const $D: usize = 3;
            $body
        } else if dof <= 4 {
            const $D: usize = 4;
            $body
        } else if dof <= 5 {
            const $D: usize = 5;
            $body
        } else if dof <= 6 {
            const $D: usize = 6;
            $body
        } else if dof <= 7 {
            const $D: usize = 7;
            $body
        } else if dof <= 8 {
            const $D: usize = 8;
            $body
        } else if dof <= 14 {
            const $D: usize = 14;
            $body
        } else if dof <= 16 {
            const $D: usize = 16;
            $body
        } else if dof <= 32 {
            const $D: usize = 32;
            $body
        } else {
            $none
        }
    }};
}
