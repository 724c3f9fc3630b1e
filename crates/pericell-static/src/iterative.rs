//! Iterative solution of `K_uu X = B` by preconditioned conjugate gradients,
//! for systems whose Cholesky factor would be too large (see
//! [`crate::solver::SolverKind`]).
//!
//! The six right-hand sides are iterated together (one fused block-sparse
//! product per iteration, separate scalars per column). `K_uu` is stored by
//! block rows (`b×b` blocks, both triangles) so that the product runs in
//! parallel over particles without write conflicts; every reduction sums
//! fixed chunks in a fixed order, so the result does not depend on the
//! thread count.
//!
//! **Preconditioner** (two-level, additive):
//! `M⁻¹ = D⁻¹ + P (Pᵀ K P)⁻¹ Pᵀ`.
//! `D` is block Jacobi (each particle's `b×b` diagonal block), which removes
//! the local stiffness and unit (translation/rotation) differences. Block
//! Jacobi alone leaves the smooth, long-wavelength modes, whose number of
//! iterations grows with the cell size; the coarse space `P` holds the six
//! rigid-body modes (`u = t + ω × (x − c_a)`, `θ = ω`) of spatial aggregates
//! of about [`AGGREGATE_SIZE`] particles, which represent those modes, and
//! the small dense coarse matrix `Pᵀ K P` is factorized once per solve.
//!
//! **Start**: the affine field (`u = E x`, `θ = 0`), exact for
//! centro-symmetric lattices and close for dense random packings, so only
//! the non-affine fluctuation is iterated. Since the macroscopic stiffness is
//! a minimum of energy, its error is quadratic in the error of the solution:
//! a relative residual of 10⁻⁹ gives the stiffness to round-off.

use crate::{
    assembly::{Assembled, Layout},
    direct::{DirectFactor, DirectSymbolic},
    gmres::{gmres, GmresSettings},
    nodes::{dots, Node, CHUNK_NODES, NRHS},
    StaticError,
};
use faer::{linalg::solvers::Solve, Mat, MatMut, Par, Side};
use nalgebra::SMatrix;
use pericell_core::{Mat3, Vec3};
use rayon::prelude::*;

/// Target number of particles per coarse aggregate.
pub const AGGREGATE_SIZE: usize = 64;
/// Upper bound on the number of aggregates (the coarse matrix is dense,
/// `6 n_agg` square).
const MAX_AGGREGATES: usize = 600;

/// The block-row pattern of `K_uu` and the coarse aggregates (geometry only;
/// no bond moduli).
#[derive(Debug, Clone)]
pub(crate) struct BlockRows {
    b: usize,
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    /// For each block: its lower-storage slot `(base, stride)` and whether
    /// it is stored transposed (block above the diagonal).
    src: Vec<(usize, usize, bool)>,
    /// Aggregate of each node.
    aggregate: Vec<usize>,
    /// Nodes of each aggregate, ascending.
    members: Vec<Vec<usize>>,
    /// Per node: position relative to its aggregate's centroid, divided by
    /// the rotation scale (the rigid modes' lever).
    lever: Vec<Vec3>,
    /// The fixed node (its translations are not in any mode).
    fixed: usize,
}

/// What the iteration achieved.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CgReport {
    pub iterations: usize,
    /// Seconds spent setting up the preconditioner.
    pub setup: f64,
}

