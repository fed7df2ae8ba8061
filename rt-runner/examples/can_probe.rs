//! HIL probe for a real SocketCAN interface (vcan0 by default): classic and FD frames loop back
//! between two sockets, then the CiA 402 transport brings up an emulated drive answering on a
//! third socket (another thread) and runs cycles, then the interface is taken down and the
//! transport must report a lost bus. Prints one JSON line and `CAN-PROBE PASS` / `CAN-PROBE FAIL`.
//!
//! `cargo run -p toptrack-rt --example can_probe -- [iface]`. On a kernel without CAN it prints
//! the open error and exits with status 2.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use toptrack_rt::bus::can::CanBus;
use toptrack_rt::bus::can::cia402::Scaling;
use toptrack_rt::bus::can::config::{BusConfig, CanConfig, JointConfig, ProtocolKind};
use toptrack_rt::bus::can::emu_cia402::{DriveEmuConfig, EmulatedCia402Drive};
use toptrack_rt::bus::can::frames::{CanFrame, RxFrame};
use toptrack_rt::bus::can::io::{CanIo, IoError};
use toptrack_rt::bus::can::socketcan::SocketCanIo;
use toptrack_rt::bus::{Bus, BusError};
use toptrack_rt::messages::{CommandMode, JointCommand, MAX_DOF};

fn recv_within(s: &mut SocketCanIo, ms: u64) -> Option<RxFrame> {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(ms) {
        if let Ok(Some(f)) = s.try_recv() {
            return Some(f);
        }
        std::thread::sleep(Duration::from_micros(100));
    }
    None
}

fn main() -> ExitCode {
    let iface = std::env::args().nth(1).unwrap_or_else(|| "vcan0".into());
    let mut a = match SocketCanIo::open(&iface, true) {
        Ok(s) => s,
        Err(e) => {
            println!("{{\"open\":false,\"error\":\"{e}\"}}");
            println!("CAN-PROBE FAIL");
            return ExitCode::from(2);
        }
    };
    let mut b = SocketCanIo::open(&iface, true).expect("second socket");
    let classic = CanFrame::new(0x123, &[1, 2, 3, 4]).unwrap();
    a.send(&classic).expect("send classic");
    let classic_ok = recv_within(&mut b, 200) == Some(RxFrame::Data(classic));
    let fd = CanFrame::new_fd(0x181, &[7; 10]).unwrap();
    a.send(&fd).expect("send fd");
    let fd_ok = matches!(recv_within(&mut b, 200), Some(RxFrame::Data(f)) if f.fd && f.len == 12 && f.data[..10] == [7; 10]);
    drop((a, b));

    // an emulated drive (node 1) on its own socket and thread
    let stop = Arc::new(AtomicBool::new(false));
    let mut dsock = SocketCanIo::open(&iface, true).expect("drive socket");
    let stop2 = stop.clone();
    let drive = std::thread::spawn(move || {
        let t0 = Instant::now();
        let mut d = EmulatedCia402Drive::new(DriveEmuConfig {
            node: 1,
            rpdo_timeout_ns: 500_000_000,
            fd: true,
        });
        let mut out = Vec::with_capacity(16);
        let mut pos = 0i32;
        while !stop2.load(Ordering::Relaxed) {
            let now = t0.elapsed().as_nanos() as u64;
            out.clear();
            d.tick(now, &mut out);
            while let Ok(Some(rx)) = dsock.try_recv() {
                if let RxFrame::Data(f) = rx {
                    pos += 1;
                    d.set_actual(pos, 10);
                    d.on_frame(&f, now, &mut out);
                }
            }
            for f in &out {
                let _ = dsock.send(f);
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    });

    let cfg = CanConfig {
        buses: vec![BusConfig {
            interface: iface.clone(),
            fd: true,
            bitrate: 1_000_000,
            data_bitrate: None,
        }],
        joints: vec![JointConfig {
            interface: iface.clone(),
            protocol: ProtocolKind::Cia402,
            node: 1,
            scaling: Scaling {
                counts_per_rad: 1000.0,
                rated_torque_nm: 10.0,
                direction: 1,
                offset_rad: 0.0,
            },
            host_id: 0,
            mit_limits: None,
        }],
        heartbeat_timeout_ms: 0,
        drive_heartbeat_ms: 100,
        cycle_us: 1000,
        sync_window_us: 500,
        sdo_timeout_ms: 2000,
        enable_timeout_ms: 5000,
        rx_budget: 256,
    };
    let t_bring = Instant::now();
    let mut bus = CanBus::new(
        cfg,
        vec![SocketCanIo::open(&iface, true).expect("master socket")],
    )
    .unwrap();
    let bring_up = bus.bring_up();
    let bring_up_ms = t_bring.elapsed().as_secs_f64() * 1e3;
    let mut states = 0;
    let cycles = 200;
    if bring_up.is_ok() {
        let mut tau = [0.0; MAX_DOF];
        tau[0] = 1.0;
        for k in 0..cycles {
            let c = JointCommand {
                seq: k,
                stamp_ns: 0,
                state_seq: 0,
                dof: 1,
                mode: CommandMode::Torque as u32,
                tau,
            };
            let _ = bus.send(&c);
            std::thread::sleep(Duration::from_millis(1));
            if let Ok(Some(_)) = bus.poll(0) {
                states += 1;
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    let _ = drive.join();

    // interface down → lost bus
    let down = std::process::Command::new("ip")
        .args(["link", "set", &iface, "down"])
        .status();
    let c = JointCommand::safe(1);
    let lost = down.is_ok_and(|s| s.success())
        && matches!(
            bus.send(&c).and_then(|_| bus.poll(0).map(|_| ())),
            Err(BusError::Lost)
        );
    let _ = std::process::Command::new("ip")
        .args(["link", "set", &iface, "up"])
        .status();
    let _ = IoError::Down;

    let pass = classic_ok && fd_ok && bring_up.is_ok() && states > cycles / 2 && lost;
    println!(
        "{{\"iface\":\"{iface}\",\"classic\":{classic_ok},\"fd\":{fd_ok},\"bring_up\":{},\"bring_up_ms\":{bring_up_ms:.1},\"cycles\":{cycles},\"states\":{states},\"down_is_lost\":{lost}}}",
        bring_up.is_ok()
    );
    println!(
        "{}",
        if pass {
            "CAN-PROBE PASS"
        } else {
            "CAN-PROBE FAIL"
        }
    );
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
