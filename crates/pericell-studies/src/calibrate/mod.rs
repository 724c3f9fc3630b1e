//! Inverse calibration: from macroscopic targets (E, ν, f_t, f_c, a softening
//! measure, optionally f_bc/f_c) to the six bond parameters (E_b, G_b, ε0,
//! εf, c0, φ), staged the way the physics separates and then refined jointly.
//!
//! 1. **Packings.** One generated packing per seed (`DIR/packings/`); the
//!    first calibrates, all give the scatter at the end.
//! 2. **Elastic.** E_b, G_b from E, ν with the static inverse
//!    ([`pericell_static::calibrate`]: closed form, then static solves). A ν
//!    outside the range of the network is a limit (item *Limits* below); the
//!    nearest reachable ν is used.
//! 3. **Start and orientation.** Inelastic start values from scaling rules
//!    measured on random packings at I_r = 1.5 (f_t ≈ 3.2 E_b ε0; G_F/(f_t r)
//!    ≈ 6.8 (εf/(46 ε0))^0.4; f_c/f_t ≈ 10.4 (c0/(4.1 E_b ε0))^0.25); then
//!    uniaxial tension and compression at every angle of
//!    `calibration.orientations`. The most brittle angle of each (least
//!    dissipated energy up to the post-peak stop, as in the orientation
//!    study) is used from then on.
//! 4. **Tension.** εf for the softening target by [`optimize::broyden`]
//!    (the secant method) in ln(εf/ε0 − 1); after each run ε0, εf and c0 are
//!    scaled together so that f_t is on target. The scaling is exact because
//!    the bond law is homogeneous of degree one in (strain, ε0, εf, c0/E_b):
//!    stresses scale with the factor, energies with its square, ratios stay.
//! 5. **Compression.** c0 (and φ when f_bc/f_c is a target) for f_c/f_t by
//!    the same solver in ln(c0/(E_b ε0)) (and φ/30°), with the same scaling
//!    for f_t, then the tension fit again at the new c0 (f_t depends on c0);
//!    up to three such cycles, until one compression evaluation has every
//!    reachable target within tolerance.
//! 6. **Joint.** If a target is still out of its tolerance,
//!    [`optimize::nelder_mead`] on all inelastic variables minimizes
//!    `M = Σ w (r/tol)²` until every reachable target is within tolerance,
//!    the simplex stalls, or `max_evaluations` is used up.
//! 7. **Uncertainty.** The final parameters on every seed: mean and standard
//!    deviation of each response.
//! 8. **Re-check** of the most brittle orientation with the final
//!    parameters, and the **failure envelope** of the calibrated material.
//!
//! **Evaluations and resume.** An evaluation is a batch of cell runs at one
//! parameter set, run in parallel as a sweep in `DIR/runs/eNNN-<stage>/`.
//! Each is appended to `DIR/evaluations.jsonl` (parameters, responses,
//! misfit) as soon as it finishes. The procedure is deterministic, so
//! `--resume` replays it: evaluations found in the log are not run again,
//! and the runs of an interrupted batch that had finished are read back by
//! the sweep. The result equals that of an uninterrupted run.
//!
//! **Responses.** f_t, f_c: peaks of the driving stress. G_F: energy
//! dissipated by damage and slip in the tension run until the stress has
//! fallen to 10 % of the peak, per unit cell cross-section C² = V^(2/3).
//! Softening strain: the driving strain where the stress first falls to the
//! target's fraction of the peak (interpolated between rows). f_bc/f_c: the
//! peak of equibiaxial compression (each of −σ_xx, −σ_yy) over f_c; when the
//! biaxial run hardens to its end, the ratio reached is a lower bound.
//!
//! **Limits.** A target that cannot be reached is reported with the closest
//! value reached and what would change it, and is left out of the misfit
//! from then on: ν outside the network's range; f_t/f_c or softening beyond
//! what the bounded parameters give; f_bc/f_c when equibiaxial compression
//! has no peak with this law (its compressive bonds only fail in shear,
//! under a confinement that strengthens them).

pub mod optimize;
pub mod report;
pub mod targets;

use crate::config::{
    EngineConfig, LoadingConfig, ModelConfig, OutputConfig, PackingConfig, Preset, RunConfig,
    CONFIG_VERSION,
};
use crate::envelope::{
    envelope_angles, run_envelope_study, EnvelopeOptions, EnvelopeReport, ParameterSet,
};
use crate::orientation::{drive_curve, member_name};
use crate::run::{RunError, StopReason};
use crate::sweep::{run_sweep, SweepMember, SweepOptions};
use nalgebra::DMatrix;
use optimize::{broyden, nelder_mead, Evaluation, SearchEnd};
use pericell_core::{
    generate::CompactionParams, generate_packing, BondNetwork, Packing, PackingSpec,
};
use pericell_io::{read_spherepack, write_json, write_spherepack, IoError};
use pericell_static::{
    constants::nearest_isotropic, CalibrationOptions, InverseError, StaticSolver,
};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
pub use targets::TargetsFile;

/// Layout version of `calibration.json`.
pub const CALIBRATION_VERSION: u32 = 1;

/// How `run_calibration` runs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CalibrateOptions {
    /// Continue the calibration in `DIR` from its log.
    pub resume: bool,
    /// Stop with [`RunError::Interrupted`] after this many evaluations (to
    /// test resuming).
    pub interrupt_after: Option<usize>,
}

/// The six micro-parameters (and the shear ratio α = G_b/E_b).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MicroParameters {
    /// Bond normal modulus E_b (Pa).
    pub young_bond: f64,
    /// Bond shear modulus G_b (Pa).
    pub shear_bond: f64,
    /// Elastic-limit tensile strain ε0.
    pub eps0: f64,
    /// Tensile strain at full damage εf.
    pub epsf: f64,
    /// Initial cohesion c0 (Pa).
    pub cohesion: f64,
    /// Friction angle φ (degrees).
    pub friction_angle: f64,
    /// α = G_b / E_b.
    pub shear_ratio: f64,
}

/// A kind of cell run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CellKind {
    /// Uniaxial tension.
    Tension,
    /// Uniaxial compression.
    Compression,
    /// Equibiaxial compression in plane stress.
    Biaxial,
}

impl CellKind {
    fn name(self) -> &'static str {
        match self {
            CellKind::Tension => "tension",
            CellKind::Compression => "compression",
            CellKind::Biaxial => "biaxial",
        }
    }
}

/// What one cell run gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    /// Kind.
    pub kind: CellKind,
    /// Packing seed.
    pub seed: u64,
    /// Cell orientation about z (degrees).
    pub orientation: f64,
    /// Its folder.
    pub dir: PathBuf,
    /// Peak driving stress (Pa); for biaxial each of −σ_xx, −σ_yy.
    pub peak_stress: f64,
    /// Driving strain at the peak.
    pub peak_strain: f64,
    /// It passed its peak and fell to the stop fraction.
    pub reached_peak: bool,
    /// Dissipated energy up to the stop per unit cross-section (J/m²).
    pub fracture_energy: f64,
    /// Driving strain where the stress fell to the softening fraction
    /// (tension; the final strain when it never did).
    pub softening_strain: Option<f64>,
    /// Damage + slip energy per unit volume up to the stop (J/m³): the
    /// brittleness measure of the orientation choice.
    pub dissipated_energy_density: f64,
    /// Initial secant modulus (Pa).
    pub initial_modulus: f64,
    /// Steps.
    pub steps: u64,
    /// Wall time (s).
    pub seconds: f64,
}

