//! Batch sampling: q(t), q̇(t), q̈(t) at a fixed period into caller-owned buffers, for a
//! [`PiecewiseCubic`] path (thesis §3.2.2 and Eq. 3.2, see the parent module).
//!
//! The work per sample is the closed-form `s(τ)`, `ṡ(τ)` of its stage, Horner's scheme on the
//! coefficients of its path segment, prepared once per segment, and the chain rule. The hot
//! loop takes blocks of [`BLOCK`] samples without branches: each sample picks its stage from
//! a window of two (the current stage and the next), and the block is checked afterwards
//! (every sample in the window, on the segment, needing no clamping); a block that fails the
//! check is written again sample by sample, moving the stage and segment cursors. A stage
//! has about 18 samples at 1 ms on the benchmark instances, so a loop per stage would end in
//! a mispredicted branch every stage.

use super::StageConsts;
use crate::path::PiecewiseCubic;
use crate::topp::{Buffer, ToppError, check_len};

/// Largest number of samples a [`BatchSampler`] accepts: sample times `k·dt` are exact
/// integers times `dt` only while `k < 2⁵²`.
const MAX_SAMPLES: f64 = 4_503_599_627_370_496.0; // 2^52

/// Samples per block of the hot loop (`BatchSampler::write_block`), even (the joints are
/// written two samples at a time) and less than most stages' sample count, so that the
/// window of two stages holds nearly every block.
const BLOCK: usize = 8;

/// `0, 1, …, BLOCK − 1` as floats: the offsets of a block's samples.
const LANE: [f64; BLOCK] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];

/// Samples q, q̇, q̈ of a time-parameterized [`PiecewiseCubic`] path at `t = 0, dt, 2dt, …`
/// (every `k·dt` before the end time T) and finally at T, in O(N + samples), into
/// caller-owned buffers.
///
/// Sample `k` is at `t = k·dt`, except the last one (index [`Self::sample_count`] − 1), which
/// is at [`Self::duration_s`]. [`Self::fill`] resumes where the previous call stopped, so the
/// trajectory can be sampled into one buffer or chunk by chunk. The values are bit for bit
/// those of [`super::Sampler`] and of evaluating every sample on its own with
/// [`crate::path::Path::eval`].
///
/// ```
/// use toptrack_core::path::PiecewiseCubic;
/// use toptrack_core::topp::profile::{BatchSampler, gridpoint_times};
///
/// // q(s) = s on [0, 1], run at ṡ = 1 from s = 0 to s = 1: q(t) = t for 1 s.
/// let path = PiecewiseCubic::<1, 2>::new(&[0.0, 1.0], &[[[0.0], [0.0], [1.0], [0.0]]])?;
/// let (s, x, u) = ([0.0, 0.5, 1.0], [1.0, 1.0, 1.0], [0.0, 0.0]);
/// let (mut t, mut sd) = ([0.0; 3], [0.0; 3]);
/// assert_eq!(gridpoint_times(&s, &x, &mut t, &mut sd)?, 1.0); // t = [0, 0.5, 1], ṡ = 1
/// let mut sampler = BatchSampler::new(&path, &s, &t, &sd, &u, 0.25)?;
/// assert_eq!(sampler.sample_count(), 5); // t = 0, 0.25, 0.5, 0.75 and the end, t = 1
/// let (mut q, mut qd, mut qdd) = ([[0.0]; 8], [[0.0]; 8], [[0.0]; 8]);
/// assert_eq!(sampler.fill(&mut q, &mut qd, &mut qdd)?, 5);
/// assert_eq!(q[..5], [[0.0], [0.25], [0.5], [0.75], [1.0]]);
/// assert!(qd[..5].iter().all(|v| v[0] == 1.0) && qdd[..5].iter().all(|a| a[0] == 0.0));
/// assert_eq!(sampler.fill(&mut q, &mut qd, &mut qdd)?, 0); // done
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct BatchSampler<'a, const DOF: usize, const K: usize> {
    path: &'a PiecewiseCubic<DOF, K>,
    s: &'a [f64],
    /// Gridpoint times and path velocities ([`super::gridpoint_times`]).
    t: &'a [f64],
    sd: &'a [f64],
    u: &'a [f64],
    /// Sampling period \[s\].
    dt: f64,
    /// End time T \[s\].
    duration: f64,
    /// Number of samples before the end, `#{k ≥ 0 : k·dt < T}` (signed: `i64 as f64` is one
    /// instruction, `u64 as f64` several).
    before_end: i64,
    /// Index of the next sample.
    k: i64,
    /// Stage cursor: the stage of sample `k` or one before it (those in between have no
    /// samples).
    cur: StageConsts,
    /// The stage after it (beyond the last stage: a stage without samples).
    next: StageConsts,
    /// Path segment cursor.
    segment: usize,
    /// Whether the end sample is still to be written.
    end_pending: bool,
}

