//! `lp2d` against brute-force vertex enumeration (feasible, infeasible, degenerate, unbounded
//! LPs at several scales, with and without warm-start hints).
//!
//! The case count is a knob: `LP2D_CASES` (default 2000); the seed is fixed, so every run
//! checks the same cases.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use toptrack_core::lp2d::{
    Active, Bounds, LpOutcome, LpSolution, Row, maximize, maximize_parts, minimize, minimize_parts,
};

/// Brute-force tolerances: `STRICT` decides "certainly feasible", `LOOSE` "feasible at all"
/// (both relative to the magnitude of the row's terms, like `ROW_TOL`); the solver (1e-12) must
/// land between them.
const STRICT: f64 = 1e-13;
const LOOSE: f64 = 1e-9;
/// Optimal values must agree to this, relative to the magnitude of `obj·v`.
const VALUE_TOL: f64 = 1e-9;

fn cases() -> u32 {
    std::env::var("LP2D_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000)
}

fn config() -> Config {
    Config {
        cases: cases(),
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x7097_7ac4_1d2a_5eed),
        ..Config::default()
    }
}

/// All constraints as rows: the given rows and the finite bounds.
fn all_rows(rows: &[Row], b: &Bounds) -> Vec<Row> {
    let mut out = rows.to_vec();
    for k in 0..2 {
        let e = |s: f64| if k == 0 { (s, 0.0) } else { (0.0, s) };
        if b.hi[k].is_finite() {
            let (a, bb) = e(1.0);
            out.push(Row::new(a, bb, -b.hi[k]));
        }
        if b.lo[k].is_finite() {
            let (a, bb) = e(-1.0);
            out.push(Row::new(a, bb, b.lo[k]));
        }
    }
    out
}

fn feasible(cons: &[Row], v: [f64; 2], tol: f64) -> bool {
    v[0].is_finite()
        && v[1].is_finite()
        && cons.iter().all(|r| {
            let (x, y) = (r.a * v[0], r.b * v[1]);
            x + y + r.c <= tol * (x.abs() + y.abs() + r.c.abs())
        })
}

/// Scale of a row's value at a computed point: coordinates carry an absolute error of a few ulp
/// of `max |v_k|`, so a coordinate near 0 next to a large one is only accurate to that.
fn point_scale(r: &Row, v: [f64; 2]) -> f64 {
    (r.a.abs() + r.b.abs()) * v[0].abs().max(v[1].abs()) + r.c.abs()
}

/// Feasibility of the solver's point, with the scale of [`point_scale`].
fn point_feasible(cons: &[Row], v: [f64; 2], tol: f64) -> bool {
    v[0].is_finite()
        && v[1].is_finite()
        && cons
            .iter()
            .all(|r| r.a * v[0] + r.b * v[1] + r.c <= tol * point_scale(r, v))
}

#[derive(Debug)]
struct Brute {
    /// Best value over candidates feasible at `STRICT` (None: none).
    best_strict: Option<f64>,
    /// Best value over candidates feasible at `LOOSE`.
    best_loose: Option<f64>,
    /// A recession direction improving the objective exists (strictly / loosely).
    ray_strict: bool,
    ray_loose: bool,
    /// Magnitude of `obj·v` terms for the value tolerance.
    scale: f64,
}