/// Macroscopic responses of an evaluation (`None`: not run).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Responses {
    /// f_t (Pa).
    pub tensile_strength: Option<f64>,
    /// G_F (J/m²).
    pub fracture_energy: Option<f64>,
    /// Softening strain.
    pub softening_strain: Option<f64>,
    /// f_c (Pa).
    pub compressive_strength: Option<f64>,
    /// f_bc/f_c (a lower bound when `biaxial_peak` is false).
    pub biaxial_ratio: Option<f64>,
    /// The biaxial run passed its peak.
    pub biaxial_peak: Option<bool>,
    /// The compression run passed its peak.
    pub compression_peak: Option<bool>,
}

/// One line of `evaluations.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRecord {
    /// 0, 1, …
    pub index: usize,
    /// Stage that asked for it.
    pub stage: String,
    /// Parameters.
    pub parameters: MicroParameters,
    /// Runs (keys and results).
    pub runs: Vec<(String, CellResult)>,
    /// Responses.
    pub responses: Responses,
    /// Misfit over the active targets it measured.
    pub misfit: f64,
    /// Every active target it measured is within tolerance.
    pub within_tolerance: bool,
    /// Cell runs it actually ran (0 when all were known).
    pub new_runs: usize,
    /// Wall time (s).
    pub seconds: f64,
}

/// A target that cannot be reached.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Limit {
    /// Quantity key (as in `targets`).
    pub quantity: String,
    /// The target.
    pub target: f64,
    /// The closest value reached (or a bound of it).
    pub closest: f64,
    /// Why, and what would change it.
    pub reason: String,
}

/// A target and what was achieved, for the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Achieved {
    /// On the calibration packing (first seed), at the chosen orientation.
    pub calibration_packing: Option<f64>,
    /// Mean over the seeds.
    pub mean: Option<f64>,
    /// Standard deviation over the seeds (sample, n − 1).
    pub std: Option<f64>,
    /// Per seed.
    pub per_seed: Vec<Option<f64>>,
    /// Relative error of the mean (absolute for ν).
    pub error: Option<f64>,
    /// |error| ≤ tolerance.
    pub within_tolerance: bool,
    /// A lower bound rather than a value (biaxial without a peak).
    pub lower_bound: bool,
}

/// A target, for the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetValue {
    /// Value.
    pub value: f64,
    /// Tolerance (relative; absolute for ν).
    pub tolerance: f64,
    /// Weight.
    pub weight: f64,
    /// Reachable (not a limit).
    pub feasible: bool,
}

/// The most brittle orientations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Orientations {
    /// Searched angles (degrees).
    pub angles: Vec<f64>,
    /// Chosen for tension.
    pub tension: f64,
    /// Chosen for compression.
    pub compression: f64,
    /// Most brittle angles with the final parameters (`None`: not
    /// re-checked).
    pub recheck_tension: Option<f64>,
    /// …
    pub recheck_compression: Option<f64>,
    /// Peak stress per angle with the final parameters (tension, compression).
    pub recheck_peaks: Vec<(f64, Option<f64>, Option<f64>)>,
}

/// A stage's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageSummary {
    /// Name.
    pub name: String,
    /// Evaluations it made.
    pub evaluations: usize,
    /// How it ended (`None` for stages without a search).
    pub end: Option<SearchEnd>,
}

/// `calibration.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSummary {
    /// Layout version.
    pub version: u32,
    /// The calibrated parameters.
    pub parameters: MicroParameters,
    /// Interaction ratio.
    pub interaction_ratio: f64,
    /// Targets per quantity.
    pub targets: std::collections::BTreeMap<String, TargetValue>,
    /// Achieved per quantity.
    pub achieved: std::collections::BTreeMap<String, Achieved>,
    /// Every active target within tolerance on the calibration packing.
    pub converged: bool,
    /// Unreachable targets.
    pub limits: Vec<Limit>,
    /// Orientations.
    pub orientation: Orientations,
    /// Stages.
    pub stages: Vec<StageSummary>,
    /// Evaluations in all (batches, including the final ones).
    pub evaluations: usize,
    /// Cell simulations in all (including the envelope's).
    pub cell_runs: usize,
    /// Particles per cell.
    pub particles: usize,
    /// Particle radius (m).
    pub radius: f64,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Cell edge of the calibration packing (m).
    pub cell_size: f64,
    /// Wall time of this invocation (s).
    pub seconds: f64,
    /// Files.
    pub files: Vec<PathBuf>,
}

fn invalid(reason: impl Into<String>) -> RunError {
    RunError::InvalidStudy {
        reason: reason.into(),
    }
}

fn io_err(action: &'static str, path: &Path, source: std::io::Error) -> RunError {
    RunError::Io(IoError::File {
        action,
        path: path.to_path_buf(),
        source,
    })
}

/// Scaled variables: ln ε0, ln(εf/ε0 − 1), ln(c0/(E_b ε0)), φ/30°.
const LO: [f64; 4] = [-16.1, -3.0, -3.9, 0.1];
const HI: [f64; 4] = [-2.3, 7.6, 6.9, 2.4];

fn to_vars(p: &MicroParameters) -> [f64; 4] {
    [
        p.eps0.ln(),
        (p.epsf / p.eps0 - 1.0).ln(),
        (p.cohesion / (p.young_bond * p.eps0)).ln(),
        p.friction_angle / 30.0,
    ]
}

fn from_vars(base: &MicroParameters, x: &[f64; 4]) -> MicroParameters {
    let eps0 = x[0].exp();
    MicroParameters {
        eps0,
        epsf: eps0 * (1.0 + x[1].exp()),
        cohesion: base.young_bond * eps0 * x[2].exp(),
        friction_angle: 30.0 * x[3],
        ..*base
    }
}

/// The quantities of the misfit, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Quantity {
    Tensile,
    Softening,
    Compressive,
    Biaxial,
}

impl Quantity {
    fn key(self, t: &TargetsFile) -> &'static str {
        match self {
            Quantity::Tensile => "tensile_strength",
            Quantity::Softening => {
                if t.targets.fracture_energy.is_some() {
                    "fracture_energy"
                } else {
                    "softening_strain"
                }
            }
            Quantity::Compressive => "compressive_strength",
            Quantity::Biaxial => "biaxial_ratio",
        }
    }
}

/// The state of one calibration.
struct Calibrator<'a> {
    t: &'a TargetsFile,
    dir: PathBuf,
    packings: Vec<(u64, PathBuf, f64)>,
    logged: Vec<EvaluationRecord>,
    log: std::fs::File,
    memo: HashMap<String, CellResult>,
    /// Every evaluation of this invocation, replayed or new, in order.
    history: Vec<EvaluationRecord>,
    index: usize,
    interrupt_after: Option<usize>,
    infeasible: Vec<Quantity>,
    progress: &'a mut (dyn FnMut(&str) + Send),
}

