//! The closed loop of thesis §6.4 (`toptrack simulate --scenario thesis-ch6`): Table 6.1 and the
//! robustness claims of issue 4, and the accuracy of the simulated plant.

use toptrack_core::dynamics::Robot;
use toptrack_core::path::Path;
use toptrack_core::tracking::NominalProfile;
use toptrack_tests::rng::{Draw, SplitMix64};
use toptrack_tests::tolerances::{
    BASELINE_MIN_ERROR_RAD, CLOSED_LOOP_SUBSTEP_ERROR_ABS, COVERED_PAYLOAD_DURATION_REL,
    PLANT_SUBSTEP_Q_ABS, TOPT_DURATION_REL, TOPT_MAX_ERROR_RAD, TOPT_PAYLOAD_RADIUS,
    TOPT_ROBUST_ERROR_GROWTH, TOPT_THESIS_DURATION_S, TOPT_UNMODELLED_PAYLOAD_MAX_ERROR_RAD,
};
use toptrack_tools::coverage::CoverageInputs;
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::simulate::{
    Controller, Plant, SimConfig, SimOutcome, THESIS_GRAVITY, TICK_S, simulate,
};

fn thesis() -> SimOutcome {
    simulate(&SimConfig::thesis_ch6()).unwrap_or_else(|e| panic!("{e:#}"))
}

#[test]
fn scenario_runs_to_completion_for_all_three_controllers() {
    let out = thesis();
    let r = &out.report;
    assert!(
        (r.topp_duration_s - 1.016).abs() < 1e-3,
        "{}",
        r.topp_duration_s
    );
    for key in ["topt", "os", "tt"] {
        let c = r
            .controllers
            .get(key)
            .unwrap_or_else(|| panic!("no {key} in the report"));
        assert!(c.done, "{key} did not finish: {c:?}");
        assert!(
            c.duration_s < 1.1 * r.topp_duration_s + TICK_S,
            "{key}: {c:?}"
        );
        assert!(
            c.duration_s >= r.topp_duration_s - TICK_S,
            "{key} beat TOPP: {c:?}"
        );
        assert!(c.final_error_rad < 0.01, "{key} did not converge: {c:?}");
    }
}

#[test]
fn baselines_saturate_and_lose_the_path() {
    let out = thesis();
    for key in ["os", "tt"] {
        let c = &out.report.controllers[key];
        assert!(c.max_error_rad >= BASELINE_MIN_ERROR_RAD, "{key}: {c:?}");
        assert!(c.clamped_ticks > 0, "{key}: {c:?}");
    }
}

#[test]
fn topt_reproduces_table_6_1() {
    let out = thesis();
    let c = &out.report.controllers["topt"];
    assert!(c.max_error_rad <= TOPT_MAX_ERROR_RAD, "{c:?}");
    let rel = (c.duration_s - TOPT_THESIS_DURATION_S).abs() / TOPT_THESIS_DURATION_S;
    assert!(rel <= TOPT_DURATION_REL, "{c:?}");
    assert_eq!(c.clamped_ticks, 0, "{c:?}");
}

/// TOPT from 20 seeded random initial errors of norm ≤ 0.1 rad (random directions), with a
/// random plant payload in `[0, payload_max_kg]` the controller does not know, under
/// perturbation radius `radius`: it must finish without a torque clamp and its error must stay
/// within [`TOPT_ROBUST_ERROR_GROWTH`] × the initial error norm — or, with a payload, × the sum
/// of that and the error the payload causes by itself from a zero initial error (a PD
/// computed-torque law leaves an error under an unmodeled load until the observer has it:
/// ≈ 0.02 rad at 1 kg, from the light wrist joints; the error dynamics are linear while the
/// torques hold, so the two add at most).
fn check_robust(seed: u64, radius: f64, payload_max_kg: f64) {
    check_robust_with(seed, payload_max_kg, |cfg| cfg.radius = radius);
}

