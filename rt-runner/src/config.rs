//! `runner.toml`: serde with `deny_unknown_fields`; [`Config::validate`] checks every key
//! against its range at load and names the offending key and the range.
//!
//! ```toml
//! transport = "iceoryx2"        # or "can" (then [can] is required; [can] is refused otherwise)
//! period_us = 1000              # 50 ..= 1000000; default 1000
//! cpu = 2                       # optional: pin the RT thread; 0 ..= 1023 and < this machine's CPUs
//! priority = 80                 # SCHED_FIFO priority 0 ..= 99, 0 = normal scheduling; default 80
//! lock_memory = true            # mlockall; default true
//! log_level = "info"            # error | warn | info | debug | trace | off
//! metrics = "metrics.json"      # optional; never the table, the config or the URDF
//! max_cycles = 0                # optional: stop (path-preserving) after this many cycles; 0 = no limit
//! trace_cycles = 0              # optional, ≤ 600000: put the first n cycles' (t, s, ṡ, ‖q − p(s)‖) into the metrics JSON
//! lockstep = false              # simulated robots only: skip a cycle without a fresh state instead of stepping on the last one
//!
//! [robot]
//! name = "vs060"                # 1..=64 of [A-Za-z0-9_-]: iceoryx2 services toptrack/<name>/state and …/command
//! urdf = "robot.urdf"           # the robot's dynamics for the TOPT law (required by --controller topt)
//! model_hash = "…64 hex…"       # optional; must equal the table's model hash when given
//!
//! [watchdog]
//! stale_cycles = 3              # 1 ..= 10000: no fresh state for this many cycles → stop
//! stop_stale_cycles = 3         # 1 ..= 10000: … and this many more while stopping → fault (safe state)
//! arm_timeout_ms = 2000         # 1 ..= 600000: no first state within this → fault
//! max_seq_gap = 0               # ≤ 1000000 tolerated missing sequence numbers between fresh states
//! q_min = [-3.1, …]             # optional, per joint, rad, finite within ±1000, q_min < q_max;
//! q_max = [3.1, …]              # default: the URDF's joint position limits (robot.urdf)
//! qd_max = [4.0, …]             # optional, rad/s in (0, 1000]; default: table velocity limits × velocity_margin
//! velocity_margin = 1.5         # 1 ..= 10
//! freeze_cycles = 20            # ≤ 100000: position bit-identical in this many consecutive fresh states …
//! freeze_min_speed = 0.05       # … while the drive reports |q̇| ≥ this (rad/s, (0, 1000]) → frozen joint, stop; 0 cycles = off
//! following_error_rad = 1.0     # (0, 100]: ‖q − p(s)‖ (and each |q_j − p_j(s)|) beyond this → path-preserving stop (exit 3); twice it while stopping → safe state (exit 4); default: the table's error radius when it was planned with --error-radius, else 1.0
//! following_error_joint_rad = [0.5, …]  # optional, per joint, (0, 100] rad: tighter windows for single joints
//! max_fallback_ticks = 500      # 1 ..= 10000 consecutive cycles outside the robust sets → stop
//! start_tolerance_rad = 0.2     # (0, 100]: refuse to arm when ‖q − p(0)‖ exceeds it (exit 2; move the arm to p(0) first); default: the table's error radius, else 0.2
//!
//! [stop]
//! hold_ms = 500                 # ≤ 600000: hold after the path end / a completed stop, then safe state and exit
//!
//! [law]
//! observer = true               # TOPT's disturbance observer (false: the thesis's law exactly)
//! observer_gain = 50.0          # its bandwidth K_O, 1/s, in (0, 1e6 / period_us]
//!
//! [can]                         # opaque here; parsed at load by the SocketCAN transport's CanConfig
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toptrack_core::tracking::supervision;

/// Which transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    /// iceoryx2 publish–subscribe.
    Iceoryx2,
    /// SocketCAN (CiA 402 / MIT), configured by `[can]`.
    Can,
    /// Scripted replay (tests only).
    Replay,
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Robot name; service names derive from it.
    pub name: String,
    /// URDF path: the dynamics of the computed-torque law.
    #[serde(default)]
    pub urdf: Option<PathBuf>,
    /// Expected model hash (64 hex digits).
    #[serde(default)]
    pub model_hash: Option<String>,
}

