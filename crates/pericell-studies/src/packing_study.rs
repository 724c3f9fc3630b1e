//! The packing study (paper §2, Fig. 1): packing fraction against N over
//! several seeds (Fig. 1a) and the bond direction distribution of the
//! largest packing (Fig. 1b).
//!
//! Outputs: `packings/packing-n{N}-s{seed}.txt` (+ `.meta.json`),
//! `packing.csv` (one row per packing, written as each finishes),
//! `packing.json` ([`PackingReport`]), `fig1a.png`/`.svg` (φ of every packing
//! and the mean per N) and `fig1b.png`/`.svg` (density of |n·e| for the three
//! axes against the isotropic reference 1).

use crate::run::RunError;
use pericell_core::{generate::CompactionParams, generate_packing, BondNetwork, PackingSpec, Vec3};
use pericell_io::{
    write_json, write_meta, write_spherepack, Figure, Histogram, LinePlot, PackingMeta, Panel,
    Series, SeriesStyle, TableWriter,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// Options of the packing study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingStudyOptions {
    /// Particle counts. Default 250, 500, 1000, 2000, 4000.
    pub particles: Vec<usize>,
    /// Seeds per count (seeds `1..=seeds`). Default 3.
    pub seeds: u64,
    /// Mean radius (m). Default 1e-3.
    pub radius: f64,
    /// Relative half-width of the radius distribution. Default 0.
    pub polydispersity: f64,
    /// Interaction ratio of the bond statistics. Default 1.5.
    pub interaction_ratio: f64,
}

impl Default for PackingStudyOptions {
    fn default() -> Self {
        Self {
            particles: vec![250, 500, 1000, 2000, 4000],
            seeds: 3,
            radius: 1e-3,
            polydispersity: 0.0,
            interaction_ratio: 1.5,
        }
    }
}

/// One packing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingRow {
    /// Spheres.
    pub particles: usize,
    /// Seed.
    pub seed: u64,
    /// Packing fraction.
    pub packing_fraction: f64,
    /// Mean overlap over touching pairs (relative to r).
    pub mean_overlap: f64,
    /// Coordination at the interaction ratio.
    pub coordination: f64,
    /// Fabric anisotropy at the interaction ratio.
    pub fabric_anisotropy: f64,
    /// Generation time (s).
    pub seconds: f64,
}

/// Mean and standard deviation of φ for one N.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingStats {
    /// Spheres.
    pub particles: usize,
    /// Mean packing fraction.
    pub mean: f64,
    /// Sample standard deviation (0 for one seed).
    pub std: f64,
}

/// `packing.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingReport {
    /// Options used.
    pub options: PackingStudyOptions,
    /// Every packing.
    pub rows: Vec<PackingRow>,
    /// Per N.
    pub stats: Vec<PackingStats>,
    /// Density of |n·e| (x, y, z) in 10 bins for the largest packing (Fig. 1b).
    pub direction_density: [Vec<f64>; 3],
    /// Wall time (s).
    pub seconds: f64,
}

const BINS: usize = 10;

/// Fig. 1b: the densities of |n·e| for e = x, y, z (bins on [0, 1]) against
/// the isotropic reference 1, three panels; `label` is appended to the titles.
pub fn direction_figure(density: &[Vec<f64>; 3], label: &str) -> Figure {
    let bins = density[0].len().max(1);
    let edges: Vec<f64> = (0..=bins).map(|k| k as f64 / bins as f64).collect();
    let panels: Vec<Panel> = ["x", "y", "z"]
        .iter()
        .zip(density.iter())
        .map(|(ax, d)| {
            Histogram::new(
                format!("bond directions against {ax}{label}"),
                format!("|cos θ| = |n · e_{ax}|"),
                "probability density",
                edges.clone(),
                d.clone(),
            )
            .with_reference("isotropic", 1.0)
            .into()
        })
        .collect();
    let mut fig = Figure::grid(1, 3, panels);
    fig.size = (1800, 560);
    fig
}

