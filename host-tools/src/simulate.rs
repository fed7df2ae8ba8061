//! `toptrack simulate`: the closed loop of thesis §6.4 — a controller of
//! [`toptrack_core::tracking`] at 1 kHz against a simulated robot.
//!
//! * **Controller**: TOPT, Online Scaling or computed-torque trajectory tracking, one core
//!   `step` per 1 ms tick on the *nominal* model; it holds its torque over the tick
//!   (zero-order hold).
//! * **Plant**: the robot's forward dynamics `q̈ = M⁻¹(τ − C q̇ − g)` (core
//!   `Robot::forward_dynamics`) integrated by classical RK4 with [`PLANT_SUBSTEPS`] sub-steps
//!   of 0.1 ms per tick; optionally with a point-mass payload at the flange that the
//!   controller does not know (`--plant-payload-kg`). The integration error is measured in
//!   `tests/tests/simulate_thesis.rs` against 100 sub-steps.
//! * **Inputs** ([`LoopInputs`]: path, grid, nominal profile, nominal and robust sets, torque
//!   limits, gains, R, tick) from one of two sources: planned from a URDF and a path file
//!   ([`planned_inputs`]: TOPP-RA and the robust sets through [`crate::plan::plan_robot`]), or read
//!   from a table written by `toptrack plan` ([`table_inputs`], `--table`), which must have
//!   been planned for the robot model ([`load_table_for_robot`](crate::table_io::load_table_for_robot)).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail, ensure};
use serde::Serialize;
use toptrack_core::dynamics::{FrameRef, Robot};
use toptrack_core::grasp::{GraspConstraint, HeldObject, WrenchFacet};
use toptrack_core::path::Path;
use toptrack_core::table::{F64s, Section, TablePath, TableView};
use toptrack_core::topp::{Interval, Scheme};
use toptrack_core::tracking::supervision::{
    DEFAULT_MAX_FALLBACK_TICKS, MAX_FALLBACK_TICKS, MAX_WINDOW_RAD,
};
use toptrack_core::tracking::{
    DEFAULT_OBSERVER_GAIN, DisturbanceObserver, Gains, NominalProfile, OnlineScaling, PathState,
    SafeStop, StepOutput, SupervisionLimits, Supervisor, TickGrasp, Topt, TorqueBounds,
    TrajectoryTracking,
};

use crate::coverage::with_payload;
use crate::pathfile::PathFile;
use crate::plan::{PlanOptions, plan_robot};
use crate::problem::{HostPath, LimitsAt};
use crate::solve::SchemeArg;
use crate::table_io::{LoadedTable, table_for_robot};
use crate::with_dof_capacity;

/// Control period \[s\]: 1 kHz.
pub const TICK_S: f64 = 1e-3;

/// RK4 sub-steps of the plant per tick (0.1 ms each).
pub const PLANT_SUBSTEPS: usize = 10;

/// The plant (RK4, zero-order-hold torque), shared with `sim-robot` and the HIL guest.
pub use toptrack_rt::sim::plant::Plant;

/// The gravity of the thesis experiment (one definition, in `plan`).
pub use crate::plan::THESIS_GRAVITY;

/// Torque bounds of the thesis experiment, ±τ_max \[N·m\].
pub const THESIS_TAU_MAX: [f64; 6] = [120.0, 280.0, 280.0, 120.0, 80.0, 80.0];

/// The largest |initial joint error| accepted \[rad\] (a full turn).
pub const MAX_INITIAL_ERROR_RAD: f64 = std::f64::consts::TAU;

/// Initial joint error of the scenario (norm 0.1 rad).
pub const THESIS_INITIAL_ERROR: [f64; 6] = [
    -0.012415, -0.025610, 0.011590, 0.046835, -0.048375, 0.067245,
];

/// A run that has not finished after this many seconds of simulated time is stopped and
/// reported as not done.
pub const MAX_SIM_TIME_S: f64 = 10.0;

/// After a supervision stop has brought the path to rest, the hold that `simulate` runs
/// before it ends the run \[ticks\] (the runner's default `hold_ms` is 500; 0.1 s shows that
/// the hold holds).
pub const STOP_HOLD_TICKS: usize = 100;

/// Which controllers to run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerArg {
    /// Time-optimal path tracking (robust sets).
    Topt,
    /// Online Scaling of the nominal profile.
    Os,
    /// Computed-torque tracking of the nominal trajectory.
    Tt,
    /// All three.
    All,
}

/// A controller kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Controller {
    /// TOPT.
    Topt,
    /// Online Scaling.
    Os,
    /// Trajectory tracking.
    Tt,
}

impl Controller {
    /// Key in the JSON report.
    pub fn key(self) -> &'static str {
        match self {
            Controller::Topt => "topt",
            Controller::Os => "os",
            Controller::Tt => "tt",
        }
    }
}

/// Built-in scenarios.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScenarioArg {
    /// Thesis §6.4: Denso VS-060, Table 6.1.
    #[value(name = "thesis-ch6")]
    ThesisCh6,
}

