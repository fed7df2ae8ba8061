//! The writer: [`TableData`] into a caller buffer, validated by the parser before it returns.

use super::error::{Count, TableError};
use super::layout::*;
use super::view::{TableView, file_crc};
use super::{
    FORMAT_VERSION, HASH_LEN, HEADER_LEN, MAGIC, MAX_DOF, MAX_GRASP_FACETS, MAX_SEGMENTS,
    MAX_STAGES,
};
use super::{SCALAR_F64, TableData};

/// `found` when it is in `1..=max`, the error for `count` otherwise.
fn count_in_range(count: Count, found: usize, max: usize) -> Result<usize, TableError> {
    if found == 0 || found > max {
        Err(TableError::CountOutOfRange {
            count,
            found: found as u64,
            max: max as u64,
        })
    } else {
        Ok(found)
    }
}

/// The counts and flags of `data`, with every slice length checked against them.
fn dims(data: &TableData<'_>) -> Result<(Counts, u32), TableError> {
    let dof = count_in_range(Count::Dof, data.dof, MAX_DOF)?;
    let n = count_in_range(Count::Stages, data.grid.len().saturating_sub(1), MAX_STAGES)?;
    let m = count_in_range(
        Count::Segments,
        data.breakpoints.len().saturating_sub(1),
        MAX_SEGMENTS,
    )?;
    let mut flags = 0;
    if data.scheme == crate::topp::Scheme::Interpolation {
        flags |= FLAG_INTERPOLATION;
    }
    if data.robust_k.is_some() {
        flags |= FLAG_ROBUST_SETS;
    }
    if data.acceleration_limits.is_some() {
        flags |= FLAG_ACCELERATION_LIMITS;
    }
    if data.duration_s.is_some() {
        flags |= FLAG_DURATION;
    }
    if data.coverage.is_some() {
        flags |= FLAG_COVERAGE;
    }
    let grasp_facets = match &data.grasp {
        Some(g) => {
            flags |= FLAG_GRASP;
            count_in_range(Count::GraspFacets, g.facets.len(), MAX_GRASP_FACETS)?
        }
        None => 0,
    };
    let check = |section: Section, expected: usize, given: usize| {
        if expected == given {
            Ok(())
        } else {
            Err(TableError::DataLength {
                section,
                expected,
                given,
            })
        }
    };
    check(Section::Coefficients, m * 4 * dof, data.coefficients.len())?;
    let limits = [
        (Section::TorqueLimits, Some(data.torque_limits)),
        (Section::VelocityLimits, Some(data.velocity_limits)),
        (Section::AccelerationLimits, data.acceleration_limits),
    ];
    for (section, l) in limits.iter() {
        if let Some(l) = l {
            check(*section, dof, l.lo.len())?;
            check(*section, dof, l.hi.len())?;
        }
    }
    check(Section::Gains, dof, data.kp.len())?;
    check(Section::Gains, dof, data.kd.len())?;
    check(Section::Radius, dof, data.radius.len())?;
    check(Section::XNominal, n + 1, data.x_nominal.len())?;
    check(Section::UNominal, n, data.u_nominal.len())?;
    check(Section::ControllableSets, n + 1, data.k.len())?;
    if let Some(r) = data.robust_k {
        check(Section::RobustSets, n + 1, r.len())?;
    }
    if let Some(c) = &data.coverage {
        check(Section::Coverage, 3 * dof, c.row_bounds.len())?;
    }
    let counts = Counts {
        dof: dof as u64,
        n_stages: n as u64,
        n_segments: m as u64,
        grasp_facets: grasp_facets as u64,
    };
    Ok((counts, flags))
}

/// Bytes [`write()`] needs for `data` (the file length), or why `data` cannot be written.
pub fn encoded_len(data: &TableData<'_>) -> Result<usize, TableError> {
    let (counts, flags) = dims(data)?;
    let len = canonical_len(counts, flags);
    usize::try_from(len).map_err(|_| TableError::BufferTooSmall {
        needed: usize::MAX,
        len: 0,
    })
}

fn put_bytes(file: &mut [u8], off: usize, src: &[u8]) {
    if let Some(dst) = file.get_mut(off..off + src.len()) {
        dst.copy_from_slice(src);
    }
}

fn cp<'a>(l: &super::Limits<'a>) -> impl Iterator<Item = f64> + 'a {
    l.lo.iter().chain(l.hi).copied()
}

fn put_f64s(dst: &mut [u8], src: impl Iterator<Item = f64>) {
    for (d, v) in dst.as_chunks_mut::<8>().0.iter_mut().zip(src) {
        *d = v.to_le_bytes();
    }
}