/// Run the packing study into `dir`.
pub fn run_packing_study(
    opts: &PackingStudyOptions,
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<PackingReport, RunError> {
    let t0 = Instant::now();
    if opts.particles.is_empty() || opts.seeds == 0 {
        return Err(RunError::InvalidStudy {
            reason: "give at least one particle count and one seed".into(),
        });
    }
    let packs = dir.join("packings");
    std::fs::create_dir_all(&packs).map_err(|source| pericell_io::IoError::File {
        action: "create folder",
        path: packs.clone(),
        source,
    })?;
    let mut table = TableWriter::create(
        dir.join("packing.csv"),
        &[
            "particles",
            "seed",
            "packing_fraction",
            "mean_overlap",
            "coordination",
            "fabric_anisotropy",
            "seconds",
        ],
    )?;
    let mut rows = Vec::new();
    let mut density = [vec![], vec![], vec![]];
    let largest = *opts.particles.iter().max().expect("checked non-empty");
    for &n in &opts.particles {
        for seed in 1..=opts.seeds {
            progress(&format!("N = {n}, seed {seed}"));
            let spec = PackingSpec {
                particles: n,
                radius: opts.radius,
                polydispersity: opts.polydispersity,
                seed,
            };
            let t = Instant::now();
            let (packing, report) =
                generate_packing(&spec, &CompactionParams::default(), &mut |_| {})?;
            let seconds = t.elapsed().as_secs_f64();
            let file = packs.join(format!("packing-n{n}-s{seed}.txt"));
            write_spherepack(&file, &packing)?;
            let meta = PackingMeta::for_packing(
                &packing,
                "pericell",
                env!("CARGO_PKG_VERSION"),
                seed,
                opts.polydispersity,
                seconds,
            )?;
            write_meta(&file, &meta)?;
            let net = BondNetwork::build(&packing, opts.interaction_ratio)?;
            let st = net.stats(&packing);
            if n == largest && seed == 1 {
                density =
                    [Vec3::x(), Vec3::y(), Vec3::z()].map(|a| net.direction_histogram(&a, BINS));
            }
            let r = PackingRow {
                particles: n,
                seed,
                packing_fraction: report.packing_fraction,
                mean_overlap: report.overlaps.mean,
                coordination: st.coordination,
                fabric_anisotropy: st.fabric_anisotropy,
                seconds,
            };
            table.write_row(&[
                n as f64,
                seed as f64,
                r.packing_fraction,
                r.mean_overlap,
                r.coordination,
                r.fabric_anisotropy,
                r.seconds,
            ])?;
            rows.push(r);
        }
    }
    let stats: Vec<PackingStats> = opts
        .particles
        .iter()
        .map(|&n| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.particles == n)
                .map(|r| r.packing_fraction)
                .collect();
            let (mean, std) = crate::stats::mean_std(&v);
            PackingStats {
                particles: n,
                mean,
                std,
            }
        })
        .collect();
    let fig1a = LinePlot::new(
        "Packing fraction of random close packings (Fig. 1a)",
        "number of particles N",
        "packing fraction φ",
    )
    .with_series(Series::new(
        "packings",
        rows.iter()
            .map(|r| (r.particles as f64, r.packing_fraction))
            .collect(),
        SeriesStyle::Points,
    ))
    .with_series(Series::new(
        "mean",
        stats.iter().map(|s| (s.particles as f64, s.mean)).collect(),
        SeriesStyle::LineAndPoints,
    ));
    let fig1b = direction_figure(&density, &format!(", N = {largest}"));
    for ext in ["png", "svg"] {
        fig1a.save(dir.join(format!("fig1a.{ext}")))?;
        fig1b.save(dir.join(format!("fig1b.{ext}")))?;
    }
    let report = PackingReport {
        options: opts.clone(),
        rows,
        stats,
        direction_density: density,
        seconds: t0.elapsed().as_secs_f64(),
    };
    write_json(dir.join("packing.json"), &report)?;
    Ok(report)
}
