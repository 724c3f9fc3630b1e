//! Elastic constants of a 6×6 stiffness.
//!
//! Stiffnesses are stored in Voigt form `C_V` (order `xx, yy, zz, yz, zx,
//! xy`; maps Voigt strain with engineering shears `γ = 2ε` to Voigt stress).
//! Norms, projections and rotations are done in Mandel form, where the
//! shear components of both stress and strain carry a factor `√2`, so that
//! the 6×6 matrix is the fourth-order tensor in an orthonormal basis of
//! symmetric second-order tensors:
//!
//! `C_M = W C_V W`, `W = diag(1, 1, 1, √2, √2, √2)`; `S_M = W⁻¹ S_V W⁻¹`.
//!
//! **Nearest isotropic tensor.** The isotropic tensors are spanned by the
//! orthogonal projectors `J = ⅓ 1⊗1` and `K = I − J` (`J::J = 1`,
//! `K::K = 5`), `C_iso = 3K_b J + 2G K`. The orthogonal (Frobenius)
//! projection gives `3K_b = C::J`, `2G = C::K / 5`, i.e.
//!
//! `K_b = (1/9) Σ_{i,j≤3} C_ij`, `G = (tr C_M − 3 K_b)/10` with
//! `tr C_M = C11 + C22 + C33 + 2 (C44 + C55 + C66)` (Voigt entries).
//!
//! **Directional Young's modulus.** Under uniaxial stress `σ = n⊗n` the
//! axial strain is `(n⊗n):S:(n⊗n) = mᵀ S_M m` with
//! `m = (n1², n2², n3², √2 n2 n3, √2 n3 n1, √2 n1 n2)`, so
//! `E(n) = 1 / (mᵀ S_M m)`.
//!
//! **Rotation.** A rotation `R` maps a symmetric tensor `A ↦ R A Rᵀ`; in
//! Mandel form this is an orthogonal 6×6 matrix `Q(R)` with entries
//! `Q_lk = B_l : (R B_k Rᵀ)` over the orthonormal basis `B_k`, and a
//! stiffness rotates as `C'_M = Q C_M Qᵀ`.

use crate::StaticError;

pub use pericell_core::tensor::{
    compliance_mandel_to_voigt, compliance_voigt_to_mandel, from_matrix, mandel_rotation,
    stiffness_mandel_to_voigt, stiffness_voigt_to_mandel, to_matrix, Voigt6,
};
use pericell_core::tensor::{MANDEL_WEIGHTS as W, VOIGT_PAIRS};
use pericell_core::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// Inverse of a 6×6 matrix; in Voigt form the inverse of a stiffness is the
/// compliance that maps Voigt stress to Voigt strain (engineering shears).
pub fn invert(c: &Voigt6) -> Result<Voigt6, StaticError> {
    let m = to_matrix(c);
    let scale = m.abs().max();
    if !(scale.is_finite() && scale > 0.0) {
        return Err(StaticError::SingularStiffness);
    }
    // Scale first so the pivot threshold is relative.
    let inv = (m / scale)
        .try_inverse()
        .ok_or(StaticError::SingularStiffness)?
        / scale;
    if inv.iter().any(|v| !v.is_finite()) {
        return Err(StaticError::SingularStiffness);
    }
    Ok(from_matrix(&inv))
}

/// Isotropic elastic constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IsotropicConstants {
    /// Bulk modulus `K` (Pa).
    pub bulk: f64,
    /// Shear modulus `G` (Pa).
    pub shear: f64,
    /// Young's modulus `E = 9KG/(3K + G)` (Pa).
    pub young: f64,
    /// Poisson's ratio `ν = (3K − 2G)/(2(3K + G))`.
    pub poisson: f64,
}

impl IsotropicConstants {
    /// From bulk and shear moduli.
    pub fn from_bulk_shear(bulk: f64, shear: f64) -> Self {
        Self {
            bulk,
            shear,
            young: 9.0 * bulk * shear / (3.0 * bulk + shear),
            poisson: (3.0 * bulk - 2.0 * shear) / (2.0 * (3.0 * bulk + shear)),
        }
    }

    /// From Young's modulus and Poisson's ratio.
    pub fn from_young_poisson(young: f64, poisson: f64) -> Self {
        Self {
            bulk: young / (3.0 * (1.0 - 2.0 * poisson)),
            shear: young / (2.0 * (1.0 + poisson)),
            young,
            poisson,
        }
    }

    /// The isotropic Voigt stiffness `λ 1⊗1 + 2G I` (shear diagonal `G`).
    pub fn stiffness(&self) -> Voigt6 {
        let lambda = self.bulk - 2.0 * self.shear / 3.0;
        let mut c = [[0.0; 6]; 6];
        for (i, row) in c.iter_mut().enumerate().take(3) {
            for v in row.iter_mut().take(3) {
                *v = lambda;
            }
            row[i] += 2.0 * self.shear;
        }
        for (i, row) in c.iter_mut().enumerate().skip(3) {
            row[i] = self.shear;
        }
        c
    }
}

