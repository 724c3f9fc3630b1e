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
//! quadrants, and three more in each tension–compression quadrant placed
//! where the envelope bends ([`tension_compression_angles`]). A path only has to reach its peak, so it stops just past it:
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
//! branch does, and the envelope is a peak property.
//!
//! **Parameter sets.** A set is a name and a full [`RunConfig`]; the CLI
//! builds one set per config file given (named by the file stem). Sets that
//! generate the same packing share it (the sweep generates it once), so
//! differences between sets come from the model only.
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
//! stress keeps rising, so the compressive corner of the envelope is open;
//! f_bc/f_c is then `None` and `biaxial_over_uniaxial_lower_bound` gives the
//! ratio reached. The envelope is drawn only between computed peaks: the
//! peaks in angle order, broken at every path without one (drawn as an open
//! marker at the stress it reached, "no failure up to" it), and closed only
//! when every path peaked.
//!
//! Outputs in the study folder, besides the sweep's (`sweep.json`, shared
//! packings, one folder `<set>-theta-<θ>` per path): `envelope.csv`,
//! `envelope.json` ([`EnvelopeReport`]), `envelope.png`/`.svg` (one closed
//! polygon per set in MPa, equal aspect) and `envelope-normalized.png` (the
//! same divided by each set's f_c).

