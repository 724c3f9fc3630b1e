//! Numbering of the unknowns and assembly of the periodic stiffness matrix.
//!
//! The unknowns are the DOFs of the surviving particles ("nodes"; 6 or 3
//! each, see [`Dofs`]) and the 6 Voigt macro-strains `e`. Summing the bond
//! energies `½ Δu_cᵀ M Δu_c` with `Δu_c = Q_i x_i + Q_j x_j + G(Hk) e`
//! (see [`crate::kinematics`]) gives the quadratic form
//!
//! `W = ½ [x; e]ᵀ [[K_uu, K_uE], [K_Eu, K_EE]] [x; e]`.
//!
//! `K_uu` is block-sparse with one `b×b` block per node pair joined by a bond
//! and is stored as its block-lower part (full diagonal blocks) in scalar
//! CSC form, the input of the sparse Cholesky. `K_uE` is dense (`ndof × 6`,
//! column-major) and `K_EE` is 6×6.
//!
//! Rotations are scaled to `θ̃ = s θ` with `s` half the mean bond length, so
//! that every DOF has the unit of length and the blocks are balanced. The
//! three translations of one node (the fixed node) are constrained to zero
//! by zeroing their rows and columns and putting a representative stiffness
//! on their diagonal: the equations decouple with solution 0, the same as
//! removing the DOFs, while keeping the block structure uniform.
//!
//! **Non-symmetric systems** ([`BondKinematics::Yade`], see
//! [`crate::kinematics`]). The element is `Aᵀ M B` with different force and
//! kinematic operators, so `K_uu` is not symmetric and `K_Eu ≠ K_uEᵀ`.
//! [`Layout::assemble_general`] stores `K_uu` on the same block-lower
//! pattern twice: as the lower blocks of `K_uu` (full diagonal blocks) and
//! as the lower blocks of `K_uuᵀ`; the block `(q, p)` above the diagonal is
//! read from the second array, transposed. It also returns `K_Euᵀ` and the
//! energy-consistent companion `Bᵀ M B` (symmetric, lower storage), which
//! preconditions the solve. The six macro DOFs are loaded by the bond
//! forces through the image term: the virial `V σ = Σ_b sym(f ⊗ l)` equals
//! `Σ_b G(Hk)ᵀ f` at translational equilibrium (the two differ by
//! `Σ_p G(x_p)ᵀ F_p`, the resultants `F_p` on the particles), so
//! `K_Eu = Σ_b G(Hk)ᵀ M B_u`, `K_uE = Σ_b A_uᵀ M N G(Hk)` and
//! `K_EE = Σ_b G(Hk)ᵀ M N G(Hk)` (symmetric, as `M N` is).

use crate::{
    kinematics::{BondGeometry, Mat36},
    mechanisms::{Dofs, Survivors},
};
use nalgebra::{Matrix6, Vector6};
use pericell_core::BondKinematics;
use rayon::prelude::*;

/// Marks a particle that is not a node.
pub(crate) const NO_NODE: u32 = u32::MAX;

/// Where a block lives in the scalar CSC value array: entry `(r, c)` of the
/// block is at `base + c · stride + r`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slot {
    pub base: usize,
    pub stride: usize,
}

impl Slot {
    #[inline]
    pub fn at(self, r: usize, c: usize) -> usize {
        self.base + c * self.stride + r
    }
}

/// A bond between two nodes, with its block slots.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NodeBond {
    /// Index into the bond geometry list.
    pub geom: usize,
    pub ni: usize,
    pub nj: usize,
    pub slot_ii: Slot,
    pub slot_jj: Slot,
    /// The block `(max(ni, nj), min(ni, nj))` (unused when `ni == nj`).
    pub slot_off: Slot,
}

/// The numbering and the sparsity pattern of one system.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// DOFs per node.
    pub b: usize,
    /// Node → particle id.
    pub node_particle: Vec<u32>,
    /// Particle id → node, or [`NO_NODE`].
    pub particle_node: Vec<u32>,
    /// The node whose translations are fixed.
    pub fixed: usize,
    /// Rotation scale `s` (m): the unknowns are `s θ`.
    pub rot_scale: f64,
    pub bonds: Vec<NodeBond>,
    /// Block-lower pattern: block column `q` holds block rows
    /// `brow[bcol_ptr[q]..bcol_ptr[q+1]]`, ascending, the first being `q`.
    pub bcol_ptr: Vec<usize>,
    pub brow: Vec<usize>,
    /// Scalar CSC pattern of the same blocks.
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
}

