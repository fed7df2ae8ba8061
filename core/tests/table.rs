//! The table file: round trip, exhaustive single-bit flips, truncations, random bytes and
//! targeted corruptions, each with the error it must give.

#[path = "common/exercise.rs"]
mod exercise;
#[path = "common/table_gen.rs"]
mod table_gen;

use exercise::{exercise, fix_crc};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use table_gen::{OwnedTable, Rng, Shape};
use toptrack_core::path::Path;
use toptrack_core::table::{
    self, Count, Gain, HEADER_LEN, HeaderField, Section, TableError, TableView,
};
use toptrack_core::topp::{Interval, Scheme};

/// The random-case count knob (small by default; CI may raise it).
fn cases() -> u32 {
    std::env::var("TOPTRACK_TABLE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

fn config() -> Config {
    Config {
        cases: cases(),
        rng_seed: RngSeed::Fixed(0x7AB1E),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The exhaustive-test file: dof 6, N 100, m 20, every optional section.
fn real_table() -> (OwnedTable, Vec<u8>) {
    let t = OwnedTable::random(&mut Rng(42), Shape::full(6, 100, 20));
    let bytes = t.encode();
    (t, bytes)
}

fn bits(v: impl IntoIterator<Item = f64>) -> Vec<u64> {
    v.into_iter().map(f64::to_bits).collect()
}

fn interval_bits(v: impl IntoIterator<Item = Interval>) -> Vec<(u64, u64)> {
    v.into_iter()
        .map(|i| (i.lo.to_bits(), i.hi.to_bits()))
        .collect()
}

/// Every field of the view is bit-identical to what was written.
fn assert_same(v: &TableView<'_>, t: &OwnedTable) {
    assert_eq!(v.dof(), t.dof);
    assert_eq!(v.n_stages() + 1, t.grid.len());
    assert_eq!(v.n_segments() + 1, t.breakpoints.len());
    assert_eq!(v.scheme(), t.scheme);
    assert_eq!(v.model_hash(), &t.model_hash);
    assert_eq!(v.inputs_hash(), &t.inputs_hash);
    assert_eq!(
        v.duration_s().map(f64::to_bits),
        t.duration_s.map(f64::to_bits)
    );
    assert_eq!(bits(v.grid().iter()), bits(t.grid.iter().copied()));
    assert_eq!(
        bits(v.breakpoints().iter()),
        bits(t.breakpoints.iter().copied())
    );
    assert_eq!(
        bits(v.coefficients().iter()),
        bits(t.coefficients.iter().copied())
    );
    let lim = |l: table::LimitsView<'_>| (bits(l.lo.iter()), bits(l.hi.iter()));
    let own = |l: &(Vec<f64>, Vec<f64>)| (bits(l.0.iter().copied()), bits(l.1.iter().copied()));
    assert_eq!(lim(v.torque_limits()), own(&t.torque));
    assert_eq!(lim(v.velocity_limits()), own(&t.velocity));
    assert_eq!(
        v.acceleration_limits().map(lim),
        t.acceleration.as_ref().map(own)
    );
    assert_eq!(bits(v.kp().iter()), bits(t.kp.iter().copied()));
    assert_eq!(bits(v.kd().iter()), bits(t.kd.iter().copied()));
    assert_eq!(bits(v.radius().iter()), bits(t.radius.iter().copied()));
    let cov = v.coverage().map(|c| {
        let head = [
            c.error_radius_rad,
            c.error_rate_radius_rad_s,
            c.payload_kg,
            c.base_radius,
            c.operating_point.0,
            c.operating_point.1,
        ];
        let rows: Vec<f64> = (0..v.dof()).flat_map(|k| c.row(k).unwrap()).collect();
        assert_eq!(c.row(v.dof()), None);
        (bits(head), bits(rows))
    });
    assert_eq!(
        cov,
        t.coverage
            .as_ref()
            .map(|(h, rows)| (bits(h.iter().copied()), bits(rows.iter().copied())))
    );
    let grasp = v.grasp().map(|g| {
        assert_eq!(g.n_facets(), g.facets().len());
        (g.frame, g.object, g.facets().collect::<Vec<_>>())
    });
    assert_eq!(grasp, t.grasp);
    assert_eq!(
        bits(v.section(Section::XNominal).iter()),
        bits(t.x_nominal.iter().copied())
    );
    assert_eq!(
        bits(v.section(Section::UNominal).iter()),
        bits(t.u_nominal.iter().copied())
    );
    assert_eq!(
        interval_bits(v.controllable_sets().iter()),
        interval_bits(t.k.iter().copied())
    );
    assert_eq!(
        v.robust_sets().map(|r| interval_bits(r.iter())),
        t.robust_k
            .as_ref()
            .map(|r| interval_bits(r.iter().copied()))
    );
    for i in 0..=v.n_stages() {
        assert_eq!(v.s(i).map(f64::to_bits), Some(t.grid[i].to_bits()));
        assert_eq!(
            v.x_nominal(i).map(f64::to_bits),
            Some(t.x_nominal[i].to_bits())
        );
        assert_eq!(v.k(i), Some(t.k[i]));
        assert_eq!(v.robust_k(i), t.robust_k.as_ref().map(|r| r[i]));
    }
    for i in 0..v.n_stages() {
        assert_eq!(
            v.u_nominal(i).map(f64::to_bits),
            Some(t.u_nominal[i].to_bits())
        );
    }
    let n = v.n_stages();
    assert_eq!(
        (v.s(n + 1), v.k(n + 1), v.robust_k(n + 1)),
        (None, None, None)
    );
    assert_eq!((v.x_nominal(n + 1), v.u_nominal(n)), (None, None));
    v.check_model_hash(&t.model_hash).unwrap();
    v.check_inputs_hash(&t.inputs_hash).unwrap();
}

fn section_offset(bytes: &[u8], section: Section) -> usize {
    let e = 128 + 16 * section as usize;
    u64::from_le_bytes(bytes[e..e + 8].try_into().unwrap()) as usize
}

/// Overwrite f64 `index` of `section` and fix the CRC.
fn set_f64(bytes: &mut [u8], section: Section, index: usize, v: f64) {
    let off = section_offset(bytes, section) + 8 * index;
    bytes[off..off + 8].copy_from_slice(&v.to_le_bytes());
    fix_crc(bytes);
}

fn set_u32(bytes: &mut [u8], off: usize, v: u32) {
    bytes[off..off + 4].copy_from_slice(&v.to_le_bytes());
    fix_crc(bytes);
}

fn get_f64(bytes: &[u8], section: Section, index: usize) -> f64 {
    let off = section_offset(bytes, section) + 8 * index;
    f64::from_le_bytes(bytes[off..off + 8].try_into().unwrap())
}

fn err(bytes: &[u8]) -> TableError {
    TableView::parse(bytes).expect_err("corrupted table parsed")
}

#[test]
fn real_table_round_trips() {
    let (t, bytes) = real_table();
    let v = TableView::parse(&bytes).unwrap();
    assert_same(&v, &t);
    assert_eq!(TableView::file_len(&bytes), Ok(bytes.len()));
    assert!(exercise(&v).is_finite() || exercise(&v).is_nan());
}

/// Every single-bit flip anywhere in the file is rejected, with an error about the header or
/// the checksum (CRC-32C detects every single-bit error), and a non-empty message.
#[test]
fn every_single_bit_flip_is_rejected() {
    let (_, mut bytes) = real_table();
    let start = std::time::Instant::now();
    let mut flips = 0usize;
    let mut by_kind = std::collections::BTreeMap::<&str, usize>::new();
    for byte in 0..bytes.len() {
        for bit in 0..8 {
            bytes[byte] ^= 1 << bit;
            let e = err(&bytes);
            let kind = match e {
                TableError::BadCrc { .. } => "BadCrc",
                TableError::BadMagic { .. } => "BadMagic",
                TableError::UnsupportedVersion { .. } => "UnsupportedVersion",
                TableError::UnsupportedScalar { .. } => "UnsupportedScalar",
                TableError::BadHeader { .. } => "BadHeader",
                TableError::Truncated { .. } => "Truncated",
                TableError::TrailingBytes { .. } => "TrailingBytes",
                other => panic!("byte {byte} bit {bit}: unexpected {other:?}"),
            };
            assert!(!e.to_string().is_empty());
            *by_kind.entry(kind).or_default() += 1;
            bytes[byte] ^= 1 << bit;
            flips += 1;
        }
    }
    assert!(TableView::parse(&bytes).is_ok(), "restored file must parse");
    assert_eq!(flips, 8 * bytes.len());
    eprintln!(
        "{flips} single-bit flips over a {}-byte table rejected in {:?}: {by_kind:?}",
        bytes.len(),
        start.elapsed()
    );
}

#[test]
fn every_truncation_is_rejected() {
    let (_, bytes) = real_table();
    for len in 0..bytes.len() {
        match err(&bytes[..len]) {
            TableError::Truncated { needed, len: l } => {
                assert_eq!(l, len);
                assert!(needed > len);
            }
            other => panic!("prefix of {len} bytes: {other:?}"),
        }
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(
        err(&longer),
        TableError::TrailingBytes {
            expected: bytes.len(),
            len: bytes.len() + 1
        }
    );
    // A larger region (flash partition) is sliced with file_len.
    assert_eq!(TableView::file_len(&longer), Ok(bytes.len()));
}

#[test]
fn targeted_corruptions_give_their_error() {
    let (t, good) = real_table();
    let n = t.grid.len() - 1;
    let case = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut b = good.clone();
        f(&mut b);
        err(&b)
    };

    assert_eq!(
        case(&|b| b[0] = b'X'),
        TableError::BadMagic {
            found: *b"XOPTRACK"
        }
    );
    assert_eq!(
        case(&|b| set_u32(b, 8, 1)),
        TableError::UnsupportedVersion { found: 1 }
    );
    assert_eq!(
        case(&|b| set_u32(b, 12, 2)),
        TableError::UnsupportedScalar { found: 2 }
    );
    assert_eq!(
        case(&|b| set_u32(b, 16, 256)),
        TableError::BadHeader {
            field: HeaderField::HeaderLen,
            found: 256
        }
    );
    // Grasp facets without the grasp flag (the full shape's grasp flag cleared is a length
    // error first, so set the count on a table whose flag is clear: checked by the grasp test).
    // CRC: one value changed, CRC not recomputed.
    let e = case(&|b| {
        let off = section_offset(b, Section::Grid) + 8;
        b[off] ^= 0x10;
    });
    assert!(matches!(e, TableError::BadCrc { expected, found } if expected != found));
    assert_eq!(
        case(&|b| set_u32(b, 20, 0b1110 | 1 << 7)),
        TableError::UnknownFlags {
            flags: 0b1110 | 1 << 7
        }
    );
    assert_eq!(
        case(&|b| set_u32(b, 24, 0)),
        TableError::CountOutOfRange {
            count: Count::Dof,
            found: 0,
            max: 64
        }
    );
    assert_eq!(
        case(&|b| set_u32(b, 28, u32::MAX)),
        TableError::CountOutOfRange {
            count: Count::Stages,
            found: u32::MAX as u64,
            max: 1 << 20
        }
    );
    // A count that is in range but disagrees with the directory.
    assert_eq!(
        case(&|b| set_u32(b, 28, 99)),
        TableError::SectionLength {
            section: Section::Grid,
            expected: 800,
            found: 808
        }
    );
    // Directory: misaligned, overlapping, past the end.
    let dir_off = |b: &mut Vec<u8>, section: Section, v: u64| {
        let e = 128 + 16 * section as usize;
        b[e..e + 8].copy_from_slice(&v.to_le_bytes());
        fix_crc(b);
    };
    assert_eq!(
        case(&|b| dir_off(b, Section::Gains, 324)),
        TableError::SectionMisaligned {
            section: Section::Gains,
            offset: 324
        }
    );
    assert_eq!(
        case(&|b| dir_off(b, Section::Grid, 0)),
        TableError::SectionOverlap {
            section: Section::Grid
        }
    );
    assert_eq!(
        case(&|b| dir_off(b, Section::RobustSets, 1 << 40)),
        TableError::SectionOutOfBounds {
            section: Section::RobustSets
        }
    );
    assert_eq!(
        case(&|b| dir_off(b, Section::RobustSets, u64::MAX - 7)),
        TableError::SectionOutOfBounds {
            section: Section::RobustSets
        }
    );

    // Values (CRC recomputed, so only the value check can catch them).
    for (section, index) in [
        (Section::Grid, 7),
        (Section::Coefficients, 100),
        (Section::XNominal, 50),
        (Section::UNominal, 3),
        (Section::ControllableSets, 11),
        (Section::RobustSets, 0),
        (Section::Radius, 5),
        (Section::Gravity, 2),
    ] {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                case(&|b| set_f64(b, section, index, bad)),
                TableError::NonFinite { section, index },
                "{section:?}[{index}] = {bad}"
            );
        }
    }
    assert_eq!(
        case(&|b| {
            let prev = get_f64(b, Section::Grid, 40);
            set_f64(b, Section::Grid, 41, prev);
        }),
        TableError::GridNotIncreasing { index: 41 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Breakpoints, 3, -100.0)),
        TableError::BreakpointsNotIncreasing { index: 3 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Grid, 0, t.breakpoints[0] - 1e-3)),
        TableError::PathDoesNotCoverGrid { gridpoint: 0 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Grid, n, t.breakpoints[20] + 1e-3)),
        TableError::PathDoesNotCoverGrid { gridpoint: n }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::TorqueLimits, 2, 1.0)),
        TableError::BadLimit {
            section: Section::TorqueLimits,
            joint: 2
        }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::VelocityLimits, 6 + 4, -0.5)),
        TableError::BadLimit {
            section: Section::VelocityLimits,
            joint: 4
        }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Gains, 1, 0.0)),
        TableError::BadGain {
            gain: Gain::Kp,
            joint: 1
        }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Gains, 6 + 5, -1.0)),
        TableError::BadGain {
            gain: Gain::Kd,
            joint: 5
        }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Radius, 3, -1e-3)),
        TableError::NegativeRadius { row: 3 }
    );
    // The grasp section: the link (whole, < dof), the mass, a facet normal, a NaN, and the
    // facet count against the flag and the section's length.
    let facets = t.grasp.as_ref().map(|g| g.2.len()).unwrap() as u32;
    for (index, v) in [(0, 2.5), (0, 6.0), (0, -1.0), (4, 0.0)] {
        assert_eq!(
            case(&|b| set_f64(b, Section::Grasp, index, v)),
            TableError::BadGrasp { index },
            "value {index} = {v}"
        );
    }
    assert_eq!(
        case(&|b| (17..23).for_each(|k| set_f64(b, Section::Grasp, k, 0.0))),
        TableError::BadGrasp { index: 17 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Grasp, 3, f64::NAN)),
        TableError::NonFinite {
            section: Section::Grasp,
            index: 3
        }
    );
    assert_eq!(
        case(&|b| set_u32(b, 52, facets + 1)),
        TableError::SectionLength {
            section: Section::Grasp,
            expected: 8 * (17 + 7 * (facets as u64 + 1)),
            found: 8 * (17 + 7 * facets as u64)
        }
    );
    assert_eq!(
        case(&|b| set_u32(b, 52, 0)),
        TableError::CountOutOfRange {
            count: Count::GraspFacets,
            found: 0,
            max: 1 << 16
        }
    );
    let flags = u32::from_le_bytes(good[20..24].try_into().unwrap());
    assert_eq!(
        case(&|b| set_u32(b, 20, flags & !toptrack_core::table::FLAG_GRASP)),
        TableError::CountOutOfRange {
            count: Count::GraspFacets,
            found: facets as u64,
            max: 0
        }
    );
    // The coverage section: its head (payload) and a row bound.
    assert_eq!(
        case(&|b| set_f64(b, Section::Coverage, 2, -1.0)),
        TableError::NegativeCoverage { index: 2 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Coverage, 6 + 7, -1e-9)),
        TableError::NegativeCoverage { index: 13 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::Coverage, 0, f64::NAN)),
        TableError::NonFinite {
            section: Section::Coverage,
            index: 0
        }
    );
    // K empty at gridpoint 10 (lo > hi), then below zero at gridpoint 12.
    assert_eq!(
        case(&|b| {
            let hi = get_f64(b, Section::ControllableSets, 21);
            set_f64(b, Section::ControllableSets, 20, hi + 1.0);
        }),
        TableError::BadSet {
            section: Section::ControllableSets,
            index: 10
        }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::ControllableSets, 24, -1.0)),
        TableError::BadSet {
            section: Section::ControllableSets,
            index: 12
        }
    );
    // x* outside K.
    assert_eq!(
        case(&|b| set_f64(b, Section::XNominal, 30, t.k[30].hi + 1e-3)),
        TableError::NominalOutsideK { index: 30 }
    );
    // ... but within SET_TOL it is accepted.
    let mut b = good.clone();
    set_f64(&mut b, Section::XNominal, 30, t.k[30].hi + 1e-12);
    TableView::parse(&b).unwrap();
    // Robust not inside nominal.
    assert_eq!(
        case(&|b| set_f64(b, Section::RobustSets, 2 * 60 + 1, t.k[60].hi + 1e-3)),
        TableError::RobustOutsideNominal { index: 60 }
    );
    assert_eq!(
        case(&|b| set_f64(b, Section::RobustSets, 2 * 61, t.k[61].lo - 1e-3)),
        match t.k[61].lo - 1e-3 < 0.0 {
            true => TableError::BadSet {
                section: Section::RobustSets,
                index: 61
            },
            false => TableError::RobustOutsideNominal { index: 61 },
        }
    );
    // Duration.
    assert_eq!(
        case(&|b| {
            b[56..64].copy_from_slice(&(-1.0f64).to_le_bytes());
            fix_crc(b);
        }),
        TableError::BadDuration
    );

    // Every message is non-empty and says what to do.
    let e = case(&|b| set_f64(b, Section::XNominal, 30, t.k[30].hi + 1e-3));
    assert!(e.to_string().contains("x*_30"), "{e}");
    let core: toptrack_core::Error = e.into();
    assert!(core.to_string().starts_with("table: "));
}

