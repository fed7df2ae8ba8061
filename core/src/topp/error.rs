//! Why a TOPP-RA pass failed. Each variant names the step and the gridpoint or stage.

use core::fmt;

/// Which caller-owned buffer had the wrong length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Buffer {
    /// Controllable sets `K` (N + 1 entries).
    ControllableSets,
    /// Reachable sets `L` (N + 1 entries).
    ReachableSets,
    /// Squared path velocities `x` (N + 1 entries).
    X,
    /// Path accelerations `u` (N entries).
    U,
    /// Gridpoint times `t` (N + 1 entries).
    Times,
    /// Path velocities `ṡ` at the gridpoints (N + 1 entries).
    PathVelocities,
    /// Stage midpoints or ends (N entries each).
    Midpoints,
    /// Sampled joint velocities (as many entries as the joint positions).
    JointVelocities,
    /// Sampled joint accelerations (as many entries as the joint positions).
    JointAccelerations,
}

/// Why time-parameterization failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToppError {
    /// A TOPP-RA instance needs at least two gridpoints.
    GridTooShort {
        /// How many were given.
        gridpoints: usize,
    },
    /// `s` must be finite and strictly increasing.
    GridNotIncreasing {
        /// The first gridpoint that is not after the one before.
        gridpoint: usize,
    },
    /// A constraint coefficient is NaN or infinite, or `x_max` is NaN or negative.
    NonFinite {
        /// The gridpoint.
        gridpoint: usize,
    },
    /// A stage midpoint is not strictly inside its stage, a stage end is not at the next
    /// gridpoint, or a coefficient of either is not finite (or its `x_max` is NaN or
    /// negative).
    InvalidMidpoint {
        /// The stage.
        stage: usize,
    },
    /// A row's bounds are NaN or `lo > hi`.
    InvalidBounds {
        /// The row.
        row: usize,
    },
    /// A caller-owned buffer does not have the length the instance needs.
    BufferLength {
        /// Which buffer.
        buffer: Buffer,
        /// The length needed.
        expected: usize,
        /// The length given.
        given: usize,
    },
    /// The terminal set is empty, NaN or below zero.
    InvalidTerminalSet,
    /// The start set is empty, NaN or below zero.
    InvalidStartSet,
    /// Backward pass: no `x_i` can reach `K_{i+1}` under the constraints of stage i, so `K_i`
    /// is empty (thesis Alg. 1, line 5).
    ControllableSetEmpty {
        /// The gridpoint i whose set became empty.
        gridpoint: usize,
    },
    /// The start velocity is outside `K_0`: no admissible motion from it reaches the end
    /// (thesis Alg. 1, line 6).
    StartNotControllable {
        /// The start `x_0 = ṡ_0²` (or the upper end of the start set).
        x0: f64,
        /// `K_0`, lower end.
        k0_lo: f64,
        /// `K_0`, upper end.
        k0_hi: f64,
    },
    /// Forward propagation: no admissible motion from `L_{i−1}` arrives at gridpoint i.
    ReachableSetEmpty {
        /// The gridpoint whose reachable set became empty.
        gridpoint: usize,
    },
    /// The reachable set at the last gridpoint misses the terminal set.
    TerminalNotReachable {
        /// `L_N`, lower end.
        l_lo: f64,
        /// `L_N`, upper end.
        l_hi: f64,
    },
    /// Forward pass: `x_i` left `K_i` by more than rounding (the sets were not computed for this
    /// instance, or it was changed in between).
    NotInControllableSet {
        /// The stage.
        stage: usize,
        /// The offending `x_i`.
        x: f64,
    },
    /// Nothing bounds the path velocity here (no velocity limit and no constraint involving
    /// x), so the time-optimal velocity is infinite.
    UnboundedVelocity {
        /// The gridpoint.
        gridpoint: usize,
    },
    /// `x_i = x_{i+1} = 0`: the path stops inside the stage, whose duration is infinite.
    ZeroVelocityStage {
        /// The stage.
        stage: usize,
    },
    /// A gridpoint time is not finite, negative or before the one before, or a path velocity
    /// is not finite and ≥ 0: not a profile in time from `profile::gridpoint_times`.
    InvalidTiming {
        /// The first such gridpoint.
        gridpoint: usize,
    },
    /// Refinement for limits in continuous time would grow the grid beyond the caller's
    /// buffers.
    RefinementCapacity {
        /// Gridpoints needed.
        gridpoints: usize,
        /// Gridpoints the buffers hold.
        capacity: usize,
    },
    /// Refinement for limits in continuous time did not bring every stage within its limits
    /// in the allowed rounds.
    NotRefined {
        /// The largest constraint ratio left.
        ratio: f64,
        /// Where.
        s: f64,
    },
    /// General rows ([`super::general`]): a coefficient slice does not match the grid
    /// (`m` rows per point), a limit or coefficient is not finite, or the stage rows' buffer
    /// is too short or does not match the instance.
    GeneralRows,
    /// The stage rows of the general rows ([`super::general::build_stages`]) do not fit the
    /// caller's buffer.
    StageRowCapacity {
        /// Rows needed.
        rows: usize,
        /// Rows the buffer holds.
        capacity: usize,
    },
    /// The sampling period is not positive and finite, or too small for the trajectory's
    /// duration (2⁵² samples or more).
    InvalidSamplePeriod {
        /// The period given \[s\].
        dt_s: f64,
        /// The trajectory's duration \[s\].
        duration_s: f64,
    },
}

