//! Wire messages between the runner and the robot side, fixed-size and `#[repr(C)]`.
//!
//! The same two structs are the iceoryx2 payloads (one message per cycle each way) and the
//! transport-neutral currency of the [`Bus`](crate::bus::Bus) trait: a CAN transport assembles one
//! [`JointState`] from its per-joint frames and splits one [`JointCommand`] into per-joint frames.
//!
//! Layout rules (so that a C/C++ peer can share the types): only `u64`/`u32`/`f64` fields and arrays of
//! them, ordered so there is no padding; arrays are [`MAX_DOF`] long and only the first `dof` entries
//! are meaningful (the rest are zero). Units: rad, rad/s, N·m; stamps are `CLOCK_MONOTONIC` nanoseconds.

use iceoryx2::prelude::ZeroCopySend;

/// Capacity of the joint arrays in every message; a robot uses the first `dof` entries.
pub const MAX_DOF: usize = 8;

/// Bits of [`JointState::status`]. Zero means "all drives enabled and healthy".
pub mod status {
    /// At least one drive reports a fault (CiA 402 *Fault*, MIT error code, EMCY …);
    /// [`JointState::fault_mask`](super::JointState::fault_mask) says which joints.
    pub const DRIVE_FAULT: u32 = 1 << 0;
    /// At least one drive is not in its torque-accepting state (CiA 402 not *Operation enabled*).
    pub const NOT_ENABLED: u32 = 1 << 1;
    /// The robot side has engaged its brakes or safe torque off.
    pub const SAFE_STATE: u32 = 1 << 2;
    /// The state was assembled from frames of different cycles (a CAN joint answered late):
    /// the values are valid but not simultaneous.
    pub const STALE_JOINT: u32 = 1 << 3;
    /// The robot side saw the command stream stop (its own watchdog fired).
    pub const NO_COMMAND: u32 = 1 << 4;
}

/// One sample of the robot's joint state, robot → runner.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct JointState {
    /// Sequence number, +1 per sample from the robot side; the runner flags gaps and reordering.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` time of the measurement in ns (for CAN: reception of the last joint's frame).
    pub stamp_ns: u64,
    /// Number of meaningful joints (≤ [`MAX_DOF`]).
    pub dof: u32,
    /// [`status`] bits.
    pub status: u32,
    /// Bit `i` set: joint `i`'s drive reports a fault (with [`status::DRIVE_FAULT`]).
    pub fault_mask: u32,
    /// Drive-specific fault code of the first faulted joint (CiA 402 error code, MIT error byte), or 0.
    pub fault_code: u32,
    /// Joint positions, rad.
    pub q: [f64; MAX_DOF],
    /// Joint velocities, rad/s.
    pub qd: [f64; MAX_DOF],
    /// Measured joint torques, N·m (NaN-free; 0 where the drive does not measure it).
    pub tau_measured: [f64; MAX_DOF],
}

impl JointState {
    /// All-zero state (seq 0, dof 0).
    pub const ZERO: Self = Self {
        seq: 0,
        stamp_ns: 0,
        dof: 0,
        status: 0,
        fault_mask: 0,
        fault_code: 0,
        q: [0.0; MAX_DOF],
        qd: [0.0; MAX_DOF],
        tau_measured: [0.0; MAX_DOF],
    };
}

impl Default for JointState {
    fn default() -> Self {
        Self::ZERO
    }
}

/// What the robot side must do with a [`JointCommand`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandMode {
    /// Apply [`JointCommand::tau`] (cyclic synchronous torque).
    Torque = 1,
    /// Apply zero torque (drives stay enabled; gravity is not compensated).
    ZeroTorque = 2,
    /// Go to the drive's safe state: brakes / quick stop / disable. `tau` is ignored.
    SafeState = 3,
}

impl CommandMode {
    /// Decode the `mode` field; unknown values are `None` (the robot side must treat them as
    /// [`CommandMode::SafeState`]).
    #[must_use]
    pub const fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Torque),
            2 => Some(Self::ZeroTorque),
            3 => Some(Self::SafeState),
            _ => None,
        }
    }
}

/// One torque command, runner → robot.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct JointCommand {
    /// Sequence number, +1 per command.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` time the command was computed, ns.
    pub stamp_ns: u64,
    /// `seq` of the [`JointState`] this command was computed from (0: none yet); lets a lockstep
    /// peer and the metrics pair commands with states.
    pub state_seq: u64,
    /// Number of meaningful joints (≤ [`MAX_DOF`]).
    pub dof: u32,
    /// A [`CommandMode`] as `u32`.
    pub mode: u32,
    /// Joint torques, N·m, already clamped to the table's limits.
    pub tau: [f64; MAX_DOF],
}

impl JointCommand {
    /// A safe-state command for `dof` joints.
    #[must_use]
    pub const fn safe(dof: u32) -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            state_seq: 0,
            dof,
            mode: CommandMode::SafeState as u32,
            tau: [0.0; MAX_DOF],
        }
    }

    /// The decoded mode (unknown → `None`).
    #[must_use]
    pub const fn mode(&self) -> Option<CommandMode> {
        CommandMode::from_u32(self.mode)
    }
}

impl Default for JointCommand {
    fn default() -> Self {
        Self::safe(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_has_no_padding() {
        assert_eq!(
            core::mem::size_of::<JointState>(),
            8 + 8 + 4 * 4 + 3 * 8 * MAX_DOF
        );
        assert_eq!(
            core::mem::size_of::<JointCommand>(),
            3 * 8 + 2 * 4 + 8 * MAX_DOF
        );
        assert_eq!(core::mem::align_of::<JointState>(), 8);
    }

    #[test]
    fn mode_round_trip() {
        for m in [
            CommandMode::Torque,
            CommandMode::ZeroTorque,
            CommandMode::SafeState,
        ] {
            assert_eq!(CommandMode::from_u32(m as u32), Some(m));
        }
        assert_eq!(CommandMode::from_u32(0), None);
    }
}
