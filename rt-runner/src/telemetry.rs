//! Timing metrics (fixed-bucket histograms, allocated once before the loop) and the RT-safe
//! logger: the `log` facade formats into a fixed-size buffer and pushes it onto a lock-free
//! bounded queue; a non-RT thread drains it to stderr.

use core::fmt::Write as _;
use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use serde::Serialize;
use toptrack_core::path::Path;
use toptrack_core::tracking::{StartRefused, Trip};

use crate::controller::{ControlOutput, Controller, JointSample};

/// Fine buckets: 0–100 µs at 50 ns.
const FINE_NS: u64 = 50;
const FINE_N: usize = 2000;
/// Coarse buckets: 100 µs–100 ms at 10 µs.
const COARSE_NS: u64 = 10_000;
const COARSE_N: usize = 9990;
const FINE_END: u64 = FINE_NS * FINE_N as u64;

/// A histogram of durations in ns: 50 ns resolution below 100 µs, 10 µs up to 100 ms, then one
/// overflow bucket; exact count, sum and max. Recording is O(1) and never allocates.
#[derive(Clone)]
pub struct Histogram {
    buckets: Box<[u32]>,
    count: u64,
    sum_ns: u128,
    max_ns: u64,
}

impl core::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Histogram {:?}", self.summary())
    }
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// Percentiles of a [`Histogram`], in µs (bucket upper edges, so conservative).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Number of samples.
    pub count: u64,
    /// Mean, µs.
    pub mean: f64,
    /// Median, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// 99.9th percentile, µs.
    pub p999: f64,
    /// Maximum (exact), µs.
    pub max: f64,
}

impl Histogram {
    /// Empty histogram (allocates its buckets: call before the loop).
    #[must_use]
    pub fn new() -> Self {
        Self {
            buckets: vec![0; FINE_N + COARSE_N + 1].into_boxed_slice(),
            count: 0,
            sum_ns: 0,
            max_ns: 0,
        }
    }

    fn index(ns: u64) -> usize {
        if ns < FINE_END {
            (ns / FINE_NS) as usize
        } else {
            let c = ((ns - FINE_END) / COARSE_NS) as usize;
            FINE_N + c.min(COARSE_N)
        }
    }

    fn upper_edge_ns(i: usize) -> u64 {
        if i < FINE_N {
            (i as u64 + 1) * FINE_NS
        } else {
            FINE_END + (i - FINE_N) as u64 * COARSE_NS + COARSE_NS
        }
    }