impl Calibrator<'_> {
    fn target(&self, q: Quantity) -> Option<(f64, f64, f64)> {
        let t = &self.t.targets;
        match q {
            Quantity::Tensile => Some(t.tensile_strength),
            Quantity::Softening => t
                .fracture_energy
                .or(t.softening_strain.map(|s| s.as_target())),
            Quantity::Compressive => Some(t.compressive_strength),
            Quantity::Biaxial => t.biaxial_ratio,
        }
        .map(|g| (g.value, g.tolerance, g.weight))
    }

    fn response(r: &Responses, q: Quantity) -> Option<f64> {
        match q {
            Quantity::Tensile => r.tensile_strength,
            Quantity::Softening => r.fracture_energy.or(r.softening_strain),
            Quantity::Compressive => r.compressive_strength,
            Quantity::Biaxial => r.biaxial_ratio,
        }
    }

    fn active(&self) -> Vec<Quantity> {
        [
            Quantity::Tensile,
            Quantity::Softening,
            Quantity::Compressive,
            Quantity::Biaxial,
        ]
        .into_iter()
        .filter(|q| self.target(*q).is_some() && !self.infeasible.contains(q))
        .collect()
    }

    /// Misfit over the active targets measured by `r`, and whether they are
    /// all within tolerance.
    fn misfit(&self, r: &Responses, of: &[Quantity]) -> (f64, bool) {
        let mut m = 0.0;
        let mut ok = true;
        for q in of {
            let (v, tol, w) = self.target(*q).expect("active target");
            match Self::response(r, *q) {
                Some(y) if y.is_finite() => {
                    let e = (y - v) / v;
                    m += w * (e / tol).powi(2);
                    ok &= e.abs() <= tol;
                }
                _ => {
                    m += 1e6;
                    ok = false;
                }
            }
        }
        (m, ok)
    }

    fn softening_fraction(&self) -> f64 {
        self.t.targets.softening_strain.map_or(0.1, |s| s.fraction)
    }

    /// The run config of one cell.
    fn cell_config(&self, p: &MicroParameters, kind: CellKind, seed: u64, angle: f64) -> RunConfig {
        let file = self
            .packings
            .iter()
            .find(|(s, _, _)| *s == seed)
            .expect("packing of a seed")
            .1
            .clone();
        let e = self.t.targets.young.value;
        let fc = self.t.targets.compressive_strength.value;
        let ft = self.t.targets.tensile_strength.value;
        let (preset, final_strain, stop, every) = match kind {
            CellKind::Tension => (
                Preset::UniaxialTension,
                60.0 * ft / e,
                self.softening_fraction().min(0.1),
                20,
            ),
            CellKind::Compression => (Preset::UniaxialCompression, 10.0 * fc / e, 0.8, 50),
            CellKind::Biaxial => (Preset::Biaxial, 4.0 * fc / e, 0.9, 50),
        };
        RunConfig {
            version: CONFIG_VERSION,
            packing: PackingConfig {
                file: Some(file),
                particles: self.t.particles(),
                seed,
                radius: self.t.model.radius,
                polydispersity: self.t.model.polydispersity,
            },
            model: model_config(self.t, p),
            loading: LoadingConfig {
                preset,
                orientation: angle,
                rotation_axis: [0.0, 0.0, 1.0],
                final_strain,
                steps_per_unit_strain: self.t.calibration.steps_per_unit_strain,
                stop_fraction: stop,
                max_steps: 2_000_000,
                stress_angle: 225.0,
                custom: None,
            },
            engine: EngineConfig::default(),
            output: OutputConfig {
                every,
                vtk: false,
                plot: false,
            },
        }
    }

    fn key(p: &MicroParameters, kind: CellKind, seed: u64, angle: f64) -> String {
        format!(
            "{}|s{seed}|a{angle:?}|Eb{:?}|Gb{:?}|e0{:?}|ef{:?}|c0{:?}|phi{:?}",
            kind.name(),
            p.young_bond,
            p.shear_bond,
            p.eps0,
            p.epsf,
            p.cohesion,
            p.friction_angle
        )
    }

    /// Read a finished member into a [`CellResult`].
    fn cell_result(
        &self,
        kind: CellKind,
        seed: u64,
        angle: f64,
        dir: &Path,
        s: &crate::run::RunSummary,
    ) -> Result<CellResult, RunError> {
        let edge = self
            .packings
            .iter()
            .find(|(k, _, _)| *k == seed)
            .map_or(0.0, |p| p.2);
        let reached_peak = s.stop == StopReason::PostPeak;
        let softening_strain = if kind == CellKind::Tension {
            let curve = drive_curve(dir)?;
            Some(
                strain_at_fraction(&curve, self.softening_fraction())
                    .unwrap_or_else(|| curve.last().map_or(0.0, |c| c.0)),
            )
        } else {
            None
        };
        let peak = if kind == CellKind::Biaxial {
            s.peak_stress / std::f64::consts::SQRT_2
        } else {
            s.peak_stress
        };
        Ok(CellResult {
            kind,
            seed,
            orientation: angle,
            dir: dir.to_path_buf(),
            peak_stress: peak,
            peak_strain: s.peak_strain,
            reached_peak,
            fracture_energy: s.dissipated_energy_density * edge,
            softening_strain,
            dissipated_energy_density: s.dissipated_energy_density,
            initial_modulus: s.initial_modulus,
            steps: s.steps,
            seconds: s.seconds,
        })
    }

    /// The tension fit from `p`: εf (through ln(εf/ε0 − 1)) for the
    /// softening target by the secant method, with ε0, εf and c0 scaled
    /// together after each run so that f_t is on target (exact by the law's
    /// homogeneity); c0/(E_b ε0) and φ are kept. Returns the point and the
    /// search (its `evaluations` exclude the first, at `p`).
    fn fit_tension(
        &mut self,
        stage: &str,
        p: &MicroParameters,
        cells: &[(CellKind, u64, f64)],
        slope: f64,
        max: usize,
    ) -> Result<(MicroParameters, optimize::SearchResult), RunError> {
        let qs = [Quantity::Tensile, Quantity::Softening];
        let soft = [Quantity::Softening];
        let (rec, _) = self.evaluate(stage, p, cells)?;
        let xs = to_vars(p);
        let (e0, d0) = scaled_eval(self, &rec.responses, &qs, &soft);
        let mut shift = d0;
        let mut shifts = vec![(xs[1], d0)];
        let jac = DMatrix::from_row_slice(1, 1, &[slope]);
        let res = broyden(
            &[xs[1]],
            e0,
            &jac,
            &[LO[1]],
            &[HI[1]],
            1.0,
            max,
            true,
            &mut |v: &[f64]| {
                let q = from_vars(p, &[xs[0] + shift, v[0], xs[2], xs[3]]);
                let (rec, _) = self.evaluate(stage, &q, cells)?;
                let (e, d) = scaled_eval(self, &rec.responses, &qs, &soft);
                shift += d;
                shifts.push((v[0], shift));
                Ok::<_, RunError>(e)
            },
        )?;
        let best = shifts
            .iter()
            .find(|s| s.0 == res.x[0])
            .map_or(shift, |s| s.1);
        Ok((from_vars(p, &[xs[0] + best, res.x[0], xs[2], xs[3]]), res))
    }

    /// A limit when the tension fit could not reach the softening target.
    fn softening_limit(&mut self, res: &optimize::SearchResult) -> Option<Limit> {
        if res.end != SearchEnd::AtBound || res.best.good_enough {
            return None;
        }
        let (v, tol, _) = self.target(Quantity::Softening)?;
        let y = v * res.best.residual[0].exp();
        if ((y - v) / v).abs() <= tol {
            return None;
        }
        self.infeasible.push(Quantity::Softening);
        Some(Limit {
            quantity: Quantity::Softening.key(self.t).into(),
            target: v,
            closest: y,
            reason: format!(
                "at f_t = {:.3} MPa the softening ran into the bounds of εf/ε0 ({:.2} to {:.0}) \
                 without reaching it; the fracture energy grows with the particle radius r, so \
                 another `model.radius` (or another bond law) would change this",
                self.t.targets.tensile_strength.value / 1e6,
                1.0 + LO[1].exp(),
                1.0 + HI[1].exp()
            ),
        })
    }

    /// One evaluation: the cells `cells` at `p`, known ones from the memo,
    /// the rest run in parallel; logged.
    fn evaluate(
        &mut self,
        stage: &str,
        p: &MicroParameters,
        cells: &[(CellKind, u64, f64)],
    ) -> Result<(EvaluationRecord, Vec<CellResult>), RunError> {
        let t0 = Instant::now();
        let index = self.index;
        self.index += 1;
        if let Some(rec) = self.logged.get(index) {
            // Replay: the log must hold the same request.
            let same = rec.stage == stage
                && rec.runs.len() == cells.len()
                && rec
                    .runs
                    .iter()
                    .zip(cells)
                    .all(|((k, _), c)| *k == Self::key(p, c.0, c.1, c.2));
            if !same {
                return Err(invalid(format!(
                    "evaluation {index} of the log in `{}` differs from what this calibration \
                     asks for (the targets or the program changed); use another output folder",
                    self.dir.display()
                )));
            }
            let rec = rec.clone();
            let res = rec.runs.iter().map(|r| r.1.clone()).collect();
            self.history.push(rec.clone());
            return Ok((rec, res));
        }
        let batch = self.dir.join("runs").join(format!("e{index:03}-{stage}"));
        let keys: Vec<String> = cells.iter().map(|c| Self::key(p, c.0, c.1, c.2)).collect();
        // Cells not known yet, each once, with their keys.
        let mut members = Vec::new();
        let mut member_keys: Vec<&String> = Vec::new();
        for (&(kind, seed, angle), key) in cells.iter().zip(&keys) {
            if !self.memo.contains_key(key) && !member_keys.contains(&key) {
                members.push(SweepMember {
                    name: format!("{}-s{seed}-{}", kind.name(), member_name(angle)),
                    config: self.cell_config(p, kind, seed, angle),
                });
                member_keys.push(key);
            }
        }
        (self.progress)(&format!(
            "evaluation {index} ({stage}): {} cell runs{}",
            members.len(),
            if members.is_empty() { " (known)" } else { "" }
        ));
        let new_runs = members.len();
        if !members.is_empty() {
            let sweep = run_sweep(&members, &batch, &SweepOptions::default(), &mut |_| {})?;
            // The sweep returns its members in the order given.
            for (m, key) in sweep.members.into_iter().zip(member_keys) {
                let s = m.outcome?;
                let &(kind, seed, angle) = cells
                    .iter()
                    .zip(&keys)
                    .find(|(_, k)| *k == key)
                    .expect("member of a cell")
                    .0;
                let r = self.cell_result(kind, seed, angle, &m.dir, &s)?;
                self.memo.insert(key.clone(), r);
            }
        }
        let results: Vec<CellResult> = keys.iter().map(|k| self.memo[k].clone()).collect();
        let responses = responses_of(&results, self.t.targets.fracture_energy.is_some());
        let measured: Vec<Quantity> = self
            .active()
            .into_iter()
            .filter(|q| Self::response(&responses, *q).is_some())
            .collect();
        let (misfit, within) = self.misfit(&responses, &measured);
        let rec = EvaluationRecord {
            index,
            stage: stage.to_string(),
            parameters: *p,
            runs: keys.into_iter().zip(results.iter().cloned()).collect(),
            responses,
            misfit,
            within_tolerance: within,
            new_runs,
            seconds: t0.elapsed().as_secs_f64(),
        };
        let line = serde_json::to_string(&rec).map_err(|e| invalid(e.to_string()))?;
        writeln!(self.log, "{line}").map_err(|e| io_err("write", &self.dir, e))?;
        self.log
            .flush()
            .map_err(|e| io_err("write", &self.dir, e))?;
        self.history.push(rec.clone());
        if let Some(n) = self.interrupt_after {
            if self.index >= n {
                return Err(RunError::Interrupted { after: self.index });
            }
        }
        Ok((rec, results))
    }
}