/// Arguments of `toptrack simulate`.
#[derive(clap::Args, Debug, Default)]
pub struct SimulateArgs {
    /// Built-in scenario; explicit options override its settings (with --table: only its
    /// initial error and controllers — the table fixes the rest, gravity included).
    #[arg(long, value_enum)]
    pub scenario: Option<ScenarioArg>,
    /// Run from a table planned by `toptrack plan` (path, grid, sets, nominal profile, torque
    /// limits, gains and R from the table) instead of planning from --path. It must have
    /// been planned for --robot (model hash); --path, --R, --N, --scheme, --kp, --kd,
    /// --gravity and --exact are refused with it.
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// Robot URDF (default: host-tools/models/denso_vs060.urdf).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Path file (TOML) (default: host-tools/paths/thesis_ch6.toml).
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// Controller(s) to run (default: all).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Perturbation radius R of the robust sets (thesis Eq. 6.16) (default: 0.5).
    #[arg(long = "R", allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// Robust sets that cover a tracking error up to this norm \[rad\] (as `plan
    /// --error-radius`: R of each torque row derived, --R added).
    #[arg(long, allow_negative_numbers = true)]
    pub error_radius: Option<f64>,
    /// Robust sets that cover an unknown payload at the flange up to this mass \[kg\] (as
    /// `plan --payload-kg`; the plant's payload is --plant-payload-kg).
    #[arg(long, allow_negative_numbers = true)]
    pub payload_kg: Option<f64>,
    /// Number of stages N (default: 100).
    #[arg(long = "N", allow_negative_numbers = true)]
    pub n_stages: Option<usize>,
    /// Initial joint error e₀ = q(0) − p(0) (rad), one value per joint, comma separated
    /// (default: zero; thesis-ch6: the thesis's error of norm 0.1).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub initial_error: Option<Vec<f64>>,
    /// Position gain K_p (1/s²) (default: 900).
    #[arg(long, allow_negative_numbers = true)]
    pub kp: Option<f64>,
    /// Velocity gain K_d (1/s) (default: 60).
    #[arg(long, allow_negative_numbers = true)]
    pub kd: Option<f64>,
    /// Point mass (kg) added at the flange (last link frame origin) of the plant only.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    pub plant_payload_kg: f64,
    /// Compute the robust sets exactly with Clarabel (second-order cone programs) instead of
    /// the core's conservative closed-form method.
    #[arg(long)]
    pub exact: bool,
    /// Gravity along −z (m/s²) (default: 9.81; thesis-ch6: 9.797930195020351).
    #[arg(long, allow_negative_numbers = true)]
    pub gravity: Option<f64>,
    /// Discretization scheme of the sets (default: interpolation).
    #[arg(long, value_enum)]
    pub scheme: Option<SchemeArg>,
    /// Where the planned limits hold: `continuous` (between gridpoints too; the default) or
    /// `gridpoints` (the thesis's TOPP-RA; the default of --scenario thesis-ch6, which
    /// reproduces the thesis's experiment).
    #[arg(long, value_enum)]
    pub limits: Option<LimitsAt>,
    /// Online Scaling gain k_x on ṡ² (default: 10).
    #[arg(long, allow_negative_numbers = true)]
    pub os_kx: Option<f64>,
    /// TOPT's disturbance observer (the momentum observer of the unmodelled joint torque,
    /// compensated in the computed torque): `on` (the default) or `off` (the thesis's law).
    #[arg(long, value_enum, default_value_t = ObserverArg::On)]
    pub observer: ObserverArg,
    /// The observer's bandwidth K_O (1/s), in (0, 1/tick] (default: 50).
    #[arg(long, allow_negative_numbers = true)]
    pub observer_gain: Option<f64>,
    /// Supervision of every controller (the runner's rule, `core::tracking::supervision`):
    /// `on` (the default) stops a run that lost the path (following error, fallback run) with
    /// the path-preserving stop and refuses a start away from p(0); `off` runs to the end
    /// whatever happens (the thesis's experiment).
    #[arg(long, value_enum, default_value_t = SupervisionArg::On)]
    pub supervision: SupervisionArg,
    /// Following-error window (rad) on ‖q − p(s)‖ and on every joint's |q_j − p_j(s)|, in
    /// (0, 100] (default: 1).
    #[arg(long, allow_negative_numbers = true)]
    pub following_error: Option<f64>,
    /// Start tolerance (rad) on ‖q(0) − p(0)‖, in (0, 100] (default: 0.2).
    #[arg(long, allow_negative_numbers = true)]
    pub start_tolerance: Option<f64>,
    /// Consecutive fallback ticks that stop the run, 1..=10000 (default: 500).
    #[arg(long, allow_negative_numbers = true)]
    pub max_fallback_ticks: Option<i64>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the plots (.svg or .png by extension).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// `--observer`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ObserverArg {
    /// Estimate and compensate the unmodelled joint torque.
    #[default]
    On,
    /// The thesis's law: the model's torque only.
    Off,
}

/// `--supervision`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SupervisionArg {
    /// Start check, following-error windows and the fallback-run limit.
    #[default]
    On,
    /// No supervision: every run goes to its end.
    Off,
}

/// The supervision settings of `simulate` (and `demo`'s runner): one window for the norm and
/// every joint. A window or tolerance left `None` is derived from the plan's error radius when
/// it has one ([`SupervisionLimits::covering`]), else the core's default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervision {
    /// Following-error window \[rad\].
    pub following_error_rad: Option<f64>,
    /// Start tolerance \[rad\].
    pub start_tolerance_rad: Option<f64>,
    /// Consecutive fallback ticks that stop the run.
    pub max_fallback_ticks: i64,
}

impl Default for Supervision {
    fn default() -> Self {
        Self {
            following_error_rad: None,
            start_tolerance_rad: None,
            max_fallback_ticks: i64::from(DEFAULT_MAX_FALLBACK_TICKS),
        }
    }
}

impl Supervision {
    /// Every value in its range (bad input naming the option and the range).
    pub fn check(&self) -> Result<()> {
        use crate::input;
        for (option, value) in [
            ("--following-error", self.following_error_rad),
            ("--start-tolerance", self.start_tolerance_rad),
        ] {
            if let Some(v) = value {
                input::positive_up_to(option, v, MAX_WINDOW_RAD, " rad")?;
            }
        }
        input::in_range(
            "--max-fallback-ticks",
            self.max_fallback_ticks,
            1..=i64::from(MAX_FALLBACK_TICKS),
        )
    }

    /// The core's limits for D joints (checked values), for a plan whose robust sets cover a
    /// tracking error up to `error_radius_rad` (`None`: R was given as such).
    pub fn limits<const D: usize>(&self, error_radius_rad: Option<f64>) -> SupervisionLimits<D> {
        let base =
            error_radius_rad.map_or_else(SupervisionLimits::default, SupervisionLimits::covering);
        let window = self.following_error_rad.unwrap_or(base.norm_window_rad);
        SupervisionLimits {
            joint_window_rad: match self.following_error_rad {
                Some(w) => [w; D],
                None => base.joint_window_rad,
            },
            norm_window_rad: window,
            max_fallback_ticks: u32::try_from(self.max_fallback_ticks).unwrap_or(u32::MAX),
            start_tolerance_rad: self.start_tolerance_rad.unwrap_or(base.start_tolerance_rad),
        }
    }
}

