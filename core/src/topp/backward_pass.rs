//! Backward pass: the controllable sets `K_N, K_{N−1}, …, K_0` (thesis Alg. 1, lines 2–5;
//! Def. 3 and Eq. 3.8: `K_i = Q_i(K_{i+1})`, the one-step set of `K_{i+1}`).

use super::constraints::{stage_lp, stage_rows_buffer};
use super::{Buffer, Instance, Interval, ToppError, check_len};
use crate::lp2d::{self, Bounds, LpOutcome, Row};

/// Compute the controllable sets `K_i` (N + 1 of them, written into `k`) of the squared path
/// velocity: the `x_i` from which an admissible sequence of path accelerations reaches the
/// `terminal` set at the last gridpoint.
///
/// Each `K_i` takes two 2-variable LPs in `(x, y = x_{i+1})` (thesis Eq. 3.8): `max x` and
/// `min x` over the stage constraints with `y ∈ K_{i+1}`, `0 ≤ x ≤ x_max`. Each LP is warm-started
/// with the active rows of the previous stage's, and `min x` is skipped when `x = 0` is
/// controllable (the usual case), found by a 1-D check.
///
/// Errors: [`ToppError::ControllableSetEmpty`] with the gridpoint whose set became empty, and
/// the validation errors of [`Instance::validate`].
pub fn controllable_sets<const R: usize>(
    instance: &Instance<'_, R>,
    terminal: Interval,
    k: &mut [Interval],
) -> Result<(), ToppError> {
    instance.validate()?;
    let n = instance.n_stages();
    check_len(Buffer::ControllableSets, n + 1, k.len())?;
    if terminal.lo.is_nan()
        || terminal.hi.is_nan()
        || terminal.lo > terminal.hi
        || terminal.hi < 0.0
    {
        return Err(ToppError::InvalidTerminalSet);
    }
    let last = instance.grid.get(n).map_or(f64::INFINITY, |g| g.x_max);
    let k_n = Interval::new(terminal.lo.max(0.0), terminal.hi.min(last));
    if k_n.lo > k_n.hi {
        return Err(ToppError::ControllableSetEmpty { gridpoint: n });
    }
    if let Some(slot) = k.get_mut(n) {
        *slot = k_n;
    }

    let mut buf = stage_rows_buffer::<R>();
    let (mut warm_max, mut warm_min) = (WarmStart::NONE, WarmStart::NONE);
    let mut k_next = k_n;
    for i in (0..n).rev() {
        let Some(stage) = stage_lp(instance, i, &mut buf) else {
            break;
        };
        let rows = [
            buf.as_flattened().get(..stage.m).unwrap_or(&[]),
            instance.general_rows(i),
        ];
        let y_hi = k_next.hi.min(stage.y_cap);
        let bounds = Bounds {
            lo: [0.0, k_next.lo],
            hi: [stage.x_cap, y_hi],
        };
        let hint = warm_max.hint(instance, i, stage.m);
        let hi = match lp2d::maximize_parts([1.0, 0.0], rows, &bounds, hint) {
            LpOutcome::Optimal(sol) => {
                warm_max = WarmStart::of(&sol.active, instance, i, stage.m);
                sol.v[0]
            }
            LpOutcome::Unbounded => f64::INFINITY,
            LpOutcome::Infeasible { .. } => {
                debug!("K_{} empty", i);
                return Err(ToppError::ControllableSetEmpty { gridpoint: i });
            }
        };
        let zero_controllable = k_next.lo <= y_hi
            && (clearly_feasible_at(rows, 0.0, k_next.lo)
                || y_interval(rows, 0.0, k_next.lo, y_hi).is_some());
        let lo = if zero_controllable {
            0.0
        } else {
            let hint = warm_min.hint(instance, i, stage.m);
            match lp2d::minimize_parts([1.0, 0.0], rows, &bounds, hint) {
                LpOutcome::Optimal(sol) => {
                    warm_min = WarmStart::of(&sol.active, instance, i, stage.m);
                    sol.v[0].max(0.0)
                }
                // A maximum exists, so the minimum over the same set (x ≥ 0) does too; treat
                // anything else as an empty set.
                _ => return Err(ToppError::ControllableSetEmpty { gridpoint: i }),
            }
        };
        k_next = Interval::new(lo, hi.max(lo));
        if let Some(slot) = k.get_mut(i) {
            *slot = k_next;
        }
    }
    Ok(())
}

