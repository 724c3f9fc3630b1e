//! The bond network of a packing (paper §2): every pair whose centre
//! distance, through the periodic boundary, is below `I_r (r_i + r_j)`
//! (`2 r I_r` for equal spheres).

use crate::{neighbors::pairs_within_map, CoreError, Mat3, Packing, Vec3};
use serde::{Deserialize, Serialize};

/// One bond between spheres `i < j`; the branch vector is
/// `x_j + H·shift − x_i`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bond {
    /// First sphere.
    pub i: u32,
    /// Second sphere.
    pub j: u32,
    /// Integer image shift of sphere `j`.
    pub shift: [i32; 3],
    /// Initial length `l0` (m).
    pub length: f64,
    /// Unit normal from `i` to `j` at creation.
    pub normal: Vec3,
    /// Cross-section `A = π min(r_i, r_j)²` (m²).
    pub area: f64,
}

/// The bonds of a packing, sorted by `(i, j)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BondNetwork {
    /// Interaction ratio `I_r ≥ 1` the network was built with.
    pub interaction_ratio: f64,
    /// The bonds.
    pub bonds: Vec<Bond>,
}

/// Statistics of a bond network (paper Fig. 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BondStats {
    /// Spheres.
    pub particles: usize,
    /// Bonds.
    pub bonds: usize,
    /// Mean coordination number `2 · bonds / particles`.
    pub coordination: f64,
    /// Bond volume fraction `c = Σ A l0 / V`; it scales the analytical
    /// stiffness, `E/E_b = c (2 + 3α)/(3 (4 + α))`.
    pub bond_volume_fraction: f64,
    /// Fabric tensor `⟨n ⊗ n⟩` over bonds (rows).
    pub fabric: [[f64; 3]; 3],
    /// Frobenius norm of the fabric's deviator `⟨n⊗n⟩ − I/3` (0 when isotropic).
    pub fabric_anisotropy: f64,
    /// Spheres with fewer than three bonds (mechanisms in the bonded model).
    pub underbonded_particles: Vec<u32>,
}

impl BondNetwork {
    /// Bond every pair closer than `I_r (r_i + r_j)`. Refuses `I_r < 1` and
    /// cells narrower than twice the longest possible bond.
    pub fn build(packing: &Packing, interaction_ratio: f64) -> Result<Self, CoreError> {
        if !(interaction_ratio.is_finite() && interaction_ratio >= 1.0) {
            return Err(CoreError::InvalidParameter {
                name: "interaction_ratio",
                value: interaction_ratio,
                reason: "must be a finite number ≥ 1",
            });
        }
        let rad = packing.radii();
        let max_cut = 2.0 * packing.max_radius() * interaction_ratio;
        let empty = Bond {
            i: 0,
            j: 0,
            shift: [0; 3],
            length: 0.0,
            normal: Vec3::zeros(),
            area: 0.0,
        };
        let bonds = pairs_within_map(
            packing.cell(),
            packing.positions(),
            max_cut,
            |i, j| interaction_ratio * (rad[i] + rad[j]),
            empty,
            |(i, j, shift, b)| {
                let length = b.norm();
                let rmin = rad[i as usize].min(rad[j as usize]);
                Bond {
                    i,
                    j,
                    shift,
                    length,
                    normal: b / length,
                    area: std::f64::consts::PI * rmin * rmin,
                }
            },
        )?;
        Ok(Self {
            interaction_ratio,
            bonds,
        })
    }

    /// Number of bonds of each sphere.
    pub fn degrees(&self, particles: usize) -> Vec<u32> {
        let mut d = vec![0u32; particles];
        for b in &self.bonds {
            d[b.i as usize] += 1;
            d[b.j as usize] += 1;
        }
        d
    }

    /// `Σ A l0 / V`.
    pub fn bond_volume_fraction(&self, volume: f64) -> f64 {
        self.bonds.iter().map(|b| b.area * b.length).sum::<f64>() / volume
    }

    /// Fabric tensor `⟨n ⊗ n⟩`.
    pub fn fabric(&self) -> Mat3 {
        let mut f = Mat3::zeros();
        for b in &self.bonds {
            f += b.normal * b.normal.transpose();
        }
        f / self.bonds.len().max(1) as f64
    }

