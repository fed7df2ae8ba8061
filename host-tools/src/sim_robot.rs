//! `toptrack sim-robot`: the simulated robot as the runner's peer, in a process of its own.
//!
//! The plant is [`Plant`] of `toptrack simulate` (forward dynamics `q̈ = M⁻¹(τ − C q̇ − g)`,
//! classical RK4 with [`PLANT_SUBSTEPS`] sub-steps per period, zero-order-hold torque), so a run
//! against the runner is the closed loop of thesis §6.4 with a real transport in between.
//!
//! * **Transport**: iceoryx2 ([`RobotPort`]): one [`JointState`] per period on
//!   `toptrack/<name>/state`, commands from `toptrack/<name>/command`.
//! * **Pacing**: real time (one plant period per `--period-us` of `CLOCK_MONOTONIC`, with the
//!   newest command held), or `--lockstep`: exactly one period per new command, the state
//!   published right after — the plant then sees the runner's commands in the same order and
//!   timing as `simulate`'s loop, whatever the machine load.
//! * **Drive behaviour**: before the first torque command and after a safe-state command the
//!   brakes hold the robot (q̇ = 0, q fixed); zero-torque commands let it fall under gravity.
//! * **Fault injection** ([`Faults`]), per published sample ("cycle n" = the n-th plant period
//!   since the first command, the same in real time and lockstep):
//!   random drops (seeded), a burst of drops, a constant delay, a frozen sensor (the same sample
//!   repeated verbatim), a drive fault on one joint (status bit + the joint's torque off), and
//!   going silent.
//!
//! * **CAN** (`--transport can --config runner.toml`): one emulated drive per joint of the
//!   runner's `[can]` map and one coupled plant ([`toptrack_rt::sim::can_robot`]); in lockstep
//!   the plant advances one period per command round of all buses and the drives' answers to
//!   round k carry the state it produced, as in `simulate`. Cycles are command rounds there.
//!
//! At exit — the runner's command stream stopped for `--idle-ms`, SIGINT/SIGTERM, or no runner
//! within `--wait-ms` — one JSON line ([`SimRobotReport`]) goes to stdout.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail, ensure};
use serde::Serialize;
use toptrack_core::dynamics::Robot;
use toptrack_core::path::Path as _;
use toptrack_core::table::TableView;
use toptrack_rt::bus::can::CanConfig;
use toptrack_rt::bus::can::socketcan::SocketCanIo;
use toptrack_rt::bus::iceoryx2::RobotPort;
use toptrack_rt::config::Config as RunnerConfig;
use toptrack_rt::messages::{CommandMode, JointCommand, JointState, MAX_DOF, status};
use toptrack_rt::rt;
use toptrack_rt::sim::SplitMix64;
use toptrack_rt::sim::can_robot::{CanFaults, CanRobot, RobotOptions, RoundSpan};

use crate::coverage::with_payload;
use crate::input::BadInputExt;
use crate::plan::DEFAULT_GRAVITY;
use crate::simulate::{PLANT_SUBSTEPS, Plant};
use crate::table_io::{hex, read_table};
use crate::with_dof_capacity;

/// CiA 402 error code the injected drive fault reports (0x2310: "continuous over-current").
pub const INJECTED_FAULT_CODE: u32 = 0x2310;

/// Transports of the simulated robot.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportArg {
    /// iceoryx2 shared memory, one message per period each way.
    Iceoryx2,
    /// SocketCAN with one emulated drive per joint (needs kernel CAN interfaces).
    Can,
}

/// `<n>@<cycle>`: a count or a joint index, and the cycle it applies from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct At {
    /// The count (`--drop-burst`) or joint (`--drive-fault`).
    pub what: u64,
    /// First cycle (plant period, from 1) it applies to.
    pub cycle: u64,
}

impl FromStr for At {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once('@')
            .ok_or_else(|| format!("`{s}` is not <n>@<cycle> (e.g. 5@200)"))?;
        let num = |v: &str| {
            v.trim()
                .parse::<u64>()
                .map_err(|_| format!("`{v}` in `{s}` is not a non-negative integer"))
        };
        Ok(At {
            what: num(a)?,
            cycle: num(b)?,
        })
    }
}

