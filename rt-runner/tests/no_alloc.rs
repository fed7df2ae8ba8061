//! Proof that the loop does not allocate after start-up: a counting global allocator, armed only on
//! the runner's thread while it runs N cycles (real monotonic clock, logging on): with the PD-hold
//! law against the replay bus and safety events, and with the real TOPT law ([`TableLaw`]) over a
//! whole path, stop and hold against the rigid-body plant, and over motions back to back
//! ([`toptrack_rt::motion::serve`]: two motions, a refusal, the holds between).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::AtomicBool;

use toptrack_core::path::Path;
use toptrack_core::table::TableView;
use toptrack_core::tracking::DEFAULT_OBSERVER_GAIN;

use toptrack_rt::bus::replay::{Inject, ReplayBus};
use toptrack_rt::controller::PdHold;
use toptrack_rt::cycle::{MonotonicClock, Params, Reason, RunState, Runner};
use toptrack_rt::law::{LawInputs, TableLaw};
use toptrack_rt::telemetry::TrackingErrorProbe;

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    /// Allocations on this thread while armed (per thread: the tests run in parallel).
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    if ARMED.with(Cell::get) {
        ALLOCS.with(|n| n.set(n.get() + 1));
    }
}

/// `f()` with the counter armed on this thread; returns its result and the allocations.
fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    ALLOCS.with(|n| n.set(0));
    ARMED.with(|a| a.set(true));
    let out = f();
    ARMED.with(|a| a.set(false));
    (out, ALLOCS.with(Cell::get))
}

// SAFETY: forwards every call unchanged to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

static STOP: AtomicBool = AtomicBool::new(false);

#[test]
fn loop_allocates_nothing_after_start_up() {
    toptrack_rt::telemetry::init_logger(log::LevelFilter::Trace);
    const N: usize = 2000;
    // Safety events inside the counted window: dropped states, a duplicate, then a stop.
    let bus = ReplayBus::new(2, &[0.1, 0.2], 1e-3, N + 100)
        .inject(100, Inject::Drop)
        .inject(101, Inject::Repeat)
        .inject(N - 50, Inject::SetQ(0, f64::NAN));
    let mut p = Params::<2>::test_defaults(20.0);
    p.period_ns = 200_000; // 5 kHz to keep the test short
    p.hold_cycles = 20;
    let mut r = Runner::new(
        bus,
        PdHold::<2>::new(50.0, 5.0, u64::MAX),
        MonotonicClock,
        p,
        &STOP,
    );
    r.bring_up(); // start-up: may allocate
    let (outcome, n) = counted(|| r.run());
    while toptrack_rt::telemetry::pop_line().is_some() {}
    assert_eq!(outcome.final_state, RunState::Done, "{outcome:?}");
    assert!(outcome.cycles as usize > N - 50, "{outcome:?}");
    assert_eq!(n, 0, "{n} allocations in {} cycles", outcome.cycles);
}

#[test]
fn the_topt_law_allocates_nothing_over_a_path_stop_and_hold() {
    static STOP_LAW: AtomicBool = AtomicBool::new(false);
    toptrack_rt::telemetry::init_logger(log::LevelFilter::Trace);
    let table = TableView::parse(common::LAW_TABLE).unwrap();
    let inputs = LawInputs::new(&table, common::law_robot()).unwrap();
    // 5 kHz: the law's tick is the period; the path takes ≈ 0.6 s = 3000 cycles.
    let period_s = 200e-6;
    // Wrapped as the runner wraps it: the tracking-error probe with a pre-reserved trace.
    let law = TrackingErrorProbe::new(
        TableLaw::new(&inputs, period_s, Some(DEFAULT_OBSERVER_GAIN)).unwrap(),
        table.path::<2>().unwrap(),
        period_s,
        4000,
    );
    let bus = common::PlantBus::new(common::law_robot(), inputs.path().eval(0.0).q, period_s, 0);
    let cfg = toptrack_rt::config::Config::from_toml(
        "transport = \"replay\"\nperiod_us = 200\n[robot]\nname = \"law\"\n[stop]\nhold_ms = 20\n",
    )
    .unwrap();
    let params = toptrack_rt::app::params::<2>(&cfg, &table, None).unwrap();
    let mut r = Runner::new(bus, law, MonotonicClock, params, &STOP_LAW);
    r.bring_up();
    let (outcome, n) = counted(|| r.run());
    while toptrack_rt::telemetry::pop_line().is_some() {}
    // On a loaded machine the real clock may overrun; the path still completes.
    assert_eq!(outcome.final_state, RunState::Done, "{outcome:?}");
    assert_eq!(outcome.trigger, Some(Reason::PathFinished), "{outcome:?}");
    assert!(outcome.cycles > 2000, "{outcome:?}");
    assert_eq!(n, 0, "{n} allocations in {} cycles", outcome.cycles);
    assert!(r.ctrl.trace().len() > 2000, "the probe traced the path");
}

