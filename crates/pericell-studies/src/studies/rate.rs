//! The loading-rate study (paper Fig. 8a, 8b): the base config's path at
//! several loading rates (steps per unit driving strain), to show where the
//! response stops depending on the rate — the quasi-static limit.
//!
//! Members `rate-<rate>` differ only in `loading.steps_per_unit_strain`.
//! Per member: the peak and its strain, the strains at 50 % and 20 % after
//! the peak, the dissipated and damping energy densities, the damping
//! share after the peak and the lateral stress errors; against the slowest
//! rate, the relative differences of the peak, of the dissipated energy
//! (the softening energy G_F and what calibration reads) and of the strain
//! at 20 % post-peak.
//!
//! Outputs besides the sweep's: `rate.csv`, `rate.json` ([`RateReport`]),
//! `fig8b.png` (the driving stress–strain curve of every rate) and
//! `fig8a.png` (the stresses of the member at the base config's rate, or of
//! the slowest: the axial stress and the stress-controlled lateral ones).

use super::{fmt_opt, Study};
use crate::error::{invalid, RunError};
use crate::experiment::{RunConfig, RunSummary};
use crate::sweep::{MemberResult, SweepMember};
use pericell_io::{LinePlot, Series, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateResult {
    /// Steps per unit driving strain.
    pub steps_per_unit_strain: f64,
    /// Sweep member (folder) name.
    pub member: String,
    /// Peak over the slowest rate's peak, minus 1.
    pub peak_vs_slowest: Option<f64>,
    /// Dissipated energy density over the slowest rate's, minus 1.
    pub dissipated_vs_slowest: Option<f64>,
    /// Strain at 20 % post-peak over the slowest rate's, minus 1.
    pub strain_at_20_vs_slowest: Option<f64>,
    /// Its run summary (`None` when it failed).
    pub summary: Option<RunSummary>,
}

/// `rate.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateReport {
    /// The slowest rate (the reference).
    pub slowest: f64,
    /// The member drawn in `fig8a.png`.
    pub stresses_member: String,
    /// Per rate, in the order given.
    pub results: Vec<RateResult>,
}

/// The study: a base config and the rates.
#[derive(Debug, Clone)]
pub struct RateStudy {
    base: RunConfig,
    rates: Vec<f64>,
}

impl RateStudy {
    /// The study of `base` at `rates` (steps per unit strain, each ≥ 1000).
    pub fn new(base: RunConfig, rates: Vec<f64>) -> Result<Self, RunError> {
        if rates.is_empty() {
            return Err(invalid("no loading rates given"));
        }
        if let Some(r) = rates.iter().find(|r| !(r.is_finite() && **r >= 1e3)) {
            return Err(invalid(format!(
                "loading rate {r} steps per unit strain: give at least 1000"
            )));
        }
        Ok(Self { base, rates })
    }

    fn member_name(rate: f64) -> String {
        format!("rate-{rate:e}")
    }

    /// Index of the member drawn with its lateral stresses.
    fn stresses_index(&self) -> usize {
        let base = self.base.loading.steps_per_unit_strain;
        self.rates
            .iter()
            .position(|r| *r == base)
            .unwrap_or(self.rates.len() - 1)
    }
}

impl Study for RateStudy {
    type Report = RateReport;