impl BlockRows {
    /// The block-row pattern of `layout`, and the aggregates: a grid of
    /// boxes in the fractional coordinates `H⁻¹ x` of the particle positions.
    pub fn new(layout: &Layout, positions: &[Vec3], h_inv: &Mat3) -> Self {
        let n = layout.nodes();
        let b = layout.b;
        let mut per_row: Vec<Vec<(usize, usize, usize, bool)>> = vec![Vec::new(); n];
        for q in 0..n {
            let rows = &layout.brow[layout.bcol_ptr[q]..layout.bcol_ptr[q + 1]];
            let stride = rows.len() * b;
            for (k, &p) in rows.iter().enumerate() {
                let base = b * b * layout.bcol_ptr[q] + k * b;
                per_row[p].push((q, base, stride, false));
                if p != q {
                    per_row[q].push((p, base, stride, true));
                }
            }
        }
        let mut row_ptr = vec![0usize; n + 1];
        let mut col = Vec::new();
        let mut src = Vec::new();
        for (p, mut r) in per_row.into_iter().enumerate() {
            r.sort_unstable_by_key(|e| e.0);
            for (q, base, stride, t) in r {
                col.push(q);
                src.push((base, stride, t));
            }
            row_ptr[p + 1] = col.len();
        }
        // Aggregates: a g×g×g grid in fractional coordinates.
        let target = (n / AGGREGATE_SIZE).clamp(1, MAX_AGGREGATES);
        let g = ((target as f64).cbrt().round() as usize).max(1);
        let mut boxes: Vec<usize> = Vec::with_capacity(n);
        for &p in &layout.node_particle {
            let s = h_inv * positions[p as usize];
            let idx = |v: f64| ((v * g as f64).floor().max(0.0) as usize).min(g - 1);
            boxes.push((idx(s.x) * g + idx(s.y)) * g + idx(s.z));
        }
        let mut box_to_agg = vec![usize::MAX; g * g * g];
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut aggregate = vec![0usize; n];
        for (q, &bx) in boxes.iter().enumerate() {
            if box_to_agg[bx] == usize::MAX {
                box_to_agg[bx] = members.len();
                members.push(Vec::new());
            }
            aggregate[q] = box_to_agg[bx];
            members[box_to_agg[bx]].push(q);
        }
        let mut lever = vec![Vec3::zeros(); n];
        for m in &members {
            let c = m
                .iter()
                .map(|&q| positions[layout.node_particle[q] as usize])
                .sum::<Vec3>()
                / m.len() as f64;
            for &q in m {
                lever[q] = (positions[layout.node_particle[q] as usize] - c) / layout.rot_scale;
            }
        }
        Self {
            b,
            row_ptr,
            col,
            src,
            aggregate,
            members,
            lever,
            fixed: layout.fixed,
        }
    }

    /// Number of coarse aggregates.
    pub fn aggregates(&self) -> usize {
        self.members.len()
    }

