//! Static linear periodic solver (paper §3.1) and analytical estimates
//! (§4.1) of pericell.
//!
//! - [`analytical`]: the affine (Voigt upper bound) stiffness of a bond list
//!   and its isotropic closed form.
//! - [`constants`]: elastic constants of a 6×6 stiffness (nearest isotropic
//!   tensor, anisotropy, directional Young's modulus, Mandel form, rotation).
//! - [`solver`]: the static periodic solver: mechanisms removed, sparse
//!   assembly, one factorization (or conjugate gradients) and a 6-column
//!   solve give the macroscopic stiffness as a Schur complement.
//! - [`kinematics`]: the bond element for the mid-branch and the YADE bond
//!   kinematics ([`BondKinematics`], chosen by
//!   [`SolverOptions::kinematics`]); YADE's bond gives a non-symmetric
//!   system, solved by GMRES preconditioned by its energy-consistent
//!   companion.
//! - [`inverse`]: bond moduli `E_b`, `G_b` from target `E`, `ν`.
//!
//! Conventions: SI units, tension positive, Voigt order
//! `xx, yy, zz, yz, zx, xy`, strain vectors with engineering shears, a 6×6
//! stiffness maps Voigt strain to Voigt stress.

#![warn(missing_docs)]

pub mod analytical;
mod assembly;
pub mod constants;
mod direct;
pub mod error;
mod gmres;
pub mod inverse;
mod iterative;
pub mod kinematics;
pub mod mechanisms;
mod nodes;
pub mod solver;

pub use analytical::{
    affine_stiffness, affine_stiffness_for, isotropic_estimate, isotropic_estimate_scaled,
    mean_shear_scale, IsotropicEstimate,
};
pub use constants::{ElasticSummary, IsotropicConstants, Voigt6};
pub use error::StaticError;
pub use inverse::{calibrate, poisson_range, Calibration, CalibrationOptions, InverseError};
pub use pericell_core::BondKinematics;

pub use solver::{
    Field, Solution, SolverKind, SolverOptions, StaticSolver, StaticStiffness, SystemInfo, Timings,
};
