//! What a run reports: [`RunSummary`] (`summary.json`) and the running
//! statistics it is built from ([`RunStats`]).

use super::config::Preset;
use pericell_core::dem::Energies;
use pericell_io::IoError;
use pericell_io::SeriesRow;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The driving strain reached `final_strain`.
    FinalStrain,
    /// The stress fell below `stop_fraction` of the peak.
    PostPeak,
    /// `max_steps` reached.
    MaxSteps,
}

impl StopReason {
    /// The name as written in JSON (`final-strain`, `post-peak`, `max-steps`).
    pub fn name(self) -> &'static str {
        match self {
            StopReason::FinalStrain => "final-strain",
            StopReason::PostPeak => "post-peak",
            StopReason::MaxSteps => "max-steps",
        }
    }
}

/// The summary of a run (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Path preset.
    pub preset: Preset,
    /// Cell rotation angle (degrees) and axis.
    pub orientation: f64,
    /// Rotation axis.
    pub rotation_axis: [f64; 3],
    /// Particles and bonds.
    pub particles: usize,
    /// Bonds.
    pub bonds: usize,
    /// Peak driving stress (Pa, positive along the drive).
    pub peak_stress: f64,
    /// Driving strain at the peak.
    pub peak_strain: f64,
    /// Driving strain where the stress first fell to 50 % of the peak after it.
    pub strain_at_50_post_peak: Option<f64>,
    /// … and to 20 %.
    pub strain_at_20_post_peak: Option<f64>,
    /// Energy dissipated by damage and slip per unit cell volume (J/m³).
    pub dissipated_energy_density: f64,
    /// Energy dissipated by damping per unit volume (J/m³).
    pub damping_energy_density: f64,
    /// External work per unit volume (J/m³).
    pub external_work_density: f64,
    /// Relative energy balance error at the end.
    pub energy_balance_error: f64,
    /// Largest |lateral stress| (non-driving stress-controlled components)
    /// before the peak, over the peak.
    pub max_lateral_before_peak: f64,
    /// … after the peak, over the peak.
    pub max_lateral_after_peak: f64,
    /// Initial tangent (driving stress over strain in the first 10 % of the
    /// peak), Pa.
    pub initial_modulus: f64,
    /// Steps run.
    pub steps: u64,
    /// Time step (s).
    pub dt: f64,
    /// Why it stopped.
    pub stop: StopReason,
    /// Wall time (s).
    pub seconds: f64,
    /// Broken bonds at the end.
    pub broken_bonds: u64,
    /// Largest kinetic energy before the peak over the external work done up
    /// to the peak: how far from quasi-static the loading is (≪ 1 when
    /// quasi-static).
    #[serde(default)]
    pub kinetic_ratio_before_peak: f64,
    /// Largest kinetic over stored energy during the whole run (the snap at
    /// the peak shows here).
    #[serde(default)]
    pub peak_kinetic_ratio: f64,
    /// Damping work over all dissipation (damage + slip + damping) after
    /// the peak; `None` without a post-peak branch.
    #[serde(default)]
    pub damping_share_after_peak: Option<f64>,
    /// The verdict: the run was quasi-static before the peak
    /// (`kinetic_ratio_before_peak` ≤ [`KINETIC_RATIO_LIMIT`] and
    /// `max_lateral_before_peak` ≤ [`LATERAL_LIMIT`]).
    #[serde(default = "yes")]
    pub quasi_static: bool,
    /// The limits the verdict used.
    #[serde(default)]
    pub quasi_static_limits: QuasiStaticLimits,
    /// Where the response snapped back: after the peak the driving strain
    /// had to turn back (the rate control reversed the drive to follow the
    /// response near equilibrium) — the stress and strain where it first
    /// turned. `None` when the strain never went back.
    #[serde(default)]
    pub snap_back: Option<SnapBack>,
    /// When not quasi-static: the loading rate (steps per unit strain) that
    /// would be, estimated from the measured ratios.
    #[serde(default)]
    pub needed_steps_per_unit_strain: Option<f64>,
    /// Particles without a bond (they take no part in the response).
    #[serde(default)]
    pub unbonded_particles: usize,
    /// What a reader of this run should know (also printed on stderr).
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The state at the driving strains of `[output] at`, in their order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub at: Vec<AtPoint>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The run stopped at `loading.max_steps` before its peak:
    /// `peak_stress` is only the last step's stress, not a strength.
    #[serde(default)]
    pub truncated: bool,
    /// [`run_digest`] of the config and the spheres this run was made of;
    /// a resumed sweep checks it against the member's (absent in summaries
    /// of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_digest: Option<String>,
}

