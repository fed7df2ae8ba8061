//! The TOPT law in the runner's loop, closed in-process around the rigid-body model of the test
//! robot ([`common::PlantBus`]): the committed table completes, a stop mid-path brakes along the
//! path at the torque limits to ṡ = 0 and then holds, and no torque ever leaves the limits.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};

use common::PlantBus;
use toptrack_core::path::Path;
use toptrack_core::table::TableView;
use toptrack_rt::config::Config;
use toptrack_rt::cycle::{MockClock, Reason, RunState, Runner};
use toptrack_rt::law::{LawInputs, TableLaw};
use toptrack_rt::messages::CommandMode;

const DT: f64 = 1e-3;

/// Nominal (time-optimal) duration of the test table, `tests/data/README.md` \[s\].
const NOMINAL_S: f64 = 0.501481;

struct Tick {
    state: RunState,
    s: f64,
    sd: f64,
    /// ‖q_plant − p(s)‖ after the tick's command was computed \[rad\].
    error: f64,
    tau: [f64; 2],
}

/// Runs the loop (1 ms steps of a mock clock) until it ends, setting `stop` before cycle
/// `stop_at`; returns the runner and one record per cycle.
fn run(
    stop: &'static AtomicBool,
    stop_at: Option<usize>,
) -> (
    Runner<'static, 2, PlantBus<2>, TableLaw<'static, 2>, MockClock>,
    Vec<Tick>,
) {
    let table: &'static TableView<'static> =
        Box::leak(Box::new(TableView::parse(common::LAW_TABLE).unwrap()));
    let inputs: &'static LawInputs<'static, 2> = Box::leak(Box::new(
        LawInputs::new(table, common::law_robot()).unwrap(),
    ));
    let cfg = Config::from_toml(
        "transport = \"replay\"\n[robot]\nname = \"law\"\n[stop]\nhold_ms = 300\n",
    )
    .unwrap();
    let params = toptrack_rt::app::params::<2>(&cfg, table, None).unwrap();
    let law = TableLaw::new(inputs, DT, cfg.law.observer_gain()).unwrap();
    let q0 = inputs.path().eval(0.0).q;
    let bus = PlantBus::new(common::law_robot(), q0, DT, 10_000);
    let mut r = Runner::new(bus, law, MockClock::new(), params, stop);
    let mut ticks = Vec::new();
    let mut now = 1_000_000_000;
    for i in 0..10_000 {
        if Some(i) == stop_at {
            stop.store(true, Ordering::Relaxed);
        }
        now += 1_000_000;
        let over = r.cycle(now);
        let ps = r.ctrl.path_state();
        let p = inputs.path().eval(ps.s).q;
        let error = ((r.bus.q[0] - p[0]).powi(2) + (r.bus.q[1] - p[1]).powi(2)).sqrt();
        let c = r.last_command();
        ticks.push(Tick {
            state: r.state(),
            s: ps.s,
            sd: ps.sd,
            error,
            tau: [c.tau[0], c.tau[1]],
        });
        if over {
            break;
        }
    }
    (r, ticks)
}

fn within_limits(tau: &[f64; 2], lo: &[f64; 2], hi: &[f64; 2]) -> bool {
    (0..2).all(|j| lo[j] <= tau[j] && tau[j] <= hi[j])
}

