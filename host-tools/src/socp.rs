//! Exact reference for the robust one-step and controllable sets (thesis §6.3.2, Prop. 7):
//! the two second-order cone programs `max x` / `min x` per stage, solved with Clarabel.
//!
//! Constraints are written for `(u, x)` below; each program is solved twice, in `z = (u, x)`
//! and in `z = (x, y)`, `y = x + 2Δu` (better conditioned when the target is tiny), and the
//! more extreme answer is kept (Clarabel's interior iterates err inwards).
//! In Clarabel's form `A z + s = b`, `s ∈ K`:
//!
//! * nonnegative cone: the target `T_lo ≤ x + 2Δu ≤ T_hi` (target intersected with
//!   `[0, x_max,i+1]`, as in the core), the box `0 ≤ x ≤ x_max,i`, and rows with `R_k = 0`
//!   (plain linear rows);
//! * one second-order cone of dimension 4 per robust row (Eq. 6.19 and its lower twin 6.20):
//!   `(hi − a u − b x − c,  R w_u u,  R w_x x_k,  R w_1) ∈ SOC₄` for the upper side and
//!   `(a u + b x + c − lo, …) ∈ SOC₄` for the lower, with `x_k = x` at gridpoint i and, under
//!   interpolation, the rows of gridpoint i + 1 at `(u, x_k = x + 2Δu)`.
//!
//! This is the formulation the thesis solved with ECOS; the core computes the same sets in
//! closed form ([`toptrack_core::robust`]), and the `robust_sets` tests compare the two.

use std::fmt;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use toptrack_core::robust::Perturbation;
use toptrack_core::topp::{Gridpoint, Instance, Interval, RowBounds, Scheme, StagePoints};

/// One attempt of Clarabel: tolerance (gap and feasibility) and the knobs that help it past
/// degenerate optima (several cones active at a corner of the feasible set, where interior
/// point methods lose strict complementarity and stall).
#[derive(Debug, Clone, Copy)]
pub struct Attempt {
    /// `tol_gap_abs = tol_gap_rel = tol_feas`.
    pub tol: f64,
    /// Clarabel's equilibration.
    pub equilibrate: bool,
    /// Clarabel's `max_step_fraction` (default 0.99).
    pub max_step_fraction: f64,
    /// Clarabel's `static_regularization_constant` (default 1e-8).
    pub static_regularization: f64,
}

/// The attempts, in order, until Clarabel reports `Solved` (`AlmostSolved`, a stall or the
/// iteration limit move on to the next): far tighter than the defaults (1e-8) first, so that
/// the reference is accurate to ~1e-10 relative on torque-scale data.
pub const SOCP_ATTEMPTS: [Attempt; 6] = [
    Attempt {
        tol: 1e-12,
        equilibrate: true,
        max_step_fraction: 0.99,
        static_regularization: 1e-8,
    },
    Attempt {
        tol: 1e-10,
        equilibrate: true,
        max_step_fraction: 0.99,
        static_regularization: 1e-8,
    },
    Attempt {
        tol: 1e-10,
        equilibrate: false,
        max_step_fraction: 0.99,
        static_regularization: 1e-8,
    },
    Attempt {
        tol: 1e-10,
        equilibrate: true,
        max_step_fraction: 0.9,
        static_regularization: 1e-11,
    },
    Attempt {
        tol: 1e-9,
        equilibrate: false,
        max_step_fraction: 0.9,
        static_regularization: 1e-11,
    },
    Attempt {
        tol: 1e-8,
        equilibrate: true,
        max_step_fraction: 0.99,
        static_regularization: 1e-8,
    },
];

/// Why the exact reference failed.
#[derive(Debug, Clone, PartialEq)]
pub enum SocpError {
    /// Clarabel rejected the problem data or settings.
    Setup(String),
    /// Clarabel stopped without a solution or an infeasibility certificate.
    Status {
        /// Which program: `"max x"` or `"min x"`.
        program: &'static str,
        /// Clarabel's status.
        status: String,
    },
    /// Backward pass: the robust one-step set of gridpoint i is empty.
    SetEmpty {
        /// The gridpoint.
        gridpoint: usize,
    },
    /// The output buffer does not have N + 1 entries.
    BufferLength {
        /// Needed.
        expected: usize,
        /// Given.
        given: usize,
    },
}

