//! The joint secant stage: one Broyden search in all three inelastic
//! variables x = (ln ε0, ln(εf/ε0 − 1), ln(c0/(E_b ε0))) for the three log
//! residuals ln(f_t/f_t*), ln(s/s*) (s the softening target: G_F or a
//! post-peak strain) and ln(f_c/f_c*), for when the compression cycles do
//! not settle. They assume that c0 carries f_c/f_t and εf the softening;
//! in YADE's CPM model f_c moves with εf as much as with c0 (bonds are
//! deleted in tension before the cohesion matters), and the cycles chase
//! each other. The search starts from the best evaluation that measured
//! all three, with the Jacobian fitted by least squares to the evaluations
//! nearest to it, ln y ≈ a + J x.

use super::compression::Compression;
use super::evaluate::Calibrator;
use super::optimize::{broyden, Evaluation, SearchEnd};
use super::stages::Cell;
use super::Quantity;
use crate::error::RunError;
use crate::model::LawConfig;
use nalgebra::DMatrix;

/// Stages whose evaluations ran the tension and compression cells at the
/// chosen angles (the ones the fit may use).
const FITTED_STAGES: [&str; 2] = ["compression", "secant"];
/// The search's quantities, in residual order.
const QUANTITIES: [Quantity; 3] = [
    Quantity::Tensile,
    Quantity::Softening,
    Quantity::Compressive,
];
/// Evaluations in the least-squares fit (the nearest to the start).
const NEAREST: usize = 8;

/// A measured evaluation: scaled variables x, ln y of the quantities, and
/// its index in the history.
type Point = ([f64; 3], [f64; 3], usize);

/// The start of a joint secant search.
struct Start {
    x: [f64; 3],
    params: LawConfig,
    eval: Evaluation,
    jacobian: DMatrix<f64>,
}

impl Calibrator<'_> {
    /// Whether the stage applies: the active targets are exactly f_t, the
    /// softening and f_c, and enough evaluations measured all three for a
    /// well-posed fit of the Jacobian.
    pub fn secant_ready(&self) -> bool {
        self.staged() == QUANTITIES && self.secant_start().is_some()
    }

    /// Points (x, ln y) of the evaluations that measured every quantity.
    fn measured(&self) -> Vec<Point> {
        self.history
            .iter()
            .enumerate()
            .filter(|(_, r)| FITTED_STAGES.contains(&r.stage.as_str()))
            .filter_map(|(i, r)| {
                let mut y = [0.0; 3];
                for (k, q) in QUANTITIES.iter().enumerate() {
                    let v = Calibrator::response(&r.responses, *q)?;
                    if !(v.is_finite() && v > 0.0) {
                        return None;
                    }
                    y[k] = v.ln();
                }
                let x = self.laws[i].variables();
                Some(([x[0], x[1], x[2]], y, i))
            })
            .collect()
    }

    /// The best measured evaluation and the Jacobian fitted around it;
    /// None when fewer than five points or their spread does not span the
    /// three variables.
    fn secant_start(&self) -> Option<Start> {
        let pts = self.measured();
        if pts.len() < 5 {
            return None;
        }
        let best = pts.iter().min_by(|a, b| {
            self.history[a.2]
                .misfit
                .total_cmp(&self.history[b.2].misfit)
        })?;
        let mut near = pts.clone();
        let dist = |p: &[f64; 3]| (0..3).map(|k| (p[k] - best.0[k]).powi(2)).sum::<f64>();
        near.sort_by(|a, b| dist(&a.0).total_cmp(&dist(&b.0)));
        near.truncate(NEAREST);
        let jacobian = fit_jacobian(&near)?;
        let rec = &self.history[best.2];
        Some(Start {
            x: best.0,
            params: self.laws[best.2].clone(),
            eval: self.secant_eval(&rec.responses),
            jacobian,
        })
    }

    /// The residuals, misfit and tolerance verdict of responses `r`.
    fn secant_eval(&self, r: &super::Responses) -> Evaluation {
        let residual = QUANTITIES
            .iter()
            .map(|q| self.log_residual(r, *q))
            .collect();
        let (misfit, good_enough) = self.misfit(r, &QUANTITIES);
        Evaluation {
            residual,
            misfit,
            good_enough,
        }
    }

    /// Runs the search on `cells` (tension and compression at the chosen
    /// angles) with the evaluations left, after compression cycles that
    /// ended in `c`; returns `c` unchanged when the stage does not apply.
    pub fn joint_secant(
        &mut self,
        c: Compression,
        cells: &[Cell],
    ) -> Result<Compression, RunError> {
        let Some(start) = self.secant_start().filter(|_| self.staged() == QUANTITIES) else {
            return Ok(c);
        };
        let max = self.budget(usize::MAX);
        if max == 0 {
            return Ok(c);
        }
        let base = start.params;
        let b = self.bounds();
        let point = |x: &[f64]| {
            let mut v = base.variables();
            v[..3].copy_from_slice(x);
            base.with_variables(&v)
        };
        let res = broyden(
            &start.x,
            start.eval,
            &start.jacobian,
            &b.lo[..3],
            &b.hi[..3],
            0.5,
            max,
            false,
            &mut |x: &[f64]| {
                let (rec, _) = self.evaluate("secant", &point(x), cells)?;
                Ok::<_, RunError>(self.secant_eval(&rec.responses))
            },
        )?;
        self.used += res.evaluations;
        self.stage("secant", res.evaluations, Some(res.end));
        let converged = res.end == SearchEnd::Converged;
        Ok(Compression {
            p: point(&res.x),
            staged_ok: converged,
            candidates: if converged { Vec::new() } else { c.candidates },
        })
    }
}

