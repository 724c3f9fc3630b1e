//! The compression stage: c0 (and φ when f_bc/f_c is a target) for f_c/f_t
//! (and f_bc/f_c) by the secant method in ln(c0/(E_b ε0)) (and φ/30°), ε0
//! scaled exactly for f_t after each run, then the tension fit again at the
//! new c0 (f_t depends on c0 too): block Gauss–Seidel cycles, at most three,
//! until one compression evaluation has every reachable target within
//! tolerance. Cycles that do not settle hand over to the joint secant
//! stage ([`super::secant`]).

use super::evaluate::Calibrator;
use super::optimize::{broyden, SearchEnd, SearchResult};
use super::stages::{scaled_eval, Cell};
use super::Limit;
use super::{CellKind, Quantity, Responses};
use crate::error::RunError;
use crate::model::LawConfig;
use nalgebra::DMatrix;

/// Where the compression cycles ended.
pub(super) struct Compression {
    /// The parameters after the last cycle.
    pub p: LawConfig,
    /// A compression evaluation had every reachable target within tolerance.
    pub staged_ok: bool,
    /// Targets the last secant search could not reach: limits if they still
    /// miss at the joint stage.
    pub candidates: Vec<(Quantity, Limit)>,
}

/// One secant search of a cycle: its result and the points tried with
/// their ε0 shifts.
struct Search {
    res: SearchResult,
    shifts: Vec<(Vec<f64>, f64)>,
}

