//! The crate-wide error: one `Copy` enum with a variant per module error.

use core::fmt;

use crate::dynamics::DynamicsError;
use crate::path::PathError;
use crate::robust::RobustError;
use crate::table::TableError;
use crate::topp::ToppError;

/// Any error of the core, with the context its module gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// Building or evaluating a path failed.
    Path(PathError),
    /// Time-parameterization failed.
    Topp(ToppError),
    /// Building a robot model or evaluating its dynamics failed.
    Dynamics(DynamicsError),
    /// A table file was rejected, could not be written or does not fit this controller.
    Table(TableError),
    /// Robust controllable sets failed.
    Robust(RobustError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Path(e) => write!(f, "path: {e}"),
            Error::Topp(e) => write!(f, "TOPP-RA: {e}"),
            Error::Dynamics(e) => write!(f, "dynamics: {e}"),
            Error::Table(e) => write!(f, "table: {e}"),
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

impl From<DynamicsError> for Error {
    fn from(e: DynamicsError) -> Self {
        Error::Dynamics(e)
    }
}

impl From<TableError> for Error {
    fn from(e: TableError) -> Self {
        Error::Table(e)
    }
}

impl From<RobustError> for Error {
    fn from(e: RobustError) -> Self {
        Error::Robust(e)
    }
}
