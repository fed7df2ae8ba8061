//! `toptrack-rt`: the Linux real-time runner. Loads a table, runs the TOPT law at 1 kHz against a
//! [`bus::Bus`] (iceoryx2 or SocketCAN), supervises the robot, and records timing metrics.
//!
//! Layout: [`config`] (TOML), [`rt`] (the only `unsafe`: mlockall, SCHED_FIFO, affinity, the
//! clock), [`cycle`] (state machine, watchdog, the loop), [`bus`] (transports), [`messages`]
//! (`#[repr(C)]` wire types), [`controller`] (the control-law seam), [`telemetry`] (metrics
//! histograms and the lock-free logger).
#![deny(unsafe_code)]

pub mod bus;
pub mod controller;
pub mod messages;
