//! Batch sampling: q(t), q̇(t), q̈(t) at a fixed period into caller-owned buffers, for a
//! [`PiecewiseCubic`] path (thesis §3.2.2 and Eq. 3.2, see the parent module).
//!
//! The work per sample is the closed-form `s(τ)`, `ṡ(τ)` of its stage, Horner's scheme on the
//! coefficients of its path segment, prepared once per segment, and the chain rule; the
//! stage and the segment are cursors that only move when a sample leaves them. The loop over
//! the joints has no branches, so the compiler vectorizes it.

use super::{StageConsts, duration};
use crate::path::PiecewiseCubic;
use crate::topp::{Buffer, ToppError, check_len};

/// Largest number of samples a [`BatchSampler`] accepts: sample times `k·dt` are exact
/// integers times `dt` only while `k < 2⁵²`.
const MAX_SAMPLES: f64 = 4_503_599_627_370_496.0; // 2^52

/// Samples per block of the hot loop (`BatchSampler::run_piece`), even: enough for the
/// processor to overlap several samples' joint arithmetic, few enough for the block's path
/// states to stay in registers or the L1 cache (8 was the fastest of 4–32 on the benchmark).
const BLOCK: usize = 8;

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
/// use toptrack_core::topp::profile::BatchSampler;
///
/// // q(s) = s on [0, 1], run at ṡ = 1 from s = 0 to s = 1: q(t) = t for 1 s.
/// let path = PiecewiseCubic::<1, 2>::new(&[0.0, 1.0], &[[[0.0], [0.0], [1.0], [0.0]]])?;
/// let (s, x, u) = ([0.0, 0.5, 1.0], [1.0, 1.0, 1.0], [0.0, 0.0]);
/// let mut sampler = BatchSampler::new(&path, &s, &x, &u, 0.25)?;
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
    x: &'a [f64],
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
    /// Stage cursor.
    cur: StageConsts,
    /// Path segment cursor.
    segment: usize,
    /// Whether the end sample is still to be written.
    end_pending: bool,
}

