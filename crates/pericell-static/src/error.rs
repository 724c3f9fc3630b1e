//! Typed errors of the static solver. Each message says what went wrong and
//! what to change.

use pericell_core::CoreError;
use thiserror::Error;

/// Everything that can go wrong while building or solving the static system.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StaticError {
    /// A bond names a particle the packing does not have.
    #[error(
        "bond {bond} refers to particle {particle} but the packing has {particles} particles; \
         build the bond network from this packing"
    )]
    BondOutOfRange {
        /// Index of the bond.
        bond: usize,
        /// Index of the particle.
        particle: u32,
        /// Particles of the packing.
        particles: usize,
    },
    /// A bond has zero (or non-finite) length or cross-section.
    #[error(
        "bond {bond} is degenerate (length {length:.3e} m, area {area:.3e} m²); \
         bonds need distinct centres and a positive cross-section"
    )]
    DegenerateBond {
        /// Index of the bond.
        bond: usize,
        /// Bond length (m).
        length: f64,
        /// Cross-section (m²).
        area: f64,
    },
    /// Bond moduli outside their admissible range.
    #[error(
        "invalid bond moduli E_b = {young:e} Pa, G_b = {shear:e} Pa: E_b must be positive and \
         finite, G_b finite and ≥ 0"
    )]
    InvalidModuli {
        /// E (Pa).
        young: f64,
        /// G (Pa).
        shear: f64,
    },
    /// Every particle was removed as a mechanism.
    #[error(
        "no load-bearing structure: all {particles} particles are mechanisms (too few or \
         degenerate bonds); use a larger interaction ratio or a denser packing"
    )]
    NoStructure {
        /// Particles of the packing.
        particles: usize,
    },
    /// The factorization met a zero pivot: a mechanism spanning several
    /// particles that the per-particle checks cannot see (rows that slide,
    /// particles that spin like meshing gears, ...).
    #[error(
        "the bond network is not rigid: the stiffness matrix is singular at particle {particle} \
         (a collective mechanism, e.g. rows that slide or particles that spin like gears). The \
         macroscopic stiffness is still defined, since no macroscopic strain loads such a mode, \
         and `SolverKind::Iterative` computes it; to remove the mechanism use a larger \
         interaction ratio (or G_b > 0 if G_b = 0)"
    )]
    CollectiveMechanism {
        /// Index of the particle.
        particle: u32,
    },
    /// The linear system was solved but its residual is too large to trust.
    #[error(
        "static solution rejected: relative residual {residual:.3e} exceeds {tolerance:.1e} \
         (the system is nearly singular: a mechanism or extreme stiffness contrast); check the \
         removed particles and the ratio G_b/E_b"
    )]
    Inaccurate {
        /// Relative residual reached.
        residual: f64,
        /// Tolerance asked for.
        tolerance: f64,
    },
    /// The conjugate-gradient solver stopped before reaching its tolerance.
    #[error(
        "conjugate gradients did not converge in {iterations} iterations (relative residual \
         {residual:.3e} > {tolerance:.1e}); raise `max_iterations` or use `SolverKind::Direct`"
    )]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
        /// Tolerance asked for.
        tolerance: f64,
    },
    /// The sparse factorization failed for a reason other than a zero pivot.
    #[error("sparse factorization failed: {0}")]
    Factorization(String),
    /// A 6×6 stiffness could not be inverted.
    #[error("the macroscopic stiffness is singular; no compliance exists")]
    SingularStiffness,
    /// An invalid input of the core library.
    #[error(transparent)]
    Core(#[from] CoreError),
}