/// [`check_robust`] with the robust sets `cover` sets up.
fn check_robust_with(seed: u64, payload_max_kg: f64, cover: impl Fn(&mut SimConfig)) {
    let mut rng = SplitMix64::new(seed);
    for case in 0..20 {
        let mut e: Vec<f64> = (0..6).map(|_| rng.range(-1.0, 1.0)).collect();
        let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt();
        let target = rng.range(0.0, 0.1);
        e.iter_mut().for_each(|v| *v *= target / norm);
        let mut cfg = SimConfig::thesis_ch6();
        cfg.controllers = vec![Controller::Topt];
        cfg.initial_error = e.clone();
        cover(&mut cfg);
        cfg.plant_payload_kg = rng.range(0.0, payload_max_kg);
        let out = simulate(&cfg).unwrap_or_else(|err| panic!("case {case}: {err:#}"));
        let c = &out.report.controllers["topt"];
        let payload_error = if cfg.plant_payload_kg > 0.0 {
            let mut alone = cfg.clone();
            alone.initial_error = vec![0.0; 6];
            let out = simulate(&alone).unwrap_or_else(|err| panic!("case {case}: {err:#}"));
            out.report.controllers["topt"].max_error_rad
        } else {
            0.0
        };
        let tag = format!(
            "R = {} / {:?}, case {case} (‖e₀‖ = {target}, {} kg)",
            cfg.radius, cfg.coverage, cfg.plant_payload_kg
        );
        assert!(c.done, "{tag}: {c:?}");
        assert_eq!(c.clamped_ticks, 0, "{tag}: {c:?}");
        let bound = TOPT_ROBUST_ERROR_GROWTH * (target + payload_error).max(1e-3);
        assert!(
            c.max_error_rad <= bound,
            "{tag}: payload alone {payload_error}: {c:?}"
        );
    }
}

/// The thesis setting, R = 0.5: robust to initial errors of norm ≤ 0.1 rad.
#[test]
fn topt_is_robust_to_random_initial_errors() {
    check_robust(0x70_97_c6, 0.5, 0.0);
}

/// An unknown payload up to 1 kg at the flange perturbs the torque coefficients by more than
/// R = 0.5 covers (its gravity torque alone is ≈ 7 N·m on joint 2): R = 8 restores the
/// guarantee, at 7.5 % more time.
#[test]
fn topt_is_robust_to_payloads_up_to_1_kg_with_a_larger_radius() {
    check_robust(0x70_97_c7, TOPT_PAYLOAD_RADIUS, 1.0);
}

/// R from what the user knows (issue 17 item 3): robust sets derived for an unknown payload up
/// to 1 kg on top of the thesis's R = 0.5 (`--payload-kg 1`) hold the guarantee for any payload
/// in [0, 1] kg and the random initial errors, like R = 8 chosen by hand.
#[test]
fn a_radius_derived_for_a_payload_covers_every_payload_up_to_it() {
    check_robust_with(0x70_97_c8, 1.0, |cfg| {
        cfg.coverage = Some(CoverageInputs {
            error_radius_rad: 0.0,
            payload_kg: 1.0,
            base_radius: cfg.radius,
        });
    });
}

