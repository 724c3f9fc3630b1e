//! Force gathering, Cundall damping and the leapfrog update (one pass over
//! particles, parallel, no atomics).
//!
//! Each particle sums its bonds' forces in the fixed order of its
//! adjacency lists: the bonds where it is `i`, minus those where it is
//! `j`. Non-viscous local damping acts per component on the fluctuation:
//! `F_d = −λ sign(v) |F|` (the same for torques and `ω`). Then
//! `v_{n+½} = v_{n−½} + (F + F_d) dt/m`, `s += H⁻¹ v_{n+½} dt`.
//!
//! The kinetic energy at step `n` is `½ m v_{n−½}·v_{n+½}` (plus the
//! rotational analogue): with it, leapfrog conserves `K + U` exactly for a
//! linear undamped system, so the energy balance closes to round-off
//! rather than to `O(ω² dt²)`. The damping dissipation of step `n` is
//! `−dt F_d·(v_{n−½} + v_{n+½})/2`.

use super::simd::simd_levels;
use super::{bond::BondOut, params::DampingSign, state::Adjacency};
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

/// `−λ sign(v) |F|` per component, with `sign(0) = 0` (`v` the velocity
/// of [`DampingSign`]).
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

/// What the particle pass reads besides the particles.
#[derive(Clone, Copy)]
pub(crate) struct Gather<'a> {
    pub adj: &'a Adjacency,
    pub out: &'a [BondOut],
    /// The torques on the `j` ends where they differ from those on the
    /// `i` ends ([`crate::BondKinematics::Yade`]); `None`: the same.
    pub torque_j: Option<&'a [Vec3]>,
    pub h_inv: &'a Mat3,
    pub dt: f64,
    pub lambda: f64,
    pub sign: DampingSign,
}

simd_levels! {
/// Gathers, damps and integrates one chunk of particles, compiled for
/// `level` (see `dem::simd`; bitwise the same results at every level).
pub(crate) fn particle_chunk[](c: ParticleChunk<'_>, g: &Gather<'_>) -> ParticlePartial
    = particle_chunk_portable
}

/// The `j`-side torques from their own buffer.
fn sum_torques_j(list: &[u32], torque_j: &[Vec3]) -> Vec3 {
    list.iter()
        .fold(Vec3::zeros(), |acc, &e| acc + torque_j[e as usize])
}

