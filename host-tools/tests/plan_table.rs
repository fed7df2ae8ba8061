//! `toptrack plan` tables at the library level: round trips (thesis scenario and random small
//! plans), every single-bit flip and every truncation of the real thesis table rejected,
//! tables refused by other robot models, infeasible plans reported with stage, s and joint.

use std::path::PathBuf;

use proptest::prelude::*;
use toptrack_core::table::{Section, TableView};
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::plan::{Plan, PlanOptions, plan_chain};
use toptrack_tools::table_io::{load_table_for_chain, load_table_for_robot, write_atomic};
use toptrack_tools::urdf::{self, UrdfChain};

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn denso() -> UrdfChain {
    urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap()
}

fn thesis_plan() -> Plan {
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    plan_chain(&denso(), "denso", &path, &PlanOptions::thesis()).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("toptrack-plan-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn bits(v: impl Iterator<Item = f64>) -> Vec<u64> {
    v.map(f64::to_bits).collect()
}

/// Every section of the parsed table equals, bit for bit, what the planner computed.
fn assert_round_trip(plan: &Plan, bytes: &[u8]) {
    let v = TableView::parse(bytes).unwrap();
    let d = &plan.data;
    assert_eq!(v.dof(), d.dof);
    assert_eq!(v.scheme(), d.scheme);
    assert_eq!(v.model_hash(), &d.model_hash);
    assert_eq!(v.inputs_hash(), &d.inputs_hash);
    assert_eq!(
        v.duration_s().map(f64::to_bits),
        Some(d.duration_s.to_bits())
    );
    let sec = |s: Section| bits(v.section(s).iter());
    let f = |x: &[f64]| bits(x.iter().copied());
    assert_eq!(sec(Section::Grid), f(&d.grid));
    assert_eq!(sec(Section::Breakpoints), f(&d.breakpoints));
    assert_eq!(sec(Section::Coefficients), f(&d.coefficients));
    assert_eq!(
        sec(Section::TorqueLimits),
        f(&[d.tau.0.clone(), d.tau.1.clone()].concat())
    );
    assert_eq!(
        sec(Section::VelocityLimits),
        f(&[d.vel.0.clone(), d.vel.1.clone()].concat())
    );
    assert_eq!(
        sec(Section::Gains),
        f(&[d.kp.clone(), d.kd.clone()].concat())
    );
    assert_eq!(sec(Section::Radius), f(&d.radius));
    assert_eq!(sec(Section::XNominal), f(&d.x));
    assert_eq!(sec(Section::UNominal), f(&d.u));
    let iv = |k: &[toptrack_core::topp::Interval]| bits(k.iter().flat_map(|i| [i.lo, i.hi]));
    assert_eq!(sec(Section::ControllableSets), iv(&d.k));
    assert_eq!(sec(Section::RobustSets), iv(&d.robust_k));
    assert!(v.section(Section::AccelerationLimits).is_empty());
    // Re-encoding what was parsed gives the same bytes.
    assert_eq!(toptrack_tools::plan::encode(d).unwrap(), bytes);
}

#[test]
fn thesis_plan_round_trips_through_a_file_bit_for_bit() {
    let plan = thesis_plan();
    let p = tmp("thesis.topt");
    write_atomic(&p, &plan.bytes).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(bytes, plan.bytes);
    assert_round_trip(&plan, &bytes);
    let s = &plan.summary;
    let refined = plan.refinement.expect("limits in continuous time");
    assert_eq!(
        (s.dof, s.n_stages, s.scheme),
        (6, refined.n_stages, "interpolation")
    );
    assert!(refined.n_stages >= 100 && refined.max_ratio <= 1.0 + 1e-6);
    let d = s.duration_s.unwrap();
    assert!(d > 0.9 && d < 1.1, "thesis duration {d}");
    // Robust sets inside the nominal ones, x* in K, start (rest) in robust K_0.
    for (kn, kr) in plan.data.k.iter().zip(&plan.data.robust_k) {
        assert!(kr.lo >= kn.lo && kr.hi <= kn.hi);
    }
    assert!(plan.data.robust_k[0].contains(0.0));
}

#[test]
fn every_single_bit_flip_of_the_thesis_table_is_rejected() {
    let bytes = thesis_plan().bytes;
    let mut flipped = bytes.clone();
    let mut count = 0usize;
    for i in 0..bytes.len() {
        for b in 0..8 {
            flipped[i] ^= 1 << b;
            let err = TableView::parse(&flipped)
                .err()
                .unwrap_or_else(|| panic!("flip of byte {i} bit {b} accepted"));
            assert!(!err.to_string().is_empty());
            flipped[i] ^= 1 << b;
            count += 1;
        }
    }
    assert_eq!(count, 8 * bytes.len());
    assert!(TableView::parse(&flipped).is_ok());
    eprintln!(
        "{count} single-bit flips of the {}-byte thesis table rejected",
        bytes.len()
    );
}

#[test]
fn every_truncation_of_the_thesis_table_is_rejected() {
    let bytes = thesis_plan().bytes;
    for len in 0..bytes.len() {
        let err = TableView::parse(&bytes[..len]).unwrap_err();
        assert!(!err.to_string().is_empty(), "len {len}");
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(TableView::parse(&longer).is_err());
}

#[test]
fn a_table_refuses_other_robot_models() {
    let plan = thesis_plan();
    let p = tmp("denso.topt");
    write_atomic(&p, &plan.bytes).unwrap();

    // The same robot, as planned: accepted.
    let chain = denso();
    let loaded = load_table_for_chain(&p, &chain, "denso").unwrap();
    assert_eq!(
        loaded.view().unwrap().gravity(),
        [0.0, 0.0, -toptrack_tools::plan::THESIS_GRAVITY]
    );
    let robot = chain
        .robot::<6>([0.0, 0.0, -toptrack_tools::plan::THESIS_GRAVITY])
        .unwrap();
    load_table_for_robot(&p, &robot, "denso").unwrap();

    // A UR5e (also 6 dof).
    let ur5e = urdf::load_file(&models().join("ur5e.urdf")).unwrap();
    let err = load_table_for_chain(&p, &ur5e, "ur5e.urdf")
        .unwrap_err()
        .to_string();
    assert!(err.contains("was planned for robot hash"), "{err}");
    assert!(
        err.contains("re-plan with `toptrack plan --robot ur5e.urdf"),
        "{err}"
    );

    // The Denso with one link 1 % heavier.
    let mut heavier = chain.clone();
    heavier.segments[2].inertia.mass *= 1.01;
    let err = load_table_for_chain(&p, &heavier, "denso*")
        .unwrap_err()
        .to_string();
    assert!(err.contains("hashes to"), "{err}");

    // The Denso under another gravity than the table records.
    let other_g = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
    let err = load_table_for_robot(&p, &other_g, "denso")
        .unwrap_err()
        .to_string();
    assert!(err.contains("was planned for robot hash"), "{err}");

    // A 7-dof Panda: joint count first.
    let panda = urdf::load_file(&models().join("panda.urdf")).unwrap();
    let err = load_table_for_chain(&p, &panda, "panda.urdf")
        .unwrap_err()
        .to_string();
    assert!(err.contains("6 joints") && err.contains("has 7"), "{err}");
}

#[test]
fn all_three_shipped_robots_plan() {
    for (robot, path, dof) in [
        ("denso_vs060.urdf", "thesis_ch6.toml", 6),
        ("ur5e.urdf", "ur5e_pick_place.toml", 6),
        ("panda.urdf", "panda_reach.toml", 7),
    ] {
        let chain = urdf::load_file(&models().join(robot)).unwrap();
        let pf = PathFile::load(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("paths")
                .join(path),
        )
        .unwrap();
        let opts = PlanOptions {
            gravity: 9.81,
            tau_max: None,
            no_velocity_limits: false,
            ..PlanOptions::thesis()
        };
        let plan = plan_chain(&chain, robot, &pf, &opts).unwrap();
        assert_eq!(plan.summary.dof, dof);
        assert!(plan.summary.limits_active.is_some());
        assert_round_trip(&plan, &plan.bytes);
    }
}

#[test]
fn infeasible_plans_name_stage_s_and_joint() {
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    let weak = PlanOptions {
        tau_scale: 0.05,
        ..PlanOptions::thesis()
    };
    let err = plan_chain(&denso(), "denso", &path, &weak).unwrap_err();
    let pe = err
        .downcast_ref::<toptrack_tools::plan::PlanError>()
        .unwrap();
    assert_eq!(pe.stage_kind, "nominal");
    assert!(!pe.binding_joints.is_empty());
    let msg = err.to_string();
    assert!(
        msg.contains("K_") && msg.contains("s = ") && msg.contains("joint"),
        "{msg}"
    );
    assert!(msg.contains("raise the torque limit"), "{msg}");

    let huge_r = PlanOptions {
        radius: 200.0,
        ..PlanOptions::thesis()
    };
    let err = plan_chain(&denso(), "denso", &path, &huge_r).unwrap_err();
    let pe = err
        .downcast_ref::<toptrack_tools::plan::PlanError>()
        .unwrap();
    assert_eq!(pe.stage_kind, "robust");
    let msg = err.to_string();
    assert!(
        msg.contains("lower --R") && msg.contains("s = ") && msg.contains("joint"),
        "{msg}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: proptest::test_runner::RngSeed::Fixed(5), ..ProptestConfig::default() })]

    /// Random small plans (random waypoints, N, R, scheme) round-trip bit for bit, or fail
    /// as a reported infeasibility — never as a table the parser refuses.
    #[test]
    fn random_small_plans_round_trip(
        wp in proptest::collection::vec(proptest::collection::vec(-1.0f64..1.0, 6), 2..5),
        n in 4usize..60,
        r in 0.0f64..2.0,
        interp in any::<bool>(),
    ) {
        let mut waypoints = vec![vec![0.0; 6]];
        waypoints.extend(wp);
        let toml = format!(
            "[spline]\nwaypoints = {:?}\n[motion]\nsd_start = 0.0\nsd_end = 0.0\n",
            waypoints
        );
        let Ok(pf) = PathFile::parse(&toml) else { return Ok(()); };
        let opts = PlanOptions {
            n_stages: n,
            radius: r,
            scheme: if interp {
                toptrack_core::topp::Scheme::Interpolation
            } else {
                toptrack_core::topp::Scheme::Collocation
            },
            ..PlanOptions::thesis()
        };
        match plan_chain(&denso(), "denso", &pf, &opts) {
            Ok(plan) => assert_round_trip(&plan, &plan.bytes),
            Err(e) => prop_assert!(
                e.downcast_ref::<toptrack_tools::plan::PlanError>().is_some(),
                "{e:#}"
            ),
        }
    }
}
