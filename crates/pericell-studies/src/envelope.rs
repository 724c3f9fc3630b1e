//! The plane-stress failure envelope (paper §5, Fig. 10): proportional stress
//! paths in the (σ_xx, σ_yy) plane, each run to its peak, for one or several
//! parameter sets.
//!
//! **Paths.** Every path uses the `biaxial` preset with `stress_angle = θ`:
//! σ_zz and the shear stresses are held at zero and the stress grows along
//! (cos θ, sin θ) in the (σ_xx, σ_yy) plane, driven by the strain along that
//! direction (θ = 0° uniaxial tension along x, 90° tension along y, 180°
//! uniaxial compression, 225° equibiaxial compression). The default angles
//! are θ = k · 360°/16, k = 0 … 15 ([`envelope_angles`]), covering the four
//! quadrants. A path only has to reach its peak, so it stops just past it:
//! `loading.stop_fraction` is set to [`EnvelopeOptions::stop_fraction`]
//! (default 0.9) and `loading.final_strain` is raised to at least
//! [`EnvelopeOptions::min_final_strain`] (default 1 %) so that compressive
//! paths, whose peak lies an order of magnitude further than the tensile
//! one, get there.
//!
//! **Orientation.** Every path uses the cell orientation of its parameter
//! set's config (`loading.orientation`, 0 by default, i.e. the unrotated
//! cell): the strength barely depends on the orientation (paper §5: "the
//! strength … is also almost identical for all cases"), only the post-peak
//! branch does, and the envelope is a peak property. Pass the config of the
//! orientation study's chosen angle to use that one instead.
//!
//! **Parameter sets.** A set is a name and a full [`RunConfig`]; the CLI
//! builds one set per config file given (named by the file stem), so that
//! sets differing in cohesion, friction angle or anything else are just
//! config files. Sets that generate the same packing share it (the sweep
//! runner generates it once), so differences between sets come from the
//! model only.
//!
//! **Measures.** Per path: the peak driving stress τ (the stress along the
//! path direction, from the run summary), and σ_xx, σ_yy of the recorded
//! `series.csv` row with the largest driving stress (the peak row; on a
//! proportional path σ ≈ τ (cos θ, sin θ)). Per set: the uniaxial compressive
//! strength f_c (τ of the θ = 180° path), the uniaxial tensile strength f_t
//! (θ = 0°), the equibiaxial compressive strength f_bc (the mean of −σ_xx and
//! −σ_yy at the peak of θ = 225°, i.e. τ/√2), the key ratios f_bc/f_c and
//! f_t/f_c, the envelope divided by f_c, and the mirror differences: swapping
//! σ_xx and σ_yy maps θ to 90° − θ, so an isotropic model gives equal peaks on
//! mirrored paths (0°/90°, 180°/270°, 22.5°/67.5°, 135°/315°, …); each pair's
//! |τ₁ − τ₂| / mean is reported. A path that stopped before its peak
//! (`final_strain` or `max_steps` reached) or failed is listed with the
//! reason and left out of the envelope polygon and the ratios; the stress it
//! reached is drawn as a separate marker (a lower bound of the strength in
//! that direction). With the default bond law this happens under
//! equibiaxial compression (θ ≈ 225°): broken bonds keep carrying
//! compression with friction, σ_zz = 0 lets the cell dilate along z, and the
//! stress keeps rising (about 4 f_c at 1 % strain on a 300-particle cell), so
//! the compressive corner of the envelope is open; f_bc/f_c is then `None`
//! and `biaxial_over_uniaxial_lower_bound` gives the ratio reached. The
//! polygon joins the paths that did peak, in angle order, and closes on the
//! first.
//!
//! Outputs in the study folder, besides the sweep's (`sweep.json`, shared
//! packings, one folder `<set>-theta-<θ>` per path): `envelope.csv`,
//! `envelope.json` ([`EnvelopeReport`]), `envelope.png`/`.svg` (one closed
//! polygon per set in MPa, equal aspect) and `envelope-normalized.png` (the
//! same divided by each set's f_c).

