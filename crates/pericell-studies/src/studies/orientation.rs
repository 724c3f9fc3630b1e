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
//! **Several packings.** With [`OrientationOptions::seeds`], every angle runs
//! on each of the packings generated with those seeds (the base config must
//! generate its packing), and the choice is made on the mean of the measure
//! over the packings; an angle takes part only if it reached the drop on
//! every packing. Whether the choice means anything is tested against the
//! packings' scatter, paired by packing (the same packing rotated): for
//! every other angle a, the differences d_k = D(a, k) − D(θ*, k) of the
//! measure D on packing k = 1 … n have mean d̄ and standard error
//! s_d/√n; a is *distinguishable* from the chosen θ* when d̄ > t · s_d/√n,
//! t the two-sided 95 % quantile of Student's t with n − 1 degrees of
//! freedom ([`t_quantile_95`]). The choice is `significant` when every other
//! angle is distinguishable; otherwise the angles that are not are listed
//! as `indistinguishable` — the most brittle orientation is then a range,
//! not a point. With one packing there is no scatter to test against and
//! `significant` is `None`.
//!
//! Outputs in the study folder, besides the sweep's (`sweep.json`,
//! `packing.txt`, one folder per angle — `theta-<angle>`, or
//! `seed-<seed>-theta-<angle>` with several packings — with the run's files,
//! VTK included): `orientation.csv` (one row per run), `orientation-angles.csv`
//! (one row per angle: the means over the packings, their scatter and the
//! test), `orientation.json` ([`OrientationReport`]), `curves.png`/`.svg`
//! (the stress–strain curves on the first packing), `measure.png` (dissipated
//! energy and peak stress against the angle, every packing and their mean)
//! and `cracks-theta-<angle>.png` (bonds with damage ≥ 0.5 at the end on the
//! first packing, projected on the x–y plane).

use super::{angle_member, drop_of, fmt_opt, spread, Study};
use crate::error::{invalid, RunError};
use crate::experiment::{Preset, RunConfig, RunSummary};
use crate::stats::mean_std;
use crate::sweep::{MemberResult, SweepMember};
use pericell_io::{
    read_table, BondPoint, Figure, LinePlot, Panel, Series, SeriesStyle, TableWriter,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Layout version of `orientation.json`.
pub const ORIENTATION_VERSION: u32 = 3;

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
    /// Packing seeds: every angle runs on the packing generated with each
    /// (the base config must generate its packing). Empty (the default):
    /// the base config's packing only.
    pub seeds: Vec<u64>,
}

