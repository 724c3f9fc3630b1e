//! The size study (paper §5, Fig. 9a): the base config's path (uniaxial
//! tension in the paper) on generated cells of several sizes, to separate
//! the influence of the cell edge C and the particle radius r.
//!
//! **Members.** Two groups, each member on its own generated packing (same
//! seed, polydispersity and compaction as the base config; members asking
//! for identical generation settings share one packing through the sweep):
//!
//! - *fixed radius* (`n-<N>`): the base radius r₀ and each particle count N
//!   of [`SizeOptions::particles`] (default 500, 1000, 2000, 4000); the cell
//!   edge grows as C ∝ N^(1/3) r₀;
//! - *fixed cell* (`fixed-cell-n-<N>`): the cell edge C₀ of the first count
//!   N₀ at r₀, and each radius r of [`SizeOptions::radii`], with N =
//!   round(N₀ (r₀/r)³) particles so that C stays C₀. By default the radii
//!   are r₀ (N₀/N)^(1/3) for the other counts N, which gives the fixed-cell
//!   members exactly the C/r of the fixed-radius ones: if the response
//!   depends on C/r only (paper: "influenced by the relative size of
//!   particles with respect to the cell size rather than by the absolute
//!   particle size"), the two groups' stress–strain curves coincide at equal
//!   C/r. A radius equal to r₀ is skipped (it is the member `n-<N₀>`).
//!
//! **Measures.** Per member: N, r, C (the cube root of the cell volume of
//! its packing), C/r, the peak stress and strain, the strain where the
//! stress fell to 20 % of the peak after it, the dissipated energy density
//! (damage + slip per unit volume up to the stop), the initial modulus (the
//! elastic branch, expected size-independent), and the post-peak energy per
//! unit crack area
//!
//! G_F = (W_d(end) − W_d(peak)) / A,
//!
//! with W_d the energy dissipated by damage and slip in the whole cell (J,
//! `damage_dissipation + plastic_work` of `series.csv`) at the last row and
//! at the row of the peak, and A the cross-section of the cell normal to x
//! (cell volume over the distance between its x faces; C² for a cube). This
//! assumes that one crack crosses the cell normal to the load — true for the
//! unrotated cell in tension, where the crack runs along a cell face; in a
//! rotated cell or under compression or shear the crack is longer or
//! several, and G_F is then an energy per unit cell cross-section only. G_F
//! is counted up to the stop (`stop_fraction` of the peak after it), not to
//! full separation, so compare members stopped by the same rule. A member
//! that never reached the stop or failed is reported and has no G_F.
//!
//! Outputs in the study folder, besides the sweep's: `size.csv`, `size.json`
//! ([`SizeReport`]), `curves.png`/`.svg` (all stress–strain curves, labelled
//! by N and C/r) and `fracture-energy.png` (G_F and the peak stress against
//! C/r, one series per group).

use crate::config::{Preset, RunConfig};
use crate::orientation::{drive_curve, read_csv_columns};
use crate::run::{load_packing, RunError, StopReason};
use crate::sweep::{run_sweep, SweepMember, SweepOptions, SweepProgress};
use pericell_io::{write_json, Figure, LinePlot, Panel, Series, SeriesStyle, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `size.json`.
pub const SIZE_VERSION: u32 = 1;

/// Options of the size study.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeOptions {
    /// Particle counts at the base radius. Default 500, 1000, 2000, 4000.
    pub particles: Vec<usize>,
    /// Radii (m) at the fixed cell edge of the first count; `None`: the radii
    /// giving the other counts' C/r.
    pub radii: Option<Vec<f64>>,
    /// Post-peak fraction of the peak that ends every member; `None`: the
    /// base config's `stop_fraction`, or 0.2 if that is 0.
    pub stop_fraction: Option<f64>,
    /// How the sweep runs its members.
    pub sweep: SweepOptions,
}

impl Default for SizeOptions {
    fn default() -> Self {
        Self {
            particles: vec![500, 1000, 2000, 4000],
            radii: None,
            stop_fraction: None,
            sweep: SweepOptions::default(),
        }
    }
}

/// Which group a member belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SizeGroup {
    /// The base radius, varying N (and C).
    FixedRadius,
    /// The cell edge of the first count, varying r (and N).
    FixedCell,
}