use super::{angle_member, fmt_opt, Study};
use crate::error::{invalid, RunError};
use crate::experiment::{Preset, RunConfig, RunSummary};
use crate::model::ModelConfig;
use crate::sweep::{peak_row, MemberResult, SweepMember};
use pericell_io::{LinePlot, Series, SeriesStyle, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `envelope.json`.
pub const ENVELOPE_VERSION: u32 = 2;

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

/// Default extra paths per tension–compression quadrant.
pub const TENSION_COMPRESSION_PATHS: usize = 3;

/// Default f_t/f_c assumed when placing the tension–compression paths.
pub const STRENGTH_RATIO: f64 = 0.1;

/// Extra stress angles in the two tension–compression quadrants, where
/// concrete envelopes bend: equally spaced angles put nearly all their
/// points next to uniaxial tension, because f_t ≪ f_c. These angles sample
/// the straight line from (f_t, 0) to (0, −f_c) instead, at the fractions
/// s = i/(n+1), i = 1 … n, of the way to f_t, with f_t/f_c = `ratio`:
///
/// θ_i = 360° − atan((1 − s) / (ratio · s)),
///
/// rounded to 0.01°, and their mirrors 90° − θ_i (σ_xx ↔ σ_yy). With ratio 0.1 and n = 3 that
/// is 271.9°, 275.7°, 286.7° and 163.3°, 174.3°, 178.1°.
pub fn tension_compression_angles(n: usize, ratio: f64) -> Result<Vec<f64>, RunError> {
    if !(ratio.is_finite() && ratio > 0.0 && ratio < 1.0) {
        return Err(invalid(format!(
            "strength ratio f_t/f_c = {ratio}: give a value in (0, 1), e.g. 0.1 for concrete"
        )));
    }
    if n > 90 {
        return Err(invalid(format!(
            "{n} tension–compression paths per quadrant are too many (at most 90)"
        )));
    }
    let mut out = Vec::with_capacity(2 * n);
    for i in 1..=n {
        let s = i as f64 / (n + 1) as f64;
        let exact = 360.0 - ((1.0 - s) / (ratio * s)).atan().to_degrees();
        // Rounded to 0.01° for readable member names.
        let theta = round_centi(exact);
        out.push(theta);
        out.push(round_centi(wrap_degrees(90.0 - theta)));
    }
    Ok(out)
}

/// Adds the angle `a` (degrees, rounded to 0.01° in [0, 360)) to the
/// sorted `angles` unless one lies within 0.05° of it (a path that close
/// gives the same peak).
pub fn add_angle(angles: &mut Vec<f64>, a: f64) {
    let a = wrap_degrees(round_centi(wrap_degrees(a)));
    let near = |b: f64| {
        let d = (a - wrap_degrees(b)).abs();
        d.min(360.0 - d) < 0.05
    };
    if !angles.iter().any(|b| near(*b)) {
        angles.push(a);
        angles.sort_by(f64::total_cmp);
    }
}

/// `a` rounded to 0.01.
fn round_centi(a: f64) -> f64 {
    (a * 100.0).round() / 100.0
}

/// Principal stress ratios σ2/σ1 of the compression–compression paths
/// every envelope runs: where concrete's envelope bulges (Kupfer's peak lies
/// near σ2/σ1 ≈ 0.5), between uniaxial (0) and equibiaxial (1)
/// compression.
pub const COMPRESSION_RATIOS: [f64; 3] = [0.2, 0.5, 0.8];

/// The stress angles of the compression–compression paths at the stress
/// ratios `ratios` (σ_yy/σ_xx = r: θ = 180° + atan r) and their mirrors
/// (σ_xx ↔ σ_yy), rounded to 0.01°.
pub fn compression_compression_angles(ratios: &[f64]) -> Vec<f64> {
    ratios
        .iter()
        .flat_map(|r| {
            let theta = round_centi(180.0 + r.atan().to_degrees());
            [theta, round_centi(wrap_degrees(90.0 - theta))]
        })
        .collect()
}

/// The envelope's paths: `uniform` equally spaced angles
/// ([`envelope_angles`]), `tension_compression` more per
/// tension–compression quadrant ([`tension_compression_angles`] at f_t/f_c
/// = `ratio`) and the compression–compression paths at
/// [`COMPRESSION_RATIOS`], in increasing angle.
pub fn envelope_path_angles(
    uniform: usize,
    tension_compression: usize,
    ratio: f64,
) -> Result<Vec<f64>, RunError> {
    let mut angles = envelope_angles(uniform)?;
    let cc = compression_compression_angles(&COMPRESSION_RATIOS);
    for a in tension_compression_angles(tension_compression, ratio)?
        .into_iter()
        .chain(cc)
    {
        if !angles.iter().any(|b| same_angle(a, *b)) {
            angles.push(a);
        }
    }
    angles.sort_by(f64::total_cmp);
    Ok(angles)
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
    /// [`envelope_path_angles`]`(16, 3, 0.1)`: 22 paths.
    pub angles: Vec<f64>,
    /// Post-peak fraction of the peak that ends each path. Default 0.9.
    pub stop_fraction: f64,
    /// Each path's `final_strain` is at least this. Default 1e-2.
    pub min_final_strain: f64,
    /// Measured failure points drawn over the envelopes (none by default).
    pub data: Option<EnvelopeData>,
}

impl Default for EnvelopeOptions {
    fn default() -> Self {
        Self {
            angles: envelope_path_angles(16, TENSION_COMPRESSION_PATHS, STRENGTH_RATIO)
                .expect("valid counts"),
            stop_fraction: 0.9,
            min_final_strain: 1e-2,
            data: None,
        }
    }
}

impl EnvelopeOptions {
    /// These options with `data` drawn over the envelopes and a path
    /// through each of its points.
    pub fn with_data(mut self, data: EnvelopeData) -> Self {
        for p in &data.points {
            let [a, b] = p.stress.or(p.normalized).unwrap_or([1.0, 0.0]);
            add_angle(&mut self.angles, b.atan2(a).to_degrees());
        }
        self.data = Some(data);
        self
    }
}

/// Measured failure points of an envelope, drawn over the model's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeData {
    /// Legend name (the source).
    pub label: String,
    /// The points, each absolute [σ1, σ2] (Pa) or over its material's f_c.
    pub points: Vec<DataPoint>,
}

/// One measured failure point; a point given one way is drawn the other
/// way with the first set's f_c.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DataPoint {
    /// [σ1, σ2] (Pa).
    pub stress: Option<[f64; 2]>,
    /// [σ1/f_c, σ2/f_c].
    pub normalized: Option<[f64; 2]>,
}

impl EnvelopeData {
    /// The points over `scale` (Pa per plot unit): absolute ones as they
    /// are, normalised ones times `fc`; with `normalized`, the other way.
    fn drawn(&self, fc: Option<f64>, normalized: bool) -> Vec<(f64, f64)> {
        self.points
            .iter()
            .filter_map(|p| {
                let [a, b] = match (normalized, p.stress, p.normalized) {
                    (false, Some(s), _) => [s[0] / 1e6, s[1] / 1e6],
                    (false, None, Some(n)) => [n[0] * fc? / 1e6, n[1] * fc? / 1e6],
                    (true, _, Some(n)) => n,
                    (true, Some(s), None) => [s[0] / fc?, s[1] / fc?],
                    _ => return None,
                };
                Some((a, b))
            })
            .collect()
    }

