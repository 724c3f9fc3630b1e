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

use crate::config::{Preset, RunConfig};
use crate::run::{RunError, StopReason};
use crate::sweep::{run_sweep, SweepMember, SweepOptions, SweepProgress};
use pericell_io::{write_json, Figure, IoError, LinePlot, Panel, Series, SeriesStyle, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `orientation.json`.
pub const ORIENTATION_VERSION: u32 = 1;

/// Damage from which a bond counts as broken in the crack views.
pub const CRACK_DAMAGE: f64 = 0.5;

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
    /// How the sweep runs its members.
    pub sweep: SweepOptions,
}

impl Default for OrientationOptions {
    fn default() -> Self {
        Self {
            angles: angle_range(0.0, 7.5, 90.0).expect("valid range"),
            axis: [0.0, 0.0, 1.0],
            drop: None,
            crack_views: vec![0.0, 30.0, 45.0],
            sweep: SweepOptions::default(),
        }
    }
}

/// A member's driving stress (MPa) against driving strain, from its `series.csv`.
pub fn drive_curve(member_dir: &Path) -> Result<Vec<(f64, f64)>, RunError> {
    let cols = read_csv_columns(
        &member_dir.join("series.csv"),
        &["drive_strain", "drive_stress"],
    )?;
    Ok(cols[0]
        .iter()
        .zip(&cols[1])
        .map(|(e, s)| (*e, s / 1e6))
        .collect())
}

/// `start, start + step, …` up to `max` (included when reached up to
/// rounding).
pub fn angle_range(start: f64, step: f64, max: f64) -> Result<Vec<f64>, RunError> {
    if !(start.is_finite() && step.is_finite() && max.is_finite() && step > 0.0 && max >= start) {
        return Err(RunError::InvalidStudy {
            reason: format!(
                "angle range from {start}° by {step}° to {max}°: the step must be positive and \
                 the maximum at least the start"
            ),
        });
    }
    let n = ((max - start) / step + 1e-9).floor() as usize;
    if n > 10_000 {
        return Err(RunError::InvalidStudy {
            reason: format!("{} angles is too many; use a larger step", n + 1),
        });
    }
    Ok((0..=n).map(|k| start + k as f64 * step).collect())
}

/// The sweep member name of an angle: `theta-<angle>` (e.g. `theta-7.5`).
pub fn member_name(angle: f64) -> String {
    let a = if angle == 0.0 { 0.0 } else { angle };
    format!("theta-{a}")
}

/// One angle of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleResult {
    /// Rotation angle (degrees).
    pub angle: f64,
    /// Sweep member (folder) name.
    pub member: String,
    /// Peak driving stress (Pa).
    pub peak_stress: Option<f64>,
    /// Driving strain at the peak.
    pub peak_strain: Option<f64>,
    /// Driving strain where the stress first fell to 50 % of the peak.
    pub strain_at_50_post_peak: Option<f64>,
    /// … and to 20 %.
    pub strain_at_20_post_peak: Option<f64>,
    /// The measure: damage + slip energy per unit volume up to the stop (J/m³).
    pub dissipated_energy_density: Option<f64>,
    /// Relative energy balance error at the end.
    pub energy_balance_error: Option<f64>,
    /// Initial secant modulus (Pa).
    pub initial_modulus: Option<f64>,
    /// Steps run.
    pub steps: Option<u64>,
    /// Why the member stopped.
    pub stop: Option<StopReason>,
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
    /// Files written by the study itself (not the members').
    pub files: Vec<PathBuf>,
}

/// The measure's description written into `orientation.json`.
pub const MEASURE: &str = "least dissipated energy density (damage + slip, J/m^3) up to the \
                           post-peak drop of the driving stress to `drop` x peak";

fn invalid(reason: impl Into<String>) -> RunError {
    RunError::InvalidStudy {
        reason: reason.into(),
    }
}

/// Columns of a CSV written by [`pericell_io::TableWriter`] (numbers only).
pub fn read_csv_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, RunError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::File {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    let parse_err = |reason: String| RunError::Parse {
        path: path.to_path_buf(),
        reason,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| parse_err("the file is empty".into()))?
        .split(',')
        .collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| parse_err(format!("no column `{n}`")))
        })
        .collect::<Result<_, _>>()?;
    let mut cols = vec![Vec::new(); names.len()];
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        for (c, &i) in idx.iter().enumerate() {
            let v = fields
                .get(i)
                .and_then(|f| f.trim().parse::<f64>().ok())
                .ok_or_else(|| {
                    parse_err(format!(
                        "line {}: no number in column `{}`",
                        k + 2,
                        names[c]
                    ))
                })?;
            cols[c].push(v);
        }
    }
    Ok(cols)
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:e}"))
}

