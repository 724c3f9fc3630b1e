//! Detection of mechanisms: particles the bond network cannot hold.
//!
//! A particle whose own stiffness block (all other particles held) is
//! singular can move without storing energy, and makes the global stiffness
//! matrix singular. With shear springs (`G_b > 0`) each bond constrains the
//! three components of `Δu_c` and the block is `Σ_b Q_bᵀ Q_b` over the
//! particle's 6 DOFs (`Q_b = [∓I | [l/2]×]`); fewer than 3 bonds, collinear
//! bonds (free twist about the line) and similar configurations leave it
//! singular. With central forces only (`G_b = 0`, no rotational DOFs) the
//! block is `Σ_b n nᵀ`, singular for coplanar bonds.
//!
//! A particle is a mechanism if it has fewer than 3 bonds or if its block's
//! smallest eigenvalue is below [`LOCAL_RANK_TOLERANCE`] times its largest.
//! Removing a particle removes its bonds, which can turn a neighbour into a
//! mechanism, so the check repeats until nothing changes. Finally only the
//! largest bonded cluster is kept: a cluster that is not connected to it
//! could translate freely. Mechanisms spanning several particles (e.g. a
//! floppy pair) escape these local checks; the factorization's pivot check
//! and the residual check catch them instead.

use crate::kinematics::{BondGeometry, Mat36};
use nalgebra::{Matrix3, Matrix6};
use pericell_core::BondKinematics;

/// Smallest admissible ratio of the extreme eigenvalues of a particle's
/// (unit-modulus) stiffness block.
pub const LOCAL_RANK_TOLERANCE: f64 = 1e-8;

/// Which DOFs the particles have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Dofs {
    /// Translations and rotations (6 per particle), `G_b > 0`.
    Rotating,
    /// Translations only (3 per particle), `G_b = 0`.
    Central,
}

impl Dofs {
    /// DOFs per particle.
    pub fn per_particle(self) -> usize {
        match self {
            Dofs::Rotating => 6,
            Dofs::Central => 3,
        }
    }
}

/// The result of the detection.
#[derive(Debug, Clone)]
pub(crate) struct Survivors {
    /// `alive[p]`: particle `p` stays in the system.
    pub alive: Vec<bool>,
    /// Removed particles, ascending.
    pub removed: Vec<u32>,
}

/// The kinematic operators `[∓I | [l/2]×]` (mid-branch) or `[∓N | R]` of a
/// bond, with rotations scaled by the bond length (unit-length levers).
fn unit_operators(b: &BondGeometry, kinematics: BondKinematics) -> (Mat36, Mat36) {
    let mut qi = Mat36::zeros();
    let mut qj = Mat36::zeros();
    if kinematics == BondKinematics::MidBranch {
        let s = b.lever() / b.length;
        for k in 0..3 {
            qi[(k, k)] = -1.0;
            qj[(k, k)] = 1.0;
        }
        qi.fixed_view_mut::<3, 3>(0, 3).copy_from(&s);
        qj.fixed_view_mut::<3, 3>(0, 3).copy_from(&s);
        return (qi, qj);
    }
    let ops = b.operators(kinematics);
    qi.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-ops.translation));
    qj.fixed_view_mut::<3, 3>(0, 0).copy_from(&ops.translation);
    qi.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(ops.rotation[0] / b.length));
    qj.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(ops.rotation[1] / b.length));
    (qi, qj)
}

/// Find the mechanisms of the network for the given DOFs and, with
/// rotations, bond kinematics (the block is `Σ_b B_bᵀ B_b` with the
/// kinematic operator `B_b` of [`crate::kinematics`]).
pub(crate) fn find_mechanisms(
    particles: usize,
    bonds: &[BondGeometry],
    dofs: Dofs,
    kinematics: BondKinematics,
) -> Survivors {
    let mut alive = vec![true; particles];
    loop {
        let mut changed = false;
        let mut degree = vec![0u32; particles];
        let mut rot =
            vec![Matrix6::<f64>::zeros(); if dofs == Dofs::Rotating { particles } else { 0 }];
        let mut cen =
            vec![Matrix3::<f64>::zeros(); if dofs == Dofs::Central { particles } else { 0 }];
        for b in bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            if !(alive[i] && alive[j]) {
                continue;
            }
            degree[i] += 1;
            degree[j] += 1;
            match dofs {
                Dofs::Rotating => {
                    let (qi, qj) = unit_operators(b, kinematics);
                    if i == j {
                        let q = qi + qj;
                        rot[i] += q.transpose() * q;
                    } else {
                        rot[i] += qi.transpose() * qi;
                        rot[j] += qj.transpose() * qj;
                    }
                }
                Dofs::Central => {
                    if i != j {
                        let nn = b.normal * b.normal.transpose();
                        cen[i] += nn;
                        cen[j] += nn;
                    }
                }
            }
        }
        for p in 0..particles {
            if !alive[p] {
                continue;
            }
            let ok = degree[p] >= 3
                && match dofs {
                    Dofs::Rotating => well_conditioned(rot[p].symmetric_eigenvalues().as_slice()),
                    Dofs::Central => well_conditioned(cen[p].symmetric_eigenvalues().as_slice()),
                };
            if !ok {
                alive[p] = false;
                changed = true;
            }
        }
        if !changed {
            changed = keep_largest_cluster(&mut alive, bonds);
        }
        if !changed {
            break;
        }
    }
    let removed = (0..particles)
        .filter(|&p| !alive[p])
        .map(|p| p as u32)
        .collect();
    Survivors { alive, removed }
}