/// A fully resolved simulation set-up.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Robot URDF.
    pub robot: PathBuf,
    /// Path file.
    pub path: PathBuf,
    /// Controllers to run.
    pub controllers: Vec<Controller>,
    /// Perturbation radius R.
    pub radius: f64,
    /// R of each torque row derived from an error radius and a payload, `radius` added on each
    /// bound ([`crate::coverage`]); `None`: `radius` as such.
    pub coverage: Option<crate::coverage::CoverageInputs>,
    /// Stages N.
    pub n_stages: usize,
    /// e₀ (empty: zero).
    pub initial_error: Vec<f64>,
    /// K_p.
    pub kp: f64,
    /// K_d.
    pub kd: f64,
    /// Payload of the plant \[kg\].
    pub plant_payload_kg: f64,
    /// Robust sets from Clarabel's exact SOCPs rather than the core's method.
    pub exact: bool,
    /// Gravity magnitude \[m/s²\].
    pub gravity: f64,
    /// ±τ_max; `None`: the URDF's effort limits.
    pub tau_max: Option<Vec<f64>>,
    /// Discretization scheme.
    pub scheme: Scheme,
    /// Where the planned limits hold.
    pub limits: LimitsAt,
    /// Online Scaling gain.
    pub os_kx: f64,
    /// RK4 sub-steps per tick.
    pub substeps: usize,
    /// TOPT's disturbance observer bandwidth K_O \[1/s\]; `None`: off (the thesis's law).
    pub observer_gain: Option<f64>,
    /// Supervision of every controller; `None`: off.
    pub supervision: Option<Supervision>,
    /// Run from this table instead of planning from `path`: then `path`, `radius`,
    /// `n_stages`, `kp`, `kd`, `tau_max` and `scheme` are not used (the table's
    /// own are), and `exact` is refused.
    pub table: Option<TableSource>,
}

/// `simulate --table`: the table file. The robot model is the URDF under the table's gravity
/// ([`TableView::gravity`]; [`SimConfig::gravity`] is not used).
#[derive(Debug, Clone, PartialEq)]
pub struct TableSource {
    /// The table (`.topt`).
    pub file: PathBuf,
}

