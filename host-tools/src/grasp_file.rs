//! Grasp files (`host-tools/grasps/*.toml`): a suction cup and the object it holds, every value
//! range-checked (the range in the message), and the two computations that need only the file:
//! the candidate vertices of the cup's wrench polytope and the wrench an object's motion asks
//! of the cup (thesis Ch. 4 §4.2.3, Eq. 4.9). The polytopes themselves, the rows along a path
//! and the command are in [`crate::grasp`]; this module is what the fuzz target parses.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use serde::Deserialize;

use toptrack_core::grasp::cross;

use crate::input::{BadInputExt, InputKind, read_text};

/// A 6-D wrench `(τ_x, τ_y, τ_z, f_x, f_y, f_z)` \[N·m, N\] in the cup frame.
pub use toptrack_core::grasp::Wrench;

/// A grasp file as written.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct GraspToml {
    cup: CupToml,
    object: ObjectToml,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct CupToml {
    link: Option<String>,
    offset_m: [f64; 3],
    radius_m: f64,
    contact_points: usize,
    friction: f64,
    suction_force_n: f64,
    max_normal_force_n: f64,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct ObjectToml {
    mass_kg: f64,
    com_in_cup_m: [f64; 3],
    inertia_kgm2: Vec<f64>,
}

/// The suction cup: where it sits and what its contact can do.
#[derive(Debug, Clone, PartialEq)]
pub struct Cup {
    /// The URDF link it is fixed to (`None`: the last).
    pub link: Option<String>,
    /// The cup frame's origin in that link's frame \[m\] (axes the link's).
    pub offset: [f64; 3],
    /// Radius of the contact circle \[m\].
    pub radius: f64,
    /// Contact points on it.
    pub contact_points: usize,
    /// Friction coefficient μ.
    pub friction: f64,
    /// Suction force `f_0 = PA` \[N\].
    pub suction_force: f64,
    /// Largest normal force per contact point \[N\].
    pub max_normal_force: f64,
}

/// The object held: its mass, centre of mass (its body frame {b}, axes of {c}) and inertia;
/// its required wrench (thesis Eq. 4.9) is the core's.
pub use toptrack_core::grasp::HeldObject as Object;

/// A grasp: a cup and the object it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// The cup.
    pub cup: Cup,
    /// The object.
    pub object: Object,
}

/// Ranges of the grasp file's values (checked, named in the messages).
const RADIUS_RANGE: (f64, f64) = (1e-4, 0.5);
const CONTACT_POINTS_RANGE: (usize, usize) = (3, 8);
const FRICTION_RANGE: (f64, f64) = (1e-3, 2.0);
const FORCE_RANGE: (f64, f64) = (1e-3, 1e5);
const MASS_RANGE: (f64, f64) = (1e-4, 100.0);
const LENGTH_LIMIT: f64 = 2.0;