impl<'a, const DOF: usize, const K: usize> BatchSampler<'a, DOF, K> {
    /// A sampler of `path` along a profile in time at period `dt_s` \[s\]: gridpoints `s`,
    /// their times `t` and path velocities `sd` (from [`super::gridpoint_times`]), and the
    /// stages' path accelerations `u` (from [`crate::topp::forward_pass`]).
    ///
    /// Errors: buffer lengths (`s`, `t`, `sd`: N + 1, `u`: N), [`ToppError::InvalidTiming`]
    /// at the first gridpoint whose time is not finite, negative or before the one before or
    /// whose path velocity is not finite and ≥ 0, and [`ToppError::InvalidSamplePeriod`] when
    /// `dt_s` is not positive and finite or so small that the trajectory would have 2⁵²
    /// samples or more.
    pub fn new(
        path: &'a PiecewiseCubic<DOF, K>,
        s: &'a [f64],
        t: &'a [f64],
        sd: &'a [f64],
        u: &'a [f64],
        dt_s: f64,
    ) -> Result<Self, ToppError> {
        let n = s.len().saturating_sub(1);
        check_len(Buffer::Times, s.len(), t.len())?;
        check_len(Buffer::PathVelocities, s.len(), sd.len())?;
        check_len(Buffer::U, n, u.len())?;
        check_timing(t, sd)?;
        let duration = t.last().copied().unwrap_or(0.0);
        // Written so that a NaN fails the check.
        let valid = dt_s > 0.0 && dt_s.is_finite() && duration / dt_s < MAX_SAMPLES;
        if !valid {
            return Err(ToppError::InvalidSamplePeriod {
                dt_s,
                duration_s: duration,
            });
        }
        Ok(BatchSampler {
            path,
            s,
            t,
            sd,
            u,
            dt: dt_s,
            duration,
            before_end: if n == 0 {
                0
            } else {
                samples_before(duration, dt_s)
            },
            k: 0,
            cur: StageConsts::of_gridpoint(s, t, sd, u, 0),
            next: StageConsts::of_gridpoint(s, t, sd, u, 1),
            segment: 0,
            end_pending: n > 0,
        })
    }

    /// Number of samples of the whole trajectory (0 for an empty profile).
    pub fn sample_count(&self) -> usize {
        usize::try_from(self.before_end).unwrap_or(0) + usize::from(self.s.len() > 1)
    }

    /// Number of samples not written yet.
    pub fn remaining(&self) -> usize {
        usize::try_from(self.before_end - self.k).unwrap_or(0) + usize::from(self.end_pending)
    }

    /// The trajectory's duration T \[s\], the time of the last sample.
    pub fn duration_s(&self) -> f64 {
        self.duration
    }

    /// Writes the next samples, as many as fit, into `q`, `qd`, `qdd` (from index 0; all
    /// three the same length) and returns how many it wrote: `min(q.len(), remaining())`, so 0
    /// once the trajectory is done.
    ///
    /// Errors: [`ToppError::BufferLength`] when `qd` or `qdd` is not as long as `q`.
    pub fn fill(
        &mut self,
        q: &mut [[f64; DOF]],
        qd: &mut [[f64; DOF]],
        qdd: &mut [[f64; DOF]],
    ) -> Result<usize, ToppError> {
        check_len(Buffer::JointVelocities, q.len(), qd.len())?;
        check_len(Buffer::JointAccelerations, q.len(), qdd.len())?;
        let mut poly = SegmentPoly::of(self.path, self.segment);
        let before_end = usize::try_from(self.before_end - self.k).unwrap_or(0);
        let n = q.len().min(before_end);
        let (Some(q_run), Some(qd_run), Some(qdd_run)) =
            (q.get_mut(..n), qd.get_mut(..n), qdd.get_mut(..n))
        else {
            return Ok(0);
        };
        // Whole blocks, then the samples left over one by one.
        let ((q_blocks, q_tail), (qd_blocks, qd_tail), (qdd_blocks, qdd_tail)) = (
            q_run.as_chunks_mut::<BLOCK>(),
            qd_run.as_chunks_mut::<BLOCK>(),
            qdd_run.as_chunks_mut::<BLOCK>(),
        );
        let blocks = q_blocks.iter_mut().zip(qd_blocks).zip(qdd_blocks);
        for ((q_block, qd_block), qdd_block) in blocks {
            if !self.write_block(&poly, q_block, qd_block, qdd_block) {
                self.write_each(&mut poly, q_block, qd_block, qdd_block);
            }
            self.k += BLOCK as i64;
        }
        self.write_each(&mut poly, q_tail, qd_tail, qdd_tail);
        self.k += i64::try_from(q_tail.len()).unwrap_or(0);
        let mut written = n;
        if self.end_pending
            && let (Some(q), Some(qd), Some(qdd)) = (
                q.get_mut(written),
                qd.get_mut(written),
                qdd.get_mut(written),
            )
        {
            let last_stage = self.u.len().saturating_sub(1);
            while self.cur.index < last_stage {
                self.advance();
            }
            let c = self.cur;
            let (s_t, sd) = c.path_state(c.len);
            if !poly.contains(s_t) {
                poly = SegmentPoly::of(self.path, self.path.segment_near(s_t, poly.index));
            }
            poly.write_at(s_t, sd, c.u, q, qd, qdd);
            self.end_pending = false;
            written += 1;
        }
        self.segment = poly.index;
        Ok(written)
    }

