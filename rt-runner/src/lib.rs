//! `toptrack-rt`: the Linux real-time runner — transports, drive protocols, the 1 kHz loop.
#![deny(unsafe_code)]

pub mod bus;
