//! The engine's own numbering of particles and bonds: particles by bins
//! of their positions in row-major order, bonds sorted by their renumbered
//! ends.
//!
//! A bond reads both its particles and a particle gathers all its bonds, so
//! the passes touch memory in the order of the numbering. Packings come in
//! any order (YADE's `makeCloud` writes spheres in random order, which
//! makes nearly every gather a cache miss at N = 10⁵ and halves the
//! speed). In bins of about two spheres, row-major (`x` fastest), the two
//! ends of a bond are at most about one plane of bins apart, `≈ 2 N^{2/3}`
//! particles (≈ 4,000 at N = 10⁵, ≈ 20,000 at 10⁶), which stays in the
//! per-core cache; a Morton or Hilbert curve would leave a share of bonds
//! across its coarse block boundaries `N/2^k` particles apart.
//!
//! Bonds are turned round where needed so that their internal ends are
//! `i' < j'`: without it a randomly ordered packing still ran ~25 % slower
//! than a binned one at N = 10⁵ (measured). Within a bin the packing order
//! is kept. The numbering is fixed when the engine is built and kept for
//! its life (and stored in checkpoints), so a run is deterministic, and the
//! public accessors translate back to the packing's and the network's
//! numbering.

use super::bond::{BondData, BondOut};
use crate::{Bond, PeriodicCell, Vec3};

/// Internal ↔ packing numbering of particles, and internal → network
/// numbering of bonds.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Numbering {
    /// Packing index of internal particle `k`.
    pub order: Vec<u32>,
    /// Internal index of packing particle `p` (inverse of `order`).
    pub rank: Vec<u32>,
    /// Network index of internal bond `k`.
    pub bond_order: Vec<u32>,
    /// Whether internal bond `k` runs from the network's `j` to its `i`
    /// (shift negated), so that its internal ends are `i' < j'`.
    pub flipped: Vec<bool>,
}

/// Row-major bin index of a fractional position for `n` bins per
/// direction (`s` wrapped into `[0, 1)`).
fn bin_key(s: &Vec3, n: [usize; 3]) -> usize {
    let b = |d: usize| {
        let w = s[d] - s[d].floor();
        ((w * n[d] as f64) as usize).min(n[d] - 1)
    };
    (b(2) * n[1] + b(1)) * n[0] + b(0)
}

/// Bins per direction for about two spheres per bin in `cell`.
fn bins_for(cell: &PeriodicCell, particles: usize) -> [usize; 3] {
    let edge = (2.0 * cell.volume() / particles.max(1) as f64).cbrt();
    cell.widths()
        .map(|w| ((w / edge).round() as usize).clamp(1, 1 << 10))
}

impl Numbering {
    /// Particles of fractional positions `s` in `cell` by their bins;
    /// bonds of `network` (ends in the packing's numbering) sorted by their
    /// renumbered `(i, j)`.
    pub fn in_bins(cell: &PeriodicCell, s: &[Vec3], network: &[Bond]) -> Self {
        let n = bins_for(cell, s.len());
        let mut order: Vec<u32> = (0..s.len() as u32).collect();
        order.sort_by_key(|&p| (bin_key(&s[p as usize], n), p));
        Self::with_order(order, network)
    }

    /// The numbering that keeps the packing's order (and the network's).
    #[cfg(test)]
    pub fn identity(particles: usize, network: &[Bond]) -> Self {
        Self::with_order((0..particles as u32).collect(), network)
    }

    fn with_order(order: Vec<u32>, network: &[Bond]) -> Self {
        let mut rank = vec![0u32; order.len()];
        for (k, &p) in order.iter().enumerate() {
            rank[p as usize] = k as u32;
        }
        let ends = |b: &Bond| {
            let (i, j) = (rank[b.i as usize], rank[b.j as usize]);
            (i.min(j), i.max(j))
        };
        let mut bond_order: Vec<u32> = (0..network.len() as u32).collect();
        bond_order.sort_by_key(|&b| ends(&network[b as usize]));
        let flipped = bond_order
            .iter()
            .map(|&b| {
                let b = &network[b as usize];
                rank[b.i as usize] > rank[b.j as usize]
            })
            .collect();
        Self {
            order,
            rank,
            bond_order,
            flipped,
        }
    }

    /// The internal ends `i' < j'` and shift of internal bond `k`, network
    /// bond `b`: turned round (shift negated) where `flipped`.
    pub fn internal_ends(&self, k: usize, b: &Bond) -> (u32, u32, [i32; 3]) {
        let (i, j) = (self.rank[b.i as usize], self.rank[b.j as usize]);
        match self.flipped[k] {
            false => (i, j, b.shift),
            true => (j, i, b.shift.map(|x| -x)),
        }
    }

    /// Whether the numbering fits `particles` particles and `bonds` bonds
    /// and is a permutation both ways.
    pub fn fits(&self, particles: usize, bonds: usize) -> bool {
        let perm = |v: &[u32], n: usize| {
            let mut seen = vec![false; n];
            v.len() == n
                && v.iter()
                    .all(|&k| (k as usize) < n && !std::mem::replace(&mut seen[k as usize], true))
        };
        perm(&self.order, particles)
            && perm(&self.bond_order, bonds)
            && self.flipped.len() == bonds
            && self.rank.len() == particles
            && self
                .order
                .iter()
                .enumerate()
                .all(|(k, &p)| self.rank[p as usize] as usize == k)
    }

    /// The network's bonds in the internal order with internal ends.
    #[cfg(test)]
    pub fn bonds(&self, network: &[Bond]) -> Vec<Bond> {
        self.bond_order
            .iter()
            .enumerate()
            .map(|(k, &b)| {
                let mut b = network[b as usize];
                (b.i, b.j, b.shift) = self.internal_ends(k, &b);
                b
            })
            .collect()
    }

