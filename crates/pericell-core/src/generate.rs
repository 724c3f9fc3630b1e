//! Dense random sphere packings by dynamic compaction (paper §2).
//!
//! The protocol, in reduced units (lengths in mean radii, contact stiffness
//! `k = 1`, mass `m_i = ρ_i³`):
//!
//! 1. **Cloud**: centres uniform in a periodic cube at a low packing
//!    fraction (`initial_fraction`); radii uniform in `r (1 ± p)`.
//! 2. **Compaction**: frictionless soft spheres, harmonic repulsion
//!    `F = k δ` on overlaps `δ = r_i + r_j − d`, strongly damped by FIRE
//!    (fast inertial relaxation). The cube shrinks affinely under a servo on
//!    the mean stress `p = (1/3V) Σ_c F_c d_c`: its strain per step is
//!    `−ε̇_max · clamp(1 − p/p*, −1, 1)`, so it shrinks while the packing is
//!    loose and stops when the skeleton carries the target pressure `p*`.
//!    `p*` is chosen from the target mean overlap `δ̄*` as `p* = z N δ̄*/(3V)`
//!    with `z = 6`, the coordination of a frictionless jammed packing.
//!    Frictionless spheres compressed this way jam near random close packing
//!    (φ ≈ 0.64 for equal spheres).
//! 3. **Relaxation**: the cell is held and FIRE minimizes the contact energy
//!    until the unbalanced force (mean |ΣF| per sphere over the mean contact
//!    force) is below `force_tolerance`, leaving a nearly stress-free packing
//!    with overlaps of order `δ̄*`.
//!
//! The force loop runs over a Verlet list built from a cell list (cost linear
//! in N), in parallel per sphere with each sphere summing its own contacts in
//! a fixed order, and every global sum uses fixed chunks, so the result is
//! bitwise the same for any thread count.

use crate::{
    neighbors::CellList,
    packing::OverlapStats,
    rng::{RandomStream, Stream},
    CoreError, Packing, PeriodicCell, Vec3,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What to generate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingSpec {
    /// Number of spheres.
    pub particles: usize,
    /// Mean radius `r` (m).
    pub radius: f64,
    /// Relative half-width `p` of the uniform radius distribution
    /// `r (1 ± p)`; 0 for equal spheres, at most 0.5.
    pub polydispersity: f64,
    /// Seed of the random streams.
    pub seed: u64,
}

/// Parameters of the compaction protocol (reduced units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompactionParams {
    /// Packing fraction of the initial random cloud. Default 0.3.
    pub initial_fraction: f64,
    /// Target mean overlap over touching pairs, relative to `r`; sets the
    /// servo pressure. Default 2·10⁻⁴.
    pub target_overlap: f64,
    /// Largest cell strain per step during compaction. Default 2·10⁻⁴.
    pub max_strain_per_step: f64,
    /// Unbalanced-force ratio that ends the relaxation. Default 10⁻⁴.
    pub force_tolerance: f64,
    /// Step limit of each phase. Default 400 000.
    pub max_steps: usize,
}

impl Default for CompactionParams {
    fn default() -> Self {
        Self {
            initial_fraction: 0.3,
            target_overlap: 2e-4,
            max_strain_per_step: 2e-4,
            force_tolerance: 1e-4,
            max_steps: 400_000,
        }
    }
}

/// Phase of the generator, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// The cell shrinks under the pressure servo.
    Compaction,
    /// The cell is held and the energy minimized.
    Relaxation,
}

/// Progress of a generation, reported every few hundred steps.
#[derive(Debug, Clone, Copy)]
pub struct GenerationProgress {
    /// Current phase.
    pub phase: Phase,
    /// Steps done in this phase.
    pub step: usize,
    /// Current packing fraction.
    pub packing_fraction: f64,
    /// Mean stress over the servo's target.
    pub pressure_ratio: f64,
    /// Unbalanced-force ratio.
    pub unbalanced: f64,
}

/// What the generator did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationReport {
    /// Steps of the compaction phase.
    pub compaction_steps: usize,
    /// Steps of the relaxation phase.
    pub relaxation_steps: usize,
    /// Verlet list rebuilds.
    pub neighbor_rebuilds: usize,
    /// Final packing fraction.
    pub packing_fraction: f64,
    /// Final unbalanced-force ratio.
    pub unbalanced: f64,
    /// Overlaps of the final packing (relative to `r`).
    pub overlaps: OverlapStats,
}

