//! The orientation study (paper §4.2, Figs. 5 and 8c): the same loading path
//! on the same cell rotated rigidly by a range of angles, to find the
//! orientation whose localized crack is least hindered by the periodic
//! boundaries — the most brittle one, whose response is taken as the real one.
//!
//! **The measure.** Every member runs the base config's path and stops by the
//! same rule: after the peak, as soon as the driving stress falls to `drop` ×
//! peak (`drop` is the base config's `loading.stop_fraction`, 0.2 if that is
//! 0). The most brittle orientation is the one with the least energy
//! dissipated by damage and slip per unit volume up to that point
//! (`dissipated_energy_density` of its summary): a single crack along a cell
//! face or diagonal costs the least energy, while a crack that the periodic
//! images force to zig-zag or branch costs more. The peak strength is reported
//! alongside (it should barely depend on the angle). A member that never
//! reaches the drop (it stopped at `final_strain` or `max_steps`) or failed is
//! reported and excluded from the choice; ties go to the first angle.
//!
//! Outputs in the study folder, besides the sweep's (`sweep.json`,
//! `packing.txt`, one folder per angle with the run's files, VTK included):
//! `orientation.csv`, `orientation.json` ([`OrientationReport`]),
//! `curves.png`/`.svg` (all stress–strain curves), `measure.png` (dissipated
//! energy and peak stress against the angle) and `cracks-theta-<angle>.png`
//! (bonds with damage ≥ 0.5 at the end, projected on the x–y plane).

use super::{angle_member, drop_of, fmt_opt, spread, Study};
use crate::error::{invalid, RunError};
use crate::experiment::{Preset, RunConfig, RunSummary};
use crate::sweep::{MemberResult, SweepMember};
use pericell_io::{
    read_table, BondPoint, Figure, LinePlot, Panel, Series, SeriesStyle, TableWriter,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `orientation.json`.
pub const ORIENTATION_VERSION: u32 = 2;

/// Damage from which a bond counts as broken in the crack views.
pub const CRACK_DAMAGE: f64 = 0.5;

/// The measure's description written into `orientation.json`.
pub const MEASURE: &str = "least dissipated energy density (damage + slip, J/m^3) up to the \
                           post-peak drop of the driving stress to `drop` x peak";

/// Options of the orientation study.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationOptions {
    /// Rotation angles (degrees), in the order to report them. Default 0°,
    /// 7.5°, …, 90°.
    pub angles: Vec<f64>,
    /// Rotation axis (need not be unit length). Default z.
    pub axis: [f64; 3],
    /// Post-peak drop that ends every member, as a fraction of its peak;
    /// `None`: the base config's `stop_fraction`, or 0.2 if that is 0.
    pub drop: Option<f64>,
    /// Angles to draw crack views for; each is replaced by the nearest
    /// studied angle. Default 0°, 30°, 45°.
    pub crack_views: Vec<f64>,
}

impl Default for OrientationOptions {
    fn default() -> Self {
        Self {
            angles: angle_range(0.0, 7.5, 90.0).expect("valid range"),
            axis: [0.0, 0.0, 1.0],
            drop: None,
            crack_views: vec![0.0, 30.0, 45.0],
        }
    }
}

/// `start, start + step, …` up to `max` (included when reached up to
/// rounding).
pub fn angle_range(start: f64, step: f64, max: f64) -> Result<Vec<f64>, RunError> {
    if !(start.is_finite() && step.is_finite() && max.is_finite() && step > 0.0 && max >= start) {
        return Err(invalid(format!(
            "angle range from {start}° by {step}° to {max}°: the step must be positive and the \
             maximum at least the start"
        )));
    }
    let n = ((max - start) / step + 1e-9).floor();
    if n > 10_000.0 {
        return Err(invalid(format!(
            "{n:.0} angles from {start}° by {step}° to {max}° are too many (at most 10,000); \
             use a larger step"
        )));
    }
    Ok((0..=n as usize).map(|k| start + k as f64 * step).collect())
}

/// One angle of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleResult {
    /// Rotation angle (degrees).
    pub angle: f64,
    /// Sweep member (folder) name.
    pub member: String,
    /// Its run summary (`None` when it failed).
    pub summary: Option<RunSummary>,
    /// Whether it takes part in the choice (it reached the drop).
    pub included: bool,
    /// Why it is excluded.
    pub excluded_reason: Option<String>,
}

/// The chosen (most brittle) orientation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenOrientation {
    /// Angle (degrees).
    pub angle: f64,
    /// Its dissipated energy density (J/m³).
    pub dissipated_energy_density: f64,
    /// Its peak stress (Pa).
    pub peak_stress: f64,
}