    /// Reads a CSV of failure points: `#` comments, a header
    /// `sigma1_over_fc,sigma2_over_fc` or `sigma1_MPa,sigma2_MPa`, a point
    /// per row; errors name the file and line.
    pub fn read(path: &Path) -> Result<Self, RunError> {
        let text = pericell_io::read_input_text(path, pericell_io::InputKind::Table)?;
        let bad = |line: usize, reason: String| RunError::Parse {
            path: path.to_path_buf(),
            reason: format!("line {line}: {reason}"),
        };
        let mut rows = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hl, header) = rows.next().ok_or_else(|| bad(1, "no header".into()))?;
        let cols: Vec<String> = header
            .split(',')
            .map(|c| c.trim().to_ascii_lowercase())
            .collect();
        let normalized =
            match (
                cols.first().map(String::as_str),
                cols.get(1).map(String::as_str),
            ) {
                (Some("sigma1_over_fc"), Some("sigma2_over_fc")) => true,
                (Some("sigma1_mpa"), Some("sigma2_mpa")) => false,
                _ => return Err(bad(
                    hl,
                    "the header must be `sigma1_over_fc,sigma2_over_fc` or `sigma1_MPa,sigma2_MPa`"
                        .into(),
                )),
            };
        let mut points = Vec::new();
        for (ln, row) in rows {
            let v: Vec<Option<f64>> = row
                .split(',')
                .take(2)
                .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
                .collect();
            let (Some(Some(a)), Some(Some(b))) = (v.first().copied(), v.get(1).copied()) else {
                return Err(bad(ln, "two finite numbers are needed".into()));
            };
            points.push(if normalized {
                DataPoint {
                    stress: None,
                    normalized: Some([a, b]),
                }
            } else {
                DataPoint {
                    stress: Some([a * 1e6, b * 1e6]),
                    normalized: None,
                }
            });
        }
        if points.is_empty() {
            return Err(bad(hl, "no points".into()));
        }
        let label = path
            .file_stem()
            .map_or("data".into(), |s| s.to_string_lossy().into_owned());
        Ok(Self { label, points })
    }
}

/// One path of one set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopePath {
    /// Stress angle θ (degrees).
    pub angle: f64,
    /// Sweep member (folder) name.
    pub member: String,
    /// σ_xx at the peak row of `series.csv` (Pa, tension positive).
    pub stress_xx: Option<f64>,
    /// σ_yy at the peak row (Pa).
    pub stress_yy: Option<f64>,
    /// σ_xx / f_c (f_c of the set; `None` without f_c).
    pub stress_xx_over_fc: Option<f64>,
    /// σ_yy / f_c.
    pub stress_yy_over_fc: Option<f64>,
    /// Whether it passed its peak (stopped by the post-peak drop).
    pub reached_peak: bool,
    /// Its run summary (`None` when it failed); `peak_stress` is τ, the
    /// stress along (cos θ, sin θ).
    pub summary: Option<RunSummary>,
    /// Why it is left out of the envelope.
    pub excluded_reason: Option<String>,
}