    /// Moves the stage window one stage on.
    #[inline(always)]
    fn advance(&mut self) {
        self.cur = self.next;
        self.next = StageConsts::of_gridpoint(self.s, self.t, self.sd, self.u, self.cur.index + 1);
    }

    /// Writes samples `k, k + 1, …` (before the end, as many as the buffers are long) one by
    /// one: the stage of each is the first whose end time is not before it, its `s` clamped
    /// into the stage, the segment cursor `poly` moved where needed (so that even a NaN `s`
    /// makes progress).
    fn write_each(
        &mut self,
        poly: &mut SegmentPoly<DOF>,
        q: &mut [[f64; DOF]],
        qd: &mut [[f64; DOF]],
        qdd: &mut [[f64; DOF]],
    ) {
        let last_stage = self.u.len().saturating_sub(1);
        let mut k_f = self.k as f64;
        for ((q, qd), qdd) in q.iter_mut().zip(qd.iter_mut()).zip(qdd.iter_mut()) {
            let t = k_f * self.dt;
            while t > self.cur.t_end && self.cur.index < last_stage {
                self.advance();
            }
            let c = self.cur;
            let (s_t, sd) = c.path_state(t - c.t0);
            if !poly.contains(s_t) {
                *poly = SegmentPoly::of(self.path, self.path.segment_near(s_t, poly.index));
            }
            poly.write_at(s_t, sd, c.u, q, qd, qdd);
            k_f += 1.0;
        }
    }

    /// Writes the [`BLOCK`] samples `k, k + 1, …` (all before the end) on the segment `poly`
    /// and moves the stage window past the current stage if the block leaves it; returns
    /// whether every sample was in the window and inside the segment and its stage (no
    /// clamping). When not, some values are wrong and the window has not moved: `fill`
    /// writes the block again with [`Self::write_each`]. The hot loop: no branches but the
    /// window's move.
    #[inline(always)]
    fn write_block(
        &mut self,
        poly: &SegmentPoly<DOF>,
        q: &mut [[f64; DOF]; BLOCK],
        qd: &mut [[f64; DOF]; BLOCK],
        qdd: &mut [[f64; DOF]; BLOCK],
    ) -> bool {
        let (a, b, dt) = (self.cur, self.next, self.dt);
        // `k` as a float: `k as f64` and the sums `k_f + i` are exact below 2⁵² (`MAX_SAMPLES`).
        let k_f = self.k as f64;
        // First the path states of the whole block, then the joints two samples at a time:
        // the joint arithmetic then waits only on loads, not on the chain k → t → τ → s, so
        // consecutive samples overlap.
        let (mut h, mut sd, mut sd_sq, mut sdd) =
            ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
        let mut inside = true;
        for i in 0..BLOCK {
            let t = (k_f + LANE[i]) * dt;
            // The stage of this sample if it is in the window: the first whose end time is
            // not before it (the last stage holds every sample before the end). Selected
            // field by field, which the compiler turns into blends across the block.
            let in_a = t <= a.t_end;
            let pick = |x: f64, y: f64| if in_a { x } else { y };
            let c = StageConsts {
                t0: pick(a.t0, b.t0),
                s0: pick(a.s0, b.s0),
                s1: pick(a.s1, b.s1),
                sd0: pick(a.sd0, b.sd0),
                u: pick(a.u, b.u),
                half_u: pick(a.half_u, b.half_u),
                ..a
            };
            let tau = t - c.t0;
            let s_t = c.s_unclamped(tau);
            let sd_t = c.sd_at(tau);
            // In the window, and `s` in `[lo, hi)`: inside the stage, so clamping it changes
            // nothing, and on the segment. Written so that a NaN is outside.
            let lo = if c.s0 > poly.lo { c.s0 } else { poly.lo };
            let hi = if c.s1 < poly.hi { c.s1 } else { poly.hi };
            inside &= (in_a | (t <= b.t_end)) & (lo <= s_t) & (s_t < hi);
            (h[i], sd[i], sd_sq[i], sdd[i]) = (s_t - poly.s_k, sd_t, sd_t * sd_t, c.u);
        }
        let states = h.as_chunks::<2>().0.iter().zip(sd.as_chunks::<2>().0);
        let states = states.zip(sd_sq.as_chunks::<2>().0.iter().zip(sdd.as_chunks::<2>().0));
        let outputs = q
            .as_chunks_mut::<2>()
            .0
            .iter_mut()
            .zip(qd.as_chunks_mut::<2>().0);
        let outputs = outputs.zip(qdd.as_chunks_mut::<2>().0);
        for (((q, qd), qdd), ((h, sd), (sd_sq, sdd))) in outputs.zip(states) {
            poly.write_pair([*h, *sd, *sd_sq, *sdd], q, qd, qdd);
        }
        // The block's last sample is past the current stage: the next block starts in the
        // next stage or later.
        let last_t = (k_f + LANE[BLOCK - 1]) * dt;
        if inside && last_t > a.t_end {
            self.advance();
        }
        inside
    }
}