impl<'a, const DOF: usize, const K: usize> BatchSampler<'a, DOF, K> {
    /// A sampler of `path` along the profile `x`, `u` on gridpoints `s` (from
    /// [`crate::topp::forward_pass`]) at period `dt_s` \[s\].
    ///
    /// Errors: buffer lengths (`s`, `x`: N + 1, `u`: N), [`ToppError::ZeroVelocityStage`],
    /// and [`ToppError::InvalidSamplePeriod`] when `dt_s` is not positive and finite or so
    /// small that the trajectory would have 2⁵² samples or more.
    pub fn new(
        path: &'a PiecewiseCubic<DOF, K>,
        s: &'a [f64],
        x: &'a [f64],
        u: &'a [f64],
        dt_s: f64,
    ) -> Result<Self, ToppError> {
        let n = s.len().saturating_sub(1);
        check_len(Buffer::X, s.len(), x.len())?;
        check_len(Buffer::U, n, u.len())?;
        let duration = duration(s, x)?;
        let invalid_period = ToppError::InvalidSamplePeriod {
            dt_s,
            duration_s: duration,
        };
        // Written so that a NaN anywhere fails the check.
        let valid = dt_s > 0.0 && dt_s.is_finite() && duration / dt_s < MAX_SAMPLES;
        if !valid {
            return Err(invalid_period);
        }
        Ok(BatchSampler {
            path,
            s,
            x,
            u,
            dt: dt_s,
            duration,
            before_end: if n == 0 {
                0
            } else {
                samples_before(duration, dt_s)
            },
            k: 0,
            cur: StageConsts::first(s, x, u),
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
        let (path, s, x, u) = (self.path, self.s, self.x, self.u);
        let last_stage = u.len().saturating_sub(1);
        let mut poly = SegmentPoly::of(path, self.segment);
        let mut written = 0;
        while self.k < self.before_end && written < q.len() {
            // The stage of sample k: the first whose end time is not before it.
            let t = self.k as f64 * self.dt;
            while t > self.cur.t_end && self.cur.index < last_stage {
                self.cur = self.cur.next(s, x, u);
            }
            // Samples of this stage are at t ≤ t_{i+1}, i.e. t < next_up(t_{i+1}); on the last
            // stage they are before the end, t < T (which is also `k < before_end`).
            let t_bound = if self.cur.index < last_stage {
                self.cur.t_end.next_up()
            } else {
                self.duration
            };
            let (q, qd, qdd) = (
                q.get_mut(written..).unwrap_or_default(),
                qd.get_mut(written..).unwrap_or_default(),
                qdd.get_mut(written..).unwrap_or_default(),
            );
            let n = self.run_piece(&poly, t_bound, q, qd, qdd);
            written += n;
            if n == 0
                && let (Some(q), Some(qd), Some(qdd)) =
                    (q.first_mut(), qd.first_mut(), qdd.first_mut())
            {
                // Sample k is in this stage but its `s` is on another segment or needs
                // clamping: write it here, moving the segment cursor if needed (so that even a
                // NaN `s` makes progress).
                let c = self.cur;
                let t = self.k as f64 * self.dt;
                let (s_t, sd) = c.path_state(t - c.t0);
                if !poly.contains(s_t) {
                    poly = SegmentPoly::of(path, path.segment_near(s_t, poly.index));
                }
                poly.write_at(s_t, sd, c.u, q, qd, qdd);
                self.k += 1;
                written += 1;
            }
        }
        if self.end_pending
            && let (Some(q), Some(qd), Some(qdd)) = (
                q.get_mut(written),
                qd.get_mut(written),
                qdd.get_mut(written),
            )
        {
            while self.cur.index < last_stage {
                self.cur = self.cur.next(s, x, u);
            }
            let c = self.cur;
            let (s_t, sd) = c.path_state(c.len);
            if !poly.contains(s_t) {
                poly = SegmentPoly::of(path, path.segment_near(s_t, poly.index));
            }
            poly.write_at(s_t, sd, c.u, q, qd, qdd);
            self.end_pending = false;
            written += 1;
        }
        self.segment = poly.index;
        Ok(written)
    }

    /// Writes samples `k, k + 1, …` into the buffers while they are in the current stage
    /// (`t < t_bound`, see `fill`), on the segment `poly` and the buffers have room; returns
    /// how many. The hot loop: no stores but the outputs (and the block's path states), no
    /// searches.
    #[inline(always)]
    fn run_piece(
        &mut self,
        poly: &SegmentPoly<DOF>,
        t_bound: f64,
        q: &mut [[f64; DOF]],
        qd: &mut [[f64; DOF]],
        qdd: &mut [[f64; DOF]],
    ) -> usize {
        let (c, dt) = (self.cur, self.dt);
        // An `s` in `[lo, hi)` is inside the stage, so clamping it changes nothing, and on the
        // segment: one test for both. The rest (rounding at the stage ends) goes to `fill`.
        let lo = if c.s0 > poly.lo { c.s0 } else { poly.lo };
        let hi = if c.s1 < poly.hi { c.s1 } else { poly.hi };
        // The path state of the sample at `t` and whether it belongs to this piece:
        // `(inside, h = s − s_k, ṡ, ṡ²)`. `!(t < t_bound)` rather than `t >= t_bound`: a NaN
        // stops too.
        let state = |t: f64| {
            let tau = t - c.t0;
            let s_t = c.s_unclamped(tau);
            let sd = c.sd_at(tau);
            let inside = (t < t_bound) & (lo <= s_t) & (s_t < hi);
            (inside, s_t - poly.s_k, sd, sd * sd)
        };
        let mut n = 0;
        // Block by block: first the path states of the block's samples (while they belong to
        // the piece), two at a time so that they run as pairs, then the joints. The joint
        // arithmetic of a sample then waits only on loads, not on the chain t → τ → s, so
        // consecutive samples overlap.
        loop {
            let room = q.len().saturating_sub(n).min(BLOCK);
            // `k` as a float: `k as f64` and the sums `k_f + 1`, `k_f + 2` are exact below 2⁵²
            // (`MAX_SAMPLES`).
            let mut k_f = (self.k + i64::try_from(n).unwrap_or(0)) as f64;
            let mut h = [[0.0; 2]; BLOCK / 2];
            let mut sd = [[0.0; 2]; BLOCK / 2];
            let mut sd_sq = [[0.0; 2]; BLOCK / 2];
            let mut m = 0;
            for ((h, sd), sd_sq) in h.iter_mut().zip(&mut sd).zip(&mut sd_sq) {
                let (in_a, h_a, sd_a, sd_sq_a) = state(k_f * dt);
                let (in_b, h_b, sd_b, sd_sq_b) = state((k_f + 1.0) * dt);
                (*h, *sd, *sd_sq) = ([h_a, h_b], [sd_a, sd_b], [sd_sq_a, sd_sq_b]);
                // How many of the two belong to the piece (the first that does not ends it)
                // and fit into the buffers.
                let fit = room.saturating_sub(m);
                let taken = if in_a & in_b { 2 } else { usize::from(in_a) }.min(fit);
                m += taken;
                if taken < 2 {
                    break;
                }
                k_f += 2.0;
            }
            let states = h
                .as_flattened()
                .iter()
                .zip(sd.as_flattened())
                .zip(sd_sq.as_flattened());
            let out = q
                .iter_mut()
                .zip(qd.iter_mut())
                .zip(qdd.iter_mut())
                .skip(n)
                .take(m);
            for (((q, qd), qdd), ((&h, &sd), &sd_sq)) in out.zip(states) {
                poly.write(h, sd, sd_sq, c.u, q, qd, qdd);
            }
            n += m;
            if m < BLOCK {
                break;
            }
        }
        self.k += i64::try_from(n).unwrap_or(0);
        n
    }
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
    /// The segment k.
    index: usize,
    /// Its breakpoint `s_k`.
    s_k: f64,
    /// The `s` of this segment are `lo ≤ s < hi` (∓∞ at the ends, which extend).
    lo: f64,
    hi: f64,
    c0: [f64; DOF],
    c1: [f64; DOF],
    c2: [f64; DOF],
    c3: [f64; DOF],
    c0_x3: [f64; DOF],
    c1_x2: [f64; DOF],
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
            c0,
            c1,
            c2,
            c3,
            c0_x3: c0.map(|c| 3.0 * c),
            c1_x2: c1.map(|c| 2.0 * c),
        }
    }

