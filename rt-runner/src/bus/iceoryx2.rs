//! iceoryx2 publish–subscribe transport: one [`JointState`] per cycle on
//! `toptrack/<robot>/state` (robot → runner) and one [`JointCommand`] on
//! `toptrack/<robot>/command` (runner → robot). Zero-copy shared memory, no daemon.
//!
//! The runner polls the subscriber without blocking and keeps only the newest sample; iceoryx2 is
//! a mailbox, never the clock. Both sides must create the services with `service_settings!`'s
//! QoS (iceoryx2 rejects opening a service with different settings). [`RobotPort`] is the robot
//! side (test peer, simulated robot).

use iceoryx2::node::NodeBuilder;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{SignalHandlingMode, ipc};
use iceoryx2::service::service_name::ServiceName;

use super::{Bus, BusError};
use crate::messages::{JointCommand, JointState};

/// Samples buffered per subscriber (the runner drains all and keeps the newest).
pub const BUFFER: usize = 4;

/// `toptrack/<robot>/state`.
#[must_use]
pub fn state_service(robot: &str) -> String {
    format!("toptrack/{robot}/state")
}

/// `toptrack/<robot>/command`.
#[must_use]
pub fn command_service(robot: &str) -> String {
    format!("toptrack/{robot}/command")
}

type Node = iceoryx2::node::Node<ipc::Service>;

fn node() -> Result<Node, BusError> {
    // iceoryx2 logs to stdout/stderr from whatever thread calls it: errors only.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    // Our own SIGINT/SIGTERM handler (rt.rs) must stay in charge.
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|_| BusError::BringUp { joint: None })
}

fn name(s: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(s).map_err(|_| BusError::Other("invalid iceoryx2 service name"))
}

/// Open-or-create one service with the QoS both sides share: no history, [`BUFFER`]-deep
/// subscriber queue with safe overflow (the oldest sample is overwritten), one publisher.
macro_rules! service_settings {
    ($node:expr, $name:expr, $ty:ty) => {
        $node
            .service_builder(&$name)
            .publish_subscribe::<$ty>()
            .history_size(0)
            .subscriber_max_buffer_size(BUFFER)
            .enable_safe_overflow(true)
            .max_publishers(1)
            .max_subscribers(4)
            .open_or_create()
            .map_err(|_| BusError::BringUp { joint: None })
    };
}

/// The runner side: subscribes to states, publishes commands.
pub struct Iceoryx2Bus {
    dof: usize,
    state_sub: Subscriber<ipc::Service, JointState, ()>,
    cmd_pub: Publisher<ipc::Service, JointCommand, ()>,
    /// [`Bus::oldest_drained_seq`] of the last poll.
    oldest_drained: Option<u64>,
    _node: Node,
}

impl core::fmt::Debug for Iceoryx2Bus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Iceoryx2Bus")
            .field("dof", &self.dof)
            .finish_non_exhaustive()
    }
}

impl Iceoryx2Bus {
    /// Create the node, both services and both ports (allocates; before the loop).
    ///
    /// # Errors
    /// [`BusError::BringUp`] if iceoryx2 refuses (e.g. a service with other settings exists).
    pub fn open(robot: &str, dof: usize) -> Result<Self, BusError> {
        let node = node()?;
        let state = service_settings!(node, name(&state_service(robot))?, JointState)?;
        let cmd = service_settings!(node, name(&command_service(robot))?, JointCommand)?;
        let state_sub = state
            .subscriber_builder()
            .create()
            .map_err(|_| BusError::BringUp { joint: None })?;
        let cmd_pub = cmd
            .publisher_builder()
            .create()
            .map_err(|_| BusError::BringUp { joint: None })?;
        Ok(Self {
            dof,
            state_sub,
            cmd_pub,
            oldest_drained: None,
            _node: node,
        })
    }
}