impl EnvelopePath {
    /// The peak stress τ along the path (Pa).
    pub fn peak_stress(&self) -> Option<f64> {
        self.summary.as_ref().map(|s| s.peak_stress)
    }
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
    /// Measured points drawn over the envelopes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<EnvelopeData>,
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

/// The envelope as drawn: (σ_xx, σ_yy) / `scale` at the peak of each path
/// that reached it, in increasing angle (wrapped to [0°, 360°)), split into
/// arcs at every path without a peak, so that no line is drawn across a
/// direction where no failure was computed. When every path peaked it is
/// one arc closed by repeating its first vertex; empty when none peaked.
pub fn envelope_arcs(set: &EnvelopeSet, scale: f64) -> Vec<Vec<(f64, f64)>> {
    let mut paths: Vec<(f64, Option<(f64, f64)>)> = set
        .paths
        .iter()
        .map(|p| {
            let peak = match (p.reached_peak, p.stress_xx, p.stress_yy) {
                (true, Some(x), Some(y)) => Some((x / scale, y / scale)),
                _ => None,
            };
            (wrap_degrees(p.angle), peak)
        })
        .collect();
    paths.sort_by(|a, b| a.0.total_cmp(&b.0));
    let Some(gap) = paths.iter().position(|p| p.1.is_none()) else {
        let mut closed: Vec<(f64, f64)> = paths.iter().filter_map(|p| p.1).collect();
        if let Some(&first) = closed.first() {
            closed.push(first);
        }
        return vec![closed];
    };
    // Start after a gap, so that an arc through 360° stays in one piece.
    paths.rotate_left(gap + 1);
    paths
        .split(|p| p.1.is_none())
        .filter(|arc| !arc.is_empty())
        .map(|arc| arc.iter().filter_map(|p| p.1).collect())
        .collect()
}

/// [`envelope_arcs`] as one plotted line: the arcs separated by a NaN
/// point, which the plots leave as a gap.
pub fn envelope_line(set: &EnvelopeSet, scale: f64) -> Vec<(f64, f64)> {
    let arcs = envelope_arcs(set, scale);
    let mut out = Vec::new();
    for (i, arc) in arcs.into_iter().enumerate() {
        if i > 0 {
            out.push((f64::NAN, f64::NAN));
        }
        out.extend(arc);
    }
    out
}

/// The stresses reached by the paths of `set` that did not peak, over
/// `scale`: lower bounds of the strength in their directions.
pub fn lower_bounds(set: &EnvelopeSet, scale: f64) -> Vec<(f64, f64)> {
    set.paths
        .iter()
        .filter(|p| !p.reached_peak)
        .filter_map(|p| Some((p.stress_xx? / scale, p.stress_yy? / scale)))
        .collect()
}

/// The study: parameter sets and the options, checked.
#[derive(Debug, Clone)]
pub struct EnvelopeStudy {
    sets: Vec<ParameterSet>,
    options: EnvelopeOptions,
}

impl EnvelopeStudy {
    /// The study of `sets` with `options`; refuses unusable options.
    pub fn new(sets: Vec<ParameterSet>, options: EnvelopeOptions) -> Result<Self, RunError> {
        if sets.is_empty() {
            return Err(invalid("no parameter set given"));
        }
        let a = &options.angles;
        if a.len() < 3 {
            return Err(invalid(format!(
                "{} stress angles: an envelope needs at least 3",
                a.len()
            )));
        }
        if let Some(x) = a.iter().find(|x| !x.is_finite()) {
            return Err(invalid(format!("stress angle {x} is not a number")));
        }
        for (i, x) in a.iter().enumerate() {
            if a[..i].iter().any(|y| same_angle(*x, *y)) {
                return Err(invalid(format!("stress angle {x}° appears twice")));
            }
        }
        let stop = options.stop_fraction;
        if !(stop > 0.0 && stop < 1.0) {
            return Err(invalid(format!(
                "stop fraction {stop} must be in (0, 1); 0.9 stops just past the peak"
            )));
        }
        let m = options.min_final_strain;
        if !(m.is_finite() && m > 0.0 && m < 0.5) {
            return Err(invalid(format!(
                "minimum final strain {m} must be in (0, 0.5)"
            )));
        }
        Ok(Self { sets, options })
    }