    /// Whether the path evaluates `s` on this segment.
    #[inline(always)]
    fn contains(&self, s: f64) -> bool {
        self.lo <= s && s < self.hi
    }

    /// q, q̇ = p'(s) ṡ and q̈ = p'(s) s̈ + p''(s) ṡ² (thesis Eq. 3.2) at `s = s_k + h` on this
    /// segment, given `ṡ` and `ṡ²`. `p''` reuses the product of `p'`: the rounded `6c0·h` is
    /// twice the rounded `3c0·h` (scaling by 2 commutes with rounding above the subnormal
    /// range), so the values are bit for bit those of [`PiecewiseCubic`]'s own evaluation
    /// with one multiplication fewer per joint.
    #[inline(always)]
    // Nine arrays indexed in lock-step read best (and vectorize) as one index loop.
    #[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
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
        for j in 0..DOF {
            let c0_x3_h = self.c0_x3[j] * h;
            let dq = (c0_x3_h + self.c1_x2[j]) * h + self.c2[j];
            let ddq = (c0_x3_h + c0_x3_h) + self.c1_x2[j];
            q[j] = ((self.c0[j] * h + self.c1[j]) * h + self.c2[j]) * h + self.c3[j];
            qd[j] = dq * sd;
            qdd[j] = dq * sdd + ddq * sd_sq;
        }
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
                let mut sampler = BatchSampler::new(&path, &s, &x, &u, dt).expect("valid");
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

    /// A profile at constant `ṡ = 1` over `[0, 1]` on 4 stages.
    fn uniform() -> (PiecewiseCubic<D, KN>, [f64; 5], [f64; 5], [f64; 4]) {
        let path = PiecewiseCubic::new(&[0.0, 1.0], &[[[1.0; D], [0.0; D], [0.0; D], [0.0; D]]])
            .expect("valid");
        (path, [0.0, 0.25, 0.5, 0.75, 1.0], [1.0; 5], [0.0; 4])
    }

    #[test]
    fn end_time_on_the_grid_of_samples_is_sampled_once() {
        let (path, s, x, u) = uniform();
        let mut sampler = BatchSampler::new(&path, &s, &x, &u, 0.125).expect("valid");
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

    #[test]
    fn errors() {
        let (path, s, x, u) = uniform();
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY, 1e-300] {
            assert!(matches!(
                BatchSampler::new(&path, &s, &x, &u, dt),
                Err(ToppError::InvalidSamplePeriod {
                    duration_s: 1.0,
                    ..
                })
            ));
        }
        assert_eq!(
            BatchSampler::new(&path, &s, &x[..4], &u, 1e-3).err(),
            Some(ToppError::BufferLength {
                buffer: Buffer::X,
                expected: 5,
                given: 4
            })
        );
        assert_eq!(
            BatchSampler::new(&path, &s, &x, &u[..3], 1e-3).err(),
            Some(ToppError::BufferLength {
                buffer: Buffer::U,
                expected: 4,
                given: 3
            })
        );
        let stop = [1.0, 0.0, 0.0, 1.0, 1.0];
        assert_eq!(
            BatchSampler::new(&path, &s, &stop, &u, 1e-3).err(),
            Some(ToppError::ZeroVelocityStage { stage: 1 })
        );
        let mut sampler = BatchSampler::new(&path, &s, &x, &u, 1e-3).expect("valid");
        let mut q = [[0.0; D]; 4];
        let (mut qd, mut qdd) = ([[0.0; D]; 3], [[0.0; D]; 4]);
        assert_eq!(
            sampler.fill(&mut q, &mut qd, &mut qdd),
            Err(ToppError::BufferLength {
                buffer: Buffer::JointVelocities,
                expected: 4,
                given: 3
            })
        );
        assert_eq!(sampler.remaining(), 1001);
    }

    #[test]
    fn empty_profile_has_no_samples() {
        let (path, ..) = uniform();
        let mut sampler = BatchSampler::new(&path, &[0.0], &[1.0], &[], 1e-3).expect("valid");
        assert_eq!((sampler.sample_count(), sampler.remaining()), (0, 0));
        let mut q = [[0.0; D]; 2];
        let (mut qd, mut qdd) = (q, q);
        assert_eq!(sampler.fill(&mut q, &mut qd, &mut qdd), Ok(0));
    }
}