/// `orientation.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrientationReport {
    /// Layout version ([`ORIENTATION_VERSION`]).
    pub version: u32,
    /// Path preset of the base config.
    pub preset: Preset,
    /// Rotation axis.
    pub rotation_axis: [f64; 3],
    /// The measure, in words.
    pub measure: String,
    /// The post-peak drop that ends every member (fraction of the peak).
    pub drop: f64,
    /// The most brittle orientation; `None` when no member reached the drop.
    pub chosen: Option<ChosenOrientation>,
    /// Angles excluded from the choice.
    pub excluded: Vec<f64>,
    /// Largest minus smallest peak stress over the included angles, over
    /// their mean.
    pub peak_stress_spread: Option<f64>,
    /// Per angle, in the order given.
    pub results: Vec<AngleResult>,
}

/// The study: a base config and its options, checked.
#[derive(Debug, Clone)]
pub struct OrientationStudy {
    base: RunConfig,
    options: OrientationOptions,
    drop: f64,
}

impl OrientationStudy {
    /// The study of `base` with `options`; refuses unusable options.
    pub fn new(base: RunConfig, options: OrientationOptions) -> Result<Self, RunError> {
        if base.loading.preset == Preset::Hydrostatic {
            return Err(invalid(
                "a hydrostatic path does not change with the cell orientation and has no \
                 post-peak drop; use tension, compression or shear",
            ));
        }
        if options.angles.is_empty() {
            return Err(invalid("no angles given"));
        }
        if let Some(a) = options.angles.iter().find(|a| !a.is_finite()) {
            return Err(invalid(format!("angle {a} is not a number")));
        }
        let norm = options.axis.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(invalid(format!(
                "rotation axis {:?} must be a non-zero vector",
                options.axis
            )));
        }
        let drop = drop_of(options.drop, base.loading.stop_fraction)?;
        Ok(Self {
            base,
            options,
            drop,
        })
    }
}

impl Study for OrientationStudy {
    type Report = OrientationReport;

