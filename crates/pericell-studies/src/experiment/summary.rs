//! What a run reports: [`RunSummary`] (`summary.json`) and the running
//! statistics it is built from ([`RunStats`]).

use super::config::Preset;
use pericell_io::IoError;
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
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// The summary of a finished run in `dir`, if there is one.
pub fn read_summary(dir: &Path) -> Result<Option<RunSummary>, IoError> {
    let f = dir.join("summary.json");
    if !f.is_file() {
        return Ok(None);
    }
    crate::sweep::read_json(&f).map(Some)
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
