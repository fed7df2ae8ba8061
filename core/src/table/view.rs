//! The validated zero-copy view [`TableView`] over the bytes of a table file.

use core::fmt;

use super::crc32c::Crc32c;
use super::error::{Count, Gain, TableError};
use super::layout::*;
use super::{FORMAT_VERSION, HASH_LEN, HEADER_LEN, MAGIC, SCALAR_F64};
use super::{MAX_DOF, MAX_GRASP_FACETS, MAX_SEGMENTS, MAX_STAGES, S_TOL, SET_TOL};
use crate::path::{Path, PathPoint};
use crate::topp::{Interval, Scheme};

/// One f64 as stored: 8 little-endian bytes.
type Raw = [u8; 8];

#[inline]
fn f(raw: &Raw) -> f64 {
    f64::from_le_bytes(*raw)
}

/// A run of little-endian f64 inside the file, read on access (zero-copy).
#[derive(Clone, Copy, Default)]
pub struct F64s<'a> {
    raw: &'a [Raw],
}

impl<'a> F64s<'a> {
    /// Number of values.
    pub const fn len(&self) -> usize {
        self.raw.len()
    }

    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.raw.is_empty()
    }

    /// Value `i`, `None` past the end.
    #[inline]
    pub fn get(&self, i: usize) -> Option<f64> {
        self.raw.get(i).map(f)
    }

    /// The first value.
    pub fn first(&self) -> Option<f64> {
        self.raw.first().map(f)
    }

    /// The last value.
    pub fn last(&self) -> Option<f64> {
        self.raw.last().map(f)
    }

    /// All values in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f64> + DoubleEndedIterator + 'a {
        self.raw.iter().map(f)
    }

    /// Copy into an array when the length is exactly `N`.
    pub fn to_array<const N: usize>(&self) -> Option<[f64; N]> {
        if self.raw.len() != N {
            return None;
        }
        let mut out = [0.0; N];
        for (o, r) in out.iter_mut().zip(self.raw) {
            *o = f(r);
        }
        Some(out)
    }

    /// Copy into `out` when the lengths match; `false` otherwise (nothing written).
    pub fn copy_to(&self, out: &mut [f64]) -> bool {
        if out.len() != self.raw.len() {
            return false;
        }
        for (o, r) in out.iter_mut().zip(self.raw) {
            *o = f(r);
        }
        true
    }

    /// The stored bytes (for hashing or bit-exact comparisons).
    pub const fn raw(&self) -> &'a [[u8; 8]] {
        self.raw
    }
}

impl fmt::Debug for F64s<'_> {
    fn fmt(&self, fm: &mut fmt::Formatter<'_>) -> fmt::Result {
        fm.debug_list().entries(self.iter()).finish()
    }
}

/// A run of intervals `[lo, hi]` stored as interleaved `(lo, hi)` f64 pairs.
#[derive(Clone, Copy, Default)]
pub struct Intervals<'a> {
    raw: &'a [[Raw; 2]],
}

impl<'a> Intervals<'a> {
    /// Number of intervals.
    pub const fn len(&self) -> usize {
        self.raw.len()
    }

    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.raw.is_empty()
    }

    /// Interval `i`, `None` past the end.
    #[inline]
    pub fn get(&self, i: usize) -> Option<Interval> {
        self.raw.get(i).map(|[lo, hi]| Interval::new(f(lo), f(hi)))
    }

    /// All intervals in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = Interval> + DoubleEndedIterator + 'a {
        self.raw.iter().map(|[lo, hi]| Interval::new(f(lo), f(hi)))
    }
}

impl fmt::Debug for Intervals<'_> {
    fn fmt(&self, fm: &mut fmt::Formatter<'_>) -> fmt::Result {
        fm.debug_list().entries(self.iter()).finish()
    }
}

/// Per-joint lower and upper limits (`lo_j < hi_j`, `lo_j ≤ 0 ≤ hi_j`, validated).
#[derive(Debug, Clone, Copy, Default)]
pub struct LimitsView<'a> {
    /// Lower limits, one per joint.
    pub lo: F64s<'a>,
    /// Upper limits, one per joint.
    pub hi: F64s<'a>,
}

