//! Byte layout of format version 4: header offsets, flags, sections and their sizes.

/// The section directory starts here: 16 bytes (offset `u64`, length `u64`) per [`Section`].
pub(super) const DIRECTORY_OFFSET: usize = 128;

pub(super) const OFF_MAGIC: usize = 0;
pub(super) const OFF_VERSION: usize = 8;
pub(super) const OFF_SCALAR: usize = 12;
pub(super) const OFF_HEADER_LEN: usize = 16;
pub(super) const OFF_FLAGS: usize = 20;
pub(super) const OFF_DOF: usize = 24;
pub(super) const OFF_STAGES: usize = 28;
pub(super) const OFF_SEGMENTS: usize = 32;
pub(super) const OFF_SECTION_COUNT: usize = 36;
pub(super) const OFF_TOTAL_LEN: usize = 40;
/// Offset of the CRC-32C field (4 bytes), which counts as zero in its own checksum.
pub const CRC_OFFSET: usize = 48;
/// Number of grasp facets F ([`Section::Grasp`]; 0 without [`FLAG_GRASP`]).
pub(super) const OFF_GRASP_FACETS: usize = 52;
pub(super) const OFF_DURATION: usize = 56;
pub(super) const OFF_MODEL_HASH: usize = 64;
pub(super) const OFF_INPUTS_HASH: usize = 96;

/// Flag bit: the stage constraints use first-order interpolation (thesis §3.8.4); clear:
/// collocation (thesis §3.2.3).
pub const FLAG_INTERPOLATION: u32 = 1 << 0;
/// Flag bit: the [`Section::RobustSets`] section is present (non-empty).
pub const FLAG_ROBUST_SETS: u32 = 1 << 1;
/// Flag bit: the [`Section::AccelerationLimits`] section is present (non-empty).
pub const FLAG_ACCELERATION_LIMITS: u32 = 1 << 2;
/// Flag bit: the header's nominal duration field holds a value.
pub const FLAG_DURATION: u32 = 1 << 3;
/// Flag bit: the [`Section::Coverage`] section is present (non-empty): the radii were derived
/// from an error radius and a payload.
pub const FLAG_COVERAGE: u32 = 1 << 4;
/// Flag bit: the [`Section::Grasp`] section is present (non-empty): a suction-cup grasp whose
/// wrench the controller keeps inside its polytope.
pub const FLAG_GRASP: u32 = 1 << 5;
/// Every flag bit format version 4 defines; others must be zero.
pub const FLAGS_KNOWN: u32 = FLAG_INTERPOLATION
    | FLAG_ROBUST_SETS
    | FLAG_ACCELERATION_LIMITS
    | FLAG_DURATION
    | FLAG_COVERAGE
    | FLAG_GRASP;

/// A fixed header field whose value is prescribed by the format version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeaderField {
    /// The header length (must be [`super::HEADER_LEN`]).
    HeaderLen,
    /// The number of directory entries (must be [`SECTION_COUNT`]).
    SectionCount,
}

impl HeaderField {
    /// Name as printed in messages.
    pub const fn name(self) -> &'static str {
        match self {
            HeaderField::HeaderLen => "header length",
            HeaderField::SectionCount => "section count",
        }
    }

    /// The value it must have.
    pub const fn required(self) -> u64 {
        match self {
            HeaderField::HeaderLen => super::HEADER_LEN as u64,
            HeaderField::SectionCount => SECTION_COUNT as u64,
        }
    }
}

/// The sections of a table file, in directory (and file) order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// Gridpoints `s_0 < … < s_N`: N + 1 f64.
    Grid,
    /// Path breakpoints `b_0 < … < b_m`: m + 1 f64.
    Breakpoints,
    /// Path coefficients `coef[k][d][j]`, highest power first: m · 4 · dof f64.
    Coefficients,
    /// Joint torque limits: dof lower bounds then dof upper bounds [N·m or N].
    TorqueLimits,
    /// Joint velocity limits: dof lower then dof upper [rad/s or m/s].
    VelocityLimits,
    /// Joint acceleration limits: dof lower then dof upper [rad/s² or m/s²], or empty.
    AccelerationLimits,
    /// Feedback gains: dof K_p [1/s²] then dof K_d [1/s].
    Gains,
    /// Perturbation radius R of each torque row (one per joint, thesis Eq. 6.18).
    Radius,
    /// Nominal squared path velocities `x*_i = ṡ*_i²`: N + 1 f64.
    XNominal,
    /// Nominal path accelerations `u*_i = s̈*_i`: N f64.
    UNominal,
    /// Nominal controllable sets `K_i`: N + 1 pairs `(lo, hi)` interleaved.
    ControllableSets,
    /// Robust controllable sets: N + 1 pairs `(lo, hi)` interleaved, or empty.
    RobustSets,
    /// Gravitational acceleration in the robot's base frame [m/s²]: 3 f64. Part of the robot
    /// model (mounting and site), so a controller rebuilds the planner's dynamics from the URDF
    /// and this vector, and the model hash then confirms it.
    Gravity,
    /// What the perturbation radii cover, when they were derived (flag
    /// [`FLAG_COVERAGE`]): [`COVERAGE_SCALARS`] inputs, then `(a, b, c)` bounds per torque row,
    /// or empty.
    Coverage,
    /// A suction-cup grasp (flag [`FLAG_GRASP`]): [`GRASP_SCALARS`] values — the cup's link
    /// (a joint index), the object's frame {b} in that link \[m\], its mass \[kg\], its centre
    /// of mass in the cup frame \[m\], its rotational inertia (9, row-major) \[kg·m²\] — then
    /// per facet of the wrench polytope its normal (6) and offset, or empty.
    Grasp,
}

