//! The 1-D subproblem of Seidel's algorithm (Seidel 1991, §2; thesis §3.4): when the current
//! optimum violates row `h`, the new optimum lies on the line `a·v0 + b·v1 + c = 0`, so the
//! LP restricted to that line is solved over the box and all previously processed rows.
//!
//! The line is parametrized by the variable with the *smaller* coefficient, `t`; the other one
//! (the "dependent" variable `w`, whose coefficient `q_h` is the larger one) follows as
//! `w = -(r_p·t + r_c)` with `r_p = p_h/q_h`, `r_c = c_h/q_h`, so `|r_p| ≤ 1`: dividing by the
//! larger coefficient keeps the substitution well conditioned. Every constraint
//! `p·t + q·w + c ≤ 0` becomes `α·t + β ≤ 0` with `α = p − q·r_p`, `β = c − q·r_c`.

// `!(x <= tol)` is deliberate throughout: NaN must land on the "violated"/"empty" side.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{Active, Bounds, ROW_TOL, Row, VIRTUAL_BOUND};

/// The box with infinite bounds replaced by the virtual box `±VIRTUAL_BOUND`.
#[derive(Clone, Copy)]
pub(super) struct Frame {
    pub lo: [f64; 2],
    pub hi: [f64; 2],
    pub lo_virt: [bool; 2],
    pub hi_virt: [bool; 2],
}

impl Frame {
    /// `None` when the box is empty (`lo > hi`, a NaN bound, `lo = +∞` or `hi = −∞`).
    #[inline]
    pub fn new(b: &Bounds) -> Option<Self> {
        let mut f = Frame {
            lo: [0.0; 2],
            hi: [0.0; 2],
            lo_virt: [false; 2],
            hi_virt: [false; 2],
        };
        for k in 0..2 {
            let (lo, hi) = (b.lo[k], b.hi[k]);
            if !(lo <= hi) || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
                return None;
            }
            f.lo_virt[k] = lo == f64::NEG_INFINITY;
            f.hi_virt[k] = hi == f64::INFINITY;
            f.lo[k] = if f.lo_virt[k] {
                (-VIRTUAL_BOUND).min(hi)
            } else {
                lo
            };
            f.hi[k] = if f.hi_virt[k] {
                VIRTUAL_BOUND.max(lo)
            } else {
                hi
            };
        }
        Some(f)
    }
}

/// The current optimum of Seidel's loop.
#[derive(Clone, Copy, Debug)]
pub(super) struct Vertex {
    pub v: [f64; 2],
    pub active: [Active; 2],
    /// The optimum is held by a virtual bound with a positive multiplier (⇒ unbounded).
    pub virt: bool,
    /// `v` lies on the virtual box: `v = anchor + τ·dir` with `anchor` of ordinary magnitude
    /// and `τ ~ VIRTUAL_BOUND`. Row checks then also test rows parallel to `dir` at `anchor`,
    /// because at `v` their huge cancelling terms swamp the relative tolerance.
    pub far: bool,
    pub anchor: [f64; 2],
    pub dir: [f64; 2],
}

impl Vertex {
    /// Is row `r` violated at this vertex? See [`violated`]; for a vertex on the virtual box,
    /// a row parallel to the ray (within `ROW_TOL`) is decided at the anchor instead.
    #[inline(always)]
    pub fn violates(&self, r: &Row) -> bool {
        violated(r.a, r.b, r.c, self.v[0], self.v[1]) || (self.far && self.violates_far(r))
    }

    #[inline(never)]
    fn violates_far(&self, r: &Row) -> bool {
        let (ad, bd) = (r.a * self.dir[0], r.b * self.dir[1]);
        (ad + bd).abs() <= ROW_TOL * (ad.abs() + bd.abs())
            && violated(r.a, r.b, r.c, self.anchor[0], self.anchor[1])
    }
}

/// `true` if `a·v0 + b·v1 + c` exceeds `ROW_TOL` times the magnitude of its terms (NaN counts as
/// violated). The common case, a strictly satisfied row, costs one multiply-add pair and a
/// compare.
#[inline(always)]
pub(super) fn violated(a: f64, b: f64, c: f64, v0: f64, v1: f64) -> bool {
    let (av, bv) = (a * v0, b * v1);
    let s = av + bv + c;
    if s <= 0.0 {
        return false;
    }
    !(s <= ROW_TOL * (av.abs() + bv.abs() + c.abs()))
}

