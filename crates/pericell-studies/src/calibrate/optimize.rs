//! The two small solvers of the calibration, in scaled variables inside a
//! box `[lo, hi]` (vertices outside are clamped to it):
//!
//! - [`broyden`]: a quasi-Newton root finder for square systems `r(x) = 0`
//!   (the staged fits: `n` parameters for `n` targets, residuals in log
//!   space). The Jacobian starts from a physics estimate and is corrected by
//!   Broyden's rank-one update `J ← J + (Δr − J Δx) Δxᵀ / (Δxᵀ Δx)`; each
//!   step is limited to `max_step` in every variable. In one variable this
//!   is the secant method.
//! - [`nelder_mead`]: the derivative-free simplex minimizer of the joint
//!   refinement (reflection 1, expansion 2, contraction ½, shrink ½), started
//!   from a given point with a simplex of relative size `step`.
//!
//! Both call `eval` once per evaluation, and stop as soon as `eval` says the
//! point is good enough, when the evaluations are used up, or when they stop
//! making progress. Evaluation errors end the search and are returned.

use nalgebra::{DMatrix, DVector};

/// What an evaluation returns to a solver.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Residuals (Broyden) or any values (Nelder–Mead ignores them).
    pub residual: Vec<f64>,
    /// The objective (Nelder–Mead) or the residual norm (Broyden).
    pub misfit: f64,
    /// Every target is within its tolerance: stop here.
    pub good_enough: bool,
}

/// Why a search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SearchEnd {
    /// An evaluation was good enough.
    Converged,
    /// The evaluation budget was used up.
    Budget,
    /// Steps or the simplex became too small to change anything, or three
    /// evaluations in a row did not improve.
    NoProgress,
    /// The step ran into the box and stayed there: the root lies beyond it.
    AtBound,
}

impl SearchEnd {
    /// The name as written in JSON (`converged`, `budget`, `no-progress`,
    /// `at-bound`).
    pub fn name(self) -> &'static str {
        match self {
            SearchEnd::Converged => "converged",
            SearchEnd::Budget => "budget",
            SearchEnd::NoProgress => "no-progress",
            SearchEnd::AtBound => "at-bound",
        }
    }
}

/// The best point a search found.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// Best point.
    pub x: Vec<f64>,
    /// Its evaluation.
    pub best: Evaluation,
    /// Evaluations made.
    pub evaluations: usize,
    /// Why it stopped.
    pub end: SearchEnd,
    /// Broyden's last Jacobian estimate, row-major (empty for Nelder–Mead).
    pub jacobian: Vec<f64>,
}