use crate::config::{ModelConfig, RunConfig};
use crate::orientation::{member_name, read_csv_columns};
use crate::run::{RunError, StopReason};
use crate::sweep::{run_sweep, SweepMember, SweepOptions, SweepProgress};
use pericell_io::{write_json, LinePlot, Series, SeriesStyle, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `envelope.json`.
pub const ENVELOPE_VERSION: u32 = 1;

/// `k` equally spaced stress angles 0°, 360°/k, … (degrees).
pub fn envelope_angles(k: usize) -> Result<Vec<f64>, RunError> {
    if !(3..=720).contains(&k) {
        return Err(invalid(format!(
            "{k} paths: an envelope needs between 3 and 720 (16 is the default, a multiple of 8 \
             includes 0°, 90°, 180°, 225° and 270°)"
        )));
    }
    Ok((0..k).map(|i| i as f64 * 360.0 / k as f64).collect())
}

/// One parameter set of the envelope study.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterSet {
    /// Name (prefix of its member folders): letters, digits, `-`, `_`, `.`,
    /// `+`.
    pub name: String,
    /// Its config: packing, model, engine and output; its loading preset and
    /// stress angle are replaced by each path's.
    pub config: RunConfig,
}

/// Options of the envelope study.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeOptions {
    /// Stress angles (degrees) in the (σ_xx, σ_yy) plane. Default
    /// [`envelope_angles`]`(16)`.
    pub angles: Vec<f64>,
    /// Post-peak fraction of the peak that ends each path. Default 0.9.
    pub stop_fraction: f64,
    /// Each path's `final_strain` is at least this. Default 1e-2.
    pub min_final_strain: f64,
    /// How the sweep runs its members.
    pub sweep: SweepOptions,
}

impl Default for EnvelopeOptions {
    fn default() -> Self {
        Self {
            angles: envelope_angles(16).expect("valid count"),
            stop_fraction: 0.9,
            min_final_strain: 1e-2,
            sweep: SweepOptions::default(),
        }
    }
}

/// One path of one set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopePath {
    /// Stress angle θ (degrees).
    pub angle: f64,
    /// Sweep member (folder) name.
    pub member: String,
    /// Peak driving stress τ, the stress along (cos θ, sin θ) (Pa).
    pub peak_stress: Option<f64>,
    /// Driving strain at the peak.
    pub peak_strain: Option<f64>,
    /// σ_xx at the peak row of `series.csv` (Pa, tension positive).
    pub stress_xx: Option<f64>,
    /// σ_yy at the peak row (Pa).
    pub stress_yy: Option<f64>,
    /// σ_xx / f_c (f_c of the set; `None` without f_c).
    pub stress_xx_over_fc: Option<f64>,
    /// σ_yy / f_c.
    pub stress_yy_over_fc: Option<f64>,
    /// Initial secant modulus along the path (Pa).
    pub initial_modulus: Option<f64>,
    /// Steps run.
    pub steps: Option<u64>,
    /// Why it stopped.
    pub stop: Option<StopReason>,
    /// Whether it passed its peak (stopped by the post-peak drop).
    pub reached_peak: bool,
    /// Why it is left out of the envelope.
    pub excluded_reason: Option<String>,
}

/// Peaks of a path and its mirror image (σ_xx ↔ σ_yy: θ ↔ 90° − θ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MirrorPair {
    /// The smaller angle (degrees, in [0, 360)).
    pub angle: f64,
    /// Its mirror 90° − θ (degrees, in [0, 360)).
    pub mirror: f64,
    /// |τ(θ) − τ(mirror)| / their mean.
    pub relative_difference: f64,
}

/// The envelope of one parameter set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeSet {
    /// Set name.
    pub name: String,
    /// Its `[model]`.
    pub model: ModelConfig,
    /// Cell orientation used for all its paths (degrees).
    pub orientation: f64,
    /// Uniaxial compressive strength f_c: τ of θ = 180° (Pa, positive).
    pub compressive_strength: Option<f64>,
    /// Uniaxial tensile strength f_t: τ of θ = 0° (Pa).
    pub tensile_strength: Option<f64>,
    /// Equibiaxial compressive strength f_bc: τ/√2 of θ = 225° (Pa, positive;
    /// each of −σ_xx, −σ_yy).
    pub biaxial_compressive_strength: Option<f64>,
    /// f_bc / f_c.
    pub biaxial_over_uniaxial: Option<f64>,
    /// When θ = 225° stopped before a peak (the model hardens under
    /// equibiaxial compression): τ/√2 reached at its end over f_c, a lower
    /// bound of f_bc / f_c.
    pub biaxial_over_uniaxial_lower_bound: Option<f64>,
    /// f_t / f_c.
    pub tension_over_compression: Option<f64>,
    /// Mirrored pairs whose both paths reached their peak.
    pub mirror_pairs: Vec<MirrorPair>,
    /// Largest mirror difference.
    pub max_mirror_difference: Option<f64>,
    /// Whether every path reached its peak (the polygon is then closed over
    /// all angles).
    pub complete: bool,
    /// Per path, in the order of the angles.
    pub paths: Vec<EnvelopePath>,
}

