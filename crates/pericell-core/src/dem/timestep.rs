//! Critical time step of the leapfrog scheme from the actual bond
//! stiffnesses, masses and inertias.
//!
//! Leapfrog is stable for `dt < 2/ω_max`, with `ω_max²` the largest
//! eigenvalue of `M^{-1/2} K M^{-1/2}`. Gershgorin's theorem bounds it by
//! the largest mass-scaled row sum. For a bond with `k_N = E_b A/l0`,
//! `k_T = G_b A/l0` and lever arm `a = l0/2`, the 3×3 blocks of its
//! element stiffness have norms at most `k_N + k_T` (translation–
//! translation, own and partner), `k_T a` (translation–rotation, own and
//! partner) and `k_T a²` (rotation–rotation, own and partner). Summing a
//! particle's rows over its bonds (equal-mass partners assumed in the
//! scaling, exact for monodisperse packings, and taking the partner's
//! mass for the cross terms otherwise):
//!
//! `ω_t² ≤ Σ 2 (k_N + k_T)/m + Σ 2 k_T a / √(m I)`,
//! `ω_r² ≤ Σ 2 k_T a²/I + Σ 2 k_T a / √(m I)`,
//!
//! and `dt = safety · 2 / max √(ω²)`. Since every term scales as `1/ρ`,
//! `dt ∝ √ρ`.

use super::{bond::BondData, state::Particles};

/// The critical step `2/ω_max` (without safety factor) for moduli
/// `(E_b, G_b)`. Infinite when there are no bonds.
pub fn critical_time_step(
    particles: &Particles,
    bonds: &[BondData],
    young: f64,
    shear: f64,
) -> f64 {
    critical_time_step_of(
        particles,
        bonds.iter().map(|b| (b.i, b.j, b.area, b.l0)),
        young,
        shear,
    )
}

/// [`critical_time_step`] over bonds given as `(i, j, area, l0)`.
pub(crate) fn critical_time_step_of(
    particles: &Particles,
    bonds: impl Iterator<Item = (u32, u32, f64, f64)>,
    young: f64,
    shear: f64,
) -> f64 {
    let n = particles.len();
    let mut row_t = vec![0.0f64; n];
    let mut row_r = vec![0.0f64; n];
    let (m, inr) = (&particles.mass, &particles.inertia);
    for (i, j, area, l0) in bonds {
        let (i, j) = (i as usize, j as usize);
        let kn = young * area / l0;
        let kt = shear * area / l0;
        let a = 0.5 * l0;
        for (p, q) in [(i, j), (j, i)] {
            let own_tr = kt * a / (m[p] * inr[p]).sqrt();
            let cross_tr = kt * a / (m[p] * inr[q]).sqrt();
            let cross_rt = kt * a / (inr[p] * m[q]).sqrt();
            row_t[p] += (kn + kt) / m[p] + (kn + kt) / (m[p] * m[q]).sqrt() + own_tr + cross_tr;
            row_r[p] +=
                kt * a * a / inr[p] + kt * a * a / (inr[p] * inr[q]).sqrt() + own_tr + cross_rt;
        }
    }
    let w2 = row_t
        .iter()
        .chain(row_r.iter())
        .cloned()
        .fold(0.0f64, f64::max);
    if w2 > 0.0 {
        2.0 / w2.sqrt()
    } else {
        f64::INFINITY
    }
}

/// YADE's P-wave step `min_p r_p √(ρ_p/E)`, `ρ_p` the sphere's density
/// (mass over volume) and `E` the bond modulus. Infinite without spheres.
pub fn p_wave_time_step(particles: &Particles, young: f64) -> f64 {
    particles
        .radius
        .iter()
        .zip(&particles.mass)
        .map(|(r, m)| {
            let rho = m / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
            r * (rho / young).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}