/// The nearest isotropic tensor to a Voigt stiffness, in the Frobenius norm
/// of its Mandel form (see the module docs).
pub fn nearest_isotropic(c: &Voigt6) -> IsotropicConstants {
    let mut sum = 0.0;
    for row in c.iter().take(3) {
        for v in row.iter().take(3) {
            sum += v;
        }
    }
    let bulk = sum / 9.0;
    let trace_m = (0..3).map(|i| c[i][i]).sum::<f64>() + 2.0 * (3..6).map(|i| c[i][i]).sum::<f64>();
    let shear = (trace_m - 3.0 * bulk) / 10.0;
    IsotropicConstants::from_bulk_shear(bulk, shear)
}

/// Frobenius norm of a 6×6 matrix.
fn frobenius(m: &Voigt6) -> f64 {
    m.iter().flatten().map(|v| v * v).sum::<f64>().sqrt()
}

/// Anisotropy `‖C − C_iso‖ / ‖C‖` in the Frobenius norm of the Mandel form
/// (0 for an isotropic tensor; invariant under rotation).
pub fn anisotropy(c: &Voigt6) -> f64 {
    let cm = stiffness_voigt_to_mandel(c);
    let iso = stiffness_voigt_to_mandel(&nearest_isotropic(c).stiffness());
    let diff: Voigt6 = std::array::from_fn(|i| std::array::from_fn(|j| cm[i][j] - iso[i][j]));
    let norm = frobenius(&cm);
    if norm > 0.0 {
        frobenius(&diff) / norm
    } else {
        0.0
    }
}

/// The Mandel vector of the symmetric tensor `n ⊗ n`.
fn mandel_dyad(n: &Vec3) -> [f64; 6] {
    std::array::from_fn(|k| {
        let (i, j) = VOIGT_PAIRS[k];
        n[i] * n[j] * W[k]
    })
}

/// Young's modulus along the direction `n` (normalized here):
/// `1 / ((n⊗n) : S : (n⊗n))`.
pub fn directional_young(c: &Voigt6, n: &Vec3) -> Result<f64, StaticError> {
    let sm = compliance_voigt_to_mandel(&invert(c)?);
    Ok(directional_young_from_compliance(&sm, n))
}

fn directional_young_from_compliance(sm: &Voigt6, n: &Vec3) -> f64 {
    let m = mandel_dyad(&n.normalize());
    let mut s = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            s += m[i] * sm[i][j] * m[j];
        }
    }
    1.0 / s
}

/// Young's moduli along `x`, `y`, `z`: `1/S_11, 1/S_22, 1/S_33`.
pub fn axial_young(c: &Voigt6) -> Result<[f64; 3], StaticError> {
    let sm = compliance_voigt_to_mandel(&invert(c)?);
    Ok([Vec3::x(), Vec3::y(), Vec3::z()].map(|n| directional_young_from_compliance(&sm, &n)))
}

/// A Voigt stiffness rotated by `R`: `C'_M = Q C_M Qᵀ` (the stiffness of the
/// material rotated rigidly by `R`).
pub fn rotate_stiffness(c: &Voigt6, r: &Mat3) -> Voigt6 {
    let q = mandel_rotation(r);
    let cm = to_matrix(&stiffness_voigt_to_mandel(c));
    stiffness_mandel_to_voigt(&from_matrix(&(q * cm * q.transpose())))
}

/// `‖a − b‖ / ‖b‖` in the Frobenius norm of the Mandel forms.
pub fn relative_difference(a: &Voigt6, b: &Voigt6) -> f64 {
    let am = stiffness_voigt_to_mandel(a);
    let bm = stiffness_voigt_to_mandel(b);
    let d: Voigt6 = std::array::from_fn(|i| std::array::from_fn(|j| am[i][j] - bm[i][j]));
    frobenius(&d) / frobenius(&bm)
}

/// The elastic constants of a stiffness, for reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElasticSummary {
    /// Nearest isotropic constants.
    pub isotropic: IsotropicConstants,
    /// `‖C − C_iso‖/‖C‖` (Mandel, Frobenius).
    pub anisotropy: f64,
    /// Young's moduli along `x, y, z` (Pa).
    pub axial_young: [f64; 3],
}

impl ElasticSummary {
    /// Summarize a Voigt stiffness.
    pub fn of(c: &Voigt6) -> Result<Self, StaticError> {
        Ok(Self {
            isotropic: nearest_isotropic(c),
            anisotropy: anisotropy(c),
            axial_young: axial_young(c)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix6;
    use pericell_core::cell::rotation;

    fn cubic(c11: f64, c12: f64, c44: f64) -> Voigt6 {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| match (i < 3, j < 3) {
                (true, true) if i == j => c11,
                (true, true) => c12,
                _ if i == j => c44,
                _ => 0.0,
            })
        })
    }

