//! Random valid tables for tests, benches, the fuzz corpus seed (shared by `#[path]`).
#![allow(dead_code)]

use toptrack_core::dynamics::{FrameRef, Vec3};
use toptrack_core::grasp::{HeldObject, WrenchFacet};
use toptrack_core::table::{Limits, TableData, TableGrasp};
use toptrack_core::topp::{Interval, Scheme};

/// xorshift64*: deterministic, no dependency.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0.max(1);
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Shape of a generated table.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    pub dof: usize,
    pub n_stages: usize,
    pub n_segments: usize,
    pub robust: bool,
    pub acceleration: bool,
    pub interpolation: bool,
    pub duration: bool,
    pub coverage: bool,
    pub grasp: bool,
}

impl Shape {
    pub fn full(dof: usize, n_stages: usize, n_segments: usize) -> Self {
        Shape {
            dof,
            n_stages,
            n_segments,
            robust: true,
            acceleration: true,
            interpolation: false,
            duration: true,
            coverage: true,
            grasp: true,
        }
    }
}

/// The owned contents of a table.
#[derive(Debug, Clone)]
pub struct OwnedTable {
    pub model_hash: [u8; 32],
    pub inputs_hash: [u8; 32],
    pub scheme: Scheme,
    pub dof: usize,
    pub grid: Vec<f64>,
    pub breakpoints: Vec<f64>,
    pub coefficients: Vec<f64>,
    pub torque: (Vec<f64>, Vec<f64>),
    pub velocity: (Vec<f64>, Vec<f64>),
    pub acceleration: Option<(Vec<f64>, Vec<f64>)>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub radius: Vec<f64>,
    pub x_nominal: Vec<f64>,
    pub u_nominal: Vec<f64>,
    pub k: Vec<Interval>,
    pub robust_k: Option<Vec<Interval>>,
    pub duration_s: Option<f64>,
    pub gravity: [f64; 3],
    /// The coverage section: its 6 scalars, then 3 bounds per joint.
    pub coverage: Option<([f64; 6], Vec<f64>)>,
    /// The grasp section.
    pub grasp: Option<(FrameRef, HeldObject, Vec<WrenchFacet>)>,
}

fn limits(rng: &mut Rng, dof: usize, scale: f64) -> (Vec<f64>, Vec<f64>) {
    let lo = (0..dof).map(|_| -rng.range(0.1, scale)).collect();
    let hi = (0..dof).map(|_| rng.range(0.1, scale)).collect();
    (lo, hi)
}