impl fmt::Display for SocpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SocpError::Setup(e) => write!(f, "Clarabel setup failed: {e}"),
            SocpError::Status { program, status } => {
                write!(
                    f,
                    "Clarabel did not solve the SOCP {program}: status {status}"
                )
            }
            SocpError::SetEmpty { gridpoint } => {
                write!(
                    f,
                    "robust controllable set K_{gridpoint} is empty (Clarabel)"
                )
            }
            SocpError::BufferLength { expected, given } => {
                write!(f, "output buffer has {given} entries, needs {expected}")
            }
        }
    }
}

impl std::error::Error for SocpError {}

/// The constraint data `A z + s = b` with its cones.
struct Socp {
    a: Vec<[f64; 2]>,
    b: Vec<f64>,
    n_nonneg: usize,
    n_soc: usize,
    /// Which variable is x.
    x_index: usize,
}

impl Socp {
    /// `row · z ≤ rhs`.
    fn linear(&mut self, row: [f64; 2], rhs: f64) {
        self.a.push(row);
        self.b.push(rhs);
    }
}

/// Build the stage program (without objective); with the stage's interior points, the rows
/// that hold the constraints along the stage, unperturbed, and the velocity rows, as
/// [`toptrack_core::robust::RobustStage::new`] has them (the rows of the stage's end from its
/// end point).
#[allow(clippy::too_many_arguments)]
fn build<const R: usize>(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    interior: Option<StagePoints<'_, R>>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    p: &Perturbation<R>,
    target: Interval,
    vars: Vars,
) -> Socp {
    let two_delta = 2.0 * (next.s - here.s);
    let end = interior.map_or(next, |p| p.end);
    let mut lin = Socp {
        a: Vec::new(),
        b: Vec::new(),
        n_nonneg: 0,
        n_soc: 0,
        x_index: 1,
    };
    // (A_lin, c, t_k) of every row side: `s0 = rhs − sign (A_lin z + c)`.
    struct Side {
        a_lin: [f64; 2],
        c: f64,
        t: f64,
        /// +1 upper (a z + c ≤ hi), −1 lower (a z + c ≥ lo).
        sign: f64,
        bound: f64,
        k: usize,
        /// A row of the midpoint certification: never perturbed.
        nominal: bool,
    }
    let mut sides = Vec::new();
    for k in 0..R {
        let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
        let mut add = |a_lin: [f64; 2], c: f64, t: f64, nominal: bool| {
            for (finite, sign, bound) in [(hi.is_finite(), 1.0, hi), (lo.is_finite(), -1.0, lo)] {
                if finite {
                    sides.push(Side {
                        a_lin,
                        c,
                        t,
                        sign,
                        bound,
                        k,
                        nominal,
                    });
                }
            }
        };
        let g0 = ([here.a[k], here.b[k]], here.c[k]);
        let g1 = ([end.a[k] + two_delta * end.b[k], end.b[k]], end.c[k]);
        add(g0.0, g0.1, 0.0, false);
        if scheme == Scheme::Interpolation {
            add(g1.0, g1.1, two_delta, false);
        }
        if let Some(StagePoints { mid: m, .. }) = interior {
            if scheme == Scheme::Collocation && (lo.is_finite() || hi.is_finite()) {
                add(g1.0, g1.1, two_delta, true);
            }
            let delta = 0.5 * two_delta;
            let gm = ([m.a[k] + delta * m.b[k], m.b[k]], m.c[k]);
            let d = (
                [0.5 * (g0.0[0] - g1.0[0]), 0.5 * (g0.0[1] - g1.0[1])],
                0.5 * (g0.1 - g1.1),
            );
            for sign in [1.0, -1.0] {
                add(
                    [gm.0[0] + sign * d.0[0], gm.0[1] + sign * d.0[1]],
                    gm.1 + sign * d.1,
                    0.0,
                    true,
                );
            }
        }
    }
    let mut velocity_rows = Vec::new();
    let (x_cap, y_cap) = match interior {
        Some(StagePoints { mid: m, .. }) => {
            toptrack_core::topp::constraints::stage_velocity(here, m, end, |r| {
                velocity_rows.push(r)
            })
        }
        None => (here.x_max, end.x_max),
    };
    // Linear part first (one nonnegative cone), then the SOCs.
    let t_lo = target.lo.max(0.0);
    let t_hi = target.hi.min(y_cap);
    if t_hi.is_finite() {
        lin.linear([two_delta, 1.0], t_hi);
    }
    lin.linear([-two_delta, -1.0], -t_lo);
    lin.linear([0.0, -1.0], 0.0);
    if x_cap.is_finite() {
        lin.linear([0.0, 1.0], x_cap);
    }
    // The velocity rows `c_x x + c_y y + c ≤ 0`, in (u, x) with y = x + 2Δu.
    for row in velocity_rows {
        lin.linear([two_delta * row.b, row.a + row.b], -row.c);
    }
    let robust = |s: &Side| p.radius[s.k] > 0.0 && !s.nominal;
    for s in sides.iter().filter(|s| !robust(s)) {
        // sign (a z + c) ≤ sign bound
        lin.linear(
            [s.sign * s.a_lin[0], s.sign * s.a_lin[1]],
            s.sign * (s.bound - s.c),
        );
    }
    lin.n_nonneg = lin.a.len();
    for s in sides.iter().filter(|s| robust(s)) {
        let r = p.radius[s.k];
        let [wu, wx, w1] = p.weight_of(s.k);
        // s0 = sign (bound − a z − c)  ⇒  A row = sign a, b = sign (bound − c)
        lin.a.push([s.sign * s.a_lin[0], s.sign * s.a_lin[1]]);
        lin.b.push(s.sign * (s.bound - s.c));
        // s1 = R w_u u
        lin.a.push([-r * wu, 0.0]);
        lin.b.push(0.0);
        // s2 = R w_x (x + t u)
        lin.a.push([-r * wx * s.t, -r * wx]);
        lin.b.push(0.0);
        // s3 = R w_1
        lin.a.push([0.0, 0.0]);
        lin.b.push(r * w1);
        lin.n_soc += 1;
    }
    // Change of variables (u, x) → (x, y), y = x + 2Δu, u = (y − x) / 2Δ: a form
    // p_u u + p_x x becomes (p_x − p_u / 2Δ) x + (p_u / 2Δ) y. The target becomes a plain bound
    // on y, which keeps Clarabel accurate when the target is tiny (a terminal set [0, 1e-8]).
    if vars == Vars::XY {
        let inv = 1.0 / two_delta;
        for row in &mut lin.a {
            let [pu, px] = *row;
            *row = [px - pu * inv, pu * inv];
        }
    }
    lin.x_index = if vars == Vars::XY { 0 } else { 1 };
    lin
}

