//! Why a table could not be parsed, written or used. Every variant names what failed and where.

use core::fmt;

use super::layout::{HeaderField, Section};

/// Which count of the header is out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    /// Degrees of freedom (joints).
    Dof,
    /// Stages N (gridpoints N + 1).
    Stages,
    /// Path segments m (breakpoints m + 1).
    Segments,
    /// Grasp facets F (0 without flag [`super::FLAG_GRASP`]).
    GraspFacets,
}

impl Count {
    /// Name as printed in messages.
    pub const fn name(self) -> &'static str {
        match self {
            Count::Dof => "dof",
            Count::Stages => "stages N",
            Count::Segments => "path segments m",
            Count::GraspFacets => "grasp facets F",
        }
    }
}

/// Which feedback gain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gain {
    /// Proportional gain K_p [1/s²].
    Kp,
    /// Derivative gain K_d [1/s].
    Kd,
}

/// Why a table file was rejected (parser), not produced (writer) or does not fit (checks).
///
/// `Copy` and small; the context fields say where (section, gridpoint, joint). [`fmt::Display`]
/// says what, where and what to do about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableError {
    /// The bytes end before the header or before the length the header states.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        len: usize,
    },
    /// More bytes than the header's total length (slice with [`super::TableView::file_len`]).
    TrailingBytes {
        /// The header's total length.
        expected: usize,
        /// Bytes given.
        len: usize,
    },
    /// The file does not start with [`super::MAGIC`]: not a table file.
    BadMagic {
        /// The first eight bytes.
        found: [u8; 8],
    },
    /// A format version this build does not read.
    UnsupportedVersion {
        /// The version in the file.
        found: u32,
    },
    /// A scalar type this build does not read (only [`super::SCALAR_F64`]).
    UnsupportedScalar {
        /// The tag in the file.
        found: u32,
    },
    /// A fixed header field has a value other than the one this format version defines.
    BadHeader {
        /// Which field.
        field: HeaderField,
        /// Its value.
        found: u64,
    },
    /// The CRC-32C stored in the header does not match the file: corrupted.
    BadCrc {
        /// The CRC stored in the header.
        expected: u32,
        /// The CRC computed over the bytes.
        found: u32,
    },
    /// Flag bits this version does not define are set.
    UnknownFlags {
        /// The flags word.
        flags: u32,
    },
    /// dof, N or m is zero or above its cap.
    CountOutOfRange {
        /// Which count.
        count: Count,
        /// Its value.
        found: u64,
        /// The largest accepted value.
        max: u64,
    },
    /// A section's length in the directory is not what the counts and flags imply.
    SectionLength {
        /// The section.
        section: Section,
        /// Bytes implied by the header.
        expected: u64,
        /// Bytes in the directory.
        found: u64,
    },
    /// A section does not start on an 8-byte boundary.
    SectionMisaligned {
        /// The section.
        section: Section,
        /// Its offset.
        offset: u64,
    },
    /// A section starts inside the header or the section before it (sections are stored in
    /// directory order without overlap).
    SectionOverlap {
        /// The section.
        section: Section,
    },
    /// A section ends after the end of the file.
    SectionOutOfBounds {
        /// The section.
        section: Section,
    },
    /// A value is NaN or infinite.
    NonFinite {
        /// The section.
        section: Section,
        /// Index of the f64 in the section.
        index: usize,
    },
    /// The grid is not strictly increasing at gridpoint `index` (`s_index ≤ s_{index−1}`).
    GridNotIncreasing {
        /// The gridpoint.
        index: usize,
    },
    /// The path breakpoints are not strictly increasing at `index`.
    BreakpointsNotIncreasing {
        /// The breakpoint.
        index: usize,
    },
    /// Gridpoint `gridpoint` (0 or N) lies outside the path's breakpoint range.
    PathDoesNotCoverGrid {
        /// The gridpoint.
        gridpoint: usize,
    },
    /// A joint's limits violate `lo < hi`, `lo ≤ 0 ≤ hi`.
    BadLimit {
        /// The limits section.
        section: Section,
        /// The joint.
        joint: usize,
    },
    /// A gain is not strictly positive.
    BadGain {
        /// Which gain.
        gain: Gain,
        /// The joint.
        joint: usize,
    },
    /// A perturbation radius R is negative.
    NegativeRadius {
        /// The torque row (joint).
        row: usize,
    },
    /// A value of the robust-set coverage section is negative.
    NegativeCoverage {
        /// Its index in the section.
        index: usize,
    },
    /// A grasp value is out of its range: the link (whole, < dof), the mass (> 0) or a facet
    /// normal (non-zero).
    BadGrasp {
        /// Its index in the section.
        index: usize,
    },
    /// A controllable set is empty (`lo > hi`) or reaches below `x = ṡ² = 0`.
    BadSet {
        /// [`Section::ControllableSets`] or [`Section::RobustSets`].
        section: Section,
        /// The gridpoint.
        index: usize,
    },
    /// The nominal `x*_i` lies outside `K_i` by more than [`super::SET_TOL`].
    NominalOutsideK {
        /// The gridpoint.
        index: usize,
    },
    /// The robust set at gridpoint `index` is not inside the nominal set (by more than
    /// [`super::SET_TOL`]).
    RobustOutsideNominal {
        /// The gridpoint.
        index: usize,
    },
    /// The nominal duration flag is set but the duration is not positive, or it is not set but
    /// the field is not zero.
    BadDuration,
    /// Writer: a slice of [`super::TableData`] has the wrong length.
    DataLength {
        /// The section it goes to.
        section: Section,
        /// Entries implied by dof, N and m.
        expected: usize,
        /// Entries given.
        given: usize,
    },
    /// Writer: the output buffer is too short.
    BufferTooSmall {
        /// Bytes needed ([`super::encoded_len`]).
        needed: usize,
        /// Bytes given.
        len: usize,
    },
    /// The table's dof is not the one the caller was compiled for.
    DofMismatch {
        /// The caller's DOF.
        expected: usize,
        /// The table's dof.
        found: usize,
    },
    /// The table was planned for another robot model.
    ModelMismatch {
        /// First 8 bytes of the table's model hash.
        table: [u8; 8],
        /// First 8 bytes of the given model hash.
        given: [u8; 8],
    },
    /// The table was planned from other inputs.
    InputsMismatch {
        /// First 8 bytes of the table's inputs hash.
        table: [u8; 8],
        /// First 8 bytes of the given inputs hash.
        given: [u8; 8],
    },
}

