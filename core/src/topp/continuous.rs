//! Limits in continuous time: a profile whose constraints hold between the gridpoints too.
//!
//! TOPP-RA (thesis Alg. 1) enforces the constraints at the gridpoints only; on stage i the
//! path acceleration `u_i` is constant and `ṡ² = (1 − σ) x_i + σ x_{i+1}` moves linearly, while
//! the coefficients `a(s), b(s), c(s)` follow the path, so a row can exceed its limit inside a
//! stage (by `O(Δ²)`: toppra issues #56, #150, #198 report the same). The planner's contract
//! here is instead: **every constraint holds along the whole trajectory to
//! `1 + `[`CONTINUOUS_RATIO_EXCESS`]**. [`solve_continuous`] gets there in three steps:
//!
//! 1. **Certified stages.** The grid is completed with the path's breakpoints (inside a stage
//!    the rows are then smooth in s; at a breakpoint where the path is only C¹ the stage
//!    before it ends with the segment before it), and every stage LP carries its interior
//!    points ([`super::Instance::interior`]): the rows of both ends and the midpoint
//!    combinations `g_m ± (g₀ − g₁)/2`, which bound any row that is quadratic along the stage
//!    (joint accelerations on a cubic path, exactly) and every smooth row up to `O(Δ³)`, plus
//!    two velocity rows of the same kind — see the stage LP in [`super::constraints`].
//! 2. **Check.** For each stage of the solved profile the constraints are evaluated at
//!    `σ = 1/4, 3/4` besides the ends and the midpoint (a general row only where it comes
//!    within [`FAR_BAND`] of its limit at those three); each row that comes within
//!    [`MODEL_BAND`] of its limit is interpolated through the five samples by a quartic in σ
//!    (exact for the quadratic rows, `O(Δ⁵)` for the others) and maximized on `[0, 1]`.
//! 3. **Refine.** Stages whose maximum exceeds `1 + `[`SPLIT_RATIO_EXCESS`] are split at their
//!    midpoint (its coefficients and those of the quarter points, already computed, become the
//!    new gridpoint and midpoints; the general rows' vectors, which the check evaluates at the
//!    quarter points as values only, are filled at the new midpoints), and the problem is
//!    solved again; at
//!    most [`MAX_REFINEMENT_ROUNDS`] rounds.
//!
//! The rows are conservative only where a limit is active at one end of a stage and not at the
//! other (a switch point), by at most a quarter of the row's curvature over the stage, so the
//! profile is within `O(Δ²)` of the unrefined one; on an arc of the time-optimal profile
//! (`g₀ = g₁` at the limit) they are tight.
//!
//! Everything is allocation-free: the caller lends [`ContinuousBuffers`] of the capacity the
//! refinement may grow the grid to.

use super::constraints::{Gridpoint, JointConstraints, RowBounds, Scheme};
use super::general::{self, GeneralRows, Polytopes, VectorCoefficients};
use super::{Instance, Interval, ToppError};
use crate::dynamics::{InverseDynamics, Robot};
use crate::lp2d::Row;
use crate::path::{Path, PiecewiseCubic};

/// Every constraint holds along the trajectory to `1 + CONTINUOUS_RATIO_EXCESS` of its limit.
pub const CONTINUOUS_RATIO_EXCESS: f64 = 1e-6;

/// Stages whose checked maximum exceeds `1 + SPLIT_RATIO_EXCESS` are split: half of
/// [`CONTINUOUS_RATIO_EXCESS`], the other half left for the error of the check's quartic
/// (`O(Δ⁵)` of the row's variation, far smaller).
pub const SPLIT_RATIO_EXCESS: f64 = 5e-7;

/// Rows whose five samples along a stage stay below `1 − MODEL_BAND` of their limit are not
/// interpolated: between samples σ/4 apart a smooth row moves by less than its curvature over
/// a sixteenth of the stage, orders of magnitude below this band.
pub const MODEL_BAND: f64 = 1e-2;

/// General rows whose values at a stage's ends and midpoint, and the quadratic through them,
/// stay below `1 − FAR_BAND` of their limit are not sampled at the quarter points: there a
/// smooth row departs from that quadratic by its third-order term over the stage, while the
/// check's quartic is trusted to `O(Δ⁵)` of the row, far below [`SPLIT_RATIO_EXCESS`], which
/// takes a third-order term far below this band. On the thesis grasp's experiment path (570
/// rows, N = 100) 97 % of the rows' stages are left out so, and no row left out comes within
/// [`MODEL_BAND`] of its limit at a quarter point.
pub const FAR_BAND: f64 = 0.25;

/// Refinement rounds before [`ToppError::NotRefined`]: each split divides a stage's
/// remaining excess by about 8 (it is `O(Δ³)`), so two or three rounds suffice in practice.
pub const MAX_REFINEMENT_ROUNDS: usize = 40;

/// Breakpoints closer than this (relative to the stage length) to a gridpoint are not inserted.
const BREAKPOINT_MERGE_REL: f64 = 1e-9;

/// The constraint coefficients of an instance at any path parameter: what
/// [`super::Instance`] holds at its gridpoints, for the stages' midpoints, the check and the
/// refinement.
pub trait RowSource<const R: usize> {
    /// `gp.s = s` and the rows and velocity bound at `s`.
    fn fill(&self, s: f64, gp: &mut Gridpoint<R>);

    /// The same as the limit from below `s` (they differ at a breakpoint where the path is
    /// not C²): what a stage ending at `s` is constrained by.
    fn fill_left(&self, s: f64, gp: &mut Gridpoint<R>);

    /// The path parameters where the rows are not smooth (the path's breakpoints), increasing.
    fn breakpoints(&self) -> &[f64];

    /// The polytopes of the general rows ([`super::general`]); none by default.
    fn general_polytopes(&self) -> Polytopes<'_> {
        Polytopes::NONE
    }

    /// The limits the pruning tests the general rows against ([`general::Pruning::limit`]):
    /// their own by default.
    fn general_prune_limits(&self) -> Option<&[f64]> {
        None
    }

    /// The coefficients of the general rows' vectors at `s` into `out` (one per vector of
    /// [`Self::general_polytopes`]); `left`: the limit from below `s`, as [`Self::fill_left`].
    /// Nothing by default.
    fn fill_general(&self, s: f64, left: bool, out: &mut [VectorCoefficients]) {
        let _ = (s, left, out);
    }
}