/// The driving strain where the stress first falls to `fraction` of the
/// peak after it, linearly interpolated; `None` when it never does.
pub fn strain_at_fraction(curve: &[(f64, f64)], fraction: f64) -> Option<f64> {
    let (ip, peak) = curve
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map(|(i, c)| (i, c.1))?;
    let level = fraction * peak;
    for w in curve[ip..].windows(2) {
        let ((e0, s0), (e1, s1)) = (w[0], w[1]);
        if s1 <= level {
            let t = if s0 > s1 {
                (s0 - level) / (s0 - s1)
            } else {
                1.0
            };
            return Some(e0 + t * (e1 - e0));
        }
    }
    None
}

/// Responses of a set of cells of one packing (the first of each kind).
fn responses_of(cells: &[CellResult], gf: bool) -> Responses {
    let of = |k: CellKind| cells.iter().find(|c| c.kind == k);
    let mut r = Responses::default();
    if let Some(t) = of(CellKind::Tension) {
        r.tensile_strength = Some(t.peak_stress);
        if gf {
            r.fracture_energy = Some(t.fracture_energy);
        } else {
            r.softening_strain = t.softening_strain;
        }
    }
    if let Some(c) = of(CellKind::Compression) {
        r.compressive_strength = Some(c.peak_stress);
        r.compression_peak = Some(c.reached_peak);
        if let Some(b) = of(CellKind::Biaxial) {
            r.biaxial_ratio = Some(b.peak_stress / c.peak_stress);
            r.biaxial_peak = Some(b.reached_peak);
        }
    }
    r
}

/// The `[model]` of a run with parameters `p`.
fn model_config(t: &TargetsFile, p: &MicroParameters) -> ModelConfig {
    ModelConfig {
        interaction_ratio: t.model.interaction_ratio,
        young_bond: p.young_bond,
        shear_ratio: p.shear_ratio,
        eps0: p.eps0,
        epsf: p.epsf,
        cohesion: p.cohesion,
        friction_angle: p.friction_angle,
        density: t.model.density,
    }
}

/// Most brittle angle of `kind` among `cells` (least dissipated energy
/// density among runs that passed their peak; all runs if none did).
fn most_brittle(cells: &[CellResult], kind: CellKind) -> f64 {
    let of: Vec<&CellResult> = cells.iter().filter(|c| c.kind == kind).collect();
    let peaked: Vec<&CellResult> = of.iter().copied().filter(|c| c.reached_peak).collect();
    let pool = if peaked.is_empty() { &of } else { &peaked };
    pool.iter()
        .min_by(|a, b| {
            a.dissipated_energy_density
                .total_cmp(&b.dissipated_energy_density)
        })
        .map_or(0.0, |c| c.orientation)
}