/// Hex of a hash prefix, for messages.
struct Hex<'a>(&'a [u8]);

impl fmt::Display for Hex<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for b in self.0 {
            write!(f, "{b:02x}")?;
        }
        Ok(())
    }
}

const REPLAN: &str = "re-plan the table (`toptrack plan`)";
const CORRUPT: &str = "the file is corrupted or was not written by toptrack: re-copy or re-plan it";

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TableError::Truncated { needed, len } => write!(
                f,
                "table file truncated: {len} bytes, the header needs {needed}; \
                 the copy is incomplete, copy the whole file again"
            ),
            TableError::TrailingBytes { expected, len } => write!(
                f,
                "the file is {len} bytes but its table header says {expected}: bytes were \
                 appended after the table, or it is not the file `toptrack plan` wrote; copy \
                 the original again or re-plan"
            ),
            TableError::BadMagic { found } => write!(
                f,
                "not a toptrack table file: it starts with {} instead of \"TOPTRACK\"",
                Hex(&found)
            ),
            TableError::UnsupportedVersion { found } => write!(
                f,
                "table format version {found} is not supported (this build reads version {}); \
                 re-plan with the matching toptrack",
                super::FORMAT_VERSION
            ),
            TableError::UnsupportedScalar { found } => write!(
                f,
                "table scalar type {found} is not supported (only {} = f64); {REPLAN}",
                super::SCALAR_F64
            ),
            TableError::BadHeader { field, found } => write!(
                f,
                "table header field `{}` is {found}, format version {} requires {}; {CORRUPT}",
                field.name(),
                super::FORMAT_VERSION,
                field.required()
            ),
            TableError::BadCrc { expected, found } => write!(
                f,
                "table checksum mismatch: header says CRC-32C {expected:#010x}, the bytes give \
                 {found:#010x}; {CORRUPT}"
            ),
            TableError::UnknownFlags { flags } => write!(
                f,
                "table flags {flags:#x} contain bits this version does not define; {REPLAN}"
            ),
            TableError::CountOutOfRange {
                count,
                found,
                max: 0,
            } => write!(
                f,
                "table {} = {found} without the flag of its section (must be 0); {CORRUPT}",
                count.name()
            ),
            TableError::CountOutOfRange { count, found, max } => write!(
                f,
                "table {} = {found} is outside 1..={max}; {REPLAN} with a smaller size",
                count.name()
            ),
            TableError::SectionLength {
                section,
                expected,
                found,
            } => write!(
                f,
                "table section `{}` is {found} bytes, the header's counts imply {expected}; \
                 {CORRUPT}",
                section.name()
            ),
            TableError::SectionMisaligned { section, offset } => write!(
                f,
                "table section `{}` at offset {offset} is not 8-byte aligned; {CORRUPT}",
                section.name()
            ),
            TableError::SectionOverlap { section } => write!(
                f,
                "table section `{}` overlaps the header or the section before it; {CORRUPT}",
                section.name()
            ),
            TableError::SectionOutOfBounds { section } => write!(
                f,
                "table section `{}` extends past the end of the file; {CORRUPT}",
                section.name()
            ),
            TableError::NonFinite { section, index } => write!(
                f,
                "table section `{}` value {index} is NaN or infinite; {REPLAN} \
                 (an unbounded velocity must be stored as a finite cap)",
                section.name()
            ),
            TableError::GridNotIncreasing { index } => write!(
                f,
                "table grid s_{index} is not greater than s_{}; {REPLAN}",
                index.saturating_sub(1)
            ),
            TableError::BreakpointsNotIncreasing { index } => write!(
                f,
                "table path breakpoint {index} is not greater than the one before; {REPLAN}"
            ),
            TableError::PathDoesNotCoverGrid { gridpoint } => write!(
                f,
                "table gridpoint {gridpoint} lies outside the path's breakpoint range; {REPLAN}"
            ),
            TableError::BadLimit { section, joint } => write!(
                f,
                "table `{}` of joint {joint} violate lo < hi and lo ≤ 0 ≤ hi; \
                 fix the robot's limits and {REPLAN}",
                section.name()
            ),
            TableError::BadGain { gain, joint } => write!(
                f,
                "table gain {} of joint {joint} is not positive; give --kp/--kd > 0 and {REPLAN}",
                match gain {
                    Gain::Kp => "K_p",
                    Gain::Kd => "K_d",
                }
            ),
            TableError::NegativeRadius { row } => write!(
                f,
                "table perturbation radius R of torque row {row} is negative; \
                 give --R ≥ 0 and {REPLAN}"
            ),
            TableError::NegativeCoverage { index } => write!(
                f,
                "table `robust-set coverage` value {index} is negative (radii, payload and \
                 bounds are ≥ 0); {REPLAN}"
            ),
            TableError::BadGrasp { index } => write!(
                f,
                "table `grasp` value {index} is out of range (the cup's link is a joint index \
                 below dof, the mass is > 0, every facet normal is non-zero); {REPLAN}"
            ),
            TableError::BadSet { section, index } => write!(
                f,
                "table `{}` at gridpoint {index} is empty (lo > hi) or below ṡ² = 0; {REPLAN}",
                section.name()
            ),
            TableError::NominalOutsideK { index } => write!(
                f,
                "table nominal profile x*_{index} lies outside the controllable set K_{index}; \
                 {REPLAN}"
            ),
            TableError::RobustOutsideNominal { index } => write!(
                f,
                "table robust controllable set at gridpoint {index} is not inside the nominal \
                 set K_{index}; {REPLAN}"
            ),
            TableError::BadDuration => write!(
                f,
                "table nominal duration is not positive and finite (or set without its flag); \
                 {REPLAN}"
            ),
            TableError::DataLength {
                section,
                expected,
                given,
            } => write!(
                f,
                "table data for section `{}` has {given} entries, dof/N/m imply {expected}",
                section.name()
            ),
            TableError::BufferTooSmall { needed, len } => write!(
                f,
                "table output buffer is {len} bytes, the table needs {needed} (see encoded_len)"
            ),
            TableError::DofMismatch { expected, found } => write!(
                f,
                "table has {found} joints but this controller is built for {expected}; \
                 plan the table for this robot"
            ),
            TableError::ModelMismatch { table, given } => write!(
                f,
                "table was planned for robot model {}…, the loaded model is {}…; \
                 it must not drive this robot: {REPLAN} for this robot model",
                Hex(&table),
                Hex(&given)
            ),
            TableError::InputsMismatch { table, given } => write!(
                f,
                "table was planned from inputs {}…, not from the given inputs {}…; {REPLAN}",
                Hex(&table),
                Hex(&given)
            ),
        }
    }
}

impl core::error::Error for TableError {}
