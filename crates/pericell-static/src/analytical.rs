//! The affine (kinematic, Voigt upper bound) stiffness of a bond network
//! (paper §4.1, eq. 11; the paper's eqs. 12–13 lack G_b on the second term
//! of eq. 12 and a factor 1/3 in eq. 13, corrected below).
//!
//! If every particle follows the affine field `u = E x` without rotating,
//! bond `b` stretches by `ε_N = n·E·n` and shears by `ε_T = (I − nn)·E·n`,
//! storing `W_b = ½ A l (E_b ε_N² + G_b |ε_T|²)`. Writing `E·n = G(n) e` for
//! the Voigt strain `e` (see [`crate::kinematics::strain_map`]) and using
//! `|ε_T|² = |E n|² − (n·E n)²`,
//!
//! `W_b = ½ A l · eᵀ G(n)ᵀ (E_b nnᵀ + G_b (I − nnᵀ)) G(n) e`,
//!
//! so the Voigt stiffness of the cell is
//!
//! `D = (1/V) Σ_b A l G(n)ᵀ (E_b nnᵀ + G_b (I − nnᵀ)) G(n)
//!    = (1/V) Σ_b A l [(E_b − G_b) a aᵀ + G_b G(n)ᵀ G(n)]`,
//!
//! with `a = G(n)ᵀ n = (n1², n2², n3², n2 n3, n3 n1, n1 n2)`; this is eq. (12)
//! with `G_b` on its second term. No other kinematically admissible field has
//! less energy for every strain than the true (static) one, so `D` bounds the
//! static stiffness from above: `eᵀ(D − C)e ≥ 0`.
//!
//! **Isotropic closed form.** With `c = Σ A l / V` and `α = G_b / E_b`:
//! `E = E_b c (2 + 3α) / (3 (4 + α))`, `ν = (1 − α)/(4 + α)`. In fact these
//! are exactly the constants of the nearest isotropic tensor (Mandel
//! projection, [`crate::constants::nearest_isotropic`]) of `D` for *any* bond
//! list: since `Σ_i n_i² = 1`, the bulk part `K = c E_b / 9` and the shear
//! part `G = c (2 E_b + 3 G_b)/30` do not depend on the bond directions. Only
//! the anisotropic remainder of `D` does.
//!
//! **YADE kinematics** ([`BondKinematics::Yade`], see [`crate::kinematics`]).
//! Under the affine field (`u = E x`, `θ = 0`) a YADE bond's shear force is
//! `a (G_b A/l) (I − nn) E l` with `a = (r_i + r_j)/l`, its normal force is
//! unchanged, and the stress is the virial of these forces: every bond's
//! shear modulus is scaled by its own `a`,
//!
//! `D_Y = (1/V) Σ_b A l G(n)ᵀ (E_b nnᵀ + a_b G_b (I − nnᵀ)) G(n)`.
//!
//! Its isotropic part follows as above, linearly in each bond's shear
//! modulus: `K = c E_b/9`, `G = (2 c E_b + 3 c ⟨a⟩ G_b)/30`, i.e. the closed
//! form with `α` replaced by `⟨a⟩ α`:
//!
//! `E = E_b c (2 + 3⟨a⟩α)/(3(4 + ⟨a⟩α))`, `ν = (1 − ⟨a⟩α)/(4 + ⟨a⟩α)`,
//!
//! where the average that enters is the **bond-volume-weighted mean**
//! `⟨a⟩ = Σ A l a / Σ A l = Σ A (r_i + r_j) / Σ A l` ([`mean_shear_scale`]);
//! for equal spheres `⟨a⟩ = 2r / l̄` with `l̄` the arithmetic mean bond
//! length, which is smaller than the plain mean `⟨2r/l⟩` of `a` over the
//! bonds (Jensen). Again this is the exact isotropic projection of `D_Y` for
//! any bond list. Since the YADE bond forces are not the gradient of an
//! energy, `D_Y` is not an energy bound of the YADE static stiffness in
//! general (see the tests of the crate for what holds on random packings).

use crate::{
    constants::Voigt6,
    kinematics::{strain_map, BondGeometry},
    StaticError,
};
use nalgebra::Matrix6;
use pericell_core::{BondKinematics, BondNetwork, Mat3, Packing};
use serde::{Deserialize, Serialize};

