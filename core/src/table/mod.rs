//! The binary table file (`.topt`): the writer [`write()`] and the validated zero-copy view
//! [`TableView`].
//!
//! The host plans offline (TOPP-RA, robust controllable sets, thesis §6.3) and writes a table;
//! the controller maps the bytes and reads them in O(1) / O(log N) per tick. The file must be
//! impossible to misread: [`TableView::parse`] checks every size, the CRC and every value, and
//! a corrupted, truncated or mismatched table is refused with a [`TableError`] naming what and
//! where. It never panics and never reads out of bounds, whatever the bytes. Symbols:
//! [`crate::notation`].
//!
//! # Format, version 4
//!
//! Little-endian throughout. Scalars are IEEE-754 binary64 (`f64`). The file is a fixed
//! 368-byte header followed by 15 sections, each starting on an 8-byte boundary (offsets are
//! relative to the start of the file), in directory order, without overlap. [`write()`] stores
//! them contiguously, so the file length is exactly `368 + 8 × (number of f64)`.
//!
//! ## Header
//!
//! | offset | size | type | field | meaning |
//! |---:|---:|---|---|---|
//! | 0 | 8 | `[u8; 8]` | magic | `TOPTRACK` (ASCII) |
//! | 8 | 4 | `u32` | format version | `4` (version 3 had no grasp section, version 2 no coverage section, version 1 no gravity section) |
//! | 12 | 4 | `u32` | scalar type | `1` = f64 (IEEE-754 binary64, little-endian) |
//! | 16 | 4 | `u32` | header length | `368` |
//! | 20 | 4 | `u32` | flags | bit 0: interpolation scheme (clear: collocation); bit 1: robust sets present; bit 2: acceleration limits present; bit 3: nominal duration present; bit 4: coverage present; bit 5: grasp present; other bits 0 |
//! | 24 | 4 | `u32` | dof | joints, 1 ..= 64 |
//! | 28 | 4 | `u32` | N | stages, 1 ..= 2²⁰ (gridpoints N + 1) |
//! | 32 | 4 | `u32` | m | path segments, 1 ..= 2²⁰ (breakpoints m + 1) |
//! | 36 | 4 | `u32` | section count | `15` |
//! | 40 | 8 | `u64` | total length | bytes in the file, header included |
//! | 48 | 4 | `u32` | CRC-32C | Castagnoli, over bytes `0 .. total length` with these 4 bytes counted as zero |
//! | 52 | 4 | `u32` | F | grasp facets, 1 ..= 65 536 with flag bit 5, else 0 |
//! | 56 | 8 | `f64` | nominal duration | time-optimal duration \[s\] when flag bit 3 is set (finite, > 0); otherwise all-zero bytes |
//! | 64 | 32 | `[u8; 32]` | robot model hash | computed by the host (SHA-256 of the canonical robot model); compared, never computed, by the core |
//! | 96 | 32 | `[u8; 32]` | planning inputs hash | computed by the host (SHA-256 of path, limits and options) |
//! | 128 | 240 | `[(u64, u64); 15]` | section directory | per section in the order below: byte offset, byte length |
//!
//! ## Sections
//!
//! | # | section | f64 count | layout | checked |
//! |---:|---|---|---|---|
//! | 0 | grid `s_i` | N + 1 | `s_0 … s_N` | finite, strictly increasing |
//! | 1 | path breakpoints `b_k` | m + 1 | `b_0 … b_m` | finite, strictly increasing, `[b_0, b_m] ⊇ [s_0, s_N]` (within [`S_TOL`]) |
//! | 2 | path coefficients | m · 4 · dof | `coef[k][d][j]` at `(4k + d)·dof + j`; `q_j(s) = Σ_d coef[k][d][j] (s − b_k)^(3−d)` (highest power first) | finite |
//! | 3 | torque limits \[N·m\] | 2 · dof | `lo_0 … lo_{dof−1}, hi_0 … hi_{dof−1}` | finite, `lo < hi`, `lo ≤ 0 ≤ hi` |
//! | 4 | velocity limits [rad/s] | 2 · dof | as torque limits | as torque limits |
//! | 5 | acceleration limits [rad/s²] | 2 · dof, or 0 without flag bit 2 | as torque limits | as torque limits |
//! | 6 | gains | 2 · dof | `K_p` [1/s²] per joint, then `K_d` [1/s] per joint | finite, > 0 |
//! | 7 | perturbation radius R | dof | R of each joint's torque row (thesis Eq. 6.18) | finite, ≥ 0 |
//! | 8 | nominal `x*_i = ṡ*²` | N + 1 | `x*_0 … x*_N` | finite, `x*_i ∈ K_i` (within [`SET_TOL`]) |
//! | 9 | nominal `u*_i = s̈*` | N | `u*_0 … u*_{N−1}` | finite |
//! | 10 | controllable sets `K_i` | 2 (N + 1) | `lo_0, hi_0, lo_1, hi_1, …` | finite, `0 ≤ lo ≤ hi` |
//! | 11 | robust controllable sets | 2 (N + 1), or 0 without flag bit 1 | as `K_i` | finite, `0 ≤ lo ≤ hi`, inside `K_i` (within [`SET_TOL`]) |
//! | 12 | gravity \[m/s²\] | 3 | `g_x, g_y, g_z` in the robot's base frame (the robot model's gravity; covered by the model hash) | finite |
//! | 13 | robust-set coverage | 6 + 3 · dof, or 0 without flag bit 4 | error radius E \[rad\], error-rate radius \[rad/s\], payload \[kg\], base radius, operating `\|u\|`, `x`; then per torque row the bounds on `\|Δ_a\|, \|Δ_b\|, \|Δ_c\|` (thesis Eq. 6.15) the radii were derived from | finite, ≥ 0 |
//! | 14 | grasp | 17 + 7 F, or 0 without flag bit 5 | the cup's link (a joint index), the object's frame {b} in it \[m\] (3), mass \[kg\], centre of mass in the cup frame \[m\] (3), rotational inertia \[kg·m²\] (9, row-major); then per facet of the wrench polytope in the cup frame `n_τ (3), n_f (3), g` with `n · w ≤ g` (thesis Eq. 4.10, [`crate::grasp`]); the object's inertia is part of the model hash | finite; link < dof and whole; mass > 0; every normal non-zero |
//!
//! Unbounded velocities (`K_hi = +∞`) are not representable: the planner stores a finite cap.
//!
//! # Use
//!
//! ```
//! use toptrack_core::path::Path;
//! use toptrack_core::table::{self, Limits, TableData, TableView};
//! use toptrack_core::topp::{Interval, Scheme};
//!
//! let (lo, hi) = ([-10.0], [10.0]);
//! let data = TableData {
//!     model_hash: [1; 32],
//!     inputs_hash: [2; 32],
//!     scheme: Scheme::Collocation,
//!     dof: 1,
//!     grid: &[0.0, 0.5, 1.0],
//!     breakpoints: &[0.0, 1.0],
//!     coefficients: &[0.0, 0.0, 2.0, 0.0], // q(s) = 2 s
//!     torque_limits: Limits { lo: &lo, hi: &hi },
//!     velocity_limits: Limits { lo: &lo, hi: &hi },
//!     acceleration_limits: None,
//!     kp: &[900.0],
//!     kd: &[60.0],
//!     radius: &[0.5],
//!     x_nominal: &[0.0, 1.0, 0.0],
//!     u_nominal: &[1.0, -1.0],
//!     k: &[Interval::new(0.0, 0.0), Interval::new(0.0, 2.0), Interval::new(0.0, 0.0)],
//!     robust_k: None,
//!     duration_s: Some(1.5),
//!     gravity: [0.0, 0.0, -9.81],
//!     coverage: None,
//!     grasp: None,
//! };
//! let mut buf = [0u8; 1024];
//! let len = table::write(&data, &mut buf)?;
//! let t = TableView::parse(&buf[..len])?;
//! t.check_model_hash(&[1; 32])?;
//! assert_eq!(t.gridpoint_after(0.7), Some(2));
//! assert_eq!(t.path::<1>()?.eval(0.25).q, [0.5]);
//! # Ok::<(), toptrack_core::table::TableError>(())
//! ```

