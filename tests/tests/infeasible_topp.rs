//! Infeasible and malformed TOPP-RA instances: each is detected and reported with the step and
//! gridpoint where it fails, never a panic. Feasible counterparts check the same instance is
//! solved when the defect is removed, so the detection is not vacuous.

use toptrack_core::topp::{
    self, Buffer, Gridpoint, Instance, Interval, RowBounds, Scheme, ToppError,
};

const R: usize = 2;

/// A straight two-joint path p(s) = (s, −2s) on N stages, acceleration limits ±`a`, velocity
/// bound x ≤ `x_max` everywhere.
fn line(n: usize, a: f64, x_max: f64) -> (Vec<Gridpoint<R>>, RowBounds<R>) {
    let grid = (0..=n)
        .map(|i| Gridpoint {
            s: i as f64 / n as f64,
            a: [1.0, -2.0],
            b: [0.0, 0.0],
            c: [0.0, 0.0],
            x_max,
            w: [0.0, 0.0],
        })
        .collect();
    (
        grid,
        RowBounds {
            lo: [-a, -a],
            hi: [a, a],
        },
    )
}

fn solve(
    grid: &[Gridpoint<R>],
    bounds: &RowBounds<R>,
    start: f64,
    end: f64,
) -> Result<(), ToppError> {
    let n = grid.len() - 1;
    let (mut k, mut x, mut u) = (vec![Interval::ZERO; n + 1], vec![0.0; n + 1], vec![0.0; n]);
    let inst = Instance {
        grid,
        bounds,
        scheme: Scheme::Collocation,
        interior: None,
        general: None,
    };
    topp::solve(
        &inst,
        Interval::point(start),
        Interval::point(end),
        &mut k,
        &mut x,
        &mut u,
    )?;
    let s: Vec<f64> = grid.iter().map(|g| g.s).collect();
    topp::profile::duration(&s, &x).map(|_| ())
}

#[test]
fn feasible_line_solves_with_bang_bang_profile() {
    let (grid, bounds) = line(100, 1.0, 0.25);
    assert_eq!(solve(&grid, &bounds, 0.0, 0.0), Ok(()));
}

#[test]
fn start_velocity_above_k0_is_reported() {
    let (grid, bounds) = line(100, 1.0, 0.25);
    // x_0 = 0.3 > x_max = 0.25 ⇒ outside K_0.
    match solve(&grid, &bounds, 0.3, 0.0) {
        Err(ToppError::StartNotControllable { x0, k0_hi, .. }) => {
            assert!((x0 - 0.3).abs() < 1e-12);
            assert!(k0_hi <= 0.25 + 1e-12);
        }
        other => panic!("expected StartNotControllable, got {other:?}"),
    }
}

#[test]
fn end_velocity_above_velocity_limit_empties_k_n() {
    let (grid, bounds) = line(100, 1.0, 0.25);
    assert_eq!(
        solve(&grid, &bounds, 0.0, 0.6),
        Err(ToppError::ControllableSetEmpty { gridpoint: 100 })
    );
}

#[test]
fn zero_width_acceleration_limits_cannot_move() {
    let (grid, bounds) = line(50, 0.0, 0.25);
    assert_eq!(
        solve(&grid, &bounds, 0.0, 0.0),
        Err(ToppError::ZeroVelocityStage { stage: 0 })
    );
}

#[test]
fn zero_width_velocity_limits_cannot_move() {
    let (grid, bounds) = line(50, 1.0, 0.0);
    assert_eq!(
        solve(&grid, &bounds, 0.0, 0.0),
        Err(ToppError::ZeroVelocityStage { stage: 0 })
    );
}