impl Default for OrientationOptions {
    fn default() -> Self {
        Self {
            angles: angle_range(0.0, 7.5, 90.0).expect("valid range"),
            axis: [0.0, 0.0, 1.0],
            drop: None,
            crack_views: vec![0.0, 30.0, 45.0],
            seeds: Vec::new(),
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

/// One run of the study: an angle on a packing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleResult {
    /// Rotation angle (degrees).
    pub angle: f64,
    /// Packing seed (`None`: the base config's packing).
    pub seed: Option<u64>,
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
    /// Its dissipated energy density (J/m³), the mean over the packings.
    pub dissipated_energy_density: f64,
    /// Its peak stress (Pa), the mean over the packings.
    pub peak_stress: f64,
}

/// One angle over the packings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleStats {
    /// Rotation angle (degrees).
    pub angle: f64,
    /// Whether it reached the drop on every packing (takes part in the
    /// choice).
    pub included: bool,
    /// Packings on which it reached the drop.
    pub packings: usize,
    /// Mean dissipated energy density over those packings (J/m³).
    pub dissipated_mean: Option<f64>,
    /// Sample standard deviation of it over the packings (J/m³; 0 for one).
    pub dissipated_std: Option<f64>,
    /// Mean peak stress over those packings (Pa).
    pub peak_mean: Option<f64>,
    /// Mean over the packings of its dissipated energy density minus the
    /// chosen angle's on the same packing (J/m³).
    pub excess_over_chosen: Option<f64>,
    /// Standard error of that mean (J/m³).
    pub excess_standard_error: Option<f64>,
    /// Whether the excess is larger than t × its standard error (`None`
    /// with one packing, and for the chosen angle).
    pub distinguishable: Option<bool>,
}

/// The most brittle angle of one packing taken alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingChoice {
    /// Packing seed (`None`: the base config's packing).
    pub seed: Option<u64>,
    /// Its least-dissipation angle among those included (degrees).
    pub angle: Option<f64>,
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
    /// Packing seeds (empty: the base config's packing only).
    pub seeds: Vec<u64>,
    /// The most brittle orientation (least mean measure over the packings);
    /// `None` when no angle reached the drop on every packing.
    pub chosen: Option<ChosenOrientation>,
    /// Whether every other included angle is distinguishable from the
    /// chosen one by the packings' scatter; `None` with one packing.
    pub significant: Option<bool>,
    /// Included angles not distinguishable from the chosen one.
    pub indistinguishable: Vec<f64>,
    /// The two-sided 95 % Student t quantile used (n − 1 degrees of freedom).
    pub t_quantile: Option<f64>,
    /// The most brittle angle of each packing alone.
    pub chosen_per_packing: Vec<PackingChoice>,
    /// Angles excluded from the choice (short of the drop on a packing).
    pub excluded: Vec<f64>,
    /// Largest minus smallest mean peak stress over the included angles,
    /// over their mean.
    pub peak_stress_spread: Option<f64>,
    /// Per angle over the packings, in the order given.
    pub angles: Vec<AngleStats>,
    /// Per run (packing-major, angles in the order given).
    pub results: Vec<AngleResult>,
}

