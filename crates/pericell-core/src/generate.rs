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
//!    `−ε̇_max · clamp(1 − p/p_c, 0, 1)`, until the packing carries `p_c`,
//!    the pressure of a mean overlap `compaction_overlap` (10⁻² r, well past
//!    jamming), estimated as `p = z N δ̄ / (3V)` with `z = 6`, the
//!    coordination of a frictionless jammed packing. It then relaxes at that
//!    size; if it turns out loose (the pressure was dynamic), compaction
//!    resumes. Frictionless spheres compressed this way jam near random close
//!    packing (φ ≈ 0.635 for equal spheres at the default rate; slower is
//!    denser).
//! 3. **Relaxation**: affine expansions towards the target mean overlap
//!    (each aiming at a fifth of the current overlap, since a stretch `e`
//!    lowers every overlap by about `2 e r`), each followed by a FIRE
//!    minimization at a fixed cell; a step that unjams the packing is undone
//!    halfway. It ends at a mean overlap within 1.5× `target_overlap`
//!    (2·10⁻⁴ r), minimized until the unbalanced force (mean |ΣF| per sphere
//!    over the mean contact force) is below `force_tolerance`.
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
    /// Mean overlap over touching pairs (relative to `r`) at the end of the
    /// compaction, well past jamming. Default 10⁻².
    pub compaction_overlap: f64,
    /// Mean overlap over touching pairs (relative to `r`) that the
    /// relaxation aims at. Default 2·10⁻⁴.
    pub target_overlap: f64,
    /// Largest cell strain per step during compaction (slower compaction packs denser). Default 10⁻⁴.
    pub max_strain_per_step: f64,
    /// Unbalanced-force ratio that ends the relaxation. Default 10⁻² (the bonds of a
    /// model are created stress-free, so residual contact forces do not matter).
    pub force_tolerance: f64,
    /// Step limit of each phase. Default 400 000.
    pub max_steps: usize,
}