/// A fingerprint (64-bit FNV-1a, hex) of what decides a run's result: its
/// config — without the packing file's path (a sweep folder can move)
/// and the `[executor]` (where it ran) — and its spheres, bit for bit.
pub fn run_digest(cfg: &super::RunConfig, packing: &pericell_core::Packing) -> String {
    digest_with(cfg, packing_digest(packing))
}

/// [`run_digest`] from the spheres' [`packing_digest`].
pub fn digest_with(cfg: &super::RunConfig, packing: u64) -> String {
    let mut c = cfg.clone();
    c.packing.file = None;
    let mut h = Fnv::default();
    h.write(serde_json::to_string(&c).unwrap_or_default().as_bytes());
    h.write(&packing.to_le_bytes());
    format!("{:016x}", h.0)
}

/// The spheres and cell of `packing`, bit for bit, as a 64-bit FNV-1a.
pub fn packing_digest(packing: &pericell_core::Packing) -> u64 {
    let mut h = Fnv::default();
    for x in packing.cell().h().iter() {
        h.write(&x.to_bits().to_le_bytes());
    }
    for (p, r) in packing.positions().iter().zip(packing.radii()) {
        for x in p.iter().chain([r]) {
            h.write(&x.to_bits().to_le_bytes());
        }
    }
    h.0
}

/// 64-bit FNV-1a: stable across platforms and Rust versions, unlike the
/// standard library's hasher.
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

impl RunSummary {
    /// Whether the result can be used as is: quasi-static before the peak,
    /// and not stopped by `loading.max_steps` before it.
    pub fn trusted(&self) -> bool {
        self.quasi_static && !self.truncated
    }
}

fn yes() -> bool {
    true
}

/// The limits of the `quasi_static` verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuasiStaticLimits {
    /// Of `kinetic_ratio_before_peak`.
    pub kinetic_ratio: f64,
    /// Of `max_lateral_before_peak`.
    pub lateral: f64,
}

impl Default for QuasiStaticLimits {
    fn default() -> Self {
        Self {
            kinetic_ratio: KINETIC_RATIO_LIMIT,
            lateral: LATERAL_LIMIT,
        }
    }
}

/// Where a response snapped back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SnapBack {
    /// Driving stress where the strain first turned back (Pa).
    pub stress: f64,
    /// The driving strain there (the largest before the turn).
    pub strain: f64,
    /// The smallest driving strain reached after it.
    pub min_strain: f64,
}

/// Largest kinetic energy before the peak over the external work up to the
/// peak of a quasi-static run. On the bundled cell in tension it is 1e-3 at
/// 1e6 steps per unit strain (peak 2 % above the slow limit), 2e-4 at 1e7
/// (0.3 %), 5e-5 at 2e7 (0.1 %).
pub const KINETIC_RATIO_LIMIT: f64 = 1e-3;

/// Largest error of a stress-controlled component before the peak of a
/// quasi-static run, over the peak.
pub const LATERAL_LIMIT: f64 = 0.01;

/// The state of a run at one requested driving strain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AtPoint {
    /// The driving strain asked for.
    pub drive_strain: f64,
    /// Whether the run got there (it may have stopped before).
    pub reached: bool,
    /// The state there, interpolated linearly between the two steps around
    /// it (`None` when not reached). Names and units as in `series.csv`.
    pub state: Option<SeriesRow>,
}

/// The file of a run's [`RunSummary`].
pub const SUMMARY_FILE: &str = "summary.json";

/// The summary of a finished run in `dir`, if there is one.
pub fn read_summary(dir: &Path) -> Result<Option<RunSummary>, IoError> {
    let f = dir.join(SUMMARY_FILE);
    if !f.is_file() {
        return Ok(None);
    }
    pericell_io::read_json(&f).map(Some)
}