/// The figures for a payload the plan covers: 0.5 kg and 1 kg unmodelled on the plant,
/// robust sets derived for it on top of the thesis's R = 0.5 (`--payload-kg M` with the
/// defaults), the thesis's and 20 seeded initial errors of norm ≤ 0.1 rad: the payload adds no
/// torque clamp to the run without it, its error never exceeds the initial error norm by more
/// than 5 % (a payload the observer has not yet estimated adds its own error: allowed as in
/// [`check_robust`]), and the duration stays within [`COVERED_PAYLOAD_DURATION_REL`].
///
/// Some initial errors cannot be corrected within the torque limits even at rest (the PD term
/// `M K_p e₀` of the first tick alone exceeds a joint's limit: measured 2 of these 21, one of
/// them 1 tick at 1.037 × the limit with or without payload, for R up to 2): those ticks are the
/// initial error's, not the payload's, and at most 2 of the 21 cases may have them.
#[test]
fn a_covered_payload_never_clamps_and_costs_the_stated_duration() {
    let thesis_error = SimConfig::thesis_ch6().initial_error;
    let run = |cfg: &SimConfig| {
        let out = simulate(cfg).unwrap_or_else(|err| panic!("{err:#}"));
        (
            out.report.topp_duration_s,
            out.report.controllers["topt"].clone(),
        )
    };
    for (kg, duration_rel) in COVERED_PAYLOAD_DURATION_REL {
        let mut cfg = SimConfig::thesis_ch6();
        cfg.controllers = vec![Controller::Topt];
        cfg.plant_payload_kg = kg;
        cfg.coverage = Some(CoverageInputs {
            error_radius_rad: 0.0,
            payload_kg: kg,
            base_radius: cfg.radius,
        });
        let mut alone = cfg.clone();
        alone.initial_error = vec![0.0; 6];
        let payload_error = run(&alone).1.max_error_rad;
        let mut rng = SplitMix64::new(0x70_97_c9);
        let (mut worst, mut start_limited) = (0.0f64, 0);
        for case in 0..=20 {
            let e: Vec<f64> = if case == 0 {
                thesis_error.clone()
            } else {
                let v: Vec<f64> = (0..6).map(|_| rng.range(-1.0, 1.0)).collect();
                let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                let target = rng.range(0.0, 0.1);
                v.iter().map(|x| x * target / n).collect()
            };
            let norm = e.iter().map(|x| x * x).sum::<f64>().sqrt();
            cfg.initial_error = e;
            let (topp, c) = run(&cfg);
            let mut without = SimConfig::thesis_ch6();
            without.controllers = vec![Controller::Topt];
            without.initial_error = cfg.initial_error.clone();
            let reference = run(&without).1;
            let tag = format!(
                "{kg} kg, case {case} (e₀ = {:?}, ‖e₀‖ = {norm:.4})",
                cfg.initial_error
            );
            assert!(c.done, "{tag}: {c:?}");
            assert!(
                c.clamped_ticks <= reference.clamped_ticks,
                "{tag}: the payload adds clamps: {c:?} against {reference:?}"
            );
            start_limited += usize::from(reference.clamped_ticks > 0);
            let bound = TOPT_ROBUST_ERROR_GROWTH * (norm + payload_error);
            assert!(
                c.max_error_rad <= bound,
                "{tag}: payload alone {payload_error}: {c:?}"
            );
            assert!(
                c.duration_s <= duration_rel * topp,
                "{tag}: {c:?} against {topp} s"
            );
            worst = worst.max(c.duration_s / topp);
        }
        println!(
            "{kg} kg covered: duration at most {worst:.4} × the optimum; {start_limited} of 21 \
             initial errors clamp at the start without the payload too"
        );
        assert!(start_limited <= 2, "{kg} kg: {start_limited} cases");
    }
}

/// What any law that keeps the torque limits must pay for a payload, known or not: the
/// time-optimal duration of the thesis path with the payload *in the model* is 2.5 % (0.5 kg)
/// and 5.0 % (1 kg) above the optimum without it (measured 1.0435 / 1.0684 s against
/// 1.0179 s), so the "≤ 1.03 × the nominal optimum" cannot hold at 1 kg; a robust
/// plan for an unknown payload in [0, M] is slower still ([`COVERED_PAYLOAD_DURATION_REL`]).
#[test]
fn a_known_payload_already_costs_time_at_the_optimum() {
    let chain = toptrack_tools::urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let robot: Robot<6> = chain.robot([0.0, 0.0, -THESIS_GRAVITY]).unwrap();
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    let opts = toptrack_tools::plan::PlanOptions::thesis();
    let names = toptrack_tools::trajectory::default_joint_names(6);
    let optimum = |r: &Robot<6>| {
        toptrack_tools::plan::plan_robot::<6, 6>(r, "denso", &names, &path, &opts)
            .unwrap_or_else(|e| panic!("{e:#}"))
            .solution
            .duration
    };
    let t0 = optimum(&robot);
    for (kg, at_least) in [(0.5, 1.02), (1.0, 1.045)] {
        let loaded = toptrack_tools::coverage::with_payload(&robot, kg).unwrap();
        let t = optimum(&loaded);
        println!(
            "{kg} kg in the model: {t:.4} s against {t0:.4} s ({:.4})",
            t / t0
        );
        assert!(t >= at_least * t0, "{kg} kg: {t} against {t0}");
    }
}