/// The numerical system for one pair of bond moduli.
#[derive(Debug, Clone)]
pub(crate) struct Assembled {
    /// Values of `K_uu` on [`Layout::row_idx`].
    pub values: Vec<f64>,
    /// `K_uE`, `ndof × 6`, column-major.
    pub k_ue: Vec<f64>,
    /// `K_EE`.
    pub k_ee: Matrix6<f64>,
    /// The parts of a non-symmetric system; `None` when `K_uu` is symmetric
    /// and `K_Eu = K_uEᵀ`.
    pub general: Option<General>,
}

/// The parts of a non-symmetric system (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct General {
    /// `K_uuᵀ` on [`Layout::row_idx`] (the blocks above the diagonal of
    /// `K_uu`, transposed into the lower slots).
    pub transposed: Vec<f64>,
    /// `K_Euᵀ`, `ndof × 6`, column-major.
    pub k_eu_t: Vec<f64>,
    /// The energy-consistent companion `Bᵀ M B` on [`Layout::row_idx`].
    pub companion: Vec<f64>,
}

/// The element blocks of one bond in scaled DOFs (first `b` rows and
/// columns used): `K_pq = A_pᵀ M B_q`, the companion `B_pᵀ M B_q`, and the
/// couplings to the macro-strains.
struct Element {
    k: [[Matrix6<f64>; 2]; 2],
    companion: [[Matrix6<f64>; 2]; 2],
    k_ue: [Matrix6<f64>; 2],
    k_eu_t: [Matrix6<f64>; 2],
    k_ee: Matrix6<f64>,
}

impl Layout {
    /// Number the survivors and build the block pattern.
    pub fn new(geoms: &[BondGeometry], survivors: &Survivors, dofs: Dofs) -> Self {
        let b = dofs.per_particle();
        let mut particle_node = vec![NO_NODE; survivors.alive.len()];
        let mut node_particle = Vec::new();
        for (p, &a) in survivors.alive.iter().enumerate() {
            if a {
                particle_node[p] = node_particle.len() as u32;
                node_particle.push(p as u32);
            }
        }
        let n = node_particle.len();
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        let mut live = Vec::new();
        let mut len_sum = 0.0;
        for (g, bg) in geoms.iter().enumerate() {
            let (ni, nj) = (particle_node[bg.i as usize], particle_node[bg.j as usize]);
            if ni == NO_NODE || nj == NO_NODE {
                continue;
            }
            let (ni, nj) = (ni as usize, nj as usize);
            live.push((g, ni, nj));
            len_sum += bg.length;
            if ni != nj {
                pairs.push((ni.min(nj), ni.max(nj)));
            }
        }
        let rot_scale = if live.is_empty() {
            1.0
        } else {
            0.5 * len_sum / live.len() as f64
        };
        // Block columns: the diagonal plus every bonded pair below it.
        pairs.extend((0..n).map(|q| (q, q)));
        pairs.sort_unstable();
        pairs.dedup();
        let mut bcol_ptr = vec![0usize; n + 1];
        for &(q, _) in &pairs {
            bcol_ptr[q + 1] += 1;
        }
        for q in 0..n {
            bcol_ptr[q + 1] += bcol_ptr[q];
        }
        let brow: Vec<usize> = pairs.iter().map(|&(_, p)| p).collect();
        // Scalar pattern: column q b + c holds, for each block row p, rows
        // p b .. p b + b.
        let mut col_ptr = Vec::with_capacity(n * b + 1);
        let mut row_idx = Vec::with_capacity(brow.len() * b * b);
        col_ptr.push(0);
        for q in 0..n {
            let rows = &brow[bcol_ptr[q]..bcol_ptr[q + 1]];
            for _c in 0..b {
                for &p in rows {
                    row_idx.extend(p * b..p * b + b);
                }
                col_ptr.push(row_idx.len());
            }
        }
        let slot = |p: usize, q: usize| -> Slot {
            // Block (p, q), p ≥ q.
            let rows = &brow[bcol_ptr[q]..bcol_ptr[q + 1]];
            let k = rows.binary_search(&p).expect("block in pattern");
            Slot {
                base: b * b * bcol_ptr[q] + k * b,
                stride: rows.len() * b,
            }
        };
        let bonds = live
            .iter()
            .map(|&(g, ni, nj)| NodeBond {
                geom: g,
                ni,
                nj,
                slot_ii: slot(ni, ni),
                slot_jj: slot(nj, nj),
                slot_off: slot(ni.max(nj), ni.min(nj)),
            })
            .collect();
        Self {
            b,
            node_particle,
            particle_node,
            fixed: 0,
            rot_scale,
            bonds,
            bcol_ptr,
            brow,
            col_ptr,
            row_idx,
        }
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.node_particle.len()
    }