/// `[watchdog]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Watchdog {
    /// Cycles without a fresh state before the stop.
    pub stale_cycles: u32,
    /// Further cycles without a fresh state during the stop before the fault.
    pub stop_stale_cycles: u32,
    /// Time allowed for the first state.
    pub arm_timeout_ms: u64,
    /// Tolerated gap in sequence numbers.
    pub max_seq_gap: u64,
    /// Position lower limits, rad.
    pub q_min: Option<Vec<f64>>,
    /// Position upper limits, rad.
    pub q_max: Option<Vec<f64>>,
    /// Velocity magnitude limits, rad/s.
    pub qd_max: Option<Vec<f64>>,
    /// Factor on the table's velocity limits when `qd_max` is absent.
    pub velocity_margin: f64,
    /// Frozen-drive detection (0 = off): this many consecutive fresh states repeating a joint's
    /// position bit for bit while reporting `|q̇| ≥ freeze_min_speed` stop the robot. See
    /// [`Params::freeze_cycles`](crate::cycle::Params::freeze_cycles) for why the rule is sound.
    pub freeze_cycles: u32,
    /// The reported speed above which an unchanged position is a frozen drive, rad/s. Choose
    /// `freeze_min_speed · freeze_cycles · period` of at least a few encoder counts.
    pub freeze_min_speed: f64,
    /// Following-error window on `‖q − p(s)‖` and, where `following_error_joint_rad` is
    /// absent, on every `|q_j − p_j(s)|` \[rad\] (`core::tracking::supervision`); `None`:
    /// derived from the table ([`Watchdog::supervision`]).
    pub following_error_rad: Option<f64>,
    /// Per-joint following-error windows \[rad\].
    pub following_error_joint_rad: Option<Vec<f64>>,
    /// Consecutive fallback cycles that stop the run.
    pub max_fallback_ticks: u32,
    /// Largest `‖q − p(s_0)‖` at which the runner arms \[rad\]; `None`: derived from the
    /// table.
    pub start_tolerance_rad: Option<f64>,
}

impl Watchdog {
    /// The supervision's limits for a `DOF`-joint table (after [`Config::check_dof`]) whose
    /// robust sets cover a tracking error up to `error_radius_rad` (the table's coverage
    /// section; `None` for a table planned with a bare R): the keys given here, the others
    /// derived from that radius ([`SupervisionLimits::covering`]) or the core's defaults.
    ///
    /// [`SupervisionLimits::covering`]: toptrack_core::tracking::SupervisionLimits::covering
    #[must_use]
    pub fn supervision<const DOF: usize>(
        &self,
        error_radius_rad: Option<f64>,
    ) -> toptrack_core::tracking::SupervisionLimits<DOF> {
        use toptrack_core::tracking::SupervisionLimits;
        let base = error_radius_rad.map_or_else(
            SupervisionLimits::<DOF>::default,
            SupervisionLimits::covering,
        );
        let norm = self.following_error_rad.unwrap_or(base.norm_window_rad);
        let joint = |j: usize| {
            self.following_error_joint_rad
                .as_ref()
                .and_then(|v| v.get(j).copied())
                .or(self.following_error_rad)
                .unwrap_or(base.joint_window_rad[j])
        };
        SupervisionLimits {
            joint_window_rad: core::array::from_fn(joint),
            norm_window_rad: norm,
            max_fallback_ticks: self.max_fallback_ticks,
            start_tolerance_rad: self.start_tolerance_rad.unwrap_or(base.start_tolerance_rad),
        }
    }
}

impl Default for Watchdog {
    fn default() -> Self {
        Self {
            stale_cycles: 3,
            stop_stale_cycles: 3,
            arm_timeout_ms: 2000,
            max_seq_gap: 0,
            q_min: None,
            q_max: None,
            qd_max: None,
            velocity_margin: 1.5,
            freeze_cycles: 20,
            freeze_min_speed: 0.05,
            following_error_rad: None,
            following_error_joint_rad: None,
            max_fallback_ticks: supervision::DEFAULT_MAX_FALLBACK_TICKS,
            start_tolerance_rad: None,
        }
    }
}