/// The active rows of one stage's LP optimum, carried to the next stage's LP as its warm
/// start: a stage's own rows by their index (the same order at every stage,
/// [`super::constraints`]), a general row by its key ([`super::general::row_key`]), since the
/// pruning keeps different general rows, at different places, at different stages.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WarmStart([WarmRow; 2]);

#[derive(Debug, Clone, Copy)]
enum WarmRow {
    None,
    Own(u16),
    General(u32),
}

impl WarmStart {
    /// No warm start.
    pub(crate) const NONE: Self = WarmStart([WarmRow::None; 2]);

    /// The active rows of an optimum of stage i's LP, whose first `own` rows are the stage's
    /// own (the general rows follow).
    pub(crate) fn of<const R: usize>(
        active: &[lp2d::Active; 2],
        instance: &Instance<'_, R>,
        i: usize,
        own: usize,
    ) -> Self {
        WarmStart(active.map(|a| {
            match a {
                lp2d::Active::Row(r) if usize::from(r) < own => WarmRow::Own(r),
                lp2d::Active::Row(r) => instance
                    .general_key(i, usize::from(r) - own)
                    .map_or(WarmRow::None, WarmRow::General),
                _ => WarmRow::None,
            }
        }))
    }

    /// The warm start of stage i's LP (whose first `own` rows are the stage's own): a general
    /// row this stage does not keep is none.
    pub(crate) fn hint<const R: usize>(
        self,
        instance: &Instance<'_, R>,
        i: usize,
        own: usize,
    ) -> [u16; 2] {
        self.0.map(|w| match w {
            WarmRow::None => u16::MAX,
            WarmRow::Own(r) => r,
            WarmRow::General(key) => instance
                .general_position(i, key)
                .and_then(|j| u16::try_from(own + j).ok())
                .unwrap_or(u16::MAX),
        })
    }
}

/// Relative margin of [`clearly_feasible_at`]: far above the rounding of a row's evaluation
/// and of the quotients of [`y_interval`] (a few ulp), far below anything physical.
const CLEAR_MARGIN: f64 = 1e-6;

/// A sufficient condition, without divisions, for [`y_interval`]`(rows, x, y, y_hi)` to be
/// `Some` when `y ≤ y_hi`: every row holds at `(x, y)` with the relative margin
/// [`CLEAR_MARGIN`], `cx x + cy y + c ≤ −CLEAR_MARGIN·(|cx x| + |cy y| + |c|)`.
///
/// Why it implies `Some`: for a row with `cy > 0` the exact `cy y ≤ −(cx x + c) − margin +
/// rounding`, and the margin exceeds the rounding of the row and of the quotient
/// `−(cx x + c)/cy`, so `y` is below that computed upper bound; likewise above every computed
/// lower bound of a row with `cy < 0`; a row with `cy = 0` has `cx x + c ≤ 0`. So `y` lies
/// in the computed interval and in `[y, y_hi]`. When the test fails, call [`y_interval`].
#[inline]
fn clearly_feasible_at(rows: [&[Row]; 2], x: f64, y: f64) -> bool {
    rows.iter().fold(y.is_finite(), |ok, part| {
        part.iter().fold(ok, |ok, r| {
            let (ax, by) = (r.a * x, r.b * y);
            let s = ax + by + r.c;
            ok & (s <= -CLEAR_MARGIN * (ax.abs() + by.abs() + r.c.abs()))
        })
    })
}