    /// Number of particle DOFs (including the three fixed ones).
    pub fn ndof(&self) -> usize {
        self.nodes() * self.b
    }

    /// The slot of the diagonal block of node `q`.
    pub fn diagonal_slot(&self, q: usize) -> Slot {
        let b = self.b;
        Slot {
            base: b * b * self.bcol_ptr[q],
            stride: (self.bcol_ptr[q + 1] - self.bcol_ptr[q]) * b,
        }
    }

    /// The operators `Q_i`, `Q_j` of a bond in scaled DOFs (first `b`
    /// columns used), with the fixed node's translations zeroed.
    pub fn operators(&self, nb: &NodeBond, g: &BondGeometry) -> (Mat36, Mat36) {
        let mut qi = Mat36::zeros();
        let mut qj = Mat36::zeros();
        for k in 0..3 {
            qi[(k, k)] = -1.0;
            qj[(k, k)] = 1.0;
        }
        if self.b == 6 {
            let s = g.lever() / self.rot_scale;
            qi.fixed_view_mut::<3, 3>(0, 3).copy_from(&s);
            qj.fixed_view_mut::<3, 3>(0, 3).copy_from(&s);
        }
        for (q, n) in [(&mut qi, nb.ni), (&mut qj, nb.nj)] {
            if n == self.fixed {
                q.fixed_view_mut::<3, 3>(0, 0).fill(0.0);
            }
        }
        (qi, qj)
    }

    /// Assemble `K_uu`, `K_uE`, `K_EE` for the bond moduli `E_b`, `G_b`.
    pub fn assemble(&self, geoms: &[BondGeometry], young: f64, shear: f64) -> Assembled {
        let b = self.b;
        let ndof = self.ndof();
        let mut values = vec![0.0; self.row_idx.len()];
        let mut k_ue = vec![0.0; ndof * 6];
        let mut k_ee = Matrix6::<f64>::zeros();
        for nb in &self.bonds {
            let g = &geoms[nb.geom];
            let m = g.material(young, shear);
            let ge = g.image_strain();
            let (qi, qj) = self.operators(nb, g);
            let mg = m * ge;
            k_ee += ge.transpose() * mg;
            if nb.ni == nb.nj {
                let q = qi + qj;
                let kqq = q.transpose() * m * q;
                add_diagonal(&mut values, nb.slot_ii, &kqq, b);
                add_coupling(&mut k_ue, ndof, nb.ni * b, &(q.transpose() * mg), b);
                continue;
            }
            let mqi = m * qi;
            let mqj = m * qj;
            add_diagonal(&mut values, nb.slot_ii, &(qi.transpose() * mqi), b);
            add_diagonal(&mut values, nb.slot_jj, &(qj.transpose() * mqj), b);
            // K_ij = Q_iᵀ M Q_j; stored at (max, min).
            let kij = qi.transpose() * mqj;
            let s = nb.slot_off;
            if nb.ni > nb.nj {
                for c in 0..b {
                    for r in 0..b {
                        values[s.at(r, c)] += kij[(r, c)];
                    }
                }
            } else {
                for c in 0..b {
                    for r in 0..b {
                        values[s.at(r, c)] += kij[(c, r)];
                    }
                }
            }
            add_coupling(&mut k_ue, ndof, nb.ni * b, &(qi.transpose() * mg), b);
            add_coupling(&mut k_ue, ndof, nb.nj * b, &(qj.transpose() * mg), b);
        }
        // The fixed translations: a representative diagonal value.
        let scale = self.fixed_scale(&values);
        self.set_fixed(&mut values, scale);
        Assembled {
            values,
            k_ue,
            k_ee: 0.5 * (k_ee + k_ee.transpose()),
            general: None,
        }
    }