    fn path(&self, angle: f64, m: &MemberResult) -> Result<EnvelopePath, RunError> {
        let reason = m.short_of(self.options.stop_fraction);
        let row = match m.summary() {
            Some(_) => peak_row(&m.series()?).map(|r| (r.stress[0], r.stress[1])),
            None => None,
        };
        Ok(EnvelopePath {
            angle,
            member: m.name.clone(),
            stress_xx: row.map(|r| r.0),
            stress_yy: row.map(|r| r.1),
            stress_xx_over_fc: None,
            stress_yy_over_fc: None,
            reached_peak: reason.is_none(),
            summary: m.summary().cloned(),
            excluded_reason: reason,
        })
    }
}

/// The set's measures from its paths.
fn envelope_set(set: &ParameterSet, mut paths: Vec<EnvelopePath>) -> EnvelopeSet {
    let peak_at = |paths: &[EnvelopePath], a: f64, peaked: bool| {
        paths
            .iter()
            .find(|p| p.reached_peak == peaked && same_angle(p.angle, a))
            .and_then(EnvelopePath::peak_stress)
    };
    let fc = peak_at(&paths, 180.0, true).filter(|v| *v > 0.0);
    let ft = peak_at(&paths, 0.0, true);
    let fbc = peak_at(&paths, 225.0, true).map(|t| t / std::f64::consts::SQRT_2);
    let fbc_lower = peak_at(&paths, 225.0, false).map(|t| t / std::f64::consts::SQRT_2);
    if let Some(fc) = fc {
        for p in paths.iter_mut() {
            p.stress_xx_over_fc = p.stress_xx.map(|v| v / fc);
            p.stress_yy_over_fc = p.stress_yy.map(|v| v / fc);
        }
    }
    let mirror_pairs = mirror_pairs(&paths);
    EnvelopeSet {
        name: set.name.clone(),
        model: set.config.model.clone(),
        orientation: set.config.loading.orientation,
        compressive_strength: fc,
        tensile_strength: ft,
        biaxial_compressive_strength: fbc,
        biaxial_over_uniaxial: fc.zip(fbc).map(|(c, b)| b / c),
        biaxial_over_uniaxial_lower_bound: fc.zip(fbc_lower).map(|(c, b)| b / c),
        tension_over_compression: fc.zip(ft).map(|(c, t)| t / c),
        max_mirror_difference: mirror_pairs
            .iter()
            .map(|p| p.relative_difference)
            .reduce(f64::max),
        mirror_pairs,
        complete: paths.iter().all(|p| p.reached_peak),
        paths,
    }
}

/// Mirrored pairs (θ, 90° − θ) whose both paths peaked.
fn mirror_pairs(paths: &[EnvelopePath]) -> Vec<MirrorPair> {
    let mut pairs = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        let a = wrap_degrees(p.angle);
        let b = wrap_degrees(90.0 - p.angle);
        if same_angle(a, b) || a > b {
            continue;
        }
        let Some(q) = paths.iter().skip(i + 1).find(|q| same_angle(q.angle, b)) else {
            continue;
        };
        if let (true, true, Some(t1), Some(t2)) = (
            p.reached_peak,
            q.reached_peak,
            p.peak_stress(),
            q.peak_stress(),
        ) {
            pairs.push(MirrorPair {
                angle: a,
                mirror: b,
                relative_difference: (t1 - t2).abs() / (0.5 * (t1 + t2)),
            });
        }
    }
    pairs
}

impl Study for EnvelopeStudy {
    type Report = EnvelopeReport;

    fn name(&self) -> &'static str {
        "envelope"
    }

    fn reads_series(&self) -> bool {
        true
    }

    fn members(&self) -> Result<Vec<SweepMember>, RunError> {
        let o = &self.options;
        let mut members = Vec::with_capacity(self.sets.len() * o.angles.len());
        for set in &self.sets {
            for &angle in &o.angles {
                let mut config = set.config.clone();
                config.loading.preset = Preset::Biaxial;
                config.loading.stress_angle = angle;
                config.loading.stop_fraction = o.stop_fraction;
                config.loading.final_strain = config.loading.final_strain.max(o.min_final_strain);
                members.push(SweepMember {
                    name: format!("{}-{}", set.name, angle_member(angle)),
                    config,
                });
            }
        }
        Ok(members)
    }

    fn analyse(
        &self,
        members: &[MemberResult],
        _dir: &Path,
        _progress: &mut dyn FnMut(&str),
    ) -> Result<EnvelopeReport, RunError> {
        let k = self.options.angles.len();
        let mut sets = Vec::with_capacity(self.sets.len());
        for (set, ms) in self.sets.iter().zip(members.chunks(k)) {
            let paths = self
                .options
                .angles
                .iter()
                .zip(ms)
                .map(|(&a, m)| self.path(a, m))
                .collect::<Result<Vec<_>, _>>()?;
            sets.push(envelope_set(set, paths));
        }
        Ok(EnvelopeReport {
            version: ENVELOPE_VERSION,
            angles: self.options.angles.clone(),
            stop_fraction: self.options.stop_fraction,
            min_final_strain: self.options.min_final_strain,
            sets,
            data: self.options.data.clone(),
        })
    }

    fn outputs(
        &self,
        report: &EnvelopeReport,
        _members: &[MemberResult],
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let mut files = vec![write_table(report, dir)?];
        files.extend(envelope_figures(report, dir)?);
        Ok(files)
    }

    fn lines(&self, report: &EnvelopeReport) -> Vec<String> {
        let mpa = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{:.3}", v / 1e6));
        let ratio = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
        let mut out = Vec::new();
        for s in &report.sets {
            let micro = s.model.law.micro();
            out.push(format!(
                "set {} (cohesion {} MPa, friction angle {}°, orientation {}°)",
                s.name,
                micro.cohesion / 1e6,
                micro.friction_angle,
                s.orientation
            ));
            out.push(format!(
                "{:>8}  {:>10}  {:>10}  {:>10}  {:>7}  {:>7}  note",
                "θ (°)", "peak (MPa)", "σxx (MPa)", "σyy (MPa)", "σxx/fc", "σyy/fc"
            ));
            for p in &s.paths {
                out.push(format!(
                    "{:>8}  {:>10}  {:>10}  {:>10}  {:>7}  {:>7}  {}",
                    p.angle,
                    mpa(p.peak_stress()),
                    mpa(p.stress_xx),
                    mpa(p.stress_yy),
                    ratio(p.stress_xx_over_fc),
                    ratio(p.stress_yy_over_fc),
                    p.excluded_reason
                        .as_ref()
                        .map_or(String::new(), |e| format!("no peak: {e}")),
                ));
            }
            out.push(format!(
                "f_c {} MPa, f_t {} MPa, f_bc {} MPa; f_t/f_c {}, f_bc/f_c {}{}",
                mpa(s.compressive_strength),
                mpa(s.tensile_strength),
                mpa(s.biaxial_compressive_strength),
                ratio(s.tension_over_compression),
                ratio(s.biaxial_over_uniaxial),
                s.biaxial_over_uniaxial_lower_bound
                    .map_or(String::new(), |r| format!(" (no peak; ≥ {r:.3})")),
            ));
            if let Some(m) = s.max_mirror_difference {
                out.push(format!(
                    "σxx ↔ σyy mirror difference: at most {:.1} %",
                    100.0 * m
                ));
            }
            out.push(String::new());
        }
        out
    }
}