    /// Record one duration.
    pub fn record(&mut self, ns: u64) {
        if let Some(b) = self.buckets.get_mut(Self::index(ns)) {
            *b = b.saturating_add(1);
        }
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of samples.
    #[must_use]
    pub const fn count(&self) -> u64 {
        self.count
    }

    /// Exact maximum, ns.
    #[must_use]
    pub const fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The `q`-quantile (0..=1) in ns: upper edge of the bucket holding it, capped at the max.
    #[must_use]
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0u64;
        for (i, &b) in self.buckets.iter().enumerate() {
            seen += u64::from(b);
            if seen >= rank {
                return Self::upper_edge_ns(i).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// p50/p99/p99.9/max in µs.
    #[must_use]
    pub fn summary(&self) -> Summary {
        let us = |ns: u64| ns as f64 / 1e3;
        Summary {
            count: self.count,
            mean: if self.count == 0 {
                0.0
            } else {
                self.sum_ns as f64 / self.count as f64 / 1e3
            },
            p50: us(self.quantile_ns(0.5)),
            p99: us(self.quantile_ns(0.99)),
            p999: us(self.quantile_ns(0.999)),
            max: us(self.max_ns),
        }
    }
}

/// The loop's timing metrics.
#[derive(Debug, Clone, Default)]
pub struct Metrics {
    /// Wake-up time − deadline.
    pub wakeup_jitter: Histogram,
    /// Wake-up → command sent.
    pub compute: Histogram,
    /// Wake-up to wake-up (nominally the period).
    pub cycle_period: Histogram,
    /// Joint-state stamp (robot side) → command sent: the end-to-end latency through the runner.
    pub end_to_end: Histogram,
    /// Cycles that finished after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped because of overruns.
    pub missed_deadlines: u64,
    /// Cycles run.
    pub cycles: u64,
}

/// JSON form of [`Metrics`] (µs).
#[derive(Debug, Clone, Serialize)]
pub struct MetricsReport {
    /// Cycles run.
    pub cycles: u64,
    /// Overruns.
    pub overruns: u64,
    /// Deadlines skipped.
    pub missed_deadlines: u64,
    /// Wake-up jitter.
    pub jitter_us: Summary,
    /// Compute time.
    pub compute_us: Summary,
    /// Wake-to-wake period.
    pub period_us: Summary,
    /// End-to-end latency.
    pub end_to_end_us: Summary,
}

impl Metrics {
    /// All histograms empty (allocates: call before the loop).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Summaries for printing / JSON.
    #[must_use]
    pub fn report(&self) -> MetricsReport {
        MetricsReport {
            cycles: self.cycles,
            overruns: self.overruns,
            missed_deadlines: self.missed_deadlines,
            jitter_us: self.wakeup_jitter.summary(),
            compute_us: self.compute.summary(),
            period_us: self.cycle_period.summary(),
            end_to_end_us: self.end_to_end.summary(),
        }
    }
}

impl core::fmt::Display for MetricsReport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        writeln!(
            f,
            "cycles {}  overruns {}  missed deadlines {}",
            self.cycles, self.overruns, self.missed_deadlines
        )?;
        writeln!(
            f,
            "{:<14} {:>9} {:>9} {:>9} {:>9}   (µs)",
            "", "p50", "p99", "p99.9", "max"
        )?;
        for (name, s) in [
            ("wake jitter", &self.jitter_us),
            ("compute", &self.compute_us),
            ("period", &self.period_us),
            ("end-to-end", &self.end_to_end_us),
        ] {
            writeln!(
                f,
                "{name:<14} {:>9.2} {:>9.2} {:>9.2} {:>9.2}",
                s.p50, s.p99, s.p999, s.max
            )?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Logger

/// Capacity of one log line (longer lines are truncated).
pub const LOG_LINE: usize = 192;

/// One queued log line.
#[derive(Debug)]
pub struct LogLine {
    /// Level.
    pub level: log::Level,
    /// `module_path` (static) or "?".
    pub target: &'static str,
    /// The formatted message.
    pub text: heapless::String<LOG_LINE>,
}

// heapless deprecates `mpmc::Queue::new` because a producer pre-empted mid-operation can make
// other enqueues *fail* (never block) until it resumes. For log lines that is the right trade:
// the RT thread never waits, a line is at worst dropped and counted.
#[expect(deprecated)]
static QUEUE: heapless::mpmc::Queue<LogLine, 128> = heapless::mpmc::Queue::new();
static DROPPED: AtomicU64 = AtomicU64::new(0);
static LOGGER: RtLogger = RtLogger;
static INIT: std::sync::Once = std::sync::Once::new();

/// The `log` backend: formats into a fixed buffer (no allocation) and enqueues lock-free;
/// when the queue is full the line is dropped and counted.
#[derive(Debug)]
pub struct RtLogger;

impl log::Log for RtLogger {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record<'_>) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let mut text = heapless::String::new();
        // Overflow truncates (write! stops at the first chunk that does not fit).
        let _ = write!(text, "{}", record.args());
        let line = LogLine {
            level: record.level(),
            target: record.module_path_static().unwrap_or("?"),
            text,
        };
        if QUEUE.enqueue(line).is_err() {
            DROPPED.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn flush(&self) {}
}

/// Lines dropped because the queue was full.
#[must_use]
pub fn dropped_lines() -> u64 {
    DROPPED.load(Ordering::Relaxed)
}

/// Install [`RtLogger`] as the `log` backend (once per process) and set the level.
pub fn init_logger(level: log::LevelFilter) {
    INIT.call_once(|| {
        let _ = log::set_logger(&LOGGER);
    });
    log::set_max_level(level);
}

/// Pop one queued line (the drain thread; also for tests).
#[must_use]
pub fn pop_line() -> Option<LogLine> {
    QUEUE.dequeue()
}

/// The non-RT thread that prints queued lines to stderr. Stop it with [`LogDrain::finish`].
#[derive(Debug)]
pub struct LogDrain {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

fn print_line(l: &LogLine) {
    eprintln!(
        "[{:<5} {}] {}",
        l.level,
        l.target.trim_start_matches("toptrack_rt::"),
        l.text
    );
}

impl LogDrain {
    /// Spawn the drain thread (`toptrack-log`, normal priority).
    ///
    /// # Errors
    /// If the thread cannot be spawned.
    pub fn spawn() -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name("toptrack-log".into())
            .spawn(move || {
                while !s.load(Ordering::Acquire) {
                    match QUEUE.dequeue() {
                        Some(l) => print_line(&l),
                        None => std::thread::sleep(Duration::from_millis(2)),
                    }
                }
                while let Some(l) = QUEUE.dequeue() {
                    print_line(&l);
                }
            })?;
        Ok(Self {
            stop,
            handle: Some(handle),
        })
    }

    /// Drain what is left and join the thread.
    pub fn finish(mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        let d = dropped_lines();
        if d > 0 {
            eprintln!("[WARN  telemetry] {d} log lines dropped (queue full)");
        }
    }
}

/// Measures the tracking error `‖q − p(s)‖` of any [`Controller`] by wrapping it: before each
/// step, the measured `q` against the path point of the path position the law had reached
/// (its last output's `s`, the path start before the first step) — the figure `toptrack
/// simulate` reports as the max error (thesis §6.4, Fig. 6.3A). RT-safe: one path evaluation
/// per cycle, no allocation.
#[derive(Debug, Clone)]
pub struct TrackingErrorProbe<const DOF: usize, C, P> {
    /// The wrapped law.
    pub inner: C,
    path: P,
    cursor: usize,
    s: f64,
    dt_s: f64,
    sd: f64,
    ticks: u64,
    summary: TrackingSummary,
    trace: Vec<TraceSample>,
}

/// One controller step of the trace, at its start (as `toptrack simulate`'s plots).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TraceSample {
    /// Time since the first step \[s\] (steps × period).
    pub t: f64,
    /// Path position s.
    pub s: f64,
    /// Path velocity ṡ \[1/s\].
    pub sd: f64,
    /// ‖q − p(s)‖ \[rad\].
    pub error_rad: f64,
}

/// What [`TrackingErrorProbe`] measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TrackingSummary {
    /// Max over every controller step (tracking and stop) of `‖q − p(s)‖` \[rad\].
    pub max_error_rad: f64,
    /// `‖q − p(s)‖` at the last step \[rad\].
    pub final_error_rad: f64,
    /// Tracking steps × the period, up to and including the one that finished the path \[s\].
    pub duration_s: f64,
    /// Tracking steps.
    pub tracking_steps: u64,
}

impl<const DOF: usize, C: Controller<DOF>, P: Path<DOF>> TrackingErrorProbe<DOF, C, P> {
    /// Wrap `inner`; `path` is the table's path, `dt_s` the nominal period; the first
    /// `trace_cycles` steps are kept for [`TrackingErrorProbe::trace`] (allocated here, once).
    pub fn new(inner: C, path: P, dt_s: f64, trace_cycles: usize) -> Self {
        let s = path.s_range().0;
        Self {
            inner,
            path,
            cursor: 0,
            s,
            dt_s,
            sd: 0.0,
            ticks: 0,
            summary: TrackingSummary::default(),
            trace: Vec::with_capacity(trace_cycles),
        }
    }

    /// The recorded steps (tracking and stop), at most `trace_cycles`.
    pub fn trace(&self) -> &[TraceSample] {
        &self.trace
    }

    /// The figures so far.
    pub const fn summary(&self) -> TrackingSummary {
        self.summary
    }

    fn record(&mut self, q: &[f64; DOF]) {
        // The law holds p(s) at the ends of the path (an overshoot past s_N is not extrapolated).
        let (s0, s1) = self.path.s_range();
        let p = self
            .path
            .eval_with_cursor(self.s.clamp(s0, s1), &mut self.cursor);
        let e = q
            .iter()
            .zip(&p.q)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        self.summary.final_error_rad = e;
        // Within the capacity reserved in `new`: never reallocates.
        if self.trace.len() < self.trace.capacity() {
            self.trace.push(TraceSample {
                t: self.ticks as f64 * self.dt_s,
                s: self.s,
                sd: self.sd,
                error_rad: e,
            });
        }
        self.ticks += 1;
        // NaN-safe: a non-finite error (the runner faults on it anyway) is kept visible.
        if e.is_nan() || e > self.summary.max_error_rad {
            self.summary.max_error_rad = e;
        }
    }
}

impl<const DOF: usize, C: Controller<DOF>, P: Path<DOF>> Controller<DOF>
    for TrackingErrorProbe<DOF, C, P>
{
    fn start(&mut self, state: &JointSample<DOF>) {
        self.s = self.path.s_range().0;
        self.sd = 0.0;
        self.cursor = 0;
        self.inner.start(state);
    }

    fn check_start(&self, state: &JointSample<DOF>) -> Result<(), StartRefused> {
        self.inner.check_start(state)
    }

    fn trip(&self) -> Option<Trip> {
        self.inner.trip()
    }

    fn step(&mut self, state: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF> {
        self.record(&state.q);
        let out = self.inner.step(state, dt);
        (self.s, self.sd) = (out.s, out.sd);
        self.summary.tracking_steps += 1;
        self.summary.duration_s = self.summary.tracking_steps as f64 * self.dt_s;
        out
    }

    fn stop_step(&mut self, state: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF> {
        self.record(&state.q);
        let out = self.inner.stop_step(state, dt);
        (self.s, self.sd) = (out.s, out.sd);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_percentiles() {
        let mut h = Histogram::new();
        for i in 1..=1000u64 {
            h.record(i * 1000); // 1..1000 µs
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert!((s.p50 - 500.0).abs() <= 10.0, "{s:?}");
        assert!((s.p99 - 990.0).abs() <= 10.0, "{s:?}");
        assert!((s.max - 1000.0).abs() < 1e-9);
        h.record(10_000_000_000); // overflow bucket
        assert_eq!(h.max_ns(), 10_000_000_000);
    }

    #[test]
    fn fine_resolution_below_100us() {
        let mut h = Histogram::new();
        for _ in 0..100 {
            h.record(3_210);
        }
        assert_eq!(h.quantile_ns(0.5), 3_210); // capped at max
        h.record(5_000);
        assert_eq!(h.quantile_ns(0.5), 3_250);
    }

    /// p(s) = (s, 2s) on s ∈ [0, 1].
    struct Line;
    impl Path<2> for Line {
        fn s_range(&self) -> (f64, f64) {
            (0.0, 1.0)
        }
        fn eval(&self, s: f64) -> toptrack_core::path::PathPoint<2> {
            toptrack_core::path::PathPoint {
                q: [s, 2.0 * s],
                ..toptrack_core::path::PathPoint::ZERO
            }
        }
    }

    #[test]
    fn probe_measures_against_the_previous_path_position() {
        // PdHold reports s = steps / 4: the probe compares q with p(0), p(0.25), …
        let hold = crate::controller::PdHold::<2>::new(0.0, 0.0, 4);
        let mut p = TrackingErrorProbe::new(hold, Line, 1e-3, 2);
        let at = |q: [f64; 2]| JointSample {
            q,
            ..JointSample::ZERO
        };
        p.start(&at([0.0, 0.0]));
        p.step(&at([0.3, 0.4]), 1e-3); // vs p(0): 0.5
        p.step(&at([0.25, 0.5]), 1e-3); // vs p(0.25): 0
        assert!((p.summary().max_error_rad - 0.5).abs() < 1e-12);
        assert_eq!(p.summary().final_error_rad, 0.0);
        p.stop_step(&at([0.5, 1.0]), 1e-3); // vs p(0.5): 0
        let s = p.summary();
        assert_eq!(s.tracking_steps, 2);
        assert!((s.duration_s - 2e-3).abs() < 1e-15);
        // Capacity 2: the first two steps, at their start.
        assert_eq!(p.trace().len(), 2);
        assert_eq!((p.trace()[1].t, p.trace()[1].s), (1e-3, 0.25));
        assert!((p.trace()[0].error_rad - 0.5).abs() < 1e-12);
        p.step(&at([f64::NAN, 0.0]), 1e-3);
        assert!(p.summary().max_error_rad.is_nan());
    }

    #[test]
    fn empty_is_zero() {
        assert_eq!(Histogram::new().summary().p99, 0.0);
    }
}
