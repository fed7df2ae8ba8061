//! The transport trait between the RT loop and the robot: [`Bus`].
//!
//! Implementations: [`iceoryx2`] (one [`JointState`] / [`JointCommand`] message per cycle over shared
//! memory), [`replay`] (scripted states for tests, no I/O), and the SocketCAN transport under `bus/can/`
//! (per-joint frames on one or several interfaces, CiA 402 or MIT protocol).
//!
//! # Calling contract (what the loop does, once per cycle)
//!
//! ```text
//! start-up (non-RT, may block/allocate):  bus.bring_up()?            // NMT, SDO, 402 → Operation enabled
//! every cycle (RT):                       bus.poll(now_ns)           // drain, never block
//!                                         … compute …
//!                                         bus.send(&cmd)             // queue/write, never block
//! on stop / fault / exit:                 bus.safe_state()           // best effort, may be called repeatedly
//! ```
//!
//! # Rules for implementations
//!
//! * **`poll` and `send` are real-time code**: no allocation, no locks that a non-RT thread may hold,
//!   no blocking syscalls. Non-blocking `read`/`write`/`recvmmsg` on a socket are fine. Anything
//!   that needs allocation or waiting (SDO upload/download, the CiA 402 enable sequence, service
//!   discovery) belongs in [`Bus::bring_up`].
//! * **The bus is a mailbox, never the clock.** The runner paces the loop with `clock_nanosleep` on
//!   `CLOCK_MONOTONIC`; `now_ns` passed to `poll` is that clock. Do not wait for a frame.
//! * `poll` returns the **newest complete** joint state received since the previous call, or
//!   `Ok(None)` when nothing new arrived (the runner's watchdog counts those cycles — a transport must
//!   not invent or repeat states). Older queued states are dropped, not returned later.
//!   - A multi-frame transport (CAN: one TPDO/reply per joint, possibly on several buses) assembles
//!     the message itself: it returns `Some` when every joint of the cycle has reported, sets `seq`
//!     to its own cycle counter (+1 per assembled state), `stamp_ns` to the `CLOCK_MONOTONIC`
//!     reception time of the last frame, and maps drive state into [`status`](crate::messages::status)
//!     bits / `fault_mask` / `fault_code` (EMCY, 402 *Fault*, MIT error byte). If some joints are
//!     missing it returns `Ok(None)`; it may instead return the partial state with
//!     [`status::STALE_JOINT`](crate::messages::status::STALE_JOINT) set (the runner treats that as
//!     "no fresh state").
//!   - Positions/velocities/torques are in SI joint units after the transport's scaling, direction
//!     and offset; the runner range-checks them.
//! * `Err(BusError)` from `poll`/`send` means the transport itself is broken or gone (interface down,
//!   bus-off, heartbeat lost, peer process gone). The runner treats any error as **lost bus** and
//!   starts the stop sequence; it keeps calling `send` (stop torques) and `poll` in case it recovers.
//! * `send` receives torques already clamped to the table's limits. `cmd.mode` may be
//!   [`CommandMode::ZeroTorque`](crate::messages::CommandMode) or `SafeState`; honour them. A SYNC
//!   producer (CiA 402) emits SYNC right after the RPDOs in `send` (so drives latch this cycle's
//!   target and sample their actual values for the next `poll`).
//! * `safe_state` puts every drive into its safe state (quick stop / disable voltage / brakes / zero
//!   torque for MIT), best effort, no panics, may block briefly (it is only called when leaving).
//!
//! [`JointState`]: crate::messages::JointState
//! [`JointCommand`]: crate::messages::JointCommand

// The SocketCAN transport (CiA 402 / MIT): implements [`Bus`], built from `Config::can`.
pub mod can;
pub mod iceoryx2;
pub mod replay;

use core::fmt;

use crate::messages::{JointCommand, JointState};

