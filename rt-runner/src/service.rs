//! The motion service (issue 19): iceoryx2 request–response `toptrack/<robot>/motion` beside the
//! 1 kHz state and command services, answered by a thread of the runner (`toptrack-rt
//! --serve`) that is not the RT thread.
//!
//! A client submits a motion as a ready table ([`MotionRequest`] with [`op::SUBMIT`], the table
//! file as the request's bytes). The service thread checks it ([`crate::motion::Motion::new`]: parses it,
//! compares its robot model with the runner's, builds the law once) and queues it for the RT
//! loop ([`crate::motion`]); the same request then carries every [`MotionReply`] about that
//! motion: [`reply::ACCEPTED`] or [`reply::REFUSED`] at once (why, in the message), then
//! [`reply::STARTED`] and [`reply::ENDED`] (the motion's exit code, as the runner's: 0 its path
//! end, held; 3 a safety stop; …) or a late [`reply::REFUSED`] (the arm was not at the motion's
//! start). [`op::STATUS`] answers with the runner's state, the running motion and the queue;
//! [`op::CANCEL`] stops the running motion along its path (it ends held, exit code 1).
//!
//! Layout rules as [`crate::messages`]: `u64`/`u32`/`f64` and byte arrays, no padding.

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::node::NodeBuilder;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::{AllocationStrategy, SignalHandlingMode, ZeroCopySend, ipc};
use iceoryx2::service::service_name::ServiceName;

use crate::motion::MotionEvent;

/// What a [`MotionRequest`] asks.
pub mod op {
    /// Queue the motion whose table file is the request's bytes.
    pub const SUBMIT: u32 = 1;
    /// The runner's state ([`super::reply::STATUS`]).
    pub const STATUS: u32 = 2;
    /// Stop the running motion along its path (it ends held, exit code 1).
    pub const CANCEL: u32 = 3;
}

/// What a [`MotionReply`] says.
pub mod reply {
    /// The motion is queued.
    pub const ACCEPTED: u32 = 1;
    /// The motion will not run: the message says why (`code` 2: bad input).
    pub const REFUSED: u32 = 2;
    /// The motion started.
    pub const STARTED: u32 = 3;
    /// The motion ended: `code` is its exit code (the runner's).
    pub const ENDED: u32 = 4;
    /// The answer to [`super::op::STATUS`].
    pub const STATUS: u32 = 5;
}

/// The runner's state in a [`reply::STATUS`].
pub mod state {
    /// No motion has run yet.
    pub const IDLE: u32 = 0;
    /// At rest at the end of the last motion, held.
    pub const HOLDING: u32 = 1;
    /// A motion runs.
    pub const TRACKING: u32 = 2;
    /// The run is over: fault or signal, safe state.
    pub const OVER: u32 = 3;

    /// The state's name.
    #[must_use]
    pub const fn name(state: u32) -> &'static str {
        match state {
            IDLE => "idle",
            HOLDING => "holding",
            TRACKING => "tracking",
            _ => "over",
        }
    }
}

/// Bytes of [`MotionReply::message`].
pub const MESSAGE_LEN: usize = 240;

/// Largest table a client may submit \[bytes\] (the table reader's bound).
pub const MAX_TABLE_BYTES: usize = 64 << 20;

/// The request's header; its bytes are the table ([`op::SUBMIT`]) or empty.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct MotionRequest {
    /// [`op`].
    pub op: u32,
    /// Zero.
    pub reserved: u32,
    /// The client's id for the motion, echoed in every reply.
    pub id: u64,
}

/// One reply.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct MotionReply {
    /// The motion ([`reply::STATUS`]: the running or last one, 0 before any).
    pub id: u64,
    /// [`reply`].
    pub kind: u32,
    /// [`reply::ENDED`]: the exit code; [`reply::REFUSED`]: 2.
    pub code: u32,
    /// [`state`], after what this reply reports.
    pub state: u32,
    /// Motions queued behind the running one.
    pub queued: u32,
    /// Path position of the last motion at its end (ENDED, STATUS).
    pub s: f64,
    /// UTF-8, zero-padded: why (REFUSED), the trigger (ENDED).
    pub message: [u8; MESSAGE_LEN],
}