fn write_table(report: &EnvelopeReport, dir: &Path) -> Result<PathBuf, RunError> {
    let path = dir.join("envelope.csv");
    let mut t = TableWriter::create(
        &path,
        &[
            "set",
            "angle_deg",
            "peak_stress_Pa",
            "peak_strain",
            "stress_xx_Pa",
            "stress_yy_Pa",
            "stress_xx_over_fc",
            "stress_yy_over_fc",
            "steps",
            "stop",
            "reached_peak",
        ],
    )?;
    for s in &report.sets {
        for p in &s.paths {
            let sm = p.summary.as_ref();
            t.write_record(&[
                s.name.clone(),
                format!("{}", p.angle),
                fmt_opt(p.peak_stress()),
                fmt_opt(sm.map(|s| s.peak_strain)),
                fmt_opt(p.stress_xx),
                fmt_opt(p.stress_yy),
                fmt_opt(p.stress_xx_over_fc),
                fmt_opt(p.stress_yy_over_fc),
                sm.map_or(String::new(), |s| s.steps.to_string()),
                sm.map_or("failed", |s| s.stop.name()).to_string(),
                p.reached_peak.to_string(),
            ])?;
        }
    }
    Ok(path)
}

/// One polygon per set (and the lower bounds of paths without a peak),
/// divided by `scale(set)`; sets without a scale are left out. The data
/// points over them, normalised when `normalized`.
fn envelope_plot(
    report: &EnvelopeReport,
    title: &str,
    axes: (&str, &str),
    scale: &dyn Fn(&EnvelopeSet) -> Option<(f64, String)>,
    normalized: bool,
) -> LinePlot {
    let mut plot = LinePlot::new(title, axes.0, axes.1);
    plot.equal_aspect = true;
    for s in &report.sets {
        let Some((k, label)) = scale(s) else {
            continue;
        };
        plot.series.push(Series::new(
            label,
            envelope_line(s, k),
            SeriesStyle::LineAndPoints,
        ));
        let lb = lower_bounds(s, k);
        if !lb.is_empty() {
            plot.series.push(Series::new(
                format!("{}: no peak, no failure up to this stress", s.name),
                lb,
                SeriesStyle::OpenPoints,
            ));
        }
    }
    if let Some(d) = &report.data {
        let fc = report.sets.first().and_then(|s| s.compressive_strength);
        let points = d.drawn(fc, normalized);
        if !points.is_empty() {
            plot.series
                .push(Series::new(d.label.clone(), points, SeriesStyle::Points));
        }
    }
    plot
}