/// Where R = 0.5 stops holding: a 1 kg payload makes TOPT clamp torques (so the checks above
/// are not vacuous).
#[test]
fn thesis_radius_does_not_cover_a_1_kg_payload() {
    let mut cfg = SimConfig::thesis_ch6();
    cfg.controllers = vec![Controller::Topt];
    cfg.plant_payload_kg = 1.0;
    let out = simulate(&cfg).unwrap_or_else(|err| panic!("{err:#}"));
    assert!(out.report.controllers["topt"].clamped_ticks > 0);
}

/// Under R = 0.5 an unmodelled payload makes the torque and set intervals miss each other for
/// hundreds of ticks; the fallback must not run away (issue 17: with the thesis's fallback the
/// error reached 1.27 rad at 0.5 kg and 2.20 rad at 1 kg) and the run must still end.
#[test]
fn an_unmodelled_payload_under_the_thesis_radius_does_not_run_away() {
    for (kg, bound) in TOPT_UNMODELLED_PAYLOAD_MAX_ERROR_RAD {
        let mut cfg = SimConfig::thesis_ch6();
        cfg.controllers = vec![Controller::Topt];
        cfg.plant_payload_kg = kg;
        // The law alone: supervision would stop a runaway before the bound.
        cfg.supervision = None;
        let out = simulate(&cfg).unwrap_or_else(|err| panic!("{kg} kg: {err:#}"));
        let c = &out.report.controllers["topt"];
        println!("{kg} kg: {c:?}");
        assert!(c.done && c.infeasible_ticks > 0, "{kg} kg: {c:?}");
        assert!(c.max_error_rad <= bound, "{kg} kg: {c:?}");
    }
}

/// Supervision (issue 17 item 4) with its defaults on the thesis scenario: TOPT keeps the path
/// with an unmodelled 1 kg (0.78 rad, under the 1 rad window) and is stopped with 5 kg (the
/// error passes 1 rad 0.2 s in); a tighter window and a fallback limit of one tick trip where
/// they must; a start 1 rad/joint away is refused as bad input naming joint and error.
#[test]
fn supervision_stops_a_lost_path_and_refuses_a_start_away_from_it() {
    let topt = |cfg: &SimConfig| {
        let out = simulate(cfg).unwrap_or_else(|err| panic!("{err:#}"));
        out.report.controllers["topt"].clone()
    };
    let mut cfg = SimConfig::thesis_ch6();
    cfg.controllers = vec![Controller::Topt];
    cfg.plant_payload_kg = 1.0;
    let kept = topt(&cfg);
    assert!(kept.done && !kept.stopped, "{kept:?}");
    cfg.plant_payload_kg = 5.0;
    let lost = topt(&cfg);
    println!("1 kg {kept:?}\n5 kg {lost:?}");
    assert!(!lost.done && lost.stopped, "{lost:?}");
    assert_eq!(lost.stop_kind, Some("following_error"), "{lost:?}");
    assert!(
        lost.stop_reason
            .as_deref()
            .unwrap()
            .contains("window 1 rad")
    );
    assert!(lost.duration_s < 0.5, "stopped early: {lost:?}");

    cfg.plant_payload_kg = 0.5;
    let mut sup = cfg.supervision.unwrap();
    sup.max_fallback_ticks = 1;
    cfg.supervision = Some(sup);
    let c = topt(&cfg);
    assert_eq!(c.stop_kind, Some("fallback_run"), "{c:?}");
    assert!(!c.safe_state, "the stop holds the arm on the path: {c:?}");

    // The thesis's initial error (norm 0.1) is 0.1 above a 0.05 window at the first tick.
    cfg.plant_payload_kg = 0.0;
    cfg.supervision = Some(toptrack_tools::simulate::Supervision {
        following_error_rad: Some(0.05),
        ..Default::default()
    });
    let c = topt(&cfg);
    assert!(c.stopped && c.duration_s < 0.2, "{c:?}");

    cfg.supervision = Some(Default::default());
    cfg.initial_error = vec![1.0; 6];
    let err = simulate(&cfg).unwrap_err();
    assert_eq!(toptrack_tools::input::exit_code(&err), 2, "{err:#}");
    let msg = format!("{err:#}");
    assert!(
        msg.contains("2.4495 rad from the path's start")
            && msg.contains("joint 0 is 1.0000 rad off"),
        "{msg}"
    );
}

