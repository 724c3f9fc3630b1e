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

use super::{drop_of, fmt_opt, spread, Study};
use crate::error::{invalid, RunError};
use crate::experiment::{load_packing, Preset, RunConfig, RunSummary};
use crate::params::PARTICLES;
use crate::sweep::{peak_row, MemberResult, SweepMember};
use pericell_io::{Figure, LinePlot, Panel, Series, SeriesStyle, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `size.json`.
pub const SIZE_VERSION: u32 = 2;

/// The size study's particle counts unless told (CLI, Python, reproduce).
pub const SIZE_PARTICLES: [usize; 4] = [500, 1000, 2000, 4000];

/// Options of the size study.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeOptions {
    /// Particle counts at the base radius. Default [`SIZE_PARTICLES`].
    pub particles: Vec<usize>,
    /// Radii (m) at the fixed cell edge of the first count; `None`: the radii
    /// giving the other counts' C/r.
    pub radii: Option<Vec<f64>>,
    /// Post-peak fraction of the peak that ends every member; `None`: the
    /// base config's `stop_fraction`, or 0.2 if that is 0.
    pub stop_fraction: Option<f64>,
}

impl Default for SizeOptions {
    fn default() -> Self {
        Self {
            particles: SIZE_PARTICLES.to_vec(),
            radii: None,
            stop_fraction: None,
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

impl SizeGroup {
    fn name(self) -> &'static str {
        match self {
            SizeGroup::FixedRadius => "fixed-radius",
            SizeGroup::FixedCell => "fixed-cell",
        }
    }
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
    /// Cross-section of the cell normal to x (m²).
    pub cross_section: Option<f64>,
    /// Damage + slip energy in the cell at the peak row (J).
    pub dissipated_at_peak: Option<f64>,
    /// … at the end (J).
    pub dissipated_at_end: Option<f64>,
    /// Post-peak energy per unit crack area G_F (J/m²).
    pub fracture_energy: Option<f64>,
    /// Its run summary (`None` when it failed).
    pub summary: Option<RunSummary>,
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
}

/// The study: a base config with a generated packing, and its members.
#[derive(Debug, Clone)]
pub struct SizeStudy {
    base: RunConfig,
    drop: f64,
    /// `(group, name, particles, radius)` per member.
    plan: Vec<(SizeGroup, String, usize, f64)>,
}

impl SizeStudy {
    /// The study of `base` with `options`; refuses unusable options.
    pub fn new(base: RunConfig, options: SizeOptions) -> Result<Self, RunError> {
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
        for &n in &options.particles {
            PARTICLES
                .check(n as f64)
                .map_err(|r| invalid(format!("{n} particles: {r}")))?;
        }
        let drop = drop_of(options.stop_fraction, base.loading.stop_fraction)?;
        let plan = plan(&options, base.packing.radius)?;
        Ok(Self { base, drop, plan })
    }
}

/// The members: the fixed-radius counts, then the fixed-cell radii.
fn plan(o: &SizeOptions, r0: f64) -> Result<Vec<(SizeGroup, String, usize, f64)>, RunError> {
    let n0 = o.particles[0];
    let radii = match &o.radii {
        Some(r) => r.clone(),
        None => o.particles[1..]
            .iter()
            .map(|&n| r0 * (n0 as f64 / n as f64).cbrt())
            .collect(),
    };
    let mut plan: Vec<_> = o
        .particles
        .iter()
        .map(|&n| (SizeGroup::FixedRadius, format!("n-{n}"), n, r0))
        .collect();
    for &r in &radii {
        if !(r.is_finite() && r > 0.0) {
            return Err(invalid(format!("radius {r} must be positive (m)")));
        }
        if (r - r0).abs() <= 1e-12 * r0 {
            continue;
        }
        let n = (n0 as f64 * (r0 / r).powi(3)).round();
        if !(50.0..=1e7).contains(&n) {
            return Err(invalid(format!(
                "radius {r} m at the cell edge of {n0} particles of radius {r0} m gives {n:.0} \
                 particles; choose a radius that gives 50 to 10 million"
            )));
        }
        let name = format!("fixed-cell-n-{n}");
        if plan.iter().any(|p| p.1 == name) {
            return Err(invalid(format!(
                "two radii give {n} particles at the fixed cell edge; give distinct radii"
            )));
        }
        plan.push((SizeGroup::FixedCell, name, n as usize, r));
    }
    Ok(plan)
}

impl SizeStudy {
    fn result(
        &self,
        plan: &(SizeGroup, String, usize, f64),
        m: &MemberResult,
    ) -> Result<SizeResult, RunError> {
        // The cell of the packing the member ran on (the shared file).
        let cell = load_packing(&m.config).ok().map(|p| p.cell().clone());
        let cell_edge = cell.as_ref().map(|c| c.volume().cbrt());
        let cross_section = cell.as_ref().map(|c| c.volume() / c.widths()[0]);
        let excluded_reason = m.short_of(self.drop);
        let w = match m.summary() {
            Some(_) => {
                let rows = m.series()?;
                peak_row(&rows)
                    .zip(rows.last())
                    .map(|(p, e)| (p.dissipated(), e.dissipated()))
            }
            None => None,
        };
        let fracture_energy = match (excluded_reason.is_none(), w, cross_section) {
            (true, Some((wp, we)), Some(a)) => Some((we - wp) / a),
            _ => None,
        };
        Ok(SizeResult {
            group: plan.0,
            member: m.name.clone(),
            particles: m.summary().map_or(plan.2, |s| s.particles),
            radius: plan.3,
            cell_edge,
            cell_over_radius: cell_edge.map(|c| c / plan.3),
            cross_section,
            dissipated_at_peak: w.map(|w| w.0),
            dissipated_at_end: w.map(|w| w.1),
            fracture_energy,
            summary: m.summary().cloned(),
            excluded_reason,
        })
    }
}

impl Study for SizeStudy {
    type Report = SizeReport;

    fn name(&self) -> &'static str {
        "size"
    }

    fn reads_series(&self) -> bool {
        true
    }

    fn members(&self) -> Result<Vec<SweepMember>, RunError> {
        Ok(self
            .plan
            .iter()
            .map(|(_, name, n, r)| {
                let mut config = self.base.clone();
                config.packing.particles = *n;
                config.packing.radius = *r;
                config.loading.stop_fraction = self.drop;
                SweepMember {
                    name: name.clone(),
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
    ) -> Result<SizeReport, RunError> {
        let results: Vec<SizeResult> = self
            .plan
            .iter()
            .zip(members)
            .map(|(p, m)| self.result(p, m))
            .collect::<Result<_, _>>()?;
        let moduli: Vec<f64> = results
            .iter()
            .filter_map(|r| r.summary.as_ref().map(|s| s.initial_modulus))
            .filter(|e| *e > 0.0)
            .collect();
        Ok(SizeReport {
            version: SIZE_VERSION,
            preset: self.base.loading.preset,
            stop_fraction: self.drop,
            base_radius: self.base.packing.radius,
            fixed_cell_particles: self.plan[0].2,
            initial_modulus_spread: spread(&moduli),
            results,
        })
    }

    fn outputs(
        &self,
        report: &SizeReport,
        members: &[MemberResult],
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let mut files = vec![write_table(report, dir)?];
        files.extend(curves_figure(report, members, dir)?);
        files.push(energy_figure(report, dir)?);
        Ok(files)
    }

    fn lines(&self, report: &SizeReport) -> Vec<String> {
        let opt = |v: Option<f64>, scale: f64, prec: usize| {
            v.map_or("—".to_string(), |v| format!("{:.prec$}", v / scale))
        };
        let sci = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4e}"));
        let mut out = vec![
            format!(
                "{}, every member stopped at {} of its peak after it; fixed cell = that of N = \
                 {} at r = {} m",
                report.preset.name(),
                report.stop_fraction,
                report.fixed_cell_particles,
                report.base_radius
            ),
            format!(
                "{:>6}  {:>10}  {:>10}  {:>7}  {:>10}  {:>11}  {:>11}  {:>12}  {:>10}  note",
                "N",
                "r (m)",
                "C (m)",
                "C/r",
                "peak (MPa)",
                "peak strain",
                "ε at 20 %",
                "diss. (J/m³)",
                "G_F (J/m²)"
            ),
        ];
        for r in &report.results {
            let s = r.summary.as_ref();
            out.push(format!(
                "{:>6}  {:>10.3e}  {:>10}  {:>7}  {:>10}  {:>11}  {:>11}  {:>12}  {:>10}  {}",
                r.particles,
                r.radius,
                sci(r.cell_edge),
                opt(r.cell_over_radius, 1.0, 2),
                opt(s.map(|s| s.peak_stress), 1e6, 4),
                sci(s.map(|s| s.peak_strain)),
                sci(s.and_then(|s| s.strain_at_20_post_peak)),
                sci(s.map(|s| s.dissipated_energy_density)),
                opt(r.fracture_energy, 1.0, 3),
                r.excluded_reason.as_deref().unwrap_or(""),
            ));
        }
        if let Some(s) = report.initial_modulus_spread {
            out.push(format!(
                "initial modulus spread  {:.2} % of the mean",
                100.0 * s
            ));
        }
        out
    }
}

fn write_table(report: &SizeReport, dir: &Path) -> Result<PathBuf, RunError> {
    let path = dir.join("size.csv");
    let mut t = TableWriter::create(
        &path,
        &[
            "group",
            "member",
            "particles",
            "radius_m",
            "cell_edge_m",
            "cell_over_radius",
            "peak_stress_Pa",
            "peak_strain",
            "strain_at_20_post_peak",
            "dissipated_energy_density_J_per_m3",
            "initial_modulus_Pa",
            "fracture_energy_J_per_m2",
            "steps",
            "stop",
        ],
    )?;
    for r in &report.results {
        let s = r.summary.as_ref();
        t.write_record(&[
            r.group.name().to_string(),
            r.member.clone(),
            r.particles.to_string(),
            format!("{:e}", r.radius),
            fmt_opt(r.cell_edge),
            fmt_opt(r.cell_over_radius),
            fmt_opt(s.map(|s| s.peak_stress)),
            fmt_opt(s.map(|s| s.peak_strain)),
            fmt_opt(s.and_then(|s| s.strain_at_20_post_peak)),
            fmt_opt(s.map(|s| s.dissipated_energy_density)),
            fmt_opt(s.map(|s| s.initial_modulus)),
            fmt_opt(r.fracture_energy),
            s.map_or(String::new(), |s| s.steps.to_string()),
            s.map_or("failed", |s| s.stop.name()).to_string(),
        ])?;
    }
    Ok(path)
}

fn curves_figure(
    report: &SizeReport,
    members: &[MemberResult],
    dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    let mut curves = LinePlot::new(
        format!(
            "{}: stress–strain curves by cell size",
            report.preset.name()
        ),
        "driving strain",
        "driving stress (MPa)",
    );
    for (r, m) in report.results.iter().zip(members) {
        if m.outcome.is_err() {
            continue;
        }
        let pts = m.drive_curve()?;
        let fixed = if r.group == SizeGroup::FixedCell {
            " (fixed C)"
        } else {
            ""
        };
        let label = match r.cell_over_radius {
            Some(q) => format!("N = {}, C/r = {q:.1}{fixed}", r.particles),
            None => format!("N = {}", r.particles),
        };
        curves.series.push(match r.group {
            SizeGroup::FixedRadius => Series::line(label, pts),
            SizeGroup::FixedCell => Series::dashed(label, pts),
        });
    }
    let mut files = Vec::new();
    for ext in ["png", "svg"] {
        let f = dir.join(format!("curves.{ext}"));
        curves.save(&f)?;
        files.push(f);
    }
    Ok(files)
}

/// `fracture-energy.png`: G_F and the peak against C/r per group.
fn energy_figure(report: &SizeReport, dir: &Path) -> Result<PathBuf, RunError> {
    let by_group = |g: SizeGroup, value: &dyn Fn(&SizeResult) -> Option<f64>| {
        let mut pts: Vec<(f64, f64)> = report
            .results
            .iter()
            .filter(|r| r.group == g)
            .filter_map(|r| Some((r.cell_over_radius?, value(r)?)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts
    };
    let x = "cell edge / particle radius C/r";
    let mut gf = LinePlot::new("post-peak energy per unit crack area", x, "G_F (J/m²)");
    let mut peak = LinePlot::new("peak strength", x, "peak stress (MPa)");
    for (g, name) in [
        (SizeGroup::FixedRadius, "fixed radius"),
        (SizeGroup::FixedCell, "fixed cell"),
    ] {
        let a = by_group(g, &|r| r.fracture_energy);
        if !a.is_empty() {
            gf.series
                .push(Series::new(name, a, SeriesStyle::LineAndPoints));
        }
        let b = by_group(g, &|r| r.summary.as_ref().map(|s| s.peak_stress / 1e6));
        if !b.is_empty() {
            peak.series
                .push(Series::new(name, b, SeriesStyle::LineAndPoints));
        }
    }
    let f = dir.join("fracture-energy.png");
    Figure::grid(1, 2, vec![Panel::from(gf), Panel::from(peak)]).save(&f)?;
    Ok(f)
}

#[cfg(feature = "cli")]
pub use args::SizeArgs;

#[cfg(feature = "cli")]
mod args {
    use super::*;
    use crate::studies::{CommonArgs, StudyArgs};

    /// `pericell study size`.
    #[derive(Debug, clap::Args)]
    pub struct SizeArgs {
        /// Base config (TOML) with a generated packing ([packing] particles/seed/radius).
        config: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
        /// Particle counts at the config's radius (the cell edge grows as N^(1/3)).
        #[arg(long, value_delimiter = ',', default_values_t = SIZE_PARTICLES)]
        particles: Vec<usize>,
        /// Radii (m) at the fixed cell edge of the first particle count; default:
        /// the radii that give the other counts' C/r.
        #[arg(long, value_delimiter = ',')]
        radii: Option<Vec<f64>>,
    }

    impl StudyArgs for SizeArgs {
        type Study = SizeStudy;
        fn common(&self) -> &CommonArgs {
            &self.common
        }
        fn config_file(&self) -> Option<&Path> {
            Some(&self.config)
        }
        fn study(self) -> Result<SizeStudy, RunError> {
            let base = self.common.config(&self.config)?;
            let options = SizeOptions {
                particles: self.particles,
                radii: self.radii,
                ..SizeOptions::default()
            };
            SizeStudy::new(base, options)
        }
    }
}
