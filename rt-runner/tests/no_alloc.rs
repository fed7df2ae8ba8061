//! Proof that the loop does not allocate after start-up: a counting global allocator, armed only on
//! the runner's thread while it runs N cycles (replay bus, real monotonic clock, logging on).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use toptrack_rt::bus::replay::{Inject, ReplayBus};
use toptrack_rt::controller::PdHold;
use toptrack_rt::cycle::{MonotonicClock, Params, RunState, Runner};

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if ARMED.with(Cell::get) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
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
    ARMED.with(|a| a.set(true));
    let outcome = r.run();
    ARMED.with(|a| a.set(false));
    let n = ALLOCS.load(Ordering::Relaxed);
    while toptrack_rt::telemetry::pop_line().is_some() {}
    assert_eq!(outcome.final_state, RunState::Done, "{outcome:?}");
    assert!(outcome.cycles as usize > N - 50, "{outcome:?}");
    assert_eq!(n, 0, "{n} allocations in {} cycles", outcome.cycles);
}