fn well_conditioned(eig: &[f64]) -> bool {
    let max = eig.iter().cloned().fold(0.0, f64::max);
    let min = eig.iter().cloned().fold(f64::INFINITY, f64::min);
    max > 0.0 && min > LOCAL_RANK_TOLERANCE * max
}

/// Keep only the largest connected cluster of alive particles (ties: the
/// one with the smallest particle id). Returns whether anything was removed.
fn keep_largest_cluster(alive: &mut [bool], bonds: &[BondGeometry]) -> bool {
    let n = alive.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    for b in bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        if alive[i] && alive[j] {
            let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
            if ri != rj {
                // Attach the larger root to the smaller: roots are the
                // smallest id of their cluster.
                let (lo, hi) = if ri < rj { (ri, rj) } else { (rj, ri) };
                parent[hi] = lo;
            }
        }
    }
    let mut size = vec![0usize; n];
    for (p, _) in alive.iter().enumerate().filter(|(_, a)| **a) {
        let r = root(&mut parent, p);
        size[r] += 1;
    }
    let Some(best) = (0..n).max_by(|&a, &b| size[a].cmp(&size[b]).then(b.cmp(&a))) else {
        return false;
    };
    let mut changed = false;
    for (p, a) in alive.iter_mut().enumerate() {
        if *a && root(&mut parent, p) != best {
            *a = false;
            changed = true;
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use pericell_core::Vec3;

    const MID: BondKinematics = BondKinematics::MidBranch;

    fn bond(i: u32, j: u32, l: Vec3) -> BondGeometry {
        BondGeometry {
            i,
            j,
            branch: l,
            length: l.norm(),
            normal: l.normalize(),
            image: Vec3::zeros(),
            area: 1.0,
            radii: [0.5, 0.5],
        }
    }

    /// Particle 0 at the origin bonded to the given unit directions; the
    /// other ends are kept alive by a stiff core (bonded to each other).
    fn star(dirs: &[Vec3]) -> (usize, Vec<BondGeometry>) {
        let m = dirs.len();
        let mut bonds: Vec<BondGeometry> = dirs
            .iter()
            .enumerate()
            .map(|(k, d)| bond(0, k as u32 + 1, *d))
            .collect();
        // Give every outer particle many well-spread bonds to extra anchors.
        let anchors = [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 1.0, 1.0).normalize(),
        ];
        let mut next = m as u32 + 1;
        let first_anchor = next;
        for _ in &anchors {
            next += 1;
        }
        for k in 1..=m as u32 {
            for (a, d) in anchors.iter().enumerate() {
                bonds.push(bond(k, first_anchor + a as u32, *d));
            }
        }
        // Anchors bonded among themselves and to all outer particles: they
        // have ≥ 3 well-spread bonds as long as m ≥ 3.
        for a in 0..anchors.len() as u32 {
            for b in a + 1..anchors.len() as u32 {
                bonds.push(bond(
                    first_anchor + a,
                    first_anchor + b,
                    anchors[(a + b) as usize % 4],
                ));
            }
        }
        (next as usize, bonds)
    }

    #[test]
    fn two_bonds_and_collinear_bonds_are_mechanisms() {
        let (x, y, z) = (Vec3::x(), Vec3::y(), Vec3::z());
        let (n, b) = star(&[x, y]);
        assert!(find_mechanisms(n, &b, Dofs::Rotating, MID)
            .removed
            .contains(&0));
        let (n, b) = star(&[x, -x, x * 0.9]);
        assert!(find_mechanisms(n, &b, Dofs::Rotating, MID)
            .removed
            .contains(&0));
        // Three spread bonds hold a rotating particle...
        let (n, b) = star(&[x, y, -x]);
        assert!(!find_mechanisms(n, &b, Dofs::Rotating, MID)
            .removed
            .contains(&0));
        // ... but not a central-force one if they are coplanar.
        assert!(find_mechanisms(n, &b, Dofs::Central, MID)
            .removed
            .contains(&0));
        let (n, b) = star(&[x, y, z]);
        assert!(!find_mechanisms(n, &b, Dofs::Central, MID)
            .removed
            .contains(&0));
    }

    #[test]
    fn yade_kinematics_finds_the_same_local_mechanisms() {
        let (x, y, z) = (Vec3::x(), Vec3::y(), Vec3::z());
        let yade = BondKinematics::Yade;
        for (dirs, mechanism) in [
            (vec![x, y], true),
            (vec![x, -x, x * 0.9], true),
            (vec![x, y, -x], false),
            (vec![x, y, z], false),
        ] {
            // Bonds longer than 2r (a = 2r/l < 1), collinear or not.
            let (n, b) = star(&dirs.iter().map(|d| d * 1.4).collect::<Vec<_>>());
            let removed = find_mechanisms(n, &b, Dofs::Rotating, yade).removed;
            assert_eq!(removed.contains(&0), mechanism, "{dirs:?}");
        }
    }

    #[test]
    fn detached_clusters_are_removed() {
        let (n, mut b) = star(&[Vec3::x(), Vec3::y(), Vec3::z()]);
        // A separate tetrahedron-like cluster of 4 particles, fully bonded.
        let base = n as u32;
        let d = [
            Vec3::x(),
            Vec3::y(),
            Vec3::z(),
            Vec3::new(1.0, -1.0, 0.5).normalize(),
        ];
        for a in 0..4u32 {
            for c in a + 1..4 {
                b.push(bond(base + a, base + c, d[((a + c) % 4) as usize]));
            }
        }
        let s = find_mechanisms(n + 4, &b, Dofs::Central, MID);
        assert_eq!(s.removed, vec![base, base + 1, base + 2, base + 3]);
    }
}