    /// Solve `K_uu X = rhs` from the start `x` (both `ndof × 6`,
    /// column-major; `x` is overwritten with the solution).
    pub fn solve(
        &self,
        layout: &Layout,
        values: &[f64],
        rhs: &[f64],
        x: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<CgReport, StaticError> {
        match self.b {
            3 => self.solve_b::<3>(layout, values, rhs, x, tolerance, max_iterations),
            6 => self.solve_b::<6>(layout, values, rhs, x, tolerance, max_iterations),
            b => unreachable!("{b} DOFs per particle"),
        }
    }

    fn solve_b<const B: usize>(
        &self,
        layout: &Layout,
        values: &[f64],
        rhs: &[f64],
        x: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<CgReport, StaticError> {
        let clock = std::time::Instant::now();
        let matrix = BlockMatrix::<B>::new(self, values, values);
        let pre = TwoLevel::new(&matrix, layout)?;
        let setup = clock.elapsed().as_secs_f64();
        let b = gather::<B>(rhs);
        let mut xn = gather::<B>(x);
        let iterations = cg(&matrix, &pre, &b, &mut xn, tolerance, max_iterations)?;
        scatter::<B>(&xn, x);
        Ok(CgReport { iterations, setup })
    }
}

/// The preconditioner of a non-symmetric system: the Cholesky factor of its
/// energy-consistent companion, or (`None`) the companion's two-level
/// preconditioner.
pub(crate) type CompanionFactor<'a> = Option<(&'a DirectSymbolic, &'a DirectFactor)>;

impl BlockRows {
    /// Solve the non-symmetric `K_uu X = rhs` of `asm` (which must hold its
    /// [`crate::assembly::General`] parts) by GMRES from the start `x`,
    /// preconditioned by the companion `Bᵀ M B` (see [`crate::gmres`]).
    pub fn solve_general(
        &self,
        layout: &Layout,
        asm: &Assembled,
        rhs: &[f64],
        x: &mut [f64],
        factor: CompanionFactor<'_>,
        settings: GmresSettings,
    ) -> Result<CgReport, StaticError> {
        match self.b {
            3 => self.solve_general_b::<3>(layout, asm, rhs, x, factor, settings),
            6 => self.solve_general_b::<6>(layout, asm, rhs, x, factor, settings),
            b => unreachable!("{b} DOFs per particle"),
        }
    }

    fn solve_general_b<const B: usize>(
        &self,
        layout: &Layout,
        asm: &Assembled,
        rhs: &[f64],
        x: &mut [f64],
        factor: CompanionFactor<'_>,
        settings: GmresSettings,
    ) -> Result<CgReport, StaticError> {
        let clock = std::time::Instant::now();
        let general = asm.general.as_ref().expect("a non-symmetric system");
        let matrix = BlockMatrix::<B>::new(self, &asm.values, &general.transposed);
        let op = |v: &[Node<B>], y: &mut [Node<B>]| matrix.multiply(v, y);
        let b = gather::<B>(rhs);
        let mut xn = gather::<B>(x);
        let (iterations, setup) = match factor {
            Some((symbolic, f)) => {
                let setup = clock.elapsed().as_secs_f64();
                let pre = |r: &[Node<B>], z: &mut [Node<B>]| {
                    let ndof = r.len() * B;
                    let mut cm = vec![0.0; ndof * NRHS];
                    scatter::<B>(r, &mut cm);
                    let rhs = MatMut::from_column_major_slice_mut(&mut cm, ndof, NRHS);
                    symbolic.solve(f, rhs, Par::rayon(0));
                    z.copy_from_slice(&gather::<B>(&cm));
                };
                (gmres(op, pre, &b, &mut xn, settings)?, setup)
            }
            None => {
                let companion = BlockMatrix::<B>::new(self, &general.companion, &general.companion);
                let two = TwoLevel::new(&companion, layout)?;
                let setup = clock.elapsed().as_secs_f64();
                let pre = |r: &[Node<B>], z: &mut [Node<B>]| two.precondition(r, z);
                (gmres(op, pre, &b, &mut xn, settings)?, setup)
            }
        };
        scatter::<B>(&xn, x);
        Ok(CgReport { iterations, setup })
    }
}

/// Column-major `ndof × NRHS` → nodes.
fn gather<const B: usize>(cm: &[f64]) -> Vec<Node<B>> {
    let ndof = cm.len() / NRHS;
    (0..ndof / B)
        .map(|q| std::array::from_fn(|r| std::array::from_fn(|k| cm[k * ndof + q * B + r])))
        .collect()
}

/// Nodes → column-major `ndof × NRHS`.
fn scatter<const B: usize>(nodes: &[Node<B>], cm: &mut [f64]) {
    let ndof = nodes.len() * B;
    for (q, v) in nodes.iter().enumerate() {
        for r in 0..B {
            for k in 0..NRHS {
                cm[k * ndof + q * B + r] = v[r][k];
            }
        }
    }
}

/// `K_uu` by block rows, both triangles.
pub(crate) struct BlockMatrix<'a, const B: usize> {
    rows: &'a BlockRows,
    val: Vec<[[f64; B]; B]>,
}

impl<'a, const B: usize> BlockMatrix<'a, B> {
    /// The blocks of `K_uu` from its lower blocks (`lower`) and those of
    /// `K_uuᵀ` (`transposed`; the same array for a symmetric matrix).
    pub fn new(rows: &'a BlockRows, lower: &[f64], transposed: &[f64]) -> Self {
        let mut val = vec![[[0.0; B]; B]; rows.col.len()];
        val.par_iter_mut()
            .zip(rows.src.par_iter())
            .for_each(|(blk, &(base, stride, t))| {
                for (r, row) in blk.iter_mut().enumerate() {
                    for (c, v) in row.iter_mut().enumerate() {
                        *v = if t {
                            transposed[base + r * stride + c]
                        } else {
                            lower[base + c * stride + r]
                        };
                    }
                }
            });
        Self { rows, val }
    }