/// The rows of [`JointConstraints`] along a piecewise-cubic path (torques from `dynamics`).
#[derive(Debug, Clone, Copy)]
pub struct PathRows<'a, const DOF: usize, const K: usize, D> {
    /// The path.
    pub path: &'a PiecewiseCubic<DOF, K>,
    /// The limits.
    pub limits: &'a JointConstraints<DOF>,
    /// The inverse dynamics, needed with torque limits.
    pub dynamics: Option<&'a D>,
}

impl<'a, const DOF: usize, const K: usize> PathRows<'a, DOF, K, Robot<DOF>> {
    /// Rows without torque limits (no dynamics model).
    pub fn kinematic(path: &'a PiecewiseCubic<DOF, K>, limits: &'a JointConstraints<DOF>) -> Self {
        PathRows {
            path,
            limits,
            dynamics: None,
        }
    }
}

impl<const DOF: usize, const K: usize, const R: usize, D: InverseDynamics<DOF>> RowSource<R>
    for PathRows<'_, DOF, K, D>
{
    fn fill(&self, s: f64, gp: &mut Gridpoint<R>) {
        gp.s = s;
        let pt = self.path.eval(s);
        self.limits.fill(self.dynamics, &pt, gp);
    }

    fn fill_left(&self, s: f64, gp: &mut Gridpoint<R>) {
        gp.s = s;
        let pt = self.path.eval_left(s);
        self.limits.fill(self.dynamics, &pt, gp);
    }

    fn breakpoints(&self) -> &[f64] {
        self.path.breakpoints()
    }
}

/// Caller-owned buffers of [`solve_continuous`], all for one capacity `C` of gridpoints (the
/// grid may be refined up to `C`): `grid`, `k`, `x` hold `C`, the per-stage buffers `C − 1`.
/// After a solve the first `N + 1` (or `N`) entries hold the final grid and profile.
#[derive(Debug)]
pub struct ContinuousBuffers<'a, const R: usize> {
    /// Gridpoints with their coefficients.
    pub grid: &'a mut [Gridpoint<R>],
    /// Stage midpoints.
    pub midpoints: &'a mut [Gridpoint<R>],
    /// Stage ends from inside the stage ([`super::StageInterior::end`]).
    pub ends: &'a mut [Gridpoint<R>],
    /// The points at a quarter and three quarters of each stage (the check's samples).
    pub quarters: &'a mut [[Gridpoint<R>; 2]],
    /// The checked maximum ratio of each stage.
    pub stage_ratio: &'a mut [f64],
    /// Controllable sets `K_i`.
    pub k: &'a mut [Interval],
    /// Squared path velocities `x_i`.
    pub x: &'a mut [f64],
    /// Path accelerations `u_i`.
    pub u: &'a mut [f64],
    /// The general rows' coefficients and stage rows (empty slices without general rows).
    pub general: GeneralBuffers<'a>,
}

/// Caller-owned buffers of the general rows of a continuous solve, for `m` rows on `V` vectors
/// per point and a capacity of `C` gridpoints: `grid` holds `C·V` vectors' coefficients,
/// `midpoints` and `ends` `(C − 1)·V` (point-major, as [`GeneralRows`]), `vectors` `V`, `values`
/// `5m`, `near` `m`, and `stage_rows` and `stage_keys` the rows the pruned stages keep (at most
/// `(C − 1)·4m`; [`ToppError::StageRowCapacity`] says how many when they do not fit).
#[derive(Debug)]
pub struct GeneralBuffers<'a> {
    /// The vectors' coefficients at the gridpoints.
    pub grid: &'a mut [VectorCoefficients],
    /// At the stage midpoints.
    pub midpoints: &'a mut [VectorCoefficients],
    /// At the stage ends from inside.
    pub ends: &'a mut [VectorCoefficients],
    /// At one quarter point (the check's).
    pub vectors: &'a mut [VectorCoefficients],
    /// The rows' values at one stage's five samples (the check's).
    pub values: &'a mut [f64],
    /// The rows the check samples at a stage's quarter points ([`FAR_BAND`]).
    pub near: &'a mut [u32],
    /// The stage LP rows ([`general::build_stages`]).
    pub stage_rows: &'a mut [Row],
    /// Their keys (as many as `stage_rows`).
    pub stage_keys: &'a mut [u32],
    /// Where each stage's rows end (one per stage).
    pub stage_ends: &'a mut [usize],
}

impl GeneralBuffers<'_> {
    /// The capacity in gridpoints for `v` vectors per point (unlimited for `v = 0`).
    fn capacity(&self, v: usize) -> usize {
        if v == 0 {
            return usize::MAX;
        }
        let per_stage = (self.midpoints.len() / v)
            .min(self.ends.len() / v)
            .min(self.stage_ends.len());
        (self.grid.len() / v).min(per_stage.saturating_add(1))
    }
}

impl<const R: usize> ContinuousBuffers<'_, R> {
    /// The capacity in gridpoints for `v` vectors of general rows per point: the smallest that
    /// every buffer allows.
    pub fn capacity(&self, v: usize) -> usize {
        let per_stage = self
            .midpoints
            .len()
            .min(self.ends.len())
            .min(self.quarters.len())
            .min(self.stage_ratio.len())
            .min(self.u.len());
        self.grid
            .len()
            .min(self.k.len())
            .min(self.x.len())
            .min(per_stage.saturating_add(1))
            .min(self.general.capacity(v))
    }
}

/// What [`solve_continuous`] did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContinuousSolution {
    /// Final number of stages N.
    pub n_stages: usize,
    /// Path breakpoints added to the grid.
    pub breakpoints_inserted: usize,
    /// Stages split by the refinement, over all rounds.
    pub stages_split: usize,
    /// Solves: 1 when the first profile passed the check.
    pub rounds: usize,
    /// The checked maximum of every constraint ratio over the whole trajectory.
    pub max_ratio: f64,
    /// Where it is.
    pub max_ratio_s: f64,
}