impl MotionReply {
    /// A reply with `message` (cut at a character boundary to [`MESSAGE_LEN`]).
    #[must_use]
    pub fn new(id: u64, kind: u32, code: u32, message: &str) -> Self {
        let mut bytes = [0; MESSAGE_LEN];
        let mut end = message.len().min(MESSAGE_LEN);
        while !message.is_char_boundary(end) {
            end -= 1;
        }
        bytes[..end].copy_from_slice(&message.as_bytes()[..end]);
        Self {
            id,
            kind,
            code,
            state: state::IDLE,
            queued: 0,
            s: 0.0,
            message: bytes,
        }
    }

    /// The message.
    #[must_use]
    pub fn text(&self) -> &str {
        let n = self
            .message
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(MESSAGE_LEN);
        core::str::from_utf8(&self.message[..n]).unwrap_or("(not UTF-8)")
    }
}

/// `toptrack/<robot>/motion`.
#[must_use]
pub fn motion_service(robot: &str) -> String {
    format!("toptrack/{robot}/motion")
}

type Node = iceoryx2::node::Node<ipc::Service>;
type Port = iceoryx2::service::port_factory::request_response::PortFactory<
    ipc::Service,
    [u8],
    MotionRequest,
    MotionReply,
    (),
>;
/// A request the server keeps to stream the motion's later replies on.
pub type Request = ActiveRequest<ipc::Service, [u8], MotionRequest, MotionReply, ()>;
/// A client's view of its request: the replies arrive on it.
pub type Pending = PendingResponse<ipc::Service, [u8], MotionRequest, MotionReply, ()>;

/// Why the service cannot be opened or used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceError(pub String);

impl core::fmt::Display for ServiceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ServiceError {}

fn err(what: &str, e: impl core::fmt::Debug) -> ServiceError {
    ServiceError(format!("iceoryx2 motion service: {what}: {e:?}"))
}

fn open(robot: &str) -> Result<(Node, Port), ServiceError> {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| err("node", e))?;
    let name = ServiceName::new(&motion_service(robot)).map_err(|e| err("service name", e))?;
    let port = node
        .service_builder(&name)
        .request_response::<[u8], MotionReply>()
        .request_user_header::<MotionRequest>()
        .max_active_requests_per_client(64)
        .max_response_buffer_size(16)
        .max_servers(1)
        .max_clients(8)
        .open_or_create()
        .map_err(|e| err("open or create", e))?;
    Ok((node, port))
}

/// The runner's end: receives requests, replies, keeps each accepted motion's request to reply
/// on until it ended.
pub struct MotionServer {
    server: Server<ipc::Service, [u8], MotionRequest, MotionReply, ()>,
    active: Vec<(u64, Request)>,
    state: u32,
    last: (u64, f64),
    queued: u32,
    running: Option<u64>,
    _node: Node,
}

impl core::fmt::Debug for MotionServer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MotionServer")
            .field("active", &self.active.len())
            .finish_non_exhaustive()
    }
}

impl MotionServer {
    /// The server of `toptrack/<robot>/motion`.
    ///
    /// # Errors
    /// iceoryx2 refuses (another runner serves the robot).
    pub fn open(robot: &str) -> Result<Self, ServiceError> {
        let (node, port) = open(robot)?;
        let server = port
            .server_builder()
            .create()
            .map_err(|e| err("server", e))?;
        Ok(Self {
            server,
            active: Vec::new(),
            state: state::IDLE,
            last: (0, 0.0),
            queued: 0,
            running: None,
            _node: node,
        })
    }

    /// Answers every waiting request: a submission goes to `submit` (`Ok`: queued, `Err`: why
    /// not); a cancel sets `cancel` while a motion runs; a status request is answered here.
    ///
    /// # Errors
    /// iceoryx2 fails to receive.
    pub fn poll(
        &mut self,
        mut submit: impl FnMut(u64, &[u8]) -> Result<(), String>,
        cancel: &core::sync::atomic::AtomicBool,
    ) -> Result<(), ServiceError> {
        // A client that went away: its requests are dropped before their port could be
        // handed to another client's.
        self.active.retain(|(_, r)| r.is_connected());
        while let Some(request) = self.server.receive().map_err(|e| err("receive", e))? {
            let header = *request.user_header();
            match header.op {
                op::SUBMIT => match submit(header.id, request.payload()) {
                    Ok(()) => {
                        self.queued += 1;
                        self.reply(&request, header.id, reply::ACCEPTED, 0, "");
                        self.active.push((header.id, request));
                    }
                    Err(why) => self.reply(&request, header.id, reply::REFUSED, 2, &why),
                },
                op::STATUS => {
                    let id = self.running.unwrap_or(self.last.0);
                    self.reply(&request, id, reply::STATUS, 0, "");
                }
                op::CANCEL => match self.running {
                    Some(id) => {
                        cancel.store(true, core::sync::atomic::Ordering::Relaxed);
                        self.reply(&request, id, reply::ACCEPTED, 0, "stopping along the path");
                    }
                    None => {
                        let why = format!("no motion runs (runner {})", state::name(self.state));
                        self.reply(&request, self.last.0, reply::REFUSED, 2, &why);
                    }
                },
                other => self.reply(
                    &request,
                    header.id,
                    reply::REFUSED,
                    2,
                    &format!("unknown request op {other} (1 submit, 2 status, 3 cancel)"),
                ),
            }
        }
        Ok(())
    }

