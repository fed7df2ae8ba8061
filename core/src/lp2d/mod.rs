//! Seidel's algorithm for linear programs in two variables (thesis §3.4: each TOPP-RA stage is
//! a 2-variable LP; Seidel 1991, "Small-dimensional linear programming and convex hulls made
//! easy").
//!
//! Problem: maximize `obj[0]·v0 + obj[1]·v1` subject to rows `a·v0 + b·v1 + c ≤ 0` and the box
//! `v0 ∈ [lo[0], hi[0]]`, `v1 ∈ [lo[1], hi[1]]` (bounds may be infinite). TOPP-RA calls the
//! variables (u, x); this module does not care what they mean.
//!
//! Outcomes are not errors: [`LpOutcome::Infeasible`] and [`LpOutcome::Unbounded`] are
//! legitimate answers.
//!
//! API contract (implemented in `seidel.rs`):
//! - deterministic: the same input gives bit-identical output;
//! - rows are processed in the order `warm_start` rows first, then the others as given;
//!   [`shuffle`] permutes rows with a seeded generator for the expected O(m) bound on
//!   adversarial input; TOPP-RA instead warm-starts with the previous stage's active rows, which
//!   makes a typical solve O(m) with almost every row a single satisfied check;
//! - never panics, never allocates.

mod seidel;

pub use seidel::{maximize, minimize, shuffle};

/// One inequality `a·v0 + b·v1 + c ≤ 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// Coefficient of the first variable.
    pub a: f64,
    /// Coefficient of the second variable.
    pub b: f64,
    /// Constant term.
    pub c: f64,
}

impl Row {
    /// The row `0·v0 + 0·v1 + 0 ≤ 0`, always satisfied (for initializing buffers).
    pub const ZERO: Row = Row {
        a: 0.0,
        b: 0.0,
        c: 0.0,
    };

    /// `a·v0 + b·v1 + c ≤ 0`.
    pub const fn new(a: f64, b: f64, c: f64) -> Self {
        Row { a, b, c }
    }
}

/// Box bounds `lo[k] ≤ v_k ≤ hi[k]`; entries may be `±f64::INFINITY`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower bounds of (v0, v1).
    pub lo: [f64; 2],
    /// Upper bounds of (v0, v1).
    pub hi: [f64; 2],
}

impl Bounds {
    /// No bounds at all.
    pub const FREE: Bounds = Bounds {
        lo: [f64::NEG_INFINITY; 2],
        hi: [f64::INFINITY; 2],
    };
}

/// Which constraint holds with equality at an optimum (for warm starts and diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Active {
    /// None (the optimum is not pinned by this slot).
    None,
    /// Row `k` of the input slice.
    Row(u16),
    /// A bound of the box: variable index (0 or 1) and whether it is the upper bound.
    Bound {
        /// 0 for v0, 1 for v1.
        var: u8,
        /// `true` for `hi`, `false` for `lo`.
        upper: bool,
    },
}

/// An optimal point of the LP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LpSolution {
    /// The optimal point (v0, v1).
    pub v: [f64; 2],
    /// The objective value at `v`.
    pub value: f64,
    /// The (at most two) constraints that define the optimum.
    pub active: [Active; 2],
}

/// What the LP answered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LpOutcome {
    /// An optimum exists.
    Optimal(LpSolution),
    /// The feasible set is empty; `row` is the row (or `None` for the box itself) whose addition
    /// emptied it in the processing order.
    Infeasible {
        /// The row whose addition emptied the feasible set, if a row did.
        row: Option<u16>,
    },
    /// The objective grows without bound on the feasible set.
    Unbounded,
}

impl LpOutcome {
    /// The optimal solution, if any.
    pub fn optimal(self) -> Option<LpSolution> {
        match self {
            LpOutcome::Optimal(s) => Some(s),
            _ => None,
        }
    }
}

/// Rows with `a u + b x + c` larger than this, relative to the magnitude of the terms
/// (`|a u| + |b x| + |c|`, at least 1), count as violated. Chosen near 1e4 ulp so that points
/// computed as intersections of two rows are accepted by both.
pub const ROW_TOL: f64 = 1e-12;