    fn nodes(&self) -> usize {
        self.rows.row_ptr.len() - 1
    }

    /// `y = K x`. Row by row of each block row, so that only one row of
    /// `NRHS` accumulators is live (they stay in registers), reading the
    /// block row's `x` blocks from cache `B` times.
    pub fn multiply(&self, x: &[Node<B>], y: &mut [Node<B>]) {
        y.par_chunks_mut(CHUNK_NODES)
            .enumerate()
            .for_each(|(ch, yc)| {
                for (lp, yp) in yc.iter_mut().enumerate() {
                    let p = ch * CHUNK_NODES + lp;
                    let blocks = self.rows.row_ptr[p]..self.rows.row_ptr[p + 1];
                    for (r, yr) in yp.iter_mut().enumerate() {
                        let mut acc = [0.0; NRHS];
                        for e in blocks.clone() {
                            let a = &self.val[e][r];
                            let xq = &x[self.rows.col[e]];
                            for c in 0..B {
                                for k in 0..NRHS {
                                    acc[k] += a[c] * xq[c][k];
                                }
                            }
                        }
                        *yr = acc;
                    }
                }
            });
    }
}

/// The two-level preconditioner of a symmetric positive definite block
/// matrix: block-Jacobi inverses and the coarse correction.
pub(crate) struct TwoLevel<'a, const B: usize> {
    rows: &'a BlockRows,
    inv_diag: Vec<[[f64; B]; B]>,
    /// Per node, the `B × 6` rigid-mode block of its aggregate.
    modes: Vec<[[f64; 6]; B]>,
    coarse: Option<faer::linalg::solvers::Llt<f64>>,
}

