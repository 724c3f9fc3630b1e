//! Inverse elastic calibration: the bond moduli `E_b`, `G_b` that give a
//! packing the target macroscopic `E` and `ν`.
//!
//! 1. **Closed form** (the isotropic estimate of `crate::analytical`): `ν = (1 − α)/(4 + α)` gives
//!    `α = (1 − 4ν)/(1 + ν)`, then `E = E_b c (2 + 3α)/(3(4 + α))` gives
//!    `E_b`. This is the affine (upper-bound) estimate. With YADE
//!    kinematics `α` is replaced by `⟨a⟩α`
//!    ([`StaticSolver::mean_shear_scale`]), so the start is
//!    `α = (1 − 4ν)/((1 + ν)⟨a⟩)`; everything below holds for any
//!    kinematics, since the solver's stiffness follows its
//!    [`crate::SolverOptions::kinematics`] and stays linear in `E_b` at fixed
//!    `α`.
//! 2. **Range.** The static `ν` decreases with `α`: it is largest for a
//!    central-force network (`α = 0`) and smallest at the largest admissible
//!    `α` (`max_shear_ratio`, default 1). The affine estimate gives 0.25 (the
//!    Cauchy value) and 0; the static solver adds the non-affine relaxation,
//!    which raises both ends the sparser the network is. Measured on dense
//!    random packings of 2000 equal spheres: `[0.003, 0.251]` at `I_r = 2`,
//!    `[0.007, 0.251]` at 1.5, `[0.016, 0.274]` at 1.2 and `[0.149, 0.421]`
//!    at 1.0 (contacts only). Both ends are computed with the static solver
//!    for the actual packing; a target outside them is a typed error, never
//!    a guess.
//! 3. **Corrections.** `ν` depends on `α` only (the stiffness is linear in
//!    `E_b` at fixed `α`), so a safeguarded secant on `α` (kept inside the
//!    bracket given by the range) matches `ν`, and after every solve `E_b` is
//!    rescaled by `E*/E`, which matches `E` exactly.
//!
//! `E` and `ν` of a computed stiffness are those of its nearest isotropic
//! tensor ([`crate::constants::nearest_isotropic`]).

use crate::{
    analytical::invert_isotropic_estimate_scaled, constants::nearest_isotropic, StaticError,
    StaticSolver,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Options of the calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationOptions {
    /// Relative tolerance on `E` and `ν` (for `ν`, relative to
    /// `max(|ν*|, 0.1)` so that a target near 0 is reachable). Default 10⁻⁴,
    /// which meets a 0.1 % requirement with margin at the cost of about one
    /// more static solve.
    pub tolerance: f64,
    /// Static solves allowed for the corrections. Default 20.
    pub max_iterations: usize,
    /// Largest `α = G_b/E_b` considered; it sets the smallest reachable `ν`.
    /// Default 1 (`G_b = E_b`; affine `ν = 0`). Larger values reach negative
    /// `ν`.
    pub max_shear_ratio: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-4,
            max_iterations: 20,
            max_shear_ratio: 1.0,
        }
    }
}

/// The closed-form starting point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClosedFormStart {
    /// `E_b` of the closed form (Pa).
    pub young_bond: f64,
    /// `α` of the closed form.
    pub shear_ratio: f64,
}

/// A calibrated pair of bond moduli.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Bond normal modulus `E_b` (Pa).
    pub young_bond: f64,
    /// Bond shear modulus `G_b = α E_b` (Pa).
    pub shear_bond: f64,
    /// `α = G_b / E_b`.
    pub shear_ratio: f64,
    /// Target `E` (Pa).
    pub target_e: f64,
    /// Target `ν`.
    pub target_nu: f64,
    /// Static `E` with the calibrated moduli (Pa).
    pub achieved_e: f64,
    /// Static `ν` with the calibrated moduli.
    pub achieved_nu: f64,
    /// `[ν_min, ν_max]` reachable with this packing and network for
    /// `0 ≤ α ≤ max_shear_ratio`.
    pub nu_range: [f64; 2],
    /// Static solves used (the two ends of the range included).
    pub iterations: usize,
    /// The closed-form estimate the corrections started from.
    pub closed_form: ClosedFormStart,
    /// Interaction ratio of the network.
    pub interaction_ratio: f64,
}

