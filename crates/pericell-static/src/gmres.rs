//! Right-preconditioned restarted GMRES for `K_uu X = B` when `K_uu` is not
//! symmetric (YADE kinematics, see [`crate::kinematics`]).
//!
//! The six right-hand sides are iterated together, as in the conjugate
//! gradients of [`crate::iterative`]: one fused operator product and one
//! fused preconditioner application per iteration, a separate Krylov basis,
//! Hessenberg matrix and Givens rotations per column. Each cycle builds at
//! most `restart` basis vectors of `K M⁻¹` by modified Gram–Schmidt, and the
//! column's correction `M⁻¹ V y` minimizes `‖b − K x‖` over the cycle's
//! space; with right preconditioning the Givens estimate is the true
//! residual of `K x = b` (up to round-off), and every cycle starts from the
//! recomputed true residual. A column stops once its estimate is below the
//! tolerance (or its Krylov space is invariant: the correction is then
//! exact); the iteration ends when every column's true residual is below
//! it. All reductions are the fixed-order per-column dot products of
//! [`crate::nodes`], so the result does not depend on the thread count.
//!
//! The preconditioner `M` is the energy-consistent companion `Bᵀ M B` of the
//! YADE system (factorized by Cholesky, or its two-level approximation):
//! `K − Bᵀ M B = (A − B)ᵀ M B` only differs in the translational shear rows,
//! by the factor `1 − a` (`a = (r_i + r_j)/l0`), so the preconditioned
//! operator is a moderate perturbation of the identity and few cycles are
//! needed.

use crate::{
    nodes::{dots, Node, NRHS},
    StaticError,
};
use rayon::prelude::*;

/// Stopping rule of GMRES.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GmresSettings {
    /// Relative residual `‖b − K x‖/‖b‖` at which a column stops.
    pub tolerance: f64,
    /// Basis vectors per cycle.
    pub restart: usize,
    /// Total iterations (operator products in the cycles) allowed.
    pub max_iterations: usize,
}

/// Per-column Arnoldi state of one cycle.
struct Cycle {
    /// `h[i][j][k]`: entry `(i, j)` of column `k`'s Hessenberg matrix, already
    /// rotated to upper triangular form for the accepted steps.
    h: Vec<Vec<[f64; NRHS]>>,
    /// Givens rotations `(cos, sin)` per step.
    rotations: Vec<[(f64, f64); NRHS]>,
    /// Rotated right-hand side `β e₁`.
    g: Vec<[f64; NRHS]>,
    /// Accepted steps per column.
    steps: [usize; NRHS],
    /// Columns still iterating.
    active: [bool; NRHS],
}

/// Solve `K X = rhs` from the start `x` (overwritten), with `op` the product
/// `y = K x` and `pre` the preconditioner `z = M⁻¹ r`; returns the
/// iterations.
pub(crate) fn gmres<const B: usize>(
    op: impl Fn(&[Node<B>], &mut [Node<B>]),
    pre: impl Fn(&[Node<B>], &mut [Node<B>]),
    rhs: &[Node<B>],
    x: &mut [Node<B>],
    settings: GmresSettings,
) -> Result<usize, StaticError> {
    let n = x.len();
    let zero = [[0.0; NRHS]; B];
    let restart = settings.restart.max(1);
    let bnorm = dots::<B>(rhs, rhs).map(f64::sqrt);
    let mut basis: Vec<Vec<Node<B>>> = Vec::new();
    let (mut r, mut z, mut w) = (vec![zero; n], vec![zero; n], vec![zero; n]);
    let mut total = 0;
    loop {
        op(x, &mut r);
        r.par_iter_mut().zip(rhs.par_iter()).for_each(|(ri, bi)| {
            for d in 0..B {
                for k in 0..NRHS {
                    ri[d][k] = bi[d][k] - ri[d][k];
                }
            }
        });
        let beta = dots::<B>(&r, &r).map(f64::sqrt);
        let relative = relative_to(&beta, &bnorm);
        if relative.iter().all(|&v| v <= settings.tolerance) {
            return Ok(total);
        }
        if total >= settings.max_iterations {
            return Err(StaticError::NotConverged {
                iterations: total,
                residual: relative.iter().cloned().fold(0.0, f64::max),
                tolerance: settings.tolerance,
            });
        }
        let active = relative.map(|v| v > settings.tolerance);
        let mut cycle = Cycle::new(restart, beta, active);
        if basis.is_empty() {
            basis.push(vec![zero; n]);
        }
        scale_into(&r, &beta, &active, &mut basis[0]);
        for j in 0..restart {
            if basis.len() < j + 2 {
                basis.push(vec![zero; n]);
            }
            pre(&basis[j], &mut z);
            op(&z, &mut w);
            let (done, next) = basis.split_at_mut(j + 1);
            let hn = orthogonalize(&mut w, done, &mut cycle, j);
            scale_into(&w, &hn, &cycle.active, &mut next[0]);
            cycle.rotate(j, &hn, &bnorm, settings.tolerance);
            total += 1;
            if !cycle.active.iter().any(|a| *a) || total >= settings.max_iterations {
                break;
            }
        }
        // x += M⁻¹ V y, per column.
        let y = cycle.solve();
        w.par_iter_mut().for_each(|wi| *wi = zero);
        for (i, v) in basis.iter().enumerate().take(restart) {
            let yi: [f64; NRHS] = std::array::from_fn(|k| y[k].get(i).copied().unwrap_or(0.0));
            axpy(&mut w, &yi, v);
        }
        pre(&w, &mut z);
        axpy(x, &[1.0; NRHS], &z);
    }
}

