//! From `(x_i, u_i)` to time, and sampling the trajectory (thesis §3.2.2).
//!
//! On stage i the path acceleration is constant, so with `τ` the time since entering it
//! `s(τ) = s_i + √x_i τ + u_i τ²/2`, `ṡ(τ) = √x_i + u_i τ`, and the stage lasts
//! `t_{i+1} − t_i = 2Δ_i / (√x_i + √x_{i+1})` (the mean of the path velocities at its ends
//! covers Δ_i). Joint motion follows by the chain rule: `q = p(s)`, `q̇ = p'(s) ṡ`,
//! `q̈ = p'(s) s̈ + p''(s) ṡ²` (thesis Eq. 3.2).

use super::{Buffer, ToppError, check_len};
use crate::path::Path;

mod batch;

pub use batch::BatchSampler;

/// `ṡ = √x` of a squared path velocity, `x < 0` (rounding below a zero velocity) read as 0.
#[inline(always)]
fn sd_of(x: f64) -> f64 {
    libm::sqrt(x.max(0.0))
}

/// Calls `each(i, ṡ_{i+1}, len_i)` with the duration `len_i = 2Δ_i / (√x_i + √x_{i+1})` of
/// every stage in order (one square root per gridpoint), stopping at the first stage with
/// zero velocity at both ends.
fn for_each_stage_duration(
    s: &[f64],
    x: &[f64],
    mut each: impl FnMut(usize, f64, f64),
) -> Result<(), ToppError> {
    check_len(Buffer::X, s.len(), x.len())?;
    let mut sd0 = x.first().map_or(0.0, |&x0| sd_of(x0));
    for (i, (win_s, &x1)) in s.windows(2).zip(x.iter().skip(1)).enumerate() {
        let Some(&[s0, s1]) = win_s.first_chunk() else {
            break;
        };
        let sd1 = sd_of(x1);
        let mean2 = sd0 + sd1;
        if mean2 <= 0.0 {
            return Err(ToppError::ZeroVelocityStage { stage: i });
        }
        each(i, sd1, 2.0 * (s1 - s0) / mean2);
        sd0 = sd1;
    }
    Ok(())
}

/// The profile `x` on gridpoints `s` in time: into `t` the time `t_i` at which the
/// trajectory reaches `s_i` (`t_0 = 0`, `t_{i+1} = t_i + 2Δ_i / (√x_i + √x_{i+1})`), into
/// `sd` the path velocity `ṡ_i = √x_i` there; returns the duration `t_N` \[s\]. What
/// [`BatchSampler`] reads.
///
/// Errors: [`ToppError::ZeroVelocityStage`] when both ends of a stage have zero velocity, and
/// buffer-length errors (`s`, `x`, `t` and `sd` N + 1).
pub fn gridpoint_times(
    s: &[f64],
    x: &[f64],
    t: &mut [f64],
    sd: &mut [f64],
) -> Result<f64, ToppError> {
    check_len(Buffer::X, s.len(), x.len())?;
    check_len(Buffer::Times, s.len(), t.len())?;
    check_len(Buffer::PathVelocities, s.len(), sd.len())?;
    if let (Some(t0), Some(sd0), Some(&x0)) = (t.first_mut(), sd.first_mut(), x.first()) {
        (*t0, *sd0) = (0.0, sd_of(x0));
    }
    let mut total = 0.0;
    for_each_stage_duration(s, x, |i, sd1, len| {
        total += len;
        if let (Some(t1), Some(sd_out)) = (t.get_mut(i + 1), sd.get_mut(i + 1)) {
            (*t1, *sd_out) = (total, sd1);
        }
    })?;
    Ok(total)
}

/// Total duration \[s\] of the profile `x` on gridpoints `s`, without storing anything.
pub fn duration(s: &[f64], x: &[f64]) -> Result<f64, ToppError> {
    let mut total = 0.0;
    for_each_stage_duration(s, x, |_, _, len| total += len)?;
    Ok(total)
}

/// One sample of a time-parameterized trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const DOF: usize> {
    /// Time since the start \[s\].
    pub t: f64,
    /// Path parameter s(t).
    pub s: f64,
    /// Path velocity ṡ(t).
    pub sd: f64,
    /// Path acceleration s̈(t) (the stage's u).
    pub sdd: f64,
    /// Joint positions q(t).
    pub q: [f64; DOF],
    /// Joint velocities q̇(t).
    pub qd: [f64; DOF],
    /// Joint accelerations q̈(t).
    pub qdd: [f64; DOF],
}