/// Encode `data` into `out` (format version 4, sections contiguous in directory order) and
/// return the number of bytes written, [`encoded_len`].
///
/// The written bytes are then validated with [`TableView::parse`]; if the parser rejects them
/// (a NaN, a non-increasing grid, `x*` outside K, …) the written bytes are zeroed and its error
/// is returned, so a writer never leaves a file the parser would refuse.
pub fn write(data: &TableData<'_>, out: &mut [u8]) -> Result<usize, TableError> {
    let (counts, flags) = dims(data)?;
    let total = encoded_len(data)?;
    let len = out.len();
    let Some(file) = out.get_mut(..total) else {
        return Err(TableError::BufferTooSmall { needed: total, len });
    };
    file.fill(0);

    // Header.
    put_bytes(file, OFF_MAGIC, &MAGIC);
    for (off, v) in [
        (OFF_VERSION, FORMAT_VERSION),
        (OFF_SCALAR, SCALAR_F64),
        (OFF_HEADER_LEN, HEADER_LEN as u32),
        (OFF_FLAGS, flags),
        (OFF_DOF, counts.dof as u32),
        (OFF_STAGES, counts.n_stages as u32),
        (OFF_SEGMENTS, counts.n_segments as u32),
        (OFF_SECTION_COUNT, SECTION_COUNT as u32),
        (OFF_GRASP_FACETS, counts.grasp_facets as u32),
    ] {
        put_bytes(file, off, &v.to_le_bytes());
    }
    put_bytes(file, OFF_TOTAL_LEN, &(total as u64).to_le_bytes());
    let duration_bits = data.duration_s.map_or(0, f64::to_bits);
    put_bytes(file, OFF_DURATION, &duration_bits.to_le_bytes());
    let hashes: [(usize, &[u8; HASH_LEN]); 2] = [
        (OFF_MODEL_HASH, &data.model_hash),
        (OFF_INPUTS_HASH, &data.inputs_hash),
    ];
    for (off, h) in hashes {
        put_bytes(file, off, h);
    }

    // Directory and sections.
    let mut offset = HEADER_LEN;
    for (i, section) in Section::ALL.into_iter().enumerate() {
        let bytes = 8 * section.scalars(counts, flags) as usize;
        let entry = DIRECTORY_OFFSET + 16 * i;
        put_bytes(file, entry, &(offset as u64).to_le_bytes());
        put_bytes(file, entry + 8, &(bytes as u64).to_le_bytes());
        let Some(dst) = file.get_mut(offset..offset + bytes) else {
            return Err(TableError::BufferTooSmall { needed: total, len });
        };
        match section {
            Section::Grid => put_f64s(dst, data.grid.iter().copied()),
            Section::Breakpoints => put_f64s(dst, data.breakpoints.iter().copied()),
            Section::Coefficients => put_f64s(dst, data.coefficients.iter().copied()),
            Section::TorqueLimits => put_f64s(dst, cp(&data.torque_limits)),
            Section::VelocityLimits => put_f64s(dst, cp(&data.velocity_limits)),
            Section::AccelerationLimits => {
                if let Some(a) = &data.acceleration_limits {
                    put_f64s(dst, cp(a));
                }
            }
            Section::Gains => put_f64s(dst, data.kp.iter().chain(data.kd).copied()),
            Section::Radius => put_f64s(dst, data.radius.iter().copied()),
            Section::XNominal => put_f64s(dst, data.x_nominal.iter().copied()),
            Section::UNominal => put_f64s(dst, data.u_nominal.iter().copied()),
            Section::ControllableSets => {
                put_f64s(dst, data.k.iter().flat_map(|i| [i.lo, i.hi]));
            }
            Section::RobustSets => {
                if let Some(r) = data.robust_k {
                    put_f64s(dst, r.iter().flat_map(|i| [i.lo, i.hi]));
                }
            }
            Section::Gravity => put_f64s(dst, data.gravity.iter().copied()),
            Section::Coverage => {
                if let Some(c) = &data.coverage {
                    let head = [
                        c.error_radius_rad,
                        c.error_rate_radius_rad_s,
                        c.payload_kg,
                        c.base_radius,
                        c.operating_point.0,
                        c.operating_point.1,
                    ];
                    put_f64s(dst, head.into_iter().chain(c.row_bounds.iter().copied()));
                }
            }
            Section::Grasp => {
                if let Some(g) = &data.grasp {
                    let (o, b) = (g.object, g.frame.offset.0);
                    let head = [g.frame.link as f64, b[0], b[1], b[2], o.mass]
                        .into_iter()
                        .chain(o.com_in_cup)
                        .chain(o.inertia.into_iter().flatten());
                    let facets = g
                        .facets
                        .iter()
                        .flat_map(|f| f.normal.into_iter().chain([f.offset]));
                    put_f64s(dst, head.chain(facets));
                }
            }
        }
        offset += bytes;
    }

    let crc = file_crc(file);
    put_bytes(file, CRC_OFFSET, &crc.to_le_bytes());

    match TableView::parse(file) {
        Ok(_) => Ok(total),
        Err(e) => {
            file.fill(0);
            Err(e)
        }
    }
}