/// Why a transport failed. `Copy` and allocation-free so it can cross the RT loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusError {
    /// Bring-up failed (service creation, NMT/SDO, the 402 enable sequence …); `joint` if it is
    /// joint-specific.
    BringUp {
        /// The joint that failed, if any.
        joint: Option<u8>,
    },
    /// The link is gone: interface down, CAN bus-off, heartbeat timeout, or the peer process vanished.
    Lost,
    /// An OS error on the socket/shared memory (raw `errno`).
    Io {
        /// `errno` value.
        errno: i32,
    },
    /// The transport's outgoing queue is full (frames could not be written this cycle).
    TxOverflow,
    /// A frame or message could not be decoded.
    Protocol {
        /// The joint whose frame was bad, if known.
        joint: Option<u8>,
    },
    /// Anything else, with a static explanation.
    Other(&'static str),
}

impl fmt::Display for BusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BringUp { joint: Some(j) } => write!(f, "bus bring-up failed at joint {j}"),
            Self::BringUp { joint: None } => write!(f, "bus bring-up failed"),
            Self::Lost => write!(f, "bus lost"),
            Self::Io { errno } => write!(f, "bus I/O error (errno {errno})"),
            Self::TxOverflow => write!(f, "bus transmit queue full"),
            Self::Protocol { joint: Some(j) } => write!(f, "undecodable frame from joint {j}"),
            Self::Protocol { joint: None } => write!(f, "undecodable frame"),
            Self::Other(s) => write!(f, "bus error: {s}"),
        }
    }
}

impl std::error::Error for BusError {}

/// A transport to the robot's drives. See the [module docs](self) for the full contract.
///
/// Not required to be `Send`: the runner constructs the transport inside the RT thread (iceoryx2
/// ports are thread-bound), from a factory closure.
pub trait Bus {
    /// Short name for logs and metrics (`"iceoryx2"`, `"can"`, `"replay"`).
    fn name(&self) -> &'static str;

    /// Number of joints this transport drives.
    fn dof(&self) -> usize;

    /// Non-RT bring-up before the loop: open sockets/services, configure drives, enable them.
    /// May block and allocate. Default: nothing to do.
    ///
    /// # Errors
    /// [`BusError::BringUp`] (or any other variant) when the drives cannot be made ready.
    fn bring_up(&mut self) -> Result<(), BusError> {
        Ok(())
    }

    /// Non-blocking: the newest complete joint state since the last call, `Ok(None)` if none.
    /// `now_ns` is the runner's `CLOCK_MONOTONIC` time at the start of this cycle.
    ///
    /// # Errors
    /// The link is broken ([`BusError::Lost`], [`BusError::Io`] …): the runner stops the robot.
    fn poll(&mut self, now_ns: u64) -> Result<Option<JointState>, BusError>;

    /// `seq` of the oldest state the last [`Bus::poll`] drained when it drained several and
    /// returned only the newest (states that queued up within one cycle); `None` when it
    /// returned the only state it drained. The runner judges sequence gaps against this one:
    /// states 16 and 17 drained together after 15 are no gap, although 17 is returned.
    /// Default: `None` (a transport that assembles one state per cycle, like CAN).
    fn oldest_drained_seq(&self) -> Option<u64> {
        None
    }

    /// Non-blocking: hand one command to the drives (torques already clamped).
    ///
    /// # Errors
    /// As for [`Bus::poll`].
    fn send(&mut self, cmd: &JointCommand) -> Result<(), BusError>;

    /// Put every drive into its safe state. Best effort, idempotent; called when leaving the loop
    /// (after a stop, on a fault, when no state ever arrived) and on drop paths.
    fn safe_state(&mut self);
}

impl<B: Bus + ?Sized> Bus for Box<B> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn dof(&self) -> usize {
        (**self).dof()
    }
    fn bring_up(&mut self) -> Result<(), BusError> {
        (**self).bring_up()
    }
    fn poll(&mut self, now_ns: u64) -> Result<Option<JointState>, BusError> {
        (**self).poll(now_ns)
    }
    fn oldest_drained_seq(&self) -> Option<u64> {
        (**self).oldest_drained_seq()
    }
    fn send(&mut self, cmd: &JointCommand) -> Result<(), BusError> {
        (**self).send(cmd)
    }
    fn safe_state(&mut self) {
        (**self).safe_state();
    }
}
