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
//!
//! Files follow the algorithm's steps: `seidel.rs` is the incremental loop (one check per row,
//! Seidel 1991 §2), `halfplane.rs` the 1-D LP on the boundary line of a violated row, and
//! `shuffle.rs` the seeded permutation.
//!
//! # Tolerance policy
//!
//! One relative tolerance, [`ROW_TOL`], is used for every decision:
//! - a row counts as violated at `v` iff `a·v0 + b·v1 + c > ROW_TOL·(|a·v0| + |b·v1| + |c|)`,
//!   the scale being the magnitude of the terms (no absolute floor, so the test is invariant
//!   under scaling a row or the variables; a row with `a = b = 0` is feasible iff `c ≤ 0`);
//! - on the boundary line of a violated row, another row is *parallel* when its coefficient
//!   along the line is below `ROW_TOL` times the magnitude of the products forming it; it is
//!   then either satisfied along the whole line (ignored) or the LP is infeasible;
//! - a 1-D interval that comes out empty is accepted (collapsed to a point of the gap: the
//!   parameter's own bound if it is one of the two ends, else the midpoint) when that point
//!   violates neither of the two constraints bounding it, by the row test with the scale of the
//!   products that form the row on the line (`|p·t| + |q|·(|r_p·t| + |r_c|) + |c|`, see
//!   `halfplane.rs`): this makes degenerate vertices (three rows through one point) robust;
//! - at a point on the virtual box (`v = anchor + τ·dir`, τ huge), a row parallel to the ray
//!   `dir` within `ROW_TOL` is checked at the anchor, since at `v` its cancelling terms of size
//!   τ would swamp the relative tolerance;
//! - a 1-D objective slope below `ROW_TOL` times the magnitude of its products is zero; then the
//!   point of the line closest to parameter 0 is picked (deterministic and finite).
//!
//! # Infinite bounds
//!
//! Infinite bounds are replaced by a virtual box `±`[`VIRTUAL_BOUND`]. The answer is
//! [`LpOutcome::Unbounded`] iff the final optimum is held by a virtual bound with a positive
//! multiplier (moving that bound outwards improves the objective). Finite data (bounds,
//! vertices of the feasible set) must therefore be far smaller than [`VIRTUAL_BOUND`]; an
//! optimum beyond it is reported as `Unbounded`.
//!
//! ```
//! use toptrack_core::lp2d::{maximize, Bounds, LpOutcome, Row};
//! // max v0 + v1  s.t.  v0 + 2 v1 ≤ 4,  3 v0 + v1 ≤ 6,  v ≥ 0
//! let rows = [Row::new(1.0, 2.0, -4.0), Row::new(3.0, 1.0, -6.0)];
//! let bounds = Bounds { lo: [0.0, 0.0], hi: [f64::INFINITY; 2] };
//! let sol = maximize([1.0, 1.0], &rows, &bounds, [u16::MAX; 2]).optimal().unwrap();
//! assert!((sol.v[0] - 1.6).abs() < 1e-12 && (sol.v[1] - 1.2).abs() < 1e-12);
//! assert!((sol.value - 2.8).abs() < 1e-12);
//! // Warm-start the next, similar LP with the rows that defined this optimum.
//! let again = maximize([1.0, 1.0], &rows, &bounds, sol.warm_start()).optimal().unwrap();
//! assert_eq!(again.v, sol.v);
//! ```

mod halfplane;
mod seidel;
mod shuffle;

pub use seidel::{maximize, maximize_parts, minimize, minimize_parts};
pub use shuffle::shuffle;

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
    ///
    /// `active[0]` is the row whose boundary line the optimum was last moved onto (or a bound
    /// when no row was ever violated), `active[1]` the constraint that ends the optimal ray on
    /// that line; [`Active::None`] when the objective is flat along it and the point was
    /// picked inside the segment.
    pub active: [Active; 2],
}

impl LpSolution {
    /// The `warm_start` argument for the next, similar LP: the row indices in
    /// [`active`](Self::active), `u16::MAX` for slots that are bounds or empty.
    ///
    /// ```
    /// use toptrack_core::lp2d::{Active, LpSolution};
    /// let s = LpSolution {
    ///     v: [0.0; 2],
    ///     value: 0.0,
    ///     active: [Active::Row(3), Active::Bound { var: 1, upper: true }],
    /// };
    /// assert_eq!(s.warm_start(), [3, u16::MAX]);
    /// ```
    pub fn warm_start(&self) -> [u16; 2] {
        self.active.map(|a| match a {
            Active::Row(k) => k,
            _ => u16::MAX,
        })
    }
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
/// (`|a u| + |b x| + |c|`; purely relative, no absolute floor), count as violated. Chosen near
/// 1e4 ulp so that points computed as intersections of two rows are accepted by both. See the
/// [module docs](self#tolerance-policy) for every place it is used.
///
/// ```
/// use toptrack_core::lp2d::ROW_TOL;
/// assert!(ROW_TOL > 100.0 * f64::EPSILON && ROW_TOL < 1e-9);
/// ```
pub const ROW_TOL: f64 = 1e-12;

/// Magnitude of the virtual box that replaces infinite bounds (see the
/// [module docs](self#infinite-bounds)). Large enough for any physical TOPP-RA quantity, small
/// enough that products with row coefficients up to ~1e200 do not overflow.
///
/// ```
/// use toptrack_core::lp2d::{maximize, Bounds, LpOutcome, Row};
/// // max v0 with v0 unbounded above: the optimum would rest on the virtual box.
/// let out = maximize([1.0, 0.0], &[Row::new(-1.0, 0.0, 0.0)], &Bounds::FREE, [u16::MAX; 2]);
/// assert_eq!(out, LpOutcome::Unbounded);
/// ```
pub const VIRTUAL_BOUND: f64 = 1e100;
