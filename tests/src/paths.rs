//! Random joint-space paths for the torture runs, including the degenerate classes a
//! time-parameterizer must handle without false infeasibility (toppra issues report each):
//!
//! * [`PathClass::Spline`] — a cubic spline through random waypoints and knots, random end
//!   condition;
//! * [`PathClass::ZeroSlopeAtGridpoint`] — Hermite segments whose knots sit exactly on
//!   gridpoints, some joints with `p′ = 0` at some of them (a joint turning around exactly at a
//!   gridpoint: its acceleration row there has a vanishing `u` coefficient);
//! * [`PathClass::StopAndGo`] — straight moves between waypoints that stop at every waypoint
//!   (`p′ = 0` for all joints there), with some joints standing still on some moves (rows that
//!   are identically zero);
//! * [`PathClass::Collinear`] — a cubic spline through waypoints of which runs of three or
//!   four lie on one line (a straight stretch: `p″ ∥ p′`, rows of nearly parallel coefficients).
//!
//! The knots of the Hermite classes are `i/N` as the uniform grid computes them, so they are
//! bit-identical to gridpoints.

use toptrack_core::path::{CubicSpline, EndCondition, PiecewiseCubic};
use toptrack_tools::problem::MAX_KNOTS;

use crate::rng::{Draw, SplitMix64};

/// The kinds of random path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathClass {
    /// A cubic spline through random waypoints.
    Spline,
    /// Hermite segments, knots on gridpoints, some joints with zero slope at some knots.
    ZeroSlopeAtGridpoint,
    /// Stops at every waypoint, some joints standing still on some moves.
    StopAndGo,
    /// A spline with runs of collinear waypoints.
    Collinear,
}

impl PathClass {
    /// Every class, in the order the torture run cycles through them.
    pub const ALL: [PathClass; 4] = [
        PathClass::Spline,
        PathClass::ZeroSlopeAtGridpoint,
        PathClass::StopAndGo,
        PathClass::Collinear,
    ];

    /// Whether the path's knots must lie on a uniform grid of the stage count it was drawn
    /// for.
    pub fn needs_uniform_grid(self) -> bool {
        matches!(self, PathClass::ZeroSlopeAtGridpoint | PathClass::StopAndGo)
    }
}

/// The piecewise cubic through `values` with slopes `slopes` at `knots` (cubic Hermite
/// segments; C¹).
pub fn hermite<const D: usize>(
    knots: &[f64],
    values: &[[f64; D]],
    slopes: &[[f64; D]],
) -> PiecewiseCubic<D, MAX_KNOTS> {
    let coef: Vec<[[f64; D]; 4]> = knots
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let h = w[1] - w[0];
            let mut c = [[0.0; D]; 4];
            for j in 0..D {
                let (y0, y1, m0, m1) = (
                    values[k][j],
                    values[k + 1][j],
                    slopes[k][j],
                    slopes[k + 1][j],
                );
                let chord = (y1 - y0) / h;
                c[0][j] = (m0 + m1 - 2.0 * chord) / (h * h);
                c[1][j] = (3.0 * chord - 2.0 * m0 - m1) / h;
                c[2][j] = m0;
                c[3][j] = y0;
            }
            c
        })
        .collect();
    PiecewiseCubic::new(knots, &coef).expect("valid Hermite segments")
}

/// `n_knots` knots on the uniform grid of `n_stages` stages over [0, 1], spread out, first 0
/// and last 1.
fn knots_on_grid(rng: &mut SplitMix64, n_knots: usize, n_stages: usize) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..n_knots)
        .map(|k| {
            let ideal = k as f64 * n_stages as f64 / (n_knots - 1) as f64;
            let jitter = rng.range(-0.3, 0.3) * n_stages as f64 / (n_knots - 1) as f64;
            (ideal + jitter).round().clamp(0.0, n_stages as f64) as usize
        })
        .collect();
    idx[0] = 0;
    idx[n_knots - 1] = n_stages;
    for k in 1..n_knots {
        idx[k] = idx[k].max(idx[k - 1] + 1);
    }
    for k in (0..n_knots - 1).rev() {
        idx[k] = idx[k].min(idx[k + 1] - 1);
    }
    idx.iter()
        .map(|&i| {
            if i == n_stages {
                1.0
            } else {
                i as f64 / n_stages as f64
            }
        })
        .collect()
}

