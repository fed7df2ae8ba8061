//! The rig: buses, joints (node ids, scaling, plant constants, limits) and the runner's config
//! file for one protocol. Two buses, the first classic CAN (MTU 16), the second CAN FD (MTU 72),
//! one joint on each, so every scenario crosses both kinds of bus.

use std::fmt::Write as _;

use toptrack_rt::bus::can::mit::MitLimits;

/// The drive protocol of a run (all joints use the same one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// CANopen CiA 402, cyclic synchronous torque.
    Cia402,
    /// MIT-mode actuators.
    Mit,
}

impl Protocol {
    /// The runner config's name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Cia402 => "cia402",
            Self::Mit => "mit",
        }
    }
}

/// One bus.
#[derive(Debug, Clone)]
pub struct BusSpec {
    /// Interface.
    pub iface: String,
    /// CAN FD.
    pub fd: bool,
}

/// One joint.
#[derive(Debug, Clone)]
pub struct JointSpec {
    /// Index into [`Rig::buses`].
    pub bus: usize,
    /// Node id (CiA 402) or motor id (MIT).
    pub node: u8,
    /// Encoder counts per rad (CiA 402; MIT uses motor rad = joint rad).
    pub counts_per_rad: f64,
    /// Rated torque 0x6076 \[N·m\] (CiA 402 target torque is ‰ of it).
    pub rated_torque_nm: f64,
    /// Torque limit of the table \[N·m\] (what the capture check enforces).
    pub tau_max_nm: f64,
    /// Start position \[rad\].
    pub q0: f64,
    /// Plant inertia \[kg·m²\].
    pub inertia: f64,
    /// Plant viscous damping \[N·m·s/rad\].
    pub damping: f64,
    /// Constant load torque the hold has to counter \[N·m\].
    pub load_nm: f64,
}

/// Everything both sides of the bus agree on.
#[derive(Debug, Clone)]
pub struct Rig {
    /// Protocol.
    pub protocol: Protocol,
    /// Buses: `[classic, fd]`.
    pub buses: Vec<BusSpec>,
    /// Joints, in the table's joint order.
    pub joints: Vec<JointSpec>,
    /// Control period \[s\].
    pub period_s: f64,
    /// The emulated drives' own command timeout \[ms\].
    pub drive_timeout_ms: u64,
    /// Runner watchdog: cycles without a fresh state → stop (generous: see [`Rig::runner_toml`]).
    pub stale_cycles: u32,
    /// … and this many more while stopping → fault.
    pub stop_stale_cycles: u32,
    /// Hold after the path end / a completed stop \[ms\].
    pub hold_ms: u64,
    /// MIT packing ranges of every actuator (written to the runner's config unless they are
    /// the mini cheetah's default, and used to decode the capture).
    pub mit_limits: MitLimits,
    /// Frames the runner drains per bus and cycle at most (`[can] rx_budget`).
    pub rx_budget: u32,
}

impl Rig {
    /// The rig of the 2-joint bench table (`rt-runner/data/bench-2dof.topt`: limits ±20, ±10 N·m).
    pub fn bench_2dof(protocol: Protocol, classic: &str, fd: &str) -> Self {
        let joint = |bus: usize, node: u8, tau_max_nm: f64, q0: f64, load_nm: f64| JointSpec {
            bus,
            node,
            counts_per_rad: 10_000.0,
            rated_torque_nm: tau_max_nm,
            tau_max_nm,
            q0,
            inertia: 0.2,
            damping: 0.5,
            load_nm,
        };
        Self {
            protocol,
            buses: vec![
                BusSpec {
                    iface: classic.into(),
                    fd: false,
                },
                BusSpec {
                    iface: fd.into(),
                    fd: true,
                },
            ],
            joints: vec![joint(0, 1, 20.0, 0.3, 4.0), joint(1, 2, 10.0, -0.2, -2.0)],
            period_s: 1e-3,
            drive_timeout_ms: 500,
            stale_cycles: 100,
            stop_stale_cycles: 100,
            hold_ms: 50,
            mit_limits: MitLimits::MINI_CHEETAH,
            rx_budget: 256,
        }
    }

    /// The rig of the thesis scenario (Denso VS-060, scenario 1): joints 0–2 on the classic bus,
    /// 3–5 on the FD bus; CiA 402 rated torque = the table's limit `tau_max` (so 1000 ‰ is the
    /// limit), 10⁵ counts/rad; MIT direct drive (gear 1) with ranges that cover the robot (±6
    /// rad, ±30 rad/s, ±300 N·m). The per-joint plant fields are unused: the coupled robot
    /// (`coupled.rs`) integrates the robot model.
    pub fn thesis_vs060(protocol: Protocol, classic: &str, fd: &str, tau_max: &[f64]) -> Self {
        let mut rig = Self::bench_2dof(protocol, classic, fd);
        rig.joints = tau_max
            .iter()
            .enumerate()
            .map(|(j, &t)| JointSpec {
                bus: usize::from(j >= 3),
                node: (j % 3) as u8 + 1,
                counts_per_rad: 1e5,
                rated_torque_nm: t,
                tau_max_nm: t,
                q0: 0.0,
                inertia: 0.0,
                damping: 0.0,
                load_nm: 0.0,
            })
            .collect();
        rig.mit_limits = MitLimits {
            p_min: -6.0,
            p_max: 6.0,
            v_min: -30.0,
            v_max: 30.0,
            kp_max: 500.0,
            kd_max: 5.0,
            t_min: -300.0,
            t_max: 300.0,
        };
        rig
    }