fn brute(obj: [f64; 2], rows: &[Row], b: &Bounds) -> Brute {
    let cons = all_rows(rows, b);
    let mut cands = vec![[0.0, 0.0]];
    for r in &cons {
        let n2 = r.a * r.a + r.b * r.b;
        if n2 > 0.0 {
            cands.push([-r.c * r.a / n2, -r.c * r.b / n2]);
        }
    }
    for (i, r1) in cons.iter().enumerate() {
        for r2 in &cons[i + 1..] {
            let det = r1.a * r2.b - r2.a * r1.b;
            if det.abs() > 1e-14 * ((r1.a * r2.b).abs() + (r2.a * r1.b).abs()) {
                cands.push([
                    (r1.b * r2.c - r2.b * r1.c) / det,
                    (r2.a * r1.c - r1.a * r2.c) / det,
                ]);
            }
        }
    }
    let (mut best_strict, mut best_loose, mut scale) = (None::<f64>, None::<f64>, 0.0f64);
    for v in &cands {
        let val = obj[0] * v[0] + obj[1] * v[1];
        if feasible(&cons, *v, LOOSE) {
            best_loose = Some(best_loose.map_or(val, |b| b.max(val)));
            scale = scale.max((obj[0] * v[0]).abs() + (obj[1] * v[1]).abs());
            if feasible(&cons, *v, STRICT) {
                best_strict = Some(best_strict.map_or(val, |b| b.max(val)));
            }
        }
    }
    // Recession cone {d : a·d0 + b·d1 ≤ 0} ∩ box directions; its extreme rays lie on the
    // constraint lines, or the objective itself is in it.
    let mut dirs = vec![obj];
    for r in &cons {
        dirs.push([-r.b, r.a]);
        dirs.push([r.b, -r.a]);
    }
    // d improves the objective by more than obj_tol and leaves every row by at most cons_tol
    // (relative).
    let on = |d: &[f64; 2], obj_tol: f64, cons_tol: f64| {
        let nd = d[0].hypot(d[1]);
        let no = obj[0].hypot(obj[1]);
        nd > 0.0
            && obj[0] * d[0] + obj[1] * d[1] > obj_tol * nd * no
            && cons
                .iter()
                .all(|r| r.a * d[0] + r.b * d[1] <= cons_tol * nd * r.a.hypot(r.b))
    };
    let ray_strict = dirs.iter().any(|d| on(d, LOOSE, STRICT));
    let ray_loose = dirs.iter().any(|d| on(d, STRICT, LOOSE));
    Brute {
        best_strict,
        best_loose,
        ray_strict,
        ray_loose,
        scale,
    }
}

/// Check one solver answer against the brute force; returns the value if optimal.
fn check(
    obj: [f64; 2],
    rows: &[Row],
    b: &Bounds,
    out: LpOutcome,
    bf: &Brute,
) -> Result<Option<f64>, TestCaseError> {
    let cons = all_rows(rows, b);
    let box_ok = (0..2).all(|k| b.lo[k] <= b.hi[k]);
    match out {
        LpOutcome::Infeasible { row } => {
            prop_assert!(
                bf.best_strict.is_none(),
                "solver infeasible (row {row:?}), brute force finds {bf:?}"
            );
            prop_assert_eq!(row.is_none(), !box_ok);
            Ok(None)
        }
        LpOutcome::Unbounded => {
            prop_assert!(bf.best_loose.is_some() && bf.ray_loose, "unbounded? {bf:?}");
            Ok(None)
        }
        LpOutcome::Optimal(s) => {
            prop_assert!(box_ok);
            prop_assert!(
                !(bf.best_strict.is_some() && bf.ray_strict),
                "missed unbounded"
            );
            prop_assert!(point_feasible(&cons, s.v, LOOSE), "infeasible point {s:?}");
            prop_assert_eq!(s.value, obj[0] * s.v[0] + obj[1] * s.v[1]);
            let scale = bf
                .scale
                .max((obj[0] * s.v[0]).abs() + (obj[1] * s.v[1]).abs())
                .max(f64::MIN_POSITIVE);
            let tol = VALUE_TOL * scale;
            if let Some(lo) = bf.best_strict {
                prop_assert!(s.value >= lo - tol, "suboptimal {s:?} vs {bf:?}");
            }
            let hi = bf.best_loose.unwrap_or(f64::NEG_INFINITY);
            prop_assert!(s.value <= hi + tol, "too good {s:?} vs {bf:?}");
            check_active(rows, b, &s)?;
            Ok(Some(s.value))
        }
    }
}

/// Active rows are tight at the optimum, active bounds are hit exactly.
fn check_active(rows: &[Row], b: &Bounds, s: &LpSolution) -> Result<(), TestCaseError> {
    for a in s.active {
        match a {
            Active::None => {}
            Active::Row(k) => {
                let r = rows[usize::from(k)];
                let val = r.a * s.v[0] + r.b * s.v[1] + r.c;
                prop_assert!(
                    val.abs() <= LOOSE * point_scale(&r, s.v),
                    "active row {k} not tight: {val}"
                );
            }
            Active::Bound { var, upper } => {
                let k = usize::from(var);
                let bound = if upper { b.hi[k] } else { b.lo[k] };
                prop_assert_eq!(s.v[k], bound);
            }
        }
    }
    Ok(())
}

#[derive(Debug, Clone)]
struct Case {
    obj: [f64; 2],
    rows: Vec<Row>,
    bounds: Bounds,
    hint: [u16; 2],
}

fn coef() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -10.0f64..10.0,
        2 => (-3i8..=3).prop_map(f64::from),
    ]
}