/// Where a file shipped with the host tools is: relative to the current directory (the repo
/// root or host-tools/) when it is there, else next to this crate's manifest.
pub fn shipped_file(rel: &str) -> PathBuf {
    for base in [PathBuf::from("host-tools"), PathBuf::from(".")] {
        let p = base.join(rel);
        if p.is_file() {
            return p;
        }
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

impl SimConfig {
    /// The thesis §6.4 scenario.
    pub fn thesis_ch6() -> Self {
        SimConfig {
            robot: shipped_file("models/denso_vs060.urdf"),
            path: shipped_file("paths/thesis_ch6.toml"),
            controllers: vec![Controller::Topt, Controller::Os, Controller::Tt],
            radius: 0.5,
            coverage: None,
            n_stages: 100,
            initial_error: THESIS_INITIAL_ERROR.to_vec(),
            kp: 900.0,
            kd: 60.0,
            plant_payload_kg: 0.0,
            exact: false,
            gravity: THESIS_GRAVITY,
            tau_max: Some(THESIS_TAU_MAX.to_vec()),
            // First-order interpolation reproduces the thesis's nominal duration (1.0164 s vs
            // "about 1.016 s"); collocation gives 0.995 s and violates the bounds in between.
            scheme: Scheme::Interpolation,
            // The thesis planned at the gridpoints only (its TOPP-RA, §3.8.4): its nominal
            // profile exceeds the torque limits between gridpoints by up to 1.7 %, which is part
            // of why its baselines lose the path (0.49 rad); planned with limits between
            // gridpoints (`--limits continuous`, the planner's default) they lose less (README).
            limits: LimitsAt::Gridpoints,
            // k_x = 10 reproduces the thesis's OS row (0.491 rad, 1.017 s); 20 gives 0.21 rad,
            // ≥ 50 keeps the error at its initial 0.1 rad (see README).
            os_kx: 10.0,
            substeps: PLANT_SUBSTEPS,
            observer_gain: Some(DEFAULT_OBSERVER_GAIN),
            supervision: Some(Supervision::default()),
            table: None,
        }
    }

    /// From the command line: scenario settings (if any), then explicit options.
    pub fn from_args(args: &SimulateArgs) -> Self {
        let mut cfg = match args.scenario {
            Some(ScenarioArg::ThesisCh6) => Self::thesis_ch6(),
            None => SimConfig {
                initial_error: Vec::new(),
                gravity: 9.81,
                tau_max: None,
                limits: LimitsAt::Continuous,
                ..Self::thesis_ch6()
            },
        };
        if let Some(r) = &args.robot {
            cfg.robot = r.clone();
        }
        if let Some(p) = &args.path {
            cfg.path = p.clone();
        }
        if let Some(c) = args.controller {
            cfg.controllers = match c {
                ControllerArg::Topt => vec![Controller::Topt],
                ControllerArg::Os => vec![Controller::Os],
                ControllerArg::Tt => vec![Controller::Tt],
                ControllerArg::All => vec![Controller::Topt, Controller::Os, Controller::Tt],
            };
        }
        macro_rules! set {
            ($($field:ident <- $opt:expr),*) => { $(if let Some(v) = $opt { cfg.$field = v; })* };
        }
        set!(radius <- args.radius, n_stages <- args.n_stages, kp <- args.kp, kd <- args.kd,
             gravity <- args.gravity, os_kx <- args.os_kx,
             initial_error <- args.initial_error.clone(),
             scheme <- args.scheme.map(Scheme::from), limits <- args.limits);
        cfg.plant_payload_kg = args.plant_payload_kg;
        cfg.coverage = crate::plan::coverage_inputs(args.error_radius, args.payload_kg, cfg.radius);
        cfg.observer_gain = match args.observer {
            ObserverArg::On => Some(args.observer_gain.unwrap_or(DEFAULT_OBSERVER_GAIN)),
            ObserverArg::Off => None,
        };
        cfg.supervision = match args.supervision {
            SupervisionArg::On => {
                let d = Supervision::default();
                Some(Supervision {
                    following_error_rad: args.following_error,
                    start_tolerance_rad: args.start_tolerance,
                    max_fallback_ticks: args.max_fallback_ticks.unwrap_or(d.max_fallback_ticks),
                })
            }
            SupervisionArg::Off => None,
        };
        cfg.exact = args.exact;
        cfg.table = args
            .table
            .as_ref()
            .map(|file| TableSource { file: file.clone() });
        cfg
    }
}

/// With `--table`, the options that the table fixes are refused rather than applied: the
/// robust sets were computed for the table's grid, scheme, limits and R, and R bounds the
/// torque perturbation under the table's gains (thesis §6.3.2), so overriding any of them
/// would run a controller whose guarantee no longer holds while the report names the table.
/// To change them, re-plan. (`--exact` is refused by [`simulate_robot`].)
pub fn check_table_args(args: &SimulateArgs) -> Result<()> {
    let Some(table) = &args.table else {
        return Ok(());
    };
    let fixed = [
        ("--path", args.path.is_some(), "the table's path"),
        (
            "--R",
            args.radius.is_some(),
            "the table's robust sets were computed for its R",
        ),
        (
            "--error-radius",
            args.error_radius.is_some(),
            "the table's robust sets were computed for its R",
        ),
        (
            "--payload-kg",
            args.payload_kg.is_some(),
            "the table's robust sets were computed for its R",
        ),
        ("--N", args.n_stages.is_some(), "the table's grid"),
        (
            "--scheme",
            args.scheme.is_some(),
            "the table's sets were computed with its scheme",
        ),
        (
            "--limits",
            args.limits.is_some(),
            "the table's profile and sets were planned with its limits",
        ),
        ("--kp", args.kp.is_some(), "the table's gains"),
        ("--kd", args.kd.is_some(), "the table's gains"),
        (
            "--gravity",
            args.gravity.is_some(),
            "the table records the gravity its robot model was planned with",
        ),
    ];
    for (option, given, why) in fixed {
        crate::input::ensure_input!(
            !given,
            "{option} cannot be used with --table {}: the table fixes it ({why}); re-plan \
             with `toptrack plan {option} …` and simulate the new table",
            table.display()
        );
    }
    crate::input::ensure_input!(
        !args.exact,
        "--exact cannot be used with --table: the robust sets are the table's (planned by the \
         core's conservative method); compare with Clarabel's exact sets by simulating from \
         the robot and path file instead (--robot … --path … --exact)"
    );
    Ok(())
}

/// With `--supervision off` the supervision's settings would do nothing: refused.
pub fn check_supervision_args(args: &SimulateArgs) -> Result<()> {
    if args.supervision == SupervisionArg::Off {
        for (option, given) in [
            ("--following-error", args.following_error.is_some()),
            ("--start-tolerance", args.start_tolerance.is_some()),
            ("--max-fallback-ticks", args.max_fallback_ticks.is_some()),
        ] {
            crate::input::ensure_input!(
                !given,
                "{option} has no effect with --supervision off: drop one of them"
            );
        }
    }
    Ok(())
}

/// Every value of a resolved set-up in its range, before anything runs (bad input, exit 2):
/// N, R, the gains, the gravity, the payload, the Online Scaling gain, the initial error (one
/// finite value per robot joint), and the plot file (never one of the inputs).
pub fn check_config(cfg: &SimConfig, plot: Option<&std::path::Path>) -> Result<()> {
    use crate::input;
    input::check_n_stages("--N", cfg.n_stages)?;
    input::check_radius(cfg.radius)?;
    if let Some(c) = &cfg.coverage {
        c.validate()?;
    }
    input::check_gains(cfg.kp, cfg.kd)?;
    input::check_gravity(cfg.gravity)?;
    if let Some(gain) = cfg.observer_gain {
        input::positive_up_to("--observer-gain", gain, 1.0 / TICK_S, " 1/s (1/tick)")?;
    }
    if let Some(sup) = &cfg.supervision {
        sup.check()?;
    }
    input::finite_in(
        "--plant-payload-kg",
        cfg.plant_payload_kg,
        0.0,
        input::MAX_PAYLOAD_KG,
        " kg",
    )?;
    input::finite_in("--os-kx", cfg.os_kx, 0.0, input::MAX_GAIN, "")?;
    let (chain, label) = input::load_robot(Some(&cfg.robot))?;
    input::in_range("the robot's moving joints", chain.dof(), 1..=8)?;
    if cfg.table.is_none() {
        let path = PathFile::load(&cfg.path)?;
        input::ensure_input!(
            path.dof() == chain.dof(),
            "the path {} has {} joints but robot {label} has {}: give one waypoint value per \
             robot joint",
            cfg.path.display(),
            path.dof(),
            chain.dof()
        );
    }
    if !cfg.initial_error.is_empty() {
        input::check_joint_list(
            "--initial-error",
            &cfg.initial_error,
            chain.dof(),
            |e| e.abs() <= MAX_INITIAL_ERROR_RAD,
            &format!("[-{MAX_INITIAL_ERROR_RAD}, {MAX_INITIAL_ERROR_RAD}] rad (robot {label})"),
        )?;
    }
    if let Some(plot) = plot {
        crate::plot::plot_format(plot)?;
        let mut inputs = vec![cfg.robot.as_path(), cfg.path.as_path()];
        inputs.extend(cfg.table.as_ref().map(|t| t.file.as_path()));
        input::check_output(plot, &input::named_output("plot", &inputs))?;
    }
    Ok(())
}

/// The per-controller results of `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerReport {
    /// Ticks × 1 ms until done (or until [`MAX_SIM_TIME_S`]) \[s\].
    pub duration_s: f64,
    /// Whether the controller reported done (path end reached) within [`MAX_SIM_TIME_S`].
    pub done: bool,
    /// Whether the final path velocity landed in the terminal set.
    pub in_terminal_set: bool,
    /// Whether supervision stopped the run (then `done` is false): the path-preserving stop,
    /// then [`STOP_HOLD_TICKS`] of hold.
    pub stopped: bool,
    /// Why it stopped (`stopped`), e.g. "following error: ‖q − p(s)‖ = 1.0042 rad (window 1
    /// rad)".
    pub stop_reason: Option<String>,
    /// `following_error` or `fallback_run` (`stopped`).
    pub stop_kind: Option<&'static str>,
    /// Whether the stop itself lost the path (error beyond twice the window) and the run
    /// ended in the safe state instead of a hold.
    pub safe_state: bool,
    /// The longest run of consecutive fallback ticks.
    pub longest_fallback_run: u32,
    /// Max over time of ‖q − p(s)‖ (TOPT, OS) or ‖q − q_d(t)‖ (TT) \[rad\].
    pub max_error_rad: f64,
    /// The same at the end \[rad\].
    pub final_error_rad: f64,
    /// Ticks whose torque-feasible interval missed the set interval (TOPT) or was empty
    /// (OS, TT): the fallback `u` was used.
    pub infeasible_ticks: usize,
    /// Ticks whose torque had to be clamped to the bounds.
    pub clamped_ticks: usize,
    /// Max over ticks and joints of |τ_cmd / τ_max| of the commanded (unclamped) torque.
    pub max_torque_ratio: f64,
    /// With a table's grasp: the largest grasp-row ratio of the object's wrench on the plant
    /// (its motion under the applied torque, at every tick; > 1: the object slips, twists or
    /// falls); absent without a grasp.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_grasp_ratio: Option<f64>,
    /// Ticks on which no torque-feasible `u` kept the grasp (TOPT and the stop).
    pub grasp_unmet_ticks: usize,
    /// Wall time of the controller step \[µs\].
    pub tick_us: TickTimes,
}

/// Percentiles of the controller step's wall time \[µs\].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TickTimes {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Worst tick.
    pub max: f64,
}