/// `v / norm` per column of `active`, zero elsewhere.
fn scale_into<const B: usize>(
    v: &[Node<B>],
    norm: &[f64; NRHS],
    active: &[bool; NRHS],
    out: &mut [Node<B>],
) {
    let s: [f64; NRHS] = std::array::from_fn(|k| {
        if active[k] && norm[k] > 0.0 {
            1.0 / norm[k]
        } else {
            0.0
        }
    });
    out.par_iter_mut().zip(v.par_iter()).for_each(|(o, vi)| {
        for d in 0..B {
            for k in 0..NRHS {
                o[d][k] = s[k] * vi[d][k];
            }
        }
    });
}

/// `y += a v` per column.
fn axpy<const B: usize>(y: &mut [Node<B>], a: &[f64; NRHS], v: &[Node<B>]) {
    y.par_iter_mut().zip(v.par_iter()).for_each(|(yi, vi)| {
        for d in 0..B {
            for k in 0..NRHS {
                yi[d][k] += a[k] * vi[d][k];
            }
        }
    });
}

/// Modified Gram–Schmidt of `w` against the basis `v_0..v_j`: stores
/// `h_ij` in column `j` of the cycle's Hessenberg matrices and returns
/// `‖w‖` after the projections.
fn orthogonalize<const B: usize>(
    w: &mut [Node<B>],
    basis: &[Vec<Node<B>>],
    cycle: &mut Cycle,
    j: usize,
) -> [f64; NRHS] {
    for (i, v) in basis.iter().enumerate() {
        let h = dots::<B>(w, v);
        let h: [f64; NRHS] = std::array::from_fn(|k| if cycle.active[k] { h[k] } else { 0.0 });
        cycle.h[i][j] = h;
        axpy(w, &h.map(|v| -v), v);
    }
    dots::<B>(w, w).map(f64::sqrt)
}

impl Cycle {
    fn new(restart: usize, beta: [f64; NRHS], active: [bool; NRHS]) -> Self {
        let mut g = vec![[0.0; NRHS]; restart + 1];
        g[0] = beta;
        Self {
            h: vec![vec![[0.0; NRHS]; restart]; restart + 1],
            rotations: vec![[(1.0, 0.0); NRHS]; restart],
            g,
            steps: [0; NRHS],
            active,
        }
    }

