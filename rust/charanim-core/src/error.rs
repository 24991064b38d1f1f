//! The one error type of the core crate. Every fallible public function returns
//! [`Result`]; the binding crate maps each variant onto one Python exception.

use thiserror::Error;

/// Everything that can go wrong inside the core, each with a message naming the input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    /// The caller passed data of the wrong shape, out-of-range indices, NaNs, ...
    #[error("{0}")]
    InvalidInput(String),
    /// Geometry the algorithm cannot work with (self-intersecting outline, zero-area triangle).
    #[error("{0}")]
    Geometry(String),
    /// A numerical step failed (factorisation not positive definite, unconstrained component).
    #[error("{0}")]
    Numerical(String),
}

/// Shorthand used across the crate.
pub type Result<T> = std::result::Result<T, CoreError>;