/// The affine Voigt stiffness `D` of the bond list (Pa), using each bond's
/// current length `l` from the packing (`l0` for the packing the network was
/// built from).
pub fn affine_stiffness(
    packing: &Packing,
    network: &BondNetwork,
    young: f64,
    shear: f64,
) -> Result<Voigt6, StaticError> {
    check_moduli(young, shear)?;
    let x = packing.positions();
    let cell = packing.cell();
    for (b, bond) in network.bonds.iter().enumerate() {
        let (i, j) = (bond.i as usize, bond.j as usize);
        if i >= x.len() || j >= x.len() {
            return Err(StaticError::BondOutOfRange {
                bond: b,
                particle: bond.i.max(bond.j),
                particles: x.len(),
            });
        }
        let l = cell.branch(&x[i], &x[j], bond.shift).norm();
        if l.is_nan() || l <= 0.0 {
            return Err(StaticError::DegenerateBond {
                bond: b,
                length: l,
                area: bond.area,
            });
        }
    }
    // One implementation of the tensor, shared with the DEM controller.
    Ok(pericell_core::dem::elastic::affine_stiffness(
        packing, network, young, shear,
    ))
}

/// The affine stiffness of the bond list for a bond kinematics (Pa): for
/// mid-branch [`affine_stiffness`], for YADE `D_Y` with every bond's shear
/// modulus scaled by its `a = (r_i + r_j)/l` (see the module docs).
pub fn affine_stiffness_for(
    packing: &Packing,
    network: &BondNetwork,
    young: f64,
    shear: f64,
    kinematics: BondKinematics,
) -> Result<Voigt6, StaticError> {
    if kinematics == BondKinematics::MidBranch {
        return affine_stiffness(packing, network, young, shear);
    }
    check_moduli(young, shear)?;
    let geoms = BondGeometry::of_network(packing, network)?;
    let mut d = Matrix6::<f64>::zeros();
    for g in &geoms {
        let nn = g.normal * g.normal.transpose();
        let m = nn * young + (Mat3::identity() - nn) * (g.shear_scale(kinematics) * shear);
        let gn = strain_map(&g.normal);
        d += gn.transpose() * m * gn * (g.area * g.length);
    }
    let d = d / packing.cell().volume();
    Ok(std::array::from_fn(|i| std::array::from_fn(|j| d[(i, j)])))
}

/// `⟨a⟩ = Σ A l a / Σ A l` of a bond kinematics, with the current bond
/// lengths: 1 for mid-branch, `Σ A (r_i + r_j) / Σ A l` for YADE (see the
/// module docs).
pub fn mean_shear_scale(
    packing: &Packing,
    network: &BondNetwork,
    kinematics: BondKinematics,
) -> Result<f64, StaticError> {
    if kinematics == BondKinematics::MidBranch {
        return Ok(1.0);
    }
    let geoms = BondGeometry::of_network(packing, network)?;
    let weighted: f64 = geoms
        .iter()
        .map(|g| g.area * g.length * g.shear_scale(kinematics))
        .sum();
    Ok(weighted / geoms.iter().map(|g| g.area * g.length).sum::<f64>())
}

/// The isotropic estimate of the affine stiffness (closed form).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IsotropicEstimate {
    /// Bond volume fraction `c = Σ A l / V`.
    pub bond_volume_fraction: f64,
    /// `E = E_b c (2 + 3α)/(3 (4 + α))` (Pa).
    pub young: f64,
    /// `ν = (1 − α)/(4 + α)`.
    pub poisson: f64,
}

/// The closed-form isotropic constants for bond volume fraction `c`.
pub fn isotropic_estimate(
    bond_volume_fraction: f64,
    young: f64,
    shear: f64,
) -> Result<IsotropicEstimate, StaticError> {
    isotropic_estimate_scaled(bond_volume_fraction, 1.0, young, shear)
}