    #[test]
    fn isotropic_round_trip() {
        let iso = IsotropicConstants::from_young_poisson(30e9, 0.2);
        let c = iso.stiffness();
        let back = nearest_isotropic(&c);
        assert!((back.young - 30e9).abs() < 1e-3);
        assert!((back.poisson - 0.2).abs() < 1e-12);
        assert!(anisotropy(&c) < 1e-14);
        for n in [Vec3::x(), Vec3::new(1.0, 2.0, -0.5)] {
            assert!((directional_young(&c, &n).unwrap() - 30e9).abs() < 1e-3);
        }
    }

    #[test]
    fn cubic_directional_young_matches_textbook() {
        // Cubic: 1/E<100> = S11, 1/E<111> = S11 − 2(S11 − S12 − S44/2)/3.
        let c = cubic(10.0, 4.0, 2.0);
        let s = invert(&c).unwrap();
        let e100 = directional_young(&c, &Vec3::x()).unwrap();
        assert!((e100 - 1.0 / s[0][0]).abs() < 1e-12);
        let e111 = directional_young(&c, &Vec3::new(1.0, 1.0, 1.0)).unwrap();
        let inv = s[0][0] - 2.0 * (s[0][0] - s[0][1] - 0.5 * s[3][3]) / 3.0;
        assert!((e111 - 1.0 / inv).abs() < 1e-12);
        assert_eq!(
            axial_young(&c).unwrap().map(|v| (v - e100).abs() < 1e-12),
            [true; 3]
        );
        // Zener ratio 2C44/(C11−C12) = 2/3 ≠ 1: anisotropic.
        assert!(anisotropy(&c) > 0.05);
    }

    #[test]
    fn rotation_is_orthogonal_and_keeps_invariants() {
        let r = rotation(&Vec3::new(0.3, -1.0, 0.4), 0.9);
        let q = mandel_rotation(&r);
        assert!((q * q.transpose() - Matrix6::identity()).norm() < 1e-13);
        let c = cubic(10.0, 4.0, 2.0);
        let cr = rotate_stiffness(&c, &r);
        let (a, b) = (nearest_isotropic(&c), nearest_isotropic(&cr));
        assert!((a.bulk - b.bulk).abs() < 1e-12 && (a.shear - b.shear).abs() < 1e-12);
        assert!((anisotropy(&c) - anisotropy(&cr)).abs() < 1e-12);
        // E along R n of the rotated tensor equals E along n of the original.
        let n = Vec3::new(0.2, 0.7, -0.4);
        let e = directional_young(&c, &n).unwrap();
        let er = directional_young(&cr, &(r * n)).unwrap();
        assert!((e - er).abs() < 1e-12 * e);
        // Rotating back recovers the tensor.
        let back = rotate_stiffness(&cr, &r.transpose());
        assert!(relative_difference(&back, &c) < 1e-13);
    }

    #[test]
    fn rotation_matches_index_form() {
        // C'_ijkl = R_ip R_jq R_kr R_ls C_pqrs, with tensor entries from Voigt.
        let mut c = cubic(7.0, 3.0, 1.5);
        c[0][3] = 0.7;
        c[3][0] = 0.7;
        c[4][5] = -0.3;
        c[5][4] = -0.3;
        let voigt_index = |i: usize, j: usize| {
            VOIGT_PAIRS
                .iter()
                .position(|&(a, b)| (a, b) == (i, j) || (b, a) == (i, j))
                .unwrap()
        };
        let t = |i, j, k, l| c[voigt_index(i, j)][voigt_index(k, l)];
        let r = rotation(&Vec3::new(1.0, 0.5, 0.2), 1.3);
        let cr = rotate_stiffness(&c, &r);
        for (a, &(i, j)) in VOIGT_PAIRS.iter().enumerate() {
            for (b, &(k, l)) in VOIGT_PAIRS.iter().enumerate() {
                let mut v = 0.0;
                for p in 0..3 {
                    for q in 0..3 {
                        for s in 0..3 {
                            for u in 0..3 {
                                v += r[(i, p)] * r[(j, q)] * r[(k, s)] * r[(l, u)] * t(p, q, s, u);
                            }
                        }
                    }
                }
                assert!((cr[a][b] - v).abs() < 1e-12, "{a}{b}: {} vs {v}", cr[a][b]);
            }
        }
    }

    #[test]
    fn mandel_conversions_round_trip() {
        let c = cubic(10.0, 4.0, 2.0);
        assert_eq!(stiffness_mandel_to_voigt(&stiffness_voigt_to_mandel(&c)), c);
        let s = invert(&c).unwrap();
        let sm = compliance_voigt_to_mandel(&s);
        let cm = to_matrix(&stiffness_voigt_to_mandel(&c));
        assert!((cm * to_matrix(&sm) - Matrix6::identity()).norm() < 1e-13);
        assert!(compliance_mandel_to_voigt(&sm)
            .iter()
            .flatten()
            .zip(s.iter().flatten())
            .all(|(a, b)| (a - b).abs() < 1e-15));
        assert!(invert(&[[0.0; 6]; 6]).is_err());
    }
}