impl PackingSpec {
    fn validate(&self) -> Result<(), CoreError> {
        if self.particles < 2 {
            return Err(CoreError::InvalidParameter {
                name: "particles",
                value: self.particles as f64,
                reason: "a packing needs at least 2 spheres",
            });
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(CoreError::InvalidParameter {
                name: "radius",
                value: self.radius,
                reason: "must be positive (metres)",
            });
        }
        if !(0.0..=0.5).contains(&self.polydispersity) {
            return Err(CoreError::InvalidParameter {
                name: "polydispersity",
                value: self.polydispersity,
                reason: "must be in [0, 0.5] (relative half-width of the radius distribution)",
            });
        }
        Ok(())
    }
}

/// FIRE parameters (Bitzek et al. 2006), in reduced time units.
struct Fire {
    dt: f64,
    dt_max: f64,
    dt_min: f64,
    alpha: f64,
    n_positive: usize,
}

const FIRE_ALPHA0: f64 = 0.1;
const FIRE_DELAY: usize = 5;
const CHUNK: usize = 2048;
/// Verlet skin in mean radii.
const SKIN: f64 = 0.3;

/// Per-sphere result of the force loop.
#[derive(Clone, Copy, Default)]
struct Contact {
    force: Vec3,
    /// `Σ δ d` over this sphere's contacts (twice its share of the virial).
    virial: f64,
    /// `Σ δ` over this sphere's contacts.
    overlap: f64,
    contacts: u32,
}

struct Compactor {
    rho: Vec<f64>,
    mass: Vec<f64>,
    /// Fractional coordinates, unwrapped between list rebuilds.
    s: Vec<Vec3>,
    s_built: Vec<Vec3>,
    v: Vec<Vec3>,
    out: Vec<Contact>,
    edge: f64,
    edge_built: f64,
    rho_max: f64,
    nb_start: Vec<u32>,
    nb_j: Vec<u32>,
    nb_k: Vec<[i8; 3]>,
    rebuilds: usize,
}

/// Deterministic parallel sum: fixed chunks summed in order.
fn det_sum<T: Sync>(items: &[T], f: impl Fn(&T) -> f64 + Sync) -> f64 {
    let partial: Vec<f64> = items
        .par_chunks(CHUNK)
        .map(|c| c.iter().map(&f).sum::<f64>())
        .collect();
    partial.iter().sum()
}

impl Compactor {
    fn volume(&self) -> f64 {
        self.edge.powi(3)
    }

    fn solid_volume(&self) -> f64 {
        self.rho
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .sum()
    }

    fn packing_fraction(&self) -> f64 {
        self.solid_volume() / self.volume()
    }

    /// Wrap, sort spheres by cell-list bin (memory locality) and rebuild the
    /// Verlet list with cutoff `2 ρ_max + skin`.
    fn rebuild(&mut self) -> Result<(), CoreError> {
        let cut = 2.0 * self.rho_max + SKIN;
        let cell = PeriodicCell::cube(self.edge)?;
        for s in &mut self.s {
            *s = PeriodicCell::wrap_fractional(s);
        }
        let list = CellList::new(&cell, &self.s, cut)?;
        let order: Vec<u32> = list.bin_order().to_vec();
        let perm = |v: &Vec<Vec3>| order.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
        self.s = perm(&self.s);
        self.v = perm(&self.v);
        self.rho = order.iter().map(|&i| self.rho[i as usize]).collect();
        self.mass = order.iter().map(|&i| self.mass[i as usize]).collect();
        let list = CellList::new(&cell, &self.s, cut)?;
        let (s, edge) = (&self.s, self.edge);
        let per: Vec<Vec<(u32, [i8; 3])>> = (0..s.len())
            .into_par_iter()
            .map(|i| {
                let mut nb = Vec::with_capacity(16);
                list.for_each_candidate(i, |j, k| {
                    if j == i && k == [0, 0, 0] {
                        return;
                    }
                    let d = edge * (s[j] + Vec3::new(k[0] as f64, k[1] as f64, k[2] as f64) - s[i]);
                    if d.norm_squared() < cut * cut {
                        nb.push((j as u32, [k[0] as i8, k[1] as i8, k[2] as i8]));
                    }
                });
                nb
            })
            .collect();
        self.nb_start.clear();
        self.nb_j.clear();
        self.nb_k.clear();
        self.nb_start.push(0);
        for nb in per {
            for (j, k) in nb {
                self.nb_j.push(j);
                self.nb_k.push(k);
            }
            self.nb_start.push(self.nb_j.len() as u32);
        }
        self.s_built = self.s.clone();
        self.edge_built = self.edge;
        self.rebuilds += 1;
        Ok(())
    }