    /// The runner's config file. Inside a TCG guest the runner cannot hold 1 kHz (wake-ups late
    /// by up to hundreds of ms, a vcan round trip 4 ms at p99), so the watchdog is configured for
    /// the guest: 100 stale cycles before the stop, 100 more before the fault, heartbeat timeout
    /// 1 s, SDO timeout 1 s; priority 0 (SCHED_FIFO could starve the drive threads on 2 vCPUs).
    pub fn runner_toml(&self, metrics: &str) -> String {
        let mut s = format!(
            "transport = \"can\"\nperiod_us = {}\npriority = 0\nlock_memory = false\nlog_level = \"info\"\nmetrics = \"{metrics}\"\n\
             [robot]\nname = \"hil\"\n\
             [watchdog]\nstale_cycles = {}\nstop_stale_cycles = {}\narm_timeout_ms = 5000\n\
             [stop]\nhold_ms = {}\n\
             [can]\nheartbeat_timeout_ms = 1000\ndrive_heartbeat_ms = 20\nsdo_timeout_ms = 1000\nenable_timeout_ms = 10000\nrx_budget = {}\n",
            (self.period_s * 1e6).round() as u64,
            self.stale_cycles,
            self.stop_stale_cycles,
            self.hold_ms,
            self.rx_budget
        );
        for b in &self.buses {
            let _ = writeln!(
                s,
                "[[can.buses]]\ninterface = \"{}\"\nfd = {}{}",
                b.iface,
                b.fd,
                if b.fd { "\ndata_bitrate = 5000000" } else { "" }
            );
        }
        for j in &self.joints {
            let scaling = match self.protocol {
                Protocol::Cia402 => format!(
                    "{{ counts_per_rad = {:?}, rated_torque_nm = {:?} }}",
                    j.counts_per_rad, j.rated_torque_nm
                ),
                Protocol::Mit => "{ counts_per_rad = 1.0 }".into(),
            };
            let _ = writeln!(
                s,
                "[[can.joints]]\ninterface = \"{}\"\nprotocol = \"{}\"\nnode = {}\nscaling = {scaling}",
                self.buses[j.bus].iface,
                self.protocol.name(),
                j.node
            );
            let l = &self.mit_limits;
            if self.protocol == Protocol::Mit && *l != MitLimits::MINI_CHEETAH {
                let _ = writeln!(
                    s,
                    "mit_limits = {{ p_min = {:?}, p_max = {:?}, v_min = {:?}, v_max = {:?}, kp_max = {:?}, kd_max = {:?}, t_min = {:?}, t_max = {:?} }}",
                    l.p_min, l.p_max, l.v_min, l.v_max, l.kp_max, l.kd_max, l.t_min, l.t_max
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated file is what the runner accepts (same parser as `toptrack-rt`).
    #[test]
    fn runner_config_parses() {
        for p in [Protocol::Cia402, Protocol::Mit] {
            let rig = Rig::bench_2dof(p, "vcan0", "vcan1");
            let text = rig.runner_toml("/tmp/m.json");
            let cfg = toptrack_rt::config::Config::from_toml(&text).unwrap();
            let can = toptrack_rt::bus::can::CanConfig::from_toml_value(toml_value(&cfg)).unwrap();
            assert_eq!(can.joints.len(), 2);
            assert!(can.buses[1].fd && !can.buses[0].fd);
            assert_eq!(cfg.watchdog.stale_cycles, rig.stale_cycles);
        }
    }

    /// Scenario 1's rig: six joints, three per bus, the MIT ranges in the config.
    #[test]
    fn thesis_config_parses_with_the_mit_ranges() {
        for p in [Protocol::Cia402, Protocol::Mit] {
            let tau = [120.0, 280.0, 280.0, 120.0, 80.0, 80.0];
            let rig = Rig::thesis_vs060(p, "vcan0", "vcan1", &tau);
            let cfg =
                toptrack_rt::config::Config::from_toml(&rig.runner_toml("/tmp/m.json")).unwrap();
            let can = toptrack_rt::bus::can::CanConfig::from_toml_value(toml_value(&cfg)).unwrap();
            assert_eq!(can.joints.len(), 6);
            assert_eq!((can.bus_of(2), can.bus_of(3)), (Some(0), Some(1)));
            let rated = if p == Protocol::Cia402 { 280.0 } else { 1.0 };
            assert_eq!(can.joints[1].scaling.rated_torque_nm, rated);
            let want = (p == Protocol::Mit).then_some(rig.mit_limits);
            assert_eq!(can.joints[5].mit_limits, want);
        }
    }

    fn toml_value(cfg: &toptrack_rt::config::Config) -> toml::Value {
        toml::Value::Table(cfg.can.clone().unwrap())
    }
}
