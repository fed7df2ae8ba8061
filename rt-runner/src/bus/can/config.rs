//! `CanConfig`: the buses and the joint → (interface, node id, protocol, scaling) map, as found in
//! the runner's TOML under `[can]`.
//!
//! ```toml
//! [can]
//! heartbeat_timeout_ms = 50
//! [[can.buses]]
//! interface = "can0"
//! [[can.buses]]
//! interface = "can1"
//! fd = true
//! data_bitrate = 5000000
//! [[can.joints]]
//! interface = "can0"
//! protocol = "cia402"
//! node = 1
//! scaling = { counts_per_rad = 83443.0, rated_torque_nm = 120.0, direction = 1, offset_rad = 0.0 }
//! [[can.joints]]
//! interface = "can1"
//! protocol = "mit"
//! node = 2
//! scaling = { counts_per_rad = 6.0 }   # MIT: motor rad per joint rad (gear ratio)
//! ```

use super::cia402::Scaling;
use super::mit::MitLimits;
use crate::messages::MAX_DOF;
use serde::Deserialize;

/// The `[can]` section.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// Interfaces used.
    pub buses: Vec<BusConfig>,
    /// Joints, in the robot's joint order.
    pub joints: Vec<JointConfig>,
    /// A CiA 402 drive whose heartbeat is older than this is a lost bus \[ms\]; 0 = off.
    #[serde(default = "d_hb_timeout")]
    pub heartbeat_timeout_ms: u32,
    /// Heartbeat producer time written to the drives (0x1017) \[ms\].
    #[serde(default = "d_hb")]
    pub drive_heartbeat_ms: u16,
    /// Cycle period written to the drives (0x1006) \[µs\].
    #[serde(default = "d_cycle")]
    pub cycle_us: u32,
    /// Synchronous window written to the drives (0x1007) \[µs\].
    #[serde(default = "d_window")]
    pub sync_window_us: u32,
    /// Time allowed for each SDO answer during bring-up \[ms\].
    #[serde(default = "d_sdo")]
    pub sdo_timeout_ms: u32,
    /// Time allowed for every drive to reach *Operation enabled* \[ms\].
    #[serde(default = "d_enable")]
    pub enable_timeout_ms: u32,
    /// Frames drained per socket and cycle at most (bounds the work a flood can cause).
    #[serde(default = "d_rx_budget")]
    pub rx_budget: u32,
}

fn d_hb_timeout() -> u32 {
    50
}
fn d_hb() -> u16 {
    10
}
fn d_cycle() -> u32 {
    1000
}
fn d_window() -> u32 {
    500
}
fn d_sdo() -> u32 {
    100
}
fn d_enable() -> u32 {
    2000
}
fn d_rx_budget() -> u32 {
    256
}
fn d_bitrate() -> u32 {
    1_000_000
}

/// One interface.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// Interface name (`can0`, `vcan1`).
    pub interface: String,
    /// CAN FD with bit-rate switch.
    #[serde(default)]
    pub fd: bool,
    /// Nominal bit rate \[bit/s\] (for the bus-load check; the interface itself is set up by `ip`).
    #[serde(default = "d_bitrate")]
    pub bitrate: u32,
    /// Data bit rate \[bit/s\] (FD only).
    #[serde(default)]
    pub data_bitrate: Option<u32>,
}

/// Drive protocol of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProtocolKind {
    /// CANopen CiA 402, cyclic synchronous torque.
    Cia402,
    /// MIT-mode actuator, torque only.
    Mit,
}

/// One joint.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Interface the drive is on (one of `buses`).
    pub interface: String,
    /// Protocol.
    pub protocol: ProtocolKind,
    /// CANopen node id (1..=127) or MIT motor id (1..=127; the command CAN id).
    pub node: u8,
    /// Scaling, direction, offset. For MIT `counts_per_rad` is motor rad per joint rad.
    pub scaling: Scaling,
    /// MIT: CAN id of the replies (default 0).
    #[serde(default)]
    pub host_id: u16,
    /// MIT: packing ranges (default: the mini cheetah's).
    #[serde(default)]
    pub mit_limits: Option<MitLimits>,
}

/// A bad `[can]` section: the key and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted key, e.g. `can.joints[2].node`.
    pub key: String,
    /// What is wrong.
    pub msg: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "config key `{}`: {}", self.key, self.msg)
    }
}

impl std::error::Error for ConfigError {}

fn bad(key: String, msg: impl Into<String>) -> ConfigError {
    ConfigError {
        key,
        msg: msg.into(),
    }
}

