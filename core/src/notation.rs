//! Glossary of the symbols used across the crate (documentation only).
//!
//! | symbol | identifier | meaning | unit | source |
//! |---|---|---|---|---|
//! | s | `s` | path parameter, `s ∈ [0, 1]` for the shipped paths | – | thesis §3.2 |
//! | ṡ | `sd` | path velocity | 1/s | thesis §3.2 |
//! | s̈, u | `u` | path acceleration, constant on a stage | 1/s² | thesis Eq. (3.4) |
//! | ṡ², x | `x` | squared path velocity at a gridpoint | 1/s² | thesis Eq. (3.4) |
//! | y | `y` | squared path velocity at the next gridpoint, `y = x + 2Δu` | 1/s² | thesis Eq. (3.7) |
//! | N | `n_stages` | number of stages; gridpoints are `s_0 < … < s_N` | – | thesis §3.2.2 |
//! | Δ_i | `delta` | stage length `s_{i+1} − s_i` | – | thesis §3.2.2 |
//! | p(s), p'(s), p''(s) | `q`, `dq`, `ddq` of [`crate::path::PathPoint`] | path and its derivatives in s | rad, rad, rad | thesis §3.2 |
//! | a, b, c | `a`, `b`, `c` | canonical constraint `a u + b x + c` (per row) | limit unit | thesis Eq. (3.3) |
//! | K_i | `k` | controllable set of x at gridpoint i | 1/s² | thesis Def. 3, Alg. 1 |
//! | L_i | `l` | reachable set of x at gridpoint i | 1/s² | thesis §3.6.1 |
//! | 𝒪_i | – | admissible (u, x) at stage i | – | thesis Eq. (3.6) |
//! | M(q) | `M` | joint-space mass matrix | kg·m² | thesis Eq. (3.5) |
//! | C(q, q̇)q̇ | `c_qd` | Coriolis and centrifugal torques | N·m | thesis Eq. (3.5) |
//! | g(q) | `g` | gravity torques | N·m | thesis Eq. (3.5) |
//! | τ | `tau` | joint torques | N·m | thesis Eq. (3.5) |
//! | q, q̇, q̈ | `q`, `qd`, `qdd` | joint positions, velocities, accelerations | rad (m), rad/s, rad/s² | thesis Eq. (3.4) |
//! | n(q, q̇) | `nle` | nonlinear effects `C(q, q̇)q̇ + g(q)` | N·m | RBDA §5.1 |
//! | ⁱX_{i−1} | `x[i]` | Plücker transform parent link → link i, `(E, r)` | – | RBDA Eq. (2.24), Table 2.8 |
//! | v, a, f | `v`, `a`, `f` | spatial velocity, acceleration, force of a link | – | RBDA Table 5.1 |
//! | S_i | `motion_subspace()` | joint motion subspace | – | RBDA Table 4.1 |
//! | I, Iᶜ | `inertia`, `composite` | spatial (composite) rigid-body inertia `(m, h, Ī)` | kg, kg·m, kg·m² | RBDA Table 2.8, Table 6.2 |
