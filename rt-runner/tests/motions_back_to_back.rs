//! Motions back to back (issue 19, `toptrack_rt::motion`), closed in-process around the
//! rigid-body model of the test robot ([`common::PlantBus`], mock clock): the committed table,
//! whose path ends where it starts, runs twice from one runner, the second from the hold of the
//! first; a cancelled motion stops along its path and holds; a motion whose start check fails on
//! the held arm is refused and the hold goes on; no cycle goes without a torque command between
//! arming and the end, none leaves the limits.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};

use common::PlantBus;
use toptrack_core::path::Path as _;
use toptrack_core::table::TableView;
use toptrack_core::tracking::{StartRefused, SupervisionLimits};
use toptrack_rt::config::Config;
use toptrack_rt::cycle::{MockClock, Reason, RunState, Runner};
use toptrack_rt::law::LawInputs;
use toptrack_rt::messages::CommandMode;
use toptrack_rt::motion::{HoldLaw, LawSettings, Motion, MotionEvent, handoff, serve};

const DT: f64 = 1e-3;

fn motion(id: u64, supervision: SupervisionLimits<2>) -> Box<Motion<2>> {
    Box::new(
        Motion::new(
            id,
            common::LAW_TABLE.to_vec(),
            common::law_robot(),
            supervision,
        )
        .unwrap(),
    )
}

/// The runner of `tests/law_closed_loop.rs` (hold 300 ms), its law the hold at `p(0)`.
fn runner(stop: &AtomicBool) -> Runner<'_, 2, PlantBus<2>, HoldLaw<2>, MockClock> {
    let table = TableView::parse(common::LAW_TABLE).unwrap();
    let inputs = LawInputs::new(&table, common::law_robot()).unwrap();
    let cfg = Config::from_toml(
        "transport = \"replay\"\n[robot]\nname = \"law\"\n[stop]\nhold_ms = 300\n",
    )
    .unwrap();
    let params = toptrack_rt::app::params::<2>(&cfg, &table, None).unwrap();
    let q0 = inputs.path().eval(0.0).q;
    let bus = PlantBus::new(common::law_robot(), q0, DT, 20_000);
    Runner::new(bus, common::law_hold(), MockClock::new(), params, stop)
}

#[test]
fn motions_run_back_to_back_from_one_hold_a_cancel_stops_one_and_a_far_start_is_refused() {
    static STOP: AtomicBool = AtomicBool::new(false);
    static CANCEL: AtomicBool = AtomicBool::new(false);
    let (mut queue, mut feed) = handoff::<2>(4);
    let strict = SupervisionLimits {
        // The held arm is a few µrad off p(0): a start tolerance of 1 nrad refuses it.
        start_tolerance_rad: 1e-9,
        ..SupervisionLimits::default()
    };
    for m in [
        motion(1, SupervisionLimits::default()),
        motion(2, SupervisionLimits::default()),
        motion(3, strict),
        motion(4, SupervisionLimits::default()),
    ] {
        queue.submit(m).unwrap();
    }
    // Depth 4: a fifth is refused.
    assert_eq!(queue.submit(motion(5, strict)).unwrap_err().id, 5);

    let mut events = Vec::new();
    let mut idle_cycles = 0;
    let r = serve(
        runner(&STOP),
        &mut feed,
        &CANCEL,
        LawSettings {
            dt_s: DT,
            observer_gain: None,
        },
        |r| {
            // Hold 200 cycles after the last motion, then end the run.
            idle_cycles += usize::from(r.state() == RunState::Done);
            idle_cycles < 200
        },
        |e| {
            // Motion 2 is cancelled as it starts: it stops near p(0), where motion 4 starts.
            if e == (MotionEvent::Started { id: 2 }) {
                CANCEL.store(true, Ordering::Relaxed);
            }
            events.push(e);
        },
    );

    let started: Vec<u64> = events
        .iter()
        .filter_map(|e| match e {
            MotionEvent::Started { id } => Some(*id),
            _ => None,
        })
        .collect();
    assert_eq!(started, [1, 2, 4], "{events:?}");
    let ended: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            MotionEvent::Ended { id, outcome } => Some((*id, *outcome)),
            _ => None,
        })
        .collect();
    assert_eq!(
        ended.iter().map(|e| e.0).collect::<Vec<_>>(),
        [1, 2, 4],
        "{events:?}"
    );
    for (id, o) in &ended {
        let (trigger, code) = if *id == 2 {
            (Reason::Cancelled, 1)
        } else {
            (Reason::PathFinished, 0)
        };
        assert_eq!(o.trigger, Some(trigger), "motion {id}: {o:?}");
        assert_eq!(o.exit_code(), code, "motion {id}: {o:?}");
        assert_eq!(o.clamped_ticks, 0, "motion {id}: {o:?}");
    }
    assert!(
        ended[1].1.s < 0.01,
        "cancelled at its start: {:?}",
        ended[1].1
    );
    let refusals: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            MotionEvent::Refused {
                id,
                start: Some(StartRefused { norm_rad, .. }),
            } => Some((*id, *norm_rad)),
            _ => None,
        })
        .collect();
    assert_eq!(refusals.iter().map(|r| r.0).collect::<Vec<_>>(), [3]);
    assert!(
        refusals.iter().all(|r| r.1 > 1e-9 && r.1 < 1e-2),
        "{refusals:?}"
    );

    // Both motions, their holds and the end: a torque command every cycle (the first state
    // arrives in the first), inside the limits, then the safe state once.
    let o = r.outcome();
    assert_eq!(o.final_state, RunState::Done, "{o:?}");
    assert!(r.is_over());
    assert_eq!(r.bus.safe_state_calls, 1);
    let sent = &r.bus.sent;
    assert_eq!(sent.len() as u64, o.cycles, "one command a cycle");
    let (lo, hi) = (r.params.tau_min, r.params.tau_max);
    assert!(sent.iter().all(|c| {
        c.mode() == Some(CommandMode::Torque)
            && (0..2).all(|j| lo[j] <= c.tau[j] && c.tau[j] <= hi[j])
    }));
    // Each path took ≈ 0.6 s (tests/law_closed_loop.rs); two of them, the holds and 200 idle
    // cycles in about 1.4 s.
    assert!((1_300..1_700).contains(&o.cycles), "{o:?}");
    // The arm ends held at p(1) = p(0).
    let q0 = TableView::parse(common::LAW_TABLE)
        .unwrap()
        .path::<2>()
        .unwrap()
        .eval(0.0)
        .q;
    let off = ((r.bus.q[0] - q0[0]).powi(2) + (r.bus.q[1] - q0[1]).powi(2)).sqrt();
    assert!(off < 1e-3, "{off} rad off p(0)");
    // Every motion came back through the feed.
    assert_eq!(queue.reclaim().len(), 4);
}