/// Arguments of `toptrack sim-robot`.
#[derive(clap::Args, Debug, Clone)]
pub struct SimRobotArgs {
    /// Robot URDF (default: the built-in Denso VS-060).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Transport to the runner.
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: TransportArg,
    /// Advance exactly one period per received command (CAN: per command round of all buses)
    /// instead of in real time.
    #[arg(long)]
    pub lockstep: bool,
    /// Robot name: iceoryx2 services `toptrack/<name>/state` and `…/command` (the runner's
    /// `robot.name`).
    #[arg(long, default_value = "toptrack")]
    pub robot_name: String,
    /// Table (.topt): start at p(0) of its path, and check that it was planned for this robot
    /// model.
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// Start position q(0) (rad), one per joint, comma separated (default: p(0) of --table,
    /// else zero).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q0: Option<Vec<f64>>,
    /// Initial error e₀ added to the start position (rad), one per joint, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub initial_error: Option<Vec<f64>>,
    /// Gravity along −z (m/s²) without --table (default 9.81); with --table the plant uses the
    /// gravity the table records and --gravity is refused.
    #[arg(long, allow_negative_numbers = true)]
    pub gravity: Option<f64>,
    /// Point mass (kg) at the flange that the runner's model does not know.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    pub plant_payload_kg: f64,
    /// RK4 sub-steps per period.
    #[arg(long, allow_negative_numbers = true, default_value_t = PLANT_SUBSTEPS)]
    pub substeps: usize,
    /// Plant period (µs): the runner's `period_us` (--transport can: taken from --config).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1000)]
    pub period_us: u64,
    /// The runner is gone when no new command arrived for this long (ms).
    #[arg(long, allow_negative_numbers = true, default_value_t = 500)]
    pub idle_ms: u64,
    /// Give up when no first command arrives within this time (ms).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20_000)]
    pub wait_ms: u64,
    /// SCHED_FIFO priority of the robot loop (0: normal scheduling; refused → best effort).
    #[arg(long, allow_negative_numbers = true, default_value_t = 49)]
    pub priority: i32,
    /// Runner config (runner.toml) with the `[can]` joint map (`--transport can`, required):
    /// one emulated drive per joint on its interface, node id, protocol and scaling.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// --transport can: the emulated drives' own command timeout (ms); without commands for
    /// this long a CiA 402 drive quick-stops (EMCY 0x8250), an MIT actuator applies zero torque.
    #[arg(long, allow_negative_numbers = true, default_value_t = 100)]
    pub drive_timeout_ms: u64,
    /// Drop each state sample with this probability (CAN: each cyclic answer frame — TPDO, MIT
    /// reply — from the first torque round on).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    pub drop: f64,
    /// Seed of the random drops.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    pub seed: u64,
    /// Drop `<n>` consecutive samples from cycle `<cycle>` on (`<n>@<cycle>`). Fault cycles
    /// count plant periods from the first command (cycle 1 applies it), in real time and
    /// lockstep alike; before the first command no fault is injected. CAN: every cyclic answer
    /// of those command rounds, rounds counted from the first (bring-up included).
    #[arg(long)]
    pub drop_burst: Option<At>,
    /// Publish every sample this many cycles late (iceoryx2 only).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
    pub delay: u64,
    /// After this cycle (from the first command), repeat the last sample verbatim (a frozen
    /// sensor; CAN: the drives keep answering the values of that round).
    #[arg(long, allow_negative_numbers = true)]
    pub freeze_after: Option<u64>,
    /// Joint `<joint>`'s drive faults at cycle `<cycle>` from the first command
    /// (`<joint>@<cycle>`): fault status, its torque off (CAN: CiA 402 *Fault* + EMCY 0x2310;
    /// MIT out of motor mode, zero torque).
    #[arg(long)]
    pub drive_fault: Option<At>,
    /// Stop publishing after this many cycles from the first command (keep receiving; CAN: the
    /// drives send nothing).
    #[arg(long, allow_negative_numbers = true)]
    pub stop_answering_after: Option<u64>,
}

/// Counters of the injected faults.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, Eq)]
pub struct InjectedCounts {
    /// Samples dropped (random or burst).
    pub dropped: u64,
    /// Samples that went out late (`--delay`).
    pub delayed: u64,
    /// Samples replaced by the frozen one.
    pub frozen: u64,
    /// Cycles with the injected drive fault active.
    pub drive_fault_cycles: u64,
    /// Samples not published because the robot stopped answering.
    pub unanswered: u64,
}

/// The JSON line printed at exit.
#[derive(Debug, Clone, Serialize)]
pub struct SimRobotReport {
    /// `"iceoryx2"` or `"can"`.
    pub transport: &'static str,
    /// Lockstep pacing.
    pub lockstep: bool,
    /// New commands received.
    pub commands: u64,
    /// Plant periods simulated (CAN: command rounds, bring-up included).
    pub cycles: u64,
    /// Simulated time \[s\] (cycles × period).
    pub sim_time_s: f64,
    /// Why the robot stopped: `"runner gone"`, `"signal"`, `"no runner"`, `"plant error: …"`.
    pub exit_reason: String,
    /// The runner's command stream stopped (no new command for `--idle-ms`).
    pub runner_gone: bool,
    /// Mode of the last command (`"Torque"`, `"ZeroTorque"`, `"SafeState"`, `"none"`, or
    /// `"unknown <n>"`).
    pub last_mode: String,
    /// Whether the brakes held the robot at exit (safe state commanded, or never started).
    pub brakes_engaged: bool,
    /// Final joint positions \[rad\].
    pub final_q: Vec<f64>,
    /// Final joint velocities \[rad/s\].
    pub final_qd: Vec<f64>,
    /// Max over the run of |τ| commanded, per joint \[N·m\].
    pub max_abs_tau: Vec<f64>,
    /// Injected faults.
    pub injected: InjectedCounts,
}

/// The fault-injection stage between the plant and the transport. Its cycles count plant
/// periods from the first command ([`Faults::start`]): cycle n is the n-th period that applies
/// the runner's commands, whether the plant runs in real time (braked periods before the first
/// command do not count) or in lockstep (one period per command). Before the start samples
/// pass unchanged.
#[derive(Debug, Clone)]
pub struct Faults {
    drop_p: f64,
    rng: SplitMix64,
    burst: Option<At>,
    delay: u64,
    freeze_after: Option<u64>,
    drive_fault: Option<At>,
    stop_after: Option<u64>,
    frozen: Option<JointState>,
    queue: VecDeque<JointState>,
    /// The plant cycle at which the first command arrived (fault cycle 0).
    origin: Option<u64>,
    /// What was injected so far.
    pub counts: InjectedCounts,
}