/// What can go wrong in the calibration.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum InverseError {
    /// The target itself is not an elastic material.
    #[error("invalid target E = {young:e} Pa, ν = {poisson}: E must be positive and −1 < ν < 0.5")]
    InvalidTarget {
        /// Target E (Pa).
        young: f64,
        /// Target ν.
        poisson: f64,
    },
    /// The target ν cannot be reached with this packing and bond law.
    #[error(
        "target ν = {target} is outside the range [{min:.4}, {max:.4}] that this packing reaches \
         at I_r = {interaction_ratio} with the linear bond law for 0 ≤ G_b/E_b ≤ {max_shear_ratio} \
         (ν is largest for G_b = 0, a central-force network, and smallest at G_b = \
         {max_shear_ratio} E_b); no choice of E_b, G_b gives this ν here. A larger ν needs a \
         smaller I_r (a sparser network relaxes more non-affinely, which raises both ends of the \
         range) or a bond law with more than normal and shear stiffness; a smaller ν needs a \
         larger I_r (the lower end tends to the affine (1 − α)/(4 + α)) or G_b > E_b (towards \
         negative ν; `CalibrationOptions::max_shear_ratio` of the library, not offered by the \
         command line)."
    )]
    PoissonOutOfRange {
        /// The target ν.
        target: f64,
        /// Smallest ν reached.
        min: f64,
        /// Largest ν reached.
        max: f64,
        /// Interaction ratio of the network.
        interaction_ratio: f64,
        /// Largest G_b/E_b tried.
        max_shear_ratio: f64,
    },
    /// The corrections did not reach the tolerance.
    #[error(
        "calibration did not converge in {iterations} static solves (ν = {nu}, target {target}); \
         raise `max_iterations` or loosen `tolerance`"
    )]
    NotConverged {
        /// Static solves made.
        iterations: usize,
        /// ν reached.
        nu: f64,
        /// The target ν.
        target: f64,
    },
    /// An invalid option.
    #[error("invalid calibration option `{name}` = {value}: {reason}")]
    InvalidOption {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The static solver failed.
    #[error(transparent)]
    Static(#[from] StaticError),
}

/// `(E, ν)` of the static stiffness at `E_b`, `α`.
fn evaluate(solver: &StaticSolver, young_bond: f64, alpha: f64) -> Result<(f64, f64), StaticError> {
    let c = solver.stiffness(young_bond, alpha * young_bond)?;
    let iso = nearest_isotropic(&c.voigt);
    Ok((iso.young, iso.poisson))
}

/// `[ν_min, ν_max]`: the static `ν` at `α = max_shear_ratio` and at `α = 0`.
pub fn poisson_range(solver: &StaticSolver, max_shear_ratio: f64) -> Result<[f64; 2], StaticError> {
    let (_, nu_max) = evaluate(solver, 1.0, 0.0)?;
    let (_, nu_min) = evaluate(solver, 1.0, max_shear_ratio)?;
    Ok([nu_min, nu_max])
}

/// Find `E_b`, `G_b` such that the static stiffness has the target `E`
/// (Pa) and `ν` (see the module docs).
pub fn calibrate(
    solver: &StaticSolver,
    young: f64,
    poisson: f64,
    options: &CalibrationOptions,
) -> Result<Calibration, InverseError> {
    check_request(young, poisson, options)?;
    let amax = options.max_shear_ratio;
    let c = solver.bond_volume_fraction();
    let (e_b0, alpha0) =
        invert_isotropic_estimate_scaled(c, solver.mean_shear_scale(), young, poisson);
    let closed_form = ClosedFormStart {
        young_bond: e_b0,
        shear_ratio: alpha0,
    };
    let nu_tol = options.tolerance * poisson.abs().max(0.1);
    // Ends of the range, at the closed-form E_b (any E_b gives the same ν).
    let e_ref = e_b0.abs().max(f64::MIN_POSITIVE);
    let (e_lo, nu_max) = evaluate(solver, e_ref, 0.0)?;
    let (e_hi, nu_min) = evaluate(solver, e_ref, amax)?;
    let search = Search {
        solver,
        young,
        poisson,
        nu_tol,
        nu_range: [nu_min, nu_max],
        max_shear_ratio: amax,
        closed_form,
    };
    if !(poisson <= nu_max + nu_tol && poisson >= nu_min - nu_tol) {
        return Err(search.out_of_range());
    }
    // A target at an end of the range needs no solve beyond those two.
    if (nu_max - poisson).abs() <= nu_tol {
        return Ok(search.finish(0.0, e_ref, e_lo, nu_max, 2));
    }
    if (nu_min - poisson).abs() <= nu_tol {
        return Ok(search.finish(amax, e_ref, e_hi, nu_min, 2));
    }
    search.correct(alpha0, e_ref, options)
}

/// Refuses a target that is no elastic material and invalid options.
fn check_request(
    young: f64,
    poisson: f64,
    options: &CalibrationOptions,
) -> Result<(), InverseError> {
    if !(young.is_finite() && young > 0.0 && poisson > -1.0 && poisson < 0.5) {
        return Err(InverseError::InvalidTarget { young, poisson });
    }
    let amax = options.max_shear_ratio;
    if !(amax.is_finite() && amax > 0.0) {
        return Err(InverseError::InvalidOption {
            name: "max_shear_ratio",
            value: amax,
            reason: "must be positive and finite",
        });
    }
    if !(options.tolerance > 0.0 && options.tolerance < 1.0) {
        return Err(InverseError::InvalidOption {
            name: "tolerance",
            value: options.tolerance,
            reason: "must be in (0, 1)",
        });
    }
    Ok(())
}

/// One calibration: the target, its tolerance on `ν`, and what every
/// result reports beside the moduli.
struct Search<'a> {
    solver: &'a StaticSolver,
    /// Target `E` (Pa).
    young: f64,
    /// Target `ν`.
    poisson: f64,
    /// Absolute tolerance on `ν`.
    nu_tol: f64,
    /// `[ν_min, ν_max]` of the packing.
    nu_range: [f64; 2],
    /// Largest `α` considered.
    max_shear_ratio: f64,
    /// The closed-form estimate the corrections start from.
    closed_form: ClosedFormStart,
}