/// One member of the size study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SizeResult {
    /// Its group.
    pub group: SizeGroup,
    /// Sweep member (folder) name.
    pub member: String,
    /// Particles.
    pub particles: usize,
    /// Mean particle radius r (m).
    pub radius: f64,
    /// Cell edge C: cube root of the cell volume (m); `None` if it failed
    /// before a packing existed.
    pub cell_edge: Option<f64>,
    /// C / r.
    pub cell_over_radius: Option<f64>,
    /// Peak driving stress (Pa).
    pub peak_stress: Option<f64>,
    /// Driving strain at the peak.
    pub peak_strain: Option<f64>,
    /// Driving strain where the stress first fell to 20 % of the peak.
    pub strain_at_20_post_peak: Option<f64>,
    /// Damage + slip energy per unit volume up to the stop (J/m³).
    pub dissipated_energy_density: Option<f64>,
    /// Initial secant modulus (Pa).
    pub initial_modulus: Option<f64>,
    /// Damage + slip energy in the cell at the peak row (J).
    pub dissipated_at_peak: Option<f64>,
    /// … at the end (J).
    pub dissipated_at_end: Option<f64>,
    /// Cross-section of the cell normal to x (m²).
    pub cross_section: Option<f64>,
    /// Post-peak energy per unit crack area G_F (J/m²).
    pub fracture_energy: Option<f64>,
    /// Steps run.
    pub steps: Option<u64>,
    /// Why it stopped.
    pub stop: Option<StopReason>,
    /// Why it has no G_F (it did not reach the stop, or failed).
    pub excluded_reason: Option<String>,
}

/// `size.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SizeReport {
    /// Layout version ([`SIZE_VERSION`]).
    pub version: u32,
    /// Path preset of the base config.
    pub preset: Preset,
    /// Post-peak fraction that ended every member.
    pub stop_fraction: f64,
    /// Base radius r₀ (m).
    pub base_radius: f64,
    /// Particle count N₀ whose cell edge the fixed-cell group keeps.
    pub fixed_cell_particles: usize,
    /// (max − min)/mean of the initial moduli over the members that ran.
    pub initial_modulus_spread: Option<f64>,
    /// Per member: the fixed-radius group in the order given, then the
    /// fixed-cell group.
    pub results: Vec<SizeResult>,
    /// Files written by the study itself (not the members').
    pub files: Vec<PathBuf>,
}

fn invalid(reason: impl Into<String>) -> RunError {
    RunError::InvalidStudy {
        reason: reason.into(),
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:e}"))
}

/// Dissipated energy (J) at the row with the largest driving stress and at
/// the last row of `series.csv`.
fn dissipated_at_peak_and_end(series: &Path) -> Result<Option<(f64, f64)>, RunError> {
    let c = read_csv_columns(
        series,
        &["drive_stress", "damage_dissipation", "plastic_work"],
    )?;
    let n = c[0].len();
    let Some(peak) = (0..n).max_by(|&a, &b| c[0][a].total_cmp(&c[0][b])) else {
        return Ok(None);
    };
    let w = |i: usize| c[1][i] + c[2][i];
    Ok(Some((w(peak), w(n - 1))))
}