mod crc32c;
mod error;
mod layout;
mod view;
mod write;

pub use crc32c::{Crc32c, crc32c};
pub use error::{Count, Gain, TableError};
pub use layout::{
    COVERAGE_SCALARS, CRC_OFFSET, Counts, FLAG_ACCELERATION_LIMITS, FLAG_COVERAGE, FLAG_DURATION,
    FLAG_GRASP, FLAG_INTERPOLATION, FLAG_ROBUST_SETS, FLAGS_KNOWN, GRASP_FACET_SCALARS,
    GRASP_SCALARS, HeaderField, SECTION_COUNT, Section,
};
pub use view::{CoverageView, F64s, GraspView, Intervals, LimitsView, TablePath, TableView};
pub use write::{encoded_len, write};

use crate::topp::{Interval, Scheme};

/// The first eight bytes of every table file.
pub const MAGIC: [u8; 8] = *b"TOPTRACK";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 4;
/// Scalar type tag: IEEE-754 binary64, little-endian.
pub const SCALAR_F64: u32 = 1;
/// Length of each stored hash (SHA-256 on the host).
pub const HASH_LEN: usize = 32;
/// Fixed header length in bytes: 128 bytes of fields, then the directory.
pub const HEADER_LEN: usize = 128 + 16 * SECTION_COUNT;

/// Largest dof a table may have (sanity cap against corrupted counts).
pub const MAX_DOF: usize = 64;
/// Largest number of stages N (2²⁰: a 1 kHz controller at one gridpoint per tick would run
/// 17 minutes).
pub const MAX_STAGES: usize = 1 << 20;
/// Largest number of path segments m.
pub const MAX_SEGMENTS: usize = 1 << 20;
/// Largest number of grasp facets F (the thesis cup's exact polytope has 570, its 60-vertex
/// approximation about 2 000 here and 3 099 in the thesis).
pub const MAX_GRASP_FACETS: usize = 1 << 16;