impl OwnedTable {
    pub fn random(rng: &mut Rng, shape: Shape) -> Self {
        let Shape {
            dof,
            n_stages: n,
            n_segments: m,
            ..
        } = shape;
        let mut hash = || {
            let mut h = [0u8; 32];
            for b in &mut h {
                *b = rng.next_u64() as u8;
            }
            h
        };
        let model_hash = hash();
        let inputs_hash = hash();
        let mut breakpoints = vec![rng.range(-1.0, 1.0)];
        for _ in 0..m {
            let last = *breakpoints.last().unwrap();
            breakpoints.push(last + rng.range(0.05, 1.0));
        }
        let (b0, bm) = (breakpoints[0], breakpoints[m]);
        let mut grid: Vec<f64> = (0..=n)
            .map(|i| b0 + (bm - b0) * i as f64 / n as f64)
            .collect();
        grid[n] = bm;
        let coefficients = (0..m * 4 * dof).map(|_| rng.range(-5.0, 5.0)).collect();
        let torque = limits(rng, dof, 300.0);
        let velocity = limits(rng, dof, 5.0);
        let acceleration = shape.acceleration.then(|| limits(rng, dof, 50.0));
        let kp = (0..dof).map(|_| rng.range(1.0, 1000.0)).collect();
        let kd = (0..dof).map(|_| rng.range(1.0, 100.0)).collect();
        let radius = (0..dof).map(|_| rng.range(0.0, 1.0)).collect();
        let mut k = Vec::with_capacity(n + 1);
        let mut x = Vec::with_capacity(n + 1);
        let mut robust = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let (lo, hi) = if i == 0 || i == n {
                (0.0, rng.range(0.0, 1e-8))
            } else {
                let lo = rng.range(0.0, 1.0) * rng.unit();
                (lo, lo + rng.range(0.0, 10.0))
            };
            k.push(Interval::new(lo, hi));
            x.push(lo + (hi - lo) * rng.unit());
            let (t1, t2) = (rng.unit(), rng.unit());
            let (t1, t2) = (t1.min(t2), t1.max(t2));
            robust.push(Interval::new(lo + (hi - lo) * t1, lo + (hi - lo) * t2));
        }
        let u_nominal = (0..n).map(|_| rng.range(-20.0, 20.0)).collect();
        OwnedTable {
            model_hash,
            inputs_hash,
            scheme: if shape.interpolation {
                Scheme::Interpolation
            } else {
                Scheme::Collocation
            },
            dof,
            grid,
            breakpoints,
            coefficients,
            torque,
            velocity,
            acceleration,
            kp,
            kd,
            radius,
            x_nominal: x,
            u_nominal,
            k,
            robust_k: shape.robust.then_some(robust),
            duration_s: shape.duration.then(|| rng.range(0.1, 10.0)),
            gravity: [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                -rng.range(0.0, 10.0),
            ],
            coverage: shape.coverage.then(|| {
                let head = core::array::from_fn(|_| rng.range(0.0, 2.0));
                (head, (0..3 * dof).map(|_| rng.range(0.0, 50.0)).collect())
            }),
            grasp: shape.grasp.then(|| {
                let frame = FrameRef {
                    link: (rng.next_u64() % dof as u64) as usize,
                    offset: Vec3(core::array::from_fn(|_| rng.range(-0.2, 0.2))),
                };
                let object = HeldObject {
                    mass: rng.range(0.01, 5.0),
                    com_in_cup: core::array::from_fn(|_| rng.range(-0.05, 0.05)),
                    inertia: core::array::from_fn(|_| {
                        core::array::from_fn(|_| rng.range(0.0, 1e-2))
                    }),
                };
                let n = 1 + (rng.next_u64() % 40) as usize;
                let facets = (0..n)
                    .map(|_| WrenchFacet {
                        normal: core::array::from_fn(|_| rng.range(-1.0, 1.0)),
                        offset: rng.range(-5.0, 50.0),
                    })
                    .collect();
                (frame, object, facets)
            }),
        }
    }

    pub fn data(&self) -> TableData<'_> {
        TableData {
            model_hash: self.model_hash,
            inputs_hash: self.inputs_hash,
            scheme: self.scheme,
            dof: self.dof,
            grid: &self.grid,
            breakpoints: &self.breakpoints,
            coefficients: &self.coefficients,
            torque_limits: Limits {
                lo: &self.torque.0,
                hi: &self.torque.1,
            },
            velocity_limits: Limits {
                lo: &self.velocity.0,
                hi: &self.velocity.1,
            },
            acceleration_limits: self.acceleration.as_ref().map(|(lo, hi)| Limits { lo, hi }),
            kp: &self.kp,
            kd: &self.kd,
            radius: &self.radius,
            x_nominal: &self.x_nominal,
            u_nominal: &self.u_nominal,
            k: &self.k,
            robust_k: self.robust_k.as_deref(),
            duration_s: self.duration_s,
            gravity: self.gravity,
            coverage: self
                .coverage
                .as_ref()
                .map(|(h, rows)| toptrack_core::table::Coverage {
                    error_radius_rad: h[0],
                    error_rate_radius_rad_s: h[1],
                    payload_kg: h[2],
                    base_radius: h[3],
                    operating_point: (h[4], h[5]),
                    row_bounds: rows,
                }),
            grasp: self
                .grasp
                .as_ref()
                .map(|(frame, object, facets)| TableGrasp {
                    frame: *frame,
                    object,
                    facets,
                }),
        }
    }

    /// Encode (panics if the writer refuses: generated tables are valid).
    pub fn encode(&self) -> Vec<u8> {
        let data = self.data();
        let len = toptrack_core::table::encoded_len(&data).expect("encoded_len");
        let mut buf = vec![0u8; len];
        let written = toptrack_core::table::write(&data, &mut buf).expect("write");
        assert_eq!(written, len);
        buf
    }
}
