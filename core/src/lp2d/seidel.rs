//! Seidel's incremental algorithm in two dimensions (Seidel 1991, "Small-dimensional linear
//! programming and convex hulls made easy", §2), as used for the per-stage LPs of TOPP-RA
//! (thesis §3.4, Algorithm 1 l.3 and l.8).
//!
//! 1. Start at the vertex of the (virtual) box that is best for the objective.
//! 2. Take the rows one by one (warm-start rows first). A row satisfied by the current optimum
//!    leaves it optimal: one check. A violated row moves the optimum onto its boundary line,
//!    found by the 1-D LP of `halfplane.rs` over the box and all rows processed before it; if
//!    that 1-D LP is empty the LP is infeasible, and this row is the culprit.
//! 3. The optimum is unbounded iff it is held by a virtual bound with positive multiplier.

// `!(x > 0)` is deliberate: NaN must land on the "no boundary line" side.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::halfplane::{Frame, Vertex, row_id, solve_on_line};
use super::{Active, Bounds, LpOutcome, LpSolution, Row};

/// Maximize `obj · v` subject to `rows` and `bounds`; `warm_start` rows (indices into `rows`,
/// `u16::MAX` = none, out-of-range indices and a repeated index are ignored) are processed
/// first, then the other rows in the given order.
///
/// Warm-starting with the [`active`](LpSolution::active) rows of a similar LP
/// ([`LpSolution::warm_start`]) makes every other row a single check. The outcome's value does
/// not depend on the hint (up to the tolerance of the [module docs](super#tolerance-policy));
/// the reported point may differ when the optimum is not unique.
///
/// TOPP-RA stage LP (thesis §3.4, in the variables `(x, y)` with `y = x + 2Δu`): the largest
/// controllable `x` given `K_{i+1} = [0, 1]` and `u ≤ 2` (Δ = 0.1):
/// ```
/// use toptrack_core::lp2d::{maximize, Active, Bounds, Row};
/// let delta = 0.1;
/// // u = (y − x)/(2Δ) ≤ 2  ⇔  −x/(2Δ) + y/(2Δ) − 2 ≤ 0
/// let rows = [Row::new(-1.0 / (2.0 * delta), 1.0 / (2.0 * delta), -2.0)];
/// let bounds = Bounds { lo: [0.0, 0.0], hi: [10.0, 1.0] };
/// let sol = maximize([1.0, 0.0], &rows, &bounds, [u16::MAX; 2]).optimal().unwrap();
/// assert_eq!(sol.v[0], 10.0);
/// // x ≥ 0.6 would not be reachable from here with u ≥ −2:
/// let rows = [Row::new(1.0 / (2.0 * delta), -1.0 / (2.0 * delta), -2.0)];
/// let sol = maximize([1.0, 0.0], &rows, &bounds, [u16::MAX; 2]).optimal().unwrap();
/// assert!((sol.v[0] - 1.4).abs() < 1e-12 && sol.active[0] == Active::Row(0));
/// ```
#[inline]
pub fn maximize(obj: [f64; 2], rows: &[Row], bounds: &Bounds, warm_start: [u16; 2]) -> LpOutcome {
    maximize_parts(obj, [rows, &[]], bounds, warm_start)
}

/// [`maximize`] over the rows of two slices, taken as one: `parts[0]` then `parts[1]`, row
/// `j` of `parts[1]` having index `parts[0].len() + j` (in `warm_start` and
/// [`Active::Row`]). A stage LP whose own rows live in a small buffer and whose general rows
/// (any number, [`crate::topp::general`]) are precomputed elsewhere is solved without copying
/// either.
#[inline]
pub fn maximize_parts(
    obj: [f64; 2],
    parts: [&[Row]; 2],
    bounds: &Bounds,
    warm_start: [u16; 2],
) -> LpOutcome {
    let Some(frame) = Frame::new(bounds) else {
        return LpOutcome::Infeasible { row: None };
    };
    let mut cur = initial_vertex(obj, &frame);

    let [first, second] = parts;
    let get = |j: usize| {
        first
            .get(j)
            .or_else(|| second.get(j.wrapping_sub(first.len())))
    };
    let m = first.len() + second.len();
    let hint = |w: u16| (w != u16::MAX && usize::from(w) < m).then_some(usize::from(w));
    let w0 = hint(warm_start[0]);
    let w1 = hint(warm_start[1]).filter(|&j| Some(j) != w0);
    let warm = |w: Option<usize>| w.and_then(|j| get(j).map(|r| (row_id(j), r)));
    let (warm0, warm1) = (warm(w0), warm(w1));

    // Warm-start rows: the second one's 1-D LP sees only the first.
    if let Some((id, r)) = warm0
        && cur.violates(r)
    {
        match step(obj, r, id, [&[], &[]], [None, None], &frame) {
            Some(next) => cur = next,
            None => return LpOutcome::Infeasible { row: Some(id) },
        }
    }
    if let Some((id, r)) = warm1
        && cur.violates(r)
    {
        match step(obj, r, id, [&[], &[]], [warm0, None], &frame) {
            Some(next) => cur = next,
            None => return LpOutcome::Infeasible { row: Some(id) },
        }
    }

    // The other rows in order. The 1-D LP of row i sees rows[..i] and the warm-start rows
    // (a warm-start row inside rows[..i] is seen twice, which changes nothing).
    let (s0, s1) = (w0.unwrap_or(usize::MAX), w1.unwrap_or(usize::MAX));
    let extra = [warm0, warm1];
    let [mut v0, mut v1] = cur.v;
    let mut far = cur.far;
    for (part, rows) in parts.iter().enumerate() {
        let offset = if part == 0 { 0 } else { first.len() };
        for (j, r) in rows.iter().enumerate() {
            // Fast path: strictly satisfied (the vertex is never far in a bounded box).
            if r.a * v0 + r.b * v1 + r.c <= 0.0 && !far {
                continue;
            }
            let i = offset + j;
            if !cur.violates(r) || i == s0 || i == s1 {
                continue;
            }
            let id = row_id(i);
            let prev = if part == 0 {
                [rows.get(..j).unwrap_or(&[]), &[][..]]
            } else {
                [first, rows.get(..j).unwrap_or(&[])]
            };
            match step(obj, r, id, prev, extra, &frame) {
                Some(next) => cur = next,
                None => return LpOutcome::Infeasible { row: Some(id) },
            }
            [v0, v1] = cur.v;
            far = cur.far;
        }
    }

    if cur.virt {
        return LpOutcome::Unbounded;
    }
    LpOutcome::Optimal(LpSolution {
        v: cur.v,
        value: obj[0] * cur.v[0] + obj[1] * cur.v[1],
        active: cur.active,
    })
}