#[test]
fn model_and_dof_checks() {
    let (t, bytes) = real_table();
    let v = TableView::parse(&bytes).unwrap();
    let mut other = t.model_hash;
    other[0] ^= 0xFF;
    let e = v.check_model_hash(&other).unwrap_err();
    assert!(matches!(e, TableError::ModelMismatch { table, given }
        if table[..] == t.model_hash[..8] && given[..] == other[..8]));
    assert!(e.to_string().contains("must not drive this robot"), "{e}");
    assert!(matches!(
        v.check_inputs_hash(&[0; 32]),
        Err(TableError::InputsMismatch { .. })
    ));
    assert_eq!(
        v.path::<7>().unwrap_err(),
        TableError::DofMismatch {
            expected: 7,
            found: 6
        }
    );
}

#[test]
fn writer_refuses_what_the_parser_refuses() {
    let (t, bytes) = real_table();
    let mut bad = t.clone();
    bad.x_nominal[5] = bad.k[5].hi + 1.0;
    let mut buf = vec![0xAAu8; bytes.len() + 16];
    assert_eq!(
        table::write(&bad.data(), &mut buf),
        Err(TableError::NominalOutsideK { index: 5 })
    );
    assert!(
        buf[..bytes.len()].iter().all(|&b| b == 0),
        "rejected output is zeroed"
    );

    let mut bad = t.clone();
    bad.grid[3] = f64::NAN;
    assert_eq!(
        table::write(&bad.data(), &mut buf),
        Err(TableError::NonFinite {
            section: Section::Grid,
            index: 3
        })
    );
    let mut bad = t.clone();
    bad.u_nominal.pop();
    assert_eq!(
        table::write(&bad.data(), &mut buf),
        Err(TableError::DataLength {
            section: Section::UNominal,
            expected: 100,
            given: 99
        })
    );
    // Counts out of range: dof 0 and past the maximum, one gridpoint (no stage), one
    // breakpoint (no path segment).
    let mut no_dof = t.clone();
    no_dof.dof = 0;
    let mut many_dof = t.clone();
    many_dof.dof = table::MAX_DOF + 1;
    let mut no_stage = t.clone();
    no_stage.grid.truncate(1);
    let mut no_segment = t.clone();
    no_segment.breakpoints.truncate(1);
    for (bad, count, found, max) in [
        (no_dof, Count::Dof, 0, table::MAX_DOF),
        (many_dof, Count::Dof, table::MAX_DOF + 1, table::MAX_DOF),
        (no_stage, Count::Stages, 0, table::MAX_STAGES),
        (no_segment, Count::Segments, 0, table::MAX_SEGMENTS),
    ] {
        assert_eq!(
            table::write(&bad.data(), &mut buf),
            Err(TableError::CountOutOfRange {
                count,
                found: found as u64,
                max: max as u64
            })
        );
    }
    let mut small = vec![0u8; bytes.len() - 1];
    assert_eq!(
        table::write(&t.data(), &mut small),
        Err(TableError::BufferTooSmall {
            needed: bytes.len(),
            len: bytes.len() - 1
        })
    );
    assert_eq!(table::encoded_len(&t.data()), Ok(bytes.len()));
    let mut exact = vec![0u8; bytes.len()];
    assert_eq!(table::write(&t.data(), &mut exact), Ok(bytes.len()));
    assert_eq!(exact, bytes, "writing is deterministic");
}

