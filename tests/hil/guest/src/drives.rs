//! The robot side of a HIL run on a real SocketCAN interface: one thread per bus hosts the
//! emulated drives of that bus (`emu_cia402` / `emu_mit` from toptrack-rt) and a lockstep plant
//! per joint, and applies the scenario's faults to what the drives send.
//!
//! Lockstep: the plant advances exactly one control period per command round it receives (a SYNC
//! on a CiA 402 bus, a torque command on an MIT bus), so the result does not depend on how fast
//! the guest runs. Plant per joint: `J q̈ = τ − b q̇ − τ_load` (a constant load, so that holding
//! needs torque), integrated with semi-implicit Euler.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use toptrack_rt::bus::can::cia402::{COB_SYNC, COB_TPDO1, COB_TPDO2};
use toptrack_rt::bus::can::emu_cia402::{DriveEmuConfig, EmulatedCia402Drive};
use toptrack_rt::bus::can::emu_mit::EmulatedMitActuator;
use toptrack_rt::bus::can::frames::{CanFrame, RxFrame};
use toptrack_rt::bus::can::io::CanIo;
use toptrack_rt::bus::can::mit::{self, MitFrame, MitLimits};
use toptrack_rt::bus::can::socketcan::SocketCanIo;

use crate::rig::{Protocol, Rig};
use crate::wire::MARKER_ID;

/// Drive-side faults, fixed before the run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveFaults {
    /// Probability that a cyclic answer (TPDO / MIT reply) is dropped, from round `drop_from`.
    pub drop_p: f64,
    /// First round of random drops (after the runner has its first state: see `scenario`).
    pub drop_from: u64,
    /// Drop every cyclic answer of command rounds `at..at + len`.
    pub burst: Option<(u64, u64)>,
    /// Joint `j` goes silent (no TPDO, reply or heartbeat) from round `at` on.
    pub stop_answering: Option<(usize, u64)>,
    /// Joint `j` (CiA 402) faults at round `at`: *Fault*, torque off, EMCY.
    pub emcy: Option<(usize, u64, u16)>,
    /// Joint `j`'s drive freezes after round `at`: it keeps answering every later round
    /// (TPDOs / replies, so the runner's states stay fresh) with the values of round `at`.
    pub freeze: Option<(usize, u64)>,
    /// Seed of the drop generator.
    pub seed: u64,
}

/// What a bus thread reports at the end.
#[derive(Debug, Clone, Default)]
pub struct BusReport {
    /// Joint indices on this bus, in order.
    pub joints: Vec<usize>,
    /// Max |q − q0| per joint of this bus over the run \[rad\].
    pub max_hold_error: Vec<f64>,
    /// Max |applied torque| per joint \[N·m\].
    pub max_applied_nm: Vec<f64>,
    /// Whether each drive ended in its own safe state (CiA 402: not torque-enabled; MIT: zero
    /// torque after its command timeout).
    pub safe_at_end: Vec<bool>,
    /// Whether each drive's own command timeout fired.
    pub timed_out: Vec<bool>,
    /// Command rounds (SYNCs or commands to the first actuator).
    pub rounds: u64,
    /// Cyclic answers dropped on purpose.
    pub dropped: u64,
    /// Frames the drives could not decode (wrong DLC aimed at them).
    pub bad_frames: u32,
}

enum Device {
    Cia402(EmulatedCia402Drive),
    Mit(EmulatedMitActuator),
}

struct PlantJoint {
    index: usize,
    q0: f64,
    q: f64,
    qd: f64,
    inertia: f64,
    damping: f64,
    load: f64,
    max_err: f64,
    max_tau: f64,
}

impl PlantJoint {
    fn step(&mut self, tau: f64, dt: f64) {
        let qdd = (tau - self.damping * self.qd - self.load) / self.inertia;
        self.qd += qdd * dt;
        self.q += self.qd * dt;
        self.max_err = self.max_err.max((self.q - self.q0).abs());
        self.max_tau = self.max_tau.max(tau.abs());
    }
}

/// xorshift64*: a seeded, reproducible drop decision.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The running bus threads.
pub struct Drives {
    stop: Arc<AtomicBool>,
    /// Command rounds seen on bus 0 (the scenario's clock for runtime faults).
    pub rounds: Arc<AtomicU64>,
    threads: Vec<JoinHandle<Result<BusReport, String>>>,
}