/// `[stop]`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stop {
    /// Hold time after the end of the path or a completed stop, ms.
    pub hold_ms: u64,
}

impl Default for Stop {
    fn default() -> Self {
        Self { hold_ms: 500 }
    }
}

/// `[law]`: the TOPT law's disturbance observer
/// ([`toptrack_core::tracking::DisturbanceObserver`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Law {
    /// Estimate and compensate the unmodelled joint torque.
    pub observer: bool,
    /// The observer's bandwidth K_O \[1/s\].
    pub observer_gain: f64,
}

impl Default for Law {
    fn default() -> Self {
        Self {
            observer: true,
            observer_gain: toptrack_core::tracking::DEFAULT_OBSERVER_GAIN,
        }
    }
}

impl Law {
    /// The observer's gain, `None` when it is off.
    #[must_use]
    pub fn observer_gain(&self) -> Option<f64> {
        self.observer.then_some(self.observer_gain)
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Transport.
    pub transport: Transport,
    /// Loop period, µs.
    #[serde(default = "default_period")]
    pub period_us: u64,
    /// CPU to pin the RT thread to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (0 = none).
    #[serde(default = "default_priority")]
    pub priority: i32,
    /// `mlockall`.
    #[serde(default = "default_true")]
    pub lock_memory: bool,
    /// Log level.
    #[serde(default = "default_log_level")]
    pub log_level: String,
    /// Metrics JSON output path.
    #[serde(default)]
    pub metrics: Option<PathBuf>,
    /// Stop after this many cycles (0 = unlimited).
    #[serde(default)]
    pub max_cycles: u64,
    /// Record the first this many cycles' tracking trace into the metrics JSON (0 = none).
    #[serde(default)]
    pub trace_cycles: usize,
    /// Wait for a lockstep simulated robot ([`Params::lockstep`](crate::cycle::Params::lockstep)).
    #[serde(default)]
    pub lockstep: bool,
    /// `[robot]`.
    pub robot: Robot,
    /// `[watchdog]`.
    #[serde(default)]
    pub watchdog: Watchdog,
    /// `[stop]`.
    #[serde(default)]
    pub stop: Stop,
    /// `[law]`.
    #[serde(default)]
    pub law: Law,
    /// `[can]`, for the SocketCAN transport.
    #[serde(default)]
    pub can: Option<toml::Table>,
}

/// `period_us`: 50 µs (20 kHz) to 1 s.
pub const PERIOD_US: std::ops::RangeInclusive<u64> = 50..=1_000_000;
/// `cpu`: the largest CPU index `sched_setaffinity` can name (`CPU_SETSIZE` − 1); the machine's
/// own count is checked at start-up.
pub const MAX_CPU: usize = 1023;
/// `trace_cycles`: at most 10 min at 1 kHz (32 bytes per cycle, ≈ 19 MB).
pub const MAX_TRACE_CYCLES: usize = 600_000;
/// `watchdog.stale_cycles`, `watchdog.stop_stale_cycles`.
pub const WATCHDOG_CYCLES: std::ops::RangeInclusive<u32> = 1..=10_000;
/// `watchdog.arm_timeout_ms`: up to 10 min.
pub const TIMEOUT_MS: std::ops::RangeInclusive<u64> = 1..=600_000;
/// `watchdog.max_seq_gap`.
pub const MAX_SEQ_GAP: u64 = 1_000_000;
/// `watchdog.freeze_cycles` (0 = off).
pub const MAX_FREEZE_CYCLES: u32 = 100_000;
/// `watchdog.velocity_margin`: a factor ≥ 1 on the table's limits (below 1 the planned motion
/// itself would trip the watchdog), at most 10 (beyond that the check means nothing).
pub const VELOCITY_MARGIN: std::ops::RangeInclusive<f64> = 1.0..=10.0;
/// The largest joint speed a config may name \[rad/s\] (`qd_max`, `freeze_min_speed`).
pub const MAX_SPEED: f64 = 1000.0;
/// The largest joint position a config may name \[rad or m\] (`q_min`, `q_max`).
pub const MAX_POSITION: f64 = 1000.0;
/// `stop.hold_ms`: up to 10 min.
pub const MAX_HOLD_MS: u64 = 600_000;
/// The longest robot name (iceoryx2 service names `toptrack/<name>/…`).
pub const MAX_NAME_LEN: usize = 64;

/// A number for messages: `1e308`, not 309 digits (exponent form outside [1e-4, 1e9)).
#[must_use]
pub fn short_number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `value` of `key` must lie in `range` (`unit` in the message).
fn in_range<T: PartialOrd + core::fmt::Display>(
    key: &str,
    value: T,
    range: std::ops::RangeInclusive<T>,
    unit: &str,
) -> Result<(), ConfigError> {
    if range.contains(&value) {
        return Ok(());
    }
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    Err(err(
        key,
        format!(
            "{value}{unit} is outside {}..={}",
            range.start(),
            range.end()
        ),
    ))
}

/// Every entry of the per-joint list `key` passes `ok` (`what` says the range), and the list
/// has at most [`MAX_DOF`](crate::messages::MAX_DOF) entries.
fn check_list(
    key: &str,
    v: &[f64],
    ok: impl Fn(f64) -> bool,
    what: &str,
) -> Result<(), ConfigError> {
    let max = crate::messages::MAX_DOF;
    if v.is_empty() || v.len() > max {
        return Err(err(
            key,
            format!("has {} entries: give one per joint (1..={max})", v.len()),
        ));
    }
    if let Some(j) = v.iter().position(|&x| !ok(x)) {
        return Err(err(key, format!("joint {j}: {} is not {what}", v[j])));
    }
    Ok(())
}

/// A robot name (`robot.name`, `sim-robot --robot-name`): 1..=[`MAX_NAME_LEN`] characters of
/// `[A-Za-z0-9_-]` (it becomes part of iceoryx2 service names).
///
/// # Errors
/// Names `key` and the rule.
pub fn check_robot_name(key: &str, name: &str) -> Result<(), ConfigError> {
    if name.is_empty()
        || name.len() > MAX_NAME_LEN
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-".contains(c))
    {
        return Err(err(
            key,
            format!(
                "`{name}` must be 1..={MAX_NAME_LEN} characters of [A-Za-z0-9_-] (it names the \
                 iceoryx2 services toptrack/<name>/state and …/command)"
            ),
        ));
    }
    Ok(())
}

/// serde's "missing field `x`" as a message that says what to add.
fn missing_field(msg: &str) -> Option<ConfigError> {
    let field = msg.strip_prefix("missing field `")?.split('`').next()?;
    Some(match field {
        "robot" => err(
            "robot",
            "the [robot] section is missing: add\n[robot]\nname = \"<robot name>\"\nurdf = \
             \"<robot.urdf>\"",
        ),
        "transport" => err(
            "transport",
            "missing: add transport = \"iceoryx2\" (or \"can\" with a [can] section) at the top",
        ),
        other => err(other, format!("missing: add `{other} = …`")),
    })
}

const fn default_period() -> u64 {
    1000
}
const fn default_priority() -> i32 {
    80
}
const fn default_true() -> bool {
    true
}
fn default_log_level() -> String {
    "info".into()
}

/// A configuration error, naming the key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted key (`watchdog.stale_cycles`), or `""` for whole-file errors.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.key.is_empty() {
            write!(f, "config: {}", self.message)
        } else {
            write!(f, "config key `{}`: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for ConfigError {}

fn err(key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        key: key.into(),
        message: message.into(),
    }
}

impl Config {
    /// Parse and validate TOML text.
    ///
    /// # Errors
    /// Syntax errors, unknown keys, wrong types (toml's message names the key and line), and
    /// [`Config::validate`] failures.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let cfg: Self = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            if let Some(missing) = missing_field(&msg) {
                return missing;
            }
            let key = match e.span() {
                Some(span) => key_at(text, span.start),
                None => String::new(),
            };
            err(&key, msg)
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read a file (a regular file of at most
    /// [`InputKind::RunnerConfig`](crate::files::InputKind)'s size limit).
    ///
    /// # Errors
    /// I/O (key `""`) or parse errors.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = crate::files::read_text(path, crate::files::InputKind::RunnerConfig)
            .map_err(|e| err("", e.to_string()))?;
        Self::from_toml(&text)
    }

    /// Range checks that serde cannot express.
    ///
    /// # Errors
    /// The first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_range("period_us", self.period_us, PERIOD_US, "µs")?;
        if let Some(cpu) = self.cpu {
            in_range("cpu", cpu, 0..=MAX_CPU, "")?;
        }
        if !(0..=99).contains(&self.priority) {
            return Err(err(
                "priority",
                format!("{} is outside 0..=99 (0 = no SCHED_FIFO)", self.priority),
            ));
        }
        if parse_level(&self.log_level).is_none() {
            return Err(err(
                "log_level",
                format!(
                    "`{}` is not one of off|error|warn|info|debug|trace",
                    self.log_level
                ),
            ));
        }
        if let Some(m) = &self.metrics
            && m.as_os_str().is_empty()
        {
            return Err(err("metrics", "is empty: give a file path or leave it out"));
        }
        in_range(
            "trace_cycles",
            self.trace_cycles,
            0..=MAX_TRACE_CYCLES,
            "cycles",
        )?;
        check_robot_name("robot.name", &self.robot.name)?;
        if let Some(u) = &self.robot.urdf
            && u.as_os_str().is_empty()
        {
            return Err(err("robot.urdf", "is empty: give the URDF's path"));
        }
        if let Some(h) = &self.robot.model_hash
            && parse_hash(h).is_none()
        {
            return Err(err("robot.model_hash", "must be 64 hex digits"));
        }
        let w = &self.watchdog;
        in_range(
            "watchdog.stale_cycles",
            w.stale_cycles,
            WATCHDOG_CYCLES,
            "cycles",
        )?;
        in_range(
            "watchdog.stop_stale_cycles",
            w.stop_stale_cycles,
            WATCHDOG_CYCLES,
            "cycles",
        )?;
        in_range(
            "watchdog.arm_timeout_ms",
            w.arm_timeout_ms,
            TIMEOUT_MS,
            "ms",
        )?;
        in_range("watchdog.max_seq_gap", w.max_seq_gap, 0..=MAX_SEQ_GAP, "")?;
        in_range(
            "watchdog.freeze_cycles",
            w.freeze_cycles,
            0..=MAX_FREEZE_CYCLES,
            "cycles",
        )?;
        if !VELOCITY_MARGIN.contains(&w.velocity_margin) {
            return Err(err(
                "watchdog.velocity_margin",
                format!(
                    "{} is outside [{}, {}] (a factor on the table's velocity limits)",
                    short_number(w.velocity_margin),
                    VELOCITY_MARGIN.start(),
                    VELOCITY_MARGIN.end()
                ),
            ));
        }
        if !(w.freeze_min_speed > 0.0 && w.freeze_min_speed <= MAX_SPEED) {
            return Err(err(
                "watchdog.freeze_min_speed",
                format!(
                    "{} is outside (0, {MAX_SPEED}] rad/s (set watchdog.freeze_cycles = 0 to turn \
                     freeze detection off)",
                    short_number(w.freeze_min_speed)
                ),
            ));
        }
        for (key, v) in [("watchdog.q_min", &w.q_min), ("watchdog.q_max", &w.q_max)] {
            if let Some(v) = v {
                check_list(
                    key,
                    v,
                    |x| x.is_finite() && x.abs() <= MAX_POSITION,
                    &format!("finite, within ±{MAX_POSITION} rad"),
                )?;
            }
        }
        if let Some(v) = &w.qd_max {
            check_list(
                "watchdog.qd_max",
                v,
                |x| x > 0.0 && x <= MAX_SPEED,
                &format!("in (0, {MAX_SPEED}] rad/s"),
            )?;
        }
        for (key, v) in [
            ("watchdog.following_error_rad", w.following_error_rad),
            ("watchdog.start_tolerance_rad", w.start_tolerance_rad),
        ] {
            let Some(v) = v else { continue };
            if !(v > 0.0 && v <= supervision::MAX_WINDOW_RAD) {
                return Err(err(
                    key,
                    format!(
                        "{} is outside (0, {}] rad",
                        short_number(v),
                        supervision::MAX_WINDOW_RAD
                    ),
                ));
            }
        }
        if let Some(v) = &w.following_error_joint_rad {
            check_list(
                "watchdog.following_error_joint_rad",
                v,
                |x| x > 0.0 && x <= supervision::MAX_WINDOW_RAD,
                &format!("in (0, {}] rad", supervision::MAX_WINDOW_RAD),
            )?;
        }
        in_range(
            "watchdog.max_fallback_ticks",
            w.max_fallback_ticks,
            1..=supervision::MAX_FALLBACK_TICKS,
            "cycles",
        )?;
        in_range("stop.hold_ms", self.stop.hold_ms, 0..=MAX_HOLD_MS, "ms")?;
        // K_O dt ≤ 1: above it the discrete observer overshoots.
        let max_gain = 1e6 / self.period_us as f64;
        let gain = self.law.observer_gain;
        if !(gain.is_finite() && gain > 0.0 && gain <= max_gain) {
            return Err(err(
                "law.observer_gain",
                format!(
                    "{} is outside (0, {}] 1/s (1/period; set law.observer = false to turn the \
                     observer off)",
                    short_number(gain),
                    short_number(max_gain)
                ),
            ));
        }
        match (self.transport, &self.can) {
            (Transport::Can, None) => {
                return Err(err("can", "transport = \"can\" needs a [can] section"));
            }
            (Transport::Iceoryx2 | Transport::Replay, Some(_)) => {
                return Err(err(
                    "can",
                    "a [can] section applies only to transport = \"can\": remove it or set \
                     transport = \"can\"",
                ));
            }
            _ => {}
        }
        Ok(())
    }

    /// Per-joint checks once the table's DOF is known.
    ///
    /// # Errors
    /// A per-joint array of the wrong length, or `q_min > q_max`.
    pub fn check_dof(&self, dof: usize) -> Result<(), ConfigError> {
        let w = &self.watchdog;
        for (key, v) in [
            ("watchdog.q_min", &w.q_min),
            ("watchdog.q_max", &w.q_max),
            ("watchdog.qd_max", &w.qd_max),
            (
                "watchdog.following_error_joint_rad",
                &w.following_error_joint_rad,
            ),
        ] {
            if let Some(v) = v
                && v.len() != dof
            {
                return Err(err(
                    key,
                    format!("has {} entries, the table has {dof} joints", v.len()),
                ));
            }
        }
        if let (Some(lo), Some(hi)) = (&w.q_min, &w.q_max)
            && let Some(j) = (0..dof).find(|&j| lo[j] >= hi[j])
        {
            return Err(err(
                "watchdog.q_min",
                format!("joint {j}: q_min {} is not below q_max {}", lo[j], hi[j]),
            ));
        }
        Ok(())
    }

    /// The log level as a filter.
    #[must_use]
    pub fn level(&self) -> log::LevelFilter {
        parse_level(&self.log_level).unwrap_or(log::LevelFilter::Info)
    }
}