/// The disturbance observer (issue 17 item 2): with the exact model it changes nothing that
/// Table 6.1 measures (`--observer off` is the thesis's law), and under sets that cover an
/// unmodelled 1 kg payload (R = 8) it removes most of the steady error the payload leaves
/// (measured: final error 0.076 rad off, 0.015 rad on) and most of the fallback ticks.
#[test]
fn the_observer_keeps_table_6_1_and_removes_the_steady_error_of_a_payload() {
    let mut cfg = SimConfig::thesis_ch6();
    cfg.controllers = vec![Controller::Topt];
    let run = |cfg: &SimConfig| {
        let out = simulate(cfg).unwrap_or_else(|err| panic!("{err:#}"));
        out.report.controllers["topt"].clone()
    };
    for gain in [Some(toptrack_core::tracking::DEFAULT_OBSERVER_GAIN), None] {
        cfg.observer_gain = gain;
        let c = run(&cfg);
        assert!(c.max_error_rad <= TOPT_MAX_ERROR_RAD, "{gain:?}: {c:?}");
        let rel = (c.duration_s - TOPT_THESIS_DURATION_S).abs() / TOPT_THESIS_DURATION_S;
        assert!(
            rel <= TOPT_DURATION_REL && c.clamped_ticks == 0,
            "{gain:?}: {c:?}"
        );
    }
    cfg.radius = TOPT_PAYLOAD_RADIUS;
    cfg.plant_payload_kg = 1.0;
    cfg.observer_gain = None;
    let off = run(&cfg);
    cfg.observer_gain = Some(toptrack_core::tracking::DEFAULT_OBSERVER_GAIN);
    let on = run(&cfg);
    println!("1 kg, R = 8: observer off {off:?}\n             on  {on:?}");
    assert!(
        on.clamped_ticks == 0 && off.clamped_ticks == 0,
        "{on:?} {off:?}"
    );
    assert!(
        on.final_error_rad < 0.5 * off.final_error_rad,
        "{on:?} {off:?}"
    );
    assert!(on.infeasible_ticks < off.infeasible_ticks, "{on:?} {off:?}");
}