/// Generate (or read back) the packings of the seeds.
fn packings(
    t: &TargetsFile,
    dir: &Path,
    progress: &mut (dyn FnMut(&str) + Send),
) -> Result<Vec<(u64, PathBuf, Packing)>, RunError> {
    let pdir = dir.join("packings");
    std::fs::create_dir_all(&pdir).map_err(|e| io_err("create folder", &pdir, e))?;
    let mut out = Vec::new();
    for &seed in &t.model.seeds {
        let f = pdir.join(format!("seed-{seed}.txt"));
        let p = if f.is_file() {
            read_spherepack(&f)?
        } else {
            progress(&format!("packing seed {seed}: {} particles", t.particles()));
            let spec = PackingSpec {
                particles: t.particles(),
                radius: t.model.radius,
                polydispersity: t.model.polydispersity,
                seed,
            };
            let p = generate_packing(&spec, &CompactionParams::default(), &mut |_| {})?.0;
            write_spherepack(&f, &p)?;
            p
        };
        out.push((seed, f, p));
    }
    Ok(out)
}

/// The elastic stage's result.
#[derive(Debug, Clone)]
struct Elastic {
    young_bond: f64,
    shear_ratio: f64,
    limit: Option<Limit>,
    /// E and ν of the packing's static stiffness at these E_b, G_b (the
    /// elastic constants never change after this stage).
    achieved: (f64, f64),
}

fn elastic_stage(t: &TargetsFile, packing: &Packing) -> Result<Elastic, RunError> {
    let net = BondNetwork::build(packing, t.model.interaction_ratio)?;
    let solver = StaticSolver::new(packing, &net)?;
    let (e, nu) = (t.targets.young.value, t.targets.poisson.value);
    let achieved = |young_bond: f64, shear_ratio: f64| -> Result<(f64, f64), RunError> {
        let c = solver.stiffness(young_bond, shear_ratio * young_bond)?;
        let iso = nearest_isotropic(&c.voigt);
        Ok((iso.young, iso.poisson))
    };
    match pericell_static::calibrate(&solver, e, nu, &CalibrationOptions::default()) {
        Ok(c) => Ok(Elastic {
            young_bond: c.young_bond,
            shear_ratio: c.shear_ratio,
            limit: None,
            achieved: achieved(c.young_bond, c.shear_ratio)?,
        }),
        Err(InverseError::PoissonOutOfRange { min, max, .. }) => {
            let closest = nu.clamp(min, max);
            let inside = closest + if closest >= max { -1e-4 } else { 1e-4 };
            let c = pericell_static::calibrate(&solver, e, inside, &CalibrationOptions::default())
                .map_err(|e| invalid(e.to_string()))?;
            let reason = format!(
                "ν = {nu} is outside the range [{min:.4}, {max:.4}] that this network reaches at \
                 I_r = {} with 0 ≤ G_b/E_b ≤ 1; calibrated to ν = {:.4} instead. {}",
                t.model.interaction_ratio,
                c.achieved_nu,
                if nu > max {
                    "A larger ν needs a smaller interaction_ratio (1.2 reaches about 0.27, 1.0 \
                     about 0.42) or a bond law with more than normal and shear stiffness."
                } else {
                    "A smaller ν needs a larger interaction_ratio or G_b > E_b."
                }
            );
            Ok(Elastic {
                young_bond: c.young_bond,
                shear_ratio: c.shear_ratio,
                achieved: achieved(c.young_bond, c.shear_ratio)?,
                limit: Some(Limit {
                    quantity: "poisson".into(),
                    target: nu,
                    closest: c.achieved_nu,
                    reason,
                }),
            })
        }
        Err(e) => Err(invalid(e.to_string())),
    }
}

/// E and ν of the static stiffness of each of `packings` at `E_b`, `G_b`.
fn static_constants(
    t: &TargetsFile,
    packings: &[(u64, PathBuf, Packing)],
    p: &MicroParameters,
) -> Result<Vec<(f64, f64)>, RunError> {
    packings
        .iter()
        .map(|(_, _, pk)| {
            let net = BondNetwork::build(pk, t.model.interaction_ratio)?;
            let solver = StaticSolver::new(pk, &net)?;
            let c = solver.stiffness(p.young_bond, p.shear_bond)?;
            let iso = nearest_isotropic(&c.voigt);
            Ok((iso.young, iso.poisson))
        })
        .collect()
}

/// Start values of the inelastic parameters from the scaling rules of the
/// module docs.
fn start_parameters(t: &TargetsFile, e: &Elastic) -> MicroParameters {
    let eb = e.young_bond;
    let ft = t.targets.tensile_strength.value;
    let fc = t.targets.compressive_strength.value;
    let eps0 = ft / (3.2 * eb);
    let k = match &t.targets.fracture_energy {
        Some(g) => {
            let ratio = g.value / (ft * t.model.radius);
            46.0 * (ratio / 6.8).powf(2.5)
        }
        None => 20.0,
    }
    .clamp(3.0, 300.0);
    let c_rel = (4.1 * (fc / ft / 10.4).powi(4)).clamp(0.5, 50.0);
    MicroParameters {
        young_bond: eb,
        shear_bond: e.shear_ratio * eb,
        eps0,
        epsf: k * eps0,
        cohesion: c_rel * eb * eps0,
        friction_angle: t.model.friction_angle,
        shear_ratio: e.shear_ratio,
    }
}

/// What [`run_calibration`] returns.
#[derive(Debug, Clone)]
pub struct CalibrationOutcome {
    /// The summary (also in `DIR/calibration.json`).
    pub summary: CalibrationSummary,
    /// Every evaluation, in order.
    pub history: Vec<EvaluationRecord>,
    /// The final evaluation on every seed.
    pub final_cells: Vec<CellResult>,
    /// The envelope study, when run.
    pub envelope: Option<EnvelopeReport>,
}

/// The evaluation log of `dir`: the records a previous, interrupted run
/// left (refused without `resume`, or for other targets), cut after the
/// last whole line, and the log opened for appending.
fn open_log(
    targets: &TargetsFile,
    dir: &Path,
    resume: bool,
) -> Result<(Vec<EvaluationRecord>, std::fs::File), RunError> {
    let log_path = dir.join("evaluations.jsonl");
    let input_path = dir.join("targets.json");
    let mut logged = Vec::new();
    if log_path.is_file() || input_path.is_file() {
        if !resume {
            return Err(invalid(format!(
                "`{}` holds a calibration; pass --resume to continue it or use another folder",
                dir.display()
            )));
        }
        if input_path.is_file() {
            let text =
                std::fs::read_to_string(&input_path).map_err(|e| io_err("read", &input_path, e))?;
            let before: TargetsFile = serde_json::from_str(&text).map_err(|e| RunError::Parse {
                path: input_path.clone(),
                reason: e.to_string(),
            })?;
            if &before != targets {
                return Err(invalid(format!(
                    "`{}` was calibrated with other targets; use another output folder",
                    dir.display()
                )));
            }
        }
        if log_path.is_file() {
            let text =
                std::fs::read_to_string(&log_path).map_err(|e| io_err("read", &log_path, e))?;
            for line in text.lines() {
                // A line cut by the interruption ends the usable log.
                match serde_json::from_str::<EvaluationRecord>(line) {
                    Ok(r) if r.index == logged.len() => logged.push(r),
                    _ => break,
                }
            }
            let mut keep = String::new();
            for r in &logged {
                keep.push_str(&serde_json::to_string(r).map_err(|e| invalid(e.to_string()))?);
                keep.push('\n');
            }
            pericell_io::write_text_atomic(&log_path, &keep)?;
        }
    }
    write_json(&input_path, targets)?;
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| io_err("open", &log_path, e))?;
    Ok((logged, log))
}

