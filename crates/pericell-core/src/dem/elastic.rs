//! Elastic stiffness by quasi-static DEM (paper §3.2 route) and the affine
//! bound from the bond list, `D = (1/V) Σ A l (E_b N⊗N + G_b TᵀT)`.
//!
//! For each Voigt column `c`, from the undeformed state, a strain of
//! magnitude `ε` in component `c` (engineering shear for `c ≥ 3`) is
//! ramped over `ramp_steps` steps, the assembly relaxed until the
//! unbalanced-force ratio is below `tolerance`, and the column is
//! `σ / ε`.

use super::{engine::Engine, params::DemParams};
use crate::{
    law::ElasticLaw,
    tensor::{stress_to_voigt, voigt_to_strain},
    BondNetwork, CoreError, Mat3, Packing,
};
use serde::{Deserialize, Serialize};

/// Parameters of [`dynamic_stiffness`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StiffnessParams {
    /// Engine parameters (λ = 0.8 by default).
    pub dem: DemParams,
    /// Applied strain magnitude. Default 10⁻⁶.
    pub strain: f64,
    /// Steps of the strain ramp. Default 300.
    pub ramp_steps: usize,
    /// Unbalanced-force ratio that ends the relaxation. Default 10⁻⁶.
    pub tolerance: f64,
    /// Step limit of each relaxation. Default 200 000.
    pub max_relax_steps: usize,
}

impl Default for StiffnessParams {
    fn default() -> Self {
        Self {
            dem: DemParams::default(),
            strain: 1e-6,
            ramp_steps: 300,
            tolerance: 1e-6,
            max_relax_steps: 200_000,
        }
    }
}

/// 6×6 elastic stiffness (Voigt, engineering shear) by quasi-static DEM
/// with elastic bonds `(E_b, G_b)`.
pub fn dynamic_stiffness(
    packing: &Packing,
    network: &BondNetwork,
    e_b: f64,
    g_b: f64,
    params: &StiffnessParams,
) -> Result<[[f64; 6]; 6], CoreError> {
    if !(params.strain.is_finite() && params.strain > 0.0 && params.strain < 1e-2) {
        return Err(CoreError::InvalidParameter {
            name: "strain",
            value: params.strain,
            reason: "the probing strain must be in (0, 10⁻²)",
        });
    }
    let law = ElasticLaw {
        young: e_b,
        shear: g_b,
    };
    let base = Engine::new(packing, network, law, params.dem)?;
    let ramp = params.ramp_steps.max(1);
    let mut d = [[0.0; 6]; 6];
    for c in 0..6 {
        let mut e = base.clone();
        let mut v = [0.0; 6];
        v[c] = params.strain / ramp as f64;
        let inc: Mat3 = voigt_to_strain(&v);
        e.apply_strain(&inc, ramp)?;
        let (r, _) = e.relax(params.tolerance, params.max_relax_steps)?;
        let eps = e.strain_voigt()[c];
        let sig = stress_to_voigt(&r.stress);
        for (row, s) in sig.iter().enumerate() {
            d[row][c] = s / eps;
        }
    }
    Ok(d)
}

/// Affine (Voigt upper bound) stiffness of the bond list,
/// `D = (1/V) Σ A l (E_b N⊗N + G_b TᵀT)`, in Voigt form, with each bond's
/// current branch in `packing` (so it also holds for a rotated packing).
pub fn affine_stiffness(
    packing: &Packing,
    network: &BondNetwork,
    e_b: f64,
    g_b: f64,
) -> [[f64; 6]; 6] {
    let v = packing.cell().volume();
    let mut d = [[0.0; 6]; 6];
    let pairs = crate::tensor::VOIGT_PAIRS;
    let x = packing.positions();
    for b in &network.bonds {
        // The branch from this packing's positions, not the network's stored
        // normal: a network built before a rigid rotation keeps its shifts
        // but not its directions.
        let branch = packing
            .cell()
            .branch(&x[b.i as usize], &x[b.j as usize], b.shift);
        let l = branch.norm();
        let n = branch / l;
        let w = b.area * l / v;
        // σ_ij = w Σ_kl [E n_i n_j n_k n_l + G sym_ij( (δ_ik − n_i n_k) n_l n_j ... )] ε_kl
        for (a, &(i, j)) in pairs.iter().enumerate() {
            for (c, &(k, l)) in pairs.iter().enumerate() {
                // Strain unit tensor for Voigt column c (engineering shear).
                let mut val = 0.0;
                let comps: &[(usize, usize, f64)] = if k == l {
                    &[(k, l, 1.0)]
                } else {
                    &[(k, l, 0.5), (l, k, 0.5)]
                };
                for &(p, q, s) in comps {
                    val += s * tangent_term(&n, i, j, p, q, e_b, g_b);
                }
                d[a][c] += w * val;
            }
        }
    }
    d
}

/// `∂σ_ij/∂ε_pq` of one bond (per unit `A l / V`), for the affine strain:
/// `ε_N = n·ε·n`, `ε_T = (I − nn) ε n`, `σ = E ε_N nn + G sym(ε_T ⊗ n)`.
fn tangent_term(n: &crate::Vec3, i: usize, j: usize, p: usize, q: usize, e: f64, g: f64) -> f64 {
    let delta = |a: usize, b: usize| if a == b { 1.0 } else { 0.0 };
    let normal = e * n[i] * n[j] * n[p] * n[q];
    // ε_T,a = (δ_ap − n_a n_p) n_q ; σ_ij = G ½(ε_T,i n_j + ε_T,j n_i)
    let et = |a: usize| (delta(a, p) - n[a] * n[p]) * n[q];
    normal + g * 0.5 * (et(i) * n[j] + et(j) * n[i])
}
