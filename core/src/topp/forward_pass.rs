//! Greedy forward pass (thesis Alg. 1, lines 6–10): from `x_0`, the largest admissible path
//! acceleration at every stage that stays controllable.

use super::backward_pass::y_interval;
use super::constraints::{stage_lp, stage_rows_buffer};
use super::{Buffer, Instance, Interval, ToppError, check_len};
use crate::lp2d::{self, Bounds, LpOutcome, Row};

/// Greedy forward pass over the controllable sets `k` (from
/// [`super::controllable_sets`] on the same instance): `x_0` is the largest point of `start ∩
/// K_0`, then `u_i = max { u : (u, x_i) admissible, x_i + 2Δ_i u ∈ K_{i+1} }` and
/// `x_{i+1} = x_i + 2Δ_i u_i` (thesis Alg. 1, line 8). Writes `x` (N + 1) and `u` (N).
///
/// With `x_i` fixed each stage is a 1-D LP, solved in closed form in O(rows) with the LP's
/// tolerance (the 2-variable LP settles the degenerate cases, see `greatest_y`), and
/// `x_{i+1}` is clipped into `K_{i+1}`. Unlike toppra's reference implementation no step is
/// shrunk, so the profile is exact to rounding and `x_{i+1}` may sit on the boundary of
/// `K_{i+1}`.
///
/// Errors: [`ToppError::StartNotControllable`] when `start` misses `K_0`;
/// [`ToppError::UnboundedVelocity`] when nothing bounds `x_{i+1}`;
/// [`ToppError::NotInControllableSet`] when `k` does not belong to this instance.
pub fn forward_pass<const R: usize>(
    instance: &Instance<'_, R>,
    k: &[Interval],
    start: Interval,
    x: &mut [f64],
    u: &mut [f64],
) -> Result<(), ToppError> {
    instance.validate()?;
    forward_pass_validated(instance, k, start, x, u)
}

/// [`forward_pass`] of an instance that has passed [`Instance::validate`] (as in
/// [`super::solve`], after [`super::controllable_sets`]).
pub(crate) fn forward_pass_validated<const R: usize>(
    instance: &Instance<'_, R>,
    k: &[Interval],
    start: Interval,
    x: &mut [f64],
    u: &mut [f64],
) -> Result<(), ToppError> {
    let n = instance.n_stages();
    check_len(Buffer::ControllableSets, n + 1, k.len())?;
    check_len(Buffer::X, n + 1, x.len())?;
    check_len(Buffer::U, n, u.len())?;
    if start.lo.is_nan() || start.hi.is_nan() || start.lo > start.hi || start.hi < 0.0 {
        return Err(ToppError::InvalidStartSet);
    }
    let k0 = k.first().copied().unwrap_or(Interval::ZERO);
    let x0 = start.hi.min(k0.hi);
    if !k0.contains(x0) || !start.contains(x0) {
        return Err(ToppError::StartNotControllable {
            x0: start.hi,
            k0_lo: k0.lo,
            k0_hi: k0.hi,
        });
    }
    let mut x_i = x0.max(0.0);
    if let Some(slot) = x.first_mut() {
        *slot = x_i;
    }
    let mut buf = stage_rows_buffer::<R>();
    for i in 0..n {
        let (Some(stage), Some(k_next), Some([here, next])) = (
            stage_lp(instance, i, &mut buf),
            k.get(i + 1),
            instance.grid.get(i..i + 2),
        ) else {
            break;
        };
        let rows = [
            buf.as_flattened().get(..stage.m).unwrap_or(&[]),
            instance.general_rows(i),
        ];
        let y_hi = k_next.hi.min(stage.y_cap);
        let Some(y) = greatest_y(rows, x_i, k_next.lo, y_hi) else {
            return Err(ToppError::NotInControllableSet { stage: i, x: x_i });
        };
        if !y.is_finite() {
            return Err(ToppError::UnboundedVelocity { gridpoint: i + 1 });
        }
        // Into K_{i+1} (and the stage's cap): what the tolerances admitted beyond it is rounding.
        let y = y.min(y_hi).max(k_next.lo).max(0.0);
        let two_delta = 2.0 * (next.s - here.s);
        if let Some(slot) = u.get_mut(i) {
            *slot = (y - x_i) / two_delta;
        }
        if let Some(slot) = x.get_mut(i + 1) {
            *slot = y;
        }
        x_i = y;
    }
    Ok(())
}

/// The greatest `y ∈ [y_lo, y_hi]` the stage rows admit at `x`: in closed form
/// ([`y_interval`]), or — when that finds the interval empty, which for an `x` inside `K_i` can
/// only be rounding at a degenerate vertex — by the stage LP with `x` fixed, whose tolerance
/// policy settles parallel and degenerate rows (thesis Alg. 1, line 8, is this LP). `None`
/// when both say no `y` exists: `x` is outside `K_i`.
fn greatest_y(rows: [&[Row]; 2], x: f64, y_lo: f64, y_hi: f64) -> Option<f64> {
    if let Some((_, hi)) = y_interval(rows, x, y_lo, y_hi) {
        return Some(hi);
    }
    let bounds = Bounds {
        lo: [x, y_lo],
        hi: [x, y_hi],
    };
    match lp2d::maximize_parts([0.0, 1.0], rows, &bounds, [u16::MAX; 2]) {
        LpOutcome::Optimal(sol) => Some(sol.v[1]),
        LpOutcome::Unbounded => Some(f64::INFINITY),
        LpOutcome::Infeasible { .. } => None,
    }
}
