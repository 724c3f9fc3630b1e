//! Direct solution of `K_uu X = B` by sparse Cholesky (faer).
//!
//! The fill-reducing ordering is computed once, on the node graph (one
//! vertex per particle instead of per DOF, 36× smaller than the scalar
//! pattern), by approximate minimum degree, and expanded to the DOFs so that
//! each particle's DOFs stay together (they form natural supernodes). The
//! symbolic factor of the node graph predicts the size and work of the
//! scalar one ([`Prediction`]) before committing to it. The
//! symbolic factorization depends only on this pattern, so it is computed
//! once per [`Layout`] and reused for every pair of bond moduli; each call
//! then costs one numeric factorization and one multi-column solve.
//!
//! A pivot `L_jj² < PIVOT_TOLERANCE · K_jj` means that DOF `j` is (to
//! round-off) a linear combination of the earlier ones: a collective
//! mechanism. It is reported with the particle it belongs to instead of
//! returning a meaningless solution.

use crate::{assembly::Layout, StaticError};
use faer::{
    dyn_stack::{MemBuffer, MemStack},
    linalg::cholesky::llt::factor::LltError,
    perm::PermRef,
    sparse::{
        linalg::{
            amd,
            cholesky::{
                factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
                SymbolicCholeskyRaw, SymmetricOrdering,
            },
        },
        SparseColMatRef, SymbolicSparseColMatRef,
    },
    Conj, MatMut, Par, Side,
};

/// Pivots below this fraction of their diagonal entry mark a mechanism.
pub const PIVOT_TOLERANCE: f64 = 1e-11;

/// The ordering of one layout and the predicted cost of its factor.
#[derive(Debug, Clone)]
pub(crate) struct Prediction {
    /// Node ordering: position `k` holds node `fwd[k]`.
    fwd: Vec<usize>,
    /// Predicted entries of the scalar Cholesky factor.
    pub factor_entries: f64,
    /// Predicted multiply-adds of one numeric factorization.
    pub flops: f64,
}

impl Prediction {
    /// Order the node graph (AMD) and analyse its symbolic factor, which
    /// is the scalar one with every entry a `b×b` block: the scalar factor
    /// has about `b²` times its entries and `b³` times its work. This costs
    /// a fraction of the scalar analysis, so the choice between direct and
    /// iterative solvers is cheap even when the factor would be huge.
    pub fn new(layout: &Layout) -> Result<Self, StaticError> {
        let n = layout.nodes();
        let b = layout.b as f64;
        let graph =
            SymbolicSparseColMatRef::new_checked(n, n, &layout.bcol_ptr, None, &layout.brow);
        let mut fwd = vec![0usize; n];
        let mut inv = vec![0usize; n];
        let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n, layout.brow.len()))
            .map_err(|_| StaticError::Factorization("out of memory for the ordering".into()))?;
        amd::order(
            &mut fwd,
            &mut inv,
            graph,
            amd::Control::default(),
            MemStack::new(&mut mem),
        )
        .map_err(|e| StaticError::Factorization(format!("ordering: {e:?}")))?;
        let node_symbolic = factorize_symbolic_cholesky(
            graph,
            Side::Lower,
            SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n)),
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| StaticError::Factorization(format!("symbolic analysis: {e:?}")))?;
        Ok(Self {
            factor_entries: b * b * node_symbolic.len_val() as f64,
            flops: b * b * b * estimate_flops(&node_symbolic),
            fwd,
        })
    }
}

/// The symbolic Cholesky factorization of one layout.
#[derive(Debug)]
pub(crate) struct DirectSymbolic {
    symbolic: SymbolicCholesky<usize>,
    /// Scalar permutation: position `k` of the factor holds DOF `fwd[k]`.
    fwd: Vec<usize>,
    /// Estimated multiply-adds of one numeric factorization.
    pub flops: f64,
}

/// A numeric factorization.
pub(crate) struct DirectFactor {
    values: Vec<f64>,
}

