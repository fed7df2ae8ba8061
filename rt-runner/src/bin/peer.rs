//! `toptrack-rt-peer`: a tiny stand-in robot over iceoryx2 for the runner's end-to-end tests
//! (the full simulated robot is `toptrack sim-robot` in host-tools). Unit-inertia, damped joints;
//! lockstep: each new command is applied for one period, then the next state is published.
//!
//! `toptrack-rt-peer --robot <name> --dof <n> [--dt 0.001] [--die-after <cmds>]
//!  [--fault-after <cmds>] [--nan-after <cmds>] [--gap-after <cmds>] [--idle-ms 500]
//!  [--urdf <robot.urdf> [--gravity 9.81]] [--q0 <q1,q2,…>]`
//!
//! With `--urdf` the joints are the rigid-body model instead (forward dynamics, 10 semi-implicit
//! Euler sub-steps per period), so the TOPT law can be closed around it (the jitter benchmark).
//!
//! Prints one JSON line at exit: commands received, the last mode, whether the runner's command
//! stream stopped (`runner_gone`), final q.
#![deny(unsafe_code)]

use std::time::{Duration, Instant};

use toptrack_core::dynamics::Robot;
use toptrack_rt::bus::iceoryx2::RobotPort;
use toptrack_rt::messages::{CommandMode, JointState, MAX_DOF, status};
use toptrack_rt::rt;

/// Gravity of the peer's plant unless `--gravity` is given \[m/s²\] (standard gravity).
const STANDARD_GRAVITY: f64 = 9.81;

/// The value of flag `name`, parsed; `Ok(None)` when the flag is absent. A value that does
/// not parse is an error naming the flag (never silently the default).
fn arg<T: std::str::FromStr>(args: &[String], name: &str) -> Result<Option<T>, String>
where
    T::Err: std::fmt::Display,
{
    let Some(i) = args.iter().position(|a| a == name) else {
        return Ok(None);
    };
    let v = args
        .get(i + 1)
        .ok_or_else(|| format!("{name} needs a value"))?;
    v.parse()
        .map(Some)
        .map_err(|e| format!("{name}: `{v}` is not a valid value ({e})"))
}

/// [`arg`] with a default; exits with code 2 on a bad value.
fn arg_or<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T
where
    T::Err: std::fmt::Display,
{
    match arg(args, name) {
        Ok(v) => v.unwrap_or(default),
        Err(e) => {
            eprintln!("peer: {e}");
            std::process::exit(2);
        }
    }
}

/// The rigid-body plant of `--urdf` (at most 8 joints, like the runner).
enum Plant {
    /// Unit inertia, viscous damping 2 N·m·s/rad per joint.
    UnitDamped,
    /// The URDF's dynamics.
    Rigid(RigidPlant),
}

/// Forward dynamics at the dof of the URDF, behind one call.
type RigidPlant = Box<dyn FnMut(&mut [f64; MAX_DOF], &mut [f64; MAX_DOF], &[f64; MAX_DOF], f64)>;

fn rigid<const D: usize>(robot: Robot<D>) -> RigidPlant {
    Box::new(move |q, qd, tau, dt| {
        const SUBSTEPS: u32 = 10;
        let h = dt / f64::from(SUBSTEPS);
        let (mut qq, mut vv, mut tt) = ([0.0; D], [0.0; D], [0.0; D]);
        qq.copy_from_slice(&q[..D]);
        vv.copy_from_slice(&qd[..D]);
        tt.copy_from_slice(&tau[..D]);
        for _ in 0..SUBSTEPS {
            let acc = robot
                .forward_dynamics(&qq, &vv, &tt)
                .unwrap_or([f64::NAN; D]);
            for j in 0..D {
                vv[j] += acc[j] * h;
                qq[j] += vv[j] * h;
            }
        }
        q[..D].copy_from_slice(&qq);
        qd[..D].copy_from_slice(&vv);
    })
}

fn load_plant(args: &[String], dof: usize) -> Result<Plant, String> {
    let Some(path) = arg::<String>(args, "--urdf")? else {
        return Ok(Plant::UnitDamped);
    };
    let g: f64 = arg(args, "--gravity")?.unwrap_or(STANDARD_GRAVITY);
    let chain = toptrack_rt::urdf::load_file(std::path::Path::new(&path))
        .map_err(|e| format!("--urdf {path}: {e}"))?;
    if chain.dof() != dof {
        return Err(format!(
            "--urdf {path} has {} joints, --dof is {dof}",
            chain.dof()
        ));
    }
    let gravity = [0.0, 0.0, -g];
    macro_rules! build {
        ($($n:literal),*) => {
            match dof {
                $($n => chain.robot::<$n>(gravity).map(rigid::<$n>),)*
                _ => return Err(format!("--dof {dof}: at most {MAX_DOF} joints")),
            }
        };
    }
    build!(1, 2, 3, 4, 5, 6, 7, 8)
        .map(Plant::Rigid)
        .map_err(|e| format!("--urdf {path}: {e}"))
}