    /// The kinematic (`B`) and force (`A`) operators of a bond for
    /// `kinematics`, in scaled DOFs, with the fixed node's translations
    /// zeroed: `([B_i, B_j], [A_i, A_j])`.
    fn general_operators(
        &self,
        nb: &NodeBond,
        g: &BondGeometry,
        kinematics: BondKinematics,
    ) -> ([Mat36; 2], [Mat36; 2]) {
        let ops = g.operators(kinematics);
        let mut kin = [Mat36::zeros(); 2];
        let mut force = [Mat36::zeros(); 2];
        for (end, sign) in [(0, -1.0), (1, 1.0)] {
            if [nb.ni, nb.nj][end] != self.fixed {
                kin[end]
                    .fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(ops.translation * sign));
                force[end]
                    .fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(pericell_core::Mat3::identity() * sign));
            }
            if self.b == 6 {
                let (r, t) = (ops.rotation[end], ops.torques[end]);
                kin[end]
                    .fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(r / self.rot_scale));
                force[end]
                    .fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(t / self.rot_scale));
            }
        }
        (kin, force)
    }

    /// The element blocks of one bond.
    fn element(
        &self,
        nb: &NodeBond,
        g: &BondGeometry,
        moduli: (f64, f64),
        kinematics: BondKinematics,
    ) -> Element {
        let m = g.material(moduli.0, moduli.1);
        let ge = g.image_strain();
        let (mut kin, mut force) = self.general_operators(nb, g, kinematics);
        if nb.ni == nb.nj {
            // A bond to the particle's own image: one node.
            kin = [kin[0] + kin[1], Mat36::zeros()];
            force = [force[0] + force[1], Mat36::zeros()];
        }
        let mb = kin.map(|q| m * q);
        let mng = m * g.operators(kinematics).translation * ge;
        let mg = m * ge;
        Element {
            k: [0, 1].map(|p| [0, 1].map(|q| force[p].transpose() * mb[q])),
            companion: [0, 1].map(|p| [0, 1].map(|q| kin[p].transpose() * mb[q])),
            k_ue: force.map(|a| a.transpose() * mng),
            k_eu_t: kin.map(|q| q.transpose() * mg),
            k_ee: ge.transpose() * mng,
        }
    }

    /// Assemble the non-symmetric system of `kinematics` (see the module
    /// docs) for the bond moduli `E_b`, `G_b`.
    pub fn assemble_general(
        &self,
        geoms: &[BondGeometry],
        young: f64,
        shear: f64,
        kinematics: BondKinematics,
    ) -> Assembled {
        let (b, ndof) = (self.b, self.ndof());
        let mut values = vec![0.0; self.row_idx.len()];
        let mut transposed = vec![0.0; self.row_idx.len()];
        let mut companion = vec![0.0; self.row_idx.len()];
        let mut k_ue = vec![0.0; ndof * 6];
        let mut k_eu_t = vec![0.0; ndof * 6];
        let mut k_ee = Matrix6::<f64>::zeros();
        for nb in &self.bonds {
            let el = self.element(nb, &geoms[nb.geom], (young, shear), kinematics);
            k_ee += el.k_ee;
            let nodes: &[usize] = if nb.ni == nb.nj {
                &[nb.ni]
            } else {
                &[nb.ni, nb.nj]
            };
            for (p, &np) in nodes.iter().enumerate() {
                add_coupling(&mut k_ue, ndof, np * b, &el.k_ue[p], b);
                add_coupling(&mut k_eu_t, ndof, np * b, &el.k_eu_t[p], b);
                let slot = [nb.slot_ii, nb.slot_jj][p];
                add_block(&mut values, slot, &el.k[p][p], b);
                add_block(&mut transposed, slot, &el.k[p][p].transpose(), b);
                add_diagonal(&mut companion, slot, &el.companion[p][p], b);
            }
            if nb.ni != nb.nj {
                // Slot (max, min): K_{max,min} in `values`, K_{min,max}ᵀ in
                // `transposed`.
                let (lo, hi) = if nb.ni > nb.nj { (1, 0) } else { (0, 1) };
                add_block(&mut values, nb.slot_off, &el.k[hi][lo], b);
                add_block(&mut transposed, nb.slot_off, &el.k[lo][hi].transpose(), b);
                add_block(&mut companion, nb.slot_off, &el.companion[hi][lo], b);
            }
        }
        let scale = self.fixed_scale(&values);
        self.set_fixed(&mut values, scale);
        self.set_fixed(&mut transposed, scale);
        let scale = self.fixed_scale(&companion);
        self.set_fixed(&mut companion, scale);
        Assembled {
            values,
            k_ue,
            k_ee: 0.5 * (k_ee + k_ee.transpose()),
            general: Some(General {
                transposed,
                k_eu_t,
                companion,
            }),
        }
    }

    /// The mean positive translational diagonal entry: the stiffness put on
    /// the fixed translations.
    fn fixed_scale(&self, values: &[f64]) -> f64 {
        let mut diag_sum = 0.0;
        let mut count = 0usize;
        for q in 0..self.nodes() {
            let s = self.diagonal_slot(q);
            for r in 0..3 {
                let v = values[s.at(r, r)];
                if v > 0.0 {
                    diag_sum += v;
                    count += 1;
                }
            }
        }
        if count > 0 {
            diag_sum / count as f64
        } else {
            1.0
        }
    }

    fn set_fixed(&self, values: &mut [f64], scale: f64) {
        let s = self.diagonal_slot(self.fixed);
        for r in 0..3 {
            values[s.at(r, r)] = scale;
        }
    }

    /// `y = K_uu x` for column-major columns (as many as `x` holds), using
    /// the block-lower storage (off-diagonal blocks act twice). Columns run
    /// in parallel, each in a fixed order.
    pub fn multiply(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        self.multiply_general(values, values, x, y);
    }

    /// `y = K_uu x` for a non-symmetric `K_uu` given by the lower blocks of
    /// `K_uu` (`lower`) and of `K_uuᵀ` (`transposed`).
    pub fn multiply_general(&self, lower: &[f64], transposed: &[f64], x: &[f64], y: &mut [f64]) {
        let n = self.ndof();
        let b = self.b;
        y.par_chunks_mut(n)
            .zip(x.par_chunks(n))
            .for_each(|(yc, xc)| {
                yc.fill(0.0);
                for j in 0..n {
                    let jb = j / b;
                    let range = self.col_ptr[j]..self.col_ptr[j + 1];
                    let entries = self.row_idx[range.clone()]
                        .iter()
                        .zip(&lower[range.clone()])
                        .zip(&transposed[range]);
                    for ((&i, &v), &w) in entries {
                        yc[i] += v * xc[j];
                        if i / b != jb {
                            yc[j] += w * xc[i];
                        }
                    }
                }
            });
    }
}