/// A validated table file, borrowed: every accessor reads the bytes at offsets checked by
/// [`TableView::parse`]. `Copy`, three words of borrowed slices per section, no allocation.
///
/// ```
/// use toptrack_core::table::{TableError, TableView};
/// assert!(matches!(TableView::parse(b"hello"), Err(TableError::Truncated { .. })));
/// ```
#[derive(Debug, Clone, Copy)]
pub struct TableView<'a> {
    bytes: &'a [u8],
    flags: u32,
    dof: usize,
    n_stages: usize,
    n_segments: usize,
    crc: u32,
    duration_s: Option<f64>,
    model_hash: &'a [u8; HASH_LEN],
    inputs_hash: &'a [u8; HASH_LEN],
    grid: F64s<'a>,
    breakpoints: F64s<'a>,
    coefficients: F64s<'a>,
    torque: LimitsView<'a>,
    velocity: LimitsView<'a>,
    acceleration: Option<LimitsView<'a>>,
    kp: F64s<'a>,
    kd: F64s<'a>,
    radius: F64s<'a>,
    x_nominal: F64s<'a>,
    u_nominal: F64s<'a>,
    k: Intervals<'a>,
    robust_k: Option<Intervals<'a>>,
    gravity: [f64; 3],
    coverage: Option<CoverageView<'a>>,
    grasp: Option<GraspView<'a>>,
    sections: [F64s<'a>; SECTION_COUNT],
}

/// A table's suction-cup grasp ([`Section::Grasp`], zero-copy facets; the writer's side is
/// [`super::TableGrasp`]): checked finite, the link whole and below dof, the mass > 0, every
/// facet normal non-zero.
#[derive(Debug, Clone, Copy)]
pub struct GraspView<'a> {
    /// {b}: on the cup's link, at the object's centre of mass.
    pub frame: crate::dynamics::FrameRef,
    /// The object.
    pub object: crate::grasp::HeldObject,
    facets: F64s<'a>,
}

impl GraspView<'_> {
    /// Number of facets F.
    pub fn n_facets(&self) -> usize {
        self.facets.len() / GRASP_FACET_SCALARS
    }

    /// The facets in order.
    pub fn facets(&self) -> impl ExactSizeIterator<Item = crate::grasp::WrenchFacet> + '_ {
        self.facets
            .raw
            .as_chunks::<GRASP_FACET_SCALARS>()
            .0
            .iter()
            .map(|c| crate::grasp::WrenchFacet {
                normal: core::array::from_fn(|k| c.get(k).map_or(0.0, f)),
                offset: c.get(6).map_or(0.0, f),
            })
    }
}

/// What the perturbation radii of a table cover ([`Section::Coverage`], zero-copy; the
/// writer's side is [`super::Coverage`]). Every value is finite and ≥ 0.
#[derive(Debug, Clone, Copy)]
pub struct CoverageView<'a> {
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
    row_bounds: F64s<'a>,
}

impl CoverageView<'_> {
    /// The `(a, b, c)` bounds on `|Δ_a|, |Δ_b|, |Δ_c|` of torque row k, `None` past the last.
    pub fn row(&self, k: usize) -> Option<[f64; 3]> {
        Some([
            self.row_bounds.get(3 * k)?,
            self.row_bounds.get(3 * k + 1)?,
            self.row_bounds.get(3 * k + 2)?,
        ])
    }
}

/// Header field readers. Callers have checked `h.len() ≥ HEADER_LEN`; the fallbacks are
/// unreachable and exist so that no path can panic.
fn u32_at(h: &[u8], off: usize) -> u32 {
    h.get(off..)
        .and_then(<[u8]>::first_chunk::<4>)
        .map_or(0, |a| u32::from_le_bytes(*a))
}

fn u64_at(h: &[u8], off: usize) -> u64 {
    h.get(off..)
        .and_then(<[u8]>::first_chunk::<8>)
        .map_or(0, |a| u64::from_le_bytes(*a))
}

/// The checks that identify a table file and its length: size of the header, magic, version,
/// scalar type, header length, section count. Returns the header's total length.
fn check_preamble(bytes: &[u8]) -> Result<u64, TableError> {
    let Some(head) = bytes.first_chunk::<8>() else {
        return Err(TableError::Truncated {
            needed: HEADER_LEN,
            len: bytes.len(),
        });
    };
    if *head != MAGIC {
        return Err(TableError::BadMagic { found: *head });
    }
    if bytes.len() < HEADER_LEN {
        return Err(TableError::Truncated {
            needed: HEADER_LEN,
            len: bytes.len(),
        });
    }
    let version = u32_at(bytes, OFF_VERSION);
    if version != FORMAT_VERSION {
        return Err(TableError::UnsupportedVersion { found: version });
    }
    let scalar = u32_at(bytes, OFF_SCALAR);
    if scalar != SCALAR_F64 {
        return Err(TableError::UnsupportedScalar { found: scalar });
    }
    for (field, off) in [
        (HeaderField::HeaderLen, OFF_HEADER_LEN),
        (HeaderField::SectionCount, OFF_SECTION_COUNT),
    ] {
        let v = u64::from(u32_at(bytes, off));
        if v != field.required() {
            return Err(TableError::BadHeader { field, found: v });
        }
    }
    Ok(u64_at(bytes, OFF_TOTAL_LEN))
}

