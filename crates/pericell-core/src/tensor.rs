//! Tensor notation: the one place where symmetric tensors become 6-vectors
//! and fourth-order tensors 6×6 matrices.
//!
//! **Voigt** (the storage form everywhere): order `xx, yy, zz, yz, zx, xy`;
//! strain vectors hold engineering shears `γ = 2ε`, stress vectors the plain
//! components, and a Voigt stiffness `C_V` maps Voigt strain to Voigt stress,
//! so `σ:ε = σ_V·ε_V`.
//!
//! **Mandel** (for norms, projections, rotations and the controller's
//! bases): the shear components of both stress and strain carry `√2`
//! (`ε_M = (ε11, ε22, ε33, √2ε23, √2ε13, √2ε12)`), so the 6-vectors are
//! coordinates in an orthonormal basis `B_k` of symmetric tensors, rotations
//! of symmetric tensors are orthogonal 6×6 matrices, and
//! `C_M = W C_V W`, `S_M = W⁻¹ S_V W⁻¹` with `W = diag(1, 1, 1, √2, √2, √2)`.

use crate::Mat3;
use nalgebra::{Matrix6, Vector6};

/// A 6×6 matrix in row-major nested arrays (Voigt or Mandel form).
pub type Voigt6 = [[f64; 6]; 6];

/// Index pairs of the Voigt components.
pub const VOIGT_PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)];

/// Component names in Voigt order.
pub const VOIGT_NAMES: [&str; 6] = ["xx", "yy", "zz", "yz", "zx", "xy"];

/// Symmetric stress tensor → Voigt stress vector.
pub fn stress_to_voigt(s: &Mat3) -> [f64; 6] {
    VOIGT_PAIRS.map(|(i, j)| 0.5 * (s[(i, j)] + s[(j, i)]))
}

/// Symmetric strain tensor → Voigt strain vector (engineering shears).
pub fn strain_to_voigt(e: &Mat3) -> [f64; 6] {
    let mut v = stress_to_voigt(e);
    for x in &mut v[3..] {
        *x *= 2.0;
    }
    v
}

/// Voigt stress vector → symmetric tensor.
pub fn voigt_to_stress(v: &[f64; 6]) -> Mat3 {
    let mut m = Mat3::zeros();
    for (k, &(i, j)) in VOIGT_PAIRS.iter().enumerate() {
        m[(i, j)] = v[k];
        m[(j, i)] = v[k];
    }
    m
}

/// Voigt strain vector (engineering shears) → symmetric tensor.
pub fn voigt_to_strain(v: &[f64; 6]) -> Mat3 {
    let mut w = *v;
    for x in &mut w[3..] {
        *x *= 0.5;
    }
    voigt_to_stress(&w)
}

const S2: f64 = std::f64::consts::SQRT_2;

/// The Mandel weights `W = diag(1, 1, 1, √2, √2, √2)`.
pub const MANDEL_WEIGHTS: [f64; 6] = [1.0, 1.0, 1.0, S2, S2, S2];

/// Voigt strain (engineering shears) → Mandel.
pub fn strain_voigt_to_mandel(e: &[f64; 6]) -> Vector6<f64> {
    Vector6::new(e[0], e[1], e[2], e[3] / S2, e[4] / S2, e[5] / S2)
}

/// Mandel strain → Voigt (engineering shears).
pub fn strain_mandel_to_voigt(e: &Vector6<f64>) -> [f64; 6] {
    [e[0], e[1], e[2], e[3] * S2, e[4] * S2, e[5] * S2]
}

/// Voigt stress → Mandel.
pub fn stress_voigt_to_mandel(s: &[f64; 6]) -> Vector6<f64> {
    Vector6::new(s[0], s[1], s[2], s[3] * S2, s[4] * S2, s[5] * S2)
}

/// Mandel stress → Voigt.
pub fn stress_mandel_to_voigt(s: &Vector6<f64>) -> [f64; 6] {
    [s[0], s[1], s[2], s[3] / S2, s[4] / S2, s[5] / S2]
}

/// Voigt stiffness → Mandel stiffness, `C_M = W C_V W`.
pub fn stiffness_voigt_to_mandel(c: &Voigt6) -> Voigt6 {
    let w = MANDEL_WEIGHTS;
    std::array::from_fn(|i| std::array::from_fn(|j| c[i][j] * w[i] * w[j]))
}