    /// Per-particle values in the internal order from the packing's.
    pub fn particles_in<T: Copy>(&self, packing: &[T]) -> Vec<T> {
        self.order.iter().map(|&p| packing[p as usize]).collect()
    }

    /// Per-particle values in the packing's order from the internal.
    pub fn particles_out<T: Copy>(&self, internal: &[T]) -> Vec<T> {
        scatter(internal, &self.order)
    }

    /// Per-bond values in the network's order from the internal.
    pub fn bonds_out<T: Copy>(&self, internal: &[T]) -> Vec<T> {
        scatter(internal, &self.bond_order)
    }

    /// Bonds in the network's order and ends from the internal ones: the
    /// ends renumbered, and flipped bonds turned back (shift, branch and
    /// shear negated).
    pub fn bond_data_out(&self, mut internal: Vec<BondData>) -> Vec<BondData> {
        for (x, &f) in internal.iter_mut().zip(&self.flipped) {
            (x.i, x.j) = (self.order[x.i as usize], self.order[x.j as usize]);
            if f {
                (x.i, x.j) = (x.j, x.i);
                // `0 − k`, not `−k`: a zero shift stays +0.
                (x.shift, x.branch, x.shear) = (x.shift.map(|k| 0.0 - k), -x.branch, -x.shear);
            }
        }
        self.bonds_out(&internal)
    }

    /// Bond forces and torques on the network's `i` ends, in its order,
    /// from the internal ones on the internal `i` ends: a flipped bond's
    /// force is negated and its torque is that on the other end
    /// (`torque_j`, where the two differ as with YADE's kinematics).
    pub fn bond_forces_out(&self, internal: &[BondOut], torque_j: &[Vec3]) -> Vec<BondOut> {
        let mut out = internal.to_vec();
        for (k, o) in out.iter_mut().enumerate() {
            if self.flipped[k] {
                o.force = -o.force;
                if let Some(t) = torque_j.get(k) {
                    o.torque = *t;
                }
            }
        }
        self.bonds_out(&out)
    }
}

/// `out[to[k]] = internal[k]`, `to` a permutation.
fn scatter<T: Copy>(internal: &[T], to: &[u32]) -> Vec<T> {
    let mut out = internal.to_vec();
    for (x, &k) in internal.iter().zip(to) {
        out[k as usize] = *x;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_row_major_with_x_fastest() {
        let n = [4, 3, 2];
        assert_eq!(bin_key(&Vec3::new(0.0, 0.0, 0.0), n), 0);
        assert_eq!(bin_key(&Vec3::new(0.26, 0.0, 0.0), n), 1);
        assert_eq!(bin_key(&Vec3::new(0.0, 0.34, 0.0), n), 4);
        assert_eq!(bin_key(&Vec3::new(0.0, 0.0, 0.51), n), 12);
        assert_eq!(bin_key(&Vec3::new(0.999_999_999, 0.99, 0.99), n), 23);
        // Wrapped: −0.25 is 0.75.
        assert_eq!(bin_key(&Vec3::new(-0.25, 0.0, 0.0), n), 3);
        let cell = PeriodicCell::cube(10.0).unwrap();
        // 500 spheres in 1000 m³: bins of (2000/500)^(1/3) m.
        assert_eq!(bins_for(&cell, 500), [6, 6, 6]);
        assert_eq!(bins_for(&cell, 1), [1, 1, 1]);
    }

    #[test]
    fn the_numbering_is_a_permutation_that_maps_back() {
        let s: Vec<Vec3> = (0..40)
            .map(|k| {
                let t = k as f64 * 0.618_033_988_7;
                Vec3::new(t.fract(), (3.0 * t).fract(), (7.0 * t).fract() - 1.0)
            })
            .collect();
        let bond = |i, j| Bond {
            i,
            j,
            shift: [0, 0, 0],
            length: 1.0,
            normal: Vec3::x(),
            area: 1.0,
        };
        let net: Vec<Bond> = (0..39).map(|k| bond(k, k + 1)).collect();
        let cell = PeriodicCell::cube(1.0).unwrap();
        let n = Numbering::in_bins(&cell, &s, &net);
        assert!(n.fits(40, 39));
        assert_ne!(n, Numbering::identity(40, &net), "the bins reorder");
        let ids: Vec<u32> = (0..40).collect();
        assert_eq!(n.particles_out(&n.particles_in(&ids)), ids);
        let internal = n.bonds(&net);
        // Sorted by internal ends i' < j'; each is a network bond
        // renumbered, turned round where flipped.
        assert!(internal
            .windows(2)
            .all(|w| (w[0].i, w[0].j) <= (w[1].i, w[1].j)));
        assert!(internal.iter().all(|b| b.i < b.j));
        assert!(n.flipped.iter().any(|f| *f) && n.flipped.iter().any(|f| !*f));
        let flips = n.bonds_out(&n.flipped);
        for ((b, orig), f) in n.bonds_out(&internal).iter().zip(&net).zip(flips) {
            let ends = (n.order[b.i as usize], n.order[b.j as usize]);
            let want = if f {
                (orig.j, orig.i)
            } else {
                (orig.i, orig.j)
            };
            assert_eq!(ends, want);
        }
        // Keys follow the bins.
        let bins = bins_for(&cell, 40);
        let keys: Vec<usize> = n
            .particles_in(&s)
            .iter()
            .map(|x| bin_key(x, bins))
            .collect();
        assert!(keys.windows(2).all(|w| w[0] <= w[1]));
        let mut bad = n.clone();
        bad.order.swap(0, 1);
        assert!(!bad.fits(40, 39));
    }
}
