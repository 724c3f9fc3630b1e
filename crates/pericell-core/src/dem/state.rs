//! Engine state (particles as struct-of-arrays, bonds sorted by particle)
//! and the scratch buffers of one step, kept apart. The forms of one bond
//! are in `dem::bond`; the public ones are re-exported here.

pub use super::bond::{BondData, BondOut};
use super::bond::{BondGeom, BondHist};
use super::lanes::LANES;
use super::order::Numbering;
use super::sweep::SweepPlan;
use crate::{BondNetwork, Vec3};
use serde::{Deserialize, Serialize};

/// Particles, struct-of-arrays.
///
/// Fractional positions `s` are never wrapped in the state: bond image
/// shifts refer to the unwrapped `s`, so the branch `H (s_j + k − s_i)`
/// stays exact; wrap only for output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    /// Fractional positions `s = H⁻¹ x`.
    pub s: Vec<Vec3>,
    /// Fluctuation velocity (cartesian, relative to the affine field), at the half step.
    pub v: Vec<Vec3>,
    /// Angular velocity, at the half step.
    pub w: Vec<Vec3>,
    /// Radius (m).
    pub radius: Vec<f64>,
    /// Mass `ρ (4/3) π r³` (kg).
    #[serde(skip)]
    pub mass: Vec<f64>,
    /// Moment of inertia `(2/5) m r²` (kg m²).
    #[serde(skip)]
    pub inertia: Vec<f64>,
}

impl Particles {
    /// Recomputes mass and inertia from the radii.
    pub fn set_density(&mut self, density: f64) {
        self.mass = self
            .radius
            .iter()
            .map(|r| density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .collect();
        self.inertia = self
            .mass
            .iter()
            .zip(&self.radius)
            .map(|(m, r)| 0.4 * m * r * r)
            .collect();
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.s.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }
}

/// Per-bond values stored [`LANES`] bonds to a group, each component as
/// one row of lanes: the bond pass loads and stores whole rows (one SIMD
/// register each) instead of assembling lanes element by element.
/// Bond `k` is lane `k % LANES` of group `k / LANES`; the lanes past the
/// last bond pad the last group.
pub(crate) trait LaneGroup: Copy + Default {
    /// The values of one bond.
    type Bond: Copy;
    /// Lane `m`.
    fn get(&self, m: usize) -> Self::Bond;
    /// Sets lane `m`.
    fn set(&mut self, m: usize, x: &Self::Bond);
}

/// [`BondHist`] of [`LANES`] bonds, each component a row of lanes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct HistLanes {
    pub branch: [[f64; LANES]; 3],
    pub shear: [[f64; LANES]; 3],
}

impl LaneGroup for HistLanes {
    type Bond = BondHist;
    #[inline(always)]
    fn get(&self, m: usize) -> BondHist {
        let (a, b) = (&self.branch, &self.shear);
        BondHist {
            branch: Vec3::new(a[0][m], a[1][m], a[2][m]),
            shear: Vec3::new(b[0][m], b[1][m], b[2][m]),
        }
    }
    #[inline(always)]
    fn set(&mut self, m: usize, x: &BondHist) {
        for c in 0..3 {
            self.branch[c][m] = x.branch[c];
            self.shear[c][m] = x.shear[c];
        }
    }
}

/// Groups holding `bonds` bonds.
pub(crate) fn groups_for(bonds: usize) -> usize {
    bonds.div_ceil(LANES)
}

/// Bond `k` of `groups`.
#[inline(always)]
pub(crate) fn bond_of<G: LaneGroup>(groups: &[G], k: usize) -> G::Bond {
    groups[k / LANES].get(k % LANES)
}

/// Sets bond `k` of `groups`.
#[inline(always)]
pub(crate) fn set_bond<G: LaneGroup>(groups: &mut [G], k: usize, x: &G::Bond) {
    groups[k / LANES].set(k % LANES, x)
}

/// The `n` bonds `bond(0), …, bond(n − 1)` in groups, the last group
/// padded with copies of the last bond (so padding lanes always hold a
/// valid bond). `bond` is called once per bond, in order (a caller may
/// build a list beside it). Built in place: no list of all bonds exists
/// beside the groups, which would raise the peak memory of a start by a
/// history per bond.
pub(crate) fn groups_from<G: LaneGroup>(
    n: usize,
    mut bond: impl FnMut(usize) -> G::Bond,
) -> Vec<G> {
    let mut g = vec![G::default(); groups_for(n)];
    for k in 0..n {
        set_bond(&mut g, k, &bond(k));
    }
    if n > 0 {
        let last = bond_of(&g, n - 1);
        for k in n..g.len() * LANES {
            set_bond(&mut g, k, &last);
        }
    }
    g
}

/// The first `n` bonds of `groups`.
pub(crate) fn from_groups<G: LaneGroup>(groups: &[G], n: usize) -> Vec<G::Bond> {
    (0..n).map(|k| bond_of(groups, k)).collect()
}

/// The image shift `k` as `i8`, when `k` is a whole number in range.
pub(crate) fn shift_i8(k: &Vec3) -> Option<[i8; 3]> {
    let c = |x: f64| (x.fract() == 0.0 && (-128.0..=127.0).contains(&x)).then_some(x as i8);
    Some([c(k.x)?, c(k.y)?, c(k.z)?])
}

