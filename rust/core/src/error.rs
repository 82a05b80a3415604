//! The one error type of the core. The binding crate maps it to Python exceptions in one place.

use thiserror::Error;

/// Everything that can go wrong in the core.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// An argument is out of its domain (NaN, negative size, k < 1, ...). The message names it.
    /// Degenerate but valid input (no overlap, collinear points) is not an error: each
    /// algorithm documents the result it gives then.
    #[error("{0}")]
    InvalidInput(String),
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidInput`] with a formatted message.
#[macro_export]
macro_rules! invalid {
    ($($arg:tt)*) => { $crate::Error::InvalidInput(format!($($arg)*)) };
}