/// CRC-32C of `file` with its CRC field counted as zero.
pub(super) fn file_crc(file: &[u8]) -> u32 {
    let mut c = Crc32c::new();
    let (before, rest) = file.split_at_checked(CRC_OFFSET).unwrap_or((file, &[]));
    c.update(before);
    c.update(&[0; 4]);
    c.update(rest.get(4..).unwrap_or(&[]));
    c.finish()
}

fn count(bytes: &[u8], off: usize, which: Count, max: usize) -> Result<usize, TableError> {
    let v = u32_at(bytes, off);
    match usize::try_from(v) {
        Ok(n) if n >= 1 && n <= max => Ok(n),
        _ => Err(TableError::CountOutOfRange {
            count: which,
            found: u64::from(v),
            max: max as u64,
        }),
    }
}

/// The grasp section of a table with `dof` joints: finite, the link a whole joint index below
/// `dof`, the mass > 0, every facet normal non-zero.
fn check_grasp(section: F64s<'_>, dof: usize) -> Result<GraspView<'_>, TableError> {
    check_finite(section, Section::Grasp)?;
    let (head, facets) = section
        .raw
        .split_at_checked(GRASP_SCALARS)
        .unwrap_or((section.raw, &[]));
    let at = |i: usize| head.get(i).map_or(0.0, f);
    let link = at(0);
    if !(link >= 0.0 && link < dof as f64 && link == libm::trunc(link)) {
        return Err(TableError::BadGrasp { index: 0 });
    }
    if at(4) <= 0.0 {
        return Err(TableError::BadGrasp { index: 4 });
    }
    for (k, facet) in facets
        .as_chunks::<GRASP_FACET_SCALARS>()
        .0
        .iter()
        .enumerate()
    {
        if facet.iter().take(6).all(|v| f(v) == 0.0) {
            return Err(TableError::BadGrasp {
                index: GRASP_SCALARS + GRASP_FACET_SCALARS * k,
            });
        }
    }
    let object = crate::grasp::HeldObject {
        mass: at(4),
        com_in_cup: [at(5), at(6), at(7)],
        inertia: core::array::from_fn(|r| core::array::from_fn(|c| at(8 + 3 * r + c))),
    };
    Ok(GraspView {
        frame: crate::dynamics::FrameRef {
            link: link as usize,
            offset: crate::dynamics::Vec3([at(1), at(2), at(3)]),
        },
        object,
        facets: F64s { raw: facets },
    })
}

/// Finite, strictly increasing.
fn check_increasing(
    v: F64s<'_>,
    section: Section,
    err: fn(usize) -> TableError,
) -> Result<(), TableError> {
    let mut prev = f64::NEG_INFINITY;
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(TableError::NonFinite { section, index: i });
        }
        if x <= prev {
            return Err(err(i));
        }
        prev = x;
    }
    Ok(())
}

fn check_finite(v: F64s<'_>, section: Section) -> Result<(), TableError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(TableError::NonFinite { section, index }),
        None => Ok(()),
    }
}

/// Split a `2·dof` section into its two halves.
fn halves(v: F64s<'_>, dof: usize) -> (F64s<'_>, F64s<'_>) {
    let (a, b) = v.raw.split_at_checked(dof).unwrap_or((v.raw, &[]));
    (F64s { raw: a }, F64s { raw: b })
}

