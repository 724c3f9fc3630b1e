//! The calibration's outputs: the summary (targets against achieved values
//! with their scatter over the seeds), `calibrated.toml`, the figures and
//! `report.html`.

use super::{
    Achieved, CalibrationSummary, CellKind, CellResult, EvaluationRecord, Limit, MicroParameters,
    Orientations, Quantity, StageSummary, TargetValue, TargetsFile, CALIBRATION_VERSION,
};
use crate::envelope::{envelope_polygon, EnvelopeReport};
use crate::orientation::drive_curve;
use crate::reproduce::esc;
use crate::run::RunError;
use crate::stats::mean_std;
use pericell_io::{write_text_atomic, Figure, LinePlot, Panel, Series, SeriesStyle};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn achieved(per_seed: Vec<Option<f64>>, target: f64, tol: f64, absolute: bool) -> Achieved {
    let vals: Vec<f64> = per_seed.iter().flatten().copied().collect();
    let (mean, std) = if vals.is_empty() {
        (None, None)
    } else {
        let (m, s) = mean_std(&vals);
        (Some(m), Some(s))
    };
    let error = mean.map(|m| {
        if absolute {
            m - target
        } else {
            (m - target) / target
        }
    });
    Achieved {
        calibration_packing: per_seed.first().copied().flatten(),
        mean,
        std,
        per_seed,
        error,
        within_tolerance: error.is_some_and(|e| e.abs() <= tol),
        lower_bound: false,
    }
}

/// Build the summary from the final cells of every seed.
#[allow(clippy::too_many_arguments)]
pub(super) fn summarize(
    t: &TargetsFile,
    p: &MicroParameters,
    statics: &[(f64, f64)],
    final_cells: &[CellResult],
    infeasible: &[Quantity],
    limits: Vec<Limit>,
    orientation: Orientations,
    stages: Vec<StageSummary>,
    evaluations: usize,
    cell_runs: usize,
    cell_size: f64,
    seconds: f64,
) -> CalibrationSummary {
    let seeds = &t.model.seeds;
    let cell = |k: CellKind, s: u64| final_cells.iter().find(|c| c.kind == k && c.seed == s);
    let per = |f: &dyn Fn(u64) -> Option<f64>| seeds.iter().map(|s| f(*s)).collect::<Vec<_>>();
    let mut targets = BTreeMap::new();
    let mut ach = BTreeMap::new();
    let mut put = |key: &str, tg: (f64, f64, f64), feasible: bool, a: Achieved| {
        targets.insert(
            key.to_string(),
            TargetValue {
                value: tg.0,
                tolerance: tg.1,
                weight: tg.2,
                feasible,
            },
        );
        ach.insert(key.to_string(), a);
    };
    let tg = &t.targets;
    let tri = |g: &super::targets::Target| (g.value, g.tolerance, g.weight);
    let nu_feasible = !limits.iter().any(|l| l.quantity == "poisson");
    put(
        "young",
        tri(&tg.young),
        true,
        achieved(
            statics.iter().map(|s| Some(s.0)).collect(),
            tg.young.value,
            tg.young.tolerance,
            false,
        ),
    );
    put(
        "poisson",
        tri(&tg.poisson),
        nu_feasible,
        achieved(
            statics.iter().map(|s| Some(s.1)).collect(),
            tg.poisson.value,
            tg.poisson.tolerance,
            true,
        ),
    );
    let ft = per(&|s| cell(CellKind::Tension, s).map(|c| c.peak_stress));
    put(
        "tensile_strength",
        tri(&tg.tensile_strength),
        !infeasible.contains(&Quantity::Tensile),
        achieved(
            ft,
            tg.tensile_strength.value,
            tg.tensile_strength.tolerance,
            false,
        ),
    );
    if let Some(g) = &tg.fracture_energy {
        let v = per(&|s| cell(CellKind::Tension, s).map(|c| c.fracture_energy));
        put(
            "fracture_energy",
            tri(g),
            !infeasible.contains(&Quantity::Softening),
            achieved(v, g.value, g.tolerance, false),
        );
    }
    if let Some(g) = &tg.softening_strain {
        let v = per(&|s| cell(CellKind::Tension, s).and_then(|c| c.softening_strain));
        put(
            "softening_strain",
            tri(&g.as_target()),
            !infeasible.contains(&Quantity::Softening),
            achieved(v, g.value, g.tolerance, false),
        );
    }
    let fc = per(&|s| cell(CellKind::Compression, s).map(|c| c.peak_stress));
    put(
        "compressive_strength",
        tri(&tg.compressive_strength),
        !infeasible.contains(&Quantity::Compressive),
        achieved(
            fc.clone(),
            tg.compressive_strength.value,
            tg.compressive_strength.tolerance,
            false,
        ),
    );
    if let Some(g) = &tg.biaxial_ratio {
        let v = per(&|s| {
            let b = cell(CellKind::Biaxial, s)?;
            let c = cell(CellKind::Compression, s)?;
            Some(b.peak_stress / c.peak_stress)
        });
        let mut a = achieved(v, g.value, g.tolerance, false);
        a.lower_bound = seeds
            .iter()
            .any(|s| cell(CellKind::Biaxial, *s).is_some_and(|b| !b.reached_peak));
        put(
            "biaxial_ratio",
            tri(g),
            !infeasible.contains(&Quantity::Biaxial),
            a,
        );
    }
    // Converged: every reachable target within tolerance on the calibration
    // packing.
    let converged = ach.iter().all(|(k, a)| {
        let tv = targets[k];
        !tv.feasible
            || a.calibration_packing.is_some_and(|v| {
                let e = if k == "poisson" {
                    v - tv.value
                } else {
                    (v - tv.value) / tv.value
                };
                e.abs() <= tv.tolerance
            })
    });
    CalibrationSummary {
        version: CALIBRATION_VERSION,
        parameters: *p,
        interaction_ratio: t.model.interaction_ratio,
        targets,
        achieved: ach,
        converged,
        limits,
        orientation,
        stages,
        evaluations,
        cell_runs,
        particles: t.particles(),
        radius: t.model.radius,
        seeds: seeds.clone(),
        cell_size,
        seconds,
        files: Vec::new(),
    }
}