impl Drives {
    /// Open one socket per bus and start the threads.
    ///
    /// # Errors
    /// A socket could not be opened.
    pub fn start(rig: &Rig, faults: DriveFaults) -> Result<Self, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let rounds = Arc::new(AtomicU64::new(0));
        let mut threads = Vec::new();
        for (b, bus) in rig.buses.iter().enumerate() {
            let sock = SocketCanIo::open(&bus.iface, bus.fd)
                .map_err(|e| format!("drive socket on {}: {e}", bus.iface))?;
            let joints: Vec<usize> = (0..rig.joints.len())
                .filter(|&j| rig.joints[j].bus == b)
                .collect();
            let (stop, rounds) = (stop.clone(), (b == 0).then(|| rounds.clone()));
            let rig = rig.clone();
            let faults = DriveFaults {
                seed: faults.seed ^ (b as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                ..faults
            };
            threads.push(
                std::thread::Builder::new()
                    .name(format!("drives-{}", bus.iface))
                    .spawn(move || run_bus(&rig, b, &joints, sock, faults, &stop, rounds))
                    .map_err(|e| e.to_string())?,
            );
        }
        Ok(Self {
            stop,
            rounds,
            threads,
        })
    }

    /// Stop the threads and collect their reports.
    ///
    /// # Errors
    /// A thread failed or panicked.
    pub fn finish(self) -> Result<Vec<BusReport>, String> {
        self.stop.store(true, Ordering::Relaxed);
        self.threads
            .into_iter()
            .map(|t| {
                t.join()
                    .map_err(|_| "a drive thread panicked".to_string())?
            })
            .collect()
    }
}

fn is_cyclic_answer(f: &CanFrame, protocol: Protocol, node: u8, host_id: u32) -> bool {
    let id = f.id;
    match protocol {
        Protocol::Cia402 => id == COB_TPDO1 + u32::from(node) || id == COB_TPDO2 + u32::from(node),
        Protocol::Mit => id == host_id && f.data[0] == node,
    }
}