/// Row index as reported in [`Active::Row`] (saturating: slices longer than `u16::MAX` rows are
/// processed, but their tail indices are reported as `u16::MAX`).
#[inline(always)]
pub(super) fn row_id(j: usize) -> u16 {
    u16::try_from(j).unwrap_or(u16::MAX)
}

/// One end of the interval of `t`: the constraint `p·t + q·w + c ≤ 0` that set it.
#[derive(Clone, Copy)]
struct End {
    t: f64,
    p: f64,
    q: f64,
    c: f64,
    tag: Active,
    virt: bool,
}

/// The interval `[lo.t, hi.t]` of the line parameter allowed by the constraints seen so far.
struct Interval {
    r_p: f64,
    r_c: f64,
    lo: End,
    hi: End,
}

/// The line is contained in no half-plane of some parallel constraint: infeasible.
struct Empty;

impl Interval {
    /// Intersect with `p·t + q·w + c ≤ 0`.
    #[inline(always)]
    fn add(&mut self, p: f64, q: f64, c: f64, tag: Active, virt: bool) -> Result<(), Empty> {
        let (q_rp, q_rc) = (q * self.r_p, q * self.r_c);
        let alpha = p - q_rp;
        let beta = c - q_rc;
        if alpha.abs() <= ROW_TOL * (p.abs() + q_rp.abs()) {
            // Parallel to the line: satisfied everywhere on it, or nowhere.
            return if beta <= ROW_TOL * (c.abs() + q_rc.abs()) {
                Ok(())
            } else {
                Err(Empty)
            };
        }
        let t = -beta / alpha;
        let end = End {
            t,
            p,
            q,
            c,
            tag,
            virt,
        };
        if alpha > 0.0 {
            if t < self.hi.t {
                self.hi = end;
            }
        } else if t > self.lo.t {
            self.lo = end;
        }
        Ok(())
    }

    #[inline(always)]
    fn w(&self, t: f64) -> f64 {
        -(self.r_p * t + self.r_c)
    }
}

#[inline(always)]
fn split<const SWAP: bool>(r: &Row) -> (f64, f64) {
    if SWAP { (r.b, r.a) } else { (r.a, r.b) }
}