/// The report of `toptrack simulate --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SimReport {
    /// Duration of the nominal time-optimal profile (TOPP-RA) \[s\].
    pub topp_duration_s: f64,
    /// TOPT's disturbance observer bandwidth K_O \[1/s\]; `null`: off (the thesis's law).
    pub observer_gain_per_s: Option<f64>,
    /// The largest perturbation radius of the robust sets TOPT keeps ṡ² in.
    #[serde(rename = "R")]
    pub radius: f64,
    /// The tracking error norm the robust sets were derived to cover (`--error-radius`; 0 for
    /// a payload only); `null` for a radius given as such.
    pub covered_error_radius_rad: Option<f64>,
    /// Per controller ("topt", "os", "tt").
    pub controllers: BTreeMap<String, ControllerReport>,
}

/// One controller's run over time, for the plots.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Time \[s\].
    pub t: Vec<f64>,
    /// Path position s.
    pub s: Vec<f64>,
    /// ṡ².
    pub x: Vec<f64>,
    /// Position error norm \[rad\].
    pub error: Vec<f64>,
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct SimOutcome {
    /// The numbers.
    pub report: SimReport,
    /// Per controller, its trace.
    pub traces: BTreeMap<Controller, Trace>,
    /// Gridpoints.
    pub grid: Vec<f64>,
    /// Nominal controllable sets.
    pub k_nominal: Vec<Interval>,
    /// The sets TOPT used (robust, or the stand-in).
    pub k_robust: Vec<Interval>,
    /// Nominal profile x*_i.
    pub x_nominal: Vec<f64>,
    /// Nominal profile u*_i.
    pub u_nominal: Vec<f64>,
    /// Perturbation radius R of the robust sets.
    pub radius: f64,
}

/// Run the configured simulation.
pub fn simulate(cfg: &SimConfig) -> Result<SimOutcome> {
    let chain = crate::urdf::load_file(&cfg.robot)
        .map_err(|e| anyhow::anyhow!("robot {}: {e}", cfg.robot.display()))?;
    let dof = chain.dof();
    ensure!(
        dof <= 8,
        "robot has {dof} joints; simulate supports at most 8"
    );
    with_dof_capacity!(dof, D => {
        // D == dof for dof ≤ 8 (capacities 1..=8 are consecutive).
        ensure!(D == dof, "no exact capacity for {dof} joints");
        let robot = chain
            .robot::<D>([0.0, 0.0, -cfg.gravity])
            .map_err(|e| anyhow::anyhow!("robot {}: {e}", cfg.robot.display()))?;
        simulate_robot::<D>(cfg, robot)
    }, else bail!("robot has {dof} joints"))
}

/// [`simulate`] for a model with D joints: the controllers' inputs from their source
/// ([`SimConfig::table`]: [`table_inputs`], else [`planned_inputs`]), then [`closed_loop`].
pub fn simulate_robot<const D: usize>(cfg: &SimConfig, robot: Robot<D>) -> Result<SimOutcome> {
    ensure!(
        cfg.initial_error.is_empty() || cfg.initial_error.len() == D,
        "--initial-error needs {D} values, {} given",
        cfg.initial_error.len()
    );
    let Some(source) = &cfg.table else {
        let inputs = planned_inputs(cfg, &robot)?;
        return closed_loop(cfg, &robot, &inputs);
    };
    ensure!(
        !cfg.exact,
        "--exact cannot be used with --table (the robust sets are the table's)"
    );
    let label = cfg.robot.display().to_string();
    let (robot, loaded) = table_robot(source, robot, &label)?;
    let view = loaded
        .view()
        .map_err(|e| anyhow::anyhow!("table {}: {e}", source.file.display()))?;
    let inputs =
        table_inputs::<D>(&view).with_context(|| format!("table {}", source.file.display()))?;
    closed_loop(cfg, &robot, &inputs)
}

/// The robot model a table was planned for, and the table (read once): `robot`'s segments
/// under the table's gravity, refused unless its model hash is the table's
/// ([`table_for_robot`]: the message names both hashes).
fn table_robot<const D: usize>(
    source: &TableSource,
    robot: Robot<D>,
    label: &str,
) -> Result<(Robot<D>, LoadedTable)> {
    // Validate first: a corrupted table is reported as such, not as another robot's.
    let bytes = crate::table_io::read_table(&source.file)?;
    let view = TableView::parse(&bytes)?;
    let mut robot = Robot::new(*robot.segments(), view.gravity())
        .map_err(|e| anyhow::anyhow!("robot {label}: {e}"))?;
    if let Some(g) = view.grasp() {
        robot = g
            .object
            .robot_holding(&robot, g.frame)
            .map_err(|e| anyhow::anyhow!("the table's grasp on robot {label}: {e}"))?;
    }
    let loaded = table_for_robot(&source.file, bytes, &robot, label)?;
    Ok((robot, loaded))
}

