//! Engine state (particles as struct-of-arrays, bonds sorted by particle)
//! and the scratch buffers of one step, kept apart.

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

/// Geometry and kinematic history of one bond (its law state is stored
/// apart, in the engine's `Vec<L::State>`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondData {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Image shift `k` of `j`, as floats (exact small integers).
    pub shift: Vec3,
    /// Initial length `l0` (m).
    pub l0: f64,
    /// Cross-section `A` (m²).
    pub area: f64,
    /// Branch vector at the last update (gives the old normal and the
    /// relative displacement of this step).
    pub branch: Vec3,
    /// Elastic shear strain vector, carried with the bond frame.
    pub shear: Vec3,
}

/// Per-particle lists of bonds in a fixed order (CSR). An entry is
/// `bond << 1 | side` with side 1 when the particle is the bond's `j`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Adjacency {
    /// `start[p]..start[p+1]` indexes `entries`.
    pub start: Vec<u32>,
    /// Bond entries, ascending bond index within a particle.
    pub entries: Vec<u32>,
}

impl Adjacency {
    /// Builds the lists from bonds; within a particle, bonds keep their order.
    pub fn build(particles: usize, bonds: &[BondData]) -> Self {
        let mut count = vec![0u32; particles + 1];
        for b in bonds {
            count[b.i as usize + 1] += 1;
            count[b.j as usize + 1] += 1;
        }
        for p in 0..particles {
            count[p + 1] += count[p];
        }
        let mut fill = count.clone();
        let mut entries = vec![0u32; 2 * bonds.len()];
        for (k, b) in bonds.iter().enumerate() {
            let k = k as u32;
            entries[fill[b.i as usize] as usize] = k << 1;
            fill[b.i as usize] += 1;
            entries[fill[b.j as usize] as usize] = (k << 1) | 1;
            fill[b.j as usize] += 1;
        }
        Self {
            start: count,
            entries,
        }
    }
}

/// Per-bond output of the kinematics pass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BondOut {
    /// Force on `i` (on `j` it is `−force`).
    pub force: Vec3,
    /// Torque on both `i` and `j`, `(l/2) × f`.
    pub torque: Vec3,
}

/// Scratch buffers of a step; they carry nothing between steps.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// Bond forces and torques.
    pub bond_out: Vec<BondOut>,
}

/// Bonds from a network, with initial lengths recomputed from the engine's
/// own fractional positions so the start is exactly stress-free.
pub(crate) fn bonds_from_network(
    network: &BondNetwork,
    s: &[Vec3],
    h: &crate::Mat3,
) -> Vec<BondData> {
    network
        .bonds
        .iter()
        .map(|b| {
            let shift = crate::cell::shift_vec(b.shift);
            let branch = h * (s[b.j as usize] - s[b.i as usize] + shift);
            BondData {
                i: b.i,
                j: b.j,
                shift,
                l0: branch.norm(),
                area: b.area,
                branch,
                shear: Vec3::zeros(),
            }
        })
        .collect()
}