/// Horner on the file's bytes agrees with the polynomial written out; the cursor agrees with
/// the binary search; gridpoint_after agrees with a linear scan.
#[test]
fn path_and_grid_lookups() {
    let (t, bytes) = real_table();
    let v = TableView::parse(&bytes).unwrap();
    let p = v.path::<6>().unwrap();
    assert_eq!(p.s_range(), (t.breakpoints[0], t.breakpoints[20]));
    let m = 20;
    let reference = |s: f64| {
        let k = (0..m).rev().find(|&k| t.breakpoints[k] <= s).unwrap_or(0);
        let h = s - t.breakpoints[k];
        let c = |d: usize, j: usize| t.coefficients[(4 * k + d) * 6 + j];
        let mut q = [0.0; 6];
        let mut dq = [0.0; 6];
        let mut ddq = [0.0; 6];
        for j in 0..6 {
            q[j] = c(0, j) * h.powi(3) + c(1, j) * h * h + c(2, j) * h + c(3, j);
            dq[j] = 3.0 * c(0, j) * h * h + 2.0 * c(1, j) * h + c(2, j);
            ddq[j] = 6.0 * c(0, j) * h + 2.0 * c(1, j);
        }
        (q, dq, ddq)
    };
    let (s0, s1) = p.s_range();
    let mut cursor = 0;
    for i in -20..=1020 {
        let s = s0 + (s1 - s0) * i as f64 / 1000.0;
        let e = p.eval(s);
        let (q, dq, ddq) = reference(s);
        for j in 0..6 {
            let tol = 1e-9 * (1.0 + q[j].abs() + dq[j].abs() + ddq[j].abs());
            assert!((e.q[j] - q[j]).abs() < tol, "q s={s} j={j}");
            assert!((e.dq[j] - dq[j]).abs() < tol, "dq s={s} j={j}");
            assert!((e.ddq[j] - ddq[j]).abs() < tol, "ddq s={s} j={j}");
        }
        assert_eq!(p.eval_with_cursor(s, &mut cursor), e, "cursor at s={s}");
    }
    // Random jumps with a stale cursor.
    let mut rng = Rng(7);
    for _ in 0..2000 {
        let s = rng.range(s0 - 0.1, s1 + 0.1);
        assert_eq!(p.eval_with_cursor(s, &mut cursor), p.eval(s));
    }
    let mut wild = usize::MAX;
    assert_eq!(p.eval_with_cursor(s0, &mut wild), p.eval(s0));
    // Continuity at the breakpoints (the generator's coefficients are random, so only the
    // segment choice is checked: at b_k the segment k is used).
    for k in 0..m {
        assert_eq!(p.segment(t.breakpoints[k]), k);
    }
    assert_eq!(p.segment(f64::NAN), 0);

    for i in 0..2000 {
        let s = s0 - 0.1 + (s1 - s0 + 0.2) * i as f64 / 1999.0;
        let linear = t.grid.iter().position(|&g| g > s);
        assert_eq!(v.gridpoint_after(s), linear, "s = {s}");
    }
    for (i, &g) in t.grid.iter().enumerate() {
        assert_eq!(v.gridpoint_after(g), (i < 100).then_some(i + 1));
    }
    assert_eq!(v.gridpoint_after(f64::NAN), None);
    assert_eq!(v.gridpoint_after(f64::NEG_INFINITY), Some(0));
    assert_eq!(v.gridpoint_after(f64::INFINITY), None);
}