/// Random increasing knots on [0, 1] (not too close).
fn random_knots(rng: &mut SplitMix64, n_knots: usize) -> Vec<f64> {
    let mut knots: Vec<f64> = (0..n_knots)
        .map(|k| k as f64 + rng.range(-0.3, 0.3))
        .collect();
    knots[0] = 0.0;
    knots[n_knots - 1] = (n_knots - 1) as f64;
    let span = knots[n_knots - 1];
    knots.iter_mut().for_each(|k| *k /= span);
    knots
}

/// A random path of `class` with `dof ≤ D` moving joints for a grid of `n_stages` stages.
pub fn random_path<const D: usize>(
    class: PathClass,
    rng: &mut SplitMix64,
    dof: usize,
    n_stages: usize,
) -> PiecewiseCubic<D, MAX_KNOTS> {
    let n_knots = rng.int(2, 8).min(n_stages + 1);
    let mut values: Vec<[f64; D]> = (0..n_knots)
        .map(|_| {
            let mut w = [0.0; D];
            w.iter_mut()
                .take(dof)
                .for_each(|v| *v = rng.range(-3.0, 3.0));
            w
        })
        .collect();
    match class {
        PathClass::Spline | PathClass::Collinear => {
            let knots = random_knots(rng, n_knots.max(3));
            values.resize(knots.len(), [0.0; D]);
            if class == PathClass::Collinear {
                // Runs of collinear waypoints: w_k = w_a + λ_k (w_b − w_a).
                let n = knots.len();
                let a = rng.int(0, n - 3);
                let run = rng.int(3, 4).min(n - a);
                let dir: [f64; D] = core::array::from_fn(|j| values[a + run - 1][j] - values[a][j]);
                for k in 1..run - 1 {
                    let lambda = (knots[a + k] - knots[a]) / (knots[a + run - 1] - knots[a]);
                    let base = values[a];
                    for j in 0..dof {
                        values[a + k][j] = base[j] + lambda * dir[j];
                    }
                }
            }
            let end = match rng.int(0, 2) {
                0 => EndCondition::NotAKnot,
                1 => EndCondition::Natural,
                _ => EndCondition::Clamped {
                    start: [0.0; D],
                    end: [0.0; D],
                },
            };
            CubicSpline::new::<D, MAX_KNOTS>(&knots, &values, end).expect("spline")
        }
        PathClass::ZeroSlopeAtGridpoint => {
            let knots = knots_on_grid(rng, n_knots, n_stages);
            let mut slopes: Vec<[f64; D]> = (0..n_knots)
                .map(|_| {
                    let mut m = [0.0; D];
                    m.iter_mut()
                        .take(dof)
                        .for_each(|v| *v = rng.range(-6.0, 6.0));
                    m
                })
                .collect();
            for m in &mut slopes {
                for v in m.iter_mut().take(dof) {
                    if rng.unit() < 0.5 {
                        *v = 0.0;
                    }
                }
            }
            hermite(&knots, &values, &slopes)
        }
        PathClass::StopAndGo => {
            let knots = knots_on_grid(rng, n_knots, n_stages);
            // Some joints stand still on some moves; at least one joint moves on every move (a
            // move on which nothing moves is no path: its velocity is unbounded).
            for k in 1..n_knots {
                let mover = rng.int(0, dof - 1);
                for j in (0..dof).filter(|&j| j != mover) {
                    if rng.unit() < 0.3 {
                        values[k][j] = values[k - 1][j];
                    }
                }
            }
            let slopes = vec![[0.0; D]; n_knots];
            hermite(&knots, &values, &slopes)
        }
    }
}