/// Time-optimal parameterization whose constraints hold in continuous time (module doc):
/// [`prepare_grid`] then [`refine`]. The final grid, sets and profile are the first
/// `n_stages + 1` entries of `buf.grid`, `buf.k`, `buf.x` (and `n_stages` of `buf.u`,
/// `buf.midpoints`, `buf.ends`).
///
/// Errors: those of [`prepare_grid`] and [`refine`].
pub fn solve_continuous<const R: usize, S: RowSource<R>>(
    source: &S,
    s: &[f64],
    bounds: &RowBounds<R>,
    scheme: Scheme,
    start: Interval,
    terminal: Interval,
    buf: &mut ContinuousBuffers<'_, R>,
) -> Result<ContinuousSolution, ToppError> {
    let grid = prepare_grid(source, s, buf)?;
    refine(source, grid, bounds, scheme, start, terminal, buf)
}

/// The grid a continuous solve starts from: `(N, breakpoints inserted)` of [`prepare_grid`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PreparedGrid {
    /// Stages.
    pub n_stages: usize,
    /// Path breakpoints added to the given grid.
    pub breakpoints_inserted: usize,
}

/// Setup of a continuous solve: the grid `s` (increasing, ≥ 2 points) completed with
/// `source`'s breakpoints that fall strictly inside a stage, its coefficients into `buf.grid`,
/// those of the stage midpoints into `buf.midpoints` and of the stage ends, from inside, into
/// `buf.ends` (at a breakpoint [`RowSource::fill_left`], else a copy of the next gridpoint).
///
/// Errors: [`ToppError::GridTooShort`], [`ToppError::GridNotIncreasing`] for `s`,
/// [`ToppError::RefinementCapacity`] when the buffers cannot hold the grid (with the
/// gridpoints the next step needs: the result never depends on the buffers' size).
pub fn prepare_grid<const R: usize, S: RowSource<R>>(
    source: &S,
    s: &[f64],
    buf: &mut ContinuousBuffers<'_, R>,
) -> Result<PreparedGrid, ToppError> {
    let nv = source.general_polytopes().vectors();
    let capacity = buf.capacity(nv);
    let (n, inserted) = initial_grid(source, s, buf.grid, capacity)?;
    let breaks = source.breakpoints();
    let stages = buf.grid[..=n].windows(2).zip(buf.midpoints.iter_mut());
    for (((w, m), e), q) in stages.zip(buf.ends.iter_mut()).zip(buf.quarters.iter_mut()) {
        source.fill(0.5 * (w[0].s + w[1].s), m);
        q[0].s = f64::NAN; // filled by the first check
        if breaks.contains(&w[1].s) {
            source.fill_left(w[1].s, e);
        } else {
            *e = w[1];
        }
    }
    if nv > 0 {
        let g = &mut buf.general;
        for (i, gp) in buf.grid[..=n].iter().enumerate() {
            source.fill_general(gp.s, false, &mut g.grid[i * nv..(i + 1) * nv]);
        }
        for i in 0..n {
            let (a, b) = (buf.grid[i].s, buf.grid[i + 1].s);
            let at = |j: usize| j * nv..(j + 1) * nv;
            source.fill_general(0.5 * (a + b), false, &mut g.midpoints[at(i)]);
            if breaks.contains(&b) {
                source.fill_general(b, true, &mut g.ends[at(i)]);
            } else {
                g.ends[at(i)].copy_from_slice(&g.grid[at(i + 1)]);
            }
        }
    }
    Ok(PreparedGrid {
        n_stages: n,
        breakpoints_inserted: inserted,
    })
}

/// TOPP-RA ([`super::solve`]) on the prepared grid with its midpoints, the check, and
/// refinement until every stage is within `1 + `[`SPLIT_RATIO_EXCESS`] (module doc).
///
/// Errors: those of [`super::solve`] on the refined instance (infeasibility names a gridpoint
/// of the refined grid), [`ToppError::RefinementCapacity`] when the grid would outgrow the
/// buffers, [`ToppError::StageRowCapacity`] when the general rows' stage rows do not fit,
/// [`ToppError::GeneralRows`] when the polytopes are not consistent, `buf.general.values` holds
/// fewer than `5m`, `buf.general.near` fewer than `m` or `buf.general.vectors` fewer than `V`,
/// and
/// [`ToppError::NotRefined`] after [`MAX_REFINEMENT_ROUNDS`].
pub fn refine<const R: usize, S: RowSource<R>>(
    source: &S,
    grid: PreparedGrid,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    start: Interval,
    terminal: Interval,
    buf: &mut ContinuousBuffers<'_, R>,
) -> Result<ContinuousSolution, ToppError> {
    // Every index below is < `capacity`, which every buffer holds.
    let polytopes = source.general_polytopes();
    let (m, nv) = (polytopes.m(), polytopes.vectors());
    let capacity = buf.capacity(nv);
    let mut n = grid.n_stages;
    if n + 1 > capacity {
        return Err(ToppError::RefinementCapacity {
            gridpoints: n + 1,
            capacity,
        });
    }
    let g = &buf.general;
    if !polytopes.is_consistent()
        || g.values.len() < 5 * m
        || g.near.len() < m
        || g.vectors.len() < nv
    {
        return Err(ToppError::GeneralRows);
    }
    let mut split_total = 0;
    let mut round = 0;
    loop {
        round += 1;
        let mut instance = Instance::new(&buf.grid[..=n], bounds, scheme)
            .with_interior(&buf.midpoints[..n], &buf.ends[..n]);
        if m > 0 {
            let g = &mut buf.general;
            let rows = GeneralRows {
                polytopes,
                grid: &g.grid[..(n + 1) * nv],
                mid: &g.midpoints[..n * nv],
                end: &g.ends[..n * nv],
            };
            let prune = general::Pruning {
                bounds,
                mid: &buf.midpoints[..n],
                end: &buf.ends[..n],
                limit: source.general_prune_limits(),
            };
            let stages = general::build_stages(
                &buf.grid[..=n],
                &rows,
                scheme,
                Some(prune),
                g.stage_rows,
                g.stage_keys,
                g.stage_ends,
            )?;
            instance = instance.with_general(stages);
        }
        super::solve(
            &instance,
            start,
            terminal,
            &mut buf.k[..=n],
            &mut buf.x[..=n],
            &mut buf.u[..n],
        )?;
        let (max_ratio, max_ratio_s, to_split) = check(source, buf, n, bounds, m > 0);
        if to_split == 0 {
            return Ok(ContinuousSolution {
                n_stages: n,
                breakpoints_inserted: grid.breakpoints_inserted,
                stages_split: split_total,
                rounds: round,
                max_ratio,
                max_ratio_s,
            });
        }
        if round == MAX_REFINEMENT_ROUNDS {
            return Err(ToppError::NotRefined {
                ratio: max_ratio,
                s: max_ratio_s,
            });
        }
        if n + to_split + 1 > capacity {
            return Err(ToppError::RefinementCapacity {
                gridpoints: n + to_split + 1,
                capacity,
            });
        }
        split(buf, n, to_split, nv);
        n += to_split;
        split_total += to_split;
        if nv > 0 {
            // The halves of a split stage (quarter points still to fill) need the general rows'
            // vectors at their midpoints, the old quarter points.
            for i in 0..n {
                if buf.quarters[i][0].s.is_nan() {
                    let s = 0.5 * (buf.grid[i].s + buf.grid[i + 1].s);
                    let at = i * nv..(i + 1) * nv;
                    source.fill_general(s, false, &mut buf.general.midpoints[at]);
                }
            }
        }
    }
}