impl DirectSymbolic {
    /// Analyse the scalar pattern with the node ordering of `prediction`,
    /// expanded to the DOFs so that each particle's DOFs stay together.
    pub fn new(layout: &Layout, prediction: &Prediction) -> Result<Self, StaticError> {
        let n = layout.nodes();
        let b = layout.b;
        let ndof = n * b;
        let mut fwd = vec![0usize; ndof];
        let mut inv = vec![0usize; ndof];
        for k in 0..n {
            for s in 0..b {
                fwd[k * b + s] = prediction.fwd[k] * b + s;
            }
        }
        for (k, &f) in fwd.iter().enumerate() {
            inv[f] = k;
        }
        let pattern = SymbolicSparseColMatRef::new_checked(
            ndof,
            ndof,
            &layout.col_ptr,
            None,
            &layout.row_idx,
        );
        let symbolic = factorize_symbolic_cholesky(
            pattern,
            Side::Lower,
            SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, ndof)),
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| StaticError::Factorization(format!("symbolic analysis: {e:?}")))?;
        let flops = estimate_flops(&symbolic);
        Ok(Self {
            symbolic,
            fwd,
            flops,
        })
    }

    /// Entries of the Cholesky factor (8 bytes each).
    pub fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Numeric factorization of `K_uu` (values on the layout's pattern).
    pub fn factor(
        &self,
        layout: &Layout,
        values: &[f64],
        par: Par,
    ) -> Result<DirectFactor, StaticError> {
        let ndof = layout.ndof();
        let pattern = SymbolicSparseColMatRef::new_checked(
            ndof,
            ndof,
            &layout.col_ptr,
            None,
            &layout.row_idx,
        );
        let a = SparseColMatRef::new(pattern, values);
        let mut l = Vec::new();
        l.try_reserve_exact(self.symbolic.len_val()).map_err(|_| {
            StaticError::Factorization(format!(
                "out of memory for a Cholesky factor of {} entries; use SolverKind::Iterative",
                self.symbolic.len_val()
            ))
        })?;
        l.resize(self.symbolic.len_val(), 0.0);
        let mut mem = MemBuffer::try_new(
            self.symbolic
                .factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        )
        .map_err(|_| StaticError::Factorization("out of memory for the factorization".into()))?;
        let res = self.symbolic.factorize_numeric_llt(
            &mut l,
            a,
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        if let Err(LltError::NonPositivePivot { index }) = res {
            return Err(self.mechanism_at(layout, index));
        }
        let factor = DirectFactor { values: l };
        self.check_pivots(layout, values, &factor)?;
        Ok(factor)
    }

    fn mechanism_at(&self, layout: &Layout, index: usize) -> StaticError {
        let dof = self.fwd[index.min(self.fwd.len() - 1)];
        StaticError::CollectiveMechanism {
            particle: layout.node_particle[dof / layout.b],
        }
    }

    /// Reject round-off-sized pivots (see the module docs).
    fn check_pivots(
        &self,
        layout: &Layout,
        values: &[f64],
        f: &DirectFactor,
    ) -> Result<(), StaticError> {
        // Diagonal of K_uu in factor order.
        let ndof = layout.ndof();
        let diag: Vec<f64> = (0..ndof)
            .map(|j| {
                let range = layout.col_ptr[j]..layout.col_ptr[j + 1];
                layout.row_idx[range.clone()]
                    .iter()
                    .zip(&values[range])
                    .find(|(&i, _)| i == j)
                    .map_or(0.0, |(_, &v)| v)
            })
            .collect();
        let check = |k: usize, ljj: f64| -> Result<(), StaticError> {
            let a = diag[self.fwd[k]];
            if ljj.is_nan() || ljj * ljj < PIVOT_TOLERANCE * a {
                return Err(self.mechanism_at(layout, k));
            }
            Ok(())
        };
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => {
                for sn in 0..s.n_supernodes() {
                    let begin = s.supernode_begin()[sn];
                    let end = s.supernode_end()[sn];
                    let ncols = end - begin;
                    let nrows = ncols + s.supernode(sn).pattern().len();
                    let base = s.col_ptr_for_val()[sn];
                    for t in 0..ncols {
                        check(begin + t, f.values[base + t * nrows + t])?;
                    }
                }
            }
            SymbolicCholeskyRaw::Simplicial(s) => {
                for j in 0..s.ncols() {
                    for e in s.col_ptr()[j]..s.col_ptr()[j + 1] {
                        if s.row_idx()[e] == j {
                            check(j, f.values[e])?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Solve `K_uu X = B` in place for the columns of `rhs`.
    pub fn solve(&self, f: &DirectFactor, rhs: MatMut<'_, f64>, par: Par) {
        let mut mem = MemBuffer::new(
            self.symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), par),
        );
        LltRef::new(&self.symbolic, &f.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            par,
            MemStack::new(&mut mem),
        );
    }
}

/// Multiply-adds of the numeric factorization: `Σ_j c_j²` over the column
/// counts `c_j` of the factor.
fn estimate_flops(symbolic: &SymbolicCholesky<usize>) -> f64 {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Supernodal(s) => (0..s.n_supernodes())
            .map(|sn| {
                let nc = (s.supernode_end()[sn] - s.supernode_begin()[sn]) as f64;
                let m = s.supernode(sn).pattern().len() as f64;
                // Σ_{t=1}^{nc} (m + t)².
                nc * m * m + m * nc * (nc + 1.0) + nc * (nc + 1.0) * (2.0 * nc + 1.0) / 6.0
            })
            .sum(),
        SymbolicCholeskyRaw::Simplicial(s) => s
            .col_ptr()
            .windows(2)
            .map(|w| ((w[1] - w[0]) as f64).powi(2))
            .sum(),
    }
}