/// Relative slack of the set-membership checks (`x*_i ∈ K_i`, robust ⊆ nominal):
/// `x ≥ lo − SET_TOL (1 + |hi|)` and `x ≤ hi + SET_TOL (1 + |hi|)`. The planner's sets are LP
/// vertices with a few ulp of rounding; this is [`crate::topp::X_TOL`], the slack TOPP-RA itself
/// uses, so any profile TOPP-RA accepts is accepted here.
pub const SET_TOL: f64 = crate::topp::X_TOL;

/// Relative slack of the path's coverage of the grid: `b_0 ≤ s_0 + S_TOL (1 + |s_0|)` and
/// `b_m ≥ s_N − S_TOL (1 + |s_N|)`. A grid computed as `s_0 + i·Δ` may miss the path's end by
/// an ulp; beyond this the table was planned on another path.
pub const S_TOL: f64 = 1e-12;

/// Lower and upper limits per joint, borrowed (writer input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits<'a> {
    /// Lower limit of each joint (≤ 0).
    pub lo: &'a [f64],
    /// Upper limit of each joint (≥ 0, > lo).
    pub hi: &'a [f64],
}

/// Everything a table holds, borrowed from the caller (host `Vec`s or firmware arrays).
/// Counts come from the slices: N = `grid.len() − 1`, m = `breakpoints.len() − 1`.
///
/// A `[[[f64; DOF]; 4]]` of coefficients becomes the flat `coefficients` with
/// `.as_flattened().as_flattened()`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableData<'a> {
    /// Hash of the robot model (host-computed).
    pub model_hash: [u8; HASH_LEN],
    /// Hash of the planning inputs (host-computed).
    pub inputs_hash: [u8; HASH_LEN],
    /// Discretization scheme the sets were computed with.
    pub scheme: Scheme,
    /// Joints.
    pub dof: usize,
    /// Gridpoints `s_0 < … < s_N`.
    pub grid: &'a [f64],
    /// Path breakpoints `b_0 < … < b_m`.
    pub breakpoints: &'a [f64],
    /// Path coefficients `coef[k][d][j]`, flat at `(4k + d)·dof + j`, highest power first.
    pub coefficients: &'a [f64],
    /// Joint torque limits \[N·m\].
    pub torque_limits: Limits<'a>,
    /// Joint velocity limits [rad/s].
    pub velocity_limits: Limits<'a>,
    /// Joint acceleration limits [rad/s²], optional.
    pub acceleration_limits: Option<Limits<'a>>,
    /// K_p per joint [1/s²].
    pub kp: &'a [f64],
    /// K_d per joint [1/s].
    pub kd: &'a [f64],
    /// Perturbation radius R per torque row (one per joint).
    pub radius: &'a [f64],
    /// Nominal `x*_i`, N + 1 values.
    pub x_nominal: &'a [f64],
    /// Nominal `u*_i`, N values.
    pub u_nominal: &'a [f64],
    /// Nominal controllable sets `K_i`, N + 1.
    pub k: &'a [Interval],
    /// Robust controllable sets, N + 1, optional.
    pub robust_k: Option<&'a [Interval]>,
    /// Nominal duration \[s\], optional.
    pub duration_s: Option<f64>,
    /// Gravitational acceleration in the base frame \[m/s²\] the dynamics were built with.
    pub gravity: [f64; 3],
    /// What the radii cover, when they were derived from an error radius and a payload.
    pub coverage: Option<Coverage<'a>>,
    /// The suction-cup grasp the profile keeps, when there is one.
    pub grasp: Option<TableGrasp<'a>>,
}

/// A suction-cup grasp in a table ([`Section::Grasp`]): the object's frame {b} on the cup's
/// link, the object, and the facets of the wrench polytope in the cup frame (thesis Eq. 4.10,
/// [`crate::grasp`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableGrasp<'a> {
    /// {b}: on the cup's link (a joint index < dof), at the object's centre of mass.
    pub frame: crate::dynamics::FrameRef,
    /// The object (mass > 0).
    pub object: &'a crate::grasp::HeldObject,
    /// The facets, 1 ..= [`MAX_GRASP_FACETS`], normals non-zero.
    pub facets: &'a [crate::grasp::WrenchFacet],
}

/// What the perturbation radii of a table cover ([`Section::Coverage`]): the planner's inputs
/// and the bounds on the perturbations `|Δ_a|, |Δ_b|, |Δ_c|` of each torque row (thesis
/// Eq. 6.15) the radii were derived from. Every value finite and ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage<'a> {
    /// The admissible tracking error norm E \[rad\].
    pub error_radius_rad: f64,
    /// The error-rate radius Ė used \[rad/s\].
    pub error_rate_radius_rad_s: f64,
    /// The unknown payload at the flange covered, up to \[kg\].
    pub payload_kg: f64,
    /// The ball added to each bound (the planner's `--R`).
    pub base_radius: f64,
    /// `(|u|, x)` at which each row's covering ellipsoid is tight.
    pub operating_point: (f64, f64),
    /// `(a, b, c)` bounds per torque row, flat: `3 · dof` values.
    pub row_bounds: &'a [f64],
}