fn check_limits(v: F64s<'_>, dof: usize, section: Section) -> Result<LimitsView<'_>, TableError> {
    check_finite(v, section)?;
    let (lo, hi) = halves(v, dof);
    for (joint, (l, h)) in lo.iter().zip(hi.iter()).enumerate() {
        if !(l < h && l <= 0.0 && h >= 0.0) {
            return Err(TableError::BadLimit { section, joint });
        }
    }
    Ok(LimitsView { lo, hi })
}

/// Slack allowed when comparing `x = ṡ²` against a set `[lo, hi]` (see [`SET_TOL`]).
#[inline]
fn set_slack(hi: f64) -> f64 {
    SET_TOL * (1.0 + hi.abs())
}

fn check_sets(v: F64s<'_>, section: Section) -> Result<Intervals<'_>, TableError> {
    let (pairs, _) = v.raw.as_chunks::<2>();
    for (index, [lo, hi]) in pairs.iter().enumerate() {
        let (lo, hi) = (f(lo), f(hi));
        if !lo.is_finite() {
            return Err(TableError::NonFinite {
                section,
                index: 2 * index,
            });
        }
        if !hi.is_finite() {
            return Err(TableError::NonFinite {
                section,
                index: 2 * index + 1,
            });
        }
        if !(lo >= 0.0 && lo <= hi) {
            return Err(TableError::BadSet { section, index });
        }
    }
    Ok(Intervals { raw: pairs })
}

/// `x ∈ K` within [`SET_TOL`] (false for NaN).
#[inline]
fn in_set(x: f64, set: Interval) -> bool {
    let slack = set_slack(set.hi);
    (x >= set.lo - slack) & (x <= set.hi + slack)
}

/// Robust set inside the nominal one within [`SET_TOL`].
#[inline]
fn robust_in_set(r: Interval, k: Interval) -> bool {
    let slack = set_slack(k.hi);
    (r.lo >= k.lo - slack) & (r.hi <= k.hi + slack)
}

/// A valid set: finite, `0 ≤ lo ≤ hi`.
#[inline]
fn set_ok(set: Interval) -> bool {
    set.lo.is_finite() & set.hi.is_finite() & (set.lo >= 0.0) & (set.lo <= set.hi)
}

fn increasing_ok(v: F64s<'_>) -> bool {
    let mut ok = true;
    let mut prev = f64::NEG_INFINITY;
    for x in v.iter() {
        ok &= x.is_finite() & (x > prev);
        prev = x;
    }
    ok
}

fn finite_ok(v: F64s<'_>) -> bool {
    v.raw.iter().fold(true, |ok, r| ok & f(r).is_finite())
}

/// The conjunction of every check on the large sections, without early exit or error
/// context (it vectorizes): `true` exactly when the precise checks in
/// [`TableView::parse`] pass.
fn bulk_values_ok(
    grid: F64s<'_>,
    breakpoints: F64s<'_>,
    coefficients: F64s<'_>,
    x_nominal: F64s<'_>,
    u_nominal: F64s<'_>,
    k: Intervals<'_>,
    robust: Option<Intervals<'_>>,
) -> bool {
    let mut ok = increasing_ok(grid) & increasing_ok(breakpoints);
    ok &= finite_ok(coefficients) & finite_ok(x_nominal) & finite_ok(u_nominal);
    ok &= k.len() == x_nominal.len();
    ok &= k
        .iter()
        .zip(x_nominal.iter())
        .fold(true, |ok, (set, x)| ok & set_ok(set) & in_set(x, set));
    if let Some(r) = robust {
        ok &= r.len() == k.len();
        ok &= r
            .iter()
            .zip(k.iter())
            .fold(true, |ok, (rs, ks)| ok & set_ok(rs) & robust_in_set(rs, ks));
    }
    ok
}

impl<'a> TableView<'a> {
    /// The length of the table file at the start of `bytes` (from its header), after checking
    /// magic, version, scalar type and header fields: for tables stored in a larger region
    /// (a flash partition), parse `&bytes[..file_len]`.
    pub fn file_len(bytes: &[u8]) -> Result<usize, TableError> {
        let total = check_preamble(bytes)?;
        usize::try_from(total).map_err(|_| TableError::Truncated {
            needed: usize::MAX,
            len: bytes.len(),
        })
    }

    /// Validate `bytes` as a whole table file and borrow it.
    ///
    /// Checks, in order: header size, magic, version, scalar type, fixed header fields, total
    /// length (= `bytes.len()`), CRC-32C, flags, counts within [`MAX_DOF`], [`MAX_STAGES`],
    /// [`MAX_SEGMENTS`], every directory entry (length implied by counts and flags, 8-byte
    /// alignment, in order without overlap, inside the file), duration, then every value:
    /// finite; grid and breakpoints strictly increasing with the path covering the grid (within
    /// [`S_TOL`]); limits `lo < hi`, `lo ≤ 0 ≤ hi`; gains `> 0`; R `≥ 0`;
    /// `0 ≤ K_lo ≤ K_hi`; `x*_i ∈ K_i` and robust sets inside `K_i` (within [`SET_TOL`]).
    ///
    /// O(len); never panics and never reads out of bounds, whatever the bytes.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, TableError> {
        let total = check_preamble(bytes)?;
        let len = bytes.len();
        match usize::try_from(total) {
            Ok(t) if t == len => {}
            Ok(t) if t < len => {
                return Err(TableError::TrailingBytes { expected: t, len });
            }
            Ok(t) => return Err(TableError::Truncated { needed: t, len }),
            Err(_) => {
                return Err(TableError::Truncated {
                    needed: usize::MAX,
                    len,
                });
            }
        }
        let stored = u32_at(bytes, CRC_OFFSET);
        let computed = file_crc(bytes);
        if stored != computed {
            return Err(TableError::BadCrc {
                expected: stored,
                found: computed,
            });
        }

        let flags = u32_at(bytes, OFF_FLAGS);
        if flags & !FLAGS_KNOWN != 0 {
            return Err(TableError::UnknownFlags { flags });
        }
        let dof = count(bytes, OFF_DOF, Count::Dof, MAX_DOF)?;
        let n_stages = count(bytes, OFF_STAGES, Count::Stages, MAX_STAGES)?;
        let n_segments = count(bytes, OFF_SEGMENTS, Count::Segments, MAX_SEGMENTS)?;
        let grasp_facets = if flags & FLAG_GRASP != 0 {
            count(
                bytes,
                OFF_GRASP_FACETS,
                Count::GraspFacets,
                MAX_GRASP_FACETS,
            )?
        } else {
            match u32_at(bytes, OFF_GRASP_FACETS) {
                0 => 0,
                found => {
                    return Err(TableError::CountOutOfRange {
                        count: Count::GraspFacets,
                        found: u64::from(found),
                        max: 0,
                    });
                }
            }
        };
        let counts = Counts {
            dof: dof as u64,
            n_stages: n_stages as u64,
            n_segments: n_segments as u64,
            grasp_facets: grasp_facets as u64,
        };

        // Directory.
        let mut sections = [F64s::default(); SECTION_COUNT];
        let mut prev_end = HEADER_LEN as u64;
        for (i, (section, slot)) in Section::ALL.iter().zip(sections.iter_mut()).enumerate() {
            let section = *section;
            let entry = DIRECTORY_OFFSET + 16 * i;
            let offset = u64_at(bytes, entry);
            let length = u64_at(bytes, entry + 8);
            let expected = 8 * section.scalars(counts, flags);
            if length != expected {
                return Err(TableError::SectionLength {
                    section,
                    expected,
                    found: length,
                });
            }
            if !offset.is_multiple_of(8) {
                return Err(TableError::SectionMisaligned { section, offset });
            }
            if offset < prev_end {
                return Err(TableError::SectionOverlap { section });
            }
            let end = match offset.checked_add(length) {
                Some(end) if end <= total => end,
                _ => return Err(TableError::SectionOutOfBounds { section }),
            };
            let range = usize::try_from(offset)
                .ok()
                .zip(usize::try_from(end).ok())
                .and_then(|(a, b)| bytes.get(a..b));
            let Some(body) = range else {
                return Err(TableError::SectionOutOfBounds { section });
            };
            *slot = F64s {
                raw: body.as_chunks::<8>().0,
            };
            prev_end = end;
        }
        let [
            grid,
            breakpoints,
            coefficients,
            torque,
            velocity,
            acceleration,
            gains,
            radius,
            x_nominal,
            u_nominal,
            k,
            robust_k,
            gravity,
            coverage,
            grasp,
        ] = sections;
        let all_sections = sections;

        // Duration.
        let duration_raw = u64_at(bytes, OFF_DURATION);
        let duration_s = if flags & FLAG_DURATION != 0 {
            let d = f64::from_bits(duration_raw);
            if !(d.is_finite() && d > 0.0) {
                return Err(TableError::BadDuration);
            }
            Some(d)
        } else {
            if duration_raw != 0 {
                return Err(TableError::BadDuration);
            }
            None
        };

        // Values. The large sections first get one branch-free pass (it vectorizes); only if
        // it finds a problem do the precise checks below run, to name the first bad value.
        let k_sets = Intervals {
            raw: k.raw.as_chunks::<2>().0,
        };
        let r_sets = (flags & FLAG_ROBUST_SETS != 0).then_some(Intervals {
            raw: robust_k.raw.as_chunks::<2>().0,
        });
        if !bulk_values_ok(
            grid,
            breakpoints,
            coefficients,
            x_nominal,
            u_nominal,
            k_sets,
            r_sets,
        ) {
            check_increasing(grid, Section::Grid, |index| TableError::GridNotIncreasing {
                index,
            })?;
            check_increasing(breakpoints, Section::Breakpoints, |index| {
                TableError::BreakpointsNotIncreasing { index }
            })?;
            check_finite(coefficients, Section::Coefficients)?;
            check_finite(x_nominal, Section::XNominal)?;
            check_finite(u_nominal, Section::UNominal)?;
            let k = check_sets(k, Section::ControllableSets)?;
            for (index, (set, x)) in k.iter().zip(x_nominal.iter()).enumerate() {
                if !in_set(x, set) {
                    return Err(TableError::NominalOutsideK { index });
                }
            }
            if flags & FLAG_ROBUST_SETS != 0 {
                let r = check_sets(robust_k, Section::RobustSets)?;
                for (index, (rs, ks)) in r.iter().zip(k.iter()).enumerate() {
                    if !robust_in_set(rs, ks) {
                        return Err(TableError::RobustOutsideNominal { index });
                    }
                }
            }
        }
        // (Values are finite here.)
        if let (Some(s0), Some(b0)) = (grid.first(), breakpoints.first())
            && b0 > s0 + S_TOL * (1.0 + s0.abs())
        {
            return Err(TableError::PathDoesNotCoverGrid { gridpoint: 0 });
        }
        if let (Some(sn), Some(bm)) = (grid.last(), breakpoints.last())
            && bm < sn - S_TOL * (1.0 + sn.abs())
        {
            return Err(TableError::PathDoesNotCoverGrid {
                gridpoint: n_stages,
            });
        }

        let torque = check_limits(torque, dof, Section::TorqueLimits)?;
        let velocity = check_limits(velocity, dof, Section::VelocityLimits)?;
        let acceleration = if flags & FLAG_ACCELERATION_LIMITS != 0 {
            Some(check_limits(
                acceleration,
                dof,
                Section::AccelerationLimits,
            )?)
        } else {
            None
        };

        check_finite(gains, Section::Gains)?;
        let (kp, kd) = halves(gains, dof);
        for (gain, v) in [(Gain::Kp, kp), (Gain::Kd, kd)] {
            if let Some(joint) = v.iter().position(|g| g <= 0.0) {
                return Err(TableError::BadGain { gain, joint });
            }
        }
        check_finite(radius, Section::Radius)?;
        if let Some(row) = radius.iter().position(|r| r < 0.0) {
            return Err(TableError::NegativeRadius { row });
        }
        check_finite(gravity, Section::Gravity)?;
        let gravity = gravity.to_array::<3>().unwrap_or([0.0; 3]);
        let coverage = if flags & FLAG_COVERAGE != 0 {
            check_finite(coverage, Section::Coverage)?;
            if let Some(index) = coverage.iter().position(|v| v < 0.0) {
                return Err(TableError::NegativeCoverage { index });
            }
            let (head, rows) = coverage
                .raw
                .split_at_checked(COVERAGE_SCALARS)
                .unwrap_or((coverage.raw, &[]));
            let at = |i: usize| head.get(i).map_or(0.0, f);
            Some(CoverageView {
                error_radius_rad: at(0),
                error_rate_radius_rad_s: at(1),
                payload_kg: at(2),
                base_radius: at(3),
                operating_point: (at(4), at(5)),
                row_bounds: F64s { raw: rows },
            })
        } else {
            None
        };
        let grasp = if flags & FLAG_GRASP != 0 {
            Some(check_grasp(grasp, dof)?)
        } else {
            None
        };
        let k = k_sets;
        let robust_k = r_sets;

        let model_hash = bytes
            .get(OFF_MODEL_HASH..)
            .and_then(<[u8]>::first_chunk::<HASH_LEN>)
            .unwrap_or(&[0; HASH_LEN]);
        let inputs_hash = bytes
            .get(OFF_INPUTS_HASH..)
            .and_then(<[u8]>::first_chunk::<HASH_LEN>)
            .unwrap_or(&[0; HASH_LEN]);

        Ok(TableView {
            bytes,
            flags,
            dof,
            n_stages,
            n_segments,
            crc: stored,
            duration_s,
            model_hash,
            inputs_hash,
            grid,
            breakpoints,
            coefficients,
            torque,
            velocity,
            acceleration,
            kp,
            kd,
            radius,
            x_nominal,
            u_nominal,
            k,
            robust_k,
            gravity,
            coverage,
            grasp,
            sections: all_sections,
        })
    }

    /// The whole file.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// Format version (always [`FORMAT_VERSION`] for a parsed table).
    pub const fn format_version(&self) -> u32 {
        FORMAT_VERSION
    }

    /// The flags word ([`FLAG_INTERPOLATION`], …).
    pub const fn flags(&self) -> u32 {
        self.flags
    }

    /// The stored CRC-32C.
    pub const fn crc(&self) -> u32 {
        self.crc
    }

    /// Degrees of freedom (joints).
    pub const fn dof(&self) -> usize {
        self.dof
    }

    /// Number of stages N (gridpoints N + 1).
    pub const fn n_stages(&self) -> usize {
        self.n_stages
    }

    /// Number of gridpoints N + 1.
    pub const fn n_gridpoints(&self) -> usize {
        self.n_stages + 1
    }

    /// Number of path segments m.
    pub const fn n_segments(&self) -> usize {
        self.n_segments
    }

    /// How the stage constraints were discretized when planning.
    pub const fn scheme(&self) -> Scheme {
        if self.flags & FLAG_INTERPOLATION != 0 {
            Scheme::Interpolation
        } else {
            Scheme::Collocation
        }
    }

    /// Nominal (time-optimal) duration \[s\], if the planner stored it.
    pub const fn duration_s(&self) -> Option<f64> {
        self.duration_s
    }

    /// Hash of the robot model the table was planned for (computed by the host).
    pub const fn model_hash(&self) -> &'a [u8; HASH_LEN] {
        self.model_hash
    }

    /// Hash of the planning inputs (path, limits, options; computed by the host).
    pub const fn inputs_hash(&self) -> &'a [u8; HASH_LEN] {
        self.inputs_hash
    }

    /// `Ok` when the table was planned for the robot model with hash `model`; otherwise
    /// [`TableError::ModelMismatch`]: a table must not drive another robot.
    pub fn check_model_hash(&self, model: &[u8; HASH_LEN]) -> Result<(), TableError> {
        if self.model_hash == model {
            Ok(())
        } else {
            Err(TableError::ModelMismatch {
                table: prefix(self.model_hash),
                given: prefix(model),
            })
        }
    }

    /// `Ok` when the table was planned from the inputs with hash `inputs`; otherwise
    /// [`TableError::InputsMismatch`].
    pub fn check_inputs_hash(&self, inputs: &[u8; HASH_LEN]) -> Result<(), TableError> {
        if self.inputs_hash == inputs {
            Ok(())
        } else {
            Err(TableError::InputsMismatch {
                table: prefix(self.inputs_hash),
                given: prefix(inputs),
            })
        }
    }

    /// The values of any section, raw (interval sections as interleaved `lo, hi`; limits and
    /// gains as all lower/K_p values then all upper/K_d values). Empty for absent sections.
    pub fn section(&self, section: Section) -> F64s<'a> {
        self.sections
            .get(section as usize)
            .copied()
            .unwrap_or_default()
    }

    /// Gridpoint `s_i`, `i ≤ N`.
    #[inline]
    pub fn s(&self, i: usize) -> Option<f64> {
        self.grid.get(i)
    }

    /// All gridpoints `s_0 < … < s_N`.
    pub const fn grid(&self) -> F64s<'a> {
        self.grid
    }

    /// The first gridpoint `j` with `s_j > s` (binary search, O(log N)); `None` when
    /// `s ≥ s_N` or `s` is NaN.
    #[inline]
    pub fn gridpoint_after(&self, s: f64) -> Option<usize> {
        if s.is_nan() {
            return None;
        }
        let j = self.grid.raw.partition_point(|g| f(g) <= s);
        (j < self.grid.len()).then_some(j)
    }

    /// Nominal controllable set `K_i`, `i ≤ N`.
    #[inline]
    pub fn k(&self, i: usize) -> Option<Interval> {
        self.k.get(i)
    }

    /// All nominal controllable sets.
    pub const fn controllable_sets(&self) -> Intervals<'a> {
        self.k
    }

    /// Robust controllable set at gridpoint `i`; `None` past N or without robust sets.
    #[inline]
    pub fn robust_k(&self, i: usize) -> Option<Interval> {
        self.robust_k.and_then(|r| r.get(i))
    }

    /// All robust controllable sets, if stored.
    pub const fn robust_sets(&self) -> Option<Intervals<'a>> {
        self.robust_k
    }

    /// Whether robust controllable sets are stored.
    pub const fn has_robust_sets(&self) -> bool {
        self.robust_k.is_some()
    }

    /// Nominal `x*_i = ṡ*_i²`, `i ≤ N`.
    #[inline]
    pub fn x_nominal(&self, i: usize) -> Option<f64> {
        self.x_nominal.get(i)
    }

    /// Nominal `u*_i = s̈*_i` of stage `i < N`.
    #[inline]
    pub fn u_nominal(&self, i: usize) -> Option<f64> {
        self.u_nominal.get(i)
    }

    /// Joint torque limits.
    pub const fn torque_limits(&self) -> LimitsView<'a> {
        self.torque
    }

    /// Joint velocity limits.
    pub const fn velocity_limits(&self) -> LimitsView<'a> {
        self.velocity
    }

    /// Joint acceleration limits, if stored.
    pub const fn acceleration_limits(&self) -> Option<LimitsView<'a>> {
        self.acceleration
    }

    /// Proportional gains K_p [1/s²], one per joint.
    pub const fn kp(&self) -> F64s<'a> {
        self.kp
    }

    /// Derivative gains K_d [1/s], one per joint.
    pub const fn kd(&self) -> F64s<'a> {
        self.kd
    }

    /// Perturbation radius R of each torque row (one per joint).
    pub const fn radius(&self) -> F64s<'a> {
        self.radius
    }

    /// Gravitational acceleration in the robot's base frame \[m/s²\] the planner's dynamics
    /// used ([`Section::Gravity`]).
    pub const fn gravity(&self) -> [f64; 3] {
        self.gravity
    }

    /// What the perturbation radii cover, when the planner derived them from an error radius
    /// and a payload ([`Section::Coverage`]); `None` for a radius given as such.
    pub const fn coverage(&self) -> Option<CoverageView<'a>> {
        self.coverage
    }

    /// The suction-cup grasp whose wrench the profile keeps in its polytope
    /// ([`Section::Grasp`]); `None` without one.
    pub const fn grasp(&self) -> Option<GraspView<'a>> {
        self.grasp
    }

    /// Path breakpoints `b_0 < … < b_m`.
    pub const fn breakpoints(&self) -> F64s<'a> {
        self.breakpoints
    }

    /// Path coefficients, flat `coef[k][d][j]` (index `(4k + d)·dof + j`).
    pub const fn coefficients(&self) -> F64s<'a> {
        self.coefficients
    }

    /// The path as a [`Path<DOF>`], or [`TableError::DofMismatch`] when the table's dof is not
    /// `DOF`.
    pub fn path<const DOF: usize>(&self) -> Result<TablePath<'a, DOF>, TableError> {
        const { assert!(DOF > 0, "DOF must be at least 1") };
        if self.dof != DOF {
            return Err(TableError::DofMismatch {
                expected: DOF,
                found: self.dof,
            });
        }
        Ok(TablePath {
            breakpoints: self.breakpoints,
            rows: self.coefficients.raw.as_chunks::<DOF>().0,
        })
    }
}