impl Faults {
    /// From the command line.
    ///
    /// # Errors
    /// A probability outside [0, 1] or a drive-fault joint beyond `dof`.
    pub fn from_args(args: &SimRobotArgs, dof: usize) -> Result<Self> {
        crate::input::ensure_input!(
            (0.0..=1.0).contains(&args.drop),
            "--drop {}: a probability must be in [0, 1]",
            args.drop
        );
        if let Some(f) = args.drive_fault {
            crate::input::ensure_input!(
                (f.what as usize) < dof,
                "--drive-fault {}@{}: joint {} does not exist (the robot has joints 0..{dof})",
                f.what,
                f.cycle,
                f.what
            );
        }
        Ok(Faults {
            drop_p: args.drop,
            rng: SplitMix64::new(args.seed),
            burst: args.drop_burst,
            delay: args.delay,
            freeze_after: args.freeze_after,
            drive_fault: args.drive_fault,
            stop_after: args.stop_answering_after,
            frozen: None,
            queue: VecDeque::with_capacity(args.delay as usize + 1),
            origin: None,
            counts: InjectedCounts::default(),
        })
    }

    /// The first command arrived after plant cycle `plant_cycle`: the next period is fault
    /// cycle 1. Later calls change nothing.
    pub fn start(&mut self, plant_cycle: u64) {
        self.origin.get_or_insert(plant_cycle);
    }

    /// The fault cycle of plant cycle `plant_cycle` (`None` before the first command).
    fn fault_cycle(&self, plant_cycle: u64) -> Option<u64> {
        self.origin
            .filter(|&o| plant_cycle > o)
            .map(|o| plant_cycle - o)
    }

    /// The faulted joint at plant cycle `plant_cycle`, if the injected drive fault is active.
    pub fn faulted_joint(&self, plant_cycle: u64) -> Option<usize> {
        let cycle = self.fault_cycle(plant_cycle)?;
        self.drive_fault
            .filter(|f| cycle >= f.cycle)
            .map(|f| f.what as usize)
    }

    /// Pass the fresh sample of plant cycle `plant_cycle` through the injections; the sample to
    /// publish now, if any.
    pub fn process(&mut self, plant_cycle: u64, mut sample: JointState) -> Option<JointState> {
        if let Some(j) = self.faulted_joint(plant_cycle) {
            sample.status |= status::DRIVE_FAULT | status::NOT_ENABLED;
            sample.fault_mask |= 1 << j;
            sample.fault_code = INJECTED_FAULT_CODE;
            self.counts.drive_fault_cycles += 1;
        }
        let Some(cycle) = self.fault_cycle(plant_cycle) else {
            return Some(sample);
        };
        if self.freeze_after.is_some_and(|c| cycle > c) {
            let frozen = *self.frozen.get_or_insert(sample);
            self.counts.frozen += 1;
            sample = frozen;
        } else {
            self.frozen = Some(sample);
        }
        let in_burst = self
            .burst
            .is_some_and(|b| cycle >= b.cycle && cycle < b.cycle.saturating_add(b.what));
        // Draw every cycle, so that the drop pattern depends on the seed only.
        let random_drop = self.drop_p > 0.0 && self.rng.unit() < self.drop_p;
        if in_burst || random_drop {
            self.counts.dropped += 1;
            return None;
        }
        let out = if self.delay > 0 {
            self.queue.push_back(sample);
            if self.queue.len() as u64 <= self.delay {
                return None;
            }
            self.counts.delayed += 1;
            self.queue.pop_front()
        } else {
            Some(sample)
        };
        if self.stop_after.is_some_and(|c| cycle > c) {
            self.counts.unanswered += 1;
            return None;
        }
        out
    }
}

fn mode_name(mode: Option<u32>) -> String {
    match mode {
        None => "none".into(),
        Some(m) => match CommandMode::from_u32(m) {
            Some(k) => format!("{k:?}"),
            None => format!("unknown {m}"),
        },
    }
}

/// The simulated robot: plant, brakes, fault stage, statistics.
struct SimRobot<const D: usize> {
    plant: Plant<D>,
    substeps: usize,
    dt_s: f64,
    faults: Faults,
    brakes: bool,
    cycle: u64,
    seq: u64,
    commands: u64,
    last_cmd: Option<JointCommand>,
    max_abs_tau: [f64; D],
}

impl<const D: usize> SimRobot<D> {
    /// The sample of the current plant state under the current sequence number (the initial
    /// state is seq 1; +1 per sample produced, dropped ones included).
    fn sample(&self) -> JointState {
        let mut s = JointState {
            seq: self.seq,
            stamp_ns: rt::now_ns(),
            dof: D as u32,
            status: if self.brakes { status::SAFE_STATE } else { 0 },
            ..JointState::ZERO
        };
        s.q[..D].copy_from_slice(&self.plant.q);
        s.qd[..D].copy_from_slice(&self.plant.qd);
        if let Some(c) = self
            .last_cmd
            .filter(|c| c.mode() == Some(CommandMode::Torque))
        {
            s.tau_measured[..D].copy_from_slice(&c.tau[..D]);
        }
        s
    }

