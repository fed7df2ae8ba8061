//! A scripted, allocation-free (after construction) transport for tests and dry runs: a unit-mass
//! double-integrator "robot" per joint, driven by the commands it receives, plus fault injection
//! at given poll indices. No I/O, no sleeping; pair it with [`MockClock`](crate::cycle::MockClock).

use super::{Bus, BusError};
use crate::messages::{CommandMode, JointCommand, JointState, MAX_DOF};

/// What happens at one poll.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inject {
    /// Return nothing this poll (a dropped message).
    Drop,
    /// Return nothing from this poll on (the peer died).
    Die,
    /// Return this error this poll.
    Error(BusError),
    /// Return this error from this poll on.
    Lose(BusError),
    /// Set q\[joint\] to this value in this poll's state.
    SetQ(usize, f64),
    /// Set q̇\[joint\] to this value in this poll's state.
    SetQd(usize, f64),
    /// OR these status bits in (and set the fault mask/code) from this poll on.
    Status {
        /// Status bits.
        bits: u32,
        /// Fault mask.
        mask: u32,
        /// Fault code.
        code: u32,
    },
    /// Add this to the sequence number from this poll on (gap if > 0).
    SeqJump(i64),
    /// Two states queued since the last poll: the first is drained and dropped, the newest
    /// (seq + 2) returned, and [`Bus::oldest_drained_seq`] reports the first.
    Queued,
    /// Return the previous state again (same seq).
    Repeat,
    /// From this poll on, joint `j` keeps reporting this poll's q and q̇ (with fresh seqs):
    /// a frozen drive.
    Freeze(usize),
}

/// The scripted bus.
#[derive(Debug, Clone)]
pub struct ReplayBus {
    dof: usize,
    /// Plant: positions, velocities.
    q: [f64; MAX_DOF],
    qd: [f64; MAX_DOF],
    /// Viscous damping of the plant, N·m·s/rad.
    pub damping: f64,
    dt: f64,
    polls: usize,
    seq: u64,
    seq_offset: i64,
    status: (u32, u32, u32),
    dead: bool,
    lost: Option<BusError>,
    last_sent: Option<JointCommand>,
    prev: Option<JointState>,
    oldest_drained: Option<u64>,
    frozen: Option<(usize, f64, f64)>,
    injects: Vec<(usize, Inject)>,
    /// Every command received, up to the capacity given to [`ReplayBus::new`].
    pub sent: Vec<JointCommand>,
    /// Number of `safe_state` calls.
    pub safe_state_calls: u32,
    /// Time stamp base (set from `now_ns` at each poll).
    now: u64,
}

impl ReplayBus {
    /// A `dof`-joint plant at `q0`, integrated with step `dt`, recording up to `capacity` commands.
    #[must_use]
    pub fn new(dof: usize, q0: &[f64], dt: f64, capacity: usize) -> Self {
        let mut q = [0.0; MAX_DOF];
        for (d, s) in q.iter_mut().zip(q0) {
            *d = *s;
        }
        Self {
            dof,
            q,
            qd: [0.0; MAX_DOF],
            damping: 0.0,
            dt,
            polls: 0,
            seq: 0,
            seq_offset: 0,
            status: (0, 0, 0),
            dead: false,
            lost: None,
            last_sent: None,
            prev: None,
            oldest_drained: None,
            frozen: None,
            injects: Vec::new(),
            sent: Vec::with_capacity(capacity),
            safe_state_calls: 0,
            now: 0,
        }
    }

    /// Inject `what` at poll index `at` (0-based; builder style).
    #[must_use]
    pub fn inject(mut self, at: usize, what: Inject) -> Self {
        self.injects.push((at, what));
        self
    }

    /// Polls so far.
    #[must_use]
    pub const fn polls(&self) -> usize {
        self.polls
    }

    /// Plant position of joint `j`.
    #[must_use]
    pub fn q(&self, j: usize) -> f64 {
        self.q[j]
    }

    fn integrate(&mut self) {
        let Some(cmd) = self.last_sent else { return };
        for j in 0..self.dof {
            let tau = if cmd.mode() == Some(CommandMode::Torque) {
                cmd.tau[j]
            } else {
                0.0
            };
            let acc = tau - self.damping * self.qd[j];
            self.qd[j] += acc * self.dt;
            self.q[j] += self.qd[j] * self.dt;
        }
    }
}

impl Bus for ReplayBus {
    fn name(&self) -> &'static str {
        "replay"
    }

    fn dof(&self) -> usize {
        self.dof
    }

    fn poll(&mut self, now_ns: u64) -> Result<Option<JointState>, BusError> {
        let i = self.polls;
        self.polls += 1;
        self.now = now_ns;
        if i > 0 {
            self.integrate();
        }
        let mut drop = false;
        let mut err = None;
        let mut repeat = false;
        let mut queued = false;
        self.oldest_drained = None;
        let mut set_q = None;
        let mut set_qd = None;
        for &(at, what) in &self.injects {
            if at != i {
                continue;
            }
            match what {
                Inject::Drop => drop = true,
                Inject::Die => self.dead = true,
                Inject::Error(e) => err = Some(e),
                Inject::Lose(e) => self.lost = Some(e),
                Inject::SetQ(j, v) => set_q = Some((j, v)),
                Inject::SetQd(j, v) => set_qd = Some((j, v)),
                Inject::Status { bits, mask, code } => self.status = (bits, mask, code),
                Inject::SeqJump(d) => self.seq_offset += d,
                Inject::Queued => queued = true,
                Inject::Repeat => repeat = true,
                Inject::Freeze(j) => self.frozen = Some((j, self.q[j], self.qd[j])),
            }
        }
        if let Some(e) = self.lost.or(err) {
            return Err(e);
        }
        if self.dead || drop {
            return Ok(None);
        }
        if repeat && let Some(p) = self.prev {
            return Ok(Some(p));
        }
        if queued {
            self.seq += 1;
            self.oldest_drained = Some(self.seq.saturating_add_signed(self.seq_offset));
        }
        self.seq += 1;
        let mut s = JointState {
            seq: self.seq.saturating_add_signed(self.seq_offset),
            stamp_ns: now_ns.saturating_sub(100_000),
            dof: self.dof as u32,
            status: self.status.0,
            fault_mask: self.status.1,
            fault_code: self.status.2,
            q: self.q,
            qd: self.qd,
            tau_measured: [0.0; MAX_DOF],
        };
        if let Some((j, q, qd)) = self.frozen {
            s.q[j] = q;
            s.qd[j] = qd;
        }
        if let Some((j, v)) = set_q {
            s.q[j] = v;
        }
        if let Some((j, v)) = set_qd {
            s.qd[j] = v;
        }
        self.prev = Some(s);
        Ok(Some(s))
    }

    fn oldest_drained_seq(&self) -> Option<u64> {
        self.oldest_drained
    }

    fn send(&mut self, cmd: &JointCommand) -> Result<(), BusError> {
        self.last_sent = Some(*cmd);
        if self.sent.len() < self.sent.capacity() {
            self.sent.push(*cmd);
        }
        match self.lost {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn safe_state(&mut self) {
        self.safe_state_calls += 1;
    }
}
