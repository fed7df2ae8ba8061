//! General second-order rows: any number `m` of one-sided constraints
//! `f_k = a_k(s) u + b_k(s) x + c_k(s) ≤ g_k` at every gridpoint, beside the `R` two-sided rows
//! of [`Gridpoint`].
//!
//! They are what a polytope `F w ≤ g` on a quantity affine in `(u, x)` becomes: a frame's
//! acceleration `w = J p′ u + (J p″ + J̇ p′) x` (a polytope approximating a norm ball), or the
//! contact wrench of an object held by a suction cup (thesis Eq. 4.6, 4.10: the wrench is
//! `A(q) q̈ + q̇ᵀ B(q) q̇ + f(q)`, affine in `(u, x)` along the path like a torque, thesis
//! Eq. 3.5). Row `k` of the polytope gives `a_k = F_k · w_a`, `b_k = F_k · w_b`,
//! `c_k = F_k · w_c` from the path coefficients `w = w_a u + w_b x + w_c`, and the limit `g_k`.
//! Hundreds to thousands of rows per gridpoint are usual, so they do not live in the
//! fixed-size gridpoint, and neither do their coefficients: the polytopes are constant
//! ([`Polytopes`]: normals, limits, which vector each row bounds), and at each point the caller
//! keeps only the coefficients of the vectors, point-major ([`VectorCoefficients`], vector `v`
//! of point `i` at `i·V + v`; 18 numbers per vector however many rows bound it). A row's
//! coefficients at a point are three dot products ([`VectorCoefficients::row`]), computed where
//! they are needed and never stored. [`build_stages`] turns the rows
//! into each stage's LP rows in `(x, y)` once per solve, by the same forms as the fixed rows
//! (`g₀`, `g₁`, `g_m ± (g₀ − g₁)/2`, see [`super::constraints`]). Every pass then reads stage
//! i's rows as one contiguous slice after its own ([`crate::lp2d::maximize_parts`]): Seidel's
//! loop stays one check per row, in memory order. Each row has a key ([`row_key`]: which row,
//! which form), so that a row active at one stage's optimum warm-starts the next stage's LP
//! at its own place there.
//!
//! Most rows of a polytope cannot bind at a given point: the point's fixed rows (joint
//! velocity, acceleration, torque) already confine `(u, x)` to a small polygon, and a facet far
//! from it is implied. [`build_stages`] with [`Pruning`] leaves those out of the stage (on the
//! thesis cup's 570 facets along an experiment path, about 92 % of them), so each LP sees the
//! few dozen rows that can bind.

use super::{Gridpoint, Scheme, ToppError};
use crate::lp2d::Row;

/// Components of the vector a polytope of general rows bounds, at most: a wrench (force and
/// moment). A shorter vector (a linear acceleration) leaves the rest zero.
pub const VECTOR_DIM: usize = 6;

/// The coefficients of one vector at one point, `w = a u + b x + c`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VectorCoefficients {
    /// Coefficient of the path acceleration u.
    pub a: [f64; VECTOR_DIM],
    /// Coefficient of the squared path velocity x.
    pub b: [f64; VECTOR_DIM],
    /// Constant term.
    pub c: [f64; VECTOR_DIM],
}

impl VectorCoefficients {
    /// All zero.
    pub const ZERO: Self = VectorCoefficients {
        a: [0.0; VECTOR_DIM],
        b: [0.0; VECTOR_DIM],
        c: [0.0; VECTOR_DIM],
    };

    /// A vector whose first component is the row `r` (and the rest zero): any rows, each with
    /// coefficients of its own, are general rows so, one vector each with the normal
    /// [`FIRST_COMPONENT`].
    pub fn of_row(r: RowCoefficients) -> Self {
        let mut v = Self::ZERO;
        (v.a[0], v.b[0], v.c[0]) = (r.a, r.b, r.c);
        v
    }

    /// The coefficients of the row `normal · w`, each a sum in component order (the pruning
    /// forms them so too, many rows in turn).
    #[inline]
    pub fn row(&self, normal: &[f64; VECTOR_DIM]) -> RowCoefficients {
        Projector::new(self).row(normal)
    }

    /// The vector at `(u, x)`.
    #[inline]
    pub fn at(&self, u: f64, x: f64) -> [f64; VECTOR_DIM] {
        core::array::from_fn(|j| self.a[j] * u + self.b[j] * x + self.c[j])
    }
}

/// A vector's coefficients laid out for the rows' coefficients of many normals in turn: the
/// pairs `(a_d, b_d)` side by side, so that a row's `a` and `b` are one pair of products and
/// sums per component (two lanes of one SIMD register) and the layout stays in registers
/// across rows.
struct Projector {
    ab: [[f64; 2]; VECTOR_DIM],
    c: [f64; VECTOR_DIM],
}

impl Projector {
    #[inline]
    fn new(w: &VectorCoefficients) -> Self {
        Projector {
            ab: core::array::from_fn(|d| [w.a[d], w.b[d]]),
            c: w.c,
        }
    }

    /// The coefficients of the row `normal · w`, each a sum in component order.
    #[inline]
    fn row(&self, normal: &[f64; VECTOR_DIM]) -> RowCoefficients {
        let (mut ab, mut c) = ([0.0; 2], 0.0);
        for ((n, p), w) in normal.iter().zip(&self.ab).zip(&self.c) {
            ab = [ab[0] + n * p[0], ab[1] + n * p[1]];
            c += n * w;
        }
        RowCoefficients {
            a: ab[0],
            b: ab[1],
            c,
        }
    }
}

/// The normal that picks a vector's first component ([`VectorCoefficients::of_row`]).
pub const FIRST_COMPONENT: [f64; VECTOR_DIM] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// `n · w` of a normal and a vector, in two partial sums of three (they vectorize; a wrench
/// facet's product, [`crate::grasp::WrenchFacet::dot`], is summed so too).
#[inline]
pub fn dot(n: &[f64; VECTOR_DIM], w: &[f64; VECTOR_DIM]) -> f64 {
    (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) + (n[3] * w[3] + n[4] * w[4] + n[5] * w[5])
}

/// The general rows' polytopes, constant along the path: row k is `normals[k] · w ≤ limit[k]`
/// for the vector `w` it bounds; the rows of vector v are those from `vector_ends[v − 1]` (0 for
/// the first) to `vector_ends[v]`, so that each polytope's rows are contiguous and the last
/// vector's end is `m`.
#[derive(Debug, Clone, Copy)]
pub struct Polytopes<'a> {
    /// The rows' normals (`m`).
    pub normals: &'a [[f64; VECTOR_DIM]],
    /// The rows' limits `g_k` (`m`).
    pub limit: &'a [f64],
    /// Where each vector's rows end (`V`, increasing, the last `m`).
    pub vector_ends: &'a [usize],
}