    /// Take a new command (counts it, updates the brakes and the torque statistics).
    fn accept(&mut self, cmd: JointCommand) {
        self.commands += 1;
        self.faults.start(self.cycle);
        match cmd.mode() {
            Some(CommandMode::Torque) => {
                self.brakes = false;
                for (m, t) in self.max_abs_tau.iter_mut().zip(&cmd.tau[..D]) {
                    *m = m.max(t.abs());
                }
            }
            Some(CommandMode::ZeroTorque) => self.brakes = false,
            // Safe state, or a mode the robot does not know: brakes.
            _ => self.brakes = true,
        }
        self.last_cmd = Some(cmd);
    }

    /// `periods` plant periods under the held command, then one new sample; returns what to
    /// publish (after the faults).
    fn advance(&mut self, periods: u64) -> Result<Option<JointState>> {
        for _ in 0..periods.max(1) {
            self.cycle += 1;
            self.integrate()?;
        }
        self.seq += 1;
        let fresh = self.sample();
        Ok(self.faults.process(self.cycle, fresh))
    }

    /// One plant period: brakes, or RK4 under the held torque.
    fn integrate(&mut self) -> Result<()> {
        if self.brakes {
            self.plant.qd = [0.0; D];
        } else {
            let mut tau = [0.0; D];
            if let Some(c) = self
                .last_cmd
                .filter(|c| c.mode() == Some(CommandMode::Torque))
            {
                tau.copy_from_slice(&c.tau[..D]);
            }
            if let Some(j) = self.faults.faulted_joint(self.cycle) {
                tau[j] = 0.0;
            }
            if tau.iter().any(|t| !t.is_finite()) {
                // A drive ignores a non-finite set-point: torque off on every joint.
                tau = [0.0; D];
            }
            self.plant
                .step(&tau, self.dt_s, self.substeps)
                .with_context(|| format!("plant at cycle {}", self.cycle))?;
        }
        Ok(())
    }

    fn report(
        &self,
        args: &SimRobotArgs,
        exit_reason: String,
        runner_gone: bool,
    ) -> SimRobotReport {
        SimRobotReport {
            transport: "iceoryx2",
            lockstep: args.lockstep,
            commands: self.commands,
            cycles: self.cycle,
            sim_time_s: self.cycle as f64 * self.dt_s,
            exit_reason,
            runner_gone,
            last_mode: mode_name(self.last_cmd.map(|c| c.mode)),
            brakes_engaged: self.brakes,
            final_q: self.plant.q.to_vec(),
            final_qd: self.plant.qd.to_vec(),
            max_abs_tau: self.max_abs_tau.to_vec(),
            injected: self.faults.counts,
        }
    }
}

/// Why the loop ended.
enum End {
    RunnerGone,
    Signal,
    NoRunner,
    PlantError(anyhow::Error),
}

fn run_iceoryx2<const D: usize>(sim: &mut SimRobot<D>, args: &SimRobotArgs) -> Result<End> {
    let port = RobotPort::open(&args.robot_name).map_err(|e| {
        anyhow!(
            "iceoryx2 services toptrack/{}/…: {e} (another robot with other settings?)",
            args.robot_name
        )
    })?;
    let period_ns = args.period_us.max(1) * 1000;
    let idle = Duration::from_millis(args.idle_ms);
    let wait = Duration::from_millis(args.wait_ms);
    let started = Instant::now();
    let mut last_cmd_at: Option<Instant> = None;
    let mut last_seq = None;
    let publish = |s: Option<JointState>| {
        if let Some(s) = s {
            // A failed publish is a lost frame as far as the runner is concerned.
            let _ = port.publish(&s);
        }
    };
    let mut deadline = rt::now_ns() + period_ns;
    let mut next_idle_publish = rt::now_ns();
    loop {
        if rt::STOP_REQUESTED.load(std::sync::atomic::Ordering::Relaxed) {
            return Ok(End::Signal);
        }
        let new_cmd = match port.poll_command() {
            Ok(Some(c)) if Some(c.seq) != last_seq => Some(c),
            Ok(_) => None,
            Err(e) => bail!("iceoryx2 command subscriber: {e}"),
        };
        let prev_seq = last_seq;
        if let Some(c) = new_cmd {
            last_seq = Some(c.seq);
            last_cmd_at = Some(Instant::now());
            sim.accept(c);
        }
        match last_cmd_at {
            Some(t) if t.elapsed() > idle => return Ok(End::RunnerGone),
            None if started.elapsed() > wait => return Ok(End::NoRunner),
            _ => {}
        }
        if args.lockstep {
            if let Some(periods) = new_cmd.map(|c| c.seq.saturating_sub(prev_seq.unwrap_or(0))) {
                // One period per command the runner sent: when it sent several since the last
                // poll (the robot was late), the newest is held for all of them, so that the
                // plant's time stays the runner's; one sample answers them.
                match sim.advance(periods) {
                    Ok(s) => publish(s),
                    Err(e) => return Ok(End::PlantError(e)),
                }
            } else if last_cmd_at.is_none() && rt::now_ns() >= next_idle_publish {
                // Before the first command: a free-running sensor on the braked robot.
                publish(Some(sim.sample()));
                next_idle_publish = rt::now_ns() + period_ns;
            }
            std::thread::sleep(Duration::from_micros(20));
        } else {
            rt::sleep_until_ns(deadline);
            deadline += period_ns;
            let now = rt::now_ns();
            if now > deadline {
                // Overrun: skip the missed periods rather than bunch them.
                deadline += (now - deadline).div_ceil(period_ns) * period_ns;
            }
            match sim.advance(1) {
                Ok(s) => publish(s),
                Err(e) => return Ok(End::PlantError(e)),
            }
        }
    }
}