/// Minimize `obj · v`: [`maximize`] of `-obj`, with `value` reported for `obj` itself.
///
/// The TOPP-RA backward pass (thesis Alg. 1 l.3) needs both ends of `K_i`: `minimize` and
/// [`maximize`] of `x`.
/// ```
/// use toptrack_core::lp2d::{minimize, Bounds, Row};
/// // min v0 + v1 s.t. v0 + v1 ≥ 1 (−v0 − v1 + 1 ≤ 0), v ∈ [0, 3]²
/// let rows = [Row::new(-1.0, -1.0, 1.0)];
/// let b = Bounds { lo: [0.0; 2], hi: [3.0; 2] };
/// let sol = minimize([1.0, 1.0], &rows, &b, [u16::MAX; 2]).optimal().unwrap();
/// assert!((sol.value - 1.0).abs() < 1e-12);
/// ```
#[inline]
pub fn minimize(obj: [f64; 2], rows: &[Row], bounds: &Bounds, warm_start: [u16; 2]) -> LpOutcome {
    minimize_parts(obj, [rows, &[]], bounds, warm_start)
}

/// [`minimize`] over the rows of two slices taken as one, as [`maximize_parts`].
#[inline]
pub fn minimize_parts(
    obj: [f64; 2],
    parts: [&[Row]; 2],
    bounds: &Bounds,
    warm_start: [u16; 2],
) -> LpOutcome {
    match maximize_parts([-obj[0], -obj[1]], parts, bounds, warm_start) {
        LpOutcome::Optimal(mut s) => {
            s.value = obj[0] * s.v[0] + obj[1] * s.v[1];
            LpOutcome::Optimal(s)
        }
        other => other,
    }
}

/// Step 1: the best vertex of the (virtual) box. A zero objective component takes the point of
/// its bounds closest to 0 (finite even if both bounds are infinite).
#[inline(always)]
fn initial_vertex(obj: [f64; 2], frame: &Frame) -> Vertex {
    let mut cur = Vertex {
        v: [0.0; 2],
        active: [Active::None; 2],
        virt: false,
        far: false,
        anchor: [0.0; 2],
        dir: [0.0; 2],
    };
    for (k, &o) in obj.iter().enumerate() {
        let var = k as u8;
        let (lo, hi) = (frame.lo[k], frame.hi[k]);
        let (v, act, virt, dir) = if o > 0.0 {
            (
                hi,
                Active::Bound { var, upper: true },
                frame.hi_virt[k],
                1.0,
            )
        } else if o < 0.0 {
            (
                lo,
                Active::Bound { var, upper: false },
                frame.lo_virt[k],
                -1.0,
            )
        } else if lo > 0.0 {
            (lo, Active::Bound { var, upper: false }, false, 0.0)
        } else if hi < 0.0 {
            (hi, Active::Bound { var, upper: true }, false, 0.0)
        } else {
            (0.0, Active::None, false, 0.0)
        };
        cur.v[k] = v;
        cur.active[k] = act;
        cur.virt |= virt;
        // On the virtual box: v = anchor + VIRTUAL_BOUND·dir.
        if virt {
            cur.far = true;
            cur.dir[k] = dir;
        } else {
            cur.anchor[k] = v;
        }
    }
    cur
}

/// Step 2 for a violated row `h`: the optimum on its boundary line, or `None` (infeasible).
#[inline(never)]
fn step(
    obj: [f64; 2],
    h: &Row,
    h_id: u16,
    prev: [&[Row]; 2],
    extra: [Option<(u16, &Row)>; 2],
    frame: &Frame,
) -> Option<Vertex> {
    let (aa, ab) = (h.a.abs(), h.b.abs());
    // a = b = 0 (violated ⇒ c > 0), or a non-finite row: no usable boundary line.
    if !(aa.max(ab) > 0.0 && aa.is_finite() && ab.is_finite() && h.c.is_finite()) {
        return None;
    }
    if ab >= aa {
        solve_on_line::<false>(obj, h, h_id, prev, extra, frame)
    } else {
        solve_on_line::<true>(obj, h, h_id, prev, extra, frame)
    }
}