#[test]
fn the_table_completes_inside_the_torque_limits() {
    static STOP: AtomicBool = AtomicBool::new(false);
    let (r, ticks) = run(&STOP, None);
    let o = r.outcome();
    assert_eq!(o.final_state, RunState::Done, "{o:?}");
    assert_eq!(o.trigger, Some(Reason::PathFinished), "{o:?}");
    assert_eq!(o.exit_code(), 0);
    // The law itself never asked for more than the limits (the runner's clamp never acted).
    assert_eq!(o.clamped_ticks, 0, "{o:?}");
    let (lo, hi) = (r.params.tau_min, r.params.tau_max);
    assert!(
        r.bus
            .sent
            .iter()
            .all(|c| c.mode() == Some(CommandMode::Torque)
                && within_limits(&[c.tau[0], c.tau[1]], &lo, &hi))
    );
    // Time-optimal within the robust margin: not faster than the nominal optimum, and within
    // 25 % of it. The robust sets (R = 0.5, thesis §6.3.2) of this torque-limited table are on
    // average half as wide as the nominal ones; the law measured 0.597 s (+19 %).
    let tracking = ticks
        .iter()
        .filter(|t| t.state == RunState::Tracking)
        .count();
    let t = tracking as f64 * DT;
    assert!(
        (NOMINAL_S - 2.0 * DT..=1.25 * NOMINAL_S).contains(&t),
        "tracking took {t} s, nominal {NOMINAL_S} s"
    );
    let max_error = ticks.iter().map(|t| t.error).fold(0.0, f64::max);
    eprintln!("tracking {t} s, max error {max_error} rad");
    assert!(max_error < 0.02, "max tracking error {max_error} rad");
    let end = ticks.last().unwrap();
    assert!(
        end.s >= 1.0 - 1e-5 && end.sd == 0.0,
        "s {} ṡ {}",
        end.s,
        end.sd
    );
    // Holding at the end of the path: the plant has come to rest there.
    assert!(r.bus.qd.iter().all(|v| v.abs() < 1e-2), "{:?}", r.bus.qd);
    assert_eq!(r.bus.safe_state_calls, 1);
}

#[test]
fn a_stop_mid_path_brakes_at_the_torque_limits_then_holds() {
    static STOP: AtomicBool = AtomicBool::new(false);
    let stop_at = 200; // 0.2 s of the 0.5 s path: near the fastest part
    let (r, ticks) = run(&STOP, Some(stop_at));
    let o = r.outcome();
    assert_eq!(o.final_state, RunState::Done, "{o:?}");
    assert_eq!(o.trigger, Some(Reason::Signal), "{o:?}");
    assert_eq!(o.exit_code(), 1);
    assert_eq!(o.clamped_ticks, 0, "{o:?}");
    let start = ticks
        .iter()
        .position(|t| t.state == RunState::Stopping)
        .expect("stopped");
    let done = ticks
        .iter()
        .position(|t| t.state == RunState::Done)
        .expect("held");
    let sd0 = ticks[start - 1].sd;
    assert!(sd0 > 1.0, "the stop should start at speed, ṡ = {sd0}");
    let (lo, hi) = (r.params.tau_min, r.params.tau_max);
    // Braking: ṡ never increases, s never goes back, and every braking tick but the last has a
    // joint at its torque limit (the lowest admissible u, not a gentle ramp).
    for w in ticks[start - 1..=done].windows(2) {
        assert!(
            w[1].sd <= w[0].sd && w[1].s >= w[0].s,
            "{} → {}",
            w[0].sd,
            w[1].sd
        );
    }
    for t in &ticks[start..done] {
        assert!(within_limits(&t.tau, &lo, &hi));
        let at_limit = (0..2).any(|j| {
            (t.tau[j] - hi[j]).abs() < 1e-6 * hi[j] || (t.tau[j] - lo[j]).abs() < 1e-6 * hi[j]
        });
        assert!(at_limit || t.sd == 0.0, "ṡ {}: τ {:?}", t.sd, t.tau);
    }
    let brake_ticks = done - start;
    eprintln!("braked from ṡ = {sd0} in {brake_ticks} ticks");
    assert!(
        brake_ticks < 200,
        "braking took {brake_ticks} ticks from ṡ = {sd0}"
    );
    // Holding: ṡ = 0 at s < 1, the plant stays on p(s) and comes to rest.
    let held = &ticks[done..];
    let s_stop = held[0].s;
    assert!(s_stop < 1.0 && held.iter().all(|t| t.sd == 0.0 && t.s == s_stop));
    let max_hold_error = held.iter().map(|t| t.error).fold(0.0, f64::max);
    assert!(max_hold_error < 0.02, "hold error {max_hold_error} rad");
    assert!(
        held.last().unwrap().error < 1e-3,
        "{}",
        held.last().unwrap().error
    );
    assert!(r.bus.qd.iter().all(|v| v.abs() < 1e-2), "{:?}", r.bus.qd);
}