#[test]
fn constraint_violated_at_one_gridpoint_names_it() {
    for scheme in [Scheme::Collocation, Scheme::Interpolation] {
        let (mut grid, bounds) = line(60, 1.0, 0.25);
        // Row 1 at gridpoint 37 demands usage 5 > limit 1 whatever (u, x).
        grid[37].a[1] = 0.0;
        grid[37].c[1] = 5.0;
        let n = grid.len() - 1;
        let inst = Instance {
            grid: &grid,
            bounds: &bounds,
            scheme,
            interior: None,
            general: None,
        };
        let mut k = vec![Interval::ZERO; n + 1];
        let got = topp::controllable_sets(&inst, Interval::point(0.0), &mut k);
        // The backward pass meets gridpoint 37 first in stage 37 (both schemes).
        assert_eq!(
            got,
            Err(ToppError::ControllableSetEmpty { gridpoint: 37 }),
            "{scheme:?}"
        );
        let mut l = vec![Interval::ZERO; n + 1];
        let got = topp::reachable_sets(&inst, Interval::point(0.0), &mut l);
        // Forward: collocation sees gridpoint 37 in stage 37 (arriving at 38), interpolation
        // already in stage 36 (arriving at 37).
        let expected = match scheme {
            Scheme::Collocation => 38,
            Scheme::Interpolation => 37,
        };
        assert_eq!(
            got,
            Err(ToppError::ReachableSetEmpty {
                gridpoint: expected
            }),
            "{scheme:?}"
        );
    }
}

#[test]
fn malformed_instances_are_rejected() {
    let (grid, bounds) = line(10, 1.0, 0.25);
    let mut bad = grid.clone();
    bad[4].b[0] = f64::NAN;
    assert_eq!(
        solve(&bad, &bounds, 0.0, 0.0),
        Err(ToppError::NonFinite { gridpoint: 4 })
    );
    let mut bad = grid.clone();
    bad[6].s = bad[5].s;
    assert_eq!(
        solve(&bad, &bounds, 0.0, 0.0),
        Err(ToppError::GridNotIncreasing { gridpoint: 6 })
    );
    let bad_bounds = RowBounds {
        lo: [1.0, -1.0],
        hi: [-1.0, 1.0],
    };
    assert_eq!(
        solve(&grid, &bad_bounds, 0.0, 0.0),
        Err(ToppError::InvalidBounds { row: 0 })
    );
    assert_eq!(
        solve(&grid[..1], &bounds, 0.0, 0.0),
        Err(ToppError::GridTooShort { gridpoints: 1 })
    );
    let inst = Instance {
        grid: &grid,
        bounds: &bounds,
        scheme: Scheme::Collocation,
        interior: None,
        general: None,
    };
    let mut k = vec![Interval::ZERO; 5];
    assert_eq!(
        topp::controllable_sets(&inst, Interval::point(0.0), &mut k),
        Err(ToppError::BufferLength {
            buffer: Buffer::ControllableSets,
            expected: 11,
            given: 5
        })
    );
    let mut k = vec![Interval::ZERO; 11];
    assert_eq!(
        topp::controllable_sets(&inst, Interval::new(1.0, 0.0), &mut k),
        Err(ToppError::InvalidTerminalSet)
    );
}

/// The greedy profile lies in both the controllable and the reachable sets, and the reachable
/// sets of a bang-bang problem end where the controllable sets begin.
#[test]
fn profile_lies_in_controllable_and_reachable_sets() {
    let (grid, bounds) = line(200, 1.0, 0.25);
    let n = grid.len() - 1;
    let inst = Instance {
        grid: &grid,
        bounds: &bounds,
        scheme: Scheme::Collocation,
        interior: None,
        general: None,
    };
    let (mut k, mut l) = (vec![Interval::ZERO; n + 1], vec![Interval::ZERO; n + 1]);
    let (mut x, mut u) = (vec![0.0; n + 1], vec![0.0; n]);
    topp::solve(
        &inst,
        Interval::point(0.0),
        Interval::point(0.0),
        &mut k,
        &mut x,
        &mut u,
    )
    .unwrap();
    topp::reachable_sets(&inst, Interval::point(0.0), &mut l).unwrap();
    for i in 0..=n {
        assert!(
            k[i].contains(x[i]),
            "x_{i} = {} not in K_{i} = {:?}",
            x[i],
            k[i]
        );
        assert!(
            l[i].contains(x[i]),
            "x_{i} = {} not in L_{i} = {:?}",
            x[i],
            l[i]
        );
    }
    // Bang-bang on joint 1 (|a| = 2 per unit u): accelerate at u = 0.5 until x = 0.25, cruise,
    // brake. x_i = 2 s_i u = s_i while below the velocity bound (s_10 = 0.05).
    assert!((x[10] - 0.05).abs() < 1e-12, "x_10 = {}", x[10]);
    assert!((x[100] - 0.25).abs() < 1e-12, "x_100 = {}", x[100]);
    assert!((x[190] - 0.05).abs() < 1e-12, "x_190 = {}", x[190]);
}