impl<'a, const B: usize> TwoLevel<'a, B> {
    pub fn new(matrix: &BlockMatrix<'a, B>, layout: &Layout) -> Result<Self, StaticError> {
        let rows = matrix.rows;
        let val = &matrix.val;
        let n = matrix.nodes();
        let mut inv_diag = vec![[[0.0; B]; B]; n];
        for (p, inv_p) in inv_diag.iter_mut().enumerate() {
            let e = (rows.row_ptr[p]..rows.row_ptr[p + 1])
                .find(|&e| rows.col[e] == p)
                .expect("diagonal block");
            let d = SMatrix::<f64, B, B>::from_fn(|r, c| val[e][r][c]);
            let inv = d
                .cholesky()
                .ok_or(StaticError::CollectiveMechanism {
                    particle: layout.node_particle[p],
                })?
                .inverse();
            for (r, row) in inv_p.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = inv[(r, c)];
                }
            }
        }
        let modes = (0..n).map(|q| rigid_modes::<B>(rows, q)).collect();
        let mut this = Self {
            rows,
            inv_diag,
            modes,
            coarse: None,
        };
        this.coarse = this.coarse_factor(matrix);
        Ok(this)
    }

    /// `Pᵀ K P`, dense, factorized. A tiny diagonal shift keeps it definite
    /// when an aggregate is too small to carry all six modes (any SPD
    /// preconditioner is valid; see the module docs).
    fn coarse_factor(&self, matrix: &BlockMatrix<B>) -> Option<faer::linalg::solvers::Llt<f64>> {
        let na = self.rows.aggregates();
        if na < 2 {
            // One aggregate: its rigid modes are the (fixed) rigid motions.
            return None;
        }
        let nc = 6 * na;
        let mut a = Mat::<f64>::zeros(nc, nc);
        for p in 0..matrix.nodes() {
            let ap = self.rows.aggregate[p];
            let pp = SMatrix::<f64, B, 6>::from_fn(|r, c| self.modes[p][r][c]);
            for e in self.rows.row_ptr[p]..self.rows.row_ptr[p + 1] {
                let q = self.rows.col[e];
                let aq = self.rows.aggregate[q];
                let k = SMatrix::<f64, B, B>::from_fn(|r, c| matrix.val[e][r][c]);
                let pq = SMatrix::<f64, B, 6>::from_fn(|r, c| self.modes[q][r][c]);
                let blk = pp.transpose() * k * pq;
                for r in 0..6 {
                    for c in 0..6 {
                        a[(6 * ap + r, 6 * aq + c)] += blk[(r, c)];
                    }
                }
            }
        }
        let dmax = (0..nc).map(|i| a[(i, i)]).fold(0.0, f64::max);
        for i in 0..nc {
            a[(i, i)] += 1e-12 * dmax;
        }
        a.llt(Side::Lower).ok()
    }

    /// `z = M⁻¹ r`.
    pub fn precondition(&self, r: &[Node<B>], z: &mut [Node<B>]) {
        z.par_iter_mut()
            .zip(r.par_iter())
            .zip(self.inv_diag.par_iter())
            .for_each(|((zp, rp), d)| {
                let mut acc = [[0.0; NRHS]; B];
                block_mul_add::<B>(&mut acc, d, rp);
                *zp = acc;
            });
        let Some(coarse) = &self.coarse else {
            return;
        };
        // Restriction, per aggregate in member order.
        let na = self.rows.aggregates();
        let parts: Vec<[[f64; NRHS]; 6]> = self
            .rows
            .members
            .par_iter()
            .map(|m| {
                let mut w = [[0.0; NRHS]; 6];
                for &q in m {
                    for (mode, wm) in w.iter_mut().enumerate() {
                        for (dof, rq) in r[q].iter().enumerate() {
                            let v = self.modes[q][dof][mode];
                            if v != 0.0 {
                                for k in 0..NRHS {
                                    wm[k] += v * rq[k];
                                }
                            }
                        }
                    }
                }
                w
            })
            .collect();
        let mut w = Mat::<f64>::zeros(6 * na, NRHS);
        for (a, part) in parts.iter().enumerate() {
            for (mode, row) in part.iter().enumerate() {
                for k in 0..NRHS {
                    w[(6 * a + mode, k)] = row[k];
                }
            }
        }
        coarse.solve_in_place(&mut w);
        // Prolongation.
        z.par_iter_mut().enumerate().for_each(|(q, zq)| {
            let a = self.rows.aggregate[q];
            for (dof, zr) in zq.iter_mut().enumerate() {
                for mode in 0..6 {
                    let v = self.modes[q][dof][mode];
                    if v != 0.0 {
                        for k in 0..NRHS {
                            zr[k] += v * w[(6 * a + mode, k)];
                        }
                    }
                }
            }
        });
    }
}