fn shape() -> impl Strategy<Value = (u64, Shape)> {
    (
        any::<u64>(),
        1usize..=8,
        1usize..=64,
        1usize..=12,
        any::<[bool; 6]>(),
    )
        .prop_map(|(seed, dof, n, m, [r, a, i, d, c, g])| {
            (
                seed,
                Shape {
                    dof,
                    n_stages: n,
                    n_segments: m,
                    robust: r,
                    acceleration: a,
                    interpolation: i,
                    duration: d,
                    coverage: c,
                    grasp: g,
                },
            )
        })
}

proptest! {
    #![proptest_config(config())]

    /// write → parse gives back every field bit-identical, for random valid tables.
    #[test]
    fn round_trip((seed, shape) in shape()) {
        let t = OwnedTable::random(&mut Rng(seed), shape);
        let bytes = t.encode();
        let v = TableView::parse(&bytes).unwrap();
        assert_same(&v, &t);
        prop_assert_eq!(v.scheme(), if shape.interpolation { Scheme::Interpolation } else { Scheme::Collocation });
        prop_assert_eq!(bytes.len() % 8, 0);
        prop_assert!(bytes.len() >= HEADER_LEN);
    }

    /// Arbitrary bytes never panic.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        if let Ok(v) = TableView::parse(&bytes) {
            exercise(&v);
        }
        let _ = TableView::file_len(&bytes);
    }

    /// Random bytes behind a valid header prefix, and a valid file with random byte edits
    /// and its CRC recomputed: deep into the directory and value checks, never a panic; when
    /// it parses, every accessor works.
    #[test]
    fn mutated_tables_never_panic(
        (seed, shape) in shape(),
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        tail in proptest::collection::vec(any::<u8>(), 0..512),
    ) {
        let t = OwnedTable::random(&mut Rng(seed), shape);
        let mut bytes = t.encode();
        for (at, v) in &edits {
            let i = at % bytes.len();
            bytes[i] = *v;
        }
        fix_crc(&mut bytes);
        if let Ok(v) = TableView::parse(&bytes) {
            exercise(&v);
        }
        let mut prefixed = bytes[..HEADER_LEN].to_vec();
        prefixed.extend_from_slice(&tail);
        let len = prefixed.len() as u64;
        prefixed[40..48].copy_from_slice(&len.to_le_bytes());
        fix_crc(&mut prefixed);
        if let Ok(v) = TableView::parse(&prefixed) {
            exercise(&v);
        }
    }
}
