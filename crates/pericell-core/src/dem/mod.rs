//! Quasi-static explicit DEM engine for bonded sphere models in a periodic
//! cell (paper §3.2).
//!
//! One step `n → n+1` (leapfrog; velocities live at half steps):
//! 1. **kinematics** (parallel over bonds): branch `l = H_n (s_j + k − s_i)`,
//!    `ε_N = (|l| − l0)/l0`, shear carried with the bond frame and
//!    incremented by the tangential relative displacement of the contact
//!    point; the law gives `σ_N, σ_T`; bond force `f = A (σ_N n + σ_T)`
//!    (on `i`: `+f`, on `j`: `−f`), torque `(l/2) × f` on both.
//! 2. **integrate** (parallel over particles): gather forces in a fixed
//!    order, Cundall damping on the fluctuation, `v += F dt/m`,
//!    `s += H⁻¹ v dt`.
//! 3. **cell motion**: `T ← T + ΔE U` (polar `T = U S`), so the cell
//!    deforms but never spins; the affine motion is exact because positions
//!    are fractional (`x = H s`, `H = T H_ref`).
//! 4. **energy**: external work, stored and dissipated energies, kinetic
//!    energy and their balance.
//!
//! All global sums use fixed chunks summed in order, and per-particle
//! gathers use a fixed bond order, so results are bitwise identical for
//! any thread count.

mod bond;
pub mod cell_motion;
pub mod checkpoint;
pub mod elastic;
pub mod energy;
pub mod engine;
pub mod integrate;
pub mod kinematics;
pub(crate) mod lanes;
pub(crate) mod order;
pub mod params;
pub mod simd;
pub mod state;
mod sweep;
pub mod timestep;
pub mod traffic;
mod yade;

#[cfg(test)]
mod tests;

pub use cell_motion::{polar_decomposition, CellMotion};
pub use checkpoint::Checkpoint;
pub use elastic::{affine_stiffness, dynamic_stiffness, StiffnessParams};
pub use energy::Energies;
pub use engine::{on_pool, BondCounts, Engine, StepReport};
pub use params::{DampingSign, DemParams, TimestepRule};
pub use simd::{set_simd, simd, SimdLevel};
pub use traffic::Traffic;

/// Fixed chunk length of every parallel pass; it, not the thread count,
/// fixes the summation order.
pub(crate) const CHUNK: usize = 1024;