/// [`ToppError::InvalidTiming`] at the first gridpoint whose time is not finite, negative or
/// before the one before, or whose path velocity is not finite and ≥ 0. Past it the stages
/// follow one another in time, so the sample index only grows, and [`BatchSampler::new`]'s
/// period check keeps it below 2⁵², where `k as f64` is exact.
fn check_timing(t: &[f64], sd: &[f64]) -> Result<(), ToppError> {
    let mut before = 0.0;
    for (gridpoint, (&t, &sd)) in t.iter().zip(sd).enumerate() {
        // Written so that a NaN fails the check.
        let valid = t >= before && t.is_finite() && sd >= 0.0 && sd.is_finite();
        if !valid {
            return Err(ToppError::InvalidTiming { gridpoint });
        }
        before = t;
    }
    Ok(())
}

/// `#{k ≥ 0 : k·dt < T}` for `0 ≤ T/dt < 2⁵²`: the rounded quotient, corrected by the exact
/// comparisons the sampling loop makes.
fn samples_before(duration: f64, dt: f64) -> i64 {
    let mut k = libm::ceil(duration / dt) as i64;
    while k > 0 && (k - 1) as f64 * dt >= duration {
        k -= 1;
    }
    while (k as f64) * dt < duration {
        k += 1;
    }
    k
}

/// One path segment's coefficients prepared for Horner's scheme in `h = s − s_k` (the
/// formulas of [`PiecewiseCubic`], with the constant factors of the derivatives applied
/// once): `q = ((c0 h + c1) h + c2) h + c3`, `q' = (3c0 h + 2c1) h + c2`, `q'' = 6c0 h + 2c1`.
#[derive(Debug, Clone, Copy)]
struct SegmentPoly<const DOF: usize> {
    /// The rows `c0`, `c1`, `c2`, `c3`, `3c0`, `2c1`, each twice over: the operands of two
    /// samples' joints side by side ([`Self::write_pair`]), or of one (the first half).
    rows: [[[f64; DOF]; 2]; 6],
    /// Its breakpoint `s_k`.
    s_k: f64,
    /// The `s` of this segment are `lo ≤ s < hi` (∓∞ at the ends, which extend).
    lo: f64,
    hi: f64,
    /// The segment k.
    index: usize,
}

impl<const DOF: usize> SegmentPoly<DOF> {
    /// Segment `k` of `path` (`k` from the path's own segment search, so in range; out of
    /// range gives a zero polynomial).
    fn of<const K: usize>(path: &PiecewiseCubic<DOF, K>, k: usize) -> Self {
        let bp = path.breakpoints();
        let m = path.segment_count();
        let [c0, c1, c2, c3] = path
            .coefficients()
            .get(k)
            .copied()
            .unwrap_or([[0.0; DOF]; 4]);
        SegmentPoly {
            index: k,
            s_k: bp.get(k).copied().unwrap_or(0.0),
            lo: if k == 0 {
                f64::NEG_INFINITY
            } else {
                bp.get(k).copied().unwrap_or(f64::INFINITY)
            },
            hi: if k + 1 >= m {
                f64::INFINITY
            } else {
                bp.get(k + 1).copied().unwrap_or(f64::INFINITY)
            },
            rows: [c0, c1, c2, c3, c0.map(|c| 3.0 * c), c1.map(|c| 2.0 * c)].map(|r| [r; 2]),
        }
    }

    /// Whether the path evaluates `s` on this segment.
    #[inline(always)]
    fn contains(&self, s: f64) -> bool {
        self.lo <= s && s < self.hi
    }