fn run_bus(
    rig: &Rig,
    b: usize,
    joints: &[usize],
    mut sock: SocketCanIo,
    faults: DriveFaults,
    stop: &AtomicBool,
    rounds_out: Option<Arc<AtomicU64>>,
) -> Result<BusReport, String> {
    let t0 = Instant::now();
    let dt = rig.period_s;
    let timeout_ns = rig.drive_timeout_ms * 1_000_000;
    let fd = rig.buses[b].fd;
    let mut devices: Vec<Device> = joints
        .iter()
        .map(|&j| {
            let jc = &rig.joints[j];
            match rig.protocol {
                Protocol::Cia402 => Device::Cia402(EmulatedCia402Drive::new(DriveEmuConfig {
                    node: jc.node,
                    rpdo_timeout_ns: timeout_ns,
                    fd,
                })),
                Protocol::Mit => Device::Mit(EmulatedMitActuator::new(
                    jc.node,
                    0,
                    MitLimits::MINI_CHEETAH,
                    timeout_ns,
                )),
            }
        })
        .collect();
    let mut plant: Vec<PlantJoint> = joints
        .iter()
        .map(|&j| {
            let jc = &rig.joints[j];
            PlantJoint {
                index: j,
                q0: jc.q0,
                q: jc.q0,
                qd: 0.0,
                inertia: jc.inertia,
                damping: jc.damping,
                load: jc.load_nm,
                max_err: 0.0,
                max_tau: 0.0,
            }
        })
        .collect();
    let counts = |j: usize, x: f64| (x * rig.joints[j].counts_per_rad).round() as i32;
    let set_actual = |d: &mut Device, p: &PlantJoint| match d {
        Device::Cia402(d) => d.set_actual(counts(p.index, p.q), counts(p.index, p.qd)),
        Device::Mit(d) => d.set_actual(p.q, p.qd),
    };
    for (d, p) in devices.iter_mut().zip(&plant) {
        set_actual(d, p);
    }
    let frozen =
        |j: usize, rounds: u64| faults.freeze.is_some_and(|(f, at)| f == j && rounds >= at);
    let mut rng = Rng(faults.seed | 1);
    let (mut rounds, mut dropped) = (0u64, 0u64);
    let mut out = Vec::with_capacity(64);
    let mut keep = Vec::with_capacity(64);
    while !stop.load(Ordering::Relaxed) {
        let now = t0.elapsed().as_nanos() as u64;
        out.clear();
        for d in &mut devices {
            if let Device::Cia402(d) = d {
                d.tick(now, &mut out);
            }
        }
        // Rounds that began in this batch: several when this thread fell behind the bus.
        let mut new_rounds = 0u64;
        loop {
            let f = match sock.try_recv() {
                Ok(Some(RxFrame::Data(f))) => f,
                Ok(Some(_)) => continue,
                Ok(None) | Err(_) => break,
            };
            match rig.protocol {
                Protocol::Cia402 => {
                    if f.id == COB_SYNC && f.len == 0 {
                        // The targets of this round were latched by the RPDOs before the SYNC.
                        for (d, p) in devices.iter_mut().zip(plant.iter_mut()) {
                            if let Device::Cia402(dr) = d {
                                p.step(dr.applied_torque_nm(), dt);
                            }
                            if !frozen(p.index, rounds) {
                                set_actual(d, p);
                            }
                        }
                        new_rounds += 1;
                    }
                    for d in &mut devices {
                        if let Device::Cia402(d) = d {
                            d.on_frame(&f, now, &mut out);
                        }
                    }
                }
                Protocol::Mit => {
                    for (k, (d, p)) in devices.iter_mut().zip(plant.iter_mut()).enumerate() {
                        let Device::Mit(a) = d else { continue };
                        a.on_frame(&f, now, &mut out);
                        let is_cmd = f.std_id() == Some(u16::from(a.motor_id))
                            && matches!(
                                mit::decode_actuator_frame(&f, &MitLimits::MINI_CHEETAH),
                                Ok(MitFrame::Command(_))
                            );
                        if is_cmd {
                            p.step(a.applied_torque_nm(now), dt);
                            if !frozen(p.index, rounds) {
                                set_actual(d, p);
                            }
                            new_rounds += u64::from(k == 0);
                        }
                    }
                }
            }
        }
        // The batch's frames belong to the rounds `batch` (the current one if none began): a
        // fault that starts in any of them starts now, and a burst that covers any drops them.
        let batch = if new_rounds > 0 {
            rounds + 1..=rounds + new_rounds
        } else {
            rounds..=rounds
        };
        rounds += new_rounds;
        if new_rounds > 0 {
            let starts_now = |at: u64| batch.contains(&at);
            let starts = faults.burst.is_some_and(|(at, _)| starts_now(at))
                || faults
                    .stop_answering
                    .is_some_and(|(j, at)| starts_now(at) && joints.contains(&j))
                || faults
                    .emcy
                    .is_some_and(|(j, at, _)| starts_now(at) && joints.contains(&j))
                || faults
                    .freeze
                    .is_some_and(|(j, at)| starts_now(at) && joints.contains(&j));
            if starts && let Ok(m) = CanFrame::new(MARKER_ID, &[0x4D]) {
                out.push(m);
            }
            if let Some(r) = &rounds_out {
                r.store(rounds, Ordering::Relaxed);
            }
            if let Some((j, at, code)) = faults.emcy
                && starts_now(at)
                && let Some(k) = joints.iter().position(|&x| x == j)
                && let Device::Cia402(d) = &mut devices[k]
            {
                d.inject_fault(code, &mut out);
            }
        }
        let in_burst = faults
            .burst
            .is_some_and(|(at, len)| at <= *batch.end() && *batch.start() < at + len);
        keep.clear();
        for f in &out {
            let owner = joints.iter().position(|&j| {
                let jc = &rig.joints[j];
                match rig.protocol {
                    Protocol::Cia402 => f.id & 0x7F == u32::from(jc.node),
                    Protocol::Mit => f.data[0] == jc.node,
                }
            });
            let silent = owner.is_some_and(|k| {
                faults
                    .stop_answering
                    .is_some_and(|(j, at)| j == joints[k] && rounds >= at)
            });
            let cyclic = owner.is_some_and(|k| {
                let jc = &rig.joints[joints[k]];
                is_cyclic_answer(f, rig.protocol, jc.node, 0)
            });
            let drop = silent
                || (cyclic
                    && (in_burst
                        || (faults.drop_p > 0.0
                            && rounds >= faults.drop_from
                            && rng.uniform() < faults.drop_p)));
            if drop {
                dropped += u64::from(cyclic);
            } else {
                keep.push(*f);
            }
        }
        for f in &keep {
            let _ = sock.send(f);
        }
        std::thread::sleep(Duration::from_micros(50));
    }
    let now = t0.elapsed().as_nanos() as u64;
    let mut rep = BusReport {
        joints: joints.to_vec(),
        rounds,
        dropped,
        ..BusReport::default()
    };
    for (d, p) in devices.iter().zip(&plant) {
        rep.max_hold_error.push(p.max_err);
        rep.max_applied_nm.push(p.max_tau);
        match d {
            Device::Cia402(d) => {
                rep.safe_at_end.push(!d.state().torque_enabled());
                rep.timed_out.push(d.timed_out());
                rep.bad_frames += d.bad_frames;
            }
            Device::Mit(a) => {
                rep.safe_at_end.push(a.applied_torque_nm(now) == 0.0);
                rep.timed_out.push(a.timed_out(now));
                rep.bad_frames += a.bad_frames;
            }
        }
    }
    Ok(rep)
}