    /// Accept step `j` of the active columns: `h_{j+1,j} = hn`, apply the
    /// earlier rotations and a new one, and stop the columns whose residual
    /// estimate `|g_{j+1}|/‖b‖` is below `tolerance` or whose space is
    /// invariant (`hn = 0`).
    fn rotate(&mut self, j: usize, hn: &[f64; NRHS], bnorm: &[f64; NRHS], tolerance: f64) {
        let active = self.active;
        for k in (0..NRHS).filter(|&k| active[k]) {
            for i in 0..j {
                let (c, s) = self.rotations[i][k];
                let (a, b) = (self.h[i][j][k], self.h[i + 1][j][k]);
                self.h[i][j][k] = c * a + s * b;
                self.h[i + 1][j][k] = -s * a + c * b;
            }
            let (a, b) = (self.h[j][j][k], hn[k]);
            let rho = a.hypot(b);
            let (c, s) = if rho > 0.0 {
                (a / rho, b / rho)
            } else {
                (1.0, 0.0)
            };
            self.rotations[j][k] = (c, s);
            self.h[j][j][k] = rho;
            self.h[j + 1][j][k] = 0.0;
            let gj = self.g[j][k];
            self.g[j][k] = c * gj;
            self.g[j + 1][k] = -s * gj;
            self.steps[k] = j + 1;
            let estimate = if bnorm[k] > 0.0 {
                self.g[j + 1][k].abs() / bnorm[k]
            } else {
                0.0
            };
            if estimate <= tolerance || hn[k] == 0.0 || rho == 0.0 {
                self.active[k] = false;
            }
        }
    }

    /// The coefficients `y` of each column: `R y = g` by back substitution
    /// over its accepted steps.
    fn solve(&self) -> [Vec<f64>; NRHS] {
        std::array::from_fn(|k| {
            let m = self.steps[k];
            let mut y = vec![0.0; m];
            for i in (0..m).rev() {
                let mut v = self.g[i][k];
                for (l, yl) in y.iter().enumerate().skip(i + 1) {
                    v -= self.h[i][l][k] * yl;
                }
                let d = self.h[i][i][k];
                y[i] = if d != 0.0 { v / d } else { 0.0 };
            }
            y
        })
    }
}

/// `‖r_k‖/‖b_k‖` (0 for a zero right-hand side, as in the conjugate
/// gradients).
fn relative_to(rn: &[f64; NRHS], bnorm: &[f64; NRHS]) -> [f64; NRHS] {
    std::array::from_fn(|k| {
        if bnorm[k] > 0.0 {
            rn[k] / bnorm[k]
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small non-symmetric tridiagonal operator on nodes of 3 DOFs.
    fn op(x: &[Node<3>], y: &mut [Node<3>]) {
        let n = x.len();
        for q in 0..n {
            for d in 0..3 {
                for k in 0..NRHS {
                    let mut v = (4.0 + d as f64) * x[q][d][k];
                    if q > 0 {
                        v -= 1.3 * x[q - 1][d][k];
                    }
                    if q + 1 < n {
                        v -= 0.4 * x[q + 1][d][k];
                    }
                    y[q][d][k] = v;
                }
            }
        }
    }

    #[test]
    fn solves_a_non_symmetric_system_with_restarts() {
        let n = 200;
        let exact: Vec<Node<3>> = (0..n)
            .map(|q| {
                std::array::from_fn(|d| {
                    std::array::from_fn(|k| ((q * 7 + d * 3 + k) % 11) as f64 - 5.0)
                })
            })
            .collect();
        let mut rhs = vec![[[0.0; NRHS]; 3]; n];
        op(&exact, &mut rhs);
        let jacobi = |r: &[Node<3>], z: &mut [Node<3>]| {
            for (zq, rq) in z.iter_mut().zip(r) {
                for d in 0..3 {
                    for k in 0..NRHS {
                        zq[d][k] = rq[d][k] / (4.0 + d as f64);
                    }
                }
            }
        };
        let mut x = vec![[[0.0; NRHS]; 3]; n];
        let settings = GmresSettings {
            tolerance: 1e-12,
            restart: 5,
            max_iterations: 500,
        };
        let it = gmres(op, jacobi, &rhs, &mut x, settings).unwrap();
        assert!(it > 5, "restarted: {it}");
        let err = x
            .iter()
            .zip(&exact)
            .flat_map(|(a, b)| (0..3).flat_map(move |d| (0..NRHS).map(move |k| a[d][k] - b[d][k])))
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(err < 1e-10, "{err}");
        // Too few iterations: an error, not a wrong answer.
        let mut x = vec![[[0.0; NRHS]; 3]; n];
        let few = GmresSettings {
            max_iterations: 3,
            ..settings
        };
        assert!(matches!(
            gmres(op, jacobi, &rhs, &mut x, few),
            Err(StaticError::NotConverged { .. })
        ));
    }
}