/// Number of sections (directory entries).
pub const SECTION_COUNT: usize = 15;

/// The scalars of [`Section::Coverage`] before the per-row bounds: error radius \[rad\],
/// error-rate radius \[rad/s\], payload \[kg\], base radius, operating `|u|` and `x`.
pub const COVERAGE_SCALARS: usize = 6;

/// The scalars of [`Section::Grasp`] before the facets: link, frame offset (3), mass, centre of
/// mass (3), inertia (9).
pub const GRASP_SCALARS: usize = 17;

/// The scalars of one grasp facet: normal (6), offset.
pub const GRASP_FACET_SCALARS: usize = 7;

impl Section {
    /// All sections in directory order.
    pub const ALL: [Section; SECTION_COUNT] = [
        Section::Grid,
        Section::Breakpoints,
        Section::Coefficients,
        Section::TorqueLimits,
        Section::VelocityLimits,
        Section::AccelerationLimits,
        Section::Gains,
        Section::Radius,
        Section::XNominal,
        Section::UNominal,
        Section::ControllableSets,
        Section::RobustSets,
        Section::Gravity,
        Section::Coverage,
        Section::Grasp,
    ];

    /// Name as printed in messages.
    pub const fn name(self) -> &'static str {
        match self {
            Section::Grid => "grid",
            Section::Breakpoints => "path breakpoints",
            Section::Coefficients => "path coefficients",
            Section::TorqueLimits => "torque limits",
            Section::VelocityLimits => "velocity limits",
            Section::AccelerationLimits => "acceleration limits",
            Section::Gains => "gains",
            Section::Radius => "perturbation radius",
            Section::XNominal => "nominal x*",
            Section::UNominal => "nominal u*",
            Section::ControllableSets => "controllable sets",
            Section::RobustSets => "robust controllable sets",
            Section::Gravity => "gravity",
            Section::Coverage => "robust-set coverage",
            Section::Grasp => "grasp",
        }
    }

    /// Number of f64 the section holds for the given counts and flags (u64: no overflow for
    /// counts within the caps).
    pub const fn scalars(self, counts: Counts, flags: u32) -> u64 {
        let Counts {
            dof,
            n_stages,
            n_segments,
            grasp_facets,
        } = counts;
        match self {
            Section::Grid | Section::XNominal => n_stages + 1,
            Section::UNominal => n_stages,
            Section::Breakpoints => n_segments + 1,
            Section::Coefficients => n_segments * 4 * dof,
            Section::TorqueLimits | Section::VelocityLimits | Section::Gains => 2 * dof,
            Section::AccelerationLimits => {
                if flags & FLAG_ACCELERATION_LIMITS != 0 {
                    2 * dof
                } else {
                    0
                }
            }
            Section::Radius => dof,
            Section::Gravity => 3,
            Section::Coverage => {
                if flags & FLAG_COVERAGE != 0 {
                    COVERAGE_SCALARS as u64 + 3 * dof
                } else {
                    0
                }
            }
            Section::Grasp => {
                if flags & FLAG_GRASP != 0 {
                    GRASP_SCALARS as u64 + GRASP_FACET_SCALARS as u64 * grasp_facets
                } else {
                    0
                }
            }
            Section::ControllableSets => 2 * (n_stages + 1),
            Section::RobustSets => {
                if flags & FLAG_ROBUST_SETS != 0 {
                    2 * (n_stages + 1)
                } else {
                    0
                }
            }
        }
    }
}

/// The header's counts that size the sections.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// Joints.
    pub dof: u64,
    /// Stages N.
    pub n_stages: u64,
    /// Path segments m.
    pub n_segments: u64,
    /// Grasp facets F (0 without a grasp).
    pub grasp_facets: u64,
}

/// Total file length of format version 4 with the sections stored contiguously in directory
/// order after the header (what [`super::write`] produces), in bytes.
pub const fn canonical_len(counts: Counts, flags: u32) -> u64 {
    let mut total = super::HEADER_LEN as u64;
    let mut i = 0;
    while i < SECTION_COUNT {
        total += 8 * Section::ALL[i].scalars(counts, flags);
        i += 1;
    }
    total
}