/// The variables the program is solved in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Vars {
    /// `(u, x)`, the thesis' form.
    UX,
    /// `(x, y)`, `y = x + 2Δu`.
    XY,
}

/// Solve `max x` (`sense = −1`) or `min x` (`sense = +1`): `Ok(Some(x))`, `Ok(None)` when
/// infeasible, `Ok(Some(±∞))` when unbounded.
fn solve_x(socp: &Socp, sense: f64) -> Result<Option<f64>, SocpError> {
    let mut last = Err(SocpError::Setup("no tolerance tried".into()));
    for attempt in SOCP_ATTEMPTS {
        last = solve_x_with(socp, sense, attempt);
        if !matches!(last, Err(SocpError::Status { .. })) {
            return last;
        }
    }
    last
}

fn solve_x_with(socp: &Socp, sense: f64, attempt: Attempt) -> Result<Option<f64>, SocpError> {
    let tol = attempt.tol;
    let program = if sense < 0.0 { "max x" } else { "min x" };
    let p = CscMatrix::<f64>::zeros((2, 2));
    let mut q = [0.0, 0.0];
    q[socp.x_index] = sense;
    let m = socp.a.len();
    let mut ii = Vec::new();
    let mut jj = Vec::new();
    let mut vv = Vec::new();
    for (i, row) in socp.a.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if v != 0.0 {
                ii.push(i);
                jj.push(j);
                vv.push(v);
            }
        }
    }
    let a = CscMatrix::new_from_triplets(m, 2, ii, jj, vv);
    let mut cones = Vec::new();
    if socp.n_nonneg > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(socp.n_nonneg));
    }
    for _ in 0..socp.n_soc {
        cones.push(SupportedConeT::SecondOrderConeT(4));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(400)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol.sqrt())
        .equilibrate_enable(attempt.equilibrate)
        .max_step_fraction(attempt.max_step_fraction)
        .static_regularization_constant(attempt.static_regularization)
        .build()
        .map_err(|e| SocpError::Setup(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &socp.b, &cones, settings)
        .map_err(|e| SocpError::Setup(format!("{e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved => Ok(sol.x.get(socp.x_index).copied()),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Ok(None),
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            Ok(Some(-sense * f64::INFINITY))
        }
        other => Err(SocpError::Status {
            program,
            status: format!("{other:?}"),
        }),
    }
}

/// The exact robust one-step set `Q_i(target)` by two SOCPs (same inputs and conventions as
/// [`toptrack_core::robust::robust_one_step_set`]): `Ok(None)` when empty.
pub fn exact_robust_one_step_set<const R: usize>(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    interior: Option<StagePoints<'_, R>>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    p: &Perturbation<R>,
    target: Interval,
) -> Result<Option<Interval>, SocpError> {
    let y_cap = match interior {
        Some(p) => toptrack_core::topp::constraints::stage_velocity(here, p.mid, p.end, |_| ()).1,
        None => next.x_max,
    };
    if target.lo.max(0.0) > target.hi.min(y_cap) {
        return Ok(None);
    }
    // Both variable sets; Clarabel's primal iterates are interior (s ∈ int K), so its errors
    // point inwards and the more extreme of the two answers is the more accurate one.
    let mut ends: Option<(f64, f64)> = None;
    for vars in [Vars::UX, Vars::XY] {
        let socp = build(here, next, interior, bounds, scheme, p, target, vars);
        let Some(hi) = solve_x(&socp, -1.0)? else {
            return Ok(None);
        };
        let Some(lo) = solve_x(&socp, 1.0)? else {
            // max found but min infeasible: only at the edge of numerical feasibility.
            return Ok(None);
        };
        ends = Some(match ends {
            None => (lo, hi),
            Some((l, h)) => (l.min(lo), h.max(hi)),
        });
    }
    let Some((lo, hi)) = ends else {
        return Ok(None);
    };
    Ok(Some(Interval::new(lo.max(0.0), hi.max(lo.max(0.0)))))
}

/// The exact robust controllable sets (thesis Eq. 6.17) by the SOCPs of
/// [`exact_robust_one_step_set`], stage by stage from `K_N = terminal ∩ [0, x_max,N]`, into
/// `k` (N + 1 entries).
pub fn exact_robust_controllable_sets<const R: usize>(
    instance: &Instance<'_, R>,
    p: &Perturbation<R>,
    terminal: Interval,
    k: &mut [Interval],
) -> Result<(), SocpError> {
    let n = instance.n_stages();
    if k.len() != n + 1 || instance.grid.len() < 2 {
        return Err(SocpError::BufferLength {
            expected: n + 1,
            given: k.len(),
        });
    }
    let grid = instance.grid;
    let k_n = Interval::new(terminal.lo.max(0.0), terminal.hi.min(grid[n].x_max));
    if k_n.lo > k_n.hi {
        return Err(SocpError::SetEmpty { gridpoint: n });
    }
    k[n] = k_n;
    for i in (0..n).rev() {
        let set = exact_robust_one_step_set(
            &grid[i],
            &grid[i + 1],
            instance.stage_points(i),
            instance.bounds,
            instance.scheme,
            p,
            k[i + 1],
        )?;
        k[i] = set.ok_or(SocpError::SetEmpty { gridpoint: i })?;
    }
    Ok(())
}