/// `calibrated.toml`: a complete run config (uniaxial tension at the chosen
/// orientation on a generated cell like the calibration's) whose `[model]`
/// holds the calibrated parameters.
pub(super) fn calibrated_toml(t: &TargetsFile, s: &CalibrationSummary) -> String {
    let p = &s.parameters;
    let mut h = String::new();
    let _ = writeln!(
        h,
        "# Calibrated by `pericell calibrate` ({} evaluations, {} cell runs).\n\
         # Run it with `pericell run calibrated.toml --out DIR`, or copy [model] into a config.\n\
         version = 1\n\n[packing]\nparticles = {}\nseed = {}\nradius = {:e}\npolydispersity = {}\n\n\
         [model]\ninteraction_ratio = {}\nyoung_bond = {:e}          # E_b, Pa\n\
         shear_ratio = {}     # G_b/E_b (G_b = {:e} Pa)\neps0 = {:e}\nepsf = {:e}\n\
         cohesion = {:e}            # c0, Pa\nfriction_angle = {}    # degrees\ndensity = {}\n\n\
         [loading]\npreset = \"uniaxial-tension\"\norientation = {}\nfinal_strain = {:e}\n\
         steps_per_unit_strain = {:e}\nstop_fraction = 0.2",
        s.evaluations,
        s.cell_runs,
        s.particles,
        t.model.seeds[0],
        t.model.radius,
        t.model.polydispersity,
        t.model.interaction_ratio,
        p.young_bond,
        p.shear_ratio,
        p.shear_bond,
        p.eps0,
        p.epsf,
        p.cohesion,
        p.friction_angle,
        t.model.density,
        s.orientation.tension,
        60.0 * t.targets.tensile_strength.value / t.targets.young.value,
        t.calibration.steps_per_unit_strain,
    );
    h
}

/// Angle, tension peak, compression peak.
type AnglePeaks = (f64, Option<f64>, Option<f64>);

fn fmt_value(key: &str, v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(v) => match key {
            "young" => format!("{:.2} GPa", v / 1e9),
            "tensile_strength" | "compressive_strength" => format!("{:.3} MPa", v / 1e6),
            "fracture_energy" => format!("{v:.1} J/m²"),
            "softening_strain" => format!("{v:.4e}"),
            _ => format!("{v:.4}"),
        },
    }
}

