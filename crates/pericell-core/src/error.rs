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
    CellTooSmall {
        /// Narrowest cell width (m).
        width: f64,
        /// Longest possible bond (m).
        bond: f64,
    },
    /// A parameter is outside its admissible range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(String),
    /// The explicit integration blew up.
    #[error(
        "DEM run unstable at step {step}: {reason}; lower the time-step safety factor \
         (`[engine] timestep_safety` of a run config) or the strain increment per step"
    )]
    Unstable {
        /// Step at which it happened.
        step: u64,
        /// What went wrong.
        reason: String,
    },
    /// Relaxation did not reach the requested unbalanced-force ratio.
    #[error(
        "relaxation stopped after {steps} steps at unbalanced-force ratio {unbalanced:.3e} > \
         tolerance {tolerance:.3e}; allow more steps, raise the tolerance or use stronger damping"
    )]
    NotRelaxed {
        /// Steps run.
        steps: usize,
        /// Unbalanced-force ratio reached.
        unbalanced: f64,
        /// Tolerance asked for.
        tolerance: f64,
    },
    /// A cell too large for pericell or for this machine.
    #[error(
        "a cell of {} particles is refused: {reason}",
        if *particles < 1e9 { format!("{particles:.0}") } else { format!("{particles:.3e}") }
    )]
    TooLarge {
        /// Particles asked for.
        particles: f64,
        /// Why, with the estimate and what to do.
        reason: String,
    },
    /// A checkpoint does not fit the engine it is restored into.
    #[error("invalid checkpoint: {0}")]
    InvalidCheckpoint(String),
    /// An instruction set level this CPU cannot run.
    #[error("this CPU cannot run the `{requested}` engine passes; its best is `{best}`")]
    UnsupportedSimd {
        /// The level asked for.
        requested: &'static str,
        /// The best level the CPU has.
        best: &'static str,
    },
}
