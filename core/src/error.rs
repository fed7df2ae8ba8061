//! The crate-wide error: one `Copy` enum with a variant per module error.

use core::fmt;

use crate::dynamics::DynamicsError;
use crate::path::PathError;
use crate::topp::ToppError;
use crate::tracking::TrackingError;

/// Any error of the core, with the context its module gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// Building or evaluating a path failed.
    Path(PathError),
    /// Time-parameterization failed.
    Topp(ToppError),
    /// Building a robot model or evaluating its dynamics failed.
    Dynamics(DynamicsError),
    /// Setting up a tracking controller failed.
    Tracking(TrackingError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Path(e) => write!(f, "path: {e}"),
            Error::Topp(e) => write!(f, "TOPP-RA: {e}"),
            Error::Dynamics(e) => write!(f, "dynamics: {e}"),
            Error::Tracking(e) => write!(f, "tracking: {e}"),
        }
    }
}

impl core::error::Error for Error {}

impl From<PathError> for Error {
    fn from(e: PathError) -> Self {
        Error::Path(e)
    }
}

impl From<ToppError> for Error {
    fn from(e: ToppError) -> Self {
        Error::Topp(e)
    }
}

impl From<DynamicsError> for Error {
    fn from(e: DynamicsError) -> Self {
        Error::Dynamics(e)
    }
}

impl From<TrackingError> for Error {
    fn from(e: TrackingError) -> Self {
        Error::Tracking(e)
    }
}
