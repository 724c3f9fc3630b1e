//! Typed errors of the core library.

use thiserror::Error;

/// Everything that can go wrong in the core library; each message says what
/// to change.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    /// The cell matrix is singular, left-handed or not finite.
    #[error("invalid cell matrix: {0}")]
    InvalidCell(String),
    /// The cell is too small for the interaction range: a particle could bond
    /// to two images of the same neighbour.
    #[error(
        "cell too small: its narrowest width is {width:.6e} m but must exceed twice the longest \
         possible bond ({bond:.6e} m); use more particles or a smaller interaction ratio"
    )]
    CellTooSmall { width: f64, bond: f64 },
    /// A parameter is outside its admissible range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(String),
}