/// `off|error|warn|info|debug|trace`.
#[must_use]
pub fn parse_level(s: &str) -> Option<log::LevelFilter> {
    s.parse().ok()
}

/// 64 hex digits → 32 bytes.
#[must_use]
pub fn parse_hash(s: &str) -> Option<[u8; 32]> {
    let b = s.as_bytes();
    if b.len() != 64 {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

/// Best-effort dotted key for a byte offset: the innermost `[table]` header above it plus the
/// `key =` on its line.
fn key_at(text: &str, offset: usize) -> String {
    let upto = text.get(..offset.min(text.len())).unwrap_or("");
    let mut table = "";
    for line in upto.lines() {
        let t = line.trim();
        if t.starts_with('[') && t.ends_with(']') {
            table = t.trim_matches(|c| c == '[' || c == ']').trim();
        }
    }
    let line_start = upto.rfind('\n').map_or(0, |i| i + 1);
    let line = text
        .get(line_start..)
        .and_then(|l| l.lines().next())
        .unwrap_or("");
    let key = line
        .split('=')
        .next()
        .map(str::trim)
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    match (table.is_empty(), key) {
        (_, None) => table.to_string(),
        (true, Some(k)) => k.to_string(),
        (false, Some(k)) => format!("{table}.{k}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = "transport = \"iceoryx2\"\n[robot]\nname = \"vs060\"\n";

    #[test]
    fn minimal_has_defaults() {
        let c = Config::from_toml(MIN).unwrap();
        assert_eq!(c.period_us, 1000);
        assert_eq!(c.watchdog.stale_cycles, 3);
        assert_eq!(c.priority, 80);
        assert_eq!(c.stop.hold_ms, 500);
        assert_eq!(
            (c.watchdog.freeze_cycles, c.watchdog.freeze_min_speed),
            (20, 0.05)
        );
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Config::from_toml(&format!("{MIN}[watchdog]\nstale_cycle = 3\n")).unwrap_err();
        assert!(e.to_string().contains("stale_cycle"), "{e}");
        assert_eq!(e.key, "watchdog.stale_cycle");
    }

    #[test]
    fn wrong_type_is_named() {
        let e = Config::from_toml(
            "transport = \"iceoryx2\"\nperiod_us = \"fast\"\n[robot]\nname = \"r\"\n",
        )
        .unwrap_err();
        assert_eq!(e.key, "period_us", "{e}");
    }

    #[test]
    fn bad_values_name_their_key() {
        let cases = [
            (
                format!("{MIN}[watchdog]\nstale_cycles = 0\n"),
                "watchdog.stale_cycles",
            ),
            (
                MIN.replace("transport", "period_us = 10\ntransport"),
                "period_us",
            ),
            (
                MIN.replace("transport", "priority = 120\ntransport"),
                "priority",
            ),
            (
                MIN.replace("transport", "log_level = \"loud\"\ntransport"),
                "log_level",
            ),
            (MIN.replace("vs060", "a/b"), "robot.name"),
            (MIN.replace("iceoryx2", "can"), "can"),
            (
                format!("{MIN}[watchdog]\nfreeze_min_speed = 0.0\n"),
                "watchdog.freeze_min_speed",
            ),
            (
                format!("{MIN}[law]\nobserver_gain = 0.0\n"),
                "law.observer_gain",
            ),
            // Above 1/period (1000 1/s at the default 1 ms).
            (
                format!("{MIN}[law]\nobserver_gain = 1000.5\n"),
                "law.observer_gain",
            ),
            (
                format!("{MIN}[law]\nobserver_gain = nan\n"),
                "law.observer_gain",
            ),
            (
                format!("{MIN}[watchdog]\nfollowing_error_rad = 0.0\n"),
                "watchdog.following_error_rad",
            ),
            (
                format!("{MIN}[watchdog]\nstart_tolerance_rad = 1e9\n"),
                "watchdog.start_tolerance_rad",
            ),
            (
                format!("{MIN}[watchdog]\nmax_fallback_ticks = 0\n"),
                "watchdog.max_fallback_ticks",
            ),
            (
                format!("{MIN}[watchdog]\nfollowing_error_joint_rad = [0.5, -1.0]\n"),
                "watchdog.following_error_joint_rad",
            ),
        ];
        for (text, key) in cases {
            let e = Config::from_toml(&text).unwrap_err();
            assert_eq!(e.key, key, "{text}: {e}");
        }
        let c = Config::from_toml(&format!("{MIN}[watchdog]\nq_min = [0.0]\n")).unwrap();
        assert_eq!(c.check_dof(2).unwrap_err().key, "watchdog.q_min");
        // Supervision: defaults of the core; a per-joint window overrides the norm's per joint.
        let sup = Config::from_toml(MIN)
            .unwrap()
            .watchdog
            .supervision::<2>(None);
        assert_eq!(sup, toptrack_core::tracking::SupervisionLimits::default());
        // A table that covers ‖e‖ ≤ 0.05: its radius where runner.toml is silent.
        let sup = Config::from_toml(MIN)
            .unwrap()
            .watchdog
            .supervision::<2>(Some(0.05));
        assert_eq!(
            (
                sup.joint_window_rad,
                sup.norm_window_rad,
                sup.start_tolerance_rad
            ),
            ([0.05; 2], 0.05, 0.05)
        );
        let given = Config::from_toml(&format!("{MIN}[watchdog]\nstart_tolerance_rad = 0.3\n"))
            .unwrap()
            .watchdog
            .supervision::<2>(Some(0.05));
        assert_eq!(
            (given.norm_window_rad, given.start_tolerance_rad),
            (0.05, 0.3)
        );
        let c = Config::from_toml(&format!(
            "{MIN}[watchdog]\nfollowing_error_rad = 0.8\nfollowing_error_joint_rad = [0.3, 0.5]\n"
        ))
        .unwrap();
        let sup = c.watchdog.supervision::<2>(Some(0.05));
        assert_eq!(
            (sup.joint_window_rad, sup.norm_window_rad),
            ([0.3, 0.5], 0.8)
        );
        assert_eq!(
            c.check_dof(3).unwrap_err().key,
            "watchdog.following_error_joint_rad"
        );
        // The observer: on by default; off leaves the gain unused; 1/period is accepted.
        assert_eq!(
            Config::from_toml(MIN).unwrap().law.observer_gain(),
            Some(toptrack_core::tracking::DEFAULT_OBSERVER_GAIN)
        );
        let off = Config::from_toml(&format!("{MIN}[law]\nobserver = false\n")).unwrap();
        assert_eq!(off.law.observer_gain(), None);
        let fast = Config::from_toml(&format!("{MIN}[law]\nobserver_gain = 1000.0\n")).unwrap();
        assert_eq!(fast.law.observer_gain(), Some(1000.0));
    }

    #[test]
    fn every_key_is_range_checked_at_load() {
        let cases = [
            (
                "",
                "[watchdog]\narm_timeout_ms = 18446744073710",
                "watchdog.arm_timeout_ms",
            ),
            ("", "[stop]\nhold_ms = 18446744073710", "stop.hold_ms"),
            ("", "[watchdog]\nqd_max = [-1.0]", "watchdog.qd_max"),
            ("", "[watchdog]\nqd_max = [0.0]", "watchdog.qd_max"),
            ("", "[watchdog]\nq_min = [inf]", "watchdog.q_min"),
            (
                "",
                "[watchdog]\nvelocity_margin = 1e308",
                "watchdog.velocity_margin",
            ),
            (
                "",
                "[watchdog]\nstale_cycles = 10001",
                "watchdog.stale_cycles",
            ),
            (
                "",
                "[watchdog]\nfreeze_cycles = 100001",
                "watchdog.freeze_cycles",
            ),
            ("", "[can]\nbuses = []", "can"),
            ("trace_cycles = 100000000000\n", "", "trace_cycles"),
            ("cpu = 1024\n", "", "cpu"),
            ("metrics = \"\"\n", "", "metrics"),
        ];
        for (top, rest, key) in cases {
            let text = format!("{top}{MIN}{rest}\n");
            let e = Config::from_toml(&text).unwrap_err();
            assert_eq!(e.key, key, "{text}: {e}");
        }
        let e = Config::from_toml(&format!("{MIN}[watchdog]\nvelocity_margin = 1e308\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("1e308") && e.contains("[1, 10]"), "{e}");
        let e = Config::from_toml("transport = \"iceoryx2\"\n").unwrap_err();
        assert_eq!(e.key, "robot", "{e}");
        assert!(e.to_string().contains("[robot] section is missing"), "{e}");
        let c = Config::from_toml(&format!(
            "{MIN}[watchdog]\nq_min = [1.0, 0.0]\nq_max = [1.0, 1.0]\n"
        ))
        .unwrap();
        assert!(c.check_dof(2).unwrap_err().message.contains("not below"));
    }

    #[test]
    fn can_section_is_opaque() {
        let c = Config::from_toml("transport = \"can\"\n[robot]\nname = \"r\"\n[can]\nbuses = [\"can0\"]\n[can.joint0]\nnode = 1\n")
            .unwrap();
        assert!(c.can.unwrap().contains_key("joint0"));
    }

    #[test]
    fn hash_parses() {
        assert_eq!(parse_hash(&"ab".repeat(32)), Some([0xab; 32]));
        assert_eq!(parse_hash("ab"), None);
    }
}