fn prefix(h: &[u8; HASH_LEN]) -> [u8; 8] {
    let mut p = [0; 8];
    for (o, b) in p.iter_mut().zip(h) {
        *o = *b;
    }
    p
}

/// The table's path: piecewise cubic `q_j(s) = Σ_d coef[k][d][j] (s − b_k)^(3−d)` evaluated
/// by Horner's rule from the file's bytes. Segment lookup by binary search (O(log m)), or O(1)
/// with [`Path::eval_with_cursor`] when `s` moves monotonically.
#[derive(Debug, Clone, Copy)]
pub struct TablePath<'a, const DOF: usize> {
    breakpoints: F64s<'a>,
    /// `4 m` rows of DOF coefficients: row `4k + d` is power `3 − d` of segment k.
    rows: &'a [[Raw; DOF]],
}

impl<const DOF: usize> TablePath<'_, DOF> {
    /// Number of segments m.
    pub fn n_segments(&self) -> usize {
        self.breakpoints.len().saturating_sub(1)
    }

    /// The segment of `s`: the last k with `b_k ≤ s`, clamped to `0..m` (NaN → 0).
    #[inline]
    pub fn segment(&self, s: f64) -> usize {
        let raw = self.breakpoints.raw;
        let interior = raw.get(1..raw.len().saturating_sub(1)).unwrap_or(&[]);
        interior.partition_point(|b| f(b) <= s)
    }

    /// Whether `s` is in segment k (or its extension at either end).
    #[inline]
    fn in_segment(&self, k: usize, s: f64) -> bool {
        let m = self.n_segments();
        if k >= m {
            return false;
        }
        let lo_ok = k == 0 || self.breakpoints.get(k).is_some_and(|b| b <= s);
        let hi_ok = k + 1 == m || self.breakpoints.get(k + 1).is_some_and(|b| s < b);
        lo_ok && hi_ok
    }

    /// p, p', p'' on segment `k` at `s` (Horner).
    #[inline]
    fn eval_segment(&self, k: usize, s: f64) -> PathPoint<DOF> {
        let Some(b) = self.breakpoints.get(k) else {
            return PathPoint::ZERO;
        };
        let rows = k.checked_mul(4).and_then(|r| self.rows.get(r..r + 4));
        let Some([c3, c2, c1, c0]) = rows else {
            return PathPoint::ZERO;
        };
        let h = s - b;
        let mut p = PathPoint::ZERO;
        for j in 0..DOF {
            let (a3, a2, a1, a0) = (f(&c3[j]), f(&c2[j]), f(&c1[j]), f(&c0[j]));
            p.q[j] = ((a3 * h + a2) * h + a1) * h + a0;
            p.dq[j] = (3.0 * a3 * h + 2.0 * a2) * h + a1;
            p.ddq[j] = 6.0 * a3 * h + 2.0 * a2;
        }
        p
    }
}

impl<const DOF: usize> Path<DOF> for TablePath<'_, DOF> {
    fn s_range(&self) -> (f64, f64) {
        (
            self.breakpoints.first().unwrap_or(0.0),
            self.breakpoints.last().unwrap_or(0.0),
        )
    }

    fn eval(&self, s: f64) -> PathPoint<DOF> {
        self.eval_segment(self.segment(s), s)
    }

    fn eval_with_cursor(&self, s: f64, cursor: &mut usize) -> PathPoint<DOF> {
        let k = if self.in_segment(*cursor, s) {
            *cursor
        } else if self.in_segment(cursor.saturating_add(1), s) {
            *cursor + 1
        } else {
            self.segment(s)
        };
        *cursor = k;
        self.eval_segment(k, s)
    }
}