/// A bound, containing 0 more often than not (`sign` = −1 for lower bounds).
fn bound(sign: f64) -> impl Strategy<Value = Option<f64>> {
    prop_oneof![
        2 => (-5.0f64..5.0).prop_map(Some),
        2 => (0.0f64..5.0).prop_map(move |x| Some(sign * x)),
        1 => (-3i8..=3).prop_map(|k| Some(f64::from(k))),
        2 => Just(None),
    ]
}

/// How a generated row is turned into the final one.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Plain,
    /// Biased to contain the origin (c ≤ 0).
    Feasible,
    /// Positive multiple of an earlier row.
    Duplicate(u8, u8),
    /// Through the common vertex `p`.
    ThroughP,
    /// `0·v0 + 0·v1 + c`.
    Constant,
}

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![
        1 => Just(Kind::Plain),
        8 => Just(Kind::Feasible),
        1 => (any::<u8>(), 1u8..4).prop_map(|(j, s)| Kind::Duplicate(j, s)),
        2 => Just(Kind::ThroughP),
        1 => Just(Kind::Constant),
    ]
}

fn case() -> impl Strategy<Value = Case> {
    (
        (coef(), coef()),
        prop::collection::vec((coef(), coef(), coef(), kind()), 0..=8),
        [bound(-1.0), bound(-1.0), bound(1.0), bound(1.0)],
        (-3.0f64..3.0, -3.0f64..3.0),
        prop_oneof![Just(1.0), Just(1e-7), Just(1e7), Just(1e-30), Just(1e30)],
        prop_oneof![Just(1.0), Just(1e-6), Just(1e6), Just(1e-10), Just(1e10)],
        [
            prop_oneof![Just(u16::MAX), 0u16..12],
            prop_oneof![Just(u16::MAX), 0u16..12],
        ],
    )
        .prop_map(|(obj, specs, bnd, p, row_scale, var_scale, hint)| {
            let mut rows: Vec<Row> = Vec::new();
            for (a, b, c, k) in specs {
                let r = match k {
                    Kind::Plain => Row::new(a, b, c),
                    Kind::Feasible => Row::new(a, b, -c.abs()),
                    Kind::Duplicate(j, s) if !rows.is_empty() => {
                        let r: Row = rows[usize::from(j) % rows.len()];
                        let s = f64::from(s);
                        Row::new(r.a * s, r.b * s, r.c * s)
                    }
                    Kind::Duplicate(..) => Row::new(a, b, c),
                    Kind::ThroughP => Row::new(a, b, -(a * p.0 + b * p.1)),
                    Kind::Constant => Row::new(0.0, 0.0, c),
                };
                rows.push(r);
            }
            // Variables scaled by var_scale (v' = σ v: a' = a/σ), rows by row_scale.
            for r in &mut rows {
                r.a = r.a / var_scale * row_scale;
                r.b = r.b / var_scale * row_scale;
                r.c *= row_scale;
            }
            let lo = |x: Option<f64>| x.map_or(f64::NEG_INFINITY, |x| x * var_scale);
            let hi = |x: Option<f64>| x.map_or(f64::INFINITY, |x| x * var_scale);
            let mut bounds = Bounds {
                lo: [lo(bnd[0]), lo(bnd[1])],
                hi: [hi(bnd[2]), hi(bnd[3])],
            };
            // Mostly a valid box; sometimes an empty one.
            for k in 0..2 {
                if bounds.lo[k] > bounds.hi[k] && (bnd[0].unwrap_or(0.0) * 7.0) as i64 % 5 != 0 {
                    std::mem::swap(&mut bounds.lo[k], &mut bounds.hi[k]);
                }
            }
            Case {
                obj: [obj.0, obj.1],
                rows,
                bounds,
                hint,
            }
        })
}