/// The orientation scan again at the calibrated parameters (when asked
/// and there is more than one angle): are the chosen angles still the most
/// brittle?
fn recheck_orientation(
    cal: &mut Calibrator<'_>,
    p: &MicroParameters,
    cells: &[(CellKind, u64, f64)],
    angles: &[f64],
    theta_t: f64,
    theta_c: f64,
) -> Result<Orientations, RunError> {
    let mut orientation = Orientations {
        angles: angles.to_vec(),
        tension: theta_t,
        compression: theta_c,
        recheck_tension: None,
        recheck_compression: None,
        recheck_peaks: Vec::new(),
    };
    if cal.t.calibration.recheck_orientation && angles.len() > 1 {
        let (_, rc) = cal.evaluate("recheck", p, cells)?;
        orientation.recheck_tension = Some(most_brittle(&rc, CellKind::Tension));
        orientation.recheck_compression = Some(most_brittle(&rc, CellKind::Compression));
        orientation.recheck_peaks = angles
            .iter()
            .map(|&a| {
                let peak = |k: CellKind| {
                    rc.iter()
                        .find(|c| c.kind == k && c.orientation == a)
                        .map(|c| c.peak_stress)
                };
                (a, peak(CellKind::Tension), peak(CellKind::Compression))
            })
            .collect();
    }
    Ok(orientation)
}

/// The plane-stress failure envelope of the calibrated material (when
/// asked), on the first packing at the tension angle.
fn envelope_stage(
    cal: &mut Calibrator<'_>,
    p: &MicroParameters,
    theta_t: f64,
) -> Result<Option<EnvelopeReport>, RunError> {
    let targets = cal.t;
    if targets.calibration.envelope_paths == 0 {
        return Ok(None);
    }
    (cal.progress)("failure envelope of the calibrated material");
    let mut cfg = cal.cell_config(p, CellKind::Tension, targets.model.seeds[0], theta_t);
    cfg.output.every = 50;
    let e = targets.targets.young.value;
    let opts = EnvelopeOptions {
        angles: envelope_angles(targets.calibration.envelope_paths)?,
        stop_fraction: 0.9,
        min_final_strain: 4.0 * targets.targets.compressive_strength.value / e,
        sweep: SweepOptions::default(),
    };
    let rep = run_envelope_study(
        &[ParameterSet {
            name: "calibrated".into(),
            config: cfg,
        }],
        &opts,
        &cal.dir.join("envelope"),
        &mut |_| {},
    )?;
    Ok(Some(rep))
}

/// Joint refinement: the full batch at the staged point, then Nelder–Mead
/// on the first `nvar` inelastic variables (`nvar = 4` adds φ) if a target
/// is still out of tolerance, with at most `max` further evaluations.
/// `candidates` are the compression limits the cycles found (unless
/// `staged_ok`): those still out of tolerance here become limits.
fn joint_stage(
    cal: &mut Calibrator<'_>,
    p: &MicroParameters,
    cells: &[(CellKind, u64, f64)],
    nvar: usize,
    max: usize,
    (staged_ok, candidates): (bool, Vec<(Quantity, Limit)>),
    limits: &mut Vec<Limit>,
) -> Result<(MicroParameters, StageSummary), RunError> {
    let (rec, _) = cal.evaluate("joint", p, cells)?;
    for (q, l) in candidates {
        let (v, tol, _) = cal.target(q).expect("target");
        let still =
            Calibrator::response(&rec.responses, q).is_none_or(|y| ((y - v) / v).abs() > tol);
        if still && !staged_ok {
            limits.push(l);
            cal.infeasible.push(q);
        }
    }
    let qs = cal.active();
    let (m, ok) = cal.misfit(&rec.responses, &qs);
    let e0 = Evaluation {
        residual: vec![],
        misfit: m,
        good_enough: ok,
    };
    let x0 = to_vars(p);
    let base = *p;
    let res = nelder_mead(
        &x0[..nvar],
        e0,
        0.1,
        &LO[..nvar],
        &HI[..nvar],
        0.01,
        max,
        &mut |x: &[f64]| {
            let phi = if nvar == 4 { x[3] } else { x0[3] };
            let q = from_vars(&base, &[x[0], x[1], x[2], phi]);
            let (rec, _) = cal.evaluate("joint", &q, cells)?;
            let (m, ok) = cal.misfit(&rec.responses, &qs);
            Ok::<_, RunError>(Evaluation {
                residual: vec![],
                misfit: m,
                good_enough: ok,
            })
        },
    )?;
    let phi = if nvar == 4 { res.x[3] } else { x0[3] };
    let stage = StageSummary {
        name: "joint".into(),
        evaluations: res.evaluations + 1,
        end: Some(res.end),
    };
    Ok((
        from_vars(&base, &[res.x[0], res.x[1], res.x[2], phi]),
        stage,
    ))
}