fn main() {
    toptrack_rt::cpu::require();
    let args: Vec<String> = std::env::args().collect();
    let robot: String = arg_or(&args, "--robot", "peer".into());
    let dof: usize = arg_or(&args, "--dof", 2).min(MAX_DOF);
    let dt: f64 = arg_or(&args, "--dt", 1e-3);
    let die_after: u64 = arg_or(&args, "--die-after", u64::MAX);
    let fault_after: u64 = arg_or(&args, "--fault-after", u64::MAX);
    let nan_after: u64 = arg_or(&args, "--nan-after", u64::MAX);
    let gap_after: u64 = arg_or(&args, "--gap-after", u64::MAX);
    let idle = Duration::from_millis(arg_or(&args, "--idle-ms", 500));
    // A robot answers in real time too: SCHED_FIFO just below the runner's default (best effort).
    let prio: i32 = arg_or(&args, "--priority", 49);
    if prio > 0 && rt::set_fifo(prio).is_err() {
        eprintln!("peer: SCHED_FIFO refused, running at normal priority");
    }
    let mut plant = match load_plant(&args, dof) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("peer: {e}");
            std::process::exit(2);
        }
    };
    let port = match RobotPort::open(&robot) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("peer: {e}");
            std::process::exit(2);
        }
    };
    let mut s = JointState {
        seq: 1,
        dof: dof as u32,
        ..JointState::ZERO
    };
    let q0_arg = match arg::<String>(&args, "--q0") {
        Ok(v) => v,
        Err(e) => {
            eprintln!("peer: {e}");
            std::process::exit(2);
        }
    };
    let q0: Option<Vec<f64>> = q0_arg.map(|v| {
        v.split(',')
            .map(|x| x.trim().parse().unwrap_or(f64::NAN))
            .collect()
    });
    for j in 0..dof {
        s.q[j] = match &q0 {
            Some(v) => v.get(j).copied().unwrap_or(0.0),
            None => 0.1 * (j as f64 + 1.0),
        };
    }
    let (mut commands, mut last_mode, mut safe_state, mut runner_gone) = (0u64, 0u32, false, false);
    let start = Instant::now();
    let mut last_cmd_at: Option<Instant> = None;
    let mut last_seq = 0u64;
    let mut last_publish = Instant::now() - Duration::from_secs(1);
    loop {
        match port.poll_command() {
            Ok(Some(cmd)) if cmd.seq != last_seq => {
                last_seq = cmd.seq;
                commands += 1;
                last_mode = cmd.mode;
                last_cmd_at = Some(Instant::now());
                if cmd.mode() != Some(CommandMode::Torque) {
                    safe_state = cmd.mode() == Some(CommandMode::SafeState);
                    break;
                }
                if commands >= die_after {
                    // Vanish without a goodbye, like a crashed robot process.
                    std::process::exit(9);
                }
                match &mut plant {
                    Plant::UnitDamped => {
                        for j in 0..dof {
                            let acc = cmd.tau[j] - 2.0 * s.qd[j];
                            s.qd[j] += acc * dt;
                            s.q[j] += s.qd[j] * dt;
                        }
                    }
                    Plant::Rigid(step) => step(&mut s.q, &mut s.qd, &cmd.tau, dt),
                }
                s.seq += if commands == gap_after { 3 } else { 1 };
                if commands >= fault_after {
                    s.status |= status::DRIVE_FAULT;
                    s.fault_mask = 1;
                    s.fault_code = 0x2310;
                }
                let mut out = s;
                if commands == nan_after {
                    out.q[0] = f64::NAN;
                }
                out.stamp_ns = rt::now_ns();
                let _ = port.publish(&out);
                last_publish = Instant::now();
            }
            Ok(_) => {}
            Err(e) => {
                eprintln!("peer: {e}");
                break;
            }
        }
        match last_cmd_at {
            // Before the first command: a free-running sensor, same seq (the runner arms on it).
            None if last_publish.elapsed() >= Duration::from_millis(1) => {
                s.stamp_ns = rt::now_ns();
                let _ = port.publish(&s);
                last_publish = Instant::now();
                if start.elapsed() > Duration::from_secs(10) {
                    break;
                }
            }
            Some(t) if t.elapsed() > idle => {
                runner_gone = true;
                break;
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_micros(20));
    }
    let q: Vec<f64> = s.q[..dof].to_vec();
    println!(
        "{{\"commands\":{commands},\"last_mode\":{last_mode},\"safe_state\":{safe_state},\"runner_gone\":{runner_gone},\"q\":{q:?}}}"
    );
}