/// Samples q(t), q̇(t), q̈(t) at `t = 0, dt, 2dt, …` and finally at the end time, in
/// O(N + samples) overall: stage and path segment are tracked by cursors, nothing is refitted
/// (toppra's output step fits a global spline, O(N³)).
///
/// An iterator; it allocates nothing. `s`, `x`, `u` are the gridpoints and the profile from
/// [`super::forward_pass`].
pub struct Sampler<'a, const DOF: usize, P: Path<DOF>> {
    path: &'a P,
    s: &'a [f64],
    x: &'a [f64],
    u: &'a [f64],
    dt: f64,
    /// Index of the next sample (signed: `i64 as f64` is one instruction, `u64 as f64` several).
    k: i64,
    /// The current stage.
    cur: StageConsts,
    path_cursor: usize,
    done: bool,
}

/// What every sample of one stage needs, computed once when a sampler enters the stage
/// (the per-sample work is then the two polynomials in τ and the path evaluation).
#[derive(Debug, Clone, Copy)]
struct StageConsts {
    /// The stage index i.
    index: usize,
    /// Time at which the stage starts, its duration and their sum (the end time).
    t0: f64,
    len: f64,
    t_end: f64,
    /// `s_i`, `s_{i+1}`, `ṡ_i = √x_i`, `ṡ_{i+1}`, `u_i` and `u_i / 2`.
    s0: f64,
    s1: f64,
    sd0: f64,
    sd1: f64,
    u: f64,
    half_u: f64,
}

impl StageConsts {
    /// Stage 0, starting at t = 0.
    fn first(s: &[f64], x: &[f64], u: &[f64]) -> Self {
        let sd0 = x.first().map_or(0.0, |&x0| sd_of(x0));
        Self::at(s, x, u, 0, 0.0, sd0)
    }

    /// The stage after this one (starting at its end time, reusing `ṡ_{i+1}`).
    fn next(&self, s: &[f64], x: &[f64], u: &[f64]) -> Self {
        Self::at(s, x, u, self.index + 1, self.t_end, self.sd1)
    }

    /// Stage `i` of a profile in time ([`gridpoint_times`]: `t` and `sd` N + 1, `u` N); an
    /// index past the data gives a zero-length stage. The stage's values are those
    /// [`Self::first`] and [`Self::next`] reach (the same expressions on the same operands), but
    /// read rather than computed, so consecutive stages do not wait on each other's square
    /// root and division.
    fn of_gridpoint(s: &[f64], t: &[f64], sd: &[f64], u: &[f64], i: usize) -> Self {
        let t0 = t.get(i).copied().unwrap_or(0.0);
        let sd0 = sd.get(i).copied().unwrap_or(0.0);
        match (s.get(i..i + 2), t.get(i + 1), sd.get(i + 1), u.get(i)) {
            (Some(&[s0, s1]), Some(&t_end), Some(&sd1), Some(&u)) => StageConsts {
                index: i,
                t0,
                len: 2.0 * (s1 - s0) / (sd0 + sd1),
                t_end,
                s0,
                s1,
                sd0,
                sd1,
                u,
                half_u: 0.5 * u,
            },
            _ => {
                let s0 = s.get(i).copied().unwrap_or(0.0);
                StageConsts {
                    index: i,
                    t0,
                    len: 0.0,
                    t_end: t0,
                    s0,
                    s1: s0,
                    sd0,
                    sd1: sd0,
                    u: 0.0,
                    half_u: 0.0,
                }
            }
        }
    }

    /// Stage `i` starting at `t0` with `ṡ_i = sd0`; a stage index past the data gives a
    /// zero-length stage (an empty profile).
    fn at(s: &[f64], x: &[f64], u: &[f64], i: usize, t0: f64, sd0: f64) -> Self {
        let (s0, s1, sd1, len) = match (s.get(i..i + 2), x.get(i + 1)) {
            (Some(&[s0, s1]), Some(&x1)) => {
                let sd1 = sd_of(x1);
                // The expression of `for_each_stage_duration`, so that the end time is bit
                // for bit the sum `duration` returns.
                (s0, s1, sd1, 2.0 * (s1 - s0) / (sd0 + sd1))
            }
            _ => {
                let s0 = s.get(i).copied().unwrap_or(0.0);
                (s0, s0, sd0, 0.0)
            }
        };
        let u = u.get(i).copied().unwrap_or(0.0);
        StageConsts {
            index: i,
            t0,
            len,
            t_end: t0 + len,
            s0,
            s1,
            sd0,
            sd1,
            u,
            half_u: 0.5 * u,
        }
    }