/// The statistics of the driving stress and the lateral error, updated per
/// step.
#[derive(Debug, Clone, Default)]
pub(crate) struct RunStats {
    pub peak: f64,
    pub peak_strain: f64,
    pub at50: Option<f64>,
    pub at20: Option<f64>,
    pub lateral_before: f64,
    pub lateral_after: f64,
    /// `(driving strain, driving stress)` of every recorded row.
    pub curve: Vec<(f64, f64)>,
    /// Largest K before the peak (J).
    pub kinetic_before: f64,
    /// Largest K/U.
    pub kinetic_stored: f64,
    /// Energies when the peak was last raised.
    pub at_peak: Energies,
    /// Whether the run went past the peak.
    pub past_peak: bool,
    /// Largest driving strain so far and the stress there.
    pub strain_max: (f64, f64),
    /// The snap-back, once the strain went back after the peak.
    pub snap_back: Option<SnapBack>,
}

impl RunStats {
    /// Updates with a step's driving strain and stress and its lateral
    /// error; returns whether the peak was raised and whether the run is
    /// past the peak (below 98 % of it).
    pub fn update(&mut self, strain: f64, stress: f64, lateral: f64) -> (bool, bool) {
        let raised = stress > self.peak;
        if raised {
            self.peak = stress;
            self.peak_strain = strain;
        }
        let post_peak = stress < 0.98 * self.peak && self.peak > 0.0;
        self.track_snap_back(strain, stress, post_peak);
        if !post_peak {
            self.lateral_before = self.lateral_before.max(lateral);
        } else {
            self.lateral_after = self.lateral_after.max(lateral);
            if self.at50.is_none() && stress <= 0.5 * self.peak {
                self.at50 = Some(strain);
            }
            if self.at20.is_none() && stress <= 0.2 * self.peak {
                self.at20 = Some(strain);
            }
        }
        (raised, post_peak)
    }

    /// A turn of the driving strain after the peak by more than 1 % of the
    /// peak strain is a snap-back.
    fn track_snap_back(&mut self, strain: f64, stress: f64, post_peak: bool) {
        if strain > self.strain_max.0 {
            self.strain_max = (strain, stress);
        }
        if let Some(sb) = &mut self.snap_back {
            sb.min_strain = sb.min_strain.min(strain);
        } else if post_peak && strain < self.strain_max.0 - 0.01 * self.peak_strain.abs() {
            self.snap_back = Some(SnapBack {
                stress: self.strain_max.1,
                strain: self.strain_max.0,
                min_strain: strain,
            });
        }
    }

    /// Updates the energy ratios with a step's energies.
    pub fn energies(&mut self, e: &Energies, raised: bool, post_peak: bool) {
        if raised {
            self.at_peak = *e;
        }
        self.past_peak |= post_peak;
        if !post_peak {
            self.kinetic_before = self.kinetic_before.max(e.kinetic);
        }
        if e.stored > 0.0 {
            self.kinetic_stored = self.kinetic_stored.max(e.kinetic / e.stored);
        }
    }

    /// Damping work over all dissipation after the peak.
    pub fn damping_share(&self, end: &Energies) -> Option<f64> {
        let p = &self.at_peak;
        let damping = end.damping - p.damping;
        let all = damping + (end.damage - p.damage) + (end.plastic - p.plastic);
        (self.past_peak && all > 0.0).then(|| damping / all)
    }

    /// The largest kinetic energy before the peak over the external work
    /// up to the peak (0 without work).
    pub fn kinetic_ratio(&self) -> f64 {
        let w = self.at_peak.external_work;
        if w > 0.0 {
            self.kinetic_before / w
        } else {
            0.0
        }
    }

    /// Whether the run was quasi-static before the peak, and else a rate
    /// that would be: the measured excess squared (K falls faster than the
    /// rate, but not always as its square), to the next power of ten.
    pub fn verdict(&self, steps_per_unit_strain: f64) -> (bool, Option<f64>) {
        let lateral = self.relative(self.lateral_before);
        let factor = (self.kinetic_ratio() / KINETIC_RATIO_LIMIT).max(lateral / LATERAL_LIMIT);
        if factor <= 1.0 {
            return (true, None);
        }
        let needed = steps_per_unit_strain * factor * factor;
        (false, Some(10f64.powf(needed.log10().ceil())))
    }

    /// Secant modulus at the first recorded point above 10 % of the peak.
    pub fn initial_modulus(&self) -> f64 {
        self.curve
            .iter()
            .find(|(e, s)| *s >= 0.1 * self.peak && *e > 0.0)
            .map_or(0.0, |(e, s)| s / e)
    }

    /// `v / peak`, or 0 before any peak.
    pub fn relative(&self, v: f64) -> f64 {
        if self.peak > 0.0 {
            v / self.peak
        } else {
            0.0
        }
    }
}