/// Run the size study of `base` into `dir`, resuming finished members.
/// `progress` reports members done over members in all.
pub fn run_size_study(
    base: &RunConfig,
    options: &SizeOptions,
    dir: &Path,
    progress: &mut (dyn FnMut(&SweepProgress) + Send),
) -> Result<SizeReport, RunError> {
    if base.packing.file.is_some() {
        return Err(invalid(
            "the size study generates its packings: give a config whose [packing] has \
             particles/seed/radius and no `file`",
        ));
    }
    if base.loading.preset == Preset::Hydrostatic {
        return Err(invalid(
            "a hydrostatic path has no post-peak drop; use tension (the paper's case), \
             compression or shear",
        ));
    }
    if options.particles.is_empty() {
        return Err(invalid("no particle counts given"));
    }
    if let Some(n) = options.particles.iter().find(|n| **n < 50) {
        return Err(invalid(format!("{n} particles: use at least 50")));
    }
    let r0 = base.packing.radius;
    let n0 = options.particles[0];
    let radii = match &options.radii {
        Some(r) => r.clone(),
        None => options.particles[1..]
            .iter()
            .map(|&n| r0 * (n0 as f64 / n as f64).cbrt())
            .collect(),
    };
    if let Some(r) = radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(invalid(format!("radius {r} must be positive (m)")));
    }
    let drop = options
        .stop_fraction
        .unwrap_or(if base.loading.stop_fraction > 0.0 {
            base.loading.stop_fraction
        } else {
            0.2
        });
    if !(drop > 0.0 && drop < 1.0) {
        return Err(invalid(format!("post-peak drop {drop} must be in (0, 1)")));
    }

    let mut members = Vec::new();
    let mut groups = Vec::new();
    let member = |name: String, n: usize, r: f64| {
        let mut config = base.clone();
        config.packing.particles = n;
        config.packing.radius = r;
        config.loading.stop_fraction = drop;
        SweepMember { name, config }
    };
    for &n in &options.particles {
        members.push(member(format!("n-{n}"), n, r0));
        groups.push(SizeGroup::FixedRadius);
    }
    for &r in &radii {
        if (r - r0).abs() <= 1e-12 * r0 {
            continue;
        }
        let n = (n0 as f64 * (r0 / r).powi(3)).round() as usize;
        if n < 50 {
            return Err(invalid(format!(
                "radius {r} m at the cell edge of {n0} particles of radius {r0} m leaves {n} \
                 particles; use at least 50"
            )));
        }
        if n > 10_000_000 {
            return Err(invalid(format!(
                "radius {r} m at the cell edge of {n0} particles of radius {r0} m needs {n} \
                 particles; use a larger radius"
            )));
        }
        let name = format!("fixed-cell-n-{n}");
        if members.iter().any(|m| m.name == name) {
            return Err(invalid(format!(
                "two radii give {n} particles at the fixed cell edge; give distinct radii"
            )));
        }
        members.push(member(name, n, r));
        groups.push(SizeGroup::FixedCell);
    }
    let sweep = run_sweep(&members, dir, &options.sweep, progress)?;
    if sweep.members.iter().all(|m| m.outcome.is_err()) {
        let first = sweep
            .members
            .into_iter()
            .next()
            .expect("at least one member");
        return Err(first.outcome.expect_err("all failed"));
    }

    let mut results = Vec::with_capacity(members.len());
    for ((m, spec), &group) in sweep.members.iter().zip(&members).zip(&groups) {
        let n = spec.config.packing.particles;
        let r = spec.config.packing.radius;
        // The cell of the packing the member ran on (the shared file).
        let cell = load_packing(&m.config).ok().map(|p| p.cell().clone());
        let cell_edge = cell.as_ref().map(|c| c.volume().cbrt());
        let cross_section = cell.as_ref().map(|c| c.volume() / c.widths()[0]);
        let base_result = SizeResult {
            group,
            member: m.name.clone(),
            particles: n,
            radius: r,
            cell_edge,
            cell_over_radius: cell_edge.map(|c| c / r),
            peak_stress: None,
            peak_strain: None,
            strain_at_20_post_peak: None,
            dissipated_energy_density: None,
            initial_modulus: None,
            dissipated_at_peak: None,
            dissipated_at_end: None,
            cross_section,
            fracture_energy: None,
            steps: None,
            stop: None,
            excluded_reason: None,
        };
        let res = match &m.outcome {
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
                let w = dissipated_at_peak_and_end(&m.dir.join("series.csv"))?;
                let fracture_energy = match (reason.is_none(), w, cross_section) {
                    (true, Some((wp, we)), Some(a)) => Some((we - wp) / a),
                    _ => None,
                };
                SizeResult {
                    particles: s.particles,
                    peak_stress: Some(s.peak_stress),
                    peak_strain: Some(s.peak_strain),
                    strain_at_20_post_peak: s.strain_at_20_post_peak,
                    dissipated_energy_density: Some(s.dissipated_energy_density),
                    initial_modulus: Some(s.initial_modulus),
                    dissipated_at_peak: w.map(|w| w.0),
                    dissipated_at_end: w.map(|w| w.1),
                    fracture_energy,
                    steps: Some(s.steps),
                    stop: Some(s.stop),
                    excluded_reason: reason,
                    ..base_result
                }
            }
            Err(e) => SizeResult {
                excluded_reason: Some(format!("failed: {e}")),
                ..base_result
            },
        };
        results.push(res);
    }
    let moduli: Vec<f64> = results
        .iter()
        .filter_map(|r| r.initial_modulus)
        .filter(|e| *e > 0.0)
        .collect();
    let initial_modulus_spread = (!moduli.is_empty()).then(|| {
        let max = moduli.iter().cloned().fold(f64::MIN, f64::max);
        let min = moduli.iter().cloned().fold(f64::MAX, f64::min);
        (max - min) / (moduli.iter().sum::<f64>() / moduli.len() as f64)
    });

    let mut files = Vec::new();
    let csv_path = dir.join("size.csv");
    let mut t = TableWriter::create(
        &csv_path,
        &[
            "group",
            "member",
            "particles",
            "radius",
            "cell_edge",
            "cell_over_radius",
            "peak_stress",
            "peak_strain",
            "strain_at_20_post_peak",
            "dissipated_energy_density",
            "initial_modulus",
            "fracture_energy",
            "steps",
            "stop",
        ],
    )?;
    for r in &results {
        t.write_record(&[
            match r.group {
                SizeGroup::FixedRadius => "fixed-radius".to_string(),
                SizeGroup::FixedCell => "fixed-cell".to_string(),
            },
            r.member.clone(),
            r.particles.to_string(),
            format!("{:e}", r.radius),
            fmt_opt(r.cell_edge),
            fmt_opt(r.cell_over_radius),
            fmt_opt(r.peak_stress),
            fmt_opt(r.peak_strain),
            fmt_opt(r.strain_at_20_post_peak),
            fmt_opt(r.dissipated_energy_density),
            fmt_opt(r.initial_modulus),
            fmt_opt(r.fracture_energy),
            r.steps.map_or(String::new(), |s| s.to_string()),
            r.stop.map_or("failed".to_string(), |s| {
                serde_json::to_value(s)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default()
            }),
        ])?;
    }
    files.push(csv_path);

    let mut curves = LinePlot::new(
        format!(
            "{:?}: stress–strain curves by cell size",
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
        let label = match (r.group, r.cell_over_radius) {
            (SizeGroup::FixedRadius, Some(q)) => format!("N = {}, C/r = {q:.1}", r.particles),
            (SizeGroup::FixedCell, Some(q)) => {
                format!("N = {}, C/r = {q:.1} (fixed C)", r.particles)
            }
            _ => format!("N = {}", r.particles),
        };
        let series = match r.group {
            SizeGroup::FixedRadius => Series::line(label, pts),
            SizeGroup::FixedCell => Series::dashed(label, pts),
        };
        curves.series.push(series);
    }
    for ext in ["png", "svg"] {
        let f = dir.join(format!("curves.{ext}"));
        curves.save(&f)?;
        files.push(f);
    }

    let by_group = |g: SizeGroup, value: &dyn Fn(&SizeResult) -> Option<f64>| {
        let mut pts: Vec<(f64, f64)> = results
            .iter()
            .filter(|r| r.group == g)
            .filter_map(|r| Some((r.cell_over_radius?, value(r)?)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts
    };
    let mut gf = LinePlot::new(
        "post-peak energy per unit crack area",
        "cell edge / particle radius C/r",
        "G_F (J/m²)",
    );
    let mut peak = LinePlot::new(
        "peak strength",
        "cell edge / particle radius C/r",
        "peak stress (MPa)",
    );
    for (g, name) in [
        (SizeGroup::FixedRadius, "fixed radius"),
        (SizeGroup::FixedCell, "fixed cell"),
    ] {
        let a = by_group(g, &|r| r.fracture_energy);
        if !a.is_empty() {
            gf.series
                .push(Series::new(name, a, SeriesStyle::LineAndPoints));
        }
        let b = by_group(g, &|r| r.peak_stress.map(|p| p / 1e6));
        if !b.is_empty() {
            peak.series
                .push(Series::new(name, b, SeriesStyle::LineAndPoints));
        }
    }
    let f = dir.join("fracture-energy.png");
    Figure::grid(1, 2, vec![Panel::from(gf), Panel::from(peak)]).save(&f)?;
    files.push(f);

    let mut report = SizeReport {
        version: SIZE_VERSION,
        preset: base.loading.preset,
        stop_fraction: drop,
        base_radius: r0,
        fixed_cell_particles: n0,
        initial_modulus_spread,
        results,
        files,
    };
    let json = dir.join("size.json");
    report.files.push(json.clone());
    write_json(&json, &report)?;
    Ok(report)
}