fn run(c: &Case, minimize_it: bool) -> Result<(), TestCaseError> {
    let solve = |hint: [u16; 2]| {
        if minimize_it {
            minimize(c.obj, &c.rows, &c.bounds, hint)
        } else {
            maximize(c.obj, &c.rows, &c.bounds, hint)
        }
    };
    let obj = if minimize_it {
        [-c.obj[0], -c.obj[1]]
    } else {
        c.obj
    };
    let bf = brute(obj, &c.rows, &c.bounds);
    let negate = |o: LpOutcome| match o {
        LpOutcome::Optimal(mut s) => {
            s.value = -s.value;
            LpOutcome::Optimal(s)
        }
        o => o,
    };
    let cold = solve([u16::MAX; 2]);
    prop_assert_eq!(cold, solve([u16::MAX; 2]), "not deterministic");
    let cold_n = if minimize_it { negate(cold) } else { cold };
    let v_cold = check(obj, &c.rows, &c.bounds, cold_n, &bf)?;
    if std::env::var_os("LP2D_STATS").is_some() {
        let k = match cold {
            LpOutcome::Optimal(_) => "optimal",
            LpOutcome::Infeasible { .. } => "infeasible",
            LpOutcome::Unbounded => "unbounded",
        };
        std::println!("STAT {k}");
    }

    // Random hint and the true active rows: same verdict and value.
    let mut hints = vec![c.hint];
    if let LpOutcome::Optimal(s) = cold {
        hints.push(s.warm_start());
        hints.push([s.warm_start()[1], s.warm_start()[0]]);
    }
    for h in hints {
        let warm = solve(h);
        let warm_n = if minimize_it { negate(warm) } else { warm };
        let v_warm = check(obj, &c.rows, &c.bounds, warm_n, &bf)?;
        prop_assert_eq!(
            core::mem::discriminant(&warm),
            core::mem::discriminant(&cold),
            "hint {:?} changed the verdict: {:?} vs {:?}",
            h,
            warm,
            cold
        );
        if let (Some(a), Some(b)) = (v_cold, v_warm) {
            let scale = bf.scale.max(a.abs()).max(f64::MIN_POSITIVE);
            prop_assert!((a - b).abs() <= VALUE_TOL * scale, "hint {h:?}: {a} vs {b}");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn maximize_matches_brute_force(c in case()) {
        run(&c, false)?;
    }

    #[test]
    fn minimize_matches_brute_force(c in case()) {
        run(&c, true)?;
    }

    /// Rows split over two slices at any point are the same LP, processed in the same order:
    /// the outcome (point, value, active rows by their index in the whole) is bit-identical.
    #[test]
    fn two_slices_are_one_lp(c in case()) {
        for split in 0..=c.rows.len() {
            let (first, second) = c.rows.split_at(split);
            let whole = maximize(c.obj, &c.rows, &c.bounds, c.hint);
            let parts = maximize_parts(c.obj, [first, second], &c.bounds, c.hint);
            prop_assert_eq!(whole, parts, "maximize, split at {}", split);
            let whole = minimize(c.obj, &c.rows, &c.bounds, c.hint);
            let parts = minimize_parts(c.obj, [first, second], &c.bounds, c.hint);
            prop_assert_eq!(whole, parts, "minimize, split at {}", split);
        }
    }
}

/// The TOPP-RA stage LP in the variables (x, y), y = x + 2Δu (thesis §3.4, Eq. (3.7)): box
/// x ∈ [0, x_max], y ∈ [K_lo, K_hi], rows from |τ| ≤ τ_max of a 1-DOF pendulum-like joint.
#[test]
fn topp_stage_lp() {
    let delta = 0.01;
    let (x_max, k_lo, k_hi) = (50.0, 2.0, 8.0);
    // τ = m u + d x + g with m = 2, d = 0.5, g = 3; |τ| ≤ 10; u = (y − x)/(2Δ).
    let (m, d, g, tau) = (2.0, 0.5, 3.0, 10.0);
    let s = 1.0 / (2.0 * delta);
    // m (y − x) s + d x + g − τ ≤ 0  and  −m (y − x) s − d x − g − τ ≤ 0
    let rows = [
        Row::new(d - m * s, m * s, g - tau),
        Row::new(m * s - d, -m * s, -g - tau),
    ];
    let b = Bounds {
        lo: [0.0, k_lo],
        hi: [x_max, k_hi],
    };
    let hi = maximize([1.0, 0.0], &rows, &b, [u16::MAX; 2])
        .optimal()
        .unwrap();
    let lo = minimize([1.0, 0.0], &rows, &b, [u16::MAX; 2])
        .optimal()
        .unwrap();
    // Largest x: y = K_hi and the braking row (lower torque bound) tight:
    // −(m s − d) x + m s y = ... ⇒ (m s − d) x = m s K_hi + g + τ
    let x_hi = (m * s * k_hi + g + tau) / (m * s - d);
    assert!((hi.v[0] - x_hi).abs() < 1e-12 * x_hi, "{hi:?}");
    assert_eq!(
        hi.active,
        [
            Active::Row(1),
            Active::Bound {
                var: 1,
                upper: true
            }
        ]
    );
    // Smallest x: y = K_lo with the accelerating row tight: (m s − d) x = m s K_lo + g − τ
    let x_lo = (m * s * k_lo + g - tau) / (m * s - d);
    assert!((lo.v[0] - x_lo).abs() < 1e-12 * x_lo, "{lo:?}");
    assert_eq!(lo.value, lo.v[0]);
    // Warm-started with the active rows, the same answers.
    let hi2 = maximize([1.0, 0.0], &rows, &b, hi.warm_start())
        .optimal()
        .unwrap();
    assert_eq!(hi2.v, hi.v);
    // An unreachable K_{i+1} makes the stage infeasible.
    let b_far = Bounds {
        lo: [0.0, 1e4],
        hi: [x_max, 2e4],
    };
    assert!(matches!(
        maximize([1.0, 0.0], &rows, &b_far, [u16::MAX; 2]),
        LpOutcome::Infeasible { row: Some(_) }
    ));
}

const NONE: [u16; 2] = [u16::MAX; 2];

/// Hand-written edge cases with their expected answers.
#[test]
fn edge_cases() {
    // Empty box ⇒ Infeasible { row: None }.
    let b = Bounds {
        lo: [1.0, 0.0],
        hi: [0.0, 1.0],
    };
    assert_eq!(
        maximize([1.0, 0.0], &[], &b, NONE),
        LpOutcome::Infeasible { row: None }
    );
    // 0·v + 1 ≤ 0 is infeasible, 0·v − 1 ≤ 0 is not.
    let unit = Bounds {
        lo: [0.0; 2],
        hi: [1.0; 2],
    };
    let rows = [Row::new(0.0, 0.0, -1.0), Row::new(0.0, 0.0, 1.0)];
    assert_eq!(
        maximize([1.0, 1.0], &rows, &unit, NONE),
        LpOutcome::Infeasible { row: Some(1) }
    );
    // max v0 over v0 ∈ [0, ∞), v1 ∈ (−∞, 0], v0 + v1 ≤ 0: unbounded along (1, −1).
    let b = Bounds {
        lo: [0.0, f64::NEG_INFINITY],
        hi: [f64::INFINITY, 0.0],
    };
    let rows = [Row::new(2.0, 2.0, 0.0)];
    assert_eq!(maximize([1.0, 0.0], &rows, &b, NONE), LpOutcome::Unbounded);
    // ... and adding v0 + v1 ≥ 2.47 (parallel, checked at the far vertex's anchor) empties it.
    let rows = [Row::new(2.0, 2.0, 0.0), Row::new(-2.0, -2.0, 4.94)];
    assert_eq!(
        maximize([1.0, 0.0], &rows, &b, NONE),
        LpOutcome::Infeasible { row: Some(1) }
    );
    // Zero objective component with a free variable: max v0 s.t. v0 ≤ 5 has v1 = 0 (the
    // deterministic pick closest to 0), value 5.
    let s = maximize([1.0, 0.0], &[Row::new(1.0, 0.0, -5.0)], &Bounds::FREE, NONE)
        .optimal()
        .unwrap();
    assert_eq!((s.v, s.value), ([5.0, 0.0], 5.0));
    // Objective parallel to a row: max v0 + v1 s.t. v0 + v1 ≤ 1, free box: bounded, value 1,
    // point (0, 1) (line parameter v0 picked at 0).
    let s = maximize([1.0, 1.0], &[Row::new(1.0, 1.0, -1.0)], &Bounds::FREE, NONE)
        .optimal()
        .unwrap();
    assert_eq!((s.v, s.value), ([0.0, 1.0], 1.0));
    // Three rows through (1, 1) (degenerate vertex) in the box [0, 2]²: v1 ≤ 1, v0 + v1 ≤ 2,
    // v0 ≤ 1; max v0 + 2 v1 is at (1, 1), value 3.
    let b2 = Bounds {
        lo: [0.0; 2],
        hi: [2.0; 2],
    };
    let rows = [
        Row::new(0.0, 1.0, -1.0),
        Row::new(1.0, 1.0, -2.0),
        Row::new(1.0, 0.0, -1.0),
    ];
    let s = maximize([1.0, 2.0], &rows, &b2, NONE).optimal().unwrap();
    assert_eq!(s.v, [1.0, 1.0]);
    assert_eq!(s.value, 3.0);
    // Warm hints out of range or repeated are ignored.
    let s2 = maximize([1.0, 2.0], &rows, &b2, [7, 7]).optimal().unwrap();
    assert_eq!(s2.value, 3.0);
}