    fn name(&self) -> &'static str {
        "orientation"
    }

    fn executor(&self) -> Option<&crate::experiment::ExecutorConfig> {
        Some(&self.base.executor)
    }

    fn members(&self) -> Result<Vec<SweepMember>, RunError> {
        Ok(self
            .options
            .angles
            .iter()
            .map(|&angle| {
                let mut config = self.base.clone();
                config.loading.orientation = angle;
                config.loading.rotation_axis = self.options.axis;
                config.loading.stop_fraction = self.drop;
                config.output.vtk = true;
                SweepMember {
                    name: angle_member(angle),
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
    ) -> Result<OrientationReport, RunError> {
        let results: Vec<AngleResult> = self
            .options
            .angles
            .iter()
            .zip(members)
            .map(|(&angle, m)| {
                let reason = m.short_of(self.drop);
                AngleResult {
                    angle,
                    member: m.name.clone(),
                    summary: m.summary().cloned(),
                    included: reason.is_none(),
                    excluded_reason: reason,
                }
            })
            .collect();
        let included = || {
            results
                .iter()
                .filter(|r| r.included)
                .filter_map(|r| Some((r.angle, r.summary.as_ref()?)))
        };
        // The least dissipated energy among the included; the first wins ties.
        let mut chosen: Option<ChosenOrientation> = None;
        for (angle, s) in included() {
            let d = s.dissipated_energy_density;
            if chosen
                .as_ref()
                .is_none_or(|c| d < c.dissipated_energy_density)
            {
                chosen = Some(ChosenOrientation {
                    angle,
                    dissipated_energy_density: d,
                    peak_stress: s.peak_stress,
                });
            }
        }
        let peaks: Vec<f64> = included().map(|(_, s)| s.peak_stress).collect();
        Ok(OrientationReport {
            version: ORIENTATION_VERSION,
            preset: self.base.loading.preset,
            rotation_axis: self.options.axis,
            measure: MEASURE.to_string(),
            drop: self.drop,
            chosen,
            excluded: results
                .iter()
                .filter(|r| !r.included)
                .map(|r| r.angle)
                .collect(),
            peak_stress_spread: spread(&peaks),
            results,
        })
    }

    fn outputs(
        &self,
        report: &OrientationReport,
        members: &[MemberResult],
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let mut files = vec![write_table(report, dir)?];
        files.extend(curves_figure(report, members, dir)?);
        files.push(measure_figure(report, dir)?);
        files.extend(self.crack_views(members, dir)?);
        Ok(files)
    }

    fn lines(&self, r: &OrientationReport) -> Vec<String> {
        let mut out = vec![
            format!(
                "{}, axis {:?}, every member stopped at {} of its peak after it",
                r.preset.name(),
                r.rotation_axis,
                r.drop
            ),
            format!(
                "{:>8}  {:>10}  {:>11}  {:>16}  {:>8}  note",
                "θ (°)", "peak (MPa)", "peak strain", "dissipated (J/m³)", "steps"
            ),
        ];
        for a in &r.results {
            let s = a.summary.as_ref();
            let note = if r.chosen.as_ref().is_some_and(|c| c.angle == a.angle) {
                "◀ most brittle".to_string()
            } else {
                a.excluded_reason
                    .as_ref()
                    .map_or(String::new(), |e| format!("excluded: {e}"))
            };
            out.push(format!(
                "{:>8}  {:>10}  {:>11}  {:>16}  {:>8}  {note}",
                a.angle,
                s.map_or("—".into(), |s| format!("{:.4}", s.peak_stress / 1e6)),
                s.map_or("—".into(), |s| format!("{:.4e}", s.peak_strain)),
                s.map_or("—".into(), |s| format!(
                    "{:.5e}",
                    s.dissipated_energy_density
                )),
                s.map_or("—".into(), |s| s.steps.to_string()),
            ));
        }
        out.push(match &r.chosen {
            Some(c) => format!(
                "most brittle    θ = {}° (least dissipated energy {:.5e} J/m³, peak {:.4} MPa)",
                c.angle,
                c.dissipated_energy_density,
                c.peak_stress / 1e6
            ),
            None => {
                "most brittle    none: no angle reached the post-peak drop (see the notes)".into()
            }
        });
        if let Some(s) = r.peak_stress_spread {
            out.push(format!(
                "peak spread     {:.2} % of the mean peak",
                100.0 * s
            ));
        }
        out
    }
}

impl OrientationStudy {
    /// Crack views of the angles nearest to `crack_views`.
    fn crack_views(&self, members: &[MemberResult], dir: &Path) -> Result<Vec<PathBuf>, RunError> {
        let angles = &self.options.angles;
        let mut views: Vec<usize> = Vec::new();
        for &v in &self.options.crack_views {
            let nearest = (0..angles.len())
                .min_by(|&a, &b| (angles[a] - v).abs().total_cmp(&(angles[b] - v).abs()))
                .expect("at least one angle");
            if !views.contains(&nearest) {
                views.push(nearest);
            }
        }
        let mut files = Vec::new();
        for i in views {
            let m = &members[i];
            let bonds = m.dir.join("end-bonds.csv");
            if m.outcome.is_err() || !bonds.is_file() {
                continue;
            }
            let f = dir.join(format!("cracks-{}.png", angle_member(angles[i])));
            crack_view(&bonds, angles[i], &f)?;
            files.push(f);
        }
        Ok(files)
    }
}

fn write_table(report: &OrientationReport, dir: &Path) -> Result<PathBuf, RunError> {
    let path = dir.join("orientation.csv");
    let mut t = TableWriter::create(
        &path,
        &[
            "angle_deg",
            "peak_stress_Pa",
            "peak_strain",
            "strain_at_50_post_peak",
            "strain_at_20_post_peak",
            "dissipated_energy_density_J_per_m3",
            "energy_balance_error",
            "steps",
            "stop",
            "included",
        ],
    )?;
    for r in &report.results {
        let s = r.summary.as_ref();
        t.write_record(&[
            format!("{}", r.angle),
            fmt_opt(s.map(|s| s.peak_stress)),
            fmt_opt(s.map(|s| s.peak_strain)),
            fmt_opt(s.and_then(|s| s.strain_at_50_post_peak)),
            fmt_opt(s.and_then(|s| s.strain_at_20_post_peak)),
            fmt_opt(s.map(|s| s.dissipated_energy_density)),
            fmt_opt(s.map(|s| s.energy_balance_error)),
            s.map_or(String::new(), |s| s.steps.to_string()),
            s.map_or("failed", |s| s.stop.name()).to_string(),
            r.included.to_string(),
        ])?;
    }
    Ok(path)
}

fn curves_figure(
    report: &OrientationReport,
    members: &[MemberResult],
    dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    let mut curves = LinePlot::new(
        format!(
            "{}: stress–strain curves by cell orientation",
            report.preset.name()
        ),
        "driving strain",
        "driving stress (MPa)",
    );
    for (r, m) in report.results.iter().zip(members) {
        if m.outcome.is_ok() {
            curves
                .series
                .push(Series::line(format!("θ = {}°", r.angle), m.drive_curve()?));
        }
    }
    let mut files = Vec::new();
    for ext in ["png", "svg"] {
        let f = dir.join(format!("curves.{ext}"));
        curves.save(&f)?;
        files.push(f);
    }
    Ok(files)
}

/// `measure.png`: dissipated energy and peak stress against the angle.
fn measure_figure(report: &OrientationReport, dir: &Path) -> Result<PathBuf, RunError> {
    let included = report
        .results
        .iter()
        .filter(|r| r.included)
        .filter_map(|r| Some((r.angle, r.summary.as_ref()?)));
    let mut energy = LinePlot::new(
        "dissipated energy up to the post-peak drop",
        "orientation θ (°)",
        "damage + slip (kJ/m³)",
    )
    .with_series(Series::new(
        "reached the drop",
        included
            .map(|(a, s)| (a, s.dissipated_energy_density / 1e3))
            .collect(),
        SeriesStyle::LineAndPoints,
    ));
    if let Some(c) = &report.chosen {
        energy.series.push(Series::points(
            "most brittle",
            vec![(c.angle, c.dissipated_energy_density / 1e3)],
        ));
    }
    let peak = LinePlot::new("peak strength", "orientation θ (°)", "peak stress (MPa)")
        .with_series(Series::new(
            "",
            report
                .results
                .iter()
                .filter_map(|r| r.summary.as_ref().map(|s| (r.angle, s.peak_stress / 1e6)))
                .collect(),
            SeriesStyle::LineAndPoints,
        ));
    let f = dir.join("measure.png");
    Figure::grid(1, 2, vec![Panel::from(energy), Panel::from(peak)]).save(&f)?;
    Ok(f)
}

/// Draw the bonds of `bonds_csv` (`x, y, z, damage`) with damage ≥
/// [`CRACK_DAMAGE`] as points projected on the x–y plane, framed by all bonds.
pub fn crack_view(bonds_csv: &Path, angle: f64, out: &Path) -> Result<(), RunError> {
    let pts: Vec<BondPoint> = read_table(bonds_csv)?;
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        (lo.is_finite() && hi > lo).then_some((lo * 1e3, hi * 1e3))
    };
    let broken: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.damage >= CRACK_DAMAGE)
        .map(|p| (p.x * 1e3, p.y * 1e3))
        .collect();
    let mut plot = LinePlot::new(format!("broken bonds, θ = {angle}°"), "x (mm)", "y (mm)")
        .with_series(Series::points(
            format!("damage ≥ {CRACK_DAMAGE} ({} bonds)", broken.len()),
            broken,
        ));
    plot.x_range = range(&mut pts.iter().map(|p| p.x));
    plot.y_range = range(&mut pts.iter().map(|p| p.y));
    plot.equal_aspect = true;
    plot.save(out)?;
    Ok(())
}

#[cfg(feature = "cli")]
pub use args::OrientationArgs;

#[cfg(feature = "cli")]
mod args {
    use super::*;
    use crate::studies::{CommonArgs, StudyArgs};

    /// `pericell study orientation`.
    #[derive(Debug, clap::Args)]
    pub struct OrientationArgs {
        /// Base config (TOML); its path, cell and model are used at every angle.
        config: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
        /// Explicit angles in degrees (e.g. 0,15,30); overrides --step/--max.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        angles: Option<Vec<f64>>,
        /// Angle step of the range 0..=max (degrees).
        #[arg(long, default_value_t = 7.5)]
        step: f64,
        /// Largest angle of the range (degrees).
        #[arg(long, default_value_t = 90.0)]
        max: f64,
        /// Rotation axis, three components.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "0,0,1",
            allow_hyphen_values = true
        )]
        axis: Vec<f64>,
    }

    impl StudyArgs for OrientationArgs {
        type Study = OrientationStudy;
        fn common(&self) -> &CommonArgs {
            &self.common
        }
        fn study(self) -> Result<OrientationStudy, RunError> {
            let base = self.common.config(&self.config)?;
            let [x, y, z] = self.axis[..] else {
                return Err(invalid(format!(
                    "--axis takes three components (e.g. 0,0,1), got {}",
                    self.axis.len()
                )));
            };
            let angles = match self.angles {
                Some(a) => a,
                None => angle_range(0.0, self.step, self.max)?,
            };
            let options = OrientationOptions {
                angles,
                axis: [x, y, z],
                ..OrientationOptions::default()
            };
            OrientationStudy::new(base, options)
        }
    }
}
