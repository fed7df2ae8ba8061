//! TOPP-RA (thesis Chapter 3).

use core::fmt;

/// Why time-parameterization failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToppError {
    /// Placeholder.
    Placeholder,
}

impl fmt::Display for ToppError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self:?}")
    }
}

impl core::error::Error for ToppError {}