/// Everything the closed loop needs besides the plant, from either source: planned from a
/// URDF and a path file ([`planned_inputs`]) or read from a table ([`table_inputs`]).
#[derive(Debug, Clone)]
pub struct LoopInputs<const D: usize, P> {
    /// The path p(s).
    pub path: P,
    /// Gridpoints `s_0 < … < s_N`.
    pub grid: Vec<f64>,
    /// Nominal controllable sets `K_i` (N + 1).
    pub k_nominal: Vec<Interval>,
    /// Robust controllable sets (N + 1): the sets TOPT keeps `ṡ²` in.
    pub k_robust: Vec<Interval>,
    /// Nominal time-optimal profile `x*_i` (N + 1): what OS and TT track.
    pub x_nominal: Vec<f64>,
    /// Nominal `u*_i` (N).
    pub u_nominal: Vec<f64>,
    /// Torque limits of the controllers.
    pub torque: TorqueBounds<D>,
    /// Computed-torque gains.
    pub gains: Gains<D>,
    /// Perturbation radius R of the robust sets (the largest over the joints).
    pub radius: f64,
    /// The tracking error norm the robust sets cover, when R was derived from it (the
    /// supervision's windows default to it).
    pub error_radius_rad: Option<f64>,
    /// Path velocity at the start `ṡ(0)`.
    pub sd_start: f64,
    /// Control period \[s\].
    pub tick_s: f64,
    /// The grasp TOPT and the stop keep (a table planned with `--grasp`): the object's frame,
    /// the object, the polytope's facets.
    pub grasp: Option<(FrameRef, HeldObject, Vec<WrenchFacet>)>,
}

/// Source (a): plan from [`SimConfig::robot`] and [`SimConfig::path`] as `toptrack plan`
/// does ([`crate::plan::plan_robot`]: N equal stages refined where a limit would be exceeded
/// between gridpoints, TOPP-RA's nominal sets and profile, the robust sets for R), with the
/// torque limits, gains and scheme of `cfg` and no velocity limits; with [`SimConfig::exact`]
/// the robust sets are Clarabel's exact ones on the same grid instead.
pub fn planned_inputs<const D: usize>(
    cfg: &SimConfig,
    robot: &Robot<D>,
) -> Result<LoopInputs<D, HostPath<D>>> {
    let path_file = PathFile::load(&cfg.path)?;
    let opts = PlanOptions {
        n_stages: cfg.n_stages,
        scheme: cfg.scheme,
        radius: cfg.radius,
        coverage: cfg.coverage,
        kp: cfg.kp,
        kd: cfg.kd,
        gravity: cfg.gravity,
        tau_max: cfg.tau_max.clone(),
        limits: cfg.limits,
        ..PlanOptions::thesis()
    };
    let names = crate::trajectory::default_joint_names(D);
    let label = cfg.robot.display().to_string();
    let planned = plan_robot::<D, D>(robot, &label, &names, &path_file, &opts)?;
    let data = planned.plan.data;
    let mut k_robust = data.robust_k;
    if cfg.exact {
        if cfg.coverage.is_some() {
            return Err(crate::input::bad(
                "--exact computes the robust sets for a uniform --R with Clarabel; drop \
                 --error-radius / --payload-kg or --exact",
            ));
        }
        let bounds = planned.problem.row_bounds();
        let instance = planned.solution.instance(&bounds, cfg.scheme);
        crate::socp::exact_robust_controllable_sets(
            &instance,
            &toptrack_core::robust::Perturbation::uniform(cfg.radius),
            planned.problem.terminal,
            &mut k_robust,
        )
        .map_err(|e| anyhow::anyhow!("exact robust sets (Clarabel, R = {}): {e}", cfg.radius))?;
    }
    let joints = |v: &[f64]| -> [f64; D] { core::array::from_fn(|j| v[j]) };
    Ok(LoopInputs {
        path: planned.problem.path,
        grid: data.grid,
        k_nominal: data.k,
        k_robust,
        x_nominal: data.x,
        u_nominal: data.u,
        torque: TorqueBounds {
            lo: joints(&data.tau.0),
            hi: joints(&data.tau.1),
        },
        gains: Gains::uniform(cfg.kp, cfg.kd),
        radius: data.radius.iter().fold(0.0, |a: f64, &r| a.max(r)),
        error_radius_rad: data.coverage.as_ref().map(|c| c.inputs.error_radius_rad),
        sd_start: path_file.motion.sd_start,
        tick_s: TICK_S,
        grasp: None,
    })
}

/// Source (b): everything from a validated table — its path ([`TableView::path`], evaluated
/// from the table's own breakpoints and coefficients), grid, nominal and robust sets, nominal
/// profile, torque limits, gains and R. The start velocity is `√x*_0` (plan starts the
/// profile at the path file's `ṡ_start²`).
pub fn table_inputs<'a, const D: usize>(
    view: &TableView<'a>,
) -> Result<LoopInputs<D, TablePath<'a, D>>> {
    let Some(robust) = view.robust_sets() else {
        bail!(
            "the table has no robust controllable sets, which TOPT keeps ṡ² in: re-plan it \
             with `toptrack plan` (which always writes them)"
        );
    };
    let joints = |v: F64s<'_>, what: &str| -> Result<[f64; D]> {
        v.to_array::<D>()
            .ok_or_else(|| anyhow::anyhow!("{what}: {} values for {D} joints", v.len()))
    };
    let torque = view.torque_limits();
    let x_nominal: Vec<f64> = view.section(Section::XNominal).iter().collect();
    Ok(LoopInputs {
        path: view.path::<D>()?,
        grid: view.grid().iter().collect(),
        k_nominal: view.controllable_sets().iter().collect(),
        k_robust: robust.iter().collect(),
        sd_start: x_nominal.first().copied().unwrap_or(0.0).sqrt(),
        x_nominal,
        u_nominal: view.section(Section::UNominal).iter().collect(),
        torque: TorqueBounds {
            lo: joints(torque.lo, "torque limits (lower)")?,
            hi: joints(torque.hi, "torque limits (upper)")?,
        },
        gains: Gains {
            kp: joints(view.kp(), "K_p")?,
            kd: joints(view.kd(), "K_d")?,
        },
        radius: view.radius().iter().fold(0.0, f64::max),
        error_radius_rad: view.coverage().map(|c| c.error_radius_rad),
        tick_s: TICK_S,
        grasp: view
            .grasp()
            .map(|g| (g.frame, g.object, g.facets().collect())),
    })
}