/// The interval of `y` that the stage rows allow at a fixed `x`, intersected with
/// `[y_lo, y_hi]`; `None` when it is empty beyond rounding.
///
/// A row `cx x + cy y + c ≤ 0` with `cy > 0` bounds y above by `−(cx x + c) / cy`, with `cy < 0`
/// below. Each row is read with the LP's own tolerance ([`crate::lp2d::ROW_TOL`] relative to
/// its terms, see the tolerance policy of [`crate::lp2d`]), so that an `x` the LP accepted is
/// accepted here too:
///
/// * a row whose y term cannot matter over the range, `|cy|·(1 + |y_lo| + |y_hi|) ≤ t` with
///   `t = ROW_TOL·(|cx x| + |c|)` (a joint with `p′ ≈ 0` at a gridpoint: its acceleration
///   hardly depends on the path acceleration), holds (`cx x + c ≤ t`) or not for every y, and
///   is not divided by its vanishing `cy` — the quotient would be rounding noise times 1/cy,
///   the false infeasibility this rule prevents;
/// * every other row bounds y exactly by `−(cx x + c) / cy`;
/// * the interval may be empty by [`super::X_TOL`] relative.
#[inline]
pub(crate) fn y_interval(rows: [&[Row]; 2], x: f64, y_lo: f64, y_hi: f64) -> Option<(f64, f64)> {
    // Every row divided by its y coefficient first (the common case, and the cheap one); only
    // when that comes out empty are the rows with a vanishing y coefficient read as above.
    // Branch-free (selects, no sign-dependent jumps: the signs of the y coefficients follow no
    // pattern, and general rows come by the thousand), so the loop vectorizes.
    let (mut lo, mut hi) = (y_lo, y_hi);
    let mut flat = false;
    for part in rows {
        for row in part.iter() {
            let q = -(row.a * x + row.c) / row.b;
            let (pos, neg) = (row.b > 0.0, row.b < 0.0);
            hi = if pos && q < hi { q } else { hi };
            lo = if neg && q > lo { q } else { lo };
            flat |= !pos & !neg;
        }
    }
    if !flat && within_slack(lo, hi) {
        return Some((lo, hi));
    }
    y_interval_tolerant(rows, x, y_lo, y_hi)
}

/// Whether `[lo, hi]` is non-empty but for [`super::X_TOL`] relative.
#[inline]
fn within_slack(lo: f64, hi: f64) -> bool {
    lo <= hi + super::X_TOL * (1.0 + libm::fabs(hi))
}

/// [`y_interval`] with the LP's tolerance on the rows whose y term cannot matter.
fn y_interval_tolerant(rows: [&[Row]; 2], x: f64, y_lo: f64, y_hi: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (y_lo, y_hi);
    let y_range = 1.0
        + libm::fabs(y_lo)
        + if y_hi.is_finite() {
            libm::fabs(y_hi)
        } else {
            0.0
        };
    for row in rows.iter().flat_map(|part| part.iter()) {
        let ax = row.a * x;
        let rest = ax + row.c;
        let tol = lp2d::ROW_TOL * (libm::fabs(ax) + libm::fabs(row.c));
        if libm::fabs(row.b) * y_range <= tol {
            if rest > tol {
                return None;
            }
        } else if row.b > 0.0 {
            hi = hi.min(-rest / row.b);
        } else {
            lo = lo.max(-rest / row.b);
        }
    }
    if within_slack(lo, hi) {
        Some((lo, hi))
    } else {
        None
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::lp2d::{Active, Row};
    use crate::topp::general::{GeneralStages, row_key};
    use crate::topp::{Gridpoint, RowBounds, Scheme};

    /// A general row active at one stage's optimum warm-starts the next stage's LP at its own
    /// place there, whatever rows the pruning kept around it; a row that stage does not keep,
    /// and no row, give no warm start; a stage's own row keeps its index.
    #[test]
    fn a_warm_start_follows_a_general_row_to_its_place_at_the_next_stage() {
        let grid = [0.0, 0.5, 1.0].map(Gridpoint::<1>::new);
        let bounds = RowBounds::<1> {
            lo: [-1.0],
            hi: [1.0],
        };
        // Stage 0 keeps rows 2 and 7 (two forms each), stage 1 rows 1, 2 and 7.
        let keys = [
            (2, 0),
            (2, 1),
            (7, 0),
            (7, 1),
            (1, 0),
            (1, 1),
            (2, 0),
            (2, 1),
            (7, 0),
            (7, 1),
        ]
        .map(|(k, form)| row_key(k, form));
        let rows = [Row::ZERO; 10];
        let stages = GeneralStages {
            rows: &rows,
            keys: &keys,
            ends: &[4, 10],
        };
        let instance = Instance::new(&grid, &bounds, Scheme::Interpolation).with_general(stages);
        let own = 3_u16;
        let at = |active: [Active; 2]| {
            WarmStart::of(&active, &instance, 1, usize::from(own)).hint(&instance, 0, 3)
        };
        // Row 7's g₁, the 6th general row of stage 1, is the 4th of stage 0.
        assert_eq!(at([Active::Row(own + 5), Active::Row(2)]), [own + 3, 2]);
        // Row 1 is not kept at stage 0.
        assert_eq!(at([Active::Row(own), Active::None]), [u16::MAX; 2]);
    }
}
