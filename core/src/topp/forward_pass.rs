//! Greedy forward pass (thesis Alg. 1, lines 6–10): from `x_0`, the largest admissible path
//! acceleration at every stage that stays controllable.

use super::backward_pass::y_interval;
use super::constraints::stage_rows;
use super::{Buffer, Instance, Interval, ToppError, check_len};
use crate::lp2d::Row;

/// Greedy forward pass over the controllable sets `k` (from
/// [`super::controllable_sets`] on the same instance): `x_0` is the largest point of `start ∩
/// K_0`, then `u_i = max { u : (u, x_i) admissible, x_i + 2Δ_i u ∈ K_{i+1} }` and
/// `x_{i+1} = x_i + 2Δ_i u_i` (thesis Alg. 1, line 8). Writes `x` (N + 1) and `u` (N).
///
/// With `x_i` fixed each stage is a 1-D LP, solved in closed form in O(rows). Unlike toppra's
/// reference implementation no step is shrunk, so the profile is exact to rounding and
/// `x_{i+1}` may sit on the boundary of `K_{i+1}`.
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
    let grid = instance.grid;
    let mut buf = [[Row::ZERO; 4]; R];
    for i in 0..n {
        let (Some(here), Some(next), Some(k_next)) = (grid.get(i), grid.get(i + 1), k.get(i + 1))
        else {
            break;
        };
        let m = stage_rows(here, next, instance.bounds, instance.scheme, &mut buf);
        let rows = buf.as_flattened().get(..m).unwrap_or(&[]);
        let Some((_, y_hi)) = y_interval(rows, x_i, k_next.lo, k_next.hi) else {
            return Err(ToppError::NotInControllableSet { stage: i, x: x_i });
        };
        if !y_hi.is_finite() {
            return Err(ToppError::UnboundedVelocity { gridpoint: i + 1 });
        }
        let y = y_hi.max(0.0);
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