    /// q, q̇ = p'(s) ṡ and q̈ = p'(s) s̈ + p''(s) ṡ² (thesis Eq. 3.2) at `s = s_k + h` on this
    /// segment, given `ṡ` and `ṡ²`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn write(
        &self,
        h: f64,
        sd: f64,
        sd_sq: f64,
        sdd: f64,
        q: &mut [f64; DOF],
        qd: &mut [f64; DOF],
        qdd: &mut [f64; DOF],
    ) {
        // Written out rather than with `array::map`, which is not inlined in every build
        // (parallel codegen units without LTO): this is the sampling hot loop.
        let [c0, c1, c2, c3, c0_x3, c1_x2] = &self.rows;
        let rows = [
            c0[0].as_slice(),
            c1[0].as_slice(),
            c2[0].as_slice(),
            c3[0].as_slice(),
            c0_x3[0].as_slice(),
            c1_x2[0].as_slice(),
        ];
        let state = [[h; DOF], [sd; DOF], [sd_sq; DOF], [sdd; DOF]];
        let [h, sd, sd_sq, sdd] = &state;
        joints(
            rows,
            [
                h.as_slice(),
                sd.as_slice(),
                sd_sq.as_slice(),
                sdd.as_slice(),
            ],
            [q, qd, qdd],
        );
    }

    /// [`Self::write`] of two consecutive samples at once, as 2·DOF lanes (at six joints,
    /// three 4-wide vectors per output, none half used).
    #[inline(always)]
    fn write_pair(
        &self,
        [h, sd, sd_sq, sdd]: [[f64; 2]; 4],
        q: &mut [[f64; DOF]; 2],
        qd: &mut [[f64; DOF]; 2],
        qdd: &mut [[f64; DOF]; 2],
    ) {
        // Written out rather than with `array::map` (see `write`).
        let [c0, c1, c2, c3, c0_x3, c1_x2] = &self.rows;
        let rows = [
            c0.as_flattened(),
            c1.as_flattened(),
            c2.as_flattened(),
            c3.as_flattened(),
            c0_x3.as_flattened(),
            c1_x2.as_flattened(),
        ];
        let lanes = |v: [f64; 2]| [[v[0]; DOF], [v[1]; DOF]];
        let state = [lanes(h), lanes(sd), lanes(sd_sq), lanes(sdd)];
        let [h, sd, sd_sq, sdd] = &state;
        joints(
            rows,
            [
                h.as_flattened(),
                sd.as_flattened(),
                sd_sq.as_flattened(),
                sdd.as_flattened(),
            ],
            [
                q.as_flattened_mut(),
                qd.as_flattened_mut(),
                qdd.as_flattened_mut(),
            ],
        );
    }

    /// [`Self::write`] at a path state `(s, ṡ)`.
    fn write_at(
        &self,
        s: f64,
        sd: f64,
        sdd: f64,
        q: &mut [f64; DOF],
        qd: &mut [f64; DOF],
        qdd: &mut [f64; DOF],
    ) {
        self.write(s - self.s_k, sd, sd * sd, sdd, q, qd, qdd);
    }
}

