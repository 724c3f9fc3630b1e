//! The elastic study (paper §4.1, §5, Figs. 6–7): E/E_b and ν against
//! G_b/E_b for several interaction ratios by the static solver, the affine
//! bound, the isotropic closed form and (on a subset of α) quasi-static DEM;
//! and isotropy: the static tensor of the cell rotated about an axis.
//!
//! Outputs: `elastic.csv` (one row per I_r, α and method), `isotropy.csv`
//! (angle, E along x, y, z, isotropic E and ν, anisotropy), `elastic.json`
//! ([`ElasticReport`]), `fig6-7.png`/`.svg` (two panels) and
//! `isotropy.png` (E_x/E_b and the isotropic E/E_b against the angle).

use crate::run::RunError;
use pericell_core::{
    cell::rotation,
    dem::elastic::{dynamic_stiffness, StiffnessParams},
    BondNetwork, Packing, Vec3,
};
use pericell_io::{write_json, Figure, LinePlot, Panel, Series, SeriesStyle, TableWriter};
use pericell_static::{
    affine_stiffness,
    constants::{anisotropy, axial_young, nearest_isotropic},
    isotropic_estimate, StaticSolver, Voigt6,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// Options of the elastic study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElasticStudyOptions {
    /// Interaction ratios. Default 1.2, 1.5.
    pub interaction_ratios: Vec<f64>,
    /// Shear ratios α = G_b/E_b. Default 0, 0.1, 0.2, 0.5, 1.
    pub shear_ratios: Vec<f64>,
    /// The α values also run by quasi-static DEM (slower). Default 0.2.
    pub dynamic_shear_ratios: Vec<f64>,
    /// Rotation angles (degrees) of the isotropy check. Default 0–90° by 15°.
    pub rotations: Vec<f64>,
    /// Rotation axis. Default (1, 1, 1) (a general axis, not a cube symmetry).
    pub axis: [f64; 3],
    /// α and I_r of the isotropy check. Default 0.2 and the last I_r.
    pub isotropy_shear_ratio: f64,
}

impl Default for ElasticStudyOptions {
    fn default() -> Self {
        Self {
            interaction_ratios: vec![1.2, 1.5],
            shear_ratios: vec![0.0, 0.1, 0.2, 0.5, 1.0],
            dynamic_shear_ratios: vec![0.2],
            rotations: (0..=6).map(|k| 15.0 * k as f64).collect(),
            axis: [1.0, 1.0, 1.0],
            isotropy_shear_ratio: 0.2,
        }
    }
}

/// One method at one (I_r, α).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElasticRow {
    /// Interaction ratio.
    pub interaction_ratio: f64,
    /// α = G_b/E_b.
    pub shear_ratio: f64,
    /// `static`, `affine`, `isotropic` or `dynamic`.
    pub method: String,
    /// E/E_b of the nearest isotropic tensor.
    pub e_over_eb: f64,
    /// ν of the nearest isotropic tensor.
    pub nu: f64,
    /// Relative norm of the non-isotropic remainder.
    pub anisotropy: f64,
}

/// The static tensor of the rotated cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IsotropyRow {
    /// Rotation angle (degrees).
    pub angle: f64,
    /// Young's moduli along global x, y, z over E_b.
    pub axial_e_over_eb: [f64; 3],
    /// Isotropic E/E_b.
    pub e_over_eb: f64,
    /// Isotropic ν.
    pub nu: f64,
    /// Anisotropy measure.
    pub anisotropy: f64,
}

/// `elastic.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElasticReport {
    /// Options used.
    pub options: ElasticStudyOptions,
    /// Particles of the packing.
    pub particles: usize,
    /// Figs. 6–7 rows.
    pub rows: Vec<ElasticRow>,
    /// Isotropy rows.
    pub isotropy: Vec<IsotropyRow>,
    /// Largest spread of E_x/E_b over the rotations, relative to its mean.
    pub isotropy_spread: f64,
    /// Wall time (s).
    pub seconds: f64,
}

fn row(ir: f64, alpha: f64, method: &str, c: &Voigt6) -> ElasticRow {
    let iso = nearest_isotropic(c);
    ElasticRow {
        interaction_ratio: ir,
        shear_ratio: alpha,
        method: method.into(),
        e_over_eb: iso.young,
        nu: iso.poisson,
        anisotropy: anisotropy(c),
    }
}