impl Default for CompactionParams {
    fn default() -> Self {
        Self {
            initial_fraction: 0.3,
            compaction_overlap: 1e-2,
            target_overlap: 2e-4,
            max_strain_per_step: 1e-4,
            force_tolerance: 1e-2,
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

impl CompactionParams {
    fn validate(&self) -> Result<(), CoreError> {
        let bad = |name, value, reason| {
            Err(CoreError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !(self.initial_fraction > 0.0 && self.initial_fraction < 0.6) {
            return bad(
                "initial_fraction",
                self.initial_fraction,
                "must be in (0, 0.6)",
            );
        }
        if !(self.target_overlap > 0.0 && self.target_overlap < self.compaction_overlap) {
            return bad(
                "target_overlap",
                self.target_overlap,
                "must be positive and below compaction_overlap",
            );
        }
        if !(self.compaction_overlap > 0.0 && self.compaction_overlap < 0.1) {
            return bad(
                "compaction_overlap",
                self.compaction_overlap,
                "must be in (0, 0.1) mean radii",
            );
        }
        if !(self.max_strain_per_step > 0.0 && self.max_strain_per_step < 0.01) {
            return bad(
                "max_strain_per_step",
                self.max_strain_per_step,
                "must be in (0, 0.01)",
            );
        }
        if !(self.force_tolerance > 0.0 && self.force_tolerance.is_finite()) {
            return bad("force_tolerance", self.force_tolerance, "must be positive");
        }
        Ok(())
    }
}

impl PackingSpec {
    fn validate(&self) -> Result<(), CoreError> {
        crate::resources::check_particles(self.particles as f64, 1.0)?;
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
/// Unbalanced-force ratio of the intermediate minimizations.
const ROUGH: f64 = 2e-2;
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
    /// The initial cloud: spheres of radii `rho` at uniform random centres
    /// in a cube of packing fraction `initial_fraction`, at rest.
    fn cloud(
        spec: &PackingSpec,
        params: &CompactionParams,
        rho: Vec<f64>,
    ) -> Result<Self, CoreError> {
        let n = spec.particles;
        let rho_max = rho.iter().cloned().fold(0.0, f64::max);
        let mass: Vec<f64> = rho.iter().map(|r| r.powi(3)).collect();
        let solid: f64 = rho
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .sum();
        let edge = (solid / params.initial_fraction).cbrt();
        // The jammed cell must stay wider than twice the Verlet cutoff.
        if (solid / 0.7).cbrt() <= 2.0 * (2.0 * rho_max + SKIN) {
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
        Ok(Compactor {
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
        })
    }

    /// The mean stress of a jammed packing of mean overlap `overlap`:
    /// `p = z N δ̄ / (3V)`, `z = 6` (isostatic frictionless coordination).
    fn pressure_for(&self, overlap: f64) -> f64 {
        6.0 * self.rho.len() as f64 * overlap / (3.0 * self.volume())
    }

    /// The pressure below which the packing counts as unjammed: 2 % of the
    /// pressure at the target overlap.
    fn pressure_floor(&self, target_overlap: f64) -> f64 {
        0.02 * self.pressure_for(target_overlap)
    }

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
                    // Branch-free: touching or not is a coin flip for the
                    // branch predictor, and mispredictions cost more than a sqrt.
                    let d = b.norm();
                    let delta = (rho[i] + rho[j] - d).max(0.0);
                    c.force -= b * (delta / d);
                    c.virial += delta * d;
                    c.overlap += delta;
                    c.contacts += (delta > 0.0) as u32;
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
        // P = F·v, |F|², |v|² in one pass over fixed chunks.
        let sums: Vec<[f64; 3]> = out
            .par_chunks(CHUNK)
            .zip(self.v.par_chunks(CHUNK))
            .map(|(o, v)| {
                o.iter().zip(v).fold([0.0; 3], |a, (c, v)| {
                    [
                        a[0] + c.force.dot(v),
                        a[1] + c.force.norm_squared(),
                        a[2] + v.norm_squared(),
                    ]
                })
            })
            .collect();
        let [power, f2, v2] = sums
            .iter()
            .fold([0.0; 3], |a, s| [a[0] + s[0], a[1] + s[1], a[2] + s[2]]);
        let edge = self.edge;
        let (a, mix, restart) = if power > 0.0 {
            fire.n_positive += 1;
            let mix = if f2 > 0.0 {
                fire.alpha * (v2 / f2).sqrt()
            } else {
                0.0
            };
            let a = fire.alpha;
            if fire.n_positive > FIRE_DELAY {
                fire.dt = (fire.dt * 1.1).min(fire.dt_max);
                fire.alpha *= 0.99;
            }
            (a, mix, false)
        } else {
            fire.n_positive = 0;
            fire.dt = (fire.dt * 0.5).max(fire.dt_min);
            fire.alpha = FIRE_ALPHA0;
            (0.0, 0.0, true)
        };
        let dt = fire.dt;
        let (mass, built) = (&self.mass, &self.s_built);
        let disp: Vec<f64> = self
            .s
            .par_chunks_mut(CHUNK)
            .zip(self.v.par_chunks_mut(CHUNK))
            .zip(out.par_chunks(CHUNK).zip(mass.par_chunks(CHUNK)))
            .zip(built.par_chunks(CHUNK))
            .map(|(((s, v), (o, m)), b)| {
                let mut dmax = 0.0f64;
                for i in 0..s.len() {
                    if restart {
                        // Uphill: step back half a step and stop.
                        s[i] -= v[i] * (0.5 * dt / edge);
                        v[i] = Vec3::zeros();
                    } else {
                        v[i] = v[i] * (1.0 - a) + o[i].force * mix;
                    }
                    v[i] += o[i].force * (dt / m[i]);
                    s[i] += v[i] * (dt / edge);
                    dmax = dmax.max((s[i] - b[i]).norm());
                }
                dmax
            })
            .collect();
        disp.iter().cloned().fold(0.0, f64::max)
    }

    /// Mean overlap over touching pairs and touching pairs per sphere.
    fn contact_state(&self) -> (f64, f64) {
        let osum = det_sum(&self.out, |c| c.overlap);
        let contacts = det_sum(&self.out, |c| c.contacts as f64);
        let mean = if contacts > 0.0 { osum / contacts } else { 0.0 };
        (mean, contacts / self.out.len() as f64)
    }

    /// Scale the cube by `1 + strain` (affine: fractional coordinates kept).
    fn scale(&mut self, strain: f64) -> Result<(), CoreError> {
        self.edge *= 1.0 + strain;
        if !self.edge.is_finite() || self.edge <= 0.0 {
            return Err(CoreError::NonFinite("cell size during compaction".into()));
        }
        Ok(())
    }

    /// FIRE at a fixed cell until the unbalanced-force ratio is below `tol`
    /// (checked every few steps) or the packing comes apart (pressure below
    /// `p_floor`). Returns the steps taken and the final ratio.
    fn minimize(
        &mut self,
        fire: &mut Fire,
        tol: f64,
        p_floor: f64,
        max_steps: usize,
    ) -> Result<(usize, f64), CoreError> {
        fire.reset();
        self.v.iter_mut().for_each(|v| *v = Vec3::zeros());
        let mut step = 0;
        loop {
            self.forces();
            if step % 10 == 0 {
                let unb = self.unbalanced();
                if !unb.is_finite() {
                    return Err(CoreError::NonFinite("forces during relaxation".into()));
                }
                if unb < tol || step >= max_steps || self.pressure() < p_floor {
                    return Ok((step, unb));
                }
            }
            let disp = self.fire_step(fire);
            if self.needs_rebuild(disp) {
                self.rebuild()?;
            }
            step += 1;
        }
    }
}

impl Fire {
    fn new(dt0: f64) -> Self {
        Self {
            dt: dt0,
            dt_max: 4.0 * dt0,
            dt_min: 0.02 * dt0,
            alpha: FIRE_ALPHA0,
            n_positive: 0,
        }
    }

    fn reset(&mut self) {
        self.dt = 0.25 * self.dt_max;
        self.alpha = FIRE_ALPHA0;
        self.n_positive = 0;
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
    params.validate()?;
    let rho = reduced_radii(spec);
    let rho_min = rho.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut c = Compactor::cloud(spec, params, rho)?;
    // Stable time step of the lightest sphere (contact stiffness 1).
    let mut fire = Fire::new(0.1 * rho_min.powf(1.5));
    c.rebuild()?;
    // The minimizations between compaction runs count as relaxation.
    let (compaction_steps, relaxation_steps) = compact(&mut c, &mut fire, params, progress)?;
    let (relaxation_steps, unbalanced) =
        relax(&mut c, &mut fire, params, progress, relaxation_steps)?;
    c.rebuild()?; // wraps and sorts by bin for locality downstream
    into_packing(
        &c,
        spec.radius,
        compaction_steps,
        relaxation_steps,
        unbalanced,
    )
}

/// Radii in mean radii: uniform in `1 ± p`, rescaled so that their mean is
/// exactly 1 (lengths of the protocol are in mean radii).
fn reduced_radii(spec: &PackingSpec) -> Vec<f64> {
    let (n, p) = (spec.particles, spec.polydispersity);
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
    let mean = rho.iter().sum::<f64>() / n as f64;
    rho.iter().map(|r| r / mean).collect()
}

/// Phase 1: dynamic compaction past jamming, to the overlap
/// `compaction_overlap`, after the random cloud's chance overlaps have been
/// pushed apart. The pressure during fast compaction is partly dynamic: if
/// the minimized packing turns out loose, compaction resumes. Returns the
/// compaction steps and the steps of the minimizations in between.
fn compact(
    c: &mut Compactor,
    fire: &mut Fire,
    params: &CompactionParams,
    progress: &mut dyn FnMut(&GenerationProgress),
) -> Result<(usize, usize), CoreError> {
    let target = params.target_overlap;
    let floor = 0.05 * c.pressure_floor(target);
    let (mut step, _) = c.minimize(fire, 1e-2, floor, params.max_steps)?;
    let mut relaxation_steps = 0;
    loop {
        step = shrink_under_servo(c, fire, params, step, progress)?;
        let f = c.pressure_floor(target);
        let (st, _) = c.minimize(fire, ROUGH, f, params.max_steps)?;
        relaxation_steps += st;
        if c.pressure() >= f || step >= params.max_steps {
            return Ok((step, relaxation_steps));
        }
    }
}

/// Shrinks the cell under the pressure servo, from compaction step `step`,
/// until the packing carries 95 % of the compaction pressure (or the step
/// limit); returns the step reached.
fn shrink_under_servo(
    c: &mut Compactor,
    fire: &mut Fire,
    params: &CompactionParams,
    mut step: usize,
    progress: &mut dyn FnMut(&GenerationProgress),
) -> Result<usize, CoreError> {
    loop {
        c.forces();
        let pr = c.pressure() / c.pressure_for(params.compaction_overlap);
        if step.is_multiple_of(250) {
            progress(&GenerationProgress {
                phase: Phase::Compaction,
                step,
                packing_fraction: c.packing_fraction(),
                pressure_ratio: pr,
                unbalanced: c.unbalanced(),
            });
        }
        if pr >= 0.95 || step >= params.max_steps {
            return Ok(step);
        }
        let disp = c.fire_step(fire);
        c.scale(-params.max_strain_per_step * (1.0 - pr).clamp(0.0, 1.0))?;
        if c.needs_rebuild(disp) {
            c.rebuild()?;
        }
        step += 1;
    }
}

/// Phase 2: minimize, then expand affinely towards the target mean overlap
/// and minimize again, until the packing is jammed within 1.5× the target
/// (or after 40 rounds); then minimize to `force_tolerance`. `steps` are
/// the relaxation steps so far; returns them with this phase's added, and
/// the final unbalanced-force ratio.
fn relax(
    c: &mut Compactor,
    fire: &mut Fire,
    params: &CompactionParams,
    progress: &mut dyn FnMut(&GenerationProgress),
    mut steps: usize,
) -> Result<(usize, f64), CoreError> {
    let target = params.target_overlap;
    let mut expansion = Expansion::new(c.edge);
    let mut rounds = 0;
    loop {
        let f = c.pressure_floor(target);
        let (st, unbalanced) = c.minimize(fire, ROUGH, f, params.max_steps)?;
        steps += st;
        let (overlap, _) = c.contact_state();
        let jammed = c.pressure() >= f;
        progress(&GenerationProgress {
            phase: Phase::Relaxation,
            step: steps,
            packing_fraction: c.packing_fraction(),
            pressure_ratio: c.pressure() / c.pressure_for(target),
            unbalanced,
        });
        rounds += 1;
        if jammed && overlap <= 1.5 * target || rounds > 40 {
            break;
        }
        expansion.step(c, jammed, overlap, target)?;
        c.rebuild()?;
    }
    // Stop early should the packing come apart (it then has no overlaps).
    let f = 0.01 * c.pressure_floor(target);
    let (st, unbalanced) = c.minimize(fire, params.force_tolerance, f, params.max_steps)?;
    Ok((steps + st, unbalanced))
}

/// The affine expansions of the relaxation: a step that unjams the packing
/// is halved and retried from the compressed side.
struct Expansion {
    /// Cell edge at the last jammed state.
    last_jammed_edge: f64,
    /// Factor of the expansion steps, halved at every unjamming.
    shrink: f64,
}

impl Expansion {
    fn new(edge: f64) -> Self {
        Self {
            last_jammed_edge: edge,
            shrink: 1.0,
        }
    }

    /// Expands a jammed packing of mean overlap `overlap` towards
    /// `target`, or takes an unjammed one back halfway.
    fn step(
        &mut self,
        c: &mut Compactor,
        jammed: bool,
        overlap: f64,
        target: f64,
    ) -> Result<(), CoreError> {
        if jammed {
            self.last_jammed_edge = c.edge;
            // Aim at a fifth of the way down (or the target), in log steps;
            // an affine stretch e lowers every overlap by about 2 e ρ̄.
            let aim = (overlap / 5.0).max(0.75 * target);
            c.scale(self.shrink * (overlap - aim) / 2.0)
        } else {
            // Unjammed: go back halfway to the last jammed size.
            self.shrink *= 0.5;
            let e = c.edge;
            c.scale((0.5 * (self.last_jammed_edge + e)) / e - 1.0)
        }
    }
}

/// The packing in metres (mean radius `r`) and the report of the
/// generation.
fn into_packing(
    c: &Compactor,
    r: f64,
    compaction_steps: usize,
    relaxation_steps: usize,
    unbalanced: f64,
) -> Result<(Packing, GenerationReport), CoreError> {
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
        // The quality targets of the foundation issue, at N = 2000.
        let (pk, rep) =
            generate_packing(&spec(2000, 1, 0.0), &Default::default(), &mut |_| {}).unwrap();
        assert_eq!(pk.len(), 2000);
        assert!(rep.packing_fraction >= 0.63, "φ = {}", rep.packing_fraction);
        assert!(
            rep.overlaps.mean < 1e-3,
            "mean overlap {}",
            rep.overlaps.mean
        );
        assert!(rep.overlaps.max < 1e-2, "max overlap {}", rep.overlaps.max);
        let net = BondNetwork::build(&pk, 1.5).unwrap();
        let st = net.stats(&pk);
        assert!(
            st.fabric_anisotropy < 0.03,
            "fabric {}",
            st.fabric_anisotropy
        );
        assert!(st.underbonded_particles.is_empty());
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
            crate::with_threads(threads, || {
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