/// Preconditioned CG from the start `x`; returns the iterations.
fn cg<const B: usize>(
    matrix: &BlockMatrix<B>,
    pre: &TwoLevel<B>,
    rhs: &[Node<B>],
    x: &mut [Node<B>],
    tolerance: f64,
    max_iterations: usize,
) -> Result<usize, StaticError> {
    let n = x.len();
    let zero = [[0.0; NRHS]; B];
    let bnorm = dots::<B>(rhs, rhs).map(f64::sqrt);
    let mut r = vec![zero; n];
    matrix.multiply(x, &mut r);
    r.par_iter_mut().zip(rhs.par_iter()).for_each(|(ri, bi)| {
        for d in 0..B {
            for k in 0..NRHS {
                ri[d][k] = bi[d][k] - ri[d][k];
            }
        }
    });
    let mut z = vec![zero; n];
    pre.precondition(&r, &mut z);
    let mut p = z.clone();
    let mut q = vec![zero; n];
    let mut rz = dots::<B>(&r, &z);
    let mut done = [false; NRHS];
    let relative = |r: &[Node<B>]| -> [f64; NRHS] {
        let rn = dots::<B>(r, r).map(f64::sqrt);
        std::array::from_fn(|k| {
            if bnorm[k] > 0.0 {
                rn[k] / bnorm[k]
            } else {
                0.0
            }
        })
    };
    let mut res = relative(&r);
    let mut it = 0;
    loop {
        for k in 0..NRHS {
            done[k] = done[k] || res[k] <= tolerance;
        }
        if done.iter().all(|d| *d) {
            return Ok(it);
        }
        if it >= max_iterations {
            return Err(StaticError::NotConverged {
                iterations: it,
                residual: res.iter().cloned().fold(0.0, f64::max),
                tolerance,
            });
        }
        matrix.multiply(&p, &mut q);
        let pq = dots::<B>(&p, &q);
        let alpha: [f64; NRHS] = std::array::from_fn(|k| {
            if done[k] || pq[k] <= 0.0 {
                0.0
            } else {
                rz[k] / pq[k]
            }
        });
        x.par_iter_mut()
            .zip(r.par_iter_mut())
            .zip(p.par_iter().zip(q.par_iter()))
            .for_each(|((xi, ri), (pi, qi))| {
                for d in 0..B {
                    for k in 0..NRHS {
                        xi[d][k] += alpha[k] * pi[d][k];
                        ri[d][k] -= alpha[k] * qi[d][k];
                    }
                }
            });
        res = relative(&r);
        pre.precondition(&r, &mut z);
        let rz_new = dots::<B>(&r, &z);
        let beta: [f64; NRHS] = std::array::from_fn(|k| {
            if done[k] || rz[k] == 0.0 {
                0.0
            } else {
                rz_new[k] / rz[k]
            }
        });
        rz = rz_new;
        p.par_iter_mut().zip(z.par_iter()).for_each(|(pi, zi)| {
            for d in 0..B {
                for k in 0..NRHS {
                    pi[d][k] = zi[d][k] + beta[k] * pi[d][k];
                }
            }
        });
        it += 1;
    }
}

/// The `B × 6` rigid-body modes at node `q`: translations `t` and rotations
/// `ω` (scaled by the rotation scale `s`) of its aggregate give
/// `u = t + ω × ℓ`, `s θ = ω` with `ℓ` the scaled lever. The fixed node's
/// translations are constrained, so they take no part.
fn rigid_modes<const B: usize>(rows: &BlockRows, q: usize) -> [[f64; 6]; B] {
    let mut m = [[0.0; 6]; B];
    if q != rows.fixed {
        let l = rows.lever[q];
        // ω × ℓ = −[ℓ]× ω.
        let cross = crate::kinematics::cross_matrix(&l);
        for r in 0..3 {
            m[r][r] = 1.0;
            for c in 0..3 {
                m[r][3 + c] = -cross[(r, c)];
            }
        }
    }
    if B == 6 {
        for r in 0..3 {
            m[3 + r][3 + r] = 1.0;
        }
    }
    m
}

/// `acc += a · x` for a `B×B` block and a `B × NRHS` node.
#[inline(always)]
fn block_mul_add<const B: usize>(acc: &mut Node<B>, a: &[[f64; B]; B], x: &Node<B>) {
    for r in 0..B {
        for c in 0..B {
            let v = a[r][c];
            for k in 0..NRHS {
                acc[r][k] += v * x[c][k];
            }
        }
    }
}