impl CanConfig {
    /// Check cross-field rules: known interfaces, unique ids per bus, one protocol per bus, node
    /// ranges, scaling, at most `MAX_DOF` joints.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.buses.is_empty() {
            return Err(bad("can.buses".into(), "at least one bus is required"));
        }
        if self.joints.is_empty() || self.joints.len() > MAX_DOF {
            return Err(bad(
                "can.joints".into(),
                format!("1..={MAX_DOF} joints required"),
            ));
        }
        for (i, b) in self.buses.iter().enumerate() {
            if self.buses[..i].iter().any(|o| o.interface == b.interface) {
                return Err(bad(format!("can.buses[{i}].interface"), "listed twice"));
            }
            if b.data_bitrate.is_some() && !b.fd {
                return Err(bad(
                    format!("can.buses[{i}].data_bitrate"),
                    "needs fd = true",
                ));
            }
        }
        for (i, j) in self.joints.iter().enumerate() {
            let key = |k: &str| format!("can.joints[{i}].{k}");
            let Some(_) = self.buses.iter().position(|b| b.interface == j.interface) else {
                return Err(bad(
                    key("interface"),
                    format!("`{}` is not in can.buses", j.interface),
                ));
            };
            if !(1..=127).contains(&j.node) {
                return Err(bad(key("node"), "must be 1..=127"));
            }
            j.scaling.validate().map_err(|m| bad(key("scaling"), m))?;
            if let Some(l) = &j.mit_limits {
                if j.protocol != ProtocolKind::Mit {
                    return Err(bad(key("mit_limits"), "only for protocol = \"mit\""));
                }
                l.validate().map_err(|m| bad(key("mit_limits"), m))?;
            }
            if j.protocol == ProtocolKind::Mit && j.host_id == u16::from(j.node) {
                return Err(bad(key("host_id"), "must differ from the motor id"));
            }
            if j.host_id > 0x7FF {
                return Err(bad(key("host_id"), "must be an 11-bit id"));
            }
            for (k, o) in self.joints[..i].iter().enumerate() {
                if o.interface != j.interface {
                    continue;
                }
                if o.protocol != j.protocol {
                    return Err(bad(
                        key("protocol"),
                        format!(
                            "bus `{}` already carries joint {k} with another protocol",
                            j.interface
                        ),
                    ));
                }
                if o.node == j.node {
                    return Err(bad(
                        key("node"),
                        format!("joint {k} uses the same id on `{}`", j.interface),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Index of a joint's bus in `buses`.
    pub fn bus_of(&self, joint: usize) -> Option<usize> {
        let j = self.joints.get(joint)?;
        self.buses.iter().position(|b| b.interface == j.interface)
    }

    /// Parse a TOML `[can]` table's body and validate it.
    pub fn from_toml_value(v: toml::Value) -> Result<Self, ConfigError> {
        let c: Self = v
            .try_into()
            .map_err(|e: toml::de::Error| bad("can".into(), e.to_string()))?;
        c.validate()?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    const OK: &str = r#"
        [[buses]]
        interface = "vcan0"
        [[buses]]
        interface = "vcan1"
        fd = true
        data_bitrate = 5000000
        [[joints]]
        interface = "vcan0"
        protocol = "cia402"
        node = 1
        scaling = { counts_per_rad = 1000.0, rated_torque_nm = 100.0, direction = -1, offset_rad = 0.1 }
        [[joints]]
        interface = "vcan1"
        protocol = "mit"
        node = 2
        scaling = { counts_per_rad = 1.0 }
    "#;

    fn parse(s: &str) -> Result<CanConfig, ConfigError> {
        CanConfig::from_toml_value(
            toml::from_str(s).map_err(|e| bad("can".into(), format!("{e}")))?,
        )
    }

    #[test]
    fn parses_and_validates() {
        let c = parse(OK).unwrap();
        assert_eq!(c.joints.len(), 2);
        assert_eq!(c.joints[0].scaling.direction, -1);
        assert_eq!(c.joints[1].scaling.rated_torque_nm, 1.0);
        assert_eq!(c.bus_of(1), Some(1));
        assert_eq!(c.heartbeat_timeout_ms, 50);
    }

    #[test]
    fn errors_name_the_key() {
        let e = parse(&OK.replace("node = 2", "node = 2\nspeed = 3")).unwrap_err();
        assert!(e.msg.contains("unknown field `speed`"), "{e}");
        let e = parse(&OK.replace(
            "interface = \"vcan1\"\n        protocol",
            "interface = \"can9\"\n        protocol",
        ))
        .unwrap_err();
        assert_eq!(e.key, "can.joints[1].interface");
        let e = parse(&OK.replace("node = 1", "node = 0")).unwrap_err();
        assert_eq!(e.key, "can.joints[0].node");
        let e = parse(&OK.replace("direction = -1", "direction = 2")).unwrap_err();
        assert_eq!(e.key, "can.joints[0].scaling");
        let two_on_one = OK.replace(
            "interface = \"vcan1\"\n        protocol = \"mit\"\n        node = 2",
            "interface = \"vcan0\"\n        protocol = \"cia402\"\n        node = 1",
        );
        let e = parse(&two_on_one).unwrap_err();
        assert_eq!(e.key, "can.joints[1].node", "{e}");
    }
}