/// The closed loop of every controller of `cfg` on `inputs`: the controllers on the nominal
/// model `robot`, the plant `robot` with [`SimConfig::plant_payload_kg`] at the flange,
/// starting at `p(s_0) + e₀` at rest.
pub fn closed_loop<const D: usize, P: Path<D>>(
    cfg: &SimConfig,
    robot: &Robot<D>,
    inputs: &LoopInputs<D, P>,
) -> Result<SimOutcome> {
    let LoopInputs {
        path,
        grid,
        k_nominal,
        k_robust,
        x_nominal,
        u_nominal,
        torque: tb,
        gains,
        radius,
        error_radius_rad,
        sd_start: sd0,
        tick_s,
        grasp,
    } = inputs;
    let (tb, gains, tick_s) = (*tb, *gains, *tick_s);
    let (s0, s1) = path.s_range();
    let mut t_nominal = vec![0.0; grid.len()];
    let topp_duration_s = NominalProfile::fill_times(grid, x_nominal, &mut t_nominal);
    let profile = NominalProfile::new(grid, x_nominal, u_nominal, &t_nominal)?;
    let plant_robot = with_payload(robot, cfg.plant_payload_kg)?;
    let p0 = path.eval(s0);
    let q0: [f64; D] =
        std::array::from_fn(|j| p0.q[j] + cfg.initial_error.get(j).copied().unwrap_or(0.0));

    let grasp = grasp
        .as_ref()
        .map(|(frame, object, facets)| GraspConstraint {
            frame: *frame,
            object,
            gravity: robot.gravity_vector(),
            facets,
        });
    let mut topt = Topt::new(path, robot, grid, k_robust, tb, gains, tick_s)?;
    let os = OnlineScaling::new(path, robot, profile, tb, gains, cfg.os_kx, tick_s)?;
    let tt = TrajectoryTracking::new(path, robot, profile, tb, gains, tick_s)?;
    let mut stop = SafeStop::new(path, robot, grid, k_robust, tb, gains, tick_s)?;
    if let Some(constraint) = grasp {
        let kept = TickGrasp { robot, constraint };
        topt = topt.with_grasp(kept);
        stop = stop.with_grasp(kept);
    }
    let mut supervisor = cfg
        .supervision
        .map(|sup| Supervisor::<D>::new(sup.limits::<D>(*error_radius_rad)))
        .transpose()?;
    if let Some(sup) = &supervisor {
        sup.check_start(&q0, &p0.q).map_err(|refused| {
            let derived = match (error_radius_rad, cfg.supervision) {
                (Some(e), Some(s)) if *e > 0.0 && s.start_tolerance_rad.is_none() => format!(
                    "; it defaults to the plan's --error-radius {e} rad, the error its robust \
                     sets cover"
                ),
                _ => String::new(),
            };
            crate::input::bad(format!(
                "refusing to start: {refused} (--initial-error; --start-tolerance sets the \
                 tolerance{derived})"
            ))
        })?;
    }

    let mut controllers = BTreeMap::new();
    let mut traces = BTreeMap::new();
    for &kind in &cfg.controllers {
        let mut plant = Plant::new(plant_robot.clone(), q0, [0.0; D]);
        let mut state = PathState { s: s0, sd: *sd0 };
        let mut trace = Trace::default();
        let mut times = Vec::with_capacity(2000);
        let (mut infeasible, mut clamped, mut ratio, mut max_err) = (0, 0, 0.0f64, 0.0f64);
        let (mut grasp_ratio, mut grasp_unmet) = (0.0f64, 0usize);
        let mut ticks = 0usize;
        let mut last: Option<StepOutput<D>> = None;
        let max_ticks = (MAX_SIM_TIME_S / tick_s) as usize;
        // TOPT's observer (the baselines are the thesis's, without one).
        let mut observer = match (kind, cfg.observer_gain) {
            (Controller::Topt, Some(gain)) => Some(DisturbanceObserver::<D>::new(gain, tick_s)?),
            _ => None,
        };
        if let Some(sup) = supervisor.as_mut() {
            sup.reset();
        }
        // Supervision: the trip, then the ticks held at rest after the stop.
        let mut trip = None;
        let (mut held, mut safe_state) = (0usize, false);
        let (mut fallback_run, mut longest_fallback_run) = (0u32, 0u32);
        while ticks < max_ticks {
            let meas = plant.state();
            let t = ticks as f64 * tick_s;
            let t0 = Instant::now();
            let r = match observer.as_mut() {
                Some(obs) => obs.update(robot, &meas),
                None => [0.0; D],
            };
            let out = match (trip.is_some(), kind) {
                (true, _) => stop.step_compensated(&state, &meas, &r),
                (false, Controller::Topt) => topt.step_compensated(&state, &meas, &r),
                (false, Controller::Os) => os.step(&state, &meas),
                (false, Controller::Tt) => tt.step(t, &meas),
            };
            if let Some(obs) = observer.as_mut() {
                obs.record(&out.tau);
            }
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            let (s_shown, x_shown) = match (trip.is_some(), kind) {
                (false, Controller::Tt) => {
                    let (r, _) = profile.at_time(t);
                    (r.s, r.x())
                }
                _ => (state.s, state.x()),
            };
            trace.t.push(t);
            trace.s.push(s_shown);
            trace.x.push(x_shown);
            trace.error.push(out.error_norm);
            max_err = max_err.max(out.error_norm);
            infeasible += usize::from(out.status.fallback);
            if trip.is_none() {
                fallback_run = if out.status.fallback {
                    fallback_run + 1
                } else {
                    0
                };
                longest_fallback_run = longest_fallback_run.max(fallback_run);
            }
            clamped += usize::from(out.status.clamped);
            ratio = ratio.max(tb.ratio(&out.tau_unclamped));
            if let Some(g) = &grasp {
                // The object's wrench on the plant as it moves under the applied torque.
                let qdd = plant_robot
                    .forward_dynamics(&meas.q, &meas.qd, &out.tau)
                    .with_context(|| format!("{} plant at t = {t:.3} s", kind.key()))?;
                let w = g
                    .wrench(&plant_robot, &meas.q, &meas.qd, &qdd)
                    .map_err(|e| anyhow::anyhow!("the grasp on the plant: {e}"))?;
                grasp_ratio = grasp_ratio.max(g.ratio(&w));
                grasp_unmet += usize::from(out.status.grasp_unmet);
            }
            plant
                .step(&out.tau, tick_s, cfg.substeps)
                .with_context(|| format!("{} plant at t = {t:.3} s", kind.key()))?;
            state = out.next;
            ticks += 1;
            last = Some(out);
            let Some(sup) = supervisor.as_mut() else {
                if out.status.done {
                    break;
                }
                continue;
            };
            if trip.is_some() {
                // The stop: watched against twice the window, then held at rest.
                if sup.watch_stop(&out).is_some() {
                    safe_state = true;
                    break;
                }
                held += usize::from(out.status.done);
                if held >= STOP_HOLD_TICKS {
                    break;
                }
            } else if let Some(why) = sup.watch(&out) {
                trip = Some(why);
                // TT's path state is its reference's; the stop starts from there.
                if kind == Controller::Tt {
                    state = profile.at_time(t + tick_s).0;
                }
            } else if out.status.done {
                break;
            }
        }
        // Final error: against p(s) of the final path state (TT: the reference at the end).
        let p_end = path.eval(state.s.min(s1));
        let final_err = plant
            .q
            .iter()
            .zip(&p_end.q)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        max_err = max_err.max(final_err);
        trace.t.push(ticks as f64 * tick_s);
        trace.s.push(state.s);
        trace.x.push(state.x());
        trace.error.push(final_err);
        let status = last.map(|o| o.status).unwrap_or_default();
        controllers.insert(
            kind.key().to_string(),
            ControllerReport {
                duration_s: ticks as f64 * tick_s,
                done: status.done && trip.is_none(),
                in_terminal_set: status.in_terminal_set && trip.is_none(),
                stopped: trip.is_some(),
                stop_reason: trip.map(|why| {
                    if safe_state {
                        format!("{why}; the stop lost the path too: safe state")
                    } else {
                        why.to_string()
                    }
                }),
                stop_kind: trip.map(|why| why.kind()),
                safe_state,
                longest_fallback_run,
                max_error_rad: max_err,
                final_error_rad: final_err,
                infeasible_ticks: infeasible,
                clamped_ticks: clamped,
                max_torque_ratio: ratio,
                max_grasp_ratio: grasp.is_some().then_some(grasp_ratio),
                grasp_unmet_ticks: grasp_unmet,
                tick_us: percentiles(&mut times),
            },
        );
        traces.insert(kind, trace);
    }
    Ok(SimOutcome {
        report: SimReport {
            topp_duration_s,
            observer_gain_per_s: cfg.observer_gain,
            radius: *radius,
            covered_error_radius_rad: *error_radius_rad,
            controllers,
        },
        traces,
        grid: grid.clone(),
        k_nominal: k_nominal.clone(),
        k_robust: k_robust.clone(),
        x_nominal: x_nominal.clone(),
        u_nominal: u_nominal.clone(),
        radius: *radius,
    })
}