/// Run the elastic study on `packing` (E_b = 1, results are ratios).
pub fn run_elastic_study(
    packing: &Packing,
    opts: &ElasticStudyOptions,
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<ElasticReport, RunError> {
    let t0 = Instant::now();
    if opts.interaction_ratios.is_empty() || opts.shear_ratios.is_empty() {
        return Err(RunError::InvalidStudy {
            reason: "give at least one interaction ratio and one shear ratio".into(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| pericell_io::IoError::File {
        action: "create folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let e_b = 1.0;
    let mut table = TableWriter::create(
        dir.join("elastic.csv"),
        &[
            "interaction_ratio",
            "shear_ratio",
            "method",
            "E_over_Eb",
            "nu",
            "anisotropy",
        ],
    )?;
    let mut rows = Vec::new();
    for &ir in &opts.interaction_ratios {
        let net = BondNetwork::build(packing, ir)?;
        let solver = StaticSolver::new(packing, &net)?;
        let c = net.bond_volume_fraction(packing.cell().volume());
        for &alpha in &opts.shear_ratios {
            progress(&format!("I_r = {ir}, α = {alpha}"));
            let g_b = alpha * e_b;
            let mut these = vec![
                row(ir, alpha, "static", &solver.stiffness(e_b, g_b)?.voigt),
                row(
                    ir,
                    alpha,
                    "affine",
                    &affine_stiffness(packing, &net, e_b, g_b)?,
                ),
            ];
            let est = isotropic_estimate(c, e_b, g_b)?;
            these.push(ElasticRow {
                interaction_ratio: ir,
                shear_ratio: alpha,
                method: "isotropic".into(),
                e_over_eb: est.young,
                nu: est.poisson,
                anisotropy: 0.0,
            });
            if opts.dynamic_shear_ratios.contains(&alpha) {
                progress(&format!("I_r = {ir}, α = {alpha}: dynamic"));
                let d = dynamic_stiffness(packing, &net, e_b, g_b, &StiffnessParams::default())?;
                these.push(row(ir, alpha, "dynamic", &d));
            }
            for r in &these {
                table.write_record(&[
                    r.interaction_ratio.to_string(),
                    r.shear_ratio.to_string(),
                    r.method.clone(),
                    r.e_over_eb.to_string(),
                    r.nu.to_string(),
                    r.anisotropy.to_string(),
                ])?;
            }
            rows.extend(these);
        }
    }

    // Isotropy: the same packing rotated rigidly.
    let ir = *opts.interaction_ratios.last().expect("checked non-empty");
    let net = BondNetwork::build(packing, ir)?;
    let axis = Vec3::from(opts.axis);
    let mut iso_table = TableWriter::create(
        dir.join("isotropy.csv"),
        &[
            "angle",
            "Ex_over_Eb",
            "Ey_over_Eb",
            "Ez_over_Eb",
            "E_over_Eb",
            "nu",
            "anisotropy",
        ],
    )?;
    let mut isotropy = Vec::new();
    for &angle in &opts.rotations {
        progress(&format!("isotropy: {angle}°"));
        let rotated = packing.rotated(&rotation(&axis, angle.to_radians()))?;
        let c = StaticSolver::new(&rotated, &net)?
            .stiffness(e_b, opts.isotropy_shear_ratio * e_b)?
            .voigt;
        let iso = nearest_isotropic(&c);
        let r = IsotropyRow {
            angle,
            axial_e_over_eb: axial_young(&c)?,
            e_over_eb: iso.young,
            nu: iso.poisson,
            anisotropy: anisotropy(&c),
        };
        iso_table.write_row(&[
            angle,
            r.axial_e_over_eb[0],
            r.axial_e_over_eb[1],
            r.axial_e_over_eb[2],
            r.e_over_eb,
            r.nu,
            r.anisotropy,
        ])?;
        isotropy.push(r);
    }
    let ex: Vec<f64> = isotropy.iter().map(|r| r.axial_e_over_eb[0]).collect();
    let mean = ex.iter().sum::<f64>() / ex.len().max(1) as f64;
    let spread = if ex.is_empty() {
        0.0
    } else {
        (ex.iter().cloned().fold(f64::MIN, f64::max) - ex.iter().cloned().fold(f64::MAX, f64::min))
            / mean
    };
    plot_sweep(&rows, &opts.interaction_ratios, dir)?;
    if !isotropy.is_empty() {
        LinePlot::new(
            format!("Isotropy: cell rotated about {:?} (I_r = {ir})", opts.axis),
            "rotation angle (°)",
            "E / E_b",
        )
        .with_series(Series::new(
            "E along global x",
            isotropy
                .iter()
                .map(|r| (r.angle, r.axial_e_over_eb[0]))
                .collect(),
            SeriesStyle::LineAndPoints,
        ))
        .with_series(Series::new(
            "isotropic part",
            isotropy.iter().map(|r| (r.angle, r.e_over_eb)).collect(),
            SeriesStyle::Dashed,
        ))
        .save(dir.join("isotropy.png"))?;
    }
    let report = ElasticReport {
        options: opts.clone(),
        particles: packing.len(),
        rows,
        isotropy,
        isotropy_spread: spread,
        seconds: t0.elapsed().as_secs_f64(),
    };
    write_json(dir.join("elastic.json"), &report)?;
    Ok(report)
}

/// Figs. 6 and 7: one curve per method and interaction ratio.
fn plot_sweep(rows: &[ElasticRow], irs: &[f64], dir: &Path) -> Result<(), RunError> {
    let mut e_plot = LinePlot::new("E/E_b against G_b/E_b (Fig. 6)", "G_b/E_b", "E/E_b");
    let mut nu_plot = LinePlot::new("ν against G_b/E_b (Fig. 7)", "G_b/E_b", "ν");
    for &ir in irs {
        for (method, style) in [
            ("static", SeriesStyle::LineAndPoints),
            ("affine", SeriesStyle::Points),
            ("isotropic", SeriesStyle::Dashed),
            ("dynamic", SeriesStyle::Points),
        ] {
            let pts: Vec<&ElasticRow> = rows
                .iter()
                .filter(|r| r.interaction_ratio == ir && r.method == method)
                .collect();
            if pts.is_empty() {
                continue;
            }
            let name = format!("{method}, I_r = {ir}");
            e_plot = e_plot.with_series(Series::new(
                name.clone(),
                pts.iter().map(|r| (r.shear_ratio, r.e_over_eb)).collect(),
                style,
            ));
            nu_plot = nu_plot.with_series(Series::new(
                name,
                pts.iter().map(|r| (r.shear_ratio, r.nu)).collect(),
                style,
            ));
        }
    }
    let mut fig = Figure::grid(1, 2, vec![Panel::from(e_plot), Panel::from(nu_plot)]);
    fig.size = (1500, 600);
    for ext in ["png", "svg"] {
        fig.save(dir.join(format!("fig6-7.{ext}")))?;
    }
    Ok(())
}