/// Add a symmetric `b×b` diagonal block (symmetrized so both halves agree).
fn add_diagonal(values: &mut [f64], s: Slot, k: &Matrix6<f64>, b: usize) {
    for c in 0..b {
        for r in 0..b {
            values[s.at(r, c)] += 0.5 * (k[(r, c)] + k[(c, r)]);
        }
    }
}

/// Add a `b×b` block as it is.
fn add_block(values: &mut [f64], s: Slot, k: &Matrix6<f64>, b: usize) {
    for c in 0..b {
        for r in 0..b {
            values[s.at(r, c)] += k[(r, c)];
        }
    }
}

/// Add a `b×6` coupling block to rows `row0..row0+b` of `K_uE`.
fn add_coupling(
    k_ue: &mut [f64],
    ndof: usize,
    row0: usize,
    k: &nalgebra::SMatrix<f64, 6, 6>,
    b: usize,
) {
    for c in 0..6 {
        for r in 0..b {
            k_ue[c * ndof + row0 + r] += k[(r, c)];
        }
    }
}

/// The affine displacement columns: for unit Voigt strain `e_c`, node `q`
/// moves by `E_c (x_q − x_fixed)` without rotating. Column-major `ndof × 6`.
pub(crate) fn affine_columns(layout: &Layout, positions: &[pericell_core::Vec3]) -> Vec<f64> {
    let n = layout.ndof();
    let b = layout.b;
    let x0 = positions[layout.node_particle[layout.fixed] as usize];
    let mut out = vec![0.0; n * 6];
    for c in 0..6 {
        let mut e = [0.0; 6];
        e[c] = 1.0;
        let em = pericell_core::tensor::voigt_to_strain(&e);
        for (q, &p) in layout.node_particle.iter().enumerate() {
            let u = em * (positions[p as usize] - x0);
            for r in 0..3 {
                out[c * n + q * b + r] = u[r];
            }
        }
    }
    out
}