    /// Whether a pair outside the list could now touch.
    fn needs_rebuild(&self, max_frac_disp: f64) -> bool {
        let cut = 2.0 * self.rho_max + SKIN;
        let lambda = self.edge / self.edge_built;
        lambda * cut - 2.0 * self.edge * max_frac_disp <= 2.0 * self.rho_max + 1e-9
    }

    fn forces(&mut self) {
        let (s, rho, edge) = (&self.s, &self.rho, self.edge);
        let (st, nj, nk) = (&self.nb_start, &self.nb_j, &self.nb_k);
        (0..s.len())
            .into_par_iter()
            .map(|i| {
                let mut c = Contact::default();
                let si = s[i];
                for n in st[i] as usize..st[i + 1] as usize {
                    let j = nj[n] as usize;
                    let k = nk[n];
                    let b = edge * (s[j] + Vec3::new(k[0] as f64, k[1] as f64, k[2] as f64) - si);
                    let reach = rho[i] + rho[j];
                    let d2 = b.norm_squared();
                    if d2 < reach * reach {
                        let d = d2.sqrt();
                        let delta = reach - d;
                        c.force -= b * (delta / d);
                        c.virial += delta * d;
                        c.overlap += delta;
                        c.contacts += 1;
                    }
                }
                c
            })
            .collect_into_vec(&mut self.out);
    }

    /// Mean stress `p = Σ_c F_c d_c / (3V)` (each contact seen twice).
    fn pressure(&self) -> f64 {
        det_sum(&self.out, |c| c.virial) / (6.0 * self.volume())
    }

    /// Mean |ΣF| per sphere over the mean contact force.
    fn unbalanced(&self) -> f64 {
        let fsum = det_sum(&self.out, |c| c.force.norm());
        let osum = det_sum(&self.out, |c| c.overlap);
        let contacts = det_sum(&self.out, |c| c.contacts as f64);
        if osum <= 0.0 || contacts <= 0.0 {
            return 0.0;
        }
        (fsum / self.out.len() as f64) / (osum / contacts)
    }

    /// One FIRE step after `forces()`; returns the largest fractional
    /// displacement since the last list build.
    fn fire_step(&mut self, fire: &mut Fire) -> f64 {
        let out = &self.out;
        let pv: Vec<f64> = out
            .par_chunks(CHUNK)
            .zip(self.v.par_chunks(CHUNK))
            .map(|(o, v)| o.iter().zip(v).map(|(c, v)| c.force.dot(v)).sum::<f64>())
            .collect();
        let power: f64 = pv.iter().sum();
        let f2 = det_sum(out, |c| c.force.norm_squared());
        let v2 = det_sum(&self.v, |v| v.norm_squared());
        let (edge, dt) = (self.edge, fire.dt);
        if power > 0.0 {
            let mix = if f2 > 0.0 {
                fire.alpha * (v2 / f2).sqrt()
            } else {
                0.0
            };
            let a = fire.alpha;
            self.v
                .par_iter_mut()
                .zip(out.par_iter())
                .for_each(|(v, c)| *v = *v * (1.0 - a) + c.force * mix);
            fire.n_positive += 1;
            if fire.n_positive > FIRE_DELAY {
                fire.dt = (fire.dt * 1.1).min(fire.dt_max);
                fire.alpha *= 0.99;
            }
        } else {
            fire.n_positive = 0;
            fire.dt = (fire.dt * 0.5).max(fire.dt_min);
            fire.alpha = FIRE_ALPHA0;
            self.s
                .par_iter_mut()
                .zip(self.v.par_iter_mut())
                .for_each(|(s, v)| {
                    *s -= *v * (0.5 * dt / edge);
                    *v = Vec3::zeros();
                });
        }
        let dt = fire.dt;
        let (mass, built) = (&self.mass, &self.s_built);
        let disp: Vec<f64> = self
            .s
            .par_iter_mut()
            .zip(self.v.par_iter_mut())
            .zip(out.par_iter().zip(mass.par_iter()))
            .zip(built.par_iter())
            .map(|(((s, v), (c, m)), b)| {
                *v += c.force * (dt / m);
                *s += *v * (dt / edge);
                (*s - *b).norm()
            })
            .collect();
        disp.iter().cloned().fold(0.0, f64::max)
    }
}