/// Calibrate `targets` into `dir`.
pub fn run_calibration(
    targets: &TargetsFile,
    dir: &Path,
    options: &CalibrateOptions,
    progress: &mut (dyn FnMut(&str) + Send),
) -> Result<CalibrationOutcome, RunError> {
    let t0 = Instant::now();
    std::fs::create_dir_all(dir).map_err(|e| io_err("create folder", dir, e))?;
    let (logged, log) = open_log(targets, dir, options.resume)?;
    let pk = packings(targets, dir, progress)?;
    let mut memo = HashMap::new();
    for r in &logged {
        for (k, c) in &r.runs {
            memo.insert(k.clone(), c.clone());
        }
    }
    let mut cal = Calibrator {
        t: targets,
        dir: dir.to_path_buf(),
        packings: pk
            .iter()
            .map(|(s, f, p)| (*s, f.clone(), p.cell().volume().cbrt()))
            .collect(),
        logged,
        log,
        memo,
        index: 0,
        history: Vec::new(),
        interrupt_after: options.interrupt_after,
        infeasible: Vec::new(),
        progress,
    };
    let seed0 = targets.model.seeds[0];
    let mut limits = Vec::new();
    let mut stages = Vec::new();

    // Elastic.
    (cal.progress)("elastic: E_b, G_b from E, ν (static solver)");
    let elastic = elastic_stage(targets, &pk[0].2)?;
    if let Some(l) = &elastic.limit {
        limits.push(l.clone());
    }
    let start = start_parameters(targets, &elastic);

    // Orientation.
    let angles = targets.calibration.orientations.clone();
    let cells: Vec<(CellKind, u64, f64)> = angles
        .iter()
        .flat_map(|&a| {
            [
                (CellKind::Tension, seed0, a),
                (CellKind::Compression, seed0, a),
            ]
        })
        .collect();
    let (_, scan) = cal.evaluate("orientation", &start, &cells)?;
    let theta_t = most_brittle(&scan, CellKind::Tension);
    let theta_c = most_brittle(&scan, CellKind::Compression);
    stages.push(StageSummary {
        name: "orientation".into(),
        evaluations: 1,
        end: None,
    });
    let budget = targets.calibration.max_evaluations;
    let mut used = 0usize;

    // Tension: εf for the softening target, ε0 by exact scaling for f_t.
    let tension_cells = [(CellKind::Tension, seed0, theta_t)];
    let mut slope_soft = if targets.targets.fracture_energy.is_some() {
        0.4
    } else {
        0.2
    };
    let max = 8.min(budget.saturating_sub(used));
    let (mut p, res) = cal.fit_tension("tension", &start, &tension_cells, slope_soft, max)?;
    used += res.evaluations + 1;
    if let Some(j) = res.jacobian.first() {
        slope_soft = *j;
    }
    stages.push(StageSummary {
        name: "tension".into(),
        evaluations: res.evaluations + 1,
        end: Some(res.end),
    });
    if let Some(l) = cal.softening_limit(&res) {
        limits.push(l);
    }

    // Compression: c0 (and φ) for f_c/f_t (and f_bc/f_c), ε0 by exact
    // scaling for f_t.
    let want_biaxial = targets.targets.biaxial_ratio.is_some();
    let mut comp_cells = vec![
        (CellKind::Tension, seed0, theta_t),
        (CellKind::Compression, seed0, theta_c),
    ];
    if want_biaxial {
        comp_cells.push((CellKind::Biaxial, seed0, theta_c));
    }
    // Cycles of compression and tension fits (block Gauss–Seidel: f_t
    // depends on c0, f_c/f_t hardly on εf), until a compression evaluation
    // finds every reachable target within tolerance.
    let mut staged_ok = false;
    let mut comp_jac: Option<Vec<f64>> = None;
    let mut comp_limits: Vec<(Quantity, Limit)> = Vec::new();
    for cycle in 0..3 {
        let cells_first: Vec<(CellKind, u64, f64)> = comp_cells
            .iter()
            .copied()
            .filter(|c| c.0 != CellKind::Biaxial || !cal.infeasible.contains(&Quantity::Biaxial))
            .collect();
        let (rec, _) = cal.evaluate("compression", &p, &cells_first)?;
        used += 1;
        let mut evals = 1;
        let all = cal.active();
        if cal.misfit(&rec.responses, &all).1 {
            staged_ok = true;
            stages.push(StageSummary {
                name: "compression".into(),
                evaluations: 1,
                end: Some(SearchEnd::Converged),
            });
            break;
        }
        if used >= budget {
            break;
        }
        if cycle == 0 && want_biaxial && rec.responses.biaxial_peak == Some(false) {
            let lb = rec.responses.biaxial_ratio.unwrap_or(0.0);
            let (v, tol, _) = cal.target(Quantity::Biaxial).expect("target");
            if lb > v * (1.0 + tol) {
                limits.push(Limit {
                    quantity: "biaxial_ratio".into(),
                    target: v,
                    closest: lb,
                    reason: format!(
                        "equibiaxial compression has no peak with this bond law up to a strain \
                         of {:.2e} (f_bc/f_c ≥ {lb:.2}): bonds under biaxial compression fail \
                         only in shear, and the confinement raises their Mohr–Coulomb strength. \
                         Reaching f_bc/f_c ≈ {v} needs a law with a compressive cap or damage \
                         in compression; φ is left at {}°",
                        4.0 * targets.targets.compressive_strength.value
                            / targets.targets.young.value,
                        p.friction_angle
                    ),
                });
                cal.infeasible.push(Quantity::Biaxial);
            }
        }
        let fit_phi = want_biaxial && !cal.infeasible.contains(&Quantity::Biaxial);
        let mut shape = vec![Quantity::Compressive];
        let mut vars = vec![2];
        if fit_phi {
            shape.push(Quantity::Biaxial);
            vars.push(3);
        }
        let mut qs = vec![Quantity::Tensile];
        qs.extend(shape.iter().copied());
        let cells_now: Vec<(CellKind, u64, f64)> = if fit_phi {
            comp_cells.clone()
        } else {
            comp_cells[..2].to_vec()
        };
        let (e0, d0) = scaled_eval(&cal, &rec.responses, &qs, &shape);
        // f_c/f_t grows slowly with c0 (a few % per e-fold at I_r = 1.5);
        // f_bc/f_c follows φ.
        let jac = match &comp_jac {
            Some(j) if j.len() == shape.len() * shape.len() => {
                DMatrix::from_row_slice(shape.len(), shape.len(), j)
            }
            _ if fit_phi => DMatrix::from_row_slice(2, 2, &[0.05, -0.1, 0.0, 0.3]),
            _ => DMatrix::from_row_slice(1, 1, &[0.05]),
        };
        let xs = to_vars(&p);
        let x0: Vec<f64> = vars.iter().map(|&v| xs[v]).collect();
        let lo: Vec<f64> = vars.iter().map(|&v| LO[v]).collect();
        let hi: Vec<f64> = vars.iter().map(|&v| HI[v]).collect();
        let mut shift = d0;
        let mut shifts: Vec<(Vec<f64>, f64)> = vec![(x0.clone(), d0)];
        let base = p;
        let place = |v: &[f64], x1: f64| {
            let mut x = xs;
            x[0] = x1;
            for (k, &i) in vars.iter().enumerate() {
                x[i] = v[k];
            }
            x
        };
        let max = 5.min(budget.saturating_sub(used));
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
                let q = from_vars(&base, &place(v, xs[0] + shift));
                let (rec, _) = cal.evaluate("compression", &q, &cells_now)?;
                let (e, d) = scaled_eval(&cal, &rec.responses, &qs, &shape);
                shift += d;
                shifts.push((v.to_vec(), shift));
                Ok::<_, RunError>(e)
            },
        )?;
        used += res.evaluations;
        evals += res.evaluations;
        comp_jac = Some(res.jacobian.clone());
        let best_shift = shifts.iter().find(|s| s.0 == res.x).map_or(shift, |s| s.1);
        p = from_vars(&base, &place(&res.x, xs[0] + best_shift));
        stages.push(StageSummary {
            name: "compression".into(),
            evaluations: evals,
            end: Some(res.end),
        });
        // Candidate limits: confirmed only if they still hold after the
        // last cycle (f_c/f_t also moves with εf, which the tension fit sets).
        comp_limits.clear();
        if res.end != SearchEnd::Converged && !res.best.good_enough {
            let ft = targets.targets.tensile_strength.value;
            for (q, r) in shape.iter().zip(&res.best.residual) {
                let (v, tol, _) = cal.target(*q).expect("target");
                let y = v * r.exp();
                if ((y - v) / v).abs() <= tol {
                    continue;
                }
                let reason = match q {
                    Quantity::Compressive => format!(
                        "f_c/f_t = {:.2} is beyond what this bond law gives at I_r = {} on this \
                         packing (closest {:.2}; c0/(E_b ε0) tried from {:.2} to {:.1}): f_c/f_t \
                         hardly moves with the cohesion, because laterally stretched bonds fail \
                         in tension first, and φ changes f_t and f_c alike. At f_t = {:.2} MPa \
                         the closest f_c is {:.1} MPa; another interaction ratio or a bond law \
                         with damage in compression would change this",
                        v / ft,
                        targets.model.interaction_ratio,
                        y / ft,
                        shifts
                            .iter()
                            .map(|s| s.0[0].exp())
                            .fold(f64::INFINITY, f64::min),
                        shifts.iter().map(|s| s.0[0].exp()).fold(0.0, f64::max),
                        ft / 1e6,
                        y / 1e6
                    ),
                    _ => format!(
                        "f_bc/f_c could not be matched within 3° ≤ φ ≤ 72° (closest {y:.3})"
                    ),
                };
                comp_limits.push((
                    *q,
                    Limit {
                        quantity: q.key(targets).into(),
                        target: v,
                        closest: y,
                        reason,
                    },
                ));
            }
        }
        // Tension again at the new cohesion (it also carries part of f_t).
        if cal.infeasible.contains(&Quantity::Softening) {
            continue;
        }
        let max = 6.min(budget.saturating_sub(used));
        let (q, res) = cal.fit_tension("tension-refit", &p, &tension_cells, slope_soft, max)?;
        used += res.evaluations + 1;
        p = q;
        stages.push(StageSummary {
            name: "tension-refit".into(),
            evaluations: res.evaluations + 1,
            end: Some(res.end),
        });
    }

    // Joint refinement: the full batch at the staged point; Nelder–Mead on
    // all inelastic variables if a target is still out of tolerance.
    let mut joint_cells = comp_cells.clone();
    joint_cells
        .retain(|c| c.0 != CellKind::Biaxial || !cal.infeasible.contains(&Quantity::Biaxial));
    let fit_phi = want_biaxial && !cal.infeasible.contains(&Quantity::Biaxial);
    let nvar = if fit_phi { 4 } else { 3 };
    if !staged_ok {
        used += 1;
    }
    let (q, stage) = joint_stage(
        &mut cal,
        &p,
        &joint_cells,
        nvar,
        budget.saturating_sub(used),
        (staged_ok, comp_limits),
        &mut limits,
    )?;
    p = q;
    stages.push(stage);

    // Uncertainty over the seeds.
    let mut final_request = Vec::new();
    for &s in &targets.model.seeds {
        final_request.push((CellKind::Tension, s, theta_t));
        final_request.push((CellKind::Compression, s, theta_c));
        if want_biaxial {
            final_request.push((CellKind::Biaxial, s, theta_c));
        }
    }
    let (_, final_cells) = cal.evaluate("seeds", &p, &final_request)?;
    stages.push(StageSummary {
        name: "seeds".into(),
        evaluations: 1,
        end: None,
    });

    // Orientation re-check.
    let orientation = recheck_orientation(&mut cal, &p, &cells, &angles, theta_t, theta_c)?;
    if orientation.recheck_tension.is_some() {
        stages.push(StageSummary {
            name: "recheck".into(),
            evaluations: 1,
            end: None,
        });
    }

    // Envelope.
    let envelope = envelope_stage(&mut cal, &p, theta_t)?;

    // Summary.
    let params = p;
    let mut statics = vec![elastic.achieved];
    statics.extend(static_constants(targets, &pk[1..], &params)?);
    let history = std::mem::take(&mut cal.history);
    let infeasible = cal.infeasible.clone();
    let mut summary = report::summarize(
        targets,
        &params,
        &statics,
        &final_cells,
        &infeasible,
        limits,
        orientation,
        stages,
        history.len(),
        history.iter().map(|h| h.new_runs).sum::<usize>()
            + envelope
                .as_ref()
                .map_or(0, |e| e.sets.iter().map(|s| s.paths.len()).sum()),
        pk[0].2.cell().volume().cbrt(),
        t0.elapsed().as_secs_f64(),
    );
    summary.files =
        report::write_outputs(dir, targets, &summary, &history, &final_cells, &envelope)?;
    summary.seconds = t0.elapsed().as_secs_f64();
    write_json(dir.join("calibration.json"), &summary)?;
    Ok(CalibrationOutcome {
        summary,
        history,
        final_cells,
        envelope,
    })
}

