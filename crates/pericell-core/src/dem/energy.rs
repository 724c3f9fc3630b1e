//! Energy bookkeeping.
//!
//! `input + W_ext = U + D_damage + D_plastic + D_damping + K` must hold,
//! where `input` is the energy present at the first step (initial kinetic
//! plus stored energy) and the external work is integrated with the
//! trapezoidal rule over each cell increment:
//! `W += ½ (V_n σ_n + V_{n+1} σ_{n+1}) : ΔF_n`, `ΔF_n = T_{n+1} T_n⁻¹ − I`
//! (σ is symmetric, so only `sym ΔF` works).

use serde::{Deserialize, Serialize};

/// Energies of the assembly (J).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    /// Energy present at the first step (kinetic + stored).
    pub initial: f64,
    /// Cumulative external work of the cell on the assembly.
    pub external_work: f64,
    /// Elastic energy stored in the bonds now.
    pub stored: f64,
    /// Cumulative damage dissipation.
    pub damage: f64,
    /// Cumulative plastic (slip) work.
    pub plastic: f64,
    /// Cumulative work of the damping forces.
    pub damping: f64,
    /// Kinetic energy of the fluctuation (translation + rotation).
    pub kinetic: f64,
}

impl Energies {
    /// `(initial + W − U − D − K) / max(initial + W, tiny)`.
    pub fn balance_error(&self) -> f64 {
        let input = self.initial + self.external_work;
        let out = self.stored + self.damage + self.plastic + self.damping + self.kinetic;
        (input - out) / input.abs().max(f64::MIN_POSITIVE)
    }
}
