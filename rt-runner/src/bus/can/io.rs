//! The socket abstraction under the CAN transport: "send one frame / try to receive one frame",
//! never blocking. Implemented by the Linux socket ([`super::socketcan::SocketCanIo`]), by
//! [`ReplaySocket`] (a recorded `candump -L` log) and by [`EmulatedBus`] (emulated drives answer
//! in-process), so everything above the socket is tested without a kernel CAN stack.

use super::emu_cia402::EmulatedCia402Drive;
use super::emu_mit::EmulatedMitActuator;
use super::frames::{CanFrame, CandumpError, RxFrame, parse_candump_line};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// Socket-level failures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IoError {
    /// The interface is down or gone (`ENETDOWN`, `ENODEV`, `ENXIO`).
    Down,
    /// The transmit queue is full (`ENOBUFS`, `EAGAIN` on write): the frame was not sent.
    TxFull,
    /// Any other OS error.
    Os {
        /// errno
        errno: i32,
    },
}

impl core::fmt::Display for IoError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Down => write!(f, "CAN interface down"),
            Self::TxFull => write!(f, "CAN transmit queue full"),
            Self::Os { errno } => write!(f, "CAN socket error (errno {errno})"),
        }
    }
}

impl core::error::Error for IoError {}

/// A non-blocking CAN socket.
pub trait CanIo: Send {
    /// Queue one frame for transmission; never blocks.
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError>;
    /// The next received frame, `Ok(None)` when nothing is waiting; never blocks.
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError>;
}

impl<T: CanIo + ?Sized> CanIo for Box<T> {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        (**self).send(f)
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        (**self).try_recv()
    }
}

/// Replays the frames of one interface from a `candump -L` log, gated by a replay clock: a frame
/// becomes receivable once [`ReplaySocket::advance_to`] passed its timestamp. Sent frames are
/// recorded in [`ReplaySocket::sent`].
#[derive(Debug, Clone, Default)]
pub struct ReplaySocket {
    frames: VecDeque<(u64, RxFrame)>,
    now_us: u64,
    /// Everything sent through this socket.
    pub sent: Vec<CanFrame>,
    /// Set to make every call fail with [`IoError::Down`] (interface-down injection).
    pub down: bool,
}

impl ReplaySocket {
    /// Parse `log` (one `candump -L` line each; blank lines and `#` comments skipped) and keep the
    /// frames of `iface`. Timestamps are made relative to the first line. Errors name the line
    /// (1-based) and the problem.
    pub fn from_candump(log: &str, iface: &str) -> Result<Self, (usize, CandumpError)> {
        let mut frames = VecDeque::new();
        let mut t0 = None;
        for (i, line) in log.lines().enumerate() {
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let r = parse_candump_line(l).map_err(|e| (i + 1, e))?;
            let t0 = *t0.get_or_insert(r.time_us);
            if r.iface == iface {
                frames.push_back((r.time_us.saturating_sub(t0), r.frame));
            }
        }
        Ok(Self {
            frames,
            ..Self::default()
        })
    }

    /// Frames still to be delivered.
    pub fn remaining(&self) -> usize {
        self.frames.len()
    }

    /// Advance the replay clock \[µs since the first log line\].
    pub fn advance_to(&mut self, t_us: u64) {
        self.now_us = t_us;
    }

    /// Release every remaining frame regardless of time.
    pub fn release_all(&mut self) {
        self.now_us = u64::MAX;
    }
}

impl CanIo for ReplaySocket {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        if self.down {
            return Err(IoError::Down);
        }
        self.sent.push(*f);
        Ok(())
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        if self.down {
            return Err(IoError::Down);
        }
        match self.frames.front() {
            Some(&(t, f)) if t <= self.now_us => {
                self.frames.pop_front();
                Ok(Some(f))
            }
            _ => Ok(None),
        }
    }
}

/// One emulated device on an [`EmulatedBus`].
#[derive(Debug, Clone)]
pub enum EmulatedDevice {
    /// A CiA 402 drive.
    Cia402(EmulatedCia402Drive),
    /// An MIT actuator.
    Mit(EmulatedMitActuator),
}

/// Fault injection on an [`EmulatedBus`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Injection {
    /// Drop every frame the devices send.
    pub mute: bool,
    /// The interface is down: every call fails.
    pub down: bool,
}

/// In-process bus of emulated devices: what is sent reaches every device at the bus clock
/// `now_ns`, their answers queue up for [`CanIo::try_recv`]. Extra frames (a flood, wrong DLC,
/// error frames) can be injected with [`EmulatedBus::inject`].
#[derive(Debug, Clone, Default)]
pub struct EmulatedBus {
    /// The devices.
    pub devices: Vec<EmulatedDevice>,
    /// Bus clock \[ns\], set by the test or the simulator.
    pub now_ns: u64,
    /// Fault injection switches.
    pub fault: Injection,
    /// Everything sent by the master.
    pub log: Vec<CanFrame>,
    /// When set, every frame on the wire (both directions) with the bus clock, for writing a
    /// `candump -L` capture.
    pub capture: Option<Vec<(u64, RxFrame)>>,
    rx: VecDeque<RxFrame>,
    scratch: Vec<CanFrame>,
}