impl Grasp {
    /// Read, parse and check a grasp file; errors are bad input naming the file and the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path, InputKind::GraspFile)?;
        Self::parse(&text)
            .with_context(|| format!("grasp file {}", path.display()))
            .bad_input()
    }

    /// Parse and check grasp-file text.
    pub fn parse(text: &str) -> Result<Self> {
        let g: GraspToml = toml::from_str(text)?;
        let c = &g.cup;
        in_range("cup.radius_m", c.radius_m, RADIUS_RANGE, " m")?;
        ensure!(
            (CONTACT_POINTS_RANGE.0..=CONTACT_POINTS_RANGE.1).contains(&c.contact_points),
            "cup.contact_points = {} is outside [{}, {}] (the exact hull has 5^n candidate \
             vertices)",
            c.contact_points,
            CONTACT_POINTS_RANGE.0,
            CONTACT_POINTS_RANGE.1
        );
        in_range("cup.friction", c.friction, FRICTION_RANGE, "")?;
        in_range("cup.suction_force_n", c.suction_force_n, FORCE_RANGE, " N")?;
        in_range(
            "cup.max_normal_force_n",
            c.max_normal_force_n,
            FORCE_RANGE,
            " N",
        )?;
        let o = &g.object;
        in_range("object.mass_kg", o.mass_kg, MASS_RANGE, " kg")?;
        for (what, v) in [
            ("cup.offset_m", c.offset_m),
            ("object.com_in_cup_m", o.com_in_cup_m),
        ] {
            for (k, x) in v.iter().enumerate() {
                in_range(
                    &format!("{what}[{k}]"),
                    *x,
                    (-LENGTH_LIMIT, LENGTH_LIMIT),
                    " m",
                )?;
            }
        }
        let i = &o.inertia_kgm2;
        let inertia = match i.len() {
            3 => [[i[0], 0.0, 0.0], [0.0, i[1], 0.0], [0.0, 0.0, i[2]]],
            9 => [[i[0], i[1], i[2]], [i[3], i[4], i[5]], [i[6], i[7], i[8]]],
            n => {
                bail!("object.inertia_kgm2 has {n} values: give 3 (the diagonal) or 9 (row-major)");
            }
        };
        check_inertia(&inertia)?;
        Ok(Grasp {
            cup: Cup {
                link: c.link.clone(),
                offset: c.offset_m,
                radius: c.radius_m,
                contact_points: c.contact_points,
                friction: c.friction,
                suction_force: c.suction_force_n,
                max_normal_force: c.max_normal_force_n,
            },
            object: Object {
                mass: o.mass_kg,
                com_in_cup: o.com_in_cup_m,
                inertia,
            },
        })
    }

    /// The candidate vertices of `W_c`: every sum of one force-pyramid vertex per contact
    /// point, plus the suction (module docs), `5ⁿ` wrenches.
    pub fn wrench_candidates(&self) -> Vec<Wrench> {
        let c = &self.cup;
        let (mu_f, f) = (c.friction * c.max_normal_force, c.max_normal_force);
        let pyramid = [
            [0.0, 0.0, 0.0],
            [mu_f, 0.0, f],
            [-mu_f, 0.0, f],
            [0.0, mu_f, f],
            [0.0, -mu_f, f],
        ];
        let contact: Vec<[Wrench; 5]> = (0..c.contact_points)
            .map(|k| {
                let th = std::f64::consts::TAU * k as f64 / c.contact_points as f64;
                let p = [c.radius * th.cos(), c.radius * th.sin(), 0.0];
                pyramid.map(|f| point_force_wrench(p, f))
            })
            .collect();
        let mut out = vec![[0.0, 0.0, 0.0, 0.0, 0.0, -c.suction_force]];
        for vertices in &contact {
            out = out
                .iter()
                .flat_map(|w| vertices.iter().map(move |v| add(w, v)))
                .collect();
        }
        out
    }
}

/// `what = value` in `[lo, hi]` (finite), or an error naming both.
fn in_range(what: &str, value: f64, (lo, hi): (f64, f64), unit: &str) -> Result<()> {
    let num = crate::input::num;
    ensure!(
        value.is_finite() && (lo..=hi).contains(&value),
        "{what} = {} is outside [{}, {}]{unit}",
        num(value),
        num(lo),
        num(hi)
    );
    Ok(())
}

/// Symmetric, positive definite (checked by Sylvester's criterion) and meeting the triangle
/// inequality of principal moments.
fn check_inertia(i: &[[f64; 3]; 3]) -> Result<()> {
    ensure!(
        i.iter().flatten().all(|v| v.is_finite() && v.abs() <= 1e3),
        "object.inertia_kgm2: every value must be finite and at most 1000 kg·m² in magnitude"
    );
    let sym =
        (0..3).all(|r| (0..3).all(|c| (i[r][c] - i[c][r]).abs() <= 1e-12 * (1.0 + i[r][c].abs())));
    ensure!(sym, "object.inertia_kgm2 is not symmetric");
    let m2 = i[0][0] * i[1][1] - i[0][1] * i[1][0];
    let det = i[0][0] * (i[1][1] * i[2][2] - i[1][2] * i[2][1])
        - i[0][1] * (i[1][0] * i[2][2] - i[1][2] * i[2][0])
        + i[0][2] * (i[1][0] * i[2][1] - i[1][1] * i[2][0]);
    ensure!(
        i[0][0] > 0.0 && m2 > 0.0 && det > 0.0,
        "object.inertia_kgm2 is not positive definite (a rigid body's inertia is)"
    );
    let d = [i[0][0], i[1][1], i[2][2]];
    ensure!(
        d[0] <= d[1] + d[2] && d[1] <= d[0] + d[2] && d[2] <= d[0] + d[1],
        "object.inertia_kgm2: each diagonal moment must be at most the sum of the other two \
         (a rigid body's are)"
    );
    Ok(())
}

fn point_force_wrench(p: [f64; 3], f: [f64; 3]) -> Wrench {
    let t = cross(p, f);
    [t[0], t[1], t[2], f[0], f[1], f[2]]
}

fn add(a: &Wrench, b: &Wrench) -> Wrench {
    core::array::from_fn(|k| a[k] + b[k])
}

/// The shipped grasp of the thesis experiment.
pub const THESIS_NOTEBOOK_TOML: &str = include_str!("../grasps/thesis_notebook.toml");
