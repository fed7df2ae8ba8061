//! The crate-wide error: one `Copy` enum with a variant per module error.

use core::fmt;

use crate::path::PathError;
use crate::robust::RobustError;
use crate::topp::ToppError;

/// Any error of the core, with the context its module gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// Building or evaluating a path failed.
    Path(PathError),
    /// Time-parameterization failed.
    Topp(ToppError),
    /// Robust controllable sets failed.
    Robust(RobustError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Path(e) => write!(f, "path: {e}"),
            Error::Topp(e) => write!(f, "TOPP-RA: {e}"),
            Error::Robust(e) => write!(f, "robust sets: {e}"),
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

impl From<RobustError> for Error {
    fn from(e: RobustError) -> Self {
        Error::Robust(e)
    }
}