impl EmulatedBus {
    /// A bus with these devices.
    pub fn new(devices: Vec<EmulatedDevice>) -> Self {
        Self {
            devices,
            ..Self::default()
        }
    }

    /// Queue a frame as if another node had sent it.
    pub fn inject(&mut self, f: RxFrame) {
        self.rx.push_back(f);
    }

    /// Run the devices' periodic work (heartbeats, timeouts) at `now_ns`.
    pub fn tick(&mut self, now_ns: u64) {
        self.now_ns = now_ns;
        let mut out = core::mem::take(&mut self.scratch);
        out.clear();
        for d in &mut self.devices {
            if let EmulatedDevice::Cia402(d) = d {
                d.tick(now_ns, &mut out);
            }
        }
        self.deliver(&out);
        self.scratch = out;
    }

    fn deliver(&mut self, out: &[CanFrame]) {
        if let Some(c) = self.capture.as_mut()
            && !self.fault.mute
        {
            c.extend(out.iter().map(|f| (self.now_ns, RxFrame::Data(*f))));
        }
        if !self.fault.mute {
            self.rx.extend(out.iter().map(|f| RxFrame::Data(*f)));
        }
    }

    /// Wrap in a shareable socket handle (the test keeps one clone to drive the devices).
    pub fn shared(self) -> SharedBus {
        SharedBus(Arc::new(Mutex::new(self)))
    }
}

impl CanIo for EmulatedBus {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        if self.fault.down {
            return Err(IoError::Down);
        }
        self.log.push(*f);
        if let Some(c) = self.capture.as_mut() {
            c.push((self.now_ns, RxFrame::Data(*f)));
        }
        let mut out = core::mem::take(&mut self.scratch);
        out.clear();
        let now = self.now_ns;
        for d in &mut self.devices {
            match d {
                EmulatedDevice::Cia402(d) => d.on_frame(f, now, &mut out),
                EmulatedDevice::Mit(d) => d.on_frame(f, now, &mut out),
            }
        }
        self.deliver(&out);
        self.scratch = out;
        Ok(())
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        if self.fault.down {
            return Err(IoError::Down);
        }
        Ok(self.rx.pop_front())
    }
}

/// A cloneable handle to an [`EmulatedBus`] (tests only; it locks a mutex).
#[derive(Debug, Clone)]
pub struct SharedBus(pub Arc<Mutex<EmulatedBus>>);

impl SharedBus {
    /// Run `f` on the bus.
    pub fn with<R>(&self, f: impl FnOnce(&mut EmulatedBus) -> R) -> R {
        let mut g = match self.0.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        f(&mut g)
    }
}

impl CanIo for SharedBus {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        self.with(|b| b.send(f))
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        self.with(|b| b.try_recv())
    }
}

/// An in-memory bus between separate endpoints, as a vcan interface without loopback: a frame
/// sent by one endpoint is received by every other endpoint, in order. Used to run the CAN
/// master ([`super::CanBus`]) against the simulated robot ([`crate::sim::can_robot`]) without a
/// kernel CAN stack (tests only; it locks a mutex).
#[derive(Debug, Clone, Default)]
pub struct MemoryBus {
    queues: Arc<Mutex<Vec<VecDeque<RxFrame>>>>,
}

/// One endpoint of a [`MemoryBus`].
#[derive(Debug, Clone)]
pub struct MemoryEndpoint {
    bus: MemoryBus,
    index: usize,
}

impl MemoryBus {
    /// An empty bus.
    pub fn new() -> Self {
        Self::default()
    }

    /// Attach a new endpoint; it receives what the others send from now on.
    pub fn endpoint(&self) -> MemoryEndpoint {
        let mut q = match self.queues.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        q.push(VecDeque::new());
        MemoryEndpoint {
            bus: self.clone(),
            index: q.len() - 1,
        }
    }

    fn with<R>(&self, f: impl FnOnce(&mut Vec<VecDeque<RxFrame>>) -> R) -> R {
        let mut g = match self.queues.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        f(&mut g)
    }
}

impl CanIo for MemoryEndpoint {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        let me = self.index;
        self.bus.with(|qs| {
            for (i, q) in qs.iter_mut().enumerate() {
                if i != me {
                    q.push_back(RxFrame::Data(*f));
                }
            }
        });
        Ok(())
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        let me = self.index;
        Ok(self.bus.with(|qs| qs[me].pop_front()))
    }
}
