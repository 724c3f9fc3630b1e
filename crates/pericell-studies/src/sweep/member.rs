//! The one result type of a sweep member, and what studies read from it.

use super::MemberStatus;
use crate::error::RunError;
use crate::experiment::{RunConfig, RunSummary, StopReason};
use pericell_io::{read_series, SeriesRow};
use std::path::PathBuf;

/// The outcome of one member.
#[derive(Debug)]
pub struct MemberResult {
    /// Folder name.
    pub name: String,
    /// Its folder (`DIR/<name>`).
    pub dir: PathBuf,
    /// The config it ran (with the shared packing file substituted).
    pub config: RunConfig,
    /// Done, resumed or failed.
    pub status: MemberStatus,
    /// The summary, or why the run failed.
    pub outcome: Result<RunSummary, RunError>,
}

impl MemberResult {
    /// The summary of a member that ran.
    pub fn summary(&self) -> Option<&RunSummary> {
        self.outcome.as_ref().ok()
    }

    /// Why a study leaves this member out of a measure that needs the
    /// stress to fall to `drop` × peak after the peak: it failed, or it
    /// stopped at `final_strain` or `max_steps` first. `None` when it got
    /// there.
    pub fn short_of(&self, drop: f64) -> Option<String> {
        let l = &self.config.loading;
        match &self.outcome {
            Err(e) => Some(format!("failed: {e}")),
            Ok(s) => match s.stop {
                StopReason::PostPeak => None,
                StopReason::FinalStrain => Some(format!(
                    "reached final_strain = {} before the stress fell to {drop} of the peak; \
                     raise loading.final_strain",
                    l.final_strain
                )),
                StopReason::MaxSteps => Some(format!(
                    "reached max_steps = {} before the stress fell to {drop} of the peak; raise \
                     loading.max_steps",
                    l.max_steps
                )),
            },
        }
    }

    /// The rows of its `series.csv`.
    pub fn series(&self) -> Result<Vec<SeriesRow>, RunError> {
        Ok(read_series(self.dir.join("series.csv"))?)
    }

    /// Its driving stress (MPa) against the driving strain.
    pub fn drive_curve(&self) -> Result<Vec<(f64, f64)>, RunError> {
        Ok(drive_curve(&self.series()?))
    }
}

/// Driving stress (MPa) against driving strain of recorded rows.
pub fn drive_curve(rows: &[SeriesRow]) -> Vec<(f64, f64)> {
    rows.iter()
        .map(|r| (r.drive_strain, r.drive_stress / 1e6))
        .collect()
}

/// The row with the largest driving stress.
pub fn peak_row(rows: &[SeriesRow]) -> Option<&SeriesRow> {
    rows.iter()
        .max_by(|a, b| a.drive_stress.total_cmp(&b.drive_stress))
}