/// A 6-vector from an array.
pub(crate) fn vec6(e: &[f64; 6]) -> Vector6<f64> {
    Vector6::from_column_slice(e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pericell_core::Vec3;

    /// Three nodes (node 0, the fixed one, unbonded) and one bond 1 → 2 of
    /// unequal radii, longer than `r_i + r_j`.
    fn layout() -> (Layout, Vec<BondGeometry>) {
        let branch = Vec3::new(0.9, -0.4, 0.5);
        let g = BondGeometry {
            i: 1,
            j: 2,
            branch,
            length: branch.norm(),
            normal: branch.normalize(),
            image: Vec3::new(0.0, 2.0, -2.0),
            area: 0.1,
            radii: [0.3, 0.35],
        };
        let survivors = Survivors {
            alive: vec![true; 3],
            removed: vec![],
        };
        (Layout::new(&[g], &survivors, Dofs::Rotating), vec![g])
    }

    fn block(k: &Matrix6<f64>, r: usize, c: usize) -> pericell_core::Mat3 {
        k.fixed_view::<3, 3>(r, c).into_owned()
    }

    #[test]
    fn element_gives_the_bond_forces_and_is_not_symmetric_for_yade() {
        let (layout, geoms) = layout();
        let (nb, g) = (&layout.bonds[0], &geoms[0]);
        let (e_b, g_b) = (3.0, 1.1);
        let s = layout.rot_scale;
        let (ui, thi) = (Vec3::new(0.1, -0.2, 0.05), Vec3::new(0.3, 0.1, -0.2));
        let (uj, thj) = (Vec3::new(-0.05, 0.15, 0.2), Vec3::new(-0.1, 0.25, 0.05));
        let e = [0.01, -0.02, 0.03, 0.015, -0.005, 0.02];
        for kin in [BondKinematics::MidBranch, BondKinematics::Yade] {
            let el = layout.element(nb, g, (e_b, g_b), kin);
            let x = |u: &Vec3, th: &Vec3| {
                nalgebra::Vector6::new(u.x, u.y, u.z, s * th.x, s * th.y, s * th.z)
            };
            let (xi, xj) = (x(&ui, &thi), x(&uj, &thj));
            let ev = vec6(&e);
            // Internal forces r = K x: −(force, torque) on each particle.
            let ri = el.k[0][0] * xi + el.k[0][1] * xj + el.k_ue[0] * ev;
            let rj = el.k[1][0] * xi + el.k[1][1] * xj + el.k_ue[1] * ev;
            let delta = g.kinematic_vector(kin, (&ui, &thi), (&uj, &thj), &e);
            let f = g.forces(kin, e_b, g_b, &delta);
            let want_i = [-f.force, -f.torques[0] / s];
            let want_j = [f.force, -f.torques[1] / s];
            for (r, want) in [(ri, want_i), (rj, want_j)] {
                let got = [
                    r.fixed_rows::<3>(0).into_owned(),
                    r.fixed_rows::<3>(3).into_owned(),
                ];
                for (a, b) in got.iter().zip(&want) {
                    assert!((a - b).norm() < 1e-13, "{kin:?}: {a} vs {b}");
                }
            }
            // The macro-strain row: the bond's share of V σ = G(Hk)ᵀ f.
            let stress =
                el.k_eu_t[0].transpose() * xi + el.k_eu_t[1].transpose() * xj + el.k_ee * ev;
            let want = g.image_strain().transpose() * f.force;
            assert!((stress - want).norm() < 1e-13, "{kin:?}");
            // θ_i–u_j coupling against u_j–θ_i: equal for mid-branch, a times
            // larger for YADE; the companion is symmetric.
            let a = g.shear_scale(kin);
            let (k_th_u, k_u_th) = (block(&el.k[0][1], 3, 0), block(&el.k[1][0], 0, 3));
            assert!((k_th_u - k_u_th.transpose() * a).norm() < 1e-13 * k_th_u.norm());
            let c = &el.companion;
            assert!((c[0][1] - c[1][0].transpose()).norm() < 1e-14);
            if kin == BondKinematics::Yade {
                assert!(a < 0.9 && (k_th_u - k_u_th.transpose()).norm() > 0.1 * k_th_u.norm());
            }
        }
    }

    #[test]
    fn general_assembly_of_mid_branch_is_the_symmetric_one() {
        let (layout, geoms) = layout();
        let sym = layout.assemble(&geoms, 3.0, 1.1);
        let gen = layout.assemble_general(&geoms, 3.0, 1.1, BondKinematics::MidBranch);
        let g = gen.general.as_ref().unwrap();
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-14);
        assert!(close(&sym.values, &gen.values) && close(&sym.values, &g.transposed));
        assert!(close(&sym.values, &g.companion));
        assert!(close(&sym.k_ue, &gen.k_ue) && close(&sym.k_ue, &g.k_eu_t));
        assert!((sym.k_ee - gen.k_ee).norm() < 1e-14);
    }
}