/// The grid `s` completed with the breakpoints of `source` that fall strictly inside a stage
/// (not within [`BREAKPOINT_MERGE_REL`] of its ends), each point filled: `(N, inserted)`.
fn initial_grid<const R: usize, S: RowSource<R>>(
    source: &S,
    s: &[f64],
    grid: &mut [Gridpoint<R>],
    capacity: usize,
) -> Result<(usize, usize), ToppError> {
    if s.len() < 2 {
        return Err(ToppError::GridTooShort {
            gridpoints: s.len(),
        });
    }
    let mut prev = f64::NEG_INFINITY;
    for (i, &si) in s.iter().enumerate() {
        if !si.is_finite() || si <= prev {
            return Err(ToppError::GridNotIncreasing { gridpoint: i });
        }
        prev = si;
    }
    let mut len = 0;
    let mut inserted = 0;
    let breaks = source.breakpoints();
    let mut put = |v: f64, len: &mut usize| -> Result<(), ToppError> {
        let gp = grid.get_mut(*len).ok_or(ToppError::RefinementCapacity {
            gridpoints: *len + 1,
            capacity,
        })?;
        source.fill(v, gp);
        *len += 1;
        Ok(())
    };
    // A breakpoint within the merge margin of a gridpoint moves the gridpoint onto it (a grid
    // computed as `i·step` and knots computed as `i/N` differ by an ulp): then the stages on
    // either side are each on one segment, and the one before ends with its own segment.
    let snap = |v: f64, margin: f64| {
        breaks
            .iter()
            .copied()
            .find(|&b| (b - v).abs() <= margin)
            .unwrap_or(v)
    };
    let mut next_break = 0;
    for (i, w) in s.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let margin = BREAKPOINT_MERGE_REL * (b - a);
        let before = if i == 0 {
            margin
        } else {
            margin.min(BREAKPOINT_MERGE_REL * (a - s[i - 1]))
        };
        put(snap(a, before), &mut len)?;
        while let Some(&bp) = breaks.get(next_break) {
            if bp >= b - margin {
                break;
            }
            next_break += 1;
            if bp > a + margin {
                put(bp, &mut len)?;
                inserted += 1;
            }
        }
    }
    let (last, before_last) = (s[s.len() - 1], s[s.len() - 2]);
    put(
        snap(last, BREAKPOINT_MERGE_REL * (last - before_last)),
        &mut len,
    )?;
    if len > capacity {
        return Err(ToppError::RefinementCapacity {
            gridpoints: len,
            capacity,
        });
    }
    Ok((len - 1, inserted))
}

/// A stage whose velocity caps sit more than this fraction below the velocity bound at its
/// ends, while the profile rides them, gives away speed: it is split (see [`velocity_loose`]).
const VELOCITY_LOOSE_REL: f64 = 2e-3;

/// Whether the profile `(x, y)` of a stage rides velocity caps that give away more than
/// [`VELOCITY_LOOSE_REL`] of the bound at the stage's ends (the bound bends sharply along the
/// stage), or rides the conservative velocity rows of a stage where the bound varies too much
/// for the caps' quadratic model (a joint's `p′` passing near zero): splitting such a stage
/// quarters its bend, and the time it loses, until the caps are as good as the bound.
fn velocity_loose<const R: usize>(
    here: &Gridpoint<R>,
    mid: &Gridpoint<R>,
    end: &Gridpoint<R>,
    x: f64,
    y: f64,
) -> bool {
    const RIDES: f64 = 1.0 - 1e-6;
    let mut row_rides = false;
    let (x_cap, y_cap) = super::constraints::stage_velocity(here, mid, end, |r| {
        row_rides |= r.a * x + r.b * y + r.c >= -1e-6;
    });
    let cap_loose =
        |v: f64, cap: f64, bound: f64| v >= RIDES * cap && cap < (1.0 - VELOCITY_LOOSE_REL) * bound;
    cap_loose(x, x_cap, here.x_max) || cap_loose(y, y_cap, end.x_max) || row_rides
}

