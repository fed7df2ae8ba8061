//! # toptrack-core
//!
//! The numerical core of toptrack: everything that runs on the robot controller, written
//! `#![no_std]`, without allocation and without `unsafe`. Sizes are const generics; hot entry
//! points write into caller-owned outputs.
//!
//! The method is Hung Pham's thesis (the TOPP-RA chapter 3 and the time-optimal path tracking
//! chapter 6). Symbols follow the thesis; [`notation`] is the glossary.
//!
//! | module | problem it solves |
//! |---|---|
//! | [`lp2d`] | `max c·(u, x)` over rows `a u + b x + c ≤ 0` and a box: Seidel's 2-variable LP |
//! | [`path`] | the geometric path `p(s)`, `p'(s)`, `p''(s)`: cubic splines and piecewise polynomials |
//! | [`topp`] | TOPP-RA (thesis Alg. 1): constraints per gridpoint, controllable and reachable sets, greedy forward pass, time profiles |
//! | [`dynamics`] | serial-chain rigid-body dynamics (RNEA, mass matrix, forward dynamics) |
//! | [`grasp`] | the suction-cup grasp constraint (thesis Ch. 4): the object's required wrench, its polytope, per path point and per tick |
//! | [`robust`] | robust controllable sets under bounded coefficient perturbations (thesis §6.3) |
//! | [`hash`] | SHA-256 (FIPS 180-4) and the canonical robot-model hash stored in tables |
//! | [`tracking`] | the TOPT tracking law (thesis §6.3.3), Online Scaling and trajectory-tracking baselines, safe stop |
//! | [`table`] | the `.topt` table file: writer and validated zero-copy view |
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![warn(
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core,
    clippy::unwrap_used,
    clippy::panic
)]

#[macro_use]
mod fmt;

pub mod dynamics;
pub mod error;
pub mod grasp;
pub mod hash;
pub mod lp2d;
pub mod notation;
pub mod path;
pub mod robust;
pub mod table;
pub mod topp;
pub mod tracking;

pub use error::Error;