fn clamp(x: &mut [f64], lo: &[f64], hi: &[f64]) {
    for ((v, l), h) in x.iter_mut().zip(lo).zip(hi) {
        *v = v.clamp(*l, *h);
    }
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

/// Solve `r(x) = 0` from `x0`, whose evaluation `e0` is known, with the
/// starting Jacobian `jac0` (row i: ∂r_i/∂x). At most `max_evals` new
/// evaluations. With `keep_sign`, the diagonal of the Jacobian keeps the sign
/// of `jac0`'s and at least a fifth of its size (a safeguarded secant, for
/// responses known to grow with their variable: a flat or noisy stretch must
/// not send the search backwards).
#[allow(clippy::too_many_arguments)]
pub fn broyden<E>(
    x0: &[f64],
    e0: Evaluation,
    jac0: &DMatrix<f64>,
    lo: &[f64],
    hi: &[f64],
    max_step: f64,
    max_evals: usize,
    keep_sign: bool,
    eval: &mut dyn FnMut(&[f64]) -> Result<Evaluation, E>,
) -> Result<SearchResult, E> {
    let n = x0.len();
    let mut x = DVector::from_column_slice(x0);
    let mut r = DVector::from_column_slice(&e0.residual);
    let mut jac = jac0.clone();
    let mut best = SearchResult {
        x: x0.to_vec(),
        best: e0.clone(),
        evaluations: 0,
        end: SearchEnd::Budget,
        jacobian: row_major(jac0),
    };
    if e0.good_enough {
        best.end = SearchEnd::Converged;
        return Ok(best);
    }
    let mut stuck = 0;
    for k in 0..max_evals {
        // Least-squares Newton step (SVD copes with a singular estimate).
        let svd = jac.clone().svd(true, true);
        let mut dx = match svd.solve(&(-&r), 1e-12) {
            Ok(d) => d,
            Err(_) => break,
        };
        let m = dx.amax();
        if m > max_step {
            dx *= max_step / m;
        }
        let mut xn: Vec<f64> = (&x + &dx).iter().copied().collect();
        clamp(&mut xn, lo, hi);
        let xn = DVector::from_vec(xn);
        let dx = &xn - &x;
        if dx.amax() < 1e-9 {
            // Pinned at the box: the target lies beyond it.
            best.end = SearchEnd::AtBound;
            best.evaluations = k;
            return Ok(best);
        }
        let e = eval(xn.as_slice())?;
        best.evaluations = k + 1;
        let rn = DVector::from_column_slice(&e.residual);
        if e.misfit < best.best.misfit {
            best.x = xn.iter().copied().collect();
            best.best = e.clone();
            stuck = 0;
        } else {
            stuck += 1;
        }
        if e.good_enough {
            best.end = SearchEnd::Converged;
            return Ok(best);
        }
        if stuck >= 3 {
            best.end = SearchEnd::NoProgress;
            return Ok(best);
        }
        let dr = &rn - &r;
        let denom = dx.dot(&dx);
        jac += (&dr - &jac * &dx) * dx.transpose() / denom;
        if keep_sign {
            for i in 0..n {
                let j0 = jac0[(i, i)];
                if jac[(i, i)] * j0.signum() < 0.2 * j0.abs() {
                    jac[(i, i)] = 0.2 * j0;
                }
            }
        }
        best.jacobian = row_major(&jac);
        x = xn;
        r = rn;
        debug_assert_eq!(x.len(), n);
    }
    best.end = SearchEnd::Budget;
    Ok(best)
}

/// Minimize from `x0` (evaluation `e0` known) with an initial simplex of
/// `x0 + step·e_i` (towards the inside of the box). At most `max_evals` new
/// evaluations; stops when the simplex is smaller than `x_tol` in every
/// variable.
#[allow(clippy::too_many_arguments)]
pub fn nelder_mead<E>(
    x0: &[f64],
    e0: Evaluation,
    step: f64,
    lo: &[f64],
    hi: &[f64],
    x_tol: f64,
    max_evals: usize,
    eval: &mut dyn FnMut(&[f64]) -> Result<Evaluation, E>,
) -> Result<SearchResult, E> {
    let n = x0.len();
    let mut used = 0usize;
    let mut simplex: Vec<(Vec<f64>, Evaluation)> = vec![(x0.to_vec(), e0.clone())];
    let done = |s: &[(Vec<f64>, Evaluation)], used: usize, end: SearchEnd| {
        let b = s
            .iter()
            .min_by(|a, b| a.1.misfit.total_cmp(&b.1.misfit))
            .expect("non-empty simplex");
        SearchResult {
            x: b.0.clone(),
            best: b.1.clone(),
            evaluations: used,
            end,
            jacobian: Vec::new(),
        }
    };
    if e0.good_enough {
        return Ok(done(&simplex, 0, SearchEnd::Converged));
    }
    macro_rules! try_eval {
        ($p:expr) => {{
            if used >= max_evals {
                return Ok(done(&simplex, used, SearchEnd::Budget));
            }
            let mut p: Vec<f64> = $p;
            clamp(&mut p, lo, hi);
            let e = eval(&p)?;
            used += 1;
            let good = e.good_enough;
            let pair = (p, e);
            if good {
                simplex.push(pair);
                return Ok(done(&simplex, used, SearchEnd::Converged));
            }
            pair
        }};
    }
    for i in 0..n {
        let mut p = x0.to_vec();
        // Step into the box: away from the nearer bound.
        let s = if x0[i] + step > hi[i] { -step } else { step };
        p[i] += s;
        let v = try_eval!(p);
        simplex.push(v);
    }
    loop {
        simplex.sort_by(|a, b| a.1.misfit.total_cmp(&b.1.misfit));
        let size = (0..n)
            .map(|i| {
                let (mn, mx) = simplex.iter().fold((f64::MAX, f64::MIN), |(a, b), v| {
                    (a.min(v.0[i]), b.max(v.0[i]))
                });
                mx - mn
            })
            .fold(0.0, f64::max);
        if size < x_tol {
            return Ok(done(&simplex, used, SearchEnd::NoProgress));
        }
        let worst = simplex[n].clone();
        let centroid: Vec<f64> = (0..n)
            .map(|i| simplex[..n].iter().map(|v| v.0[i]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            centroid
                .iter()
                .zip(&worst.0)
                .map(|(c, w)| c + t * (c - w))
                .collect()
        };
        let refl = try_eval!(along(1.0));
        if refl.1.misfit < simplex[0].1.misfit {
            let exp = try_eval!(along(2.0));
            simplex[n] = if exp.1.misfit < refl.1.misfit {
                exp
            } else {
                refl
            };
            continue;
        }
        if refl.1.misfit < simplex[n - 1].1.misfit {
            simplex[n] = refl;
            continue;
        }
        let t = if refl.1.misfit < worst.1.misfit {
            0.5
        } else {
            -0.5
        };
        let con = try_eval!(along(t));
        if con.1.misfit < worst.1.misfit.min(refl.1.misfit) {
            simplex[n] = con;
            continue;
        }
        // Shrink towards the best vertex.
        let best = simplex[0].0.clone();
        for k in 1..=n {
            let p: Vec<f64> = best
                .iter()
                .zip(&simplex[k].0)
                .map(|(b, v)| b + 0.5 * (v - b))
                .collect();
            simplex[k] = try_eval!(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    fn square(residual: Vec<f64>, tol: f64) -> Evaluation {
        let misfit = residual.iter().map(|r| r * r).sum::<f64>();
        Evaluation {
            good_enough: residual.iter().all(|r| r.abs() < tol),
            residual,
            misfit,
        }
    }

    #[test]
    fn broyden_solves_a_nonlinear_system_from_a_rough_jacobian() {
        // r = (x0³ + x1 − 2, x0 − x1²): root (1, 1).
        let f = |x: &[f64]| vec![x[0].powi(3) + x[1] - 2.0, x[0] - x[1] * x[1]];
        let x0 = [1.5, 0.6];
        let e0 = square(f(&x0), 1e-8);
        let jac = DMatrix::from_row_slice(2, 2, &[5.0, 1.0, 1.0, -1.0]);
        let mut count = 0;
        let r = broyden::<Infallible>(
            &x0,
            e0,
            &jac,
            &[-5.0, -5.0],
            &[5.0, 5.0],
            0.5,
            30,
            false,
            &mut |x| {
                count += 1;
                Ok(square(f(x), 1e-8))
            },
        )
        .unwrap();
        assert_eq!(r.end, SearchEnd::Converged);
        assert_eq!(r.evaluations, count);
        assert!((r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn broyden_reports_a_root_beyond_the_box() {
        // r = x − 3 with x ≤ 2: ends pinned at the bound without converging.
        let x0 = [0.0];
        let jac = DMatrix::from_row_slice(1, 1, &[1.0]);
        let r = broyden::<Infallible>(
            &x0,
            square(vec![-3.0], 1e-6),
            &jac,
            &[-2.0],
            &[2.0],
            1.0,
            20,
            false,
            &mut |x| Ok(square(vec![x[0] - 3.0], 1e-6)),
        )
        .unwrap();
        assert_eq!(r.end, SearchEnd::AtBound);
        assert_eq!(r.x, vec![2.0]);
    }

    #[test]
    fn safeguarded_secant_crosses_a_flat_stretch() {
        // r = x − 2 except flat on [0.5, 1.5]: a plain secant stalls there.
        let f = |x: f64| {
            if (0.5..1.5).contains(&x) {
                -1.0
            } else {
                x - 2.0
            }
        };
        let jac = DMatrix::from_row_slice(1, 1, &[1.0]);
        let run = |keep: bool| {
            broyden::<Infallible>(
                &[0.0],
                square(vec![f(0.0)], 1e-6),
                &jac,
                &[-5.0],
                &[5.0],
                0.7,
                30,
                keep,
                &mut |x| Ok(square(vec![f(x[0])], 1e-6)),
            )
            .unwrap()
        };
        let r = run(true);
        assert_eq!(r.end, SearchEnd::Converged, "{r:?}");
        assert!((r.x[0] - 2.0).abs() < 1e-6);
    }

    #[test]
    fn nelder_mead_minimizes_rosenbrock_and_respects_the_box() {
        let rosen = |x: &[f64]| {
            let m = (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
            Evaluation {
                residual: vec![],
                misfit: m,
                good_enough: m < 1e-10,
            }
        };
        let x0 = [-1.2, 1.0];
        let r = nelder_mead::<Infallible>(
            &x0,
            rosen(&x0),
            0.5,
            &[-3.0, -3.0],
            &[3.0, 3.0],
            1e-12,
            2000,
            &mut |x| Ok(rosen(x)),
        )
        .unwrap();
        assert_eq!(r.end, SearchEnd::Converged, "{r:?}");
        assert!((r.x[0] - 1.0).abs() < 1e-4 && (r.x[1] - 1.0).abs() < 1e-4);
        // Minimum outside the box: ends on the bound.
        let shifted = |x: &[f64]| Evaluation {
            residual: vec![],
            misfit: (x[0] - 5.0).powi(2) + x[1] * x[1],
            good_enough: false,
        };
        let r = nelder_mead::<Infallible>(
            &[0.0, 0.5],
            shifted(&[0.0, 0.5]),
            0.5,
            &[-2.0, -2.0],
            &[2.0, 2.0],
            1e-9,
            500,
            &mut |x| Ok(shifted(x)),
        )
        .unwrap();
        assert!((r.x[0] - 2.0).abs() < 1e-6 && r.x[1].abs() < 1e-4, "{r:?}");
        assert_ne!(r.end, SearchEnd::Converged);
    }
}