/// Check every stage of the solved profile (quarter points into `buf.quarters`, ratios into
/// `buf.stage_ratio`, +∞ for a stage to split): `(max ratio, its s, stages to split)`. A
/// stage is split where a constraint exceeds `1 + `[`SPLIT_RATIO_EXCESS`] inside it, or where
/// its velocity caps cost speed ([`velocity_loose`]).
fn check<const R: usize, S: RowSource<R>>(
    source: &S,
    buf: &mut ContinuousBuffers<'_, R>,
    n: usize,
    bounds: &RowBounds<R>,
    general: bool,
) -> (f64, f64, usize) {
    let (mut max_ratio, mut max_s, mut to_split) = (0.0_f64, buf.grid[0].s, 0);
    for i in 0..n {
        let here = &buf.grid[i];
        let delta = buf.grid[i + 1].s - here.s;
        let q = &mut buf.quarters[i];
        // The quarter points do not depend on the profile: computed once per stage (a stage
        // keeps them across rounds; `split` marks the new halves' as missing).
        if q[0].s.is_nan() {
            source.fill(here.s + 0.25 * delta, &mut q[0]);
            source.fill(here.s + 0.75 * delta, &mut q[1]);
        }
        let samples = [here, &q[0], &buf.midpoints[i], &q[1], &buf.ends[i]];
        let (x, y, u) = (buf.x[i], buf.x[i + 1], buf.u[i]);
        let (mut ratio, mut sigma) = stage_max_ratio(&samples, bounds, x, y, u);
        if general {
            let profile = [x, y, u];
            let (r, at) = general_stage_check(source, &mut buf.general, i, here.s, delta, profile);
            if r > ratio || r.is_nan() {
                (ratio, sigma) = (r, at);
            }
        }
        let split_it = ratio > 1.0 + SPLIT_RATIO_EXCESS
            || velocity_loose(here, &buf.midpoints[i], &buf.ends[i], x, y);
        // `split` reads the marks: a stage to split is marked +∞.
        buf.stage_ratio[i] = if split_it { f64::INFINITY } else { ratio };
        if split_it {
            to_split += 1;
        }
        if ratio > max_ratio {
            max_ratio = ratio;
            max_s = here.s + sigma * delta;
        }
    }
    (max_ratio, max_s, to_split)
}

/// Split every stage whose ratio exceeds `1 + SPLIT_RATIO_EXCESS` at its midpoint, in place
/// from the back (`to_split` of them; the buffers hold `n + to_split + 1` gridpoints).
fn split<const R: usize>(
    buf: &mut ContinuousBuffers<'_, R>,
    n: usize,
    to_split: usize,
    vectors: usize,
) {
    let mut g = n + to_split; // next gridpoint slot to write
    let mut m = n + to_split; // one past the next midpoint slot to write
    for i in (0..n).rev() {
        if vectors > 0 {
            split_general(&mut buf.general, vectors, i, g, m, buf.stage_ratio[i]);
        }
        buf.grid[g] = buf.grid[i + 1];
        g -= 1;
        if buf.stage_ratio[i] > 1.0 + SPLIT_RATIO_EXCESS {
            // The second half keeps the stage's end; the first ends at the old midpoint,
            // inside the stage where the rows are smooth.
            let [q0, q1] = buf.quarters[i];
            let (mid, end) = (buf.midpoints[i], buf.ends[i]);
            buf.grid[g] = mid;
            g -= 1;
            buf.midpoints[m - 1] = q1;
            buf.ends[m - 1] = end;
            buf.midpoints[m - 2] = q0;
            buf.ends[m - 2] = mid;
            buf.quarters[m - 1][0].s = f64::NAN;
            buf.quarters[m - 2][0].s = f64::NAN;
            m -= 2;
        } else {
            buf.midpoints[m - 1] = buf.midpoints[i];
            buf.ends[m - 1] = buf.ends[i];
            buf.quarters[m - 1] = buf.quarters[i];
            m -= 1;
        }
    }
    debug_assert!(g == 0 && m == 0);
}

/// [`split`]'s moves of stage i for the general rows' vectors (`nv` per point): `g` the
/// gridpoint slot and `mid` one past the midpoint slot [`split`] writes next. Every source
/// is read before its slot can be overwritten: destinations are never below sources. A split
/// stage's midpoint becomes the gridpoint and the first half's end; the halves' own midpoints
/// are left for [`refine`] to fill.
fn split_general(
    buf: &mut GeneralBuffers<'_>,
    nv: usize,
    i: usize,
    g: usize,
    mid: usize,
    stage_ratio: f64,
) {
    let at = |j: usize| j * nv..(j + 1) * nv;
    buf.grid.copy_within(at(i + 1), g * nv);
    if stage_ratio > 1.0 + SPLIT_RATIO_EXCESS {
        // The halves' midpoints are filled after the split ([`refine`]).
        buf.grid[at(g - 1)].copy_from_slice(&buf.midpoints[at(i)]);
        buf.ends.copy_within(at(i), (mid - 1) * nv);
        buf.ends[at(mid - 2)].copy_from_slice(&buf.midpoints[at(i)]);
    } else {
        buf.midpoints.copy_within(at(i), (mid - 1) * nv);
        buf.ends.copy_within(at(i), (mid - 1) * nv);
    }
}

/// `ṡ²` at sample `j` of a stage's five (σ = j/4) from its ends' `x0`, `x1` (never below 0).
#[inline]
pub fn stage_sample_x(x0: f64, x1: f64, j: usize) -> f64 {
    (x0 + 0.25 * j as f64 * (x1 - x0)).max(0.0)
}