/// RK4 with 10 sub-steps per tick against 100, on the scenario's motion: the feed-forward
/// torques of the nominal trajectory, held over each 1 ms tick, from the path start. Compared
/// per tick (both from the same state): the open loop is unstable, so a global comparison would
/// measure its divergence, not the integrator.
#[test]
fn plant_integration_with_10_substeps_matches_100() {
    let out = thesis();
    let cfg = SimConfig::thesis_ch6();
    let chain = toptrack_tools::urdf::load_file(&cfg.robot).unwrap_or_else(|e| panic!("{e}"));
    let robot: Robot<6> = chain
        .robot([0.0, 0.0, -THESIS_GRAVITY])
        .unwrap_or_else(|e| panic!("{e}"));
    let path = PathFile::load(&cfg.path)
        .and_then(|p| p.spline::<6>())
        .unwrap_or_else(|e| panic!("{e:#}"));
    let mut t = vec![0.0; out.grid.len()];
    NominalProfile::fill_times(&out.grid, &out.x_nominal, &mut t);
    let profile = NominalProfile::new(&out.grid, &out.x_nominal, &out.u_nominal, &t)
        .unwrap_or_else(|e| panic!("{e}"));
    let q0 = path.eval(0.0).q;
    let mut coarse = Plant::new(robot.clone(), q0, [0.0; 6]);
    let mut fine = Plant::new(robot.clone(), q0, [0.0; 6]);
    let ticks = (profile.duration() / TICK_S) as usize;
    let mut worst: f64 = 0.0;
    for k in 0..ticks {
        let (st, u) = profile.at_time(k as f64 * TICK_S);
        let pt = path.eval(st.s);
        let qd: [f64; 6] = std::array::from_fn(|j| pt.dq[j] * st.sd);
        let qdd: [f64; 6] = std::array::from_fn(|j| pt.dq[j] * u + pt.ddq[j] * st.x());
        let tau = robot.inverse_dynamics(&pt.q, &qd, &qdd);
        fine.clone_from(&coarse);
        coarse
            .step(&tau, TICK_S, 10)
            .unwrap_or_else(|e| panic!("{e:#}"));
        fine.step(&tau, TICK_S, 100)
            .unwrap_or_else(|e| panic!("{e:#}"));
        for j in 0..6 {
            worst = worst.max((coarse.q[j] - fine.q[j]).abs());
        }
    }
    println!(
        "plant: max per-tick |q(10 sub-steps) − q(100 sub-steps)| = {worst:.3e} rad over {ticks} ticks"
    );
    assert!(worst <= PLANT_SUBSTEP_Q_ABS, "{worst:e}");
}

#[test]
fn closed_loop_is_insensitive_to_the_plant_substeps() {
    let mut cfg = SimConfig::thesis_ch6();
    let a = simulate(&cfg).unwrap_or_else(|e| panic!("{e:#}"));
    cfg.substeps = 100;
    let b = simulate(&cfg).unwrap_or_else(|e| panic!("{e:#}"));
    for key in ["topt", "os", "tt"] {
        let (ca, cb) = (&a.report.controllers[key], &b.report.controllers[key]);
        let d = (ca.max_error_rad - cb.max_error_rad).abs();
        println!(
            "closed loop {key}: max error {:.9} vs {:.9} rad (10 vs 100 sub-steps)",
            ca.max_error_rad, cb.max_error_rad
        );
        assert!(
            d <= CLOSED_LOOP_SUBSTEP_ERROR_ABS,
            "{key}: {ca:?} vs {cb:?}"
        );
        assert_eq!(ca.duration_s, cb.duration_s, "{key}");
    }
}

/// `--exact` (Clarabel's SOCP sets) and the core's conservative sets drive TOPT the same way on
/// the thesis scenario: the sets agree to 1e-10, far below what one tick can resolve.
#[test]
fn exact_sets_reproduce_the_core_sets_closed_loop() {
    let mut cfg = SimConfig::thesis_ch6();
    cfg.controllers = vec![Controller::Topt];
    let core = simulate(&cfg).unwrap_or_else(|e| panic!("{e:#}"));
    cfg.exact = true;
    let exact = simulate(&cfg).unwrap_or_else(|e| panic!("{e:#}"));
    let (a, b) = (
        &core.report.controllers["topt"],
        &exact.report.controllers["topt"],
    );
    assert_eq!(a.duration_s, b.duration_s);
    assert_eq!(a.clamped_ticks, b.clamped_ticks);
    assert!(
        (a.max_error_rad - b.max_error_rad).abs() < 1e-6,
        "{a:?} vs {b:?}"
    );
}