/// Responses after scaling ε0, εf and c0 together by `e^d`. The bond law
/// is homogeneous of degree one in (strain, ε0, εf, c0/E_b) at small
/// strain, so stresses scale by `e^d`, energies by `e^(2d)` and strains by
/// `e^d`; ratios are unchanged.
pub fn scaled(r: &Responses, d: f64) -> Responses {
    let s = d.exp();
    Responses {
        tensile_strength: r.tensile_strength.map(|v| v * s),
        fracture_energy: r.fracture_energy.map(|v| v * s * s),
        softening_strain: r.softening_strain.map(|v| v * s),
        compressive_strength: r.compressive_strength.map(|v| v * s),
        ..r.clone()
    }
}

/// A stage's evaluation: `shape` residuals ln(y/y*) of the responses scaled
/// so that f_t is on target (f_c stands for f_c/f_t then), the scaling
/// exponent `d = ln(f_t*/f_t)`, and whether all of `qs` are within tolerance
/// as measured (unscaled).
fn scaled_eval(
    cal: &Calibrator<'_>,
    r: &Responses,
    qs: &[Quantity],
    shape: &[Quantity],
) -> (Evaluation, f64) {
    let ft = cal.t.targets.tensile_strength.value;
    let d = r
        .tensile_strength
        .filter(|v| *v > 0.0)
        .map_or(0.0, |v| (ft / v).ln());
    let sr = scaled(r, d);
    let residual = shape
        .iter()
        .map(|q| {
            let (v, _, _) = cal.target(*q).expect("target");
            Calibrator::response(&sr, *q).map_or(10.0, |y| (y.max(1e-300) / v).ln())
        })
        .collect();
    let (_, good_enough) = cal.misfit(r, qs);
    let (misfit, _) = cal.misfit(&sr, shape);
    (
        Evaluation {
            residual,
            misfit,
            good_enough,
        },
        d,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strain_at_fraction_interpolates_after_the_peak() {
        let c = [(0.0, 0.0), (1.0, 10.0), (2.0, 6.0), (3.0, 2.0), (4.0, 0.0)];
        assert_eq!(strain_at_fraction(&c, 0.5), Some(2.25));
        assert_eq!(strain_at_fraction(&c, 0.2), Some(3.0));
        assert_eq!(strain_at_fraction(&c[..3], 0.2), None);
    }

    #[test]
    fn variables_round_trip() {
        let p = MicroParameters {
            young_bond: 2e10,
            shear_bond: 4e9,
            eps0: 5e-5,
            epsf: 2e-3,
            cohesion: 6e6,
            friction_angle: 25.0,
            shear_ratio: 0.2,
        };
        let q = from_vars(&p, &to_vars(&p));
        for (a, b) in [
            (p.eps0, q.eps0),
            (p.epsf, q.epsf),
            (p.cohesion, q.cohesion),
            (p.friction_angle, q.friction_angle),
        ] {
            assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} {b}");
        }
    }
}
