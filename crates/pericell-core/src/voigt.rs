//! Voigt notation: order `xx, yy, zz, yz, zx, xy`; strain vectors hold
//! engineering shears `γ = 2ε`, stress vectors the plain components.

use crate::Mat3;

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
}