/// `envelope.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeReport {
    /// Layout version ([`ENVELOPE_VERSION`]).
    pub version: u32,
    /// Stress angles (degrees).
    pub angles: Vec<f64>,
    /// Post-peak fraction that ended each path.
    pub stop_fraction: f64,
    /// Minimum final strain of the paths.
    pub min_final_strain: f64,
    /// Per parameter set, in the order given.
    pub sets: Vec<EnvelopeSet>,
    /// Files written by the study itself (not the members').
    pub files: Vec<PathBuf>,
}

fn invalid(reason: impl Into<String>) -> RunError {
    RunError::InvalidStudy {
        reason: reason.into(),
    }
}

/// An angle in [0°, 360°).
fn wrap_degrees(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if (w - 360.0).abs() < 1e-9 || w.abs() < 1e-9 {
        0.0
    } else {
        w
    }
}

fn same_angle(a: f64, b: f64) -> bool {
    let d = (wrap_degrees(a) - wrap_degrees(b)).abs();
    d < 1e-6 || (360.0 - d) < 1e-6
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:e}"))
}

fn stop_name(s: Option<StopReason>) -> String {
    s.map_or("failed".to_string(), |s| {
        serde_json::to_value(s)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    })
}

/// The row of `series.csv` with the largest driving stress: `(σ_xx, σ_yy)`.
fn peak_row(series: &Path) -> Result<Option<(f64, f64)>, RunError> {
    let c = read_csv_columns(series, &["drive_stress", "stress_xx", "stress_yy"])?;
    let best = (0..c[0].len()).max_by(|&a, &b| c[0][a].total_cmp(&c[0][b]));
    Ok(best.map(|i| (c[1][i], c[2][i])))
}