/// The chain rule on lanes (one joint of one sample each): `rows` `c0`, `c1`, `c2`, `c3`,
/// `3c0`, `2c1` of a segment, `state` `h = s − s_k`, `ṡ`, `ṡ²`, `s̈` per lane, into `q`, `q̇`,
/// `q̈` (all as long as `q`): `q = ((c0 h + c1) h + c2) h + c3`, `q' = (3c0 h + 2c1) h + c2`,
/// `q'' = 6c0 h + 2c1`, `q̇ = q' ṡ`, `q̈ = q' s̈ + q'' ṡ²`. These are the formulas of
/// [`PiecewiseCubic`]'s own evaluation with the constant factors applied once, and `6c0·h` is
/// computed as twice the rounded `3c0·h` (scaling by 2 commutes with rounding above the
/// subnormal range): the values are bit for bit those of `Path::eval`, with one
/// multiplication fewer per lane. No branches, so the compiler vectorizes across the lanes.
#[inline(always)]
fn joints(rows: [&[f64]; 6], state: [&[f64]; 4], [q, qd, qdd]: [&mut [f64]; 3]) {
    let [c0, c1, c2, c3, c0_x3, c1_x2] = rows;
    let [h, sd, sd_sq, sdd] = state;
    let lanes = q.len();
    let (c0, c1, c2, c3, c0_x3, c1_x2) = (
        &c0[..lanes],
        &c1[..lanes],
        &c2[..lanes],
        &c3[..lanes],
        &c0_x3[..lanes],
        &c1_x2[..lanes],
    );
    let (h, sd, sd_sq, sdd, qd, qdd) = (
        &h[..lanes],
        &sd[..lanes],
        &sd_sq[..lanes],
        &sdd[..lanes],
        &mut qd[..lanes],
        &mut qdd[..lanes],
    );
    for j in 0..lanes {
        let c0_x3_h = c0_x3[j] * h[j];
        let dq = (c0_x3_h + c1_x2[j]) * h[j] + c2[j];
        let ddq = (c0_x3_h + c0_x3_h) + c1_x2[j];
        q[j] = ((c0[j] * h[j] + c1[j]) * h[j] + c2[j]) * h[j] + c3[j];
        qd[j] = dq * sd[j];
        qdd[j] = dq * sdd[j] + ddq * sd_sq[j];
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::super::Sampler;
    use super::*;
    use crate::path::Path;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    use std::vec;
    use std::vec::Vec;

    /// Random-case count of the property tests (raise it for a long run).
    const CASES: u32 = 512;
    /// Joints of the test paths.
    const D: usize = 3;
    /// Breakpoint capacity of the test paths.
    const KN: usize = 8;

    type Joints = [f64; D];

    fn runner() -> TestRunner {
        TestRunner::new_with_rng(
            Config {
                cases: CASES,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[11u8; 32]),
        )
    }

    /// Every sample on its own, the slow way: the stage by a linear search over the end
    /// times, the segment by [`Path::eval`]'s binary search.
    fn brute_force(
        path: &PiecewiseCubic<D, KN>,
        s: &[f64],
        x: &[f64],
        u: &[f64],
        dt: f64,
    ) -> Vec<(Joints, Joints, Joints)> {
        let n = u.len();
        let sd: Vec<f64> = x.iter().map(|&v| libm::sqrt(v.max(0.0))).collect();
        let (mut t0, mut t_end) = (vec![0.0; n], vec![0.0; n]);
        let mut t = 0.0;
        for i in 0..n {
            t0[i] = t;
            t += 2.0 * (s[i + 1] - s[i]) / (sd[i] + sd[i + 1]);
            t_end[i] = t;
        }
        let end = t;
        let mut out = Vec::new();
        for k in 0i64.. {
            let t = k as f64 * dt;
            let at_end = t >= end;
            // The end sample is at the full length of the last stage.
            let (i, tau) = if at_end {
                let i = n - 1;
                (i, 2.0 * (s[i + 1] - s[i]) / (sd[i] + sd[i + 1]))
            } else {
                let i = (0..n).find(|&i| t <= t_end[i]).expect("t < end");
                (i, t - t0[i])
            };
            let half_u = 0.5 * u[i];
            let si = s[i] + sd[i] * tau + half_u * tau * tau;
            let si = if si < s[i] {
                s[i]
            } else if si > s[i + 1] {
                s[i + 1]
            } else {
                si
            };
            let sdi = (sd[i] + u[i] * tau).max(0.0);
            let pt = path.eval(si);
            let qd = core::array::from_fn(|j| pt.dq[j] * sdi);
            let qdd = core::array::from_fn(|j| pt.dq[j] * u[i] + pt.ddq[j] * (sdi * sdi));
            out.push((pt.q, qd, qdd));
            if at_end {
                break;
            }
        }
        out
    }

    /// The batch sampler's output, filled in chunks of the given sizes (repeated).
    fn batch(
        sampler: &mut BatchSampler<'_, D, KN>,
        chunks: &[usize],
    ) -> Vec<(Joints, Joints, Joints)> {
        let mut out = Vec::new();
        for &size in chunks.iter().cycle() {
            let (mut q, mut qd, mut qdd) = (
                vec![[0.0; D]; size],
                vec![[0.0; D]; size],
                vec![[0.0; D]; size],
            );
            let before = sampler.remaining();
            let w = sampler.fill(&mut q, &mut qd, &mut qdd).expect("fill");
            assert_eq!(w, size.min(before));
            assert_eq!(sampler.remaining(), before - w);
            if w == 0 {
                break;
            }
            out.extend((0..w).map(|i| (q[i], qd[i], qdd[i])));
        }
        out
    }

    fn bits(v: &[(Joints, Joints, Joints)]) -> Vec<u64> {
        v.iter()
            .flat_map(|(q, qd, qdd)| q.iter().chain(qd).chain(qdd).map(|v| v.to_bits()))
            .collect()
    }

    /// A random path (1–7 segments over `[0, 1]`-ish), a profile on a random grid that may
    /// extend past the path's range, with zero velocities (never two in a row), `u` either
    /// consistent with `x` (`x_{i+1} = x_i + 2Δu`, thesis Eq. 3.4) or perturbed, and a period
    /// from coarser than a stage to hundreds of samples per stage.
    #[allow(clippy::type_complexity)]
    fn instance() -> impl Strategy<
        Value = (
            PiecewiseCubic<D, KN>,
            Vec<f64>,
            Vec<f64>,
            Vec<f64>,
            f64,
            Vec<usize>,
        ),
    > {
        (
            proptest::collection::vec(0.05f64..1.0, 1..KN),
            proptest::collection::vec(-5.0f64..5.0, 4 * D * (KN - 1)),
            proptest::collection::vec((0.01f64..1.0, 0.0f64..4.0, any::<bool>()), 1..40),
            -0.3f64..0.3,
            prop_oneof![Just(0.0), -0.5f64..0.5],
            -4.0f64..0.5,
            proptest::collection::vec(1usize..40, 1..5),
        )
            .prop_map(
                |(seg_len, coef, stages, s_start, u_noise, log_dt, chunks)| {
                    let mut bp = vec![0.0];
                    for l in &seg_len {
                        bp.push(bp.last().expect("nonempty") + l);
                    }
                    let coef: Vec<[[f64; D]; 4]> = (0..seg_len.len())
                        .map(|k| {
                            core::array::from_fn(|d| {
                                core::array::from_fn(|j| coef[(k * 4 + d) * D + j])
                            })
                        })
                        .collect();
                    let path = PiecewiseCubic::new(&bp, &coef).expect("valid path");
                    let mut s = vec![s_start];
                    let mut x = vec![stages[0].1];
                    for (i, &(ds, xi, zero)) in stages.iter().enumerate() {
                        s.push(s[i] + ds * bp.last().expect("nonempty") / stages.len() as f64);
                        let prev_zero = x[i] == 0.0;
                        x.push(if zero && !prev_zero {
                            0.0
                        } else {
                            xi.max(1e-3)
                        });
                    }
                    let u = (0..stages.len())
                        .map(|i| (x[i + 1] - x[i]) / (2.0 * (s[i + 1] - s[i])) + u_noise)
                        .collect();
                    (path, s, x, u, libm::pow(10.0, log_dt), chunks)
                },
            )
    }

    #[test]
    fn equals_brute_force_and_the_iterator() {
        runner()
            .run(&instance(), |(path, s, x, u, dt, chunks)| {
                let expected = brute_force(&path, &s, &x, &u, dt);
                let (t, sd) = in_time(&s, &x);
                let mut sampler = BatchSampler::new(&path, &s, &t, &sd, &u, dt).expect("valid");
                prop_assert_eq!(sampler.sample_count(), expected.len());
                prop_assert_eq!(sampler.remaining(), expected.len());
                let got = batch(&mut sampler, &chunks);
                prop_assert_eq!(bits(&got), bits(&expected));
                let iterated: Vec<_> = Sampler::new(&path, &s, &x, &u, dt)
                    .expect("valid")
                    .map(|smp| (smp.q, smp.qd, smp.qdd))
                    .collect();
                prop_assert_eq!(bits(&iterated), bits(&expected));
                Ok(())
            })
            .expect("batch sampler = brute force = iterator");
    }

    /// The gridpoint times and path velocities of the profile `x` on `s`.
    fn in_time(s: &[f64], x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (mut t, mut sd) = (vec![0.0; s.len()], vec![0.0; s.len()]);
        let duration = super::super::gridpoint_times(s, x, &mut t, &mut sd).expect("in time");
        assert_eq!(t.last(), Some(&duration));
        (t, sd)
    }

    /// A profile at constant `ṡ = 1` over `[0, 1]` on 4 stages, in time: `(path, s, t, ṡ, u)`.
    #[allow(clippy::type_complexity)]
    fn uniform() -> (
        PiecewiseCubic<D, KN>,
        [f64; 5],
        [f64; 5],
        [f64; 5],
        [f64; 4],
    ) {
        let path = PiecewiseCubic::new(&[0.0, 1.0], &[[[1.0; D], [0.0; D], [0.0; D], [0.0; D]]])
            .expect("valid");
        let s = [0.0, 0.25, 0.5, 0.75, 1.0];
        let (t, sd) = in_time(&s, &[1.0; 5]);
        assert_eq!(
            (t.as_slice(), sd.as_slice()),
            (s.as_slice(), [1.0; 5].as_slice())
        );
        (path, s, s, [1.0; 5], [0.0; 4])
    }

    #[test]
    fn end_time_on_the_grid_of_samples_is_sampled_once() {
        let (path, s, t, sd, u) = uniform();
        let mut sampler = BatchSampler::new(&path, &s, &t, &sd, &u, 0.125).expect("valid");
        assert_eq!(sampler.duration_s(), 1.0);
        // t = 0, 0.125, …, 0.875, then the end t = 1 (not twice).
        assert_eq!(sampler.sample_count(), 9);
        let mut q = [[0.0; D]; 16];
        let (mut qd, mut qdd) = (q, q);
        assert_eq!(sampler.fill(&mut q, &mut qd, &mut qdd), Ok(9));
        for (k, qk) in q.iter().take(9).enumerate() {
            // q = s³ at s = t.
            let t = k as f64 * 0.125;
            assert_eq!(qk[0], t * t * t);
        }
        assert_eq!(sampler.fill(&mut q, &mut qd, &mut qdd), Ok(0));
    }

    /// A sample at a stage's end time belongs to that stage, not the next (its `s̈` is that
    /// stage's `u`): `ṡ = 1, 3, 1` at `s = 0, 1, 2`, so the stages take 0.5 s each with
    /// `u = 4` and `−4`, and a period of 1/8 s puts samples on both ends.
    #[test]
    fn samples_on_a_stage_end_belong_to_the_stage_they_end() {
        let path = PiecewiseCubic::new(&[0.0, 2.0], &[[[1.0; D], [0.0; D], [0.0; D], [0.0; D]]])
            .expect("valid");
        let (s, x, u) = ([0.0, 1.0, 2.0], [1.0, 9.0, 1.0], [4.0, -4.0]);
        let (t, sd) = in_time(&s, &x);
        assert_eq!(t, [0.0, 0.5, 1.0]);
        let expected = brute_force(&path, &s, &x, &u, 0.125);
        let mut sampler = BatchSampler::new(&path, &s, &t, &sd, &u, 0.125).expect("valid");
        let got = batch(&mut sampler, &[16]);
        assert_eq!(bits(&got), bits(&expected));
        // At t = 0.5 (sample 4): ṡ = 3, s̈ = 4 and s = 1, so q̈ = 3s²·4 + 6s·9.
        assert_eq!(got[4].2, [66.0; D]);
    }

    #[test]
    fn errors() {
        let (path, s, t, sd, u) = uniform();
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY, 1e-300] {
            assert!(matches!(
                BatchSampler::new(&path, &s, &t, &sd, &u, dt),
                Err(ToppError::InvalidSamplePeriod {
                    duration_s: 1.0,
                    ..
                })
            ));
        }
        let length = |buffer, expected, given| {
            Some(ToppError::BufferLength {
                buffer,
                expected,
                given,
            })
        };
        assert_eq!(
            BatchSampler::new(&path, &s, &t[..4], &sd, &u, 1e-3).err(),
            length(Buffer::Times, 5, 4)
        );
        assert_eq!(
            BatchSampler::new(&path, &s, &t, &sd[..4], &u, 1e-3).err(),
            length(Buffer::PathVelocities, 5, 4)
        );
        assert_eq!(
            BatchSampler::new(&path, &s, &t, &sd, &u[..3], 1e-3).err(),
            length(Buffer::U, 4, 3)
        );
        // Times that are not finite, negative or decreasing, path velocities that are not
        // finite or negative: the first such gridpoint.
        let times = [
            ([0.0, 0.25, f64::NAN, 0.75, 1.0], 2),
            ([0.0, 0.25, 0.5, f64::INFINITY, 1.0], 3),
            ([-0.1, 0.25, 0.5, 0.75, 1.0], 0),
            ([0.0, 0.5, 0.25, 0.75, 1.0], 2),
        ];
        for (t, gridpoint) in times {
            assert_eq!(
                BatchSampler::new(&path, &s, &t, &sd, &u, 1e-3).err(),
                Some(ToppError::InvalidTiming { gridpoint })
            );
        }
        let (mut negative, mut nan) = (sd, sd);
        (negative[1], nan[4]) = (-1.0, f64::NAN);
        for (sd, gridpoint) in [(negative, 1), (nan, 4)] {
            assert_eq!(
                BatchSampler::new(&path, &s, &t, &sd, &u, 1e-3).err(),
                Some(ToppError::InvalidTiming { gridpoint })
            );
        }
        let mut sampler = BatchSampler::new(&path, &s, &t, &sd, &u, 1e-3).expect("valid");
        let mut q = [[0.0; D]; 4];
        let (mut qd, mut qdd) = ([[0.0; D]; 3], [[0.0; D]; 4]);
        assert_eq!(
            sampler.fill(&mut q, &mut qd, &mut qdd).err(),
            length(Buffer::JointVelocities, 4, 3)
        );
        assert_eq!(sampler.remaining(), 1001);
    }

    #[test]
    fn empty_profile_has_no_samples() {
        let (path, ..) = uniform();
        let mut sampler =
            BatchSampler::new(&path, &[0.0], &[0.0], &[1.0], &[], 1e-3).expect("valid");
        assert_eq!((sampler.sample_count(), sampler.remaining()), (0, 0));
        let mut q = [[0.0; D]; 2];
        let (mut qd, mut qdd) = (q, q);
        assert_eq!(sampler.fill(&mut q, &mut qd, &mut qdd), Ok(0));
    }
}