/// The plant's gravity vector: the table's ([`TableView::gravity`]) with `--table`, else
/// `--gravity` along −z (default 9.81 m/s²).
fn resolve_gravity(args: &SimRobotArgs, table: Option<&TableView<'_>>) -> Result<[f64; 3]> {
    match (table, args.gravity) {
        (Some(_), Some(_)) => Err(crate::input::bad(
            "--gravity cannot be used with --table: the table records the gravity its robot \
             model was planned with",
        )),
        (Some(t), None) => Ok(t.gravity()),
        (None, g) => {
            let g = g.unwrap_or(DEFAULT_GRAVITY);
            ensure!(g.is_finite(), "--gravity must be finite, is {g}");
            Ok([0.0, 0.0, -g])
        }
    }
}

/// The largest |q0| or |initial error| accepted \[rad\].
pub const MAX_POSITION_RAD: f64 = 1e3;

fn joint_list(v: &Option<Vec<f64>>, dof: usize, what: &str) -> Result<Option<[f64; MAX_DOF]>> {
    let Some(v) = v else { return Ok(None) };
    crate::input::check_joint_list(
        &format!("--{what}"),
        v,
        dof,
        |x| x.abs() <= MAX_POSITION_RAD,
        &format!("[-{MAX_POSITION_RAD}, {MAX_POSITION_RAD}] rad"),
    )?;
    let mut out = [0.0; MAX_DOF];
    out[..dof].copy_from_slice(v);
    Ok(Some(out))
}

fn run_robot<const D: usize>(
    args: &SimRobotArgs,
    robot: Robot<D>,
    table: Option<&TableView<'_>>,
) -> Result<(SimRobotReport, End)> {
    let mut q0 = [0.0; D];
    if let Some(t) = table {
        let path = t.path::<D>().map_err(|e| anyhow!("table path: {e:?}"))?;
        q0 = path.eval(path.s_range().0).q;
    }
    if let Some(q) = joint_list(&args.q0, D, "q0")? {
        q0.copy_from_slice(&q[..D]);
    }
    if let Some(e) = joint_list(&args.initial_error, D, "initial-error")? {
        for (q, e) in q0.iter_mut().zip(&e[..D]) {
            *q += e;
        }
    }
    let plant = Plant::new(with_payload(&robot, args.plant_payload_kg)?, q0, [0.0; D]);
    if args.transport == TransportArg::Can {
        return run_can(args, plant);
    }
    let mut sim = SimRobot {
        plant,
        substeps: args.substeps.max(1),
        dt_s: args.period_us as f64 * 1e-6,
        faults: Faults::from_args(args, D)?,
        brakes: true,
        cycle: 0,
        seq: 1,
        commands: 0,
        last_cmd: None,
        max_abs_tau: [0.0; D],
    };
    let end = run_iceoryx2(&mut sim, args)?;
    Ok((
        sim.report(args, end_reason(&end), matches!(end, End::RunnerGone)),
        end,
    ))
}

fn end_reason(end: &End) -> String {
    match end {
        End::RunnerGone => "runner gone".to_string(),
        End::Signal => "signal".to_string(),
        End::NoRunner => "no runner".to_string(),
        End::PlantError(e) => format!("plant error: {e:#}"),
    }
}