    /// The statistics of item 4 of the foundation issue.
    pub fn stats(&self, packing: &Packing) -> BondStats {
        let n = packing.len();
        let fabric = self.fabric();
        let dev = fabric - Mat3::identity() / 3.0;
        let degrees = self.degrees(n);
        BondStats {
            particles: n,
            bonds: self.bonds.len(),
            coordination: 2.0 * self.bonds.len() as f64 / n as f64,
            bond_volume_fraction: self.bond_volume_fraction(packing.cell().volume()),
            fabric: [0, 1, 2].map(|i| [0, 1, 2].map(|j| fabric[(i, j)])),
            fabric_anisotropy: if self.bonds.is_empty() {
                0.0
            } else {
                dev.norm()
            },
            underbonded_particles: degrees
                .iter()
                .enumerate()
                .filter(|(_, d)| **d < 3)
                .map(|(i, _)| i as u32)
                .collect(),
        }
    }

    /// Histogram of `|n · axis|` in `bins` equal bins on `[0, 1]`, as a
    /// probability density. For an isotropic network `|cos θ|` is uniform, so
    /// every bin tends to 1 (the reference of Fig. 1b).
    pub fn direction_histogram(&self, axis: &Vec3, bins: usize) -> Vec<f64> {
        let a = axis.normalize();
        let mut h = vec![0.0; bins];
        for b in &self.bonds {
            let c = b.normal.dot(&a).abs();
            let k = ((c * bins as f64) as usize).min(bins - 1);
            h[k] += 1.0;
        }
        let n = self.bonds.len().max(1) as f64;
        h.iter().map(|v| v * bins as f64 / n).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::fcc;

    #[test]
    fn fcc_has_twelve_neighbours_and_isotropic_fabric() {
        // Touching spheres: a = 2√2 r.
        let r = 1.0;
        let p = fcc(3, 2.0 * 2f64.sqrt() * r, r);
        let net = BondNetwork::build(&p, 1.1).unwrap();
        let s = net.stats(&p);
        assert_eq!(s.particles, 108);
        assert_eq!(s.bonds, 108 * 6);
        assert!((s.coordination - 12.0).abs() < 1e-12);
        assert!(
            s.fabric_anisotropy < 1e-12,
            "cubic symmetry gives ⟨nn⟩ = I/3"
        );
        assert!(s.underbonded_particles.is_empty());
        // c = N z/2 · π r² · 2r / V = 6 · 2π r³ · N / V; V/N = a³/4.
        let c = 6.0 * 2.0 * std::f64::consts::PI * 4.0 / (2.0 * 2f64.sqrt()).powi(3);
        assert!((s.bond_volume_fraction - c).abs() < 1e-9);
        for b in &net.bonds {
            assert!(b.i < b.j);
            assert!((b.length - 2.0 * r).abs() < 1e-9);
        }
    }

    #[test]
    fn rotation_keeps_bonds() {
        let p = fcc(3, 2.9, 1.0);
        let net = BondNetwork::build(&p, 1.2).unwrap();
        let r = crate::cell::rotation(&Vec3::new(0.3, -0.2, 1.0), 0.7);
        let pr = p.rotated(&r).unwrap();
        let netr = BondNetwork::build(&pr, 1.2).unwrap();
        assert_eq!(net.bonds.len(), netr.bonds.len());
        let mut l: Vec<f64> = net.bonds.iter().map(|b| b.length).collect();
        let mut lr: Vec<f64> = netr.bonds.iter().map(|b| b.length).collect();
        l.sort_by(f64::total_cmp);
        lr.sort_by(f64::total_cmp);
        for (a, b) in l.iter().zip(&lr) {
            assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn refuses_small_cells_and_bad_ratio() {
        let p = fcc(1, 2.9, 1.0);
        assert!(matches!(
            BondNetwork::build(&p, 1.0),
            Err(CoreError::CellTooSmall { .. })
        ));
        let p = fcc(3, 2.9, 1.0);
        assert!(BondNetwork::build(&p, 0.9).is_err());
    }

    #[test]
    fn histogram_is_a_density() {
        let p = fcc(3, 2.0 * 2f64.sqrt(), 1.0);
        let net = BondNetwork::build(&p, 1.1).unwrap();
        let h = net.direction_histogram(&Vec3::z(), 10);
        let mean: f64 = h.iter().sum::<f64>() / 10.0;
        assert!((mean - 1.0).abs() < 1e-12);
    }
}