impl<'a> Polytopes<'a> {
    /// No general rows.
    pub const NONE: Polytopes<'static> = Polytopes {
        normals: &[],
        limit: &[],
        vector_ends: &[],
    };

    /// Rows, m.
    pub fn m(&self) -> usize {
        self.limit.len()
    }

    /// Vectors, V.
    pub fn vectors(&self) -> usize {
        self.vector_ends.len()
    }

    /// Whether the lengths agree: a normal per limit, the vectors' ends increasing to m
    /// (none when m = 0), at most [`MAX_GENERAL_ROWS`] rows.
    pub fn is_consistent(&self) -> bool {
        let m = self.m();
        let increasing = self
            .vector_ends
            .iter()
            .try_fold(0, |prev, &e| (e > prev).then_some(e));
        self.normals.len() == m && m <= MAX_GENERAL_ROWS && increasing.unwrap_or(usize::MAX) == m
    }

    /// Each vector with its rows: `(v, rows)`.
    pub fn blocks(&self) -> impl Iterator<Item = (usize, core::ops::Range<usize>)> + 'a {
        let ends = self.vector_ends;
        ends.iter().enumerate().map(move |(v, &end)| {
            let start = v.checked_sub(1).and_then(|p| ends.get(p)).copied();
            (v, start.unwrap_or(0)..end)
        })
    }

    /// The vector row k bounds.
    #[inline]
    pub fn vector_of(&self, k: usize) -> usize {
        self.vector_ends.partition_point(|&e| e <= k)
    }

    /// Every row's value at `(u, x)` at a point with vector coefficients `vectors` (V) into
    /// `out` (m): each vector once, then one product per row.
    pub fn values_at(&self, vectors: &[VectorCoefficients], u: f64, x: f64, out: &mut [f64]) {
        for ((_, rows), v) in self.blocks().zip(vectors) {
            let w = v.at(u, x);
            let (Some(out), Some(normals)) = (out.get_mut(rows.clone()), self.normals.get(rows))
            else {
                continue;
            };
            for (o, n) in out.iter_mut().zip(normals) {
                *o = dot(n, &w);
            }
        }
    }

    /// The values at `(u, x)` of the rows `rows` (indices below m, increasing) into `out`
    /// (`out[j]` of row `rows[j]`), as [`Polytopes::values_at`]; NaN for a row out of range.
    pub fn values_of(
        &self,
        vectors: &[VectorCoefficients],
        u: f64,
        x: f64,
        rows: &[u32],
        out: &mut [f64],
    ) {
        // The vector of the last row and its value.
        let mut current: Option<(usize, [f64; VECTOR_DIM])> = None;
        for (o, &k) in out.iter_mut().zip(rows) {
            let k = k as usize;
            let v = self.vector_of(k);
            if current.is_none_or(|(c, _)| c != v) {
                current = vectors.get(v).map(|c| (v, c.at(u, x)));
            }
            *o = match (current, self.normals.get(k)) {
                (Some((_, w)), Some(n)) => dot(n, &w),
                _ => f64::NAN,
            };
        }
    }

    /// The largest ratio ([`ratio`]) of the rows at `(u, x)` at a point with vector coefficients
    /// `vectors`, and its row.
    pub fn max_ratio_at(&self, vectors: &[VectorCoefficients], u: f64, x: f64) -> (f64, usize) {
        let mut best = (0.0_f64, 0);
        for ((_, rows), v) in self.blocks().zip(vectors) {
            let w = v.at(u, x);
            for k in rows {
                if let (Some(n), Some(&g)) = (self.normals.get(k), self.limit.get(k)) {
                    let r = ratio(dot(n, &w), g);
                    if r > best.0 || r.is_nan() {
                        best = (r, k);
                    }
                }
            }
        }
        best
    }
}

/// The coefficients of one general row at one point: `f = a u + b x + c`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RowCoefficients {
    /// Coefficient of the path acceleration u.
    pub a: f64,
    /// Coefficient of the squared path velocity x.
    pub b: f64,
    /// Constant term.
    pub c: f64,
}

impl RowCoefficients {
    /// All zero.
    pub const ZERO: Self = RowCoefficients {
        a: 0.0,
        b: 0.0,
        c: 0.0,
    };

    /// The row's value at `(u, x)`.
    #[inline]
    pub fn at(&self, u: f64, x: f64) -> f64 {
        self.a * u + self.b * x + self.c
    }
}

/// Whether a row's value `v` minus the room `tol` is ≤ 0 and `v` is finite: an infinite or NaN
/// coefficient makes every value it enters infinite or NaN, so such a row is never implied
/// and reaches the stage rows, whose finiteness [`build_stages`] checks.
#[inline]
fn below(v: f64, tol: f64) -> bool {
    (-f64::MAX..=-tol).contains(&v)
}

/// The general rows of an instance: their polytopes and the vectors' coefficients at every
/// point.
#[derive(Debug, Clone, Copy)]
pub struct GeneralRows<'a> {
    /// The polytopes (limits finite).
    pub polytopes: Polytopes<'a>,
    /// The vectors' coefficients at the N + 1 gridpoints, point-major (`(N + 1)·V`).
    pub grid: &'a [VectorCoefficients],
    /// At the N stage midpoints (`N·V`), or empty: no interior points.
    pub mid: &'a [VectorCoefficients],
    /// At the N stage ends from inside the stage (`N·V`, see [`super::StageInterior::end`]), or
    /// empty: no interior points.
    pub end: &'a [VectorCoefficients],
}

impl GeneralRows<'_> {
    /// Rows per point, m.
    pub fn m(&self) -> usize {
        self.polytopes.m()
    }

    /// Vectors per point, V.
    pub fn vectors(&self) -> usize {
        self.polytopes.vectors()
    }

    /// Whether there are interior points.
    pub fn has_interior(&self) -> bool {
        !self.mid.is_empty()
    }
}

/// LP rows per stage of `m` general rows: `m` (collocation), `2m` (interpolation), `4m`
/// (interior points, either scheme).
pub fn rows_per_stage(m: usize, scheme: Scheme, interior: bool) -> usize {
    if interior {
        4 * m
    } else if scheme == Scheme::Interpolation {
        2 * m
    } else {
        m
    }
}

/// The stage LP rows of the general rows, stage by stage ([`build_stages`]).
#[derive(Debug, Clone, Copy)]
pub struct GeneralStages<'a> {
    /// The rows, each `(…) − g ≤ 0` in `(x, y)`, stage after stage.
    pub rows: &'a [Row],
    /// Each row's key ([`row_key`]: which general row, which form), increasing within a stage.
    pub keys: &'a [u32],
    /// Stage i's rows end at `ends[i]` (they start at `ends[i − 1]`, 0 for the first).
    pub ends: &'a [usize],
}