/// The largest ratio of the general rows along stage i (from `s0`, `delta` long, with the
/// profile `[x, y, u]`) and its σ: their values at the stage's ends and midpoint from the
/// vectors the stage LP was built from; the rows that come within [`FAR_BAND`] of their limit
/// there, or whose quadratic through those three values does, also at the quarter points (the
/// vectors from the source, only when there is such a row; the values depend on the profile,
/// so every round), and through [`row_stage_max_ratio`]; the others by their largest value.
fn general_stage_check<const R: usize, S: RowSource<R>>(
    source: &S,
    g: &mut GeneralBuffers<'_>,
    i: usize,
    s0: f64,
    delta: f64,
    [x, y, u]: [f64; 3],
) -> (f64, f64) {
    let polytopes = source.general_polytopes();
    let limits = polytopes.limit;
    let (m, nv) = (polytopes.m(), polytopes.vectors());
    let at = |j: usize| j * nv..(j + 1) * nv;
    let (known, quarters) = g.values.split_at_mut(3 * m);
    let points = [&g.grid[at(i)], &g.midpoints[at(i)], &g.ends[at(i)]];
    for (j, (out, w)) in known.chunks_mut(m).zip(points).enumerate() {
        polytopes.values_at(w, u, stage_sample_x(x, y, 2 * j), out);
    }
    let (v0, rest) = known.split_at(m);
    let (vm, v1) = rest.split_at(m);
    let mut best = (0.0_f64, 0.0_f64);
    let mut near = 0;
    for (k, &limit) in limits.iter().enumerate() {
        let (f0, fm, f1) = (v0[k], vm[k], v1[k]);
        // Plain comparisons (one instruction each): a NaN fails the screen below.
        let larger = |a: f64, b: f64| if a > b { a } else { b };
        let largest = larger(larger(f0, fm), f1);
        // On [0, 1] the quadratic through the three exceeds the largest by at most an eighth
        // of their second difference (its vertex lies within σ = 1/4 of a sample).
        let bound = largest + 0.125 * libm::fabs(f0 - 2.0 * fm + f1);
        let far = bound < general::value_at_ratio(1.0 - FAR_BAND, limit);
        if far {
            if largest > general::value_at_ratio(best.0, limit) {
                let sigma = if largest == f0 {
                    0.0
                } else if largest == fm {
                    0.5
                } else {
                    1.0
                };
                best = (general::ratio(largest, limit), sigma);
            }
        } else if let (Some(slot), Ok(k)) = (g.near.get_mut(near), u32::try_from(k)) {
            *slot = k;
            near += 1;
        }
    }
    let near = g.near.get(..near).unwrap_or(&[]);
    if near.is_empty() {
        return best;
    }
    let (q1, q3) = quarters.split_at_mut(m);
    for (j, out) in [(1, &mut q1[..near.len()]), (3, &mut q3[..near.len()])] {
        let s = s0 + 0.25 * j as f64 * delta;
        source.fill_general(s, false, g.vectors);
        polytopes.values_of(g.vectors, u, stage_sample_x(x, y, j), near, out);
    }
    for (n, &k) in near.iter().enumerate() {
        let k = k as usize;
        let v = [v0[k], q1[n], vm[k], q3[n], v1[k]];
        let (r, sigma) = row_stage_max_ratio(&v, limits[k]);
        if r > best.0 || r.is_nan() {
            best = (r, sigma);
        }
    }
    best
}

/// The largest ratio of the general rows (limits `limit`) along one stage from their values at
/// its five samples (`samples[j][k]`: row k at σ = j/4, its `ṡ²` from [`stage_sample_x`]), as
/// [`stage_max_ratio`] does for the fixed rows: the largest sample, and the maximum of the
/// quartic through them where a sample comes within [`MODEL_BAND`] of the limit. Returns the
/// ratio and its σ.
pub fn general_stage_max_ratio(samples: &[&[f64]; 5], limit: &[f64]) -> (f64, f64) {
    let m = limit.len();
    let [Some(s0), Some(s1), Some(s2), Some(s3), Some(s4)] = samples.map(|s| s.get(..m)) else {
        return (f64::NAN, 0.0);
    };
    let mut best = (0.0_f64, 0.0_f64);
    for (k, &g) in limit.iter().enumerate() {
        let v = [s0[k], s1[k], s2[k], s3[k], s4[k]];
        // Most rows stay below the band and below the stage's largest ratio so far: one
        // comparison each (the ratio grows with the value, general::ratio).
        let screen = general::value_at_ratio(best.0.min(1.0 - MODEL_BAND), g);
        // Plain comparisons (one instruction each): a NaN is caught by the sum.
        let larger = |a: f64, b: f64| if a > b { a } else { b };
        let largest = larger(larger(larger(v[0], v[1]), larger(v[2], v[3])), v[4]);
        if largest < screen && !(v[0] + v[1] + v[2] + v[3] + v[4]).is_nan() {
            continue;
        }
        let (r, sigma) = row_stage_max_ratio(&v, g);
        if r > best.0 || r.is_nan() {
            best = (r, sigma);
        }
    }
    best
}

/// The largest ratio of one general row (limit `g`) along a stage from its values `v` at the
/// five samples, and its σ: the largest sample, or the maximum of the quartic through them
/// where a sample comes within [`MODEL_BAND`] of the limit.
fn row_stage_max_ratio(v: &[f64; 5], g: f64) -> (f64, f64) {
    let (mut v_max, mut sigma) = (f64::NEG_INFINITY, 0.0);
    for (j, &vj) in v.iter().enumerate() {
        if vj > v_max || vj.is_nan() {
            (v_max, sigma) = (vj, 0.25 * j as f64);
        }
    }
    let mut r = general::ratio(v_max, g);
    if r >= 1.0 - MODEL_BAND {
        let (s_max, v_max) = Quartic::through(v).extremum(true);
        let rq = general::ratio(v_max, g);
        if rq > r {
            (r, sigma) = (rq, s_max);
        }
    }
    (r, sigma)
}