#[test]
fn motions_back_to_back_allocate_nothing_on_the_rt_thread() {
    use toptrack_core::tracking::SupervisionLimits;
    use toptrack_rt::motion::{LawSettings, Motion, MotionEvent, handoff, serve};
    static STOP_SERVE: AtomicBool = AtomicBool::new(false);
    static CANCEL_SERVE: AtomicBool = AtomicBool::new(false);
    toptrack_rt::telemetry::init_logger(log::LevelFilter::Trace);
    let table = TableView::parse(common::LAW_TABLE).unwrap();
    let period_s = 200e-6;
    let cfg = toptrack_rt::config::Config::from_toml(
        "transport = \"replay\"\nperiod_us = 200\n[robot]\nname = \"law\"\n[stop]\nhold_ms = 20\n",
    )
    .unwrap();
    let params = toptrack_rt::app::params::<2>(&cfg, &table, None).unwrap();
    let q0 = table.path::<2>().unwrap().eval(0.0).q;
    let bus = common::PlantBus::new(common::law_robot(), q0, period_s, 0);
    let runner = Runner::new(bus, common::law_hold(), MonotonicClock, params, &STOP_SERVE);
    // Two motions (the path ends where it starts) and one refused at the hold.
    let (mut queue, mut feed) = handoff::<2>(3);
    let strict = SupervisionLimits {
        start_tolerance_rad: 1e-9,
        ..SupervisionLimits::default()
    };
    for (id, sup) in [
        (1, SupervisionLimits::default()),
        (2, SupervisionLimits::default()),
        (3, strict),
    ] {
        let m = Motion::new(id, common::LAW_TABLE.to_vec(), common::law_robot(), sup).unwrap();
        queue.submit(Box::new(m)).unwrap();
    }
    let mut events = Vec::with_capacity(16);
    let mut idle = 0u32;
    let (r, n) = counted(|| {
        serve(
            runner,
            &mut feed,
            &CANCEL_SERVE,
            LawSettings {
                dt_s: period_s,
                observer_gain: Some(DEFAULT_OBSERVER_GAIN),
            },
            |r| {
                idle += u32::from(r.state() == RunState::Done);
                idle < 100
            },
            |e| events.push(e),
        )
    });
    while toptrack_rt::telemetry::pop_line().is_some() {}
    let ended = events
        .iter()
        .filter(|e| matches!(e, MotionEvent::Ended { outcome, .. } if outcome.exit_code() == 0))
        .count();
    assert_eq!(ended, 2, "{events:?}");
    assert!(
        events.iter().any(|e| matches!(
            e,
            MotionEvent::Refused {
                id: 3,
                start: Some(_)
            }
        )),
        "{events:?}"
    );
    assert!(r.is_over() && r.cycles() > 4000, "{:?}", r.outcome());
    assert_eq!(n, 0, "{n} allocations in {} cycles", r.cycles());
    assert_eq!(queue.reclaim().len(), 3);
}