impl<'a> GeneralStages<'a> {
    /// The index range of stage i's rows (empty past the last).
    #[inline]
    fn range(&self, i: usize) -> core::ops::Range<usize> {
        let start = match i.checked_sub(1) {
            Some(p) => self.ends.get(p).copied().unwrap_or(usize::MAX),
            None => 0,
        };
        let end = self.ends.get(i).copied().unwrap_or(0);
        start..end.max(start)
    }

    /// The rows of stage i (empty past the last).
    #[inline]
    pub fn stage(&self, i: usize) -> &'a [Row] {
        self.rows.get(self.range(i)).unwrap_or(&[])
    }

    /// The keys of stage i's rows (empty past the last).
    #[inline]
    pub fn stage_keys(&self, i: usize) -> &'a [u32] {
        self.keys.get(self.range(i)).unwrap_or(&[])
    }

    /// The place among stage i's rows of the row with `key`, if the stage keeps it: a row
    /// active at one stage's optimum, found at the next to warm-start its LP (the pruning
    /// keeps different rows at different stages, so places differ).
    #[inline]
    pub fn position(&self, i: usize, key: u32) -> Option<usize> {
        self.stage_keys(i).binary_search(&key).ok()
    }
}

/// The key of form `form` (0 `g₀`, 1 `g₁`, 2 and 3 the midpoint combinations; the order of
/// [`build_stages`]) of general row `k`: `4k + form`.
#[inline]
pub fn row_key(k: usize, form: usize) -> u32 {
    u32::try_from(4 * k + form).unwrap_or(u32::MAX)
}

/// The general row a key of [`row_key`] belongs to.
#[inline]
pub fn key_row(key: u32) -> usize {
    key as usize / 4
}

/// General rows per point [`row_key`] can tell apart.
pub const MAX_GENERAL_ROWS: usize = (u32::MAX / 4) as usize;

/// What [`build_stages`] prunes with: the fixed rows' bounds and the stages' interior points
/// (empty without them). A general row is left out of a stage when, at each of the stage's
/// points whose form the stage has (its start, its end, its midpoint), the point's own fixed
/// rows and `0 ≤ x ≤ x_max` already imply it (on their region, a polygon): the stage LP has
/// those fixed rows, so at the gridpoints nothing changes, and inside a stage the continuous
/// check ([`super::continuous`]), which evaluates every general row, stays the judge.
#[derive(Debug, Clone, Copy)]
pub struct Pruning<'a, const R: usize> {
    /// The fixed rows' bounds.
    pub bounds: &'a super::RowBounds<R>,
    /// The stage midpoints (N), or empty.
    pub mid: &'a [Gridpoint<R>],
    /// The stage ends from inside (N), or empty.
    pub end: &'a [Gridpoint<R>],
    /// The limits a row is tested against, one per row, each at most the row's own (a row
    /// implied under a tighter limit is implied under its own), or `None` for the rows' own.
    /// Rows kept under tighter limits are those a build under them keeps as well: shifted by
    /// the difference, the stage rows of a shrunk polytope (the robust sets' margin).
    pub limit: Option<&'a [f64]>,
}

/// Vertices a [`FixedRegion`] can hold: the box's 4 and one per clipping half-plane (two per
/// fixed row); past it the region is not built and nothing is pruned.
const REGION_VERTICES: usize = 72;

/// `|u|` of the box a [`FixedRegion`] starts from: a bound no real path acceleration meets.
const U_BOX: f64 = 1e12;

/// The region of `(u, x)` a gridpoint's fixed rows allow with `0 ≤ x ≤ x_max` (a convex
/// polygon: a box clipped by each bound of each row, Sutherland–Hodgman), and its bounding box.
/// A general row is implied there when its value minus `tol` is ≤ 0 at every vertex. Built in
/// place ([`FixedRegion::build`]): [`build_stages`] keeps three and rebuilds them per stage.
struct FixedRegion {
    /// The polygon and the one being clipped into, by turns.
    vertices: [[(f64, f64); REGION_VERTICES]; 2],
    /// Which of the two holds the polygon.
    current: usize,
    len: usize,
    /// `(u_min, u_max, x_max)` of the vertices.
    bbox: (f64, f64, f64),
}

impl FixedRegion {
    const EMPTY: Self = FixedRegion {
        vertices: [[(0.0, 0.0); REGION_VERTICES]; 2],
        current: 0,
        len: 0,
        bbox: (0.0, 0.0, 0.0),
    };