/// The largest constraint ratio along one stage from its five samples at σ = 0, 1/4, 1/2,
/// 3/4 and 1, with `ṡ² = x0 + σ (x1 − x0)` and path acceleration `u`: each row and the
/// velocity ratio `√(ṡ²/x_max)` interpolated by a quartic in σ where they come within
/// [`MODEL_BAND`] of the limit. Returns the ratio and its σ.
pub fn stage_max_ratio<const R: usize>(
    samples: &[&Gridpoint<R>; 5],
    bounds: &RowBounds<R>,
    x0: f64,
    x1: f64,
    u: f64,
) -> (f64, f64) {
    let sd_sq = |j: usize| stage_sample_x(x0, x1, j);
    let mut best = (0.0_f64, 0.0_f64);
    let mut keep = |r: f64, sigma: f64| {
        if r > best.0 || r.is_nan() {
            best = (r, sigma);
        }
    };
    for k in 0..R {
        let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
        if !lo.is_finite() && !hi.is_finite() {
            continue;
        }
        let v: [f64; 5] = core::array::from_fn(|j| {
            samples[j].a[k] * u + samples[j].b[k] * sd_sq(j) + samples[j].c[k]
        });
        let ratio = |usage: f64| super::constraints::row_ratio(usage, bounds, k);
        let (mut r, mut sigma) = (0.0_f64, 0.0);
        for (j, &vj) in v.iter().enumerate() {
            if ratio(vj) > r {
                (r, sigma) = (ratio(vj), 0.25 * j as f64);
            }
        }
        if r >= 1.0 - MODEL_BAND {
            let q = Quartic::through(&v);
            let (s_max, v_max) = q.extremum(true);
            let (s_min, v_min) = q.extremum(false);
            if ratio(v_max) > r {
                (r, sigma) = (ratio(v_max), s_max);
            }
            if ratio(v_min) > r {
                (r, sigma) = (ratio(v_min), s_min);
            }
        }
        keep(r, sigma);
    }
    // Velocity: ρ² = w ṡ² per first-order row (a joint's velocity, smooth along the stage),
    // or ṡ² / x_max where the gridpoints carry no first-order rows.
    let any_rows = (0..R).any(|k| samples.iter().any(|g| g.w[k] > 0.0));
    let velocity = |rho_sq: [f64; 5], keep: &mut dyn FnMut(f64, f64)| {
        let (mut r2, mut sigma) = (0.0_f64, 0.0);
        for (j, &v) in rho_sq.iter().enumerate() {
            if v > r2 || v.is_nan() {
                (r2, sigma) = (v, 0.25 * j as f64);
            }
        }
        if r2.is_finite() && r2 >= (1.0 - MODEL_BAND) * (1.0 - MODEL_BAND) {
            let (s_max, v_max) = Quartic::through(&rho_sq).extremum(true);
            if v_max > r2 {
                (r2, sigma) = (v_max, s_max);
            }
        }
        keep(libm::sqrt(r2), sigma);
    };
    if any_rows {
        for k in 0..R {
            let rho_sq: [f64; 5] = core::array::from_fn(|j| samples[j].w[k] * sd_sq(j));
            velocity(rho_sq, &mut keep);
        }
    } else {
        let rho_sq: [f64; 5] = core::array::from_fn(|j| {
            let xm = samples[j].x_max;
            if xm.is_finite() && xm > 0.0 {
                sd_sq(j) / xm
            } else if xm == 0.0 && sd_sq(j) > 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        });
        velocity(rho_sq, &mut keep);
    }
    best
}

/// The quartic through five samples at `σ = 0, 1/4, 1/2, 3/4, 1`, in Newton's forward
/// difference form in `r = 4σ`.
#[derive(Debug, Clone, Copy)]
struct Quartic {
    d: [f64; 5],
}

impl Quartic {
    fn through(v: &[f64; 5]) -> Self {
        let mut d = *v;
        for order in 1..5 {
            for j in (order..5).rev() {
                d[j] -= d[j - 1];
            }
        }
        Quartic { d }
    }

    fn at(&self, sigma: f64) -> f64 {
        let r = 4.0 * sigma;
        let d = &self.d;
        // d0 + r (d1 + (r−1)/2 (d2 + (r−2)/3 (d3 + (r−3)/4 d4)))
        d[0] + r
            * (d[1] + 0.5 * (r - 1.0) * (d[2] + (r - 2.0) / 3.0 * (d[3] + 0.25 * (r - 3.0) * d[4])))
    }

    /// The maximum (`max = true`) or minimum on `[0, 1]` and where: Newton's method on the
    /// derivative from the best of the five samples (exact in one step for a quadratic),
    /// kept if it stays within a quarter of the stage of that sample and improves on it.
    fn extremum(&self, max: bool) -> (f64, f64) {
        let sign = if max { 1.0 } else { -1.0 };
        let mut best = (0.0, sign * self.at(0.0));
        for j in 1..5 {
            let s = 0.25 * j as f64;
            let v = sign * self.at(s);
            if v > best.1 {
                best = (s, v);
            }
        }
        let c = self.monomial();
        let (lo, hi) = ((best.0 - 0.25).max(0.0), (best.0 + 0.25).min(1.0));
        let mut s = best.0;
        for _ in 0..NEWTON_ITERS {
            let d1 = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * 4.0 * c[4]));
            let d2 = 2.0 * c[2] + s * (6.0 * c[3] + s * 12.0 * c[4]);
            if sign * d2 >= 0.0 {
                break; // not concave towards the extremum sought: keep the sample
            }
            let next = s - d1 / d2;
            if !(next >= lo && next <= hi) {
                break;
            }
            s = next;
        }
        let v = sign * self.at(s);
        let (s, v) = if v > best.1 { (s, v) } else { best };
        (s, sign * v)
    }

    /// The coefficients in σ, `Σ c_k σ^k`, from the forward differences
    /// (`r = 4σ`, `binom(r, k) = r(r−1)…(r−k+1)/k!` expanded).
    fn monomial(&self) -> [f64; 5] {
        let [d0, d1, d2, d3, d4] = self.d;
        // In r: d0 + d1 r + d2 (r² − r)/2 + d3 (r³ − 3r² + 2r)/6 + d4 (r⁴ − 6r³ + 11r² − 6r)/24.
        let r = [
            d0,
            d1 - d2 / 2.0 + d3 / 3.0 - d4 / 4.0,
            d2 / 2.0 - d3 / 2.0 + 11.0 * d4 / 24.0,
            d3 / 6.0 - d4 / 4.0,
            d4 / 24.0,
        ];
        [r[0], 4.0 * r[1], 16.0 * r[2], 64.0 * r[3], 256.0 * r[4]]
    }
}