/// Rows of the target-vs-achieved table: quantity, target ± tolerance,
/// calibration packing, mean ± std over seeds, status.
pub fn achieved_rows(s: &CalibrationSummary) -> Vec<[String; 5]> {
    s.targets
        .iter()
        .map(|(k, tv)| {
            let a = &s.achieved[k];
            let tol = if k == "poisson" {
                format!("± {}", tv.tolerance)
            } else {
                format!("± {:.0} %", 100.0 * tv.tolerance)
            };
            let bound = if a.lower_bound { "≥ " } else { "" };
            let status = if !tv.feasible {
                "not reachable (see limits)".to_string()
            } else if a.within_tolerance {
                "within tolerance".into()
            } else {
                "outside tolerance".into()
            };
            [
                k.clone(),
                format!("{} {tol}", fmt_value(k, Some(tv.value))),
                format!("{bound}{}", fmt_value(k, a.calibration_packing)),
                format!("{bound}{} ± {}", fmt_value(k, a.mean), fmt_value(k, a.std)),
                status,
            ]
        })
        .collect()
}

fn curves_figure(dir: &Path, cells: &[CellResult]) -> Result<Vec<PathBuf>, RunError> {
    let mut panels = Vec::new();
    for (kind, title) in [
        (CellKind::Tension, "uniaxial tension"),
        (CellKind::Compression, "uniaxial compression"),
    ] {
        let mut plot = LinePlot::new(title.to_string(), "driving strain", "driving stress (MPa)");
        for c in cells.iter().filter(|c| c.kind == kind) {
            let curve = drive_curve(&c.dir)?;
            plot = plot.with_series(Series::new(
                format!("seed {} ({}°)", c.seed, c.orientation),
                curve,
                SeriesStyle::Line,
            ));
        }
        panels.push(Panel::Line(plot));
    }
    let mut files = Vec::new();
    for ext in ["png", "svg"] {
        let f = dir.join(format!("curves.{ext}"));
        Figure::grid(1, 2, panels.clone()).save(&f)?;
        files.push(f);
    }
    Ok(files)
}

fn convergence_figure(dir: &Path, history: &[EvaluationRecord]) -> Result<PathBuf, RunError> {
    let mut by_stage: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for r in history {
        if !(r.misfit.is_finite() && r.misfit > 0.0) {
            continue;
        }
        let pt = (r.index as f64, r.misfit.log10());
        match by_stage.iter_mut().find(|s| s.0 == r.stage) {
            Some(s) => s.1.push(pt),
            None => by_stage.push((r.stage.clone(), vec![pt])),
        }
    }
    let mut plot = LinePlot::new(
        "convergence",
        "evaluation",
        "log10 misfit Σ w (r/tol)² (≤ 0: within tolerance)",
    );
    for (name, pts) in by_stage {
        plot = plot.with_series(Series::new(name, pts, SeriesStyle::LineAndPoints));
    }
    let f = dir.join("convergence.png");
    plot.save(&f)?;
    Ok(f)
}

fn envelope_figure(
    dir: &Path,
    env: &EnvelopeReport,
    s: &CalibrationSummary,
) -> Result<Option<PathBuf>, RunError> {
    let Some(set) = env.sets.first() else {
        return Ok(None);
    };
    let poly = envelope_polygon(set, 1e6);
    if poly.is_empty() {
        return Ok(None);
    }
    let mut plot = LinePlot::new(
        "plane-stress failure envelope (calibrated)",
        "σ_xx (MPa)",
        "σ_yy (MPa)",
    )
    .with_series(Series::new("peaks", poly, SeriesStyle::LineAndPoints));
    let ft = s.targets["tensile_strength"].value / 1e6;
    let fc = s.targets["compressive_strength"].value / 1e6;
    plot = plot.with_series(Series::new(
        "targets f_t, f_c",
        vec![(ft, 0.0), (0.0, ft), (-fc, 0.0), (0.0, -fc)],
        SeriesStyle::Points,
    ));
    plot.equal_aspect = true;
    let f = dir.join("envelope.png");
    plot.save(&f)?;
    Ok(Some(f))
}