impl fmt::Display for ToppError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ToppError::GridTooShort { gridpoints } => {
                write!(
                    f,
                    "the grid has {gridpoints} gridpoints; at least 2 are needed"
                )
            }
            ToppError::GridNotIncreasing { gridpoint } => write!(
                f,
                "gridpoint {gridpoint}: s is not finite or not greater than at the gridpoint before"
            ),
            ToppError::NonFinite { gridpoint } => write!(
                f,
                "gridpoint {gridpoint}: a constraint coefficient is not finite or x_max is negative"
            ),
            ToppError::InvalidMidpoint { stage } => write!(
                f,
                "stage {stage}: its midpoint is not strictly inside the stage or its end not at the \
                 next gridpoint, or one of their constraint coefficients is not finite or an \
                 x_max is negative"
            ),
            ToppError::InvalidBounds { row } => {
                write!(f, "constraint row {row}: bounds are NaN or lower > upper")
            }
            ToppError::BufferLength {
                buffer,
                expected,
                given,
            } => write!(
                f,
                "output buffer {buffer:?} has length {given}, needs {expected}"
            ),
            ToppError::InvalidTerminalSet => {
                write!(f, "the terminal set is empty, NaN or negative")
            }
            ToppError::InvalidStartSet => write!(f, "the start set is empty, NaN or negative"),
            ToppError::ControllableSetEmpty { gridpoint } => write!(
                f,
                "infeasible: controllable set K_{gridpoint} is empty (no admissible path \
                 velocity at gridpoint {gridpoint} reaches the end)"
            ),
            ToppError::StartNotControllable { x0, k0_lo, k0_hi } => write!(
                f,
                "infeasible: start sd_0^2 = {x0:e} is outside K_0 = [{k0_lo:e}, {k0_hi:e}] at \
                 gridpoint 0"
            ),
            ToppError::ReachableSetEmpty { gridpoint } => write!(
                f,
                "infeasible: reachable set L_{gridpoint} is empty (gridpoint {gridpoint} cannot \
                 be reached from the start)"
            ),
            ToppError::TerminalNotReachable { l_lo, l_hi } => write!(
                f,
                "infeasible: the reachable set at the last gridpoint [{l_lo:e}, {l_hi:e}] misses \
                 the terminal set"
            ),
            ToppError::NotInControllableSet { stage, x } => write!(
                f,
                "forward pass, stage {stage}: x = {x:e} is outside K_{stage} (sets stale?)"
            ),
            ToppError::UnboundedVelocity { gridpoint } => write!(
                f,
                "gridpoint {gridpoint}: nothing bounds the path velocity (add a velocity limit)"
            ),
            ToppError::ZeroVelocityStage { stage } => write!(
                f,
                "stage {stage}: path velocity is zero at both ends, the motion stops inside the \
                 path: the limits leave no speed there, or the greedy pass stalled near a \
                 zero-inertia point where it is not optimal (thesis §3.8.3; plan with more \
                 gridpoints, --limits continuous or the other --scheme)"
            ),
            ToppError::InvalidTiming { gridpoint } => write!(
                f,
                "gridpoint {gridpoint}: its time must be finite, ≥ 0 and not before the one \
                 before, its path velocity finite and ≥ 0 (compute both with \
                 topp::profile::gridpoint_times)"
            ),
            ToppError::RefinementCapacity {
                gridpoints,
                capacity,
            } => write!(
                f,
                "refining the grid for limits between gridpoints needs {gridpoints} gridpoints, \
                 the buffers hold {capacity}"
            ),
            ToppError::NotRefined { ratio, s } => write!(
                f,
                "the constraints still reach {ratio:.9} of their limits at s = {s} after \
                 refining the grid {} times",
                super::continuous::MAX_REFINEMENT_ROUNDS
            ),
            ToppError::GeneralRows => write!(
                f,
                "general constraint rows: their coefficients must be finite and given for every \
                 point of the grid (m per point), and their stage rows for every stage"
            ),
            ToppError::StageRowCapacity { rows, capacity } => write!(
                f,
                "the stage rows of the general constraint rows need {rows} rows, the buffer \
                 holds {capacity}"
            ),
            ToppError::InvalidSamplePeriod { dt_s, duration_s } => write!(
                f,
                "sampling period {dt_s:e} s: needs a positive, finite period giving fewer than \
                 2^52 samples over the duration {duration_s:e} s"
            ),
        }
    }
}

impl core::error::Error for ToppError {}