/// Newton steps of [`Quartic::extremum`]: quadratic convergence from a start within a
/// quarter stage of the extremum.
const NEWTON_ITERS: usize = 6;

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn the_quartic_interpolates_its_samples_and_finds_a_quadratics_peak_exactly() {
        let f = |s: f64| -3.0 * (s - 0.3) * (s - 0.3) + 2.0;
        let v: [f64; 5] = core::array::from_fn(|j| f(0.25 * j as f64));
        let q = Quartic::through(&v);
        for (j, vj) in v.iter().enumerate() {
            assert!((q.at(0.25 * j as f64) - vj).abs() < 1e-14);
        }
        let (s, m) = q.extremum(true);
        assert!((s - 0.3).abs() < 1e-7 && (m - 2.0).abs() < 1e-14, "{s} {m}");
        let (s, m) = q.extremum(false);
        assert!(s == 1.0 && (m - f(1.0)).abs() < 1e-14, "{s} {m}");
        // A true quartic: the maximum of σ(1 − σ)(σ − 0.2)² + 1 on [0, 1] is at σ = 0.7 + …
        let g = |s: f64| s * (1.0 - s) * (s - 0.2) * (s - 0.2) + 1.0;
        let v: [f64; 5] = core::array::from_fn(|j| g(0.25 * j as f64));
        let (s, m) = Quartic::through(&v).extremum(true);
        let fine = (0..=100_000)
            .map(|k| g(k as f64 * 1e-5))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (m - fine).abs() < 1e-12 && (g(s) - m).abs() < 1e-12,
            "{s} {m} {fine}"
        );
    }

    /// Three constant rows, each on a vector of its own (the values are the constant terms),
    /// with the quarter values from a table; counts the check's quarter points.
    struct QuarterTable {
        /// At σ = 1/4 and 3/4.
        quarter: [[f64; 3]; 2],
        asked: core::cell::Cell<usize>,
    }

    const NORMALS: [[f64; general::VECTOR_DIM]; 3] = [general::FIRST_COMPONENT; 3];

    impl RowSource<1> for QuarterTable {
        fn fill(&self, s: f64, gp: &mut Gridpoint<1>) {
            gp.s = s;
        }
        fn fill_left(&self, s: f64, gp: &mut Gridpoint<1>) {
            gp.s = s;
        }
        fn breakpoints(&self) -> &[f64] {
            &[]
        }
        fn general_polytopes(&self) -> Polytopes<'_> {
            Polytopes {
                normals: &NORMALS,
                limit: &[1.0, 1.0, 1.0],
                vector_ends: &[1, 2, 3],
            }
        }
        fn fill_general(&self, s: f64, _: bool, out: &mut [VectorCoefficients]) {
            self.asked.set(self.asked.get() + 1);
            for (o, &c) in out.iter_mut().zip(&self.quarter[usize::from(s > 0.5)]) {
                *o = constant(c);
            }
        }
    }

    /// A vector whose first component is `c`.
    fn constant(c: f64) -> VectorCoefficients {
        VectorCoefficients::of_row(general::RowCoefficients { a: 0.0, b: 0.0, c })
    }

    /// [`general_stage_check`] of one stage (from 0, 1 long, `x = y = 1`, `u = 0`) whose rows'
    /// values at its start, midpoint and end are `values` (constant rows), and the rows it
    /// samples at the quarter points.
    fn check_stage(
        source: &QuarterTable,
        values: [[f64; 3]; 3],
    ) -> ((f64, f64), heapless::Vec<u32, 3>) {
        let [start, mut mid, mut end] = values.map(|v| v.map(constant));
        let mut grid = [VectorCoefficients::ZERO; 6];
        grid[..3].copy_from_slice(&start);
        grid[3..].copy_from_slice(&end);
        let (mut samples, mut near) = ([0.0; 15], [u32::MAX; 3]);
        let mut vectors = [VectorCoefficients::ZERO; 3];
        let mut buffers = GeneralBuffers {
            grid: &mut grid,
            midpoints: &mut mid,
            ends: &mut end,
            vectors: &mut vectors,
            values: &mut samples,
            near: &mut near,
            stage_rows: &mut [],
            stage_keys: &mut [],
            stage_ends: &mut [],
        };
        let result = general_stage_check(source, &mut buffers, 0, 0.0, 1.0, [1.0, 1.0, 0.0]);
        let sampled = near.iter().copied().filter(|&k| k != u32::MAX).collect();
        (result, sampled)
    }

    /// Only the rows that come within [`FAR_BAND`] at a stage's ends and midpoint, or whose
    /// quadratic through those values does, are sampled at the quarter points, and a row that
    /// rises between its samples is found by the quartic through all five.
    #[test]
    fn the_check_samples_the_quarter_points_of_the_rows_near_their_limits_only() {
        // Row 0 far (0.1, 0.2, 0.1); row 1 near, 1.02 − 2 (σ − 0.4)², above its limit between
        // samples; row 2 (0.74, 0.74, 0.3): all below 0.75, but its quadratic peaks above.
        let quadratic_peak = {
            let (f0, fm, f1) = (0.74, 0.74, 0.3);
            let (b, a) = (-3.0 * f0 + 4.0 * fm - f1, 2.0 * f0 - 4.0 * fm + 2.0 * f1);
            f0 - b * b / (4.0 * a)
        };
        assert!(quadratic_peak > 1.0 - FAR_BAND && 0.74 < 1.0 - FAR_BAND);
        let source = QuarterTable {
            quarter: [[0.5, 0.975, 0.795], [0.5, 0.775, 0.685]],
            asked: core::cell::Cell::new(0),
        };
        let values = [[0.1, 0.7, 0.74], [0.2, 1.0, 0.74], [0.1, 0.3, 0.3]];
        let ((ratio, sigma), sampled) = check_stage(&source, values);
        assert_eq!((source.asked.get(), &sampled[..]), (2, &[1, 2][..]));
        // Row 1's quartic is its parabola: 1.02 at σ = 0.4.
        assert!(
            (ratio - 1.02).abs() < 1e-12 && (sigma - 0.4).abs() < 1e-6,
            "{ratio} {sigma}"
        );
        // All three far: no quarter point filled, the largest value reported.
        source.asked.set(0);
        let (result, sampled) = check_stage(&source, [[0.1, 0.1, 0.3], [0.1; 3], [0.1; 3]]);
        assert_eq!((source.asked.get(), sampled.len()), (0, 0));
        assert_eq!(result, (0.3, 0.0));
    }
}