    /// `(s, ṡ)` at `tau` \[s\] into the stage: `s = s_i + ṡ_i τ + u_i τ²/2` clamped into
    /// `[s_i, s_{i+1}]` against rounding, `ṡ = max(ṡ_i + u_i τ, 0)` (thesis §3.2.2: `u_i` is
    /// constant on the stage).
    #[inline(always)]
    fn path_state(&self, tau: f64) -> (f64, f64) {
        let s = self.s_unclamped(tau);
        // As `f64::clamp`, without its panic on a decreasing grid.
        let s = if s < self.s0 {
            self.s0
        } else if s > self.s1 {
            self.s1
        } else {
            s
        };
        (s, self.sd_at(tau))
    }

    /// `s_i + ṡ_i τ + u_i τ²/2`, before [`Self::path_state`] clamps it.
    #[inline(always)]
    fn s_unclamped(&self, tau: f64) -> f64 {
        self.s0 + self.sd0 * tau + self.half_u * tau * tau
    }

    /// `max(ṡ_i + u_i τ, 0)`.
    #[inline(always)]
    fn sd_at(&self, tau: f64) -> f64 {
        (self.sd0 + self.u * tau).max(0.0)
    }
}

impl<'a, const DOF: usize, P: Path<DOF>> Sampler<'a, DOF, P> {
    /// A sampler at period `dt` \[s\] (> 0; otherwise only the start and the end are
    /// sampled). Checks buffer lengths (`s`, `x`: N + 1, `u`: N) and that no stage has zero
    /// velocity at both ends.
    pub fn new(
        path: &'a P,
        s: &'a [f64],
        x: &'a [f64],
        u: &'a [f64],
        dt: f64,
    ) -> Result<Self, ToppError> {
        let n = s.len().saturating_sub(1);
        check_len(Buffer::X, s.len(), x.len())?;
        check_len(Buffer::U, n, u.len())?;
        duration(s, x)?;
        Ok(Sampler {
            path,
            s,
            x,
            u,
            dt: if dt > 0.0 { dt } else { f64::INFINITY },
            k: 0,
            cur: StageConsts::first(s, x, u),
            path_cursor: 0,
            done: n == 0,
        })
    }

    /// The sample at time `t`, `tau = t − t_i` into the current stage (thesis §3.2.2 and
    /// Eq. 3.2; see the module docs).
    #[inline(always)]
    fn sample_at(&mut self, t: f64, tau: f64) -> Sample<DOF> {
        let c = self.cur;
        let (s, sd) = c.path_state(tau);
        let sd_sq = sd * sd;
        let pt = self.path.eval_with_cursor(s, &mut self.path_cursor);
        let mut qd = [0.0; DOF];
        let mut qdd = [0.0; DOF];
        for (((qd, qdd), dq), ddq) in qd.iter_mut().zip(&mut qdd).zip(&pt.dq).zip(&pt.ddq) {
            *qd = dq * sd;
            *qdd = dq * c.u + ddq * sd_sq;
        }
        Sample {
            t,
            s,
            sd,
            sdd: c.u,
            q: pt.q,
            qd,
            qdd,
        }
    }
}

impl<const DOF: usize, P: Path<DOF>> Iterator for Sampler<'_, DOF, P> {
    type Item = Sample<DOF>;

    #[inline]
    fn next(&mut self) -> Option<Sample<DOF>> {
        if self.done {
            return None;
        }
        let n = self.u.len();
        let t = self.k as f64 * self.dt;
        // Advance to the stage containing t; past the last one, emit the end point once.
        while t > self.cur.t_end && self.cur.index + 1 < n {
            self.cur = self.cur.next(self.s, self.x, self.u);
        }
        if t >= self.cur.t_end && self.cur.index + 1 >= n {
            self.done = true;
            return Some(self.sample_at(self.cur.t_end, self.cur.len));
        }
        self.k += 1;
        Some(self.sample_at(t, t - self.cur.t0))
    }
}