impl Bus for Iceoryx2Bus {
    fn name(&self) -> &'static str {
        "iceoryx2"
    }

    fn dof(&self) -> usize {
        self.dof
    }

    fn poll(&mut self, _now_ns: u64) -> Result<Option<JointState>, BusError> {
        let mut newest: Option<JointState> = None;
        self.oldest_drained = None;
        let mut oldest = None;
        loop {
            match self.state_sub.receive() {
                Ok(Some(sample)) => {
                    if let Some(previous) = newest {
                        oldest.get_or_insert(previous.seq);
                    }
                    newest = Some(*sample.payload());
                }
                Ok(None) => {
                    self.oldest_drained = oldest;
                    return Ok(newest);
                }
                Err(_) => return Err(BusError::Lost),
            }
        }
    }

    fn oldest_drained_seq(&self) -> Option<u64> {
        self.oldest_drained
    }

    fn send(&mut self, cmd: &JointCommand) -> Result<(), BusError> {
        self.cmd_pub
            .send_copy(*cmd)
            .map(|_| ())
            .map_err(|_| BusError::Lost)
    }

    fn safe_state(&mut self) {
        let _ = self.cmd_pub.send_copy(JointCommand::safe(self.dof as u32));
    }
}

/// The robot side: publishes states, receives commands (the test peer and `toptrack sim-robot`).
pub struct RobotPort {
    state_pub: Publisher<ipc::Service, JointState, ()>,
    cmd_sub: Subscriber<ipc::Service, JointCommand, ()>,
    _node: Node,
}

impl core::fmt::Debug for RobotPort {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RobotPort").finish_non_exhaustive()
    }
}

impl RobotPort {
    /// Open the robot side of `toptrack/<robot>/…`.
    ///
    /// # Errors
    /// [`BusError::BringUp`] if iceoryx2 refuses.
    pub fn open(robot: &str) -> Result<Self, BusError> {
        let node = node()?;
        let state = service_settings!(node, name(&state_service(robot))?, JointState)?;
        let cmd = service_settings!(node, name(&command_service(robot))?, JointCommand)?;
        let state_pub = state
            .publisher_builder()
            .create()
            .map_err(|_| BusError::BringUp { joint: None })?;
        let cmd_sub = cmd
            .subscriber_builder()
            .create()
            .map_err(|_| BusError::BringUp { joint: None })?;
        Ok(Self {
            state_pub,
            cmd_sub,
            _node: node,
        })
    }

    /// Publish one state.
    ///
    /// # Errors
    /// [`BusError::Lost`] if iceoryx2 fails.
    pub fn publish(&self, s: &JointState) -> Result<(), BusError> {
        self.state_pub
            .send_copy(*s)
            .map(|_| ())
            .map_err(|_| BusError::Lost)
    }

    /// The newest command since the last call, non-blocking.
    ///
    /// # Errors
    /// [`BusError::Lost`] if iceoryx2 fails.
    pub fn poll_command(&self) -> Result<Option<JointCommand>, BusError> {
        let mut newest = None;
        loop {
            match self.cmd_sub.receive() {
                Ok(Some(sample)) => newest = Some(*sample.payload()),
                Ok(None) => return Ok(newest),
                Err(_) => return Err(BusError::Lost),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_queued_states_return_the_newest_and_report_the_oldest() {
        let robot = format!("oldest-drained-{}", std::process::id());
        let mut bus = Iceoryx2Bus::open(&robot, 1).unwrap();
        let port = RobotPort::open(&robot).unwrap();
        let state = |seq| JointState {
            seq,
            dof: 1,
            ..JointState::ZERO
        };
        port.publish(&state(1)).unwrap();
        assert_eq!(bus.poll(0).unwrap().map(|s| s.seq), Some(1));
        assert_eq!(bus.oldest_drained_seq(), None);
        port.publish(&state(2)).unwrap();
        port.publish(&state(3)).unwrap();
        assert_eq!(bus.poll(0).unwrap().map(|s| s.seq), Some(3));
        assert_eq!(bus.oldest_drained_seq(), Some(2));
        assert_eq!(bus.poll(0).unwrap(), None);
        assert_eq!(bus.oldest_drained_seq(), None);
    }
}