fn envelope_figures(report: &EnvelopeReport, dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let mut files = Vec::new();
    let plot = envelope_plot(
        report,
        "plane-stress failure envelope (peaks of proportional paths)",
        ("σ_xx (MPa)", "σ_yy (MPa)"),
        &|s| Some((1e6, s.name.clone())),
        false,
    );
    for ext in ["png", "svg"] {
        let f = dir.join(format!("envelope.{ext}"));
        plot.save(&f)?;
        files.push(f);
    }
    let norm = envelope_plot(
        report,
        "failure envelope normalized by the uniaxial compressive strength f_c",
        ("σ_xx / f_c", "σ_yy / f_c"),
        &|s| {
            s.compressive_strength
                .map(|fc| (fc, format!("{} (f_c = {:.3} MPa)", s.name, fc / 1e6)))
        },
        true,
    );
    let f = dir.join("envelope-normalized.png");
    norm.save(&f)?;
    files.push(f);
    Ok(files)
}

/// A set name from a config file name: its stem with characters other than
/// letters, digits, `-`, `_`, `+` replaced by `_` (and a `set-` prefix for
/// names the sweep reserves).
pub fn set_name(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if name.is_empty() || name.starts_with("packing") {
        format!("set-{name}")
    } else {
        name
    }
}

/// One parameter set per config file, named by its stem (made unique),
/// each with `overrides` applied.
pub fn sets_from_files(
    paths: &[PathBuf],
    overrides: &[crate::experiment::Override],
) -> Result<Vec<ParameterSet>, RunError> {
    let mut sets: Vec<ParameterSet> = Vec::new();
    for path in paths {
        let config = RunConfig::load_with(path, overrides)?;
        let base = set_name(path);
        let mut name = base.clone();
        let mut k = 2;
        while sets.iter().any(|s| s.name == name) {
            name = format!("{base}-{k}");
            k += 1;
        }
        sets.push(ParameterSet { name, config });
    }
    Ok(sets)
}

#[cfg(feature = "cli")]
pub use args::EnvelopeArgs;

#[cfg(feature = "cli")]
mod args {
    use super::*;
    use crate::studies::{CommonArgs, StudyArgs};

    /// `pericell study envelope`.
    #[derive(Debug, clap::Args)]
    pub struct EnvelopeArgs {
        /// One config (TOML) per parameter set, named by its file stem; packing,
        /// model and orientation come from it, the path is set per angle.
        #[arg(required = true)]
        configs: Vec<PathBuf>,
        #[command(flatten)]
        common: CommonArgs,
        /// Number of equally spaced stress angles (a multiple of 8 includes 0°, 90°, 180°, 225°).
        #[arg(long, default_value_t = 16)]
        paths: usize,
        /// More paths per tension–compression quadrant, placed along the line from
        /// (f_t, 0) to (0, −f_c) where the envelope bends.
        #[arg(long, default_value_t = TENSION_COMPRESSION_PATHS)]
        tc_paths: usize,
        /// The f_t/f_c used to place the tension–compression paths.
        #[arg(long, default_value_t = STRENGTH_RATIO)]
        strength_ratio: f64,
        /// Each path stops after its peak at this fraction of it.
        #[arg(long, default_value_t = 0.9)]
        stop_fraction: f64,
        /// Each path's final_strain is at least this.
        #[arg(long, default_value_t = 1e-2)]
        min_final_strain: f64,
        /// Measured failure points to draw over the envelopes: a CSV with the
        /// header `sigma1_over_fc,sigma2_over_fc` or `sigma1_MPa,sigma2_MPa`
        /// (e.g. data/kupfer-1969-envelope.csv); their directions get paths of
        /// their own.
        #[arg(long)]
        data: Option<PathBuf>,
    }

    impl StudyArgs for EnvelopeArgs {
        type Study = EnvelopeStudy;
        fn common(&self) -> &CommonArgs {
            &self.common
        }
        fn config_file(&self) -> Option<&Path> {
            self.configs.first().map(PathBuf::as_path)
        }
        fn study(self) -> Result<EnvelopeStudy, RunError> {
            let mut options = EnvelopeOptions {
                angles: envelope_path_angles(self.paths, self.tc_paths, self.strength_ratio)?,
                stop_fraction: self.stop_fraction,
                min_final_strain: self.min_final_strain,
                data: None,
            };
            if let Some(f) = &self.data {
                options = options.with_data(EnvelopeData::read(f)?);
            }
            EnvelopeStudy::new(
                sets_from_files(&self.configs, &self.common.overrides())?,
                options,
            )
        }
    }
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

