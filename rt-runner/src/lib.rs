//! `toptrack-rt`: the Linux real-time runner. Loads a table, runs the TOPT law at 1 kHz against a
//! [`bus::Bus`] (iceoryx2 or SocketCAN), supervises the robot, and records timing metrics.
//!
//! Layout: [`config`] (TOML), [`rt`] (the only `unsafe`: mlockall, SCHED_FIFO, affinity, the
//! clock), [`cycle`] (state machine, watchdog, the loop), [`bus`] (transports), [`messages`]
//! (`#[repr(C)]` wire types), [`controller`] (the control-law seam), [`law`] (the TOPT law on a
//! table), [`motion`] (motions back to back: the handoff, the hold between them), [`service`] (the
//! motion service over iceoryx2 request–response), [`telemetry`] (metrics histograms and the lock-free logger), [`urdf`] (URDF → core
//! robot model, shared with the host tools), [`sim`] (the simulated robot: plant, CAN drives), [`app`] (start-up and shutdown around the loop),
//! [`cli`] (the command line, also run by `toptrack runner`), [`cpu`] (the start-up check that
//! the CPU has the instructions the build uses), [`files`] (the bounded reader and the safe
//! writer every input and output of both binaries goes through).
#![deny(unsafe_code)]

pub mod app;
pub mod bus;
pub mod cli;
pub mod config;
pub mod controller;
pub mod cpu;
pub mod cycle;
pub mod files;
pub mod law;
pub mod messages;
pub mod motion;
pub mod rt;
pub mod service;
pub mod sim;
pub mod telemetry;
pub mod urdf;