fn percentiles(v: &mut [f64]) -> TickTimes {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| {
        if v.is_empty() {
            0.0
        } else {
            v[((v.len() - 1) as f64 * q).round() as usize]
        }
    };
    TickTimes {
        p50: at(0.5),
        p99: at(0.99),
        max: at(1.0),
    }
}

/// Run `toptrack simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    check_table_args(args)?;
    check_supervision_args(args)?;
    let cfg = SimConfig::from_args(args);
    check_config(&cfg, args.plot.as_deref())?;
    let outcome = simulate(&cfg)?;
    if let Some(plot) = &args.plot {
        let mut inputs = vec![cfg.robot.as_path(), cfg.path.as_path()];
        inputs.extend(cfg.table.as_ref().map(|t| t.file.as_path()));
        crate::plot::plot_simulation(plot, &outcome, &crate::input::named_output("plot", &inputs))?;
    }
    let r = &outcome.report;
    // A run that supervision stopped is a safety stop (exit 3), or a fault (exit 4) when the
    // stop lost the path too and ended in the safe state, as the runner's (README,
    // "Supervision"); one in which no controller reached the path end failed on its own terms
    // (exit 1); all after the report.
    let verdict = || -> Result<()> {
        let stops: Vec<String> = r
            .controllers
            .iter()
            .filter_map(|(k, c)| c.stop_reason.as_ref().map(|why| format!("{k}: {why}")))
            .collect();
        if !stops.is_empty() {
            let (code, how) = if r.controllers.values().any(|c| c.safe_state) {
                (
                    crate::input::EXIT_FAULT,
                    "the path-preserving stop, then the safe state",
                )
            } else {
                (
                    crate::input::EXIT_SAFETY_STOP,
                    "the path-preserving stop, then hold",
                )
            };
            return Err(anyhow::Error::new(crate::input::EndedRun {
                code,
                message: format!("stopped by supervision ({how}): {}", stops.join("; ")),
            }));
        }
        if r.controllers.values().all(|c| !c.done) {
            bail!(
                "no controller reached the path end within {MAX_SIM_TIME_S} s of simulated \
                 time (done false): the tracking failed"
            );
        }
        Ok(())
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
        return verdict();
    }
    println!(
        "nominal time-optimal duration {:.4} s ({} stages, R = {}); TOPT's disturbance \
         observer {}",
        r.topp_duration_s,
        outcome.grid.len() - 1,
        outcome.radius,
        r.observer_gain_per_s
            .map_or_else(|| "off".to_string(), |k| format!("on (K_O = {k} 1/s)"))
    );
    println!(
        "{:<6} {:>9} {:>10} {:>10} {:>10} {:>8} {:>8} {:>7} {:>17}  stop",
        "ctrl",
        "dur [s]",
        "max e",
        "final e",
        "infeas.",
        "clamped",
        "τ ratio",
        "done",
        "tick µs p50/p99"
    );
    for kind in [Controller::Topt, Controller::Os, Controller::Tt] {
        if let Some(c) = r.controllers.get(kind.key()) {
            println!(
                "{:<6} {:>9.3} {:>10.4} {:>10.2e} {:>10} {:>8} {:>8.3} {:>7} {:>8.2}/{:<8.2}  {}",
                kind.key(),
                c.duration_s,
                c.max_error_rad,
                c.final_error_rad,
                c.infeasible_ticks,
                c.clamped_ticks,
                c.max_torque_ratio,
                c.done,
                c.tick_us.p50,
                c.tick_us.p99,
                c.stop_reason.as_deref().unwrap_or("-")
            );
        }
    }
    if let Some(plot) = &args.plot {
        println!("plots written to {}", plot.display());
    }
    verdict()
}
