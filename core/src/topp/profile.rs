//! From `(x_i, u_i)` to time, and sampling the trajectory (thesis §3.2.2).
//!
//! On stage i the path acceleration is constant, so with `τ` the time since entering it
//! `s(τ) = s_i + √x_i τ + u_i τ²/2`, `ṡ(τ) = √x_i + u_i τ`, and the stage lasts
//! `t_{i+1} − t_i = 2Δ_i / (√x_i + √x_{i+1})` (the mean of the path velocities at its ends
//! covers Δ_i). Joint motion follows by the chain rule: `q = p(s)`, `q̇ = p'(s) ṡ`,
//! `q̈ = p'(s) s̈ + p''(s) ṡ²` (thesis Eq. 3.2).

use super::{Buffer, ToppError, check_len};
use crate::path::Path;

/// Durations of the N stages into `dt` (`dt[i] = 2Δ_i / (√x_i + √x_{i+1})`) and their sum,
/// the trajectory's duration \[s\].
///
/// Errors: [`ToppError::ZeroVelocityStage`] when both ends of a stage have zero velocity, and
/// buffer-length errors (`s` and `x` N + 1, `dt` N).
pub fn stage_durations(s: &[f64], x: &[f64], dt: &mut [f64]) -> Result<f64, ToppError> {
    let n = s.len().saturating_sub(1);
    check_len(Buffer::X, s.len(), x.len())?;
    check_len(Buffer::U, n, dt.len())?;
    let mut total = 0.0;
    for (i, ((win_s, win_x), out)) in s.windows(2).zip(x.windows(2)).zip(dt).enumerate() {
        let (Some(&[s0, s1]), Some(&[x0, x1])) = (win_s.first_chunk(), win_x.first_chunk()) else {
            break;
        };
        let mean2 = libm::sqrt(x0.max(0.0)) + libm::sqrt(x1.max(0.0));
        if mean2 <= 0.0 {
            return Err(ToppError::ZeroVelocityStage { stage: i });
        }
        *out = 2.0 * (s1 - s0) / mean2;
        total += *out;
    }
    Ok(total)
}

/// Total duration \[s\] of the profile `x` on gridpoints `s`, without storing stage durations.
pub fn duration(s: &[f64], x: &[f64]) -> Result<f64, ToppError> {
    check_len(Buffer::X, s.len(), x.len())?;
    let mut total = 0.0;
    for (i, (win_s, win_x)) in s.windows(2).zip(x.windows(2)).enumerate() {
        let (Some(&[s0, s1]), Some(&[x0, x1])) = (win_s.first_chunk(), win_x.first_chunk()) else {
            break;
        };
        let mean2 = libm::sqrt(x0.max(0.0)) + libm::sqrt(x1.max(0.0));
        if mean2 <= 0.0 {
            return Err(ToppError::ZeroVelocityStage { stage: i });
        }
        total += 2.0 * (s1 - s0) / mean2;
    }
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
    /// Current stage and its constants.
    stage: usize,
    cur: StageConsts,
    path_cursor: usize,
    done: bool,
}

/// What every sample of one stage needs, computed once when the sampler enters the stage
/// (the per-sample work is then the two polynomials in τ and the path evaluation).
#[derive(Clone, Copy)]
struct StageConsts {
    /// Time at which the stage starts, its duration and their sum (the end time).
    t0: f64,
    len: f64,
    t_end: f64,
    /// `s_i`, `s_{i+1}`, `ṡ_i = √x_i`, `u_i` and `u_i / 2`.
    s0: f64,
    s1: f64,
    sd0: f64,
    u: f64,
    half_u: f64,
}

impl StageConsts {
    /// Stage `i` starting at `t0`; a stage index past the data gives zeros (an empty profile).
    fn of(s: &[f64], x: &[f64], u: &[f64], i: usize, t0: f64) -> Self {
        let (s0, s1, sd0, len) = match (s.get(i..i + 2), x.get(i..i + 2)) {
            (Some(&[s0, s1]), Some(&[x0, x1])) => {
                let (sd0, sd1) = (libm::sqrt(x0.max(0.0)), libm::sqrt(x1.max(0.0)));
                (s0, s1, sd0, 2.0 * (s1 - s0) / (sd0 + sd1))
            }
            _ => {
                let s0 = s.get(i).copied().unwrap_or(0.0);
                let x0 = x.get(i).copied().unwrap_or(0.0);
                (s0, s0, libm::sqrt(x0.max(0.0)), 0.0)
            }
        };
        let u = u.get(i).copied().unwrap_or(0.0);
        StageConsts {
            t0,
            len,
            t_end: t0 + len,
            s0,
            s1,
            sd0,
            u,
            half_u: 0.5 * u,
        }
    }
}

impl<'a, const DOF: usize, P: Path<DOF>> Sampler<'a, DOF, P> {
    /// A sampler at period `dt` \[s\] (> 0). Checks buffer lengths (`s`, `x`: N + 1, `u`: N) and
    /// that no stage has zero velocity at both ends.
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
            stage: 0,
            cur: StageConsts::of(s, x, u, 0, 0.0),
            path_cursor: 0,
            done: n == 0,
        })
    }

    /// The sample at time `t`, `tau = t − t_i` into the current stage (thesis §3.2.2 and
    /// Eq. 3.2; see the module docs).
    #[inline(always)]
    fn sample_at(&mut self, t: f64, tau: f64) -> Sample<DOF> {
        let c = self.cur;
        // Clamped into the stage against rounding (as `f64::clamp`, without its panic on a
        // decreasing grid).
        let s = c.s0 + c.sd0 * tau + c.half_u * tau * tau;
        let s = if s < c.s0 {
            c.s0
        } else if s > c.s1 {
            c.s1
        } else {
            s
        };
        let sd = (c.sd0 + c.u * tau).max(0.0);
        let pt = self.path.eval_with_cursor(s, &mut self.path_cursor);
        let mut qd = [0.0; DOF];
        let mut qdd = [0.0; DOF];
        for (((qd, qdd), dq), ddq) in qd.iter_mut().zip(&mut qdd).zip(&pt.dq).zip(&pt.ddq) {
            *qd = dq * sd;
            *qdd = dq * c.u + ddq * sd * sd;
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
        while t > self.cur.t_end && self.stage + 1 < n {
            self.stage += 1;
            self.cur = StageConsts::of(self.s, self.x, self.u, self.stage, self.cur.t_end);
        }
        if t >= self.cur.t_end && self.stage + 1 >= n {
            self.done = true;
            return Some(self.sample_at(self.cur.t_end, self.cur.len));
        }
        self.k += 1;
        Some(self.sample_at(t, t - self.cur.t0))
    }
}