    /// Replies what happened to a motion on its request; the request ends with the motion.
    pub fn report(&mut self, event: &MotionEvent) {
        let (id, kind, code, message, done) = match event {
            MotionEvent::Started { id } => {
                self.queued = self.queued.saturating_sub(1);
                self.state = state::TRACKING;
                self.running = Some(*id);
                (*id, reply::STARTED, 0, String::new(), false)
            }
            MotionEvent::Refused { id, start } => {
                self.queued = self.queued.saturating_sub(1);
                let why = start.map_or_else(
                    || "the table cannot drive the law at this runner's period".to_string(),
                    |r| format!("refusing to start: {r}"),
                );
                (*id, reply::REFUSED, 2, why, true)
            }
            MotionEvent::Ended { id, outcome } => {
                self.state = if outcome.final_state == crate::cycle::RunState::Done {
                    state::HOLDING
                } else {
                    state::OVER
                };
                self.last = (*id, outcome.s);
                self.running = None;
                let why = outcome.trigger.map(|t| t.to_string()).unwrap_or_default();
                (*id, reply::ENDED, u32::from(outcome.exit_code()), why, true)
            }
        };
        let Some(at) = self.active.iter().position(|(m, _)| *m == id) else {
            return;
        };
        let request = if done {
            self.active.swap_remove(at).1
        } else {
            // Reply on it in place; it stays active.
            let (_, r) = &self.active[at];
            self.reply(r, id, kind, code, &message);
            return;
        };
        self.reply(&request, id, kind, code, &message);
    }

    /// The run is over: every waiting motion is told so.
    pub fn close(&mut self, why: &str) {
        self.state = state::OVER;
        for (id, request) in core::mem::take(&mut self.active) {
            self.reply(&request, id, reply::REFUSED, 4, why);
        }
    }

    fn stamp(&self, r: &mut MotionReply) {
        r.state = self.state;
        r.queued = self.queued;
        r.s = self.last.1;
    }

    fn reply(&self, request: &Request, id: u64, kind: u32, code: u32, message: &str) {
        let mut r = MotionReply::new(id, kind, code, message);
        self.stamp(&mut r);
        // A client that went away has nobody to tell: not the runner's problem.
        if request.is_connected() {
            let _ = request.send_copy(r);
        }
    }
}

/// The client's end (`toptrack motion`).
pub struct MotionClient {
    client: Client<ipc::Service, [u8], MotionRequest, MotionReply, ()>,
    _node: Node,
}

impl core::fmt::Debug for MotionClient {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MotionClient").finish_non_exhaustive()
    }
}

impl MotionClient {
    /// A client of `toptrack/<robot>/motion`.
    ///
    /// # Errors
    /// iceoryx2 refuses.
    pub fn open(robot: &str) -> Result<Self, ServiceError> {
        let (node, port) = open(robot)?;
        let client = port
            .client_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| err("client", e))?;
        Ok(Self {
            client,
            _node: node,
        })
    }

    /// Sends `op` for motion `id` with `bytes`.
    ///
    /// # Errors
    /// iceoryx2 fails to loan or send.
    pub fn send(&self, op: u32, id: u64, bytes: &[u8]) -> Result<Pending, ServiceError> {
        let mut request = self
            .client
            .loan_slice_uninit(bytes.len())
            .map_err(|e| err("loan", e))?;
        *request.user_header_mut() = MotionRequest {
            op,
            reserved: 0,
            id,
        };
        request
            .write_from_slice(bytes)
            .send()
            .map_err(|e| err("send", e))
    }
}

/// The next reply on `pending`, if one arrived.
///
/// # Errors
/// iceoryx2 fails to receive.
pub fn next_reply(pending: &Pending) -> Result<Option<MotionReply>, ServiceError> {
    Ok(pending
        .receive()
        .map_err(|e| err("receive", e))?
        .map(|r| *r.payload()))
}
