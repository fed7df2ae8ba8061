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
/// the trajectory's duration [s].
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

/// Total duration [s] of the profile `x` on gridpoints `s`, without storing stage durations.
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
    /// Time since the start [s].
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
    /// Index of the next sample.
    k: u64,
    /// Current stage and the time at which it starts.
    stage: usize,
    t_stage: f64,
    /// Duration of the current stage.
    stage_len: f64,
    path_cursor: usize,
    done: bool,
}

impl<'a, const DOF: usize, P: Path<DOF>> Sampler<'a, DOF, P> {
    /// A sampler at period `dt` [s] (> 0). Checks buffer lengths (`s`, `x`: N + 1, `u`: N) and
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
        let mut sampler = Sampler {
            path,
            s,
            x,
            u,
            dt: if dt > 0.0 { dt } else { f64::INFINITY },
            k: 0,
            stage: 0,
            t_stage: 0.0,
            stage_len: 0.0,
            path_cursor: 0,
            done: n == 0,
        };
        sampler.stage_len = sampler.len_of(0);
        Ok(sampler)
    }

    fn len_of(&self, i: usize) -> f64 {
        match (self.s.get(i..i + 2), self.x.get(i..i + 2)) {
            (Some(&[s0, s1]), Some(&[x0, x1])) => {
                2.0 * (s1 - s0) / (libm::sqrt(x0.max(0.0)) + libm::sqrt(x1.max(0.0)))
            }
            _ => 0.0,
        }
    }

    fn sample_at(&mut self, t: f64, tau: f64) -> Sample<DOF> {
        let i = self.stage;
        let s_i = self.s.get(i).copied().unwrap_or(0.0);
        let s_next = self.s.get(i + 1).copied().unwrap_or(s_i);
        let sd_i = libm::sqrt(self.x.get(i).copied().unwrap_or(0.0).max(0.0));
        let u = self.u.get(i).copied().unwrap_or(0.0);
        let s = (s_i + sd_i * tau + 0.5 * u * tau * tau).clamp(s_i, s_next);
        let sd = (sd_i + u * tau).max(0.0);
        let pt = self.path.eval_with_cursor(s, &mut self.path_cursor);
        let mut sample = Sample {
            t,
            s,
            sd,
            sdd: u,
            q: pt.q,
            qd: [0.0; DOF],
            qdd: [0.0; DOF],
        };
        for j in 0..DOF {
            sample.qd[j] = pt.dq[j] * sd;
            sample.qdd[j] = pt.dq[j] * u + pt.ddq[j] * sd * sd;
        }
        sample
    }
}

impl<const DOF: usize, P: Path<DOF>> Iterator for Sampler<'_, DOF, P> {
    type Item = Sample<DOF>;

    fn next(&mut self) -> Option<Sample<DOF>> {
        if self.done {
            return None;
        }
        let n = self.u.len();
        let t = self.k as f64 * self.dt;
        // Advance to the stage containing t; past the last one, emit the end point once.
        while t > self.t_stage + self.stage_len && self.stage + 1 < n {
            self.t_stage += self.stage_len;
            self.stage += 1;
            self.stage_len = self.len_of(self.stage);
        }
        let t_end = self.t_stage + self.stage_len;
        if t >= t_end && self.stage + 1 >= n {
            self.done = true;
            return Some(self.sample_at(t_end, self.stage_len));
        }
        self.k += 1;
        Some(self.sample_at(t, t - self.t_stage))
    }
}
