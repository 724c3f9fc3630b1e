//! Force gathering, Cundall damping and the leapfrog update (one pass over
//! particles, parallel, no atomics).
//!
//! Each particle sums its bonds' forces in the fixed order of its
//! adjacency lists: the bonds where it is `i`, minus those where it is `j`. Non-viscous local damping acts per component on the
//! fluctuation: `F_d = −λ sign(v) |F|` (the same for torques and `ω`).
//! Then `v_{n+½} = v_{n−½} + (F + F_d) dt/m`, `s += H⁻¹ v_{n+½} dt`.
//!
//! The kinetic energy at step `n` is `½ m v_{n−½}·v_{n+½}` (plus the
//! rotational analogue): with it, leapfrog conserves `K + U` exactly for a
//! linear undamped system, so the energy balance closes to round-off
//! rather than to `O(ω² dt²)`. The damping dissipation of step `n` is
//! `−dt F_d·(v_{n−½} + v_{n+½})/2`.

use super::state::{Adjacency, BondOut};
use crate::{Mat3, Vec3};

/// Sums of one chunk of particles.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ParticlePartial {
    /// Kinetic energy (J).
    pub kinetic: f64,
    /// Work dissipated by damping this step (J, ≥ 0).
    pub damping: f64,
    /// `Σ |F|` of the undamped resultant forces.
    pub unbalanced_sum: f64,
    /// Whether every force and velocity is finite.
    pub finite: bool,
}

impl ParticlePartial {
    pub(crate) fn merge(&mut self, o: &Self) {
        self.kinetic += o.kinetic;
        self.damping += o.damping;
        self.unbalanced_sum += o.unbalanced_sum;
        self.finite &= o.finite;
    }
}

/// `−λ sign(v) |F|` per component, with `sign(0) = 0`.
#[inline]
fn damping_force(f: &Vec3, v: &Vec3, lambda: f64) -> Vec3 {
    Vec3::from_fn(|c, _| {
        // 1, −1 or 0 without a branch (velocity signs are unpredictable).
        let sv = f64::from(u8::from(v[c] > 0.0)) - f64::from(u8::from(v[c] < 0.0));
        -lambda * sv * f[c].abs()
    })
}

/// Chunk of particles starting at index `first`.
pub(crate) struct ParticleChunk<'a> {
    pub first: usize,
    pub s: &'a mut [Vec3],
    pub v: &'a mut [Vec3],
    pub w: &'a mut [Vec3],
    pub mass: &'a [f64],
    pub inertia: &'a [f64],
    /// `(dt/m, dt/I)`.
    pub kick: &'a [[f64; 2]],
}

/// Gathers, damps and integrates one chunk of particles.
pub(crate) fn particle_chunk(
    c: ParticleChunk<'_>,
    adj: &Adjacency,
    out: &[BondOut],
    h_inv: &Mat3,
    dt: f64,
    lambda: f64,
) -> ParticlePartial {
    let mut p = ParticlePartial {
        finite: true,
        ..Default::default()
    };
    for k in 0..c.s.len() {
        let pid = c.first + k;
        let mut f = Vec3::zeros();
        let mut f_j = Vec3::zeros();
        let mut t = Vec3::zeros();
        let (a, m, b) = (
            adj.start[pid] as usize,
            adj.split[pid] as usize,
            adj.start[pid + 1] as usize,
        );
        for &e in &adj.entries[a..m] {
            let o = &out[e as usize];
            f += o.force;
            t += o.torque;
        }
        for &e in &adj.entries[m..b] {
            let o = &out[e as usize];
            f_j += o.force;
            t += o.torque;
        }
        let f = f - f_j;
        p.unbalanced_sum += f.norm();
        let (m, inertia) = (c.mass[k], c.inertia[k]);
        let v0 = c.v[k];
        let w0 = c.w[k];
        let fd = damping_force(&f, &v0, lambda);
        let td = damping_force(&t, &w0, lambda);
        let [kv, kw] = c.kick[k];
        let v1 = v0 + (f + fd) * kv;
        let w1 = w0 + (t + td) * kw;
        p.kinetic += 0.5 * (m * v0.dot(&v1) + inertia * w0.dot(&w1));
        p.damping -= 0.5 * dt * (fd.dot(&(v0 + v1)) + td.dot(&(w0 + w1)));
        p.finite &= v1.iter().chain(w1.iter()).all(|x| x.is_finite());
        c.v[k] = v1;
        c.w[k] = w1;
        c.s[k] += h_inv * v1 * dt;
    }
    p
}