/// `--transport can`: the runner config's `[can]` map and its control period \[s\].
///
/// # Errors
/// No `--config`, an unreadable or invalid config (the message names the key), no `[can]`
/// section.
pub fn can_map(args: &SimRobotArgs) -> Result<(CanConfig, f64)> {
    let Some(path) = &args.config else {
        bail!(
            "--transport can needs --config <runner.toml>: the runner's config, whose [can] \
             section maps the joints to interfaces, node ids, protocols and scaling (both sides \
             must read the same map)"
        );
    };
    let cfg = RunnerConfig::load(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let Some(table) = cfg.can else {
        bail!(
            "{}: no [can] section; --transport can emulates the drives of the runner's \
             [can] joint map",
            path.display()
        );
    };
    let can = CanConfig::from_toml_value(toml::Value::Table(table))
        .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok((can, cfg.period_us as f64 * 1e-6))
}

/// The fault switches as they apply to emulated CAN drives (by command round).
///
/// # Errors
/// `--delay` (no CAN equivalent: the runner's answers are bound to its SYNC / commands), a
/// probability outside \[0, 1\], a drive-fault joint beyond `dof`.
pub fn can_faults(args: &SimRobotArgs, dof: usize) -> Result<CanFaults> {
    ensure!(
        args.delay == 0,
        "--delay cannot be used with --transport can: a drive answers the SYNC or command of \
         its round, it cannot answer late; use --drop/--drop-burst (lost answers) or \
         --freeze-after (stale answers)"
    );
    // Same checks and messages as over iceoryx2.
    Faults::from_args(args, dof)?;
    Ok(CanFaults {
        drop_p: args.drop,
        seed: args.seed,
        drop_burst: args.drop_burst.map(|b| RoundSpan {
            from: b.cycle,
            len: b.what,
        }),
        freeze_after: args.freeze_after,
        drive_fault: args.drive_fault.map(|f| (f.what as usize, f.cycle)),
        stop_answering_after: args.stop_answering_after,
    })
}

fn run_can<const D: usize>(args: &SimRobotArgs, plant: Plant<D>) -> Result<(SimRobotReport, End)> {
    let (map, period_s) = can_map(args).bad_input()?;
    let faults = can_faults(args, D).bad_input()?;
    crate::input::ensure_input!(
        map.joints.len() == D,
        "config key `can.joints`: {} joints configured, the robot has {D} (both sides must map \
         every joint)",
        map.joints.len()
    );
    let mut sockets = Vec::with_capacity(map.buses.len());
    for b in &map.buses {
        sockets.push(
            SocketCanIo::open(&b.interface, b.fd)
                .map_err(|e| anyhow!("sim-robot --transport can: {e}"))?,
        );
    }
    let opts = RobotOptions {
        period_s,
        substeps: args.substeps.max(1),
        lockstep: args.lockstep,
        drive_timeout_ms: args.drive_timeout_ms,
    };
    let mut robot = CanRobot::new(&map, sockets, plant, opts, faults)?;
    let period_ns = (period_s * 1e9).round() as u64;
    let (idle_ns, wait_ns) = (args.idle_ms * 1_000_000, args.wait_ms * 1_000_000);
    let t0 = rt::now_ns();
    let mut deadline = t0 + period_ns;
    let end = loop {
        if rt::STOP_REQUESTED.load(std::sync::atomic::Ordering::Relaxed) {
            break End::Signal;
        }
        let now = rt::now_ns();
        if let Err(e) = robot.poll(now) {
            break End::PlantError(e);
        }
        match robot.last_command_ns() {
            Some(t) if now.saturating_sub(t) > idle_ns => break End::RunnerGone,
            None if now - t0 > wait_ns => break End::NoRunner,
            _ => {}
        }
        if args.lockstep {
            std::thread::sleep(Duration::from_micros(20));
        } else if now >= deadline {
            if let Err(e) = robot.advance_period(now) {
                break End::PlantError(e);
            }
            deadline += period_ns;
            if now > deadline {
                // Overrun: skip the missed periods rather than bunch them.
                deadline += (now - deadline).div_ceil(period_ns) * period_ns;
            }
        } else {
            std::thread::sleep(Duration::from_micros(20));
        }
    };
    let now = rt::now_ns();
    let operating = (0..D).any(|j| robot.in_operation(j, now));
    let plant = robot.plant();
    let counts = robot.fault_counts();
    let report = SimRobotReport {
        transport: "can",
        lockstep: args.lockstep,
        commands: robot.commands(),
        cycles: robot.rounds(),
        sim_time_s: robot.rounds() as f64 * period_s,
        exit_reason: end_reason(&end),
        runner_gone: matches!(end, End::RunnerGone),
        last_mode: match (robot.commands(), operating) {
            (0, _) => "none".into(),
            (_, true) => "Torque".into(),
            (_, false) => "SafeState".into(),
        },
        brakes_engaged: robot.brakes_engaged(),
        final_q: plant.q.to_vec(),
        final_qd: plant.qd.to_vec(),
        max_abs_tau: robot.max_abs_tau().to_vec(),
        injected: InjectedCounts {
            dropped: counts.dropped,
            delayed: 0,
            frozen: counts.frozen,
            drive_fault_cycles: counts.drive_fault_rounds,
            unanswered: counts.unanswered,
        },
    };
    Ok((report, end))
}

/// The most cycles `--delay` may hold samples back (10 s at 1 kHz; each is a queued sample).
pub const MAX_DELAY_CYCLES: u64 = 10_000;
/// The most RK4 sub-steps per period.
pub const MAX_SUBSTEPS: usize = 1000;
/// The longest `--idle-ms`, `--wait-ms` and `--drive-timeout-ms` (10 min).
pub const MAX_TIMEOUT_MS: u64 = 600_000;

/// Every flag of `toptrack sim-robot` in its range, before anything starts (bad input, exit 2).
pub fn check_args(args: &SimRobotArgs) -> Result<()> {
    use crate::input;
    toptrack_rt::config::check_robot_name("--robot-name", &args.robot_name)
        .map_err(|e| input::bad(format!("--robot-name: {}", e.message)))?;
    input::in_range(
        "--period-us",
        args.period_us,
        toptrack_rt::config::PERIOD_US,
    )?;
    input::in_range("--substeps", args.substeps, 1..=MAX_SUBSTEPS)?;
    input::in_range("--idle-ms", args.idle_ms, 1..=MAX_TIMEOUT_MS)?;
    input::in_range("--wait-ms", args.wait_ms, 1..=MAX_TIMEOUT_MS)?;
    input::in_range(
        "--drive-timeout-ms",
        args.drive_timeout_ms,
        1..=MAX_TIMEOUT_MS,
    )?;
    input::in_range("--priority", args.priority, 0..=99)?;
    input::in_range("--delay", args.delay, 0..=MAX_DELAY_CYCLES)?;
    input::finite_in("--drop", args.drop, 0.0, 1.0, " (a probability)")?;
    input::finite_in(
        "--plant-payload-kg",
        args.plant_payload_kg,
        0.0,
        input::MAX_PAYLOAD_KG,
        " kg",
    )?;
    if let Some(g) = args.gravity {
        input::check_gravity(g)?;
    }
    input::refuse_flag(
        "--config",
        args.config.is_some() && args.transport != TransportArg::Can,
        "the runner config only maps CAN drives (--transport can); over iceoryx2 pass \
         --robot-name and --period-us",
    )?;
    Ok(())
}

/// Run `toptrack sim-robot`: prints the [`SimRobotReport`] line; fails (non-zero exit) when
/// no runner ever connected or the plant failed.
pub fn run(args: &SimRobotArgs) -> Result<()> {
    check_args(args)?;
    let (chain, label) = crate::input::load_robot(args.robot.as_deref())?;
    let dof = chain.dof();
    ensure!(
        (1..=MAX_DOF).contains(&dof),
        "robot {label} has {dof} moving joints; the wire messages carry 1..={MAX_DOF}"
    );
    let table_bytes = args.table.as_deref().map(read_table).transpose()?;
    let table = table_bytes
        .as_deref()
        .map(TableView::parse)
        .transpose()
        .map_err(|e| anyhow!("table: {e}"))?;
    let gravity = resolve_gravity(args, table.as_ref())?;
    if let (Some(t), Some(p)) = (&table, &args.table) {
        let hash = crate::plan::chain_model_hash(&chain, gravity)?;
        crate::input::ensure_input!(
            t.dof() == dof,
            "table {} has {} joints, robot {label} {dof}",
            p.display(),
            t.dof()
        );
        crate::input::ensure_input!(
            t.check_model_hash(&hash).is_ok(),
            "table {} was planned for robot hash {}, robot {label} (under the table's gravity) \
             hashes to {}: pass the URDF the table was planned with, or re-plan",
            p.display(),
            hex(t.model_hash()),
            hex(&hash)
        );
    }
    if let Err(errno) = rt::install_stop_signals() {
        eprintln!("sim-robot: cannot install SIGINT/SIGTERM handlers (errno {errno})");
    }
    if args.priority > 0 && rt::set_fifo(args.priority).is_err() {
        eprintln!(
            "sim-robot: SCHED_FIFO priority {} refused (needs CAP_SYS_NICE / RLIMIT_RTPRIO): \
             running at normal priority",
            args.priority
        );
    }
    let (report, end) = with_dof_capacity!(dof, D => {
        ensure!(D == dof, "no exact capacity for {dof} joints");
        let robot = chain
            .robot::<D>(gravity)
            .map_err(|e| anyhow!("robot {label}: {e}"))?;
        run_robot::<D>(args, robot, table.as_ref())?
    }, else bail!("robot {label} has {dof} joints"));
    println!("{}", serde_json::to_string(&report)?);
    match end {
        End::NoRunner => match args.transport {
            TransportArg::Iceoryx2 => bail!(
                "no command from a runner on toptrack/{}/command within {} ms",
                args.robot_name,
                args.wait_ms
            ),
            TransportArg::Can => bail!(
                "no torque command from a runner on the [can] buses within {} ms",
                args.wait_ms
            ),
        },
        End::PlantError(e) => Err(e.context("the simulated robot failed")),
        End::RunnerGone | End::Signal => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(extra: &[&str]) -> SimRobotArgs {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            a: SimRobotArgs,
        }
        let mut v = vec!["sim-robot"];
        v.extend_from_slice(extra);
        <Cli as clap::Parser>::parse_from(v).a
    }

    fn sample(seq: u64) -> JointState {
        JointState {
            seq,
            dof: 2,
            ..JointState::ZERO
        }
    }

    /// Fault cycles 1..=`cycles` (the first command came before plant cycle 1).
    fn published(f: &mut Faults, cycles: u64) -> Vec<Option<u64>> {
        f.start(0);
        (1..=cycles)
            .map(|c| f.process(c, sample(c + 1)).map(|s| s.seq))
            .collect()
    }

    #[test]
    fn at_parses_and_names_bad_input() {
        assert_eq!(
            "5@200".parse::<At>(),
            Ok(At {
                what: 5,
                cycle: 200
            })
        );
        assert!("5".parse::<At>().unwrap_err().contains("<n>@<cycle>"));
        assert!("x@2".parse::<At>().unwrap_err().contains("`x`"));
    }

    #[test]
    fn burst_drops_exactly_its_cycles() {
        let mut f = Faults::from_args(&args(&["--drop-burst", "3@4"]), 2).unwrap();
        let p = published(&mut f, 8);
        assert_eq!(
            p,
            [
                Some(2),
                Some(3),
                Some(4),
                None,
                None,
                None,
                Some(8),
                Some(9)
            ]
        );
        assert_eq!(f.counts.dropped, 3);
    }

    #[test]
    fn delay_shifts_the_stream() {
        let mut f = Faults::from_args(&args(&["--delay", "2"]), 2).unwrap();
        assert_eq!(
            published(&mut f, 5),
            [None, None, Some(2), Some(3), Some(4)]
        );
    }

    #[test]
    fn freeze_repeats_the_last_good_sample() {
        let mut f = Faults::from_args(&args(&["--freeze-after", "2"]), 2).unwrap();
        assert_eq!(published(&mut f, 4), [Some(2), Some(3), Some(3), Some(3)]);
        assert_eq!(f.counts.frozen, 2);
    }

    #[test]
    fn drive_fault_sets_status_and_mask() {
        let mut f = Faults::from_args(&args(&["--drive-fault", "1@3"]), 2).unwrap();
        f.start(0);
        assert_eq!(f.process(2, sample(3)).unwrap().status, 0);
        let s = f.process(3, sample(4)).unwrap();
        assert_ne!(s.status & status::DRIVE_FAULT, 0);
        assert_eq!(s.fault_mask, 0b10);
        assert_eq!(s.fault_code, INJECTED_FAULT_CODE);
        assert_eq!(f.faulted_joint(3), Some(1));
        let err = Faults::from_args(&args(&["--drive-fault", "2@3"]), 2).unwrap_err();
        assert!(err.to_string().contains("joint 2 does not exist"), "{err}");
    }

    #[test]
    fn random_drops_follow_the_seed_and_the_rate() {
        let run = |seed: &str| {
            let mut f = Faults::from_args(&args(&["--drop", "0.1", "--seed", seed]), 2).unwrap();
            (published(&mut f, 10_000), f.counts.dropped)
        };
        let (a, na) = run("7");
        let (b, _) = run("7");
        let (c, _) = run("8");
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Binomial(10 000, 0.1): mean 1000, σ = 30; ±5σ.
        assert!((850..=1150).contains(&na), "{na}");
        assert!(Faults::from_args(&args(&["--drop", "1.5"]), 2).is_err());
    }

    /// In real time the plant runs braked before the runner's first command; its periods are
    /// no fault cycles, so `n@cycle` means the same as in lockstep (one period per command).
    #[test]
    fn fault_cycles_count_from_the_first_command() {
        let mut f =
            Faults::from_args(&args(&["--drop-burst", "2@3", "--drive-fault", "0@2"]), 2).unwrap();
        // 100 braked real-time periods before the first command: nothing injected.
        for c in 1..=100 {
            assert_eq!(f.process(c, sample(c)).map(|s| s.status), Some(0));
            assert_eq!(f.faulted_joint(c), None);
        }
        f.start(100);
        f.start(150); // only the first command counts
        let p: Vec<Option<u64>> = (101..=105)
            .map(|c| f.process(c, sample(c)).map(|s| s.seq))
            .collect();
        assert_eq!(p, [Some(101), Some(102), None, None, Some(105)]);
        assert_eq!(f.faulted_joint(101), None);
        assert_eq!(f.faulted_joint(102), Some(0));
        assert_eq!((f.counts.dropped, f.counts.drive_fault_cycles), (2, 4));
    }

    #[test]
    fn silence_after_n_cycles() {
        let mut f = Faults::from_args(&args(&["--stop-answering-after", "2"]), 2).unwrap();
        assert_eq!(published(&mut f, 4), [Some(2), Some(3), None, None]);
        assert_eq!(f.counts.unanswered, 2);
    }

    const RUNNER_TOML: &str = "transport = \"can\"\nperiod_us = 2000\n[robot]\nname = \"r\"\n\
        [can]\n[[can.buses]]\ninterface = \"vcan0\"\n[[can.joints]]\ninterface = \"vcan0\"\n\
        protocol = \"cia402\"\nnode = 1\nscaling = { counts_per_rad = 1000.0 }\n\
        [[can.joints]]\ninterface = \"vcan0\"\nprotocol = \"cia402\"\nnode = 2\n\
        scaling = { counts_per_rad = 1000.0 }\n";

    fn config_file(name: &str, text: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("sim-robot-{}-{name}.toml", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn can_map_is_the_runner_config_and_names_what_is_wrong() {
        let e = can_map(&args(&["--transport", "can"])).unwrap_err();
        assert!(e.to_string().contains("needs --config"), "{e}");
        let good = config_file("good", RUNNER_TOML);
        let a = args(&["--transport", "can", "--config", good.to_str().unwrap()]);
        let (map, period_s) = can_map(&a).unwrap();
        assert_eq!((map.joints.len(), map.joints[1].node), (2, 2));
        assert_eq!(period_s, 2e-3);
        let bad = config_file("bad", &RUNNER_TOML.replace("node = 2", "node = 0"));
        let a = args(&["--transport", "can", "--config", bad.to_str().unwrap()]);
        let e = can_map(&a).unwrap_err();
        assert!(e.to_string().contains("can.joints[1].node"), "{e}");
        let none = config_file("none", "transport = \"iceoryx2\"\n[robot]\nname = \"r\"\n");
        let a = args(&["--transport", "can", "--config", none.to_str().unwrap()]);
        assert!(
            can_map(&a)
                .unwrap_err()
                .to_string()
                .contains("no [can] section")
        );
        for p in [good, bad, none] {
            let _ = std::fs::remove_file(p);
        }
    }

    #[test]
    fn fault_switches_map_onto_the_drives() {
        let a = args(&[
            "--transport",
            "can",
            "--drop",
            "0.25",
            "--drop-burst",
            "5@200",
            "--freeze-after",
            "300",
            "--drive-fault",
            "1@400",
            "--stop-answering-after",
            "500",
        ]);
        let f = can_faults(&a, 2).unwrap();
        assert_eq!(f.drop_p, 0.25);
        assert_eq!(f.drop_burst, Some(RoundSpan { from: 200, len: 5 }));
        assert_eq!(
            (f.freeze_after, f.drive_fault, f.stop_answering_after),
            (Some(300), Some((1, 400)), Some(500))
        );
        let e = can_faults(&args(&["--delay", "2"]), 2).unwrap_err();
        assert!(e.to_string().contains("--delay cannot be used"), "{e}");
        let e = can_faults(&args(&["--drive-fault", "2@3"]), 2).unwrap_err();
        assert!(e.to_string().contains("joint 2 does not exist"), "{e}");
    }
}