/// J of ln y ≈ a + J x over `pts` (x, ln y, _); None when the points' spread
/// is degenerate (smallest singular value of the centred x below 1e-3 of
/// the largest, or below 1e-3 absolutely).
fn fit_jacobian(pts: &[Point]) -> Option<DMatrix<f64>> {
    let n = pts.len() as f64;
    let mean = |f: &dyn Fn(&Point) -> [f64; 3]| {
        let mut m = [0.0; 3];
        for p in pts {
            let v = f(p);
            for k in 0..3 {
                m[k] += v[k] / n;
            }
        }
        m
    };
    let (mx, my) = (mean(&|p| p.0), mean(&|p| p.1));
    let x = DMatrix::from_fn(pts.len(), 3, |i, j| pts[i].0[j] - mx[j]);
    let y = DMatrix::from_fn(pts.len(), 3, |i, j| pts[i].1[j] - my[j]);
    let svd = x.clone().svd(true, true);
    let (lo, hi) = svd
        .singular_values
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
    if lo < 1e-3 * hi || lo < 1e-3 {
        return None;
    }
    // Columns of y are the quantities: J = (Xᵀ X)⁻¹ Xᵀ Y, transposed so
    // that row i holds ∂ ln y_i / ∂x.
    let coef = svd.solve(&y, 1e-12).ok()?;
    let jac = coef.transpose();
    jac.iter().all(|v| v.is_finite()).then_some(jac)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_linear_model_and_refuses_a_degenerate_spread() {
        let j = [[0.65, 0.16, 0.2], [0.88, 0.83, 0.34], [0.47, 0.37, 0.22]];
        let xs = [
            [0.0, 0.0, 0.0],
            [0.3, -0.1, 0.2],
            [-0.2, 0.4, 0.1],
            [0.1, 0.2, -0.5],
            [0.5, 0.3, 0.6],
            [-0.4, -0.3, 0.2],
        ];
        let pts: Vec<_> = xs
            .iter()
            .map(|x| {
                let y: [f64; 3] =
                    std::array::from_fn(|i| 1.0 + (0..3).map(|k| j[i][k] * x[k]).sum::<f64>());
                (*x, y, 0)
            })
            .collect();
        let fit = fit_jacobian(&pts).expect("spread spans the variables");
        for (i, row) in j.iter().enumerate() {
            for (k, v) in row.iter().enumerate() {
                assert!((fit[(i, k)] - v).abs() < 1e-12, "{i}{k}: {}", fit[(i, k)]);
            }
        }
        // All points on a line: no Jacobian.
        let line: Vec<_> = (0..6)
            .map(|t| {
                let t = f64::from(t) * 0.1;
                ([t, 2.0 * t, -t], [t; 3], 0)
            })
            .collect();
        assert!(fit_jacobian(&line).is_none());
    }
}