fn rel(dir: &Path, f: &Path) -> String {
    f.strip_prefix(dir)
        .unwrap_or(f)
        .to_string_lossy()
        .into_owned()
}

/// Write `calibrated.toml`, the figures and `report.html`; returns the
/// files.
pub(super) fn write_outputs(
    dir: &Path,
    t: &TargetsFile,
    s: &CalibrationSummary,
    history: &[EvaluationRecord],
    cells: &[CellResult],
    env: &Option<EnvelopeReport>,
) -> Result<Vec<PathBuf>, RunError> {
    let mut files = Vec::new();
    let toml_path = dir.join("calibrated.toml");
    write_text_atomic(&toml_path, &calibrated_toml(t, s))?;
    files.push(toml_path);
    let curves = curves_figure(dir, cells)?;
    let conv = convergence_figure(dir, history)?;
    let envf = match env {
        Some(e) => envelope_figure(dir, e, s)?,
        None => None,
    };
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>pericell calibration</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; }}\n\
         td, th {{ border: 1px solid #aaa; padding: 2px 8px; text-align: left; }}\n\
         img {{ max-width: 100%; }} .bad {{ color: #a00; }}\n</style>\n</head>\n<body>\n\
         <h1>pericell calibration</h1>\n<p>{} cells of N = {} particles (r = {} m, C = {:.4} m, \
         I_r = {}), seeds {:?}. {} evaluations, {} cell simulations, {:.0} s. {}</p>\n",
        s.seeds.len(),
        s.particles,
        s.radius,
        s.cell_size,
        s.interaction_ratio,
        s.seeds,
        s.evaluations,
        s.cell_runs,
        s.seconds,
        if s.converged {
            "Every reachable target is within its tolerance on the calibration packing."
        } else {
            "<b class=\"bad\">Not every reachable target is within its tolerance.</b>"
        }
    );
    h.push_str(
        "<h2>Targets and achieved values</h2>\n<table>\n<tr><th>quantity</th><th>target</th>\
         <th>calibration packing</th><th>mean ± std over seeds</th><th>status</th></tr>\n",
    );
    for r in achieved_rows(s) {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&r[0]),
            esc(&r[1]),
            esc(&r[2]),
            esc(&r[3]),
            esc(&r[4])
        );
    }
    h.push_str("</table>\n");
    if !s.limits.is_empty() {
        h.push_str("<h2>Limits: targets this model cannot reach</h2>\n<ul>\n");
        for l in &s.limits {
            let _ = writeln!(
                h,
                "<li><b>{}</b>: target {}, closest {}. {}</li>",
                esc(&l.quantity),
                esc(&fmt_value(&l.quantity, Some(l.target))),
                esc(&fmt_value(&l.quantity, Some(l.closest))),
                esc(&l.reason)
            );
        }
        h.push_str("</ul>\n");
    }
    let p = &s.parameters;
    let _ = write!(
        h,
        "<h2>Calibrated parameters</h2>\n<table>\n\
         <tr><td>E_b</td><td>{:.4e} Pa</td></tr>\n<tr><td>G_b</td><td>{:.4e} Pa (α = {:.4})</td></tr>\n\
         <tr><td>ε0</td><td>{:.4e}</td></tr>\n<tr><td>εf</td><td>{:.4e}</td></tr>\n\
         <tr><td>c0</td><td>{:.4e} Pa</td></tr>\n<tr><td>φ</td><td>{:.2}°</td></tr>\n</table>\n\
         <p><a href=\"calibrated.toml\">calibrated.toml</a> runs as is with <code>pericell run</code>.</p>\n",
        p.young_bond, p.shear_bond, p.shear_ratio, p.eps0, p.epsf, p.cohesion, p.friction_angle
    );
    let o = &s.orientation;
    let _ = write!(
        h,
        "<h2>Orientation</h2>\n<p>Searched {:?}°; most brittle in tension {}°, in compression {}°.",
        o.angles, o.tension, o.compression
    );
    if let (Some(rt), Some(rc)) = (o.recheck_tension, o.recheck_compression) {
        let _ = write!(
            h,
            " Re-checked with the final parameters: tension {rt}°, compression {rc}°{}.",
            if rt == o.tension && rc == o.compression {
                " (unchanged)".to_string()
            } else {
                let spread = |f: &dyn Fn(&AnglePeaks) -> Option<f64>| {
                    let v: Vec<f64> = o.recheck_peaks.iter().filter_map(f).collect();
                    let (lo, hi) = v
                        .iter()
                        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
                    if v.is_empty() {
                        0.0
                    } else {
                        100.0 * (hi - lo) / lo
                    }
                };
                format!(
                    " — <b class=\"bad\">changed</b>; the calibration holds at the first \
                     choice. The peaks differ by {:.1} % (tension) and {:.1} % (compression) \
                     over the angles: compare with the scatter over seeds above",
                    spread(&|r| r.1),
                    spread(&|r| r.2)
                )
            }
        );
        h.push_str("</p>\n<table>\n<tr><th>angle</th><th>f_t</th><th>f_c</th></tr>\n");
        for (a, pt, pc) in &o.recheck_peaks {
            let _ = writeln!(
                h,
                "<tr><td>{a}°</td><td>{}</td><td>{}</td></tr>",
                fmt_value("tensile_strength", *pt),
                fmt_value("compressive_strength", *pc)
            );
        }
        h.push_str("</table>\n");
    } else {
        h.push_str("</p>\n");
    }
    let _ = writeln!(
        h,
        "<h2>Fitted curves</h2>\n<img src=\"{}\" alt=\"curves\">\n\
         <p>Tension and compression at the chosen orientations with the final parameters, one curve \
         per packing: their spread is the packing scatter.</p>",
        esc(&rel(dir, &curves[0]))
    );
    let _ = writeln!(
        h,
        "<h2>Convergence</h2>\n<img src=\"{}\" alt=\"convergence\">\n<table>\n\
         <tr><th>stage</th><th>evaluations</th><th>end</th></tr>",
        esc(&rel(dir, &conv))
    );
    for st in &s.stages {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&st.name),
            st.evaluations,
            st.end.map_or("—".into(), |e| format!("{e:?}"))
        );
    }
    h.push_str("</table>\n");
    if let Some(f) = &envf {
        let _ = writeln!(
            h,
            "<h2>Failure envelope</h2>\n<img src=\"{}\" alt=\"envelope\">\n<p>Peaks of \
             plane-stress paths of the calibrated material (folder <code>envelope/</code>); paths \
             that harden to their end (biaxial compression) are left out.</p>",
            esc(&rel(dir, f))
        );
    }
    h.push_str(
        "<h2>Evaluations</h2>\n<table>\n<tr><th>#</th><th>stage</th><th>ε0</th><th>εf</th>\
         <th>c0 (MPa)</th><th>φ</th><th>f_t (MPa)</th><th>softening</th><th>f_c (MPa)</th>\
         <th>misfit</th><th>new runs</th></tr>\n",
    );
    for r in history {
        let q = &r.responses;
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{:.4e}</td><td>{:.4e}</td><td>{:.3}</td><td>{:.2}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{:.3e}</td><td>{}</td></tr>",
            r.index,
            esc(&r.stage),
            r.parameters.eps0,
            r.parameters.epsf,
            r.parameters.cohesion / 1e6,
            r.parameters.friction_angle,
            q.tensile_strength
                .map_or("—".into(), |v| format!("{:.3}", v / 1e6)),
            match (q.fracture_energy, q.softening_strain) {
                (Some(g), _) => format!("{g:.1} J/m²"),
                (None, Some(e)) => format!("{e:.4e}"),
                _ => "—".into(),
            },
            q.compressive_strength
                .map_or("—".into(), |v| format!("{:.3}", v / 1e6)),
            r.misfit,
            r.new_runs
        );
    }
    h.push_str("</table>\n</body>\n</html>\n");
    let html = dir.join("report.html");
    write_text_atomic(&html, &h)?;
    files.push(html);
    files.extend(curves);
    files.push(conv);
    files.extend(envf);
    files.push(dir.join("evaluations.jsonl"));
    files.push(dir.join("calibration.json"));
    Ok(files)
}