/// Splits public bonds into the engine's geometry and history; `None` when
/// a shift is not a whole number in `−128..=127`.
pub(crate) fn split_bonds(bonds: &[BondData]) -> Option<(Vec<BondGeom>, Vec<HistLanes>)> {
    let mut geom = Vec::with_capacity(bonds.len());
    for b in bonds {
        geom.push(BondGeom::new(b.i, b.j, b.l0, b.area, shift_i8(&b.shift)?));
    }
    let hist = groups_from(bonds.len(), |k| {
        BondHist::new(bonds[k].branch, bonds[k].shear)
    });
    Some((geom, hist))
}

/// The public form of the engine's bonds.
pub(crate) fn join_bonds(geom: &[BondGeom], hist: &[HistLanes]) -> Vec<BondData> {
    geom.iter()
        .zip(from_groups(hist, geom.len()))
        .map(|(g, h)| BondData {
            i: g.i,
            j: g.j,
            shift: g.shift_vec(),
            l0: g.l0,
            area: g.area,
            branch: h.branch,
            shear: h.shear,
        })
        .collect()
}

/// Per-particle lists of bonds in a fixed order. The bonds are sorted by
/// their first particle `i`, so particle `p` is the `i` of the contiguous
/// bonds `own[p]..own[p+1]`; it is the `j` of the bonds
/// `entries[other[p]..other[p+1]]` (CSR, ascending bond order). The gather
/// adds the first run's forces and subtracts the second's without a
/// per-entry sign, and reads its own bonds' forces as one stream.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Adjacency {
    /// `own[p]..own[p+1]`: the bonds whose `i` is `p`.
    pub own: Vec<u32>,
    /// `other[p]..other[p+1]` indexes `entries`.
    pub other: Vec<u32>,
    /// Bonds by their `j`.
    pub entries: Vec<u32>,
}

impl Adjacency {
    /// Builds the lists from the bonds' ends `(i, j)`; `None` when the
    /// bonds are not sorted by `i` or an end is out of range.
    pub(crate) fn from_ends<I>(particles: usize, ends: I) -> Option<Self>
    where
        I: Iterator<Item = (u32, u32)> + Clone,
    {
        let mut own = vec![0u32; particles + 1];
        let mut other = vec![0u32; particles + 1];
        let (mut nb, mut last) = (0u32, 0u32);
        for (i, j) in ends.clone() {
            if i < last || i as usize >= particles || j as usize >= particles {
                return None;
            }
            last = i;
            own[i as usize + 1] += 1;
            other[j as usize + 1] += 1;
            nb += 1;
        }
        for p in 0..particles {
            own[p + 1] += own[p];
            other[p + 1] += other[p];
        }
        let mut fill = other[..particles].to_vec();
        let mut entries = vec![0u32; nb as usize];
        for (k, (_, j)) in ends.enumerate() {
            entries[fill[j as usize] as usize] = k as u32;
            fill[j as usize] += 1;
        }
        Some(Self {
            own,
            other,
            entries,
        })
    }
}

/// Scratch buffers of a step; they carry nothing between steps.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// Bond forces and torques.
    pub bond_out: Vec<BondOut>,
    /// Torques on the `j` ends with YADE's kinematics (empty otherwise).
    pub torque_j: Vec<Vec3>,
    /// `(dt/m, dt/I)` per particle, for the time step `kick_dt`.
    pub kick: Vec<[f64; 2]>,
    /// The time step `kick` was computed for (0 before the first step).
    pub kick_dt: f64,
    /// Per particle chunk, the bonds that must be done before it moves in
    /// the one-thread sweep (`dem::sweep`); computed at the first step.
    pub(crate) sweep: Option<SweepPlan>,
}

impl Scratch {
    /// Recomputes `(dt/m, dt/I)` of every particle when `dt` changed.
    pub(crate) fn refresh_kicks(&mut self, particles: &Particles, dt: f64) {
        if self.kick_dt != dt || self.kick.len() != particles.mass.len() {
            self.kick = particles
                .mass
                .iter()
                .zip(&particles.inertia)
                .map(|(m, i)| [dt / m, dt / i])
                .collect();
            self.kick_dt = dt;
        }
    }
}

/// The bonds of `network` in the engine's numbering, with initial lengths
/// recomputed from the engine's own fractional positions `s` (internal
/// order) so the start is exactly stress-free. Shifts must fit `i8`
/// (checked by the engine beforehand).
pub(crate) fn bonds_from_network(
    network: &BondNetwork,
    numbering: &Numbering,
    s: &[Vec3],
    h: &crate::Mat3,
) -> (Vec<BondGeom>, Vec<HistLanes>) {
    let n = network.bonds.len();
    let mut geom = Vec::with_capacity(n);
    let hist = groups_from(n, |k| {
        let b = &network.bonds[numbering.bond_order[k] as usize];
        let (i, j, shift) = numbering.internal_ends(k, b);
        let branch = h * (s[j as usize] - s[i as usize] + crate::cell::shift_vec(shift));
        geom.push(BondGeom::new(
            i,
            j,
            branch.norm(),
            b.area,
            shift.map(|k| k as i8),
        ));
        BondHist::new(branch, Vec3::zeros())
    });
    (geom, hist)
}