#[inline(always)]
fn particle_chunk_portable(c: ParticleChunk<'_>, g: &Gather<'_>) -> ParticlePartial {
    let (adj, out, h_inv, dt, lambda) = (g.adj, g.out, g.h_inv, g.dt, g.lambda);
    let predicted = g.sign == DampingSign::Predicted;
    let mut p = ParticlePartial {
        finite: true,
        ..Default::default()
    };
    for k in 0..c.s.len() {
        let pid = c.first + k;
        let mine = &out[adj.own[pid] as usize..adj.own[pid + 1] as usize];
        let others = &adj.entries[adj.other[pid] as usize..adj.other[pid + 1] as usize];
        // Force and torque summed together: six lanes per bond.
        let add = |mut acc: [f64; 6], x: &BondOut| {
            let x = x.as_array();
            for c in 0..6 {
                acc[c] += x[c];
            }
            acc
        };
        let own = mine.iter().fold([0.0; 6], add);
        let other = others
            .iter()
            .fold([0.0; 6], |acc, &e| add(acc, &out[e as usize]));
        let f = Vec3::from_fn(|c, _| own[c] - other[c]);
        let t_other = match g.torque_j {
            Some(tj) => sum_torques_j(others, tj),
            None => Vec3::from_fn(|c, _| other[c + 3]),
        };
        let t = Vec3::from_fn(|c, _| own[c + 3] + t_other[c]);
        p.unbalanced_sum += f.norm();
        let (m, inertia) = (c.mass[k], c.inertia[k]);
        let v0 = c.v[k];
        let w0 = c.w[k];
        let [kv, kw] = c.kick[k];
        let (sv, sw) = if predicted {
            (v0 + f * (0.5 * kv), w0 + t * (0.5 * kw))
        } else {
            (v0, w0)
        };
        let fd = damping_force(&f, &sv, lambda);
        let td = damping_force(&t, &sw, lambda);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::simd::SimdLevel;
    use crate::rng::{RandomStream, Stream};

    /// The pass at every level the CPU has equals the portable one
    /// bitwise, and a particle's force is its `i`-side bonds' forces
    /// minus its `j`-side ones.
    #[test]
    fn dispatched_pass_is_the_portable_one() {
        let mut rng = RandomStream::new(5, Stream::Perturbation);
        let mut u = |a: f64| rng.uniform_in(-a, a);
        let n = 50;
        let mut ends: Vec<(u32, u32)> = (0..180u32)
            .map(|k| (k % 50, (k * 7 + 1 + k / 50) % 50))
            .filter(|(i, j)| i != j)
            .collect();
        ends.sort_by_key(|e| e.0);
        let adj = Adjacency::from_ends(n, ends.iter().copied()).unwrap();
        let mut unsorted = ends.clone();
        unsorted.swap(0, 100);
        assert_eq!(Adjacency::from_ends(n, unsorted.into_iter()), None);
        let out: Vec<BondOut> = ends
            .iter()
            .map(|_| BondOut {
                force: Vec3::new(u(1.0), u(1.0), u(1.0)),
                torque: Vec3::new(u(1e-3), u(1e-3), u(1e-3)),
            })
            .collect();
        let mut vec =
            |a: f64| -> Vec<Vec3> { (0..n).map(|_| Vec3::new(u(a), u(a), u(a))).collect() };
        let (s, v, w) = (vec(1.0), vec(1e-3), vec(1e-1));
        let mass: Vec<f64> = (0..n).map(|k| 1e-3 * (1.0 + 0.01 * k as f64)).collect();
        let inertia: Vec<f64> = mass.iter().map(|m| 0.4 * m * 1e-6).collect();
        let dt = 1e-6;
        let kick: Vec<[f64; 2]> = mass
            .iter()
            .zip(&inertia)
            .map(|(m, i)| [dt / m, dt / i])
            .collect();
        let h_inv = Mat3::new(100.0, 1.0, 0.0, 0.0, 90.0, 2.0, 1.0, 0.0, 110.0);
        let gather = |lambda: f64, sign: DampingSign| Gather {
            adj: &adj,
            out: &out,
            torque_j: None,
            h_inv: &h_inv,
            dt,
            lambda,
            sign,
        };
        let run = |level: SimdLevel, sign: DampingSign| {
            let (mut s, mut v, mut w) = (s.clone(), v.clone(), w.clone());
            let c = ParticleChunk {
                first: 0,
                s: &mut s,
                v: &mut v,
                w: &mut w,
                mass: &mass,
                inertia: &inertia,
                kick: &kick,
            };
            let p = particle_chunk(level, c, &gather(0.3, sign));
            (format!("{p:?}"), s, v, w)
        };
        for sign in [DampingSign::HalfStep, DampingSign::Predicted] {
            let portable = run(SimdLevel::Portable, sign);
            for level in SimdLevel::available() {
                assert_eq!(run(level, sign), portable, "{level:?}");
            }
        }
        assert_ne!(
            run(SimdLevel::Portable, DampingSign::HalfStep),
            run(SimdLevel::Portable, DampingSign::Predicted),
            "the sign rule matters"
        );
        // Undamped, v1 − v0 = F dt/m with F = Σ_i f − Σ_j f.
        let mut v1 = v.clone();
        let c = ParticleChunk {
            first: 0,
            s: &mut s.clone(),
            v: &mut v1,
            w: &mut w.clone(),
            mass: &mass,
            inertia: &inertia,
            kick: &kick,
        };
        particle_chunk(SimdLevel::best(), c, &gather(0.0, DampingSign::HalfStep));
        for p in 0..n {
            let f: Vec3 = ends
                .iter()
                .zip(&out)
                .map(|(&(i, j), o)| {
                    (if i as usize == p {
                        o.force
                    } else {
                        Vec3::zeros()
                    }) - (if j as usize == p {
                        o.force
                    } else {
                        Vec3::zeros()
                    })
                })
                .sum();
            let dv = (v1[p] - v[p]) / kick[p][0];
            assert!((dv - f).norm() <= 1e-9 * (1.0 + f.norm()), "particle {p}");
        }
    }
}
