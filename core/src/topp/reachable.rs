//! Forward propagation of reachable sets (thesis §3.6.1, admissible velocity propagation):
//! `L_0 = start`, `L_{i+1}` = the `x_{i+1}` that admissible motions from `L_i` arrive with.

use super::backward_pass::WarmStart;
use super::constraints::{stage_lp, stage_rows_buffer};
use super::{Buffer, Instance, Interval, ToppError, check_len};
use crate::lp2d::{self, Bounds, LpOutcome};

/// Compute the reachable sets `L_i` (N + 1, into `l`) from the `start` set. Each stage takes
/// two LPs in `(x, y)`: `max y` and `min y` with `x ∈ L_i`, `0 ≤ y ≤ x_max,i+1`.
///
/// Errors: [`ToppError::ReachableSetEmpty`] with the first gridpoint that cannot be reached,
/// [`ToppError::InvalidStartSet`], and the validation errors.
pub fn reachable_sets<const R: usize>(
    instance: &Instance<'_, R>,
    start: Interval,
    l: &mut [Interval],
) -> Result<(), ToppError> {
    instance.validate()?;
    let n = instance.n_stages();
    check_len(Buffer::ReachableSets, n + 1, l.len())?;
    if start.lo.is_nan() || start.hi.is_nan() || start.lo > start.hi || start.hi < 0.0 {
        return Err(ToppError::InvalidStartSet);
    }
    let first = instance.grid.first().map_or(f64::INFINITY, |g| g.x_max);
    let mut l_i = Interval::new(start.lo.max(0.0), start.hi.min(first));
    if l_i.lo > l_i.hi {
        return Err(ToppError::ReachableSetEmpty { gridpoint: 0 });
    }
    if let Some(slot) = l.first_mut() {
        *slot = l_i;
    }
    let mut buf = stage_rows_buffer::<R>();
    let (mut warm_max, mut warm_min) = (WarmStart::NONE, WarmStart::NONE);
    for i in 0..n {
        let Some(stage) = stage_lp(instance, i, &mut buf) else {
            break;
        };
        let rows = [
            buf.as_flattened().get(..stage.m).unwrap_or(&[]),
            instance.general_rows(i),
        ];
        let bounds = Bounds {
            lo: [l_i.lo, 0.0],
            hi: [l_i.hi.min(stage.x_cap), stage.y_cap],
        };
        let empty = ToppError::ReachableSetEmpty { gridpoint: i + 1 };
        let hint = warm_max.hint(instance, i, stage.m);
        let hi = match lp2d::maximize_parts([0.0, 1.0], rows, &bounds, hint) {
            LpOutcome::Optimal(sol) => {
                warm_max = WarmStart::of(&sol.active, instance, i, stage.m);
                sol.v[1]
            }
            LpOutcome::Unbounded => f64::INFINITY,
            LpOutcome::Infeasible { .. } => return Err(empty),
        };
        let hint = warm_min.hint(instance, i, stage.m);
        let lo = match lp2d::minimize_parts([0.0, 1.0], rows, &bounds, hint) {
            LpOutcome::Optimal(sol) => {
                warm_min = WarmStart::of(&sol.active, instance, i, stage.m);
                sol.v[1].max(0.0)
            }
            _ => return Err(empty),
        };
        l_i = Interval::new(lo, hi.max(lo));
        if let Some(slot) = l.get_mut(i + 1) {
            *slot = l_i;
        }
    }
    Ok(())
}