/// The two-sided 95 % quantile of Student's t distribution with `df`
/// degrees of freedom (standard table values; the normal 1.96 above 30).
pub fn t_quantile_95(df: usize) -> Option<f64> {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => None,
        1..=30 => Some(TABLE[df - 1]),
        _ => Some(1.96),
    }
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
        if !options.seeds.is_empty() && base.packing.file.is_some() {
            return Err(invalid(
                "packing seeds given but the base config reads its packing from a file; remove \
                 [packing] file to generate one packing per seed",
            ));
        }
        if let Some(i) =
            (1..options.seeds.len()).find(|&i| options.seeds[..i].contains(&options.seeds[i]))
        {
            return Err(invalid(format!(
                "packing seed {} appears twice",
                options.seeds[i]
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

    fn reads_series(&self) -> bool {
        true
    }

    fn members(&self) -> Result<Vec<SweepMember>, RunError> {
        let mut out = Vec::new();
        for seed in self.packings() {
            for &angle in &self.options.angles {
                let mut config = self.base.clone();
                if let Some(s) = seed {
                    config.packing.seed = s;
                }
                config.loading.orientation = angle;
                config.loading.rotation_axis = self.options.axis;
                config.loading.stop_fraction = self.drop;
                config.output.vtk = true;
                let name = match seed {
                    Some(s) => format!("seed-{s}-{}", angle_member(angle)),
                    None => angle_member(angle),
                };
                out.push(SweepMember { name, config });
            }
        }
        Ok(out)
    }

    fn analyse(
        &self,
        members: &[MemberResult],
        _dir: &Path,
        _progress: &mut dyn FnMut(&str),
    ) -> Result<OrientationReport, RunError> {
        let packings = self.packings();
        let n_angles = self.options.angles.len();
        let results: Vec<AngleResult> = members
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let reason = m.short_of(self.drop);
                AngleResult {
                    angle: self.options.angles[i % n_angles],
                    seed: packings[i / n_angles],
                    member: m.name.clone(),
                    summary: m.summary().cloned(),
                    included: reason.is_none(),
                    excluded_reason: reason,
                }
            })
            .collect();
        let measures: Vec<Option<(f64, f64)>> = results
            .iter()
            .map(|r| {
                let s = r.summary.as_ref().filter(|_| r.included)?;
                Some((s.dissipated_energy_density, s.peak_stress))
            })
            .collect();
        let choice = Choice::of(&self.options.angles, &measures, packings.len());
        let peaks: Vec<f64> = choice
            .angles
            .iter()
            .filter(|a| a.included)
            .filter_map(|a| a.peak_mean)
            .collect();
        Ok(OrientationReport {
            version: ORIENTATION_VERSION,
            preset: self.base.loading.preset,
            rotation_axis: self.options.axis,
            measure: MEASURE.to_string(),
            drop: self.drop,
            seeds: self.options.seeds.clone(),
            chosen: choice.chosen,
            significant: choice.significant,
            indistinguishable: choice.indistinguishable,
            t_quantile: choice.t,
            chosen_per_packing: packings
                .iter()
                .enumerate()
                .map(|(k, &seed)| PackingChoice {
                    seed,
                    // The same choice on this packing's runs alone.
                    angle: Choice::of(
                        &self.options.angles,
                        &measures[k * n_angles..(k + 1) * n_angles],
                        1,
                    )
                    .chosen
                    .map(|c| c.angle),
                })
                .collect(),
            excluded: choice
                .angles
                .iter()
                .filter(|a| !a.included)
                .map(|a| a.angle)
                .collect(),
            peak_stress_spread: spread(&peaks),
            angles: choice.angles,
            results,
        })
    }

    fn outputs(
        &self,
        report: &OrientationReport,
        members: &[MemberResult],
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let mut files = vec![write_table(report, dir)?, write_angle_table(report, dir)?];
        files.extend(curves_figure(report, members, dir)?);
        files.push(measure_figure(report, dir)?);
        files.extend(self.crack_views(members, dir)?);
        Ok(files)
    }

    fn lines(&self, r: &OrientationReport) -> Vec<String> {
        let mut out = vec![format!(
            "{}, axis {:?}, every member stopped at {} of its peak after it{}",
            r.preset.name(),
            r.rotation_axis,
            r.drop,
            match r.seeds.len() {
                0 => String::new(),
                n => format!(", {n} packings (seeds {:?})", r.seeds),
            }
        )];
        if r.seeds.len() > 1 {
            out.extend(angle_lines(r));
        } else {
            out.extend(run_lines(r));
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
        match (r.significant, r.indistinguishable.is_empty()) {
            (Some(true), _) => out.push(
                "significant     yes: every other angle dissipates more, beyond the packings' \
                 scatter"
                    .into(),
            ),
            (Some(false), _) => out.push(format!(
                "significant     no: within the packings' scatter of the chosen angle: {:?}°",
                r.indistinguishable
            )),
            (None, _) => {}
        }
        if r.chosen_per_packing.len() > 1 {
            let per: Vec<String> = r
                .chosen_per_packing
                .iter()
                .map(|c| {
                    format!(
                        "seed {}: {}",
                        c.seed.map_or("base".into(), |s| s.to_string()),
                        c.angle.map_or("—".into(), |a| format!("{a}°"))
                    )
                })
                .collect();
            out.push(format!("per packing     {}", per.join(", ")));
        }
        if let Some(s) = r.peak_stress_spread {
            out.push(format!(
                "peak spread     {:.2} % of the mean peak",
                100.0 * s
            ));
        }
        out
    }
}

/// The terminal table of a one-packing study: one line per run.
fn run_lines(r: &OrientationReport) -> Vec<String> {
    let mut out = vec![format!(
        "{:>8}  {:>10}  {:>11}  {:>16}  {:>8}  note",
        "θ (°)", "peak (MPa)", "peak strain", "dissipated (J/m³)", "steps"
    )];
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
    out
}

/// The terminal table of a study on several packings: one line per angle.
fn angle_lines(r: &OrientationReport) -> Vec<String> {
    let mut out = vec![format!(
        "{:>8}  {:>10}  {:>16}  {:>12}  {:>22}  note",
        "θ (°)", "peak (MPa)", "dissipated (J/m³)", "± (packings)", "excess over chosen ± SE"
    )];
    let e = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:.4e}"));
    for a in &r.angles {
        let note = if r.chosen.as_ref().is_some_and(|c| c.angle == a.angle) {
            "◀ most brittle".to_string()
        } else if !a.included {
            format!("excluded: reached the drop on {} packings", a.packings)
        } else if a.distinguishable == Some(false) {
            "within scatter".to_string()
        } else {
            String::new()
        };
        out.push(format!(
            "{:>8}  {:>10}  {:>16}  {:>12}  {:>22}  {note}",
            a.angle,
            a.peak_mean
                .map_or("—".into(), |p| format!("{:.4}", p / 1e6)),
            e(a.dissipated_mean),
            e(a.dissipated_std),
            match (a.excess_over_chosen, a.excess_standard_error) {
                (Some(x), Some(se)) => format!("{x:.3e} ± {se:.2e}"),
                (Some(x), None) => format!("{x:.3e}"),
                _ => "—".into(),
            },
        ));
    }
    out
}

/// The choice over the packings and its test against their scatter.
struct Choice {
    angles: Vec<AngleStats>,
    chosen: Option<ChosenOrientation>,
    significant: Option<bool>,
    indistinguishable: Vec<f64>,
    t: Option<f64>,
}

impl Choice {
    /// From the measures (dissipated energy density, peak stress) of the
    /// runs that reached the drop, packing-major with `angles` per packing,
    /// on `n` packings.
    fn of(angles: &[f64], measures: &[Option<(f64, f64)>], n: usize) -> Self {
        let runs = |j: usize| (0..n).map(move |k| measures[k * angles.len() + j]);
        let mut stats: Vec<AngleStats> = (0..angles.len())
            .map(|j| {
                let m: Vec<(f64, f64)> = runs(j).flatten().collect();
                let d: Vec<f64> = m.iter().map(|v| v.0).collect();
                let p: Vec<f64> = m.iter().map(|v| v.1).collect();
                let (dm, ds) = (!d.is_empty()).then(|| mean_std(&d)).unzip();
                AngleStats {
                    angle: angles[j],
                    included: m.len() == n,
                    packings: m.len(),
                    dissipated_mean: dm,
                    dissipated_std: ds,
                    peak_mean: (!p.is_empty()).then(|| mean_std(&p).0),
                    excess_over_chosen: None,
                    excess_standard_error: None,
                    distinguishable: None,
                }
            })
            .collect();
        // The least mean among the included; the first wins ties.
        let best =
            (0..angles.len())
                .filter(|&j| stats[j].included)
                .fold(None, |b: Option<usize>, j| match b {
                    Some(b) if stats[b].dissipated_mean <= stats[j].dissipated_mean => Some(b),
                    _ => Some(j),
                });
        let t = t_quantile_95(n.saturating_sub(1));
        let Some(c) = best else {
            return Self {
                angles: stats,
                chosen: None,
                significant: None,
                indistinguishable: vec![],
                t,
            };
        };
        let chosen_values: Vec<f64> = runs(c).flatten().map(|v| v.0).collect();
        for (j, a) in stats.iter_mut().enumerate() {
            if !a.included {
                continue;
            }
            let d: Vec<f64> = runs(j)
                .flatten()
                .zip(&chosen_values)
                .map(|(v, c)| v.0 - c)
                .collect();
            let (mean, sd) = mean_std(&d);
            a.excess_over_chosen = Some(mean);
            if let (Some(t), true) = (t, j != c) {
                let se = sd / (n as f64).sqrt();
                a.excess_standard_error = Some(se);
                a.distinguishable = Some(mean > t * se);
            }
        }
        let indistinguishable: Vec<f64> = stats
            .iter()
            .filter(|a| a.distinguishable == Some(false))
            .map(|a| a.angle)
            .collect();
        Self {
            chosen: Some(ChosenOrientation {
                angle: stats[c].angle,
                dissipated_energy_density: stats[c].dissipated_mean.expect("included"),
                peak_stress: stats[c].peak_mean.expect("included"),
            }),
            significant: t.map(|_| indistinguishable.is_empty()),
            indistinguishable,
            angles: stats,
            t,
        }
    }
}

impl OrientationStudy {
    /// The packings: one per seed, or the base config's.
    fn packings(&self) -> Vec<Option<u64>> {
        if self.options.seeds.is_empty() {
            vec![None]
        } else {
            self.options.seeds.iter().map(|&s| Some(s)).collect()
        }
    }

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
            "seed",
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
            r.seed.map_or(String::new(), |s| s.to_string()),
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

fn write_angle_table(report: &OrientationReport, dir: &Path) -> Result<PathBuf, RunError> {
    let path = dir.join("orientation-angles.csv");
    let mut t = TableWriter::create(
        &path,
        &[
            "angle_deg",
            "included",
            "packings",
            "peak_stress_mean_Pa",
            "dissipated_mean_J_per_m3",
            "dissipated_std_J_per_m3",
            "excess_over_chosen_J_per_m3",
            "excess_standard_error_J_per_m3",
            "distinguishable",
        ],
    )?;
    for a in &report.angles {
        t.write_record(&[
            format!("{}", a.angle),
            a.included.to_string(),
            a.packings.to_string(),
            fmt_opt(a.peak_mean),
            fmt_opt(a.dissipated_mean),
            fmt_opt(a.dissipated_std),
            fmt_opt(a.excess_over_chosen),
            fmt_opt(a.excess_standard_error),
            a.distinguishable.map_or(String::new(), |d| d.to_string()),
        ])?;
    }
    Ok(path)
}

fn curves_figure(
    report: &OrientationReport,
    members: &[MemberResult],
    dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    let first = report.results.first().and_then(|r| r.seed);
    let mut curves = LinePlot::new(
        format!(
            "{}: stress–strain curves by cell orientation{}",
            report.preset.name(),
            first.map_or(String::new(), |s| format!(" (packing seed {s})"))
        ),
        "driving strain",
        "driving stress (MPa)",
    );
    let first_packing = report
        .results
        .iter()
        .zip(members)
        .take_while(|(r, _)| r.seed == first);
    for (r, m) in first_packing {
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

/// `measure.png`: dissipated energy and peak stress against the angle: the
/// mean over the packings (with several, every packing as points too).
fn measure_figure(report: &OrientationReport, dir: &Path) -> Result<PathBuf, RunError> {
    let several = report.seeds.len() > 1;
    let mut energy = LinePlot::new(
        "dissipated energy up to the post-peak drop",
        "orientation θ (°)",
        "damage + slip (kJ/m³)",
    )
    .with_series(Series::new(
        if several {
            "mean over packings"
        } else {
            "reached the drop"
        },
        report
            .angles
            .iter()
            .filter(|a| a.included)
            .filter_map(|a| Some((a.angle, a.dissipated_mean? / 1e3)))
            .collect(),
        SeriesStyle::LineAndPoints,
    ));
    let mut peak = LinePlot::new("peak strength", "orientation θ (°)", "peak stress (MPa)")
        .with_series(Series::new(
            if several { "mean over packings" } else { "" },
            report
                .angles
                .iter()
                .filter_map(|a| Some((a.angle, a.peak_mean? / 1e6)))
                .collect(),
            SeriesStyle::LineAndPoints,
        ));
    if several {
        for &seed in &report.seeds {
            let runs = || {
                report
                    .results
                    .iter()
                    .filter(move |r| r.seed == Some(seed) && r.included)
                    .filter_map(|r| Some((r.angle, r.summary.as_ref()?)))
            };
            let label = format!("seed {seed}");
            energy.series.push(Series::points(
                label.clone(),
                runs()
                    .map(|(a, s)| (a, s.dissipated_energy_density / 1e3))
                    .collect(),
            ));
            peak.series.push(Series::points(
                label,
                runs().map(|(a, s)| (a, s.peak_stress / 1e6)).collect(),
            ));
        }
    }
    if let Some(c) = &report.chosen {
        energy.series.push(Series::points(
            "most brittle",
            vec![(c.angle, c.dissipated_energy_density / 1e3)],
        ));
    }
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
        /// Run every angle on the packings generated with these seeds (e.g. 1,2,3)
        /// and test the choice against their scatter; the config must generate
        /// its packing.
        #[arg(long, value_delimiter = ',')]
        seeds: Vec<u64>,
    }

    impl StudyArgs for OrientationArgs {
        type Study = OrientationStudy;
        fn common(&self) -> &CommonArgs {
            &self.common
        }
        fn config_file(&self) -> Option<&Path> {
            Some(&self.config)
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
                seeds: self.seeds,
                ..OrientationOptions::default()
            };
            OrientationStudy::new(base, options)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Measures of three angles on three packings, packing-major: angle 0
    /// dissipates `d0 + noise`, angle 1 `d1 + noise`, angle 2 `d2 + noise`,
    /// with a packing offset common to all angles.
    fn measures(d: [f64; 3], noise: [[f64; 3]; 3]) -> Vec<Option<(f64, f64)>> {
        let offset = [0.0, 300.0, -200.0];
        (0..3)
            .flat_map(|k| (0..3).map(move |j| Some((d[j] + offset[k] + noise[k][j], 5e6))))
            .collect()
    }

    #[test]
    fn a_clear_minimum_is_significant_despite_the_packing_offsets() {
        // The packings differ by 500 J/m³, more than the angles, but the
        // comparison is paired: angle 1 is lower on every packing.
        let noise = [[0.0, 5.0, -5.0], [3.0, -2.0, 4.0], [-4.0, 1.0, 2.0]];
        let c = Choice::of(
            &[0.0, 30.0, 60.0],
            &measures([1000.0, 900.0, 1100.0], noise),
            3,
        );
        assert_eq!(c.chosen.as_ref().unwrap().angle, 30.0);
        assert_eq!(c.significant, Some(true));
        assert!(c.indistinguishable.is_empty());
        assert_eq!(c.t, Some(4.303));
        let a0 = &c.angles[0];
        assert!((a0.excess_over_chosen.unwrap() - 100.0).abs() < 10.0);
        assert!(
            a0.dissipated_std.unwrap() > 200.0,
            "the packing offsets show in the std"
        );
    }

    #[test]
    fn differences_within_the_scatter_are_not_significant() {
        let noise = [
            [0.0, 60.0, -50.0],
            [-70.0, -40.0, 80.0],
            [40.0, 30.0, -60.0],
        ];
        let c = Choice::of(
            &[0.0, 30.0, 60.0],
            &measures([1000.0, 990.0, 1500.0], noise),
            3,
        );
        assert_eq!(c.significant, Some(false));
        let chosen = c.chosen.unwrap().angle;
        let other = if chosen == 0.0 { 30.0 } else { 0.0 };
        assert_eq!(c.indistinguishable, vec![other]);
        assert_eq!(c.angles[2].distinguishable, Some(true));
    }

    #[test]
    fn one_packing_chooses_without_a_verdict_and_exclusions_hold() {
        let m = vec![Some((10.0, 1.0)), None, Some((5.0, 1.0)), Some((5.0, 2.0))];
        let c = Choice::of(&[0.0, 15.0, 30.0, 45.0], &m, 1);
        // The first of equal minima wins; the angle short of the drop is out.
        assert_eq!(c.chosen.unwrap().angle, 30.0);
        assert_eq!(c.significant, None);
        assert!(!c.angles[1].included);
        assert_eq!(t_quantile_95(0), None);
        assert_eq!(t_quantile_95(100), Some(1.96));
    }
}