/// The closed-form isotropic constants for bond volume fraction `c` and
/// mean shear scale `⟨a⟩` ([`mean_shear_scale`]; 1 for mid-branch):
/// `E = E_b c (2 + 3⟨a⟩α)/(3 (4 + ⟨a⟩α))`, `ν = (1 − ⟨a⟩α)/(4 + ⟨a⟩α)`.
pub fn isotropic_estimate_scaled(
    bond_volume_fraction: f64,
    mean_shear_scale: f64,
    young: f64,
    shear: f64,
) -> Result<IsotropicEstimate, StaticError> {
    check_moduli(young, shear)?;
    let alpha = mean_shear_scale * (shear / young);
    Ok(IsotropicEstimate {
        bond_volume_fraction,
        young: young * bond_volume_fraction * (2.0 + 3.0 * alpha) / (3.0 * (4.0 + alpha)),
        poisson: (1.0 - alpha) / (4.0 + alpha),
    })
}

/// `c = Σ A l / V` with the current bond lengths.
pub fn bond_volume_fraction(packing: &Packing, network: &BondNetwork) -> f64 {
    let x = packing.positions();
    let cell = packing.cell();
    network
        .bonds
        .iter()
        .filter(|b| (b.i as usize) < x.len() && (b.j as usize) < x.len())
        .map(|b| {
            b.area
                * cell
                    .branch(&x[b.i as usize], &x[b.j as usize], b.shift)
                    .norm()
        })
        .sum::<f64>()
        / cell.volume()
}

/// The inverse of the closed form: `α = (1 − 4ν)/(1 + ν)` and the `E_b`
/// that gives `E`, for bond volume fraction `c`. Returns `(E_b, α)`.
pub fn invert_isotropic_estimate(
    bond_volume_fraction: f64,
    young: f64,
    poisson: f64,
) -> (f64, f64) {
    invert_isotropic_estimate_scaled(bond_volume_fraction, 1.0, young, poisson)
}

/// The inverse of [`isotropic_estimate_scaled`]: `⟨a⟩α = (1 − 4ν)/(1 + ν)`
/// and the `E_b` that gives `E`. Returns `(E_b, α)`.
pub fn invert_isotropic_estimate_scaled(
    bond_volume_fraction: f64,
    mean_shear_scale: f64,
    young: f64,
    poisson: f64,
) -> (f64, f64) {
    let scaled = (1.0 - 4.0 * poisson) / (1.0 + poisson);
    let e_b = young * 3.0 * (4.0 + scaled) / (bond_volume_fraction * (2.0 + 3.0 * scaled));
    (e_b, scaled / mean_shear_scale)
}

/// `E_b > 0`, `G_b ≥ 0`, both finite.
pub(crate) fn check_moduli(young: f64, shear: f64) -> Result<(), StaticError> {
    if young.is_finite() && young > 0.0 && shear.is_finite() && shear >= 0.0 {
        Ok(())
    } else {
        Err(StaticError::InvalidModuli { young, shear })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constants::nearest_isotropic;

    #[test]
    fn closed_form_inverts() {
        let est = isotropic_estimate(2.5, 40e9, 0.3 * 40e9).unwrap();
        let (e_b, alpha) = invert_isotropic_estimate(2.5, est.young, est.poisson);
        assert!((e_b - 40e9).abs() < 1e-3 && (alpha - 0.3).abs() < 1e-14);
        assert!(isotropic_estimate(2.5, -1.0, 0.0).is_err());
        assert!(isotropic_estimate(2.5, 1.0, -1.0).is_err());
    }

    #[test]
    fn isotropic_part_of_any_bond_list_is_the_closed_form() {
        // A simple cubic lattice is strongly anisotropic, yet its Mandel
        // projection equals the closed form.
        let p = pericell_core::lattice::simple_cubic(3, 2.0, 1.0);
        let net = BondNetwork::build(&p, 1.05).unwrap();
        let (e_b, g_b) = (5.0, 1.5);
        let d = affine_stiffness(&p, &net, e_b, g_b).unwrap();
        let iso = nearest_isotropic(&d);
        let est = isotropic_estimate(bond_volume_fraction(&p, &net), e_b, g_b).unwrap();
        assert!((iso.young - est.young).abs() < 1e-12 * est.young);
        assert!((iso.poisson - est.poisson).abs() < 1e-12);
        assert!(crate::constants::anisotropy(&d) > 0.1);
    }
}