/// Generate a dense random packing. `progress` is called every few hundred
/// steps. The result is the same for a given spec and parameters whatever
/// the number of threads.
pub fn generate_packing(
    spec: &PackingSpec,
    params: &CompactionParams,
    progress: &mut dyn FnMut(&GenerationProgress),
) -> Result<(Packing, GenerationReport), CoreError> {
    spec.validate()?;
    if !(params.initial_fraction > 0.0 && params.initial_fraction < 0.6) {
        return Err(CoreError::InvalidParameter {
            name: "initial_fraction",
            value: params.initial_fraction,
            reason: "must be in (0, 0.6)",
        });
    }
    if !(params.target_overlap > 0.0 && params.target_overlap < 0.1) {
        return Err(CoreError::InvalidParameter {
            name: "target_overlap",
            value: params.target_overlap,
            reason: "must be in (0, 0.1) mean radii",
        });
    }
    let n = spec.particles;
    let p = spec.polydispersity;
    let mut rr = RandomStream::new(spec.seed, Stream::Radii);
    let rho: Vec<f64> = (0..n)
        .map(|_| {
            if p > 0.0 {
                rr.uniform_in(1.0 - p, 1.0 + p)
            } else {
                1.0
            }
        })
        .collect();
    // Rescale so the mean radius is exactly 1.
    let mean = rho.iter().sum::<f64>() / n as f64;
    let rho: Vec<f64> = rho.iter().map(|r| r / mean).collect();
    let rho_max = rho.iter().cloned().fold(0.0, f64::max);
    let rho_min = rho.iter().cloned().fold(f64::INFINITY, f64::min);
    let mass: Vec<f64> = rho.iter().map(|r| r.powi(3)).collect();
    let solid: f64 = rho
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let edge = (solid / params.initial_fraction).cbrt();
    if edge <= 2.0 * (2.0 * rho_max + SKIN) {
        return Err(CoreError::InvalidParameter {
            name: "particles",
            value: n as f64,
            reason: "too few spheres for a periodic cell; use at least 50",
        });
    }
    let mut rp = RandomStream::new(spec.seed, Stream::Positions);
    let s: Vec<Vec3> = (0..n)
        .map(|_| Vec3::new(rp.uniform(), rp.uniform(), rp.uniform()))
        .collect();
    let mut c = Compactor {
        rho,
        mass,
        s_built: s.clone(),
        s,
        v: vec![Vec3::zeros(); n],
        out: Vec::with_capacity(n),
        edge,
        edge_built: edge,
        rho_max,
        nb_start: Vec::new(),
        nb_j: Vec::new(),
        nb_k: Vec::new(),
        rebuilds: 0,
    };
    // Stable time step of the stiffest, lightest sphere with ~12 contacts.
    let dt0 = 0.1 * rho_min.powf(1.5);
    let mut fire = Fire {
        dt: dt0,
        dt_max: 4.0 * dt0,
        dt_min: 0.02 * dt0,
        alpha: FIRE_ALPHA0,
        n_positive: 0,
    };
    c.rebuild()?;
    let z = 6.0;
    let target = |c: &Compactor| z * n as f64 * params.target_overlap / (3.0 * c.volume());

    // Compaction under the pressure servo.
    let mut step = 0;
    let mut settled = 0;
    loop {
        c.forces();
        let pr = c.pressure() / target(&c);
        let unb = c.unbalanced();
        if step % 250 == 0 {
            progress(&GenerationProgress {
                phase: Phase::Compaction,
                step,
                packing_fraction: c.packing_fraction(),
                pressure_ratio: pr,
                unbalanced: unb,
            });
        }
        if (pr - 1.0).abs() < 0.05 && unb < 0.05 {
            settled += 1;
            if settled > 50 {
                break;
            }
        } else {
            settled = 0;
        }
        if step >= params.max_steps {
            break;
        }
        let disp = c.fire_step(&mut fire);
        let strain = -params.max_strain_per_step * (1.0 - pr).clamp(-1.0, 1.0);
        c.edge *= 1.0 + strain;
        if !c.edge.is_finite() {
            return Err(CoreError::NonFinite("cell size during compaction".into()));
        }
        if c.needs_rebuild(disp) {
            c.rebuild()?;
        }
        step += 1;
    }
    let compaction_steps = step;

    // Relaxation at a fixed cell.
    fire.dt = dt0;
    fire.alpha = FIRE_ALPHA0;
    fire.n_positive = 0;
    c.v.iter_mut().for_each(|v| *v = Vec3::zeros());
    let mut step = 0;
    let unbalanced = loop {
        c.forces();
        let unb = c.unbalanced();
        if step % 250 == 0 {
            progress(&GenerationProgress {
                phase: Phase::Relaxation,
                step,
                packing_fraction: c.packing_fraction(),
                pressure_ratio: c.pressure() / target(&c),
                unbalanced: unb,
            });
        }
        if unb < params.force_tolerance || step >= params.max_steps {
            break unb;
        }
        let disp = c.fire_step(&mut fire);
        if c.needs_rebuild(disp) {
            c.rebuild()?;
        }
        step += 1;
    };
    let relaxation_steps = step;
    c.rebuild()?; // wraps and sorts by bin for locality downstream

    let r = spec.radius;
    let cell = PeriodicCell::cube(c.edge * r)?;
    let positions: Vec<Vec3> = c.s.iter().map(|s| s * (c.edge * r)).collect();
    let radii: Vec<f64> = c.rho.iter().map(|x| x * r).collect();
    let packing = Packing::new(cell, positions, radii)?;
    let overlaps = packing.overlaps()?;
    let report = GenerationReport {
        compaction_steps,
        relaxation_steps,
        neighbor_rebuilds: c.rebuilds,
        packing_fraction: packing.packing_fraction(),
        unbalanced,
        overlaps,
    };
    Ok((packing, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BondNetwork;

    fn spec(n: usize, seed: u64, p: f64) -> PackingSpec {
        PackingSpec {
            particles: n,
            radius: 1e-3,
            polydispersity: p,
            seed,
        }
    }

    #[test]
    fn dense_isotropic_and_nearly_stress_free() {
        let (pk, rep) =
            generate_packing(&spec(1000, 1, 0.0), &Default::default(), &mut |_| {}).unwrap();
        assert_eq!(pk.len(), 1000);
        assert!(
            rep.packing_fraction >= 0.625,
            "φ = {}",
            rep.packing_fraction
        );
        assert!(
            rep.overlaps.mean < 1e-3,
            "mean overlap {}",
            rep.overlaps.mean
        );
        assert!(rep.overlaps.max < 1e-2, "max overlap {}", rep.overlaps.max);
        let net = BondNetwork::build(&pk, 1.5).unwrap();
        let st = net.stats(&pk);
        assert!(
            st.fabric_anisotropy < 0.05,
            "fabric {}",
            st.fabric_anisotropy
        );
        assert!((pk.mean_radius() - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn polydisperse_radii_span_the_range() {
        let (pk, rep) =
            generate_packing(&spec(300, 4, 0.3), &Default::default(), &mut |_| {}).unwrap();
        let rmin = pk.radii().iter().cloned().fold(1.0, f64::min);
        assert!(rmin > 0.69e-3 && pk.max_radius() < 1.31e-3);
        assert!(rep.packing_fraction > 0.6, "φ = {}", rep.packing_fraction);
    }

    #[test]
    fn deterministic_across_thread_counts() {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    generate_packing(&spec(400, 9, 0.1), &Default::default(), &mut |_| {})
                        .unwrap()
                        .0
                })
        };
        let a = run(1);
        let b = run(2);
        assert_eq!(a, b);
        let c = generate_packing(&spec(400, 10, 0.1), &Default::default(), &mut |_| {}).unwrap();
        assert_ne!(a, c.0, "another seed gives another packing");
    }

    #[test]
    fn refuses_impossible_specs() {
        for s in [spec(1, 1, 0.0), spec(100, 1, 0.7), spec(10, 1, 0.0)] {
            assert!(generate_packing(&s, &Default::default(), &mut |_| {}).is_err());
        }
        let mut bad = spec(100, 1, 0.0);
        bad.radius = -1.0;
        assert!(generate_packing(&bad, &Default::default(), &mut |_| {}).is_err());
    }
}