/// The envelope polygon of `set`: (σ_xx, σ_yy) / `scale` at the peak of each
/// path that reached it, in increasing angle (wrapped to [0°, 360°)), closed
/// by repeating the first vertex. Empty when no path peaked.
pub fn envelope_polygon(set: &EnvelopeSet, scale: f64) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64, f64)> = set
        .paths
        .iter()
        .filter(|p| p.reached_peak)
        .filter_map(|p| {
            Some((
                wrap_degrees(p.angle),
                p.stress_xx? / scale,
                p.stress_yy? / scale,
            ))
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = pts.iter().map(|p| (p.1, p.2)).collect();
    if let Some(&first) = out.first() {
        out.push(first);
    }
    out
}

/// Run the envelope study of `sets` into `dir`, resuming finished paths.
/// `progress` reports members done over members in all.
pub fn run_envelope_study(
    sets: &[ParameterSet],
    options: &EnvelopeOptions,
    dir: &Path,
    progress: &mut (dyn FnMut(&SweepProgress) + Send),
) -> Result<EnvelopeReport, RunError> {
    if sets.is_empty() {
        return Err(invalid("no parameter set given"));
    }
    if options.angles.len() < 3 {
        return Err(invalid(format!(
            "{} stress angles: an envelope needs at least 3",
            options.angles.len()
        )));
    }
    if let Some(a) = options.angles.iter().find(|a| !a.is_finite()) {
        return Err(invalid(format!("stress angle {a} is not a number")));
    }
    for (i, a) in options.angles.iter().enumerate() {
        if options.angles[..i].iter().any(|b| same_angle(*a, *b)) {
            return Err(invalid(format!("stress angle {a}° appears twice")));
        }
    }
    let stop = options.stop_fraction;
    if !(stop > 0.0 && stop < 1.0) {
        return Err(invalid(format!(
            "stop fraction {stop} must be in (0, 1); 0.9 stops just past the peak"
        )));
    }
    let min_final = options.min_final_strain;
    if !(min_final.is_finite() && min_final > 0.0 && min_final < 0.5) {
        return Err(invalid(format!(
            "minimum final strain {min_final} must be in (0, 0.5)"
        )));
    }

    let mut members = Vec::with_capacity(sets.len() * options.angles.len());
    for set in sets {
        for &angle in &options.angles {
            let mut config = set.config.clone();
            config.loading.preset = crate::config::Preset::Biaxial;
            config.loading.stress_angle = angle;
            config.loading.stop_fraction = stop;
            config.loading.final_strain = config.loading.final_strain.max(min_final);
            members.push(SweepMember {
                name: format!("{}-{}", set.name, member_name(angle)),
                config,
            });
        }
    }
    let sweep = run_sweep(&members, dir, &options.sweep, progress)?;
    if sweep.members.iter().all(|m| m.outcome.is_err()) {
        let first = sweep.members.into_iter().next().expect("at least one path");
        return Err(first.outcome.expect_err("all failed"));
    }

    let k = options.angles.len();
    let mut out_sets = Vec::with_capacity(sets.len());
    for (si, set) in sets.iter().enumerate() {
        let mut paths = Vec::with_capacity(k);
        for (ai, &angle) in options.angles.iter().enumerate() {
            let m = &sweep.members[si * k + ai];
            let p = match &m.outcome {
                Ok(s) => {
                    let reason = match s.stop {
                        StopReason::PostPeak => None,
                        StopReason::FinalStrain => Some(format!(
                            "reached final_strain = {} before the peak; raise loading.final_strain",
                            m.config.loading.final_strain
                        )),
                        StopReason::MaxSteps => Some(format!(
                            "reached max_steps = {} before the peak; raise loading.max_steps",
                            m.config.loading.max_steps
                        )),
                    };
                    let row = peak_row(&m.dir.join("series.csv"))?;
                    EnvelopePath {
                        angle,
                        member: m.name.clone(),
                        peak_stress: Some(s.peak_stress),
                        peak_strain: Some(s.peak_strain),
                        stress_xx: row.map(|r| r.0),
                        stress_yy: row.map(|r| r.1),
                        stress_xx_over_fc: None,
                        stress_yy_over_fc: None,
                        initial_modulus: Some(s.initial_modulus),
                        steps: Some(s.steps),
                        stop: Some(s.stop),
                        reached_peak: reason.is_none(),
                        excluded_reason: reason,
                    }
                }
                Err(e) => EnvelopePath {
                    angle,
                    member: m.name.clone(),
                    peak_stress: None,
                    peak_strain: None,
                    stress_xx: None,
                    stress_yy: None,
                    stress_xx_over_fc: None,
                    stress_yy_over_fc: None,
                    initial_modulus: None,
                    steps: None,
                    stop: None,
                    reached_peak: false,
                    excluded_reason: Some(format!("failed: {e}")),
                },
            };
            paths.push(p);
        }
        let peak_at = |a: f64| {
            paths
                .iter()
                .find(|p| p.reached_peak && same_angle(p.angle, a))
                .and_then(|p| p.peak_stress)
        };
        let fc = peak_at(180.0).filter(|v| *v > 0.0);
        let ft = peak_at(0.0);
        let fbc = peak_at(225.0).map(|t| t / std::f64::consts::SQRT_2);
        let fbc_lower = paths
            .iter()
            .find(|p| !p.reached_peak && same_angle(p.angle, 225.0))
            .and_then(|p| p.peak_stress)
            .map(|t| t / std::f64::consts::SQRT_2);
        if let Some(fc) = fc {
            for p in paths.iter_mut() {
                p.stress_xx_over_fc = p.stress_xx.map(|v| v / fc);
                p.stress_yy_over_fc = p.stress_yy.map(|v| v / fc);
            }
        }
        let mut mirror_pairs = Vec::new();
        for (i, p) in paths.iter().enumerate() {
            let a = wrap_degrees(p.angle);
            let b = wrap_degrees(90.0 - p.angle);
            if same_angle(a, b) || a > b {
                continue;
            }
            let Some(q) = paths.iter().skip(i + 1).find(|q| same_angle(q.angle, b)) else {
                continue;
            };
            if let (true, true, Some(t1), Some(t2)) =
                (p.reached_peak, q.reached_peak, p.peak_stress, q.peak_stress)
            {
                mirror_pairs.push(MirrorPair {
                    angle: a,
                    mirror: b,
                    relative_difference: (t1 - t2).abs() / (0.5 * (t1 + t2)),
                });
            }
        }
        let max_mirror_difference = mirror_pairs
            .iter()
            .map(|p| p.relative_difference)
            .reduce(f64::max);
        out_sets.push(EnvelopeSet {
            name: set.name.clone(),
            model: set.config.model.clone(),
            orientation: set.config.loading.orientation,
            compressive_strength: fc,
            tensile_strength: ft,
            biaxial_compressive_strength: fbc,
            biaxial_over_uniaxial: fc.zip(fbc).map(|(c, b)| b / c),
            biaxial_over_uniaxial_lower_bound: fc.zip(fbc_lower).map(|(c, b)| b / c),
            tension_over_compression: fc.zip(ft).map(|(c, t)| t / c),
            mirror_pairs,
            max_mirror_difference,
            complete: paths.iter().all(|p| p.reached_peak),
            paths,
        });
    }

    let mut files = Vec::new();
    let csv_path = dir.join("envelope.csv");
    let mut t = TableWriter::create(
        &csv_path,
        &[
            "set",
            "angle",
            "peak_stress",
            "peak_strain",
            "stress_xx",
            "stress_yy",
            "stress_xx_over_fc",
            "stress_yy_over_fc",
            "steps",
            "stop",
            "reached_peak",
        ],
    )?;
    for s in &out_sets {
        for p in &s.paths {
            t.write_record(&[
                s.name.clone(),
                format!("{}", p.angle),
                fmt_opt(p.peak_stress),
                fmt_opt(p.peak_strain),
                fmt_opt(p.stress_xx),
                fmt_opt(p.stress_yy),
                fmt_opt(p.stress_xx_over_fc),
                fmt_opt(p.stress_yy_over_fc),
                p.steps.map_or(String::new(), |s| s.to_string()),
                stop_name(p.stop),
                p.reached_peak.to_string(),
            ])?;
        }
    }
    files.push(csv_path);

    let polygon = envelope_polygon;
    let mut plot = LinePlot::new(
        "plane-stress failure envelope (peaks of proportional paths)",
        "σ_xx (MPa)",
        "σ_yy (MPa)",
    );
    plot.equal_aspect = true;
    // Paths that stopped before a peak: the stress they reached, a lower
    // bound of the strength in that direction.
    let lower = |s: &EnvelopeSet, scale: f64| -> Vec<(f64, f64)> {
        s.paths
            .iter()
            .filter(|p| !p.reached_peak)
            .filter_map(|p| Some((p.stress_xx? / scale, p.stress_yy? / scale)))
            .collect()
    };
    for s in &out_sets {
        plot.series.push(Series::new(
            s.name.clone(),
            polygon(s, 1e6),
            SeriesStyle::LineAndPoints,
        ));
        let lb = lower(s, 1e6);
        if !lb.is_empty() {
            plot.series.push(Series::points(
                format!("{}: no peak (stress reached)", s.name),
                lb,
            ));
        }
    }
    for ext in ["png", "svg"] {
        let f = dir.join(format!("envelope.{ext}"));
        plot.save(&f)?;
        files.push(f);
    }
    let mut norm = LinePlot::new(
        "failure envelope normalized by the uniaxial compressive strength f_c",
        "σ_xx / f_c",
        "σ_yy / f_c",
    );
    norm.equal_aspect = true;
    for s in &out_sets {
        if let Some(fc) = s.compressive_strength {
            norm.series.push(Series::new(
                format!("{} (f_c = {:.3} MPa)", s.name, fc / 1e6),
                polygon(s, fc),
                SeriesStyle::LineAndPoints,
            ));
            let lb = lower(s, fc);
            if !lb.is_empty() {
                norm.series.push(Series::points(
                    format!("{}: no peak (stress reached)", s.name),
                    lb,
                ));
            }
        }
    }
    let f = dir.join("envelope-normalized.png");
    norm.save(&f)?;
    files.push(f);

    let mut report = EnvelopeReport {
        version: ENVELOPE_VERSION,
        angles: options.angles.clone(),
        stop_fraction: stop,
        min_final_strain: min_final,
        sets: out_sets,
        files,
    };
    let json = dir.join("envelope.json");
    report.files.push(json.clone());
    write_json(&json, &report)?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_cover_the_circle_and_mirror() {
        let a = envelope_angles(16).unwrap();
        assert_eq!(a.len(), 16);
        assert_eq!(a[1], 22.5);
        assert!(a.iter().any(|x| same_angle(*x, 225.0)));
        assert!(envelope_angles(2).is_err());
        assert!(same_angle(-90.0, 270.0));
        assert_eq!(wrap_degrees(90.0 - 135.0), 315.0);
        assert_eq!(wrap_degrees(360.0), 0.0);
    }
}