/// Solve `max obj·v` on the boundary line of row `h` (which must have `max(|a|,|b|) > 0`) over
/// the frame, the rows `prev` (the first slice's indices `0..`, the second's following on) and
/// the `extra` rows (warm-start rows,
/// with their indices). `SWAP = false` parametrizes by v0 (`|b| ≥ |a|`), `true` by v1.
///
/// `None` if the line misses the feasible set of those constraints (beyond tolerance).
#[inline]
pub(super) fn solve_on_line<const SWAP: bool>(
    obj: [f64; 2],
    h: &Row,
    h_id: u16,
    prev: [&[Row]; 2],
    extra: [Option<(u16, &Row)>; 2],
    frame: &Frame,
) -> Option<Vertex> {
    // k: the parameter variable, l: the dependent one.
    let (k, l) = if SWAP { (1usize, 0usize) } else { (0, 1) };
    let (p_h, q_h) = split::<SWAP>(h);
    let (lo_k, hi_k, lo_l, hi_l) = if SWAP {
        (frame.lo[1], frame.hi[1], frame.lo[0], frame.hi[0])
    } else {
        (frame.lo[0], frame.hi[0], frame.lo[1], frame.hi[1])
    };
    let (lo_k_virt, hi_k_virt, lo_l_virt, hi_l_virt) = if SWAP {
        (
            frame.lo_virt[1],
            frame.hi_virt[1],
            frame.lo_virt[0],
            frame.hi_virt[0],
        )
    } else {
        (
            frame.lo_virt[0],
            frame.hi_virt[0],
            frame.lo_virt[1],
            frame.hi_virt[1],
        )
    };
    let var_k = k as u8;
    let var_l = l as u8;
    let mut iv = Interval {
        r_p: p_h / q_h,
        r_c: h.c / q_h,
        // The parameter's own bounds: −t + lo ≤ 0 and t − hi ≤ 0.
        lo: End {
            t: lo_k,
            p: -1.0,
            q: 0.0,
            c: lo_k,
            tag: Active::Bound {
                var: var_k,
                upper: false,
            },
            virt: lo_k_virt,
        },
        hi: End {
            t: hi_k,
            p: 1.0,
            q: 0.0,
            c: -hi_k,
            tag: Active::Bound {
                var: var_k,
                upper: true,
            },
            virt: hi_k_virt,
        },
    };
    let upper_l = Active::Bound {
        var: var_l,
        upper: true,
    };
    let lower_l = Active::Bound {
        var: var_l,
        upper: false,
    };
    iv.add(0.0, 1.0, -hi_l, upper_l, hi_l_virt).ok()?;
    iv.add(0.0, -1.0, lo_l, lower_l, lo_l_virt).ok()?;
    for (id, r) in extra.into_iter().flatten() {
        let (p, q) = split::<SWAP>(r);
        iv.add(p, q, r.c, Active::Row(id), false).ok()?;
    }
    let offset = prev[0].len();
    for (j, r) in prev[0].iter().enumerate() {
        let (p, q) = split::<SWAP>(r);
        iv.add(p, q, r.c, Active::Row(row_id(j)), false).ok()?;
    }
    for (j, r) in prev[1].iter().enumerate() {
        let (p, q) = split::<SWAP>(r);
        iv.add(p, q, r.c, Active::Row(row_id(offset + j)), false)
            .ok()?;
    }

    if iv.lo.t > iv.hi.t {
        // Empty in floating point: accept if a point in the gap satisfies both bounding
        // constraints within tolerance (degenerate vertex), else the LP is infeasible.
        // A bound of the parameter itself is exact; otherwise take the midpoint.
        let t = if iv.lo.q == 0.0 && iv.lo.p == -1.0 {
            iv.lo.t
        } else if iv.hi.q == 0.0 && iv.hi.p == 1.0 {
            iv.hi.t
        } else {
            0.5 * (iv.lo.t + iv.hi.t)
        };
        // Scale: the products that form p·t + q·w + c with w = −(r_p·t + r_c), because w
        // carries the absolute error of that sum (w ≈ 0 by cancellation is common here).
        let w = iv.w(t);
        let rpt = iv.r_p * t;
        for e in [iv.lo, iv.hi] {
            let s = e.p * t + e.q * w + e.c;
            let scale = (e.p * t).abs() + e.q.abs() * (rpt.abs() + iv.r_c.abs()) + e.c.abs();
            if !(s <= ROW_TOL * scale) {
                return None;
            }
        }
        iv.lo.t = t;
        iv.hi.t = t;
    }

    // Objective along the line: obj_k·t + obj_l·w = (obj_k − obj_l·r_p)·t + const.
    let (obj_k, obj_l) = if SWAP {
        (obj[1], obj[0])
    } else {
        (obj[0], obj[1])
    };
    let obj_l_rp = obj_l * iv.r_p;
    let slope = obj_k - obj_l_rp;
    // NaN (from a NaN objective) counts as flat.
    let flat = !(slope.abs() > ROW_TOL * (obj_k.abs() + obj_l_rp.abs()));
    let (t, end) = if flat {
        // Flat: the point closest to t = 0 (deterministic, and finite whenever possible).
        if iv.lo.t > 0.0 {
            (iv.lo.t, Some(iv.lo))
        } else if iv.hi.t < 0.0 {
            (iv.hi.t, Some(iv.hi))
        } else {
            (0.0, None)
        }
    } else if slope > 0.0 {
        (iv.hi.t, Some(iv.hi))
    } else {
        (iv.lo.t, Some(iv.lo))
    };
    let mut w = iv.w(t);
    let mut tag = Active::None;
    let mut virt = false;
    let mut far = false;
    if let Some(e) = end {
        tag = e.tag;
        far = e.virt;
        // The end's multiplier is positive only if the objective moves along the line.
        virt = e.virt && !flat;
        // Land exactly on a bound of the dependent variable.
        if e.tag == upper_l {
            w = hi_l;
        } else if e.tag == lower_l {
            w = lo_l;
        }
    }
    // Anchor: the line's point at t = 0; direction: along the line (t, w) = (1, −r_p).
    let (v, anchor, dir) = if SWAP {
        ([w, t], [-iv.r_c, 0.0], [-iv.r_p, 1.0])
    } else {
        ([t, w], [0.0, -iv.r_c], [1.0, -iv.r_p])
    };
    Some(Vertex {
        v,
        active: [Active::Row(h_id), tag],
        virt,
        far,
        anchor,
        dir,
    })
}