impl Calibrator<'_> {
    /// The compression cycles from `p`; `cells` are tension and
    /// compression at the chosen angles (and biaxial, if a target).
    pub fn compression_cycles(
        &mut self,
        mut p: LawConfig,
        cells: &[Cell],
        tension: &[Cell],
        slope_soft: f64,
    ) -> Result<Compression, RunError> {
        let budget = self.t.calibration.max_evaluations;
        let want_biaxial = self.t.targets.biaxial_ratio.is_some();
        let mut jac: Option<Vec<f64>> = None;
        let mut candidates = Vec::new();
        for cycle in 0..3 {
            let first: Vec<Cell> = cells
                .iter()
                .copied()
                .filter(|c| c.0 != CellKind::Biaxial || self.reachable(Quantity::Biaxial))
                .collect();
            let (rec, _) = self.evaluate("compression", &p, &first)?;
            self.used += 1;
            let all = self.staged();
            if self.misfit(&rec.responses, &all).1 {
                self.stage("compression", 1, Some(SearchEnd::Converged));
                return Ok(Compression {
                    p,
                    staged_ok: true,
                    candidates,
                });
            }
            // From the second cycle on, a joint secant search (secant.rs)
            // does better than more cycles once the evaluations span all
            // three variables.
            if self.used >= budget || (cycle > 0 && self.secant_ready()) {
                break;
            }
            if cycle == 0 && want_biaxial {
                self.biaxial_limit(&rec.responses, &p);
            }
            let fit_phi = want_biaxial && self.reachable(Quantity::Biaxial);
            let now: Vec<Cell> = if fit_phi {
                cells.to_vec()
            } else {
                cells[..2].to_vec()
            };
            let (q, search) = self.compression_search(&p, &rec.responses, &now, fit_phi, &jac)?;
            self.stage(
                "compression",
                search.res.evaluations + 1,
                Some(search.res.end),
            );
            jac = Some(search.res.jacobian.clone());
            p = q;
            candidates = self.compression_candidates(&search, fit_phi);
            // Tension again at the new cohesion (it also carries part of f_t).
            if !self.reachable(Quantity::Softening) {
                continue;
            }
            let max = self.budget(6);
            let (q, res) = self.fit_tension("tension-refit", &p, tension, slope_soft, max)?;
            p = q;
            self.stage("tension-refit", res.evaluations + 1, Some(res.end));
        }
        Ok(Compression {
            p,
            staged_ok: false,
            candidates,
        })
    }

    fn reachable(&self, q: Quantity) -> bool {
        !self.infeasible.contains(&q)
    }

    /// The secant search in ln(c0/(E_b ε0)) (and φ/30°) from `p`, whose
    /// evaluation gave `r`.
    fn compression_search(
        &mut self,
        p: &LawConfig,
        r: &Responses,
        cells: &[Cell],
        fit_phi: bool,
        jac: &Option<Vec<f64>>,
    ) -> Result<(LawConfig, Search), RunError> {
        let mut shape = vec![Quantity::Compressive];
        let mut vars = vec![2];
        if fit_phi {
            shape.push(Quantity::Biaxial);
            vars.push(3);
        }
        let mut qs = vec![Quantity::Tensile];
        qs.extend(shape.iter().copied());
        let (e0, d0) = scaled_eval(self, r, &qs, &shape);
        // f_c/f_t grows slowly with c0 (a few % per e-fold at I_r = 1.5);
        // f_bc/f_c follows φ.
        let jac = match jac {
            Some(j) if j.len() == shape.len() * shape.len() => {
                DMatrix::from_row_slice(shape.len(), shape.len(), j)
            }
            _ if fit_phi => DMatrix::from_row_slice(2, 2, &[0.05, -0.1, 0.0, 0.3]),
            _ => DMatrix::from_row_slice(1, 1, &[0.05]),
        };
        let xs = p.variables();
        let x0: Vec<f64> = vars.iter().map(|&v| xs[v]).collect();
        let b = self.bounds();
        let lo: Vec<f64> = vars.iter().map(|&v| b.lo[v]).collect();
        let hi: Vec<f64> = vars.iter().map(|&v| b.hi[v]).collect();
        let mut shift = d0;
        let mut shifts: Vec<(Vec<f64>, f64)> = vec![(x0.clone(), d0)];
        let place = |v: &[f64], x1: f64| {
            let mut x = xs;
            x[0] = x1;
            for (k, &i) in vars.iter().enumerate() {
                x[i] = v[k];
            }
            x
        };
        let max = self.budget(5);
        let res = broyden(
            &x0,
            e0,
            &jac,
            &lo,
            &hi,
            0.7,
            max,
            false,
            &mut |v: &[f64]| {
                let q = p.with_variables(&place(v, xs[0] + shift));
                let (rec, _) = self.evaluate("compression", &q, cells)?;
                let (e, d) = scaled_eval(self, &rec.responses, &qs, &shape);
                shift += d;
                shifts.push((v.to_vec(), shift));
                Ok::<_, RunError>(e)
            },
        )?;
        self.used += res.evaluations;
        let best_shift = shifts.iter().find(|s| s.0 == res.x).map_or(shift, |s| s.1);
        let q = p.with_variables(&place(&res.x, xs[0] + best_shift));
        Ok((q, Search { res, shifts }))
    }

    /// Targets the search could not reach, with the reason (confirmed as
    /// limits only if they still hold after the last cycle: f_c/f_t also
    /// moves with εf, which the tension fit sets).
    fn compression_candidates(&self, s: &Search, fit_phi: bool) -> Vec<(Quantity, Limit)> {
        if s.res.end == SearchEnd::Converged || s.res.best.good_enough {
            return Vec::new();
        }
        let mut shape = vec![Quantity::Compressive];
        if fit_phi {
            shape.push(Quantity::Biaxial);
        }
        let ft = self.t.targets.tensile_strength.value;
        let mut out = Vec::new();
        for (q, r) in shape.iter().zip(&s.res.best.residual) {
            let (v, tol, _) = self.target(*q).expect("target");
            let y = v * r.exp();
            if ((y - v) / v).abs() <= tol {
                continue;
            }
            let tried = s.shifts.iter().map(|x| x.0[0].exp());
            let (lo, hi) = tried.fold((f64::INFINITY, 0.0f64), |(a, b), c| (a.min(c), b.max(c)));
            let reason = match q {
                Quantity::Compressive => format!(
                    "f_c/f_t = {:.2} is beyond what this bond law gives at I_r = {} on this \
                     packing (closest {:.2}; c0/(E_b ε0) tried from {lo:.2} to {hi:.1}): f_c/f_t \
                     hardly moves with the cohesion, because laterally stretched bonds fail in \
                     tension first, and φ changes f_t and f_c alike. At f_t = {:.2} MPa the \
                     closest f_c is {:.1} MPa; another interaction ratio or a bond law with \
                     damage in compression would change this",
                    v / ft,
                    self.t.model.model.interaction_ratio,
                    y / ft,
                    ft / 1e6,
                    y / 1e6
                ),
                _ => format!("f_bc/f_c could not be matched within 3° ≤ φ ≤ 72° (closest {y:.3})"),
            };
            out.push((
                *q,
                Limit {
                    quantity: q.key(self.t),
                    target: v,
                    closest: y,
                    reason,
                },
            ));
        }
        out
    }
}
