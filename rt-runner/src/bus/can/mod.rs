//! SocketCAN transport and drive protocols.
//!
//! - [`frames`]: the `Copy` frame type, protocol errors, `candump -L` parse/write.
//! - [`cia402`]: CANopen + CiA 402 cyclic synchronous torque (pure encode/decode, state machine).
//! - [`mit`]: the MIT-mode actuator protocol (pure).
//! - [`busload`]: bits per frame and bus load of a joint → bus mapping.
//! - [`emu_cia402`], [`emu_mit`]: drive-side emulations (pure state machines).
//! - [`io`]: the socket abstraction (send / try-receive) with replay and mock sockets.
//! - [`config`]: `CanConfig` (joint → interface, node, protocol, scaling).
//! - [`transport`]: the per-cycle master over any [`io::CanIo`] sockets.
//! - [`socketcan`]: the Linux SocketCAN socket (the only OS code here).

pub mod busload;
pub mod capture;
pub mod cia402;
pub mod config;
pub mod emu_cia402;
pub mod emu_mit;
pub mod frames;
pub mod io;
pub mod mit;
pub mod socketcan;
pub mod transport;

pub use config::CanConfig;
pub use frames::{CanError, CanFrame, RxFrame};
pub use io::CanIo;
pub use transport::CanBus;