impl Search<'_> {
    /// The error for a target `ν` outside the range.
    fn out_of_range(&self) -> InverseError {
        InverseError::PoissonOutOfRange {
            target: self.poisson,
            min: self.nu_range[0],
            max: self.nu_range[1],
            interaction_ratio: self.solver.interaction_ratio(),
            max_shear_ratio: self.max_shear_ratio,
        }
    }

    /// The calibration at `α` from a solve at `E_b` that gave `E`, `ν`.
    fn finish(&self, alpha: f64, e_b: f64, e: f64, nu: f64, solves: usize) -> Calibration {
        // The stiffness is linear in E_b at fixed α: scaling E_b by E*/E
        // scales E by the same factor and leaves ν unchanged.
        let scale = self.young / e;
        Calibration {
            young_bond: e_b * scale,
            shear_bond: alpha * e_b * scale,
            shear_ratio: alpha,
            target_e: self.young,
            target_nu: self.poisson,
            achieved_e: e * scale,
            achieved_nu: nu,
            nu_range: self.nu_range,
            iterations: solves,
            closed_form: self.closed_form,
            interaction_ratio: self.solver.interaction_ratio(),
        }
    }

    /// The corrections: a safeguarded secant on `α` from `alpha0` (the
    /// closed form's, when inside `(0, α_max)`) with `E_b` rescaled by
    /// `E*/E` after every solve, starting at `E_b = e_ref` (the two ends
    /// of the range count as the first two solves).
    fn correct(
        &self,
        alpha0: f64,
        e_ref: f64,
        options: &CalibrationOptions,
    ) -> Result<Calibration, InverseError> {
        let (young, poisson) = (self.young, self.poisson);
        let e_tol = options.tolerance * young;
        let [nu_min, nu_max] = self.nu_range;
        let amax = self.max_shear_ratio;
        // Bracket (ν decreases with α): lo has ν > ν*, hi has ν < ν*.
        let mut lo = (0.0, nu_max);
        let mut hi = (amax, nu_min);
        let mut prev: Option<(f64, f64)> = None;
        let mut alpha = if alpha0 > 0.0 && alpha0 < amax {
            alpha0
        } else {
            interpolate(lo, hi, poisson)
        };
        let mut e_b = e_ref;
        let mut last_nu = f64::NAN;
        let mut solves = 2;
        while solves < options.max_iterations + 2 {
            let (e, nu) = evaluate(self.solver, e_b, alpha)?;
            solves += 1;
            last_nu = nu;
            if (nu - poisson).abs() <= self.nu_tol {
                let cal = self.finish(alpha, e_b, e, nu, solves);
                debug_assert!((cal.achieved_e - young).abs() <= e_tol);
                return Ok(cal);
            }
            e_b *= young / e;
            if nu > poisson {
                lo = (alpha, nu);
            } else {
                hi = (alpha, nu);
            }
            let next = next_alpha((alpha, nu), prev, lo, hi, poisson);
            prev = Some((alpha, nu));
            alpha = next;
        }
        Err(InverseError::NotConverged {
            iterations: solves,
            nu: last_nu,
            target: poisson,
        })
    }
}

/// The next `α` after the solve `last = (α, ν)`: the secant through the
/// last two points, kept strictly inside the bracket `lo`, `hi`; regula
/// falsi on the bracket otherwise, and its middle as the last resort.
fn next_alpha(
    last: (f64, f64),
    prev: Option<(f64, f64)>,
    lo: (f64, f64),
    hi: (f64, f64),
    target: f64,
) -> f64 {
    let (alpha, nu) = last;
    let mut next = match prev {
        Some((a0, n0)) if (nu - n0).abs() > 0.0 => alpha + (target - nu) * (alpha - a0) / (nu - n0),
        _ => interpolate(lo, hi, target),
    };
    let (a, b) = (lo.0.min(hi.0), lo.0.max(hi.0));
    let margin = 1e-3 * (b - a);
    if !(next.is_finite() && next > a + margin && next < b - margin) {
        next = interpolate(lo, hi, target);
        if !(next > a + margin && next < b - margin) {
            next = 0.5 * (a + b);
        }
    }
    next
}

/// The `α` where the straight line through `lo` and `hi` reaches `ν*`.
fn interpolate(lo: (f64, f64), hi: (f64, f64), target: f64) -> f64 {
    lo.0 + (target - lo.1) * (hi.0 - lo.0) / (hi.1 - lo.1)
}