/// Mandel stiffness → Voigt stiffness, `C_V = W⁻¹ C_M W⁻¹`.
pub fn stiffness_mandel_to_voigt(c: &Voigt6) -> Voigt6 {
    let w = MANDEL_WEIGHTS;
    std::array::from_fn(|i| std::array::from_fn(|j| c[i][j] / (w[i] * w[j])))
}

/// Voigt compliance (maps Voigt stress to Voigt strain) → Mandel
/// compliance, `S_M = W⁻¹ S_V W⁻¹`.
pub fn compliance_voigt_to_mandel(s: &Voigt6) -> Voigt6 {
    stiffness_mandel_to_voigt(s)
}

/// Mandel compliance → Voigt compliance, `S_V = W S_M W`.
pub fn compliance_mandel_to_voigt(s: &Voigt6) -> Voigt6 {
    stiffness_voigt_to_mandel(s)
}

/// Nested arrays → nalgebra matrix.
pub fn to_matrix(c: &Voigt6) -> Matrix6<f64> {
    Matrix6::from_fn(|i, j| c[i][j])
}

/// nalgebra matrix → nested arrays.
pub fn from_matrix(m: &Matrix6<f64>) -> Voigt6 {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// The orthonormal Mandel basis tensor `B_k`.
pub fn mandel_basis(k: usize) -> Mat3 {
    let (i, j) = VOIGT_PAIRS[k];
    let mut b = Mat3::zeros();
    if i == j {
        b[(i, i)] = 1.0;
    } else {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        b[(i, j)] = h;
        b[(j, i)] = h;
    }
    b
}

/// The orthogonal 6×6 Mandel matrix `Q(R)` of a rotation `R`, with entries
/// `Q_lk = B_l : (R B_k Rᵀ)`: `(R A Rᵀ)_M = Q A_M` for every symmetric `A`,
/// and a stiffness rotates as `C'_M = Q C_M Qᵀ`.
pub fn mandel_rotation(r: &Mat3) -> Matrix6<f64> {
    let basis: [Mat3; 6] = std::array::from_fn(mandel_basis);
    let mut q = Matrix6::zeros();
    for k in 0..6 {
        let rb = r * basis[k] * r.transpose();
        for l in 0..6 {
            q[(l, k)] = basis[l].component_mul(&rb).sum();
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_shear_convention() {
        let e = [1.0, 2.0, 3.0, 0.4, 0.5, 0.6];
        let m = voigt_to_strain(&e);
        assert_eq!(m[(0, 1)], 0.3);
        assert_eq!(strain_to_voigt(&m), e);
        assert_eq!(stress_to_voigt(&voigt_to_stress(&e)), e);
        // σ:ε equals the Voigt dot product.
        let s = voigt_to_stress(&[3.0, 1.0, 2.0, 5.0, 7.0, 11.0]);
        let tensor: f64 = s.component_mul(&m).sum();
        let voigt: f64 = [3.0, 1.0, 2.0, 5.0, 7.0, 11.0]
            .iter()
            .zip(e.iter())
            .map(|(a, b)| a * b)
            .sum();
        assert!((tensor - voigt).abs() < 1e-12);
    }

    #[test]
    fn mandel_forms_keep_the_inner_products() {
        let e = [1.0, 2.0, 3.0, 0.4, 0.5, 0.6];
        let s = [3.0, 1.0, 2.0, 5.0, 7.0, 11.0];
        let voigt: f64 = s.iter().zip(&e).map(|(a, b)| a * b).sum();
        let mandel = stress_voigt_to_mandel(&s).dot(&strain_voigt_to_mandel(&e));
        assert!((voigt - mandel).abs() < 1e-12);
        let close = |a: [f64; 6], b: [f64; 6]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-14);
        assert!(close(
            strain_mandel_to_voigt(&strain_voigt_to_mandel(&e)),
            e
        ));
        assert!(close(
            stress_mandel_to_voigt(&stress_voigt_to_mandel(&s)),
            s
        ));
        let c: Voigt6 = std::array::from_fn(|i| std::array::from_fn(|j| (1 + i + 7 * j) as f64));
        let back = stiffness_mandel_to_voigt(&stiffness_voigt_to_mandel(&c));
        assert!((to_matrix(&back) - to_matrix(&c)).abs().max() < 1e-12);
        let r = crate::cell::rotation(&crate::Vec3::new(1.0, 2.0, 3.0), 0.7);
        let q = mandel_rotation(&r);
        assert!((q * q.transpose() - Matrix6::identity()).abs().max() < 1e-12);
    }
}