    /// The region of `gp` under `bounds`, in place; `None` when it cannot be built (an
    /// unbounded `x`, too many rows, a value not finite): then nothing is pruned at this point.
    fn build<const R: usize>(
        &mut self,
        gp: &Gridpoint<R>,
        bounds: &super::RowBounds<R>,
    ) -> Option<&Self> {
        let x_max = gp.x_max;
        if !(x_max.is_finite() && x_max >= 0.0) || 4 + 2 * R > REGION_VERTICES {
            return None;
        }
        self.current = 0;
        self.len = 4;
        self.vertices[0][..4].copy_from_slice(&[
            (-U_BOX, 0.0),
            (U_BOX, 0.0),
            (U_BOX, x_max),
            (-U_BOX, x_max),
        ]);
        for k in 0..R {
            let (a, b, c) = (gp.a[k], gp.b[k], gp.c[k]);
            if bounds.hi[k].is_finite() {
                self.clip(a, b, c - bounds.hi[k]);
            }
            if bounds.lo[k].is_finite() {
                self.clip(-a, -b, bounds.lo[k] - c);
            }
        }
        let v = self.polygon();
        if v.is_empty() || !v.iter().all(|p| p.0.is_finite() && p.1.is_finite()) {
            return None;
        }
        self.bbox = v.iter().fold(
            (f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
            |(lo, hi, x), p| (lo.min(p.0), hi.max(p.0), x.max(p.1)),
        );
        Some(self)
    }

    /// The polygon's vertices.
    fn polygon(&self) -> &[(f64, f64)] {
        self.vertices[self.current].get(..self.len).unwrap_or(&[])
    }

    /// Keeps the part where `a u + b x + c ≤ 0` (into the other buffer).
    fn clip(&mut self, a: f64, b: f64, c: f64) {
        let [first, second] = &mut self.vertices;
        let (v, out) = if self.current == 0 {
            (&first[..self.len], second)
        } else {
            (&second[..self.len], first)
        };
        let mut n = 0;
        let f = |p: (f64, f64)| a * p.0 + b * p.1 + c;
        for (j, &p) in v.iter().enumerate() {
            let q = v[(j + 1) % v.len()];
            let (fp, fq) = (f(p), f(q));
            if fp <= 0.0 && n < REGION_VERTICES {
                out[n] = p;
                n += 1;
            }
            if (fp <= 0.0) != (fq <= 0.0) && n < REGION_VERTICES {
                let t = fp / (fp - fq);
                out[n] = (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
                n += 1;
            }
        }
        self.len = n;
        self.current = 1 - self.current;
    }

    /// Whether `c.a u + c.b x + c.c ≤ g − tol` holds on the bounding box (two products), the
    /// value finite ([`below`]).
    #[inline]
    fn box_implies(&self, c: &RowCoefficients, g: f64, tol: f64) -> bool {
        let (u_lo, u_hi, x_hi) = self.bbox;
        let u = if c.a > 0.0 { u_hi } else { u_lo };
        let x = if c.b > 0.0 { x_hi } else { 0.0 };
        below(c.a * u + c.b * x + c.c - g, tol)
    }

    /// Whether `c.a u + c.b x + c.c ≤ g − tol` holds at every vertex, the values finite.
    #[inline]
    fn vertices_imply(&self, c: &RowCoefficients, g: f64, tol: f64) -> bool {
        self.polygon()
            .iter()
            .all(|&(u, x)| below(c.a * u + c.b * x + c.c - g, tol))
    }

    /// Whether `c.a u + c.b x + c.c ≤ g − tol` holds on the whole region, the values finite:
    /// by the bounding box first, then vertex by vertex.
    #[inline]
    fn implies(&self, c: &RowCoefficients, g: f64, tol: f64) -> bool {
        self.box_implies(c, g, tol) || self.vertices_imply(c, g, tol)
    }
}

/// One of a stage's points for pruning: its region and the vectors' coefficients there
/// (`None`: the stage does not have this point).
type PrunePoint<'r, 'c> = Option<(&'r FixedRegion, &'c [VectorCoefficients])>;

/// The [`PrunePoint`] of a point (`None`: the stage does not have it) with its fixed rows and
/// vectors' coefficients, its region built into `region`; `None` when the stage has the
/// point but it has no region (nothing is pruned).
fn prune_point<'r, 'c, const R: usize>(
    region: &'r mut FixedRegion,
    at: Option<(&Gridpoint<R>, &'c [VectorCoefficients])>,
    bounds: &super::RowBounds<R>,
) -> Option<PrunePoint<'r, 'c>> {
    match at {
        None => Some(None),
        Some((gp, c)) => region.build(gp, bounds).map(|r| Some((r, c))),
    }
}

/// Rows up to which [`build_stages`] keeps each point's implied rows as bits (a point two
/// stages share is tested once); past it each stage tests row by row.
const CACHED_ROWS: usize = 4096;

/// Bits of up to [`CACHED_ROWS`] rows: row k at bit `k % 64` of word `k / 64`.
type RowBits = [u64; CACHED_ROWS / 64];

/// The rows of `polytopes` (at most [`CACHED_ROWS`]) implied at one of a stage's points into
/// `out`, of those set in `among` (the others are cleared); all of `among` when the stage does
/// not have the point. A row's coefficients are computed only for the rows of `among`.
fn implied_bits(
    point: PrunePoint<'_, '_>,
    polytopes: &Polytopes<'_>,
    among: &RowBits,
    out: &mut RowBits,
) {
    let Some((region, vectors)) = point else {
        *out = *among;
        return;
    };
    *out = [0; CACHED_ROWS / 64];
    for ((_, rows), w) in polytopes.blocks().zip(vectors) {
        let w = Projector::new(w);
        let (Some(normals), Some(limits)) = (
            polytopes.normals.get(rows.clone()),
            polytopes.limit.get(rows.clone()),
        ) else {
            continue;
        };
        for (k, (n, &g)) in rows.zip(normals.iter().zip(limits)) {
            let (word, bit) = (k / 64, k % 64);
            if among[word] >> bit & 1 == 1 && region.implies(&w.row(n), g, implied_tol(g)) {
                out[word] |= 1 << bit;
            }
        }
    }
}

/// Whether row k (normal `n`, limit `g`, of vector v) is implied at each of a stage's points
/// (the first where it is not ends the test).
#[inline]
fn implied_at_every_point(
    points: &[PrunePoint<'_, '_>; 3],
    v: usize,
    n: &[f64; VECTOR_DIM],
    g: f64,
) -> bool {
    let tol = implied_tol(g);
    points
        .iter()
        .all(|p| p.is_none_or(|(r, w)| w.get(v).is_some_and(|w| r.implies(&w.row(n), g, tol))))
}

/// A general row counts as implied by a point's fixed rows only with this much room, relative
/// to `1 + |g|`: the region's vertices come from intersections (a few ulp each), and a row that
/// touches the region is kept.
const IMPLIED_TOL: f64 = 1e-9;

/// The room [`IMPLIED_TOL`] of a row with limit `g`.
#[inline]
fn implied_tol(g: f64) -> f64 {
    IMPLIED_TOL * (1.0 + libm::fabs(g))
}

/// The stage LP rows of `rows` on the N + 1 gridpoints `grid` (their `s`, and with `prune`
/// their fixed rows) under `scheme`, into `out` and their keys ([`row_key`]) into `keys`, with
/// each stage's end in `ends` (N): for every stage and every row k, `g₀ − g_k ≤ 0`, then
/// (interpolation or interior points)
/// `g₁ − g_k ≤ 0`, then (interior points) `g_m ± (g₀ − g₁)/2 − g_k ≤ 0`. With interior points
/// the row then holds on the whole stage wherever it is quadratic along it, like the fixed rows
/// ([`super::constraints`]). With `prune` a row the stage's points' fixed rows already imply is
/// left out of that stage ([`Pruning`]).
///
/// `out` and `keys` need room for the rows kept: `N ·`[`rows_per_stage`] without `prune`,
/// usually far fewer with it.
///
/// Errors: [`ToppError::GeneralRows`] when the polytopes are not consistent
/// ([`Polytopes::is_consistent`]), a slice has the wrong length, a limit is not finite, a row
/// kept has a coefficient that is not finite (a vector's coefficient or a normal that is not
/// finite, or a product that overflows), `ends` is shorter than N, or the pruning's limits
/// ([`Pruning::limit`]) are not one finite value per row at most its own;
/// [`ToppError::StageRowCapacity`] when the rows kept do not fit
/// `out` or `keys` (with the rows needed); [`ToppError::GridTooShort`] for fewer than two
/// gridpoints.
pub fn build_stages<'o, const R: usize>(
    grid: &[Gridpoint<R>],
    rows: &GeneralRows<'_>,
    scheme: Scheme,
    prune: Option<Pruning<'_, R>>,
    out: &'o mut [Row],
    keys: &'o mut [u32],
    ends: &'o mut [usize],
) -> Result<GeneralStages<'o>, ToppError> {
    let n = grid.len().saturating_sub(1);
    if n == 0 {
        return Err(ToppError::GridTooShort {
            gridpoints: grid.len(),
        });
    }
    let polytopes = &rows.polytopes;
    let (m, nv) = (rows.m(), rows.vectors());
    let interior = rows.has_interior();
    let bad = ToppError::GeneralRows;
    let points = if interior { n } else { 0 };
    if !polytopes.is_consistent()
        || rows.grid.len() != (n + 1) * nv
        || rows.mid.len() != points * nv
        || rows.end.len() != points * nv
        || ends.len() < n
    {
        return Err(bad);
    }
    if let Some(p) = &prune
        && (p.mid.len() != points || p.end.len() != points)
    {
        return Err(bad);
    }
    // The polytopes with the limits the pruning tests the rows against.
    let tested = match prune.and_then(|p| p.limit) {
        Some(l)
            if l.len() != m
                || !l
                    .iter()
                    .zip(polytopes.limit)
                    .all(|(t, g)| t.is_finite() && t <= g) =>
        {
            return Err(bad);
        }
        Some(l) => Polytopes {
            limit: l,
            ..*polytopes
        },
        None => *polytopes,
    };
    // The coefficients' finiteness is checked on the rows kept: a row with a coefficient that
    // is not finite at a point the stage tests is never implied there ([`below`]), so the
    // stage keeps a form with that coefficient.
    if !polytopes.limit.iter().all(|g| g.is_finite()) {
        return Err(bad);
    }
    let with_end = scheme == Scheme::Interpolation || interior;
    let as_row = |c: RowCoefficients| Row::new(c.a, c.b, c.c);
    let mut regions = [FixedRegion::EMPTY, FixedRegion::EMPTY, FixedRegion::EMPTY];
    // The implied rows of the stage's start, end and midpoint ([`implied_bits`]), and whether
    // `bits[1]` holds the previous stage's end.
    let mut bits: [RowBits; 3] = [[0; CACHED_ROWS / 64]; 3];
    let mut previous_end_bits = false;
    let mut used = 0;
    for i in 0..n {
        let inv_2delta = 0.5 / (grid[i + 1].s - grid[i].s);
        let at = |j: usize| j * nv..(j + 1) * nv;
        let here = &rows.grid[at(i)];
        let end = if interior {
            &rows.end[at(i)]
        } else {
            &rows.grid[at(i + 1)]
        };
        let mid = rows.mid.get(at(i));
        // With few enough rows, each point's implied rows as bits, a point two stages share
        // (the end of one, the start of the next) tested once; else row by row.
        let mut stage_bits = false;
        let mut prunes = None;
        if let Some(p) = prune {
            let [r0, r1, rm] = &mut regions;
            let start_point = Some((&grid[i], here));
            let end_gridpoint = if interior {
                p.end.get(i)
            } else {
                grid.get(i + 1)
            };
            let end_point = end_gridpoint.filter(|_| with_end).map(|g| (g, end));
            let mid_point = p.mid.get(i).zip(mid);
            // Builds the point's region and writes its bits; false where it has no region.
            let test = |region: &mut FixedRegion, at, among: &RowBits, out: &mut RowBits| {
                prune_point(region, at, p.bounds)
                    .map(|q| implied_bits(q, &tested, among, out))
                    .is_some()
            };
            if m <= CACHED_ROWS {
                let shared = previous_end_bits
                    && i > 0
                    && (!interior
                        || (p.end.get(i - 1) == Some(&grid[i])
                            && rows.end.get(at(i - 1)) == Some(here)));
                // The start (unless shared) and the end (the next stage's start) for every
                // row, the midpoint for the rows both imply.
                let all = [u64::MAX; CACHED_ROWS / 64];
                let mut ok = true;
                let [start, end, mid] = &mut bits;
                if shared {
                    core::mem::swap(start, end);
                } else {
                    ok &= test(r0, start_point, &all, start);
                }
                let end_ok = test(r1, end_point, &all, end);
                previous_end_bits = end_ok && end_point.is_some();
                ok &= end_ok;
                let both: RowBits = core::array::from_fn(|w| start[w] & end[w]);
                ok &= test(rm, mid_point, &both, mid);
                stage_bits = ok;
            } else {
                // Each point the stage has, with its fixed region and coefficients; the stage
                // prunes nothing when one of its points has no region.
                prunes = match (
                    prune_point(r0, start_point, p.bounds),
                    prune_point(r1, end_point, p.bounds),
                    prune_point(rm, mid_point, p.bounds),
                ) {
                    (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                    _ => None,
                };
            }
        }
        for (v, block) in polytopes.blocks() {
            for k in block {
                let (n_k, g) = (&polytopes.normals[k], polytopes.limit[k]);
                let (word, bit) = (k / 64, k % 64);
                let implied = if stage_bits {
                    bits[2][word] >> bit & 1 == 1
                } else {
                    prunes
                        .as_ref()
                        .is_some_and(|p| implied_at_every_point(p, v, n_k, tested.limit[k]))
                };
                if implied {
                    continue;
                }
                let row_of = |w: &[VectorCoefficients]| as_row(w[v].row(n_k));
                let forms = super::constraints::stage_forms(
                    row_of(here),
                    with_end.then(|| row_of(end)),
                    mid.map(row_of),
                    inv_2delta,
                );
                for (form, f) in forms.into_iter().enumerate() {
                    let Some(f) = f else { continue };
                    if let (Some(slot), Some(key)) = (out.get_mut(used), keys.get_mut(used)) {
                        *slot = Row::new(f.a, f.b, f.c - g);
                        *key = row_key(k, form);
                    }
                    used += 1;
                }
            }
        }
        ends[i] = used;
    }
    let capacity = out.len().min(keys.len());
    if used > capacity {
        return Err(ToppError::StageRowCapacity {
            rows: used,
            capacity,
        });
    }
    // One test per row and no branch: the sum of a row's coefficients is finite only if each
    // is (finite values near `f64::MAX` whose sum overflows count as not finite too).
    let kept = out.get(..used).unwrap_or(&[]);
    if !kept
        .iter()
        .fold(true, |ok, r| ok & (r.a + r.b + r.c).is_finite())
    {
        return Err(bad);
    }
    Ok(GeneralStages {
        rows: kept,
        keys: keys.get(..used).unwrap_or(&[]),
        ends: ends.get(..n).unwrap_or(&[]),
    })
}

/// The ratio of a general row's value `f` to its limit `g`: `f / g` for `g > 0`, else
/// `1 + (f − g) / max(|g|, 1)` (≤ 1 exactly when `f ≤ g`), as for the fixed rows.
#[inline]
pub fn ratio(f: f64, g: f64) -> f64 {
    if g > 0.0 {
        f / g
    } else {
        1.0 + (f - g) / libm::fabs(g).max(1.0)
    }
}

/// The value `f` whose [`ratio`] to the limit `g` is `rho`.
#[inline]
pub fn value_at_ratio(rho: f64, g: f64) -> f64 {
    if g > 0.0 {
        rho * g
    } else {
        g + (rho - 1.0) * libm::fabs(g).max(1.0)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    extern crate std;
    use super::*;

    /// A row given by its own coefficients: a vector of its own ([`VectorCoefficients::of_row`]).
    fn coef(a: f64, b: f64, c: f64) -> VectorCoefficients {
        VectorCoefficients::of_row(RowCoefficients { a, b, c })
    }

    /// The normals and vector ends of `m` rows each on a vector of its own ([`coef`]).
    fn own_vectors(m: usize) -> (std::vec::Vec<[f64; VECTOR_DIM]>, std::vec::Vec<usize>) {
        (std::vec![FIRST_COMPONENT; m], (1..=m).collect())
    }

    #[test]
    fn a_rows_coefficients_and_values_are_its_normal_times_its_vectors() {
        let w = VectorCoefficients {
            a: [1.0, 2.0, 0.0, 0.0, 0.0, -1.0],
            b: [0.0, 1.0, 1.0, 0.0, 0.0, 0.0],
            c: [3.0, 0.0, 0.0, 0.0, 2.0, 0.0],
        };
        let n = [2.0, 1.0, 0.0, 0.0, 0.5, 1.0];
        assert_eq!(
            w.row(&n),
            RowCoefficients {
                a: 3.0,
                b: 1.0,
                c: 7.0
            }
        );
        assert_eq!(w.at(2.0, 1.0), [5.0, 5.0, 1.0, 0.0, 2.0, -2.0]);
        // Two vectors: rows 0 and 1 on the first, row 2 on the second.
        let second = coef(1.0, 1.0, 1.0);
        let normals = [n, FIRST_COMPONENT, [4.0, 0.0, 0.0, 0.0, 0.0, 0.0]];
        let polytopes = Polytopes {
            normals: &normals,
            limit: &[10.0, 1.0, 100.0],
            vector_ends: &[2, 3],
        };
        assert!(polytopes.is_consistent());
        assert_eq!(polytopes.vector_of(1), 0);
        assert_eq!(polytopes.vector_of(2), 1);
        let mut out = [0.0; 3];
        polytopes.values_at(&[w, second], 2.0, 1.0, &mut out);
        // 2·5 + 5 + 0.5·2 − 2 = 14; 5; 4·(2 + 1 + 1) = 16.
        assert_eq!(out, [14.0, 5.0, 16.0]);
        let mut some = [0.0; 2];
        polytopes.values_of(&[w, second], 2.0, 1.0, &[0, 2], &mut some);
        assert_eq!(some, [14.0, 16.0]);
        assert_eq!(polytopes.max_ratio_at(&[w, second], 2.0, 1.0), (5.0, 1));
        for ends in [&[3][..], &[1, 1, 3], &[2], &[1, 2, 3, 4], &[]] {
            let p = Polytopes {
                vector_ends: ends,
                ..polytopes
            };
            assert_eq!(p.is_consistent(), ends == [3], "{ends:?}");
        }
    }

    #[test]
    fn stage_rows_are_the_rows_of_both_ends_in_x_and_y_minus_the_limit() {
        // One row u + 2x + 3 ≤ 10 at s = 0 and 2u + x ≤ 10 at s = 0.5 (Δ = 0.5, 1/2Δ = 1).
        let grid = [Gridpoint::<1>::new(0.0), Gridpoint::<1>::new(0.5)];
        let limit = [10.0];
        let points = [coef(1.0, 2.0, 3.0), coef(2.0, 1.0, 0.0)];
        let (normals, vector_ends) = own_vectors(1);
        let rows = GeneralRows {
            polytopes: Polytopes {
                normals: &normals,
                limit: &limit,
                vector_ends: &vector_ends,
            },
            grid: &points,
            mid: &[],
            end: &[],
        };
        let (mut out, mut keys, mut ends) = ([Row::ZERO; 2], [0; 2], [0; 1]);
        let st = build_stages(
            &grid,
            &rows,
            Scheme::Interpolation,
            None,
            &mut out,
            &mut keys,
            &mut ends,
        )
        .unwrap();
        assert_eq!(st.ends, &[2]);
        assert_eq!(st.stage_keys(0), &[row_key(0, 0), row_key(0, 1)]);
        assert_eq!(st.position(0, row_key(0, 1)), Some(1));
        assert_eq!(st.position(0, row_key(0, 2)), None);
        // At i, u = y − x: (2 − 1) x + 1 y + 3 − 10; at i + 1 with y: −2 x + (2 + 1) y − 10.
        assert_eq!(
            st.stage(0),
            &[Row::new(1.0, 1.0, -7.0), Row::new(-2.0, 3.0, -10.0)]
        );
        assert!(st.stage(1).is_empty());
        let mut out = [Row::ZERO; 1];
        let st = build_stages(
            &grid,
            &rows,
            Scheme::Collocation,
            None,
            &mut out,
            &mut keys,
            &mut ends,
        )
        .unwrap();
        assert_eq!(st.stage(0), &[Row::new(1.0, 1.0, -7.0)]);
    }

    /// On random stages (ends shared with the next stage or not, points without a region, few
    /// rows and more than [`CACHED_ROWS`], polytopes on one to three vectors), every scheme:
    /// the stage rows are exactly the forms of the rows not implied at every point of their
    /// stage, found row by row from each row's coefficients.
    #[test]
    fn pruned_stages_keep_exactly_the_rows_not_implied_at_every_point() {
        let mut seed = 0x18_04_u64;
        let mut unit = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let bounds = super::super::RowBounds::<2> {
            lo: [-3.0, -2.0],
            hi: [3.0, 2.0],
        };
        let n = 6;
        let mut checked = [0_usize; 2];
        for (case, &m) in [40, 300, CACHED_ROWS + 7]
            .iter()
            .cycle()
            .take(9)
            .enumerate()
        {
            let point = |s: f64, unit: &mut dyn FnMut() -> f64| {
                let mut gp = Gridpoint::<2>::new(s);
                for k in 0..2 {
                    gp.a[k] = 0.5 + 1.5 * unit();
                    gp.b[k] = 2.0 * unit() - 1.0;
                    gp.c[k] = unit() - 0.5;
                }
                gp.x_max = if unit() < 0.1 {
                    f64::INFINITY
                } else {
                    1.0 + 3.0 * unit()
                };
                gp
            };
            let grid: std::vec::Vec<_> = (0..=n).map(|i| point(i as f64, &mut unit)).collect();
            // One to three vectors, the rows split among them; normals scaled so that a row's
            // coefficients spread like a vector component's.
            let nv = 1 + case % 3;
            let vector_ends: std::vec::Vec<usize> = (1..=nv).map(|v| v * m / nv).collect();
            let normals: std::vec::Vec<[f64; VECTOR_DIM]> = (0..m)
                .map(|_| core::array::from_fn(|_| (2.0 * unit() - 1.0) / 2.0))
                .collect();
            let coefficients = |count: usize, unit: &mut dyn FnMut() -> f64| {
                let mut component = || core::array::from_fn(|_| 2.0 * unit() - 1.0);
                (0..count * nv)
                    .map(|_| VectorCoefficients {
                        a: component(),
                        b: component(),
                        c: component(),
                    })
                    .collect::<std::vec::Vec<_>>()
            };
            let limit: std::vec::Vec<f64> = (0..m).map(|_| 0.5 + 7.5 * unit()).collect();
            let polytopes = Polytopes {
                normals: &normals,
                limit: &limit,
                vector_ends: &vector_ends,
            };
            let at_grid = coefficients(n + 1, &mut unit);
            let mid_points: std::vec::Vec<_> =
                (0..n).map(|i| point(i as f64 + 0.5, &mut unit)).collect();
            let at_mid = coefficients(n, &mut unit);
            // Stage ends: a copy of the next gridpoint (shared), its fixed rows with general
            // rows of their own, or a point of their own.
            let (mut end_points, mut at_end) = (std::vec::Vec::new(), std::vec::Vec::new());
            for i in 0..n {
                let draw = unit();
                if draw < 0.5 {
                    end_points.push(grid[i + 1]);
                    at_end.extend_from_slice(&at_grid[(i + 1) * nv..(i + 2) * nv]);
                } else if draw < 0.75 {
                    end_points.push(grid[i + 1]);
                    at_end.extend(coefficients(1, &mut unit));
                } else {
                    end_points.push(point(i as f64 + 1.0, &mut unit));
                    at_end.extend(coefficients(1, &mut unit));
                }
            }
            // Limits the pruning tests against, tighter than the rows' own.
            let tighter: std::vec::Vec<f64> = limit
                .iter()
                .map(|&g| g - unit() * (0.5 * g.abs() + 0.1))
                .collect();
            for (scheme, interior, tested) in [
                (Scheme::Interpolation, true, None),
                (Scheme::Interpolation, true, Some(&tighter[..])),
                (Scheme::Interpolation, false, None),
                (Scheme::Interpolation, false, Some(&tighter[..])),
                (Scheme::Collocation, false, None),
                (Scheme::Collocation, false, Some(&tighter[..])),
            ] {
                let rows = GeneralRows {
                    polytopes,
                    grid: &at_grid,
                    mid: if interior { &at_mid } else { &[] },
                    end: if interior { &at_end } else { &[] },
                };
                let (mid, end) = if interior {
                    (&mid_points[..], &end_points[..])
                } else {
                    (&[][..], &[][..])
                };
                let prune = Pruning {
                    bounds: &bounds,
                    mid,
                    end,
                    limit: tested,
                };
                let mut out = std::vec![Row::ZERO; n * rows_per_stage(m, scheme, interior)];
                let mut keys = std::vec![0; out.len()];
                let mut ends = std::vec![0; n];
                let st = build_stages(
                    &grid,
                    &rows,
                    scheme,
                    Some(prune),
                    &mut out,
                    &mut keys,
                    &mut ends,
                )
                .unwrap();
                let with_end = scheme == Scheme::Interpolation || interior;
                for i in 0..n {
                    // Each row's coefficients at point j of `v`.
                    let at = |v: &[VectorCoefficients], j: usize| -> std::vec::Vec<_> {
                        (0..m)
                            .map(|k| v[j * nv + polytopes.vector_of(k)].row(&normals[k]))
                            .collect()
                    };
                    let (here, next) = (at(&at_grid, i), at(&at_grid, i + 1));
                    let (end_gp, end_c) = if interior {
                        (end_points[i], at(&at_end, i))
                    } else {
                        (grid[i + 1], next)
                    };
                    let mut stage_points = std::vec![(grid[i], here.clone())];
                    if with_end {
                        stage_points.push((end_gp, end_c.clone()));
                    }
                    if interior {
                        stage_points.push((mid_points[i], at(&at_mid, i)));
                    }
                    let regions: Option<std::vec::Vec<_>> = stage_points
                        .iter()
                        .map(|(gp, _)| {
                            let mut r = FixedRegion::EMPTY;
                            let built = r.build(gp, &bounds).is_some();
                            built.then_some(r)
                        })
                        .collect();
                    let (mut expected, mut expected_keys) = (std::vec::Vec::new(), std::vec![]);
                    for k in 0..m {
                        // Tested against the pruning's limit, formed with the row's own.
                        let g = limit[k];
                        let t = tested.map_or(g, |l| l[k]);
                        let tol = implied_tol(t);
                        let implied = regions.as_ref().is_some_and(|r| {
                            r.iter()
                                .zip(&stage_points)
                                .all(|(r, (_, c))| r.implies(&c[k], t, tol))
                        });
                        checked[usize::from(implied)] += 1;
                        if implied {
                            continue;
                        }
                        let row = |c: &RowCoefficients| Row::new(c.a, c.b, c.c);
                        let forms = super::super::constraints::stage_forms(
                            row(&here[k]),
                            with_end.then(|| row(&end_c[k])),
                            interior.then(|| row(&at(&at_mid, i)[k])),
                            0.5,
                        );
                        for (form, f) in forms.into_iter().enumerate() {
                            if let Some(f) = f {
                                expected.push(Row::new(f.a, f.b, f.c - g));
                                expected_keys.push(row_key(k, form));
                            }
                        }
                    }
                    let what = || {
                        std::format!(
                            "case {case}, m {m}, {scheme:?}, {interior}, tighter limits {}: \
                             stage {i}",
                            tested.is_some()
                        )
                    };
                    assert_eq!(st.stage(i), &expected[..], "{}", what());
                    assert_eq!(st.stage_keys(i), &expected_keys[..], "{}", what());
                    for (j, &key) in expected_keys.iter().enumerate() {
                        assert_eq!(st.position(i, key), Some(j), "{}", what());
                    }
                }
            }
        }
        // Both outcomes occur often.
        assert!(checked.iter().all(|&c| c > 1000), "{checked:?}");
    }

    /// With pruning, a row the stage's points' fixed rows and `x ≤ x_max` imply is left out,
    /// one that cuts their region is kept, and one that only touches it is kept too.
    #[test]
    fn pruning_leaves_out_exactly_the_rows_the_fixed_rows_imply() {
        // Fixed row u ∈ [−2, 3] (a = 1), x ≤ 4, at both gridpoints.
        let mut grid = [Gridpoint::<1>::new(0.0), Gridpoint::<1>::new(0.5)];
        for g in &mut grid {
            g.a[0] = 1.0;
            g.x_max = 4.0;
        }
        let bounds = super::super::RowBounds::<1> {
            lo: [-2.0],
            hi: [3.0],
        };
        // Rows: u ≤ 5 (implied), x ≤ 3.5 (cuts), u + x ≤ 7 (touches at (3, 4)), −u ≤ 2 + 1e-3
        // (implied, with room).
        let limit = [5.0, 3.5, 7.0, 2.001];
        let at = [
            coef(1.0, 0.0, 0.0),
            coef(0.0, 1.0, 0.0),
            coef(1.0, 1.0, 0.0),
            coef(-1.0, 0.0, 0.0),
        ];
        let points: [VectorCoefficients; 8] = core::array::from_fn(|i| at[i % 4]);
        let (normals, vector_ends) = own_vectors(4);
        let rows = GeneralRows {
            polytopes: Polytopes {
                normals: &normals,
                limit: &limit,
                vector_ends: &vector_ends,
            },
            grid: &points,
            mid: &[],
            end: &[],
        };
        let (mut out, mut keys, mut ends) = ([Row::ZERO; 8], [0; 8], [0; 1]);
        let prune = Pruning {
            bounds: &bounds,
            mid: &[],
            end: &[],
            limit: None,
        };
        let mut kept = |grid: &[Gridpoint<1>]| -> (std::vec::Vec<usize>, Option<Row>) {
            let st = build_stages(
                grid,
                &rows,
                Scheme::Interpolation,
                Some(prune),
                &mut out,
                &mut keys,
                &mut ends,
            );
            st.map(|st| (st.ends.to_vec(), st.stage(0).first().copied()))
                .unwrap()
        };
        // Rows 1 and 2 kept, two forms each, in order: first g₀ of x ≤ 3.5.
        assert_eq!(kept(&grid), (std::vec![4], Some(Row::new(1.0, 0.0, -3.5))));
        // Without x_max nothing is implied.
        for g in &mut grid {
            g.x_max = f64::INFINITY;
        }
        assert_eq!(kept(&grid).0, std::vec![8]);
    }

    #[test]
    fn wrong_lengths_and_non_finite_values_are_refused() {
        let grid = [Gridpoint::<1>::new(0.0), Gridpoint::<1>::new(1.0)];
        let ok = [VectorCoefficients::ZERO; 2];
        let mut out = [Row::ZERO; 8];
        let (normals, vector_ends) = own_vectors(1);
        let try_with = |limit: &[f64], points: &[VectorCoefficients], out: &mut [Row]| {
            let rows = GeneralRows {
                polytopes: Polytopes {
                    normals: &normals,
                    limit,
                    vector_ends: &vector_ends,
                },
                grid: points,
                mid: &[],
                end: &[],
            };
            let (mut keys, mut ends) = ([0; 8], [0; 1]);
            build_stages(
                &grid,
                &rows,
                Scheme::Interpolation,
                None,
                out,
                &mut keys,
                &mut ends,
            )
            .map(|s| s.rows.len())
        };
        assert_eq!(try_with(&[1.0], &ok, &mut out), Ok(2));
        assert_eq!(
            try_with(&[1.0], &ok[..1], &mut out),
            Err(ToppError::GeneralRows)
        );
        assert_eq!(
            try_with(&[f64::INFINITY], &ok, &mut out),
            Err(ToppError::GeneralRows)
        );
        let nan = [coef(f64::NAN, 0.0, 0.0), VectorCoefficients::ZERO];
        assert_eq!(
            try_with(&[1.0], &nan, &mut out),
            Err(ToppError::GeneralRows)
        );
        assert_eq!(
            try_with(&[1.0], &ok, &mut out[..1]),
            Err(ToppError::StageRowCapacity {
                rows: 2,
                capacity: 1
            })
        );
        // A normal that is not finite makes the row's coefficients so.
        let bad_normal = [[f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0]];
        let rows = GeneralRows {
            polytopes: Polytopes {
                normals: &bad_normal,
                limit: &[1.0],
                vector_ends: &vector_ends,
            },
            grid: &[coef(1.0, 1.0, 1.0); 2],
            mid: &[],
            end: &[],
        };
        let (mut keys, mut ends) = ([0; 8], [0; 1]);
        assert_eq!(
            build_stages(
                &grid,
                &rows,
                Scheme::Collocation,
                None,
                &mut out,
                &mut keys,
                &mut ends
            )
            .map(|s| s.rows.len()),
            Err(ToppError::GeneralRows)
        );
        let rows = GeneralRows {
            polytopes: Polytopes {
                normals: &normals,
                limit: &[1.0],
                vector_ends: &vector_ends,
            },
            grid: &ok,
            mid: &[],
            end: &[],
        };
        let mut build = |grid: &[Gridpoint<1>], keys: &mut [u32], ends: &mut [usize]| {
            build_stages(grid, &rows, Scheme::Collocation, None, &mut out, keys, ends)
                .map(|s| s.rows.len())
        };
        assert_eq!(
            build(&grid[..1], &mut keys, &mut ends),
            Err(ToppError::GridTooShort { gridpoints: 1 })
        );
        assert_eq!(
            build(&grid, &mut keys, &mut []),
            Err(ToppError::GeneralRows)
        );
        assert_eq!(
            build(&grid, &mut [], &mut ends),
            Err(ToppError::StageRowCapacity {
                rows: 1,
                capacity: 0
            })
        );
        // The pruning's limits: one finite value per row, none above the row's own.
        let bounds = super::super::RowBounds::<1>::FREE;
        let mut with_limits = |limit: &[f64]| {
            let prune = Pruning {
                bounds: &bounds,
                mid: &[],
                end: &[],
                limit: Some(limit),
            };
            let (mut keys, mut ends) = ([0; 8], [0; 1]);
            build_stages(
                &grid,
                &rows,
                Scheme::Collocation,
                Some(prune),
                &mut out,
                &mut keys,
                &mut ends,
            )
            .map(|s| s.rows.len())
        };
        assert!(with_limits(&[1.0]).is_ok());
        assert!(with_limits(&[0.5]).is_ok());
        for bad in [
            &[1.5][..],
            &[f64::NAN],
            &[f64::NEG_INFINITY],
            &[0.5, 0.5],
            &[],
        ] {
            assert_eq!(with_limits(bad), Err(ToppError::GeneralRows), "{bad:?}");
        }
    }

    #[test]
    fn a_key_names_its_row() {
        for k in [0, 1, 569, MAX_GENERAL_ROWS - 1] {
            for form in 0..4 {
                assert_eq!(key_row(row_key(k, form)), k, "row {k}, form {form}");
            }
        }
    }

    #[test]
    fn the_ratio_is_the_fraction_of_a_positive_limit_and_an_excess_otherwise() {
        assert_eq!(ratio(5.0, 10.0), 0.5);
        assert_eq!(ratio(0.0, 0.0), 1.0);
        assert_eq!(ratio(-1.0, 0.0), 0.0);
        assert_eq!(ratio(-1.0, -2.0), 1.5);
        for (rho, g) in [(0.5, 10.0), (0.99, 0.0), (1.5, -2.0), (0.2, -0.5)] {
            assert!(
                (ratio(value_at_ratio(rho, g), g) - rho).abs() < 1e-15,
                "{rho} {g}"
            );
        }
    }
}