    #[test]
    fn tension_compression_paths_sample_the_line_from_ft_to_fc() {
        let ratio = 0.1;
        let a = tension_compression_angles(3, ratio).unwrap();
        assert_eq!(a.len(), 6);
        for (i, pair) in a.chunks(2).enumerate() {
            // The direction meets the line σ_xx/f_t − σ_yy/f_c = 1 at s.
            let s = (i + 1) as f64 / 4.0;
            let (sn, cs) = pair[0].to_radians().sin_cos();
            let t = 1.0 / (cs / ratio - sn);
            assert!((t * cs / ratio - s).abs() < 1e-3, "{pair:?}");
            assert!(pair[0] > 270.0 && pair[0] < 360.0);
            assert!(same_angle(pair[1], 90.0 - pair[0]));
            assert_eq!(
                pair[1],
                (pair[1] * 100.0).round() / 100.0,
                "names stay short"
            );
        }
        // 16 uniform, 6 tension–compression, 6 compression–compression.
        let all = envelope_path_angles(16, 3, ratio).unwrap();
        assert_eq!(all.len(), 28);
        assert!(all.windows(2).all(|w| w[0] < w[1]));
        assert!(tension_compression_angles(3, 0.0).is_err());
        let few = envelope_path_angles(8, 0, ratio).unwrap();
        // σ_yy/σ_xx = 0.2, 0.5, 0.8 and their mirrors.
        for a in [191.31, 206.57, 218.66, 258.69, 243.43, 231.34] {
            assert!(few.iter().any(|b| same_angle(a, *b)), "{a} in {few:?}");
        }
        assert_eq!(few.len(), 14);
    }

    fn path(angle: f64, peaked: bool) -> EnvelopePath {
        let (sn, cs) = angle.to_radians().sin_cos();
        EnvelopePath {
            angle,
            member: format!("theta-{angle}"),
            stress_xx: Some(cs * 1e6),
            stress_yy: Some(sn * 1e6),
            stress_xx_over_fc: None,
            stress_yy_over_fc: None,
            reached_peak: peaked,
            summary: None,
            excluded_reason: None,
        }
    }

    fn set(paths: Vec<EnvelopePath>) -> EnvelopeSet {
        EnvelopeSet {
            name: "s".into(),
            model: ModelConfig::default(),
            orientation: 0.0,
            compressive_strength: None,
            tensile_strength: None,
            biaxial_compressive_strength: None,
            biaxial_over_uniaxial: None,
            biaxial_over_uniaxial_lower_bound: None,
            tension_over_compression: None,
            mirror_pairs: vec![],
            max_mirror_difference: None,
            complete: paths.iter().all(|p| p.reached_peak),
            paths,
        }
    }

    /// A path without a peak breaks the line: no edge crosses its
    /// direction, the arc through 360° stays whole, and only a complete
    /// envelope is closed.
    #[test]
    fn the_envelope_is_drawn_only_between_computed_peaks() {
        let angles = [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0];
        let all = set(angles.iter().map(|a| path(*a, true)).collect());
        let arcs = envelope_arcs(&all, 1e6);
        assert_eq!(arcs.len(), 1);
        assert_eq!(arcs[0].len(), 9);
        assert_eq!(arcs[0].first(), arcs[0].last());
        let open = set(angles.iter().map(|a| path(*a, *a != 225.0)).collect());
        let arcs = envelope_arcs(&open, 1e6);
        assert_eq!(arcs.len(), 1, "one arc from 270° through 0° to 180°");
        assert_eq!(arcs[0].len(), 7);
        let (first, last) = (arcs[0][0], arcs[0][6]);
        assert!(
            (first.0 - 0.0).abs() < 1e-12 && (first.1 + 1.0).abs() < 1e-12,
            "{first:?}"
        );
        assert!(
            (last.0 + 1.0).abs() < 1e-12 && last.1.abs() < 1e-12,
            "{last:?}"
        );
        let two = set(angles
            .iter()
            .map(|a| path(*a, *a != 90.0 && *a != 225.0))
            .collect());
        let arcs = envelope_arcs(&two, 1e6);
        assert_eq!(arcs.iter().map(Vec::len).collect::<Vec<_>>(), vec![2, 4]);
        let line = envelope_line(&two, 1e6);
        assert_eq!(line.len(), 7);
        assert!(line[2].0.is_nan());
        assert_eq!(lower_bounds(&two, 1e6).len(), 2);
    }
}
