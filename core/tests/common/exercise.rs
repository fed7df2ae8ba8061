//! Every accessor of a parsed table, read without checking values, and the CRC fix-up that
//! lets a mutated file past the checksum: what the fuzz target runs on its inputs and what the
//! table property tests run on theirs (shared by `#[path]`).

use toptrack_core::path::Path;
use toptrack_core::table::{CRC_OFFSET, Crc32c, Section, TableView};

/// Read every accessor of `v`: the sections, the per-gridpoint values and sets (one index past
/// the end), gridpoint lookups and the path at 1, 2, 3, 6 and 7 joints at probes inside, at and
/// beyond both ends and non-finite, with a fresh and an invalid cursor. The sum of what was
/// read (so that nothing is optimized away); it must never panic.
pub fn exercise(v: &TableView<'_>) -> f64 {
    let mut acc = 0.0;
    for s in Section::ALL {
        acc += v.section(s).iter().sum::<f64>();
    }
    let n = v.n_stages();
    for i in 0..=n + 1 {
        acc +=
            v.s(i).unwrap_or(0.0) + v.x_nominal(i).unwrap_or(0.0) + v.u_nominal(i).unwrap_or(0.0);
        acc += v.k(i).map_or(0.0, |k| k.lo + k.hi) + v.robust_k(i).map_or(0.0, |k| k.lo + k.hi);
    }
    let (s0, s1) = (v.s(0).unwrap_or(0.0), v.s(n).unwrap_or(1.0));
    let probes = [
        f64::NAN,
        f64::NEG_INFINITY,
        s0 - 1.0,
        s0,
        0.3 * (s0 + s1),
        0.5 * (s0 + s1),
        s1,
        s1 + 1.0,
        f64::INFINITY,
    ];
    for s in probes {
        acc += v.gridpoint_after(s).unwrap_or(0) as f64;
    }
    let l = v.torque_limits();
    acc += l.lo.iter().sum::<f64>() + l.hi.iter().sum::<f64>();
    let l = v.velocity_limits();
    acc += l.lo.iter().sum::<f64>() + l.hi.iter().sum::<f64>();
    if let Some(l) = v.acceleration_limits() {
        acc += l.lo.iter().sum::<f64>() + l.hi.iter().sum::<f64>();
    }
    acc += v.kp().iter().sum::<f64>() + v.kd().iter().sum::<f64>() + v.radius().iter().sum::<f64>();
    acc += v.duration_s().unwrap_or(0.0) + f64::from(v.crc()) + v.flags() as f64;
    if let Some(c) = v.coverage() {
        acc += c.error_radius_rad + c.error_rate_radius_rad_s + c.payload_kg + c.base_radius;
        acc += c.operating_point.0 + c.operating_point.1;
        for k in 0..=v.dof() {
            acc += c.row(k).map_or(0.0, |r| r.iter().sum());
        }
    }
    let _ = (
        v.scheme(),
        v.has_robust_sets(),
        v.model_hash(),
        v.inputs_hash(),
        v.as_bytes(),
    );
    let _ = v.check_model_hash(&[0; 32]);
    let _ = v.check_inputs_hash(&[0; 32]);
    let _ = v.controllable_sets().iter().count() + v.robust_sets().map_or(0, |r| r.len());
    let _ = v.grid().to_array::<4>();
    macro_rules! path {
        ($($d:literal)*) => {$(
            if let Ok(p) = v.path::<$d>() {
                let (a, b) = p.s_range();
                for start in [0, usize::MAX] {
                    let mut cursor = start;
                    for s in probes.iter().copied().chain([a, b, 0.5 * (a + b)]) {
                        acc += p.eval(s).q[0] + p.eval_with_cursor(s, &mut cursor).ddq[$d - 1];
                    }
                }
            }
        )*};
    }
    path!(1 2 3 6 7);
    acc
}

/// Recompute the CRC-32C of a table file in place (the CRC field counted as zero).
pub fn fix_crc(bytes: &mut [u8]) {
    let mut c = Crc32c::new();
    c.update(&bytes[..CRC_OFFSET]);
    c.update(&[0; 4]);
    c.update(&bytes[CRC_OFFSET + 4..]);
    bytes[CRC_OFFSET..CRC_OFFSET + 4].copy_from_slice(&c.finish().to_le_bytes());
}