/// Run the orientation study of `base` into `dir`, resuming finished angles.
/// `progress` reports members done over members in all.
pub fn run_orientation_study(
    base: &RunConfig,
    options: &OrientationOptions,
    dir: &Path,
    progress: &mut (dyn FnMut(&SweepProgress) + Send),
) -> Result<OrientationReport, RunError> {
    if base.loading.preset == Preset::Hydrostatic {
        return Err(invalid(
            "a hydrostatic path does not change with the cell orientation and has no post-peak \
             drop; use tension, compression or shear",
        ));
    }
    if options.angles.is_empty() {
        return Err(invalid("no angles given"));
    }
    if let Some(a) = options.angles.iter().find(|a| !a.is_finite()) {
        return Err(invalid(format!("angle {a} is not a number")));
    }
    let axis = options.axis;
    let norm = axis.iter().map(|a| a * a).sum::<f64>().sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(invalid(format!(
            "rotation axis {axis:?} must be a non-zero vector"
        )));
    }
    let drop = options.drop.unwrap_or(if base.loading.stop_fraction > 0.0 {
        base.loading.stop_fraction
    } else {
        0.2
    });
    if !(drop > 0.0 && drop < 1.0) {
        return Err(invalid(format!("post-peak drop {drop} must be in (0, 1)")));
    }

    let members: Vec<SweepMember> = options
        .angles
        .iter()
        .map(|&angle| {
            let mut config = base.clone();
            config.loading.orientation = angle;
            config.loading.rotation_axis = axis;
            config.loading.stop_fraction = drop;
            config.output.vtk = true;
            SweepMember {
                name: member_name(angle),
                config,
            }
        })
        .collect();
    let sweep = run_sweep(&members, dir, &options.sweep, progress)?;
    if sweep.members.iter().all(|m| m.outcome.is_err()) {
        let first = sweep
            .members
            .into_iter()
            .next()
            .expect("at least one angle");
        return Err(first.outcome.expect_err("all failed"));
    }

    let mut results = Vec::with_capacity(members.len());
    for (&angle, m) in options.angles.iter().zip(&sweep.members) {
        let r = match &m.outcome {
            Ok(s) => {
                let reason = match s.stop {
                    StopReason::PostPeak => None,
                    StopReason::FinalStrain => Some(format!(
                        "reached final_strain = {} before the stress fell to {drop} of the peak; \
                         raise loading.final_strain",
                        m.config.loading.final_strain
                    )),
                    StopReason::MaxSteps => Some(format!(
                        "reached max_steps = {} before the stress fell to {drop} of the peak; \
                         raise loading.max_steps",
                        m.config.loading.max_steps
                    )),
                };
                AngleResult {
                    angle,
                    member: m.name.clone(),
                    peak_stress: Some(s.peak_stress),
                    peak_strain: Some(s.peak_strain),
                    strain_at_50_post_peak: s.strain_at_50_post_peak,
                    strain_at_20_post_peak: s.strain_at_20_post_peak,
                    dissipated_energy_density: Some(s.dissipated_energy_density),
                    energy_balance_error: Some(s.energy_balance_error),
                    initial_modulus: Some(s.initial_modulus),
                    steps: Some(s.steps),
                    stop: Some(s.stop),
                    included: reason.is_none(),
                    excluded_reason: reason,
                }
            }
            Err(e) => AngleResult {
                angle,
                member: m.name.clone(),
                peak_stress: None,
                peak_strain: None,
                strain_at_50_post_peak: None,
                strain_at_20_post_peak: None,
                dissipated_energy_density: None,
                energy_balance_error: None,
                initial_modulus: None,
                steps: None,
                stop: None,
                included: false,
                excluded_reason: Some(format!("failed: {e}")),
            },
        };
        results.push(r);
    }

    // The choice: least dissipated energy among the members that reached the
    // drop; the first one wins ties.
    let mut chosen: Option<ChosenOrientation> = None;
    for r in results.iter().filter(|r| r.included) {
        let d = r.dissipated_energy_density.expect("included has a summary");
        if chosen
            .as_ref()
            .is_none_or(|c| d < c.dissipated_energy_density)
        {
            chosen = Some(ChosenOrientation {
                angle: r.angle,
                dissipated_energy_density: d,
                peak_stress: r.peak_stress.expect("included has a summary"),
            });
        }
    }
    let peaks: Vec<f64> = results
        .iter()
        .filter(|r| r.included)
        .filter_map(|r| r.peak_stress)
        .collect();
    let peak_stress_spread = (!peaks.is_empty()).then(|| {
        let max = peaks.iter().cloned().fold(f64::MIN, f64::max);
        let min = peaks.iter().cloned().fold(f64::MAX, f64::min);
        let mean = peaks.iter().sum::<f64>() / peaks.len() as f64;
        (max - min) / mean
    });

    let mut files = Vec::new();
    // orientation.csv
    let csv_path = dir.join("orientation.csv");
    let mut t = TableWriter::create(
        &csv_path,
        &[
            "angle",
            "peak_stress",
            "peak_strain",
            "strain_at_50_post_peak",
            "strain_at_20_post_peak",
            "dissipated_energy_density",
            "energy_balance_error",
            "steps",
            "stop",
            "included",
        ],
    )?;
    for r in &results {
        t.write_record(&[
            format!("{}", r.angle),
            fmt_opt(r.peak_stress),
            fmt_opt(r.peak_strain),
            fmt_opt(r.strain_at_50_post_peak),
            fmt_opt(r.strain_at_20_post_peak),
            fmt_opt(r.dissipated_energy_density),
            fmt_opt(r.energy_balance_error),
            r.steps.map_or(String::new(), |s| s.to_string()),
            r.stop.map_or("failed".to_string(), |s| {
                serde_json::to_value(s)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default()
            }),
            r.included.to_string(),
        ])?;
    }
    files.push(csv_path);

    // curves.png / .svg
    let mut curves = LinePlot::new(
        format!(
            "{:?}: stress–strain curves by cell orientation",
            base.loading.preset
        ),
        "driving strain",
        "driving stress (MPa)",
    );
    for (r, m) in results.iter().zip(&sweep.members) {
        if m.outcome.is_err() {
            continue;
        }
        let pts = drive_curve(&m.dir)?;
        curves
            .series
            .push(Series::line(format!("θ = {}°", r.angle), pts));
    }
    for ext in ["png", "svg"] {
        let f = dir.join(format!("curves.{ext}"));
        curves.save(&f)?;
        files.push(f);
    }

    // measure.png: dissipated energy and peak stress against the angle.
    let inc: Vec<&AngleResult> = results.iter().filter(|r| r.included).collect();
    let mut energy = LinePlot::new(
        "dissipated energy up to the post-peak drop",
        "orientation θ (°)",
        "damage + slip (kJ/m³)",
    )
    .with_series(Series::new(
        "reached the drop",
        inc.iter()
            .map(|r| {
                (
                    r.angle,
                    r.dissipated_energy_density.unwrap_or(f64::NAN) / 1e3,
                )
            })
            .collect(),
        SeriesStyle::LineAndPoints,
    ));
    if let Some(c) = &chosen {
        energy.series.push(Series::points(
            "most brittle",
            vec![(c.angle, c.dissipated_energy_density / 1e3)],
        ));
    }
    let peak = LinePlot::new("peak strength", "orientation θ (°)", "peak stress (MPa)")
        .with_series(Series::new(
            "",
            results
                .iter()
                .filter_map(|r| r.peak_stress.map(|p| (r.angle, p / 1e6)))
                .collect(),
            SeriesStyle::LineAndPoints,
        ));
    let f = dir.join("measure.png");
    Figure::grid(1, 2, vec![Panel::from(energy), Panel::from(peak)]).save(&f)?;
    files.push(f);

    // Crack views.
    let mut views: Vec<usize> = Vec::new();
    for &v in &options.crack_views {
        let nearest = (0..options.angles.len())
            .min_by(|&a, &b| {
                (options.angles[a] - v)
                    .abs()
                    .total_cmp(&(options.angles[b] - v).abs())
            })
            .expect("at least one angle");
        if !views.contains(&nearest) {
            views.push(nearest);
        }
    }
    for i in views {
        let m = &sweep.members[i];
        let bonds = m.dir.join("end-bonds.csv");
        if m.outcome.is_err() || !bonds.is_file() {
            continue;
        }
        let f = dir.join(format!("cracks-{}.png", member_name(options.angles[i])));
        crack_view(&bonds, options.angles[i], &f)?;
        files.push(f);
    }

    let report = OrientationReport {
        version: ORIENTATION_VERSION,
        preset: base.loading.preset,
        rotation_axis: axis,
        measure: MEASURE.to_string(),
        drop,
        chosen,
        excluded: results
            .iter()
            .filter(|r| !r.included)
            .map(|r| r.angle)
            .collect(),
        peak_stress_spread,
        results,
        files,
    };
    let mut report = report;
    let json = dir.join("orientation.json");
    report.files.push(json.clone());
    write_json(&json, &report)?;
    Ok(report)
}

/// Draw the bonds of `bonds_csv` (`x, y, z, damage`) with damage ≥
/// [`CRACK_DAMAGE`] as points projected on the x–y plane, framed by all bonds.
pub fn crack_view(bonds_csv: &Path, angle: f64, out: &Path) -> Result<(), RunError> {
    let cols = read_csv_columns(bonds_csv, &["x", "y", "damage"])?;
    let (x, y, d) = (&cols[0], &cols[1], &cols[2]);
    let range = |v: &[f64]| {
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        (lo.is_finite() && hi > lo).then_some((lo * 1e3, hi * 1e3))
    };
    let broken: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .zip(d)
        .filter(|(_, d)| **d >= CRACK_DAMAGE)
        .map(|((x, y), _)| (x * 1e3, y * 1e3))
        .collect();
    let mut plot = LinePlot::new(format!("broken bonds, θ = {angle}°"), "x (mm)", "y (mm)")
        .with_series(Series::points(
            format!("damage ≥ {CRACK_DAMAGE} ({} bonds)", broken.len()),
            broken,
        ));
    plot.x_range = range(x);
    plot.y_range = range(y);
    plot.equal_aspect = true;
    plot.save(out)?;
    Ok(())
}