    fn name(&self) -> &'static str {
        "rate"
    }

    fn reads_series(&self) -> bool {
        true
    }

    fn members(&self) -> Result<Vec<SweepMember>, RunError> {
        Ok(self
            .rates
            .iter()
            .map(|&rate| {
                let mut config = self.base.clone();
                config.loading.steps_per_unit_strain = rate;
                SweepMember {
                    name: Self::member_name(rate),
                    config,
                }
            })
            .collect())
    }

    fn analyse(
        &self,
        members: &[MemberResult],
        _dir: &Path,
        _progress: &mut dyn FnMut(&str),
    ) -> Result<RateReport, RunError> {
        let slowest = self.rates.iter().cloned().fold(f64::MIN, f64::max);
        let reference = self
            .rates
            .iter()
            .position(|r| *r == slowest)
            .and_then(|i| members[i].summary());
        let rel = |a: f64, b: f64| (b != 0.0).then(|| a / b - 1.0);
        let results = self
            .rates
            .iter()
            .zip(members)
            .map(|(&rate, m)| {
                let s = m.summary();
                let vs_opt = |f: fn(&RunSummary) -> Option<f64>| {
                    s.zip(reference).and_then(|(s, r)| rel(f(s)?, f(r)?))
                };

                RateResult {
                    steps_per_unit_strain: rate,
                    member: m.name.clone(),
                    peak_vs_slowest: vs_opt(|s| Some(s.peak_stress)),
                    dissipated_vs_slowest: vs_opt(|s| Some(s.dissipated_energy_density)),
                    strain_at_20_vs_slowest: vs_opt(|s| s.strain_at_20_post_peak),
                    summary: s.cloned(),
                }
            })
            .collect();
        Ok(RateReport {
            slowest,
            stresses_member: members[self.stresses_index()].name.clone(),
            results,
        })
    }

    fn outputs(
        &self,
        report: &RateReport,
        members: &[MemberResult],
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let table = dir.join("rate.csv");
        let mut t = TableWriter::create(
            &table,
            &[
                "steps_per_unit_strain",
                "peak_stress_Pa",
                "peak_strain",
                "strain_at_20_post_peak",
                "dissipated_energy_density_J_per_m3",
                "damping_energy_density_J_per_m3",
                "damping_share_after_peak",
                "max_lateral_after_peak",
                "peak_vs_slowest",
                "dissipated_vs_slowest",
                "strain_at_20_vs_slowest",
            ],
        )?;
        for r in &report.results {
            let s = r.summary.as_ref();
            t.write_record(&[
                format!("{:e}", r.steps_per_unit_strain),
                fmt_opt(s.map(|s| s.peak_stress)),
                fmt_opt(s.map(|s| s.peak_strain)),
                fmt_opt(s.and_then(|s| s.strain_at_20_post_peak)),
                fmt_opt(s.map(|s| s.dissipated_energy_density)),
                fmt_opt(s.map(|s| s.damping_energy_density)),
                fmt_opt(s.and_then(|s| s.damping_share_after_peak)),
                fmt_opt(s.map(|s| s.max_lateral_after_peak)),
                fmt_opt(r.peak_vs_slowest),
                fmt_opt(r.dissipated_vs_slowest),
                fmt_opt(r.strain_at_20_vs_slowest),
            ])?;
        }
        let mut curves = LinePlot::new(
            format!(
                "{} at several loading rates",
                self.base.loading.preset.name()
            ),
            "driving strain",
            "driving stress (MPa)",
        );
        for (r, m) in report.results.iter().zip(members) {
            if m.outcome.is_ok() {
                let label = format!("{:e} steps/unit strain", r.steps_per_unit_strain);
                curves.series.push(Series::line(label, m.drive_curve()?));
            }
        }
        let f8b = dir.join("fig8b.png");
        curves.save(&f8b)?;
        let mut files = vec![table, f8b];
        let m = &members[self.stresses_index()];
        if m.outcome.is_ok() {
            let f8a = dir.join("fig8a.png");
            stresses_plot(m)?.save(&f8a)?;
            files.push(f8a);
        }
        Ok(files)
    }

    fn lines(&self, report: &RateReport) -> Vec<String> {
        let mut out = vec![format!(
            "{:>12}  {:>10}  {:>11}  {:>16}  {:>8}  {:>10}  {:>10}  {:>10}",
            "steps/strain",
            "peak (MPa)",
            "peak strain",
            "dissipated (J/m³)",
            "damping",
            "Δpeak",
            "Δdiss.",
            "Δε(20 %)"
        )];
        let pct = |v: Option<f64>| v.map_or("—".into(), |v| format!("{:+.2} %", 100.0 * v));
        for r in &report.results {
            let s = r.summary.as_ref();
            out.push(format!(
                "{:>12e}  {:>10}  {:>11}  {:>16}  {:>8}  {:>10}  {:>10}  {:>10}",
                r.steps_per_unit_strain,
                s.map_or("—".into(), |s| format!("{:.4}", s.peak_stress / 1e6)),
                s.map_or("—".into(), |s| format!("{:.4e}", s.peak_strain)),
                s.map_or("—".into(), |s| format!(
                    "{:.5e}",
                    s.dissipated_energy_density
                )),
                s.and_then(|s| s.damping_share_after_peak)
                    .map_or("—".into(), |d| format!("{:.1} %", 100.0 * d)),
                pct(r.peak_vs_slowest),
                pct(r.dissipated_vs_slowest),
                pct(r.strain_at_20_vs_slowest),
            ));
        }
        out.push(format!(
            "differences against the slowest rate, {:e}",
            report.slowest
        ));
        out
    }
}

/// The axial and lateral normal stresses of a member against its driving
/// strain (Fig. 8a).
fn stresses_plot(m: &MemberResult) -> Result<LinePlot, RunError> {
    let rows = m.series()?;
    let mut plot = LinePlot::new(
        format!(
            "stresses of the run at {:e} steps/unit strain",
            m.config.loading.steps_per_unit_strain
        ),
        "driving strain",
        "stress (MPa)",
    );
    for (k, name) in ["σ_xx (axial)", "σ_yy", "σ_zz"].iter().enumerate() {
        let pts = rows
            .iter()
            .map(|r| (r.drive_strain, r.stress[k] / 1e6))
            .collect();
        plot.series.push(Series::line(*name, pts));
    }
    Ok(plot)
}

#[cfg(feature = "cli")]
pub use args::RateArgs;

#[cfg(feature = "cli")]
mod args {
    use super::*;
    use crate::studies::{CommonArgs, StudyArgs};

    /// `pericell study rate`.
    #[derive(Debug, clap::Args)]
    pub struct RateArgs {
        /// Base config (TOML); every member runs its path at one rate.
        config: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
        /// Loading rates, steps per unit driving strain.
        #[arg(long, value_delimiter = ',', default_value = "2e6,1e7,2e7,1e8")]
        rates: Vec<f64>,
    }

    impl StudyArgs for RateArgs {
        type Study = RateStudy;
        fn common(&self) -> &CommonArgs {
            &self.common
        }
        fn config_file(&self) -> Option<&Path> {
            Some(&self.config)
        }
        fn study(self) -> Result<RateStudy, RunError> {
            RateStudy::new(self.common.config(&self.config)?, self.rates)
        }
    }
}
