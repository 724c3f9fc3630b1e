//! Reproduction of the paper's figures in one go (`pericell reproduce`).
//!
//! [`run_reproduction`] runs, each into its own sub-folder of `dir`:
//!
//! - `packing/`: the packing study (Fig. 1a, 1b);
//! - `elastic/`: the elastic study on one packing (Figs. 6–7);
//! - `rates/`: the tension run at several loading rates (Fig. 8a, 8b);
//! - `orientation-tension/`, `orientation-compression/`,
//!   `orientation-shear/`: orientation studies (Fig. 8c, 9b, 9c, Fig. 5
//!   crack views);
//! - `size/`: the size study (Fig. 9a);
//! - `envelope/`: the plane-stress failure envelope (Fig. 10).
//!
//! After each study it rewrites `report.html` (one self-contained page with
//! relative `<img>` paths, so an interrupted run leaves a partial report) and
//! `reproduce.json` ([`ReproReport`], the key numbers).

use crate::config::{Preset, RunConfig};
use crate::elastic_study::{run_elastic_study, ElasticReport, ElasticStudyOptions};
use crate::envelope::{envelope_angles, run_envelope_study, EnvelopeOptions, ParameterSet};
use crate::orientation::{
    drive_curve, read_csv_columns, run_orientation_study, OrientationOptions, OrientationReport,
};
use crate::packing_study::{run_packing_study, PackingStudyOptions};
use crate::run::{load_packing, run_simulation, RunError};
use crate::size::{run_size_study, SizeOptions};
use crate::sweep::SweepProgress;
use pericell_io::{read_spherepack, write_json, write_text_atomic, LinePlot, Series};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Layout version of `reproduce.json`.
pub const REPRODUCE_VERSION: u32 = 1;

/// What the reproduction runs. [`ReproOptions::full`] and
/// [`ReproOptions::quick`] are the two setups of the CLI; tests build
/// smaller ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReproOptions {
    /// Particle counts of the packing study (Fig. 1a).
    pub packing_particles: Vec<usize>,
    /// Seeds per count of the packing study.
    pub packing_seeds: u64,
    /// Particles of the elastic study's packing (taken from the packing
    /// study when it generated that count with seed 1).
    pub elastic_particles: usize,
    /// Shear ratios α of the elastic study.
    pub elastic_shear_ratios: Vec<f64>,
    /// α values also run by quasi-static DEM (slow).
    pub elastic_dynamic: Vec<f64>,
    /// Rotation angles of the isotropy check.
    pub elastic_rotations: Vec<f64>,
    /// Particles of the cells of the loading runs and orientation/envelope
    /// studies.
    pub cell_particles: usize,
    /// Steps per unit strain of the rate runs (Fig. 8b).
    pub rates: Vec<f64>,
    /// Steps per unit strain of the orientation, size and envelope studies.
    pub study_rate: f64,
    /// Angles of the tension orientation study (Fig. 8c).
    pub tension_angles: Vec<f64>,
    /// Angles of the compression orientation study (Fig. 9b).
    pub compression_angles: Vec<f64>,
    /// Angles of the simple-shear orientation study (Fig. 9c).
    pub shear_angles: Vec<f64>,
    /// Particle counts of the size study (Fig. 9a).
    pub size_particles: Vec<usize>,
    /// Stress paths of the envelope (Fig. 10).
    pub envelope_paths: usize,
    /// Cohesion factors of the envelope's parameter sets (1 = the base).
    pub envelope_cohesion_factors: Vec<f64>,
    /// Minimum final strain of each envelope path.
    pub envelope_min_final_strain: f64,
}

fn range(start: f64, step: f64, max: f64) -> Vec<f64> {
    let n = ((max - start) / step).round() as usize;
    (0..=n).map(|k| start + step * k as f64).collect()
}

impl ReproOptions {
    /// The paper's setups (about half an hour on two cores).
    pub fn full(base: &RunConfig) -> Self {
        Self {
            packing_particles: vec![250, 500, 1000, 2000, 4000],
            packing_seeds: 3,
            elastic_particles: base.packing.particles,
            elastic_shear_ratios: vec![0.0, 0.1, 0.2, 0.5, 1.0],
            elastic_dynamic: vec![0.2],
            elastic_rotations: range(0.0, 15.0, 90.0),
            cell_particles: base.packing.particles,
            rates: vec![2e6, 2e7, 6e7],
            study_rate: base.loading.steps_per_unit_strain,
            tension_angles: range(0.0, 15.0, 90.0),
            compression_angles: range(0.0, 7.5, 45.0),
            shear_angles: range(0.0, 15.0, 90.0),
            size_particles: vec![500, 1000, 2000, 4000],
            envelope_paths: 16,
            envelope_cohesion_factors: vec![1.0, 0.5],
            envelope_min_final_strain: 1e-2,
        }
    }

    /// Small cells and few members: a few minutes on two cores.
    pub fn quick(base: &RunConfig) -> Self {
        Self {
            packing_particles: vec![250, 500, 1000],
            packing_seeds: 2,
            elastic_particles: 500,
            elastic_shear_ratios: vec![0.0, 0.2, 1.0],
            elastic_dynamic: vec![],
            elastic_rotations: vec![0.0, 45.0, 90.0],
            cell_particles: base.packing.particles.min(500),
            rates: vec![2e6, 2e7],
            study_rate: base.loading.steps_per_unit_strain,
            tension_angles: vec![0.0, 30.0, 45.0],
            compression_angles: vec![0.0, 30.0],
            shear_angles: vec![0.0, 45.0],
            size_particles: vec![300, 600],
            envelope_paths: 8,
            envelope_cohesion_factors: vec![1.0],
            envelope_min_final_strain: 1e-2,
        }
    }

    /// The smallest useful setup (tests): N = 200, one seed, two angles,
    /// four envelope paths, rate 2e6.
    pub fn tiny() -> Self {
        Self {
            packing_particles: vec![200],
            packing_seeds: 1,
            elastic_particles: 200,
            elastic_shear_ratios: vec![0.0, 0.2],
            elastic_dynamic: vec![],
            elastic_rotations: vec![0.0, 45.0],
            cell_particles: 200,
            rates: vec![2e6],
            study_rate: 2e6,
            tension_angles: vec![0.0, 45.0],
            compression_angles: vec![0.0, 30.0],
            shear_angles: vec![0.0, 45.0],
            size_particles: vec![200],
            envelope_paths: 4,
            envelope_cohesion_factors: vec![1.0, 0.5],
            envelope_min_final_strain: 1e-2,
        }
    }
}

/// The most brittle orientation of one loading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Brittle {
    /// Angle (degrees).
    pub angle: f64,
    /// Its peak stress (Pa).
    pub peak_stress: f64,
}

/// Peak of one rate run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RatePeak {
    /// Steps per unit strain.
    pub steps_per_unit_strain: f64,
    /// Peak driving stress (Pa).
    pub peak_stress: f64,
    /// Largest |lateral stress| before the peak (Pa).
    pub max_lateral_before_peak: f64,
}

/// Envelope numbers of one parameter set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeNumbers {
    /// Set name.
    pub name: String,
    /// f_t (Pa).
    pub tensile_strength: Option<f64>,
    /// f_c (Pa).
    pub compressive_strength: Option<f64>,
    /// f_t / f_c.
    pub tension_over_compression: Option<f64>,
    /// f_bc / f_c.
    pub biaxial_over_uniaxial: Option<f64>,
    /// Lower bound of f_bc / f_c when the biaxial path did not peak.
    pub biaxial_over_uniaxial_lower_bound: Option<f64>,
}

/// Key numbers of the reproduction.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyNumbers {
    /// Largest N of the packing study.
    pub largest_particles: Option<usize>,
    /// Mean φ at that N.
    pub packing_fraction: Option<f64>,
    /// Its standard deviation over seeds.
    pub packing_fraction_std: Option<f64>,
    /// E/E_b at I_r 1.5, α 0.2 (static solver).
    pub e_over_eb_static: Option<f64>,
    /// ν at I_r 1.5, α 0.2 (static solver).
    pub nu_static: Option<f64>,
    /// E/E_b at I_r 1.5, α 0.2 (closed-form isotropic estimate).
    pub e_over_eb_closed_form: Option<f64>,
    /// ν at I_r 1.5, α 0.2 (closed form).
    pub nu_closed_form: Option<f64>,
    /// Peaks of the rate runs.
    pub rate_peaks: Vec<RatePeak>,
    /// Most brittle angle in tension.
    pub brittle_tension: Option<Brittle>,
    /// Most brittle angle in uniaxial compression.
    pub brittle_compression: Option<Brittle>,
    /// Most brittle angle in simple shear.
    pub brittle_shear: Option<Brittle>,
    /// Peak stress (Pa) per size-study member (name, value).
    pub size_peaks: Vec<(String, f64)>,
    /// Envelope numbers per set.
    pub envelope: Vec<EnvelopeNumbers>,
}

/// One figure of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureEntry {
    /// Paper figure label ("1a", "8b", ...).
    pub label: String,
    /// Image path relative to the reproduction folder.
    pub image: String,
    /// What the image shows.
    pub shows: String,
    /// What the paper found.
    pub paper: String,
}

/// Content of `reproduce.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReproReport {
    /// Layout version.
    pub version: u32,
    /// Whether the quick setup ran.
    pub quick: bool,
    /// What ran.
    pub options: ReproOptions,
    /// Studies finished, in order.
    pub finished: Vec<String>,
    /// Key numbers.
    pub numbers: KeyNumbers,
    /// Figures written so far.
    pub figures: Vec<FigureEntry>,
    /// Wall time (s) so far.
    pub seconds: f64,
    /// `report.html`.
    pub html: PathBuf,
    /// `reproduce.json`.
    pub json: PathBuf,
}

/// Run the reproduction with the full (`quick = false`) or quick setup.
pub fn run_reproduction(
    base: &RunConfig,
    quick: bool,
    dir: &Path,
    progress: &mut (dyn FnMut(&str) + Send),
) -> Result<ReproReport, RunError> {
    let opts = if quick {
        ReproOptions::quick(base)
    } else {
        ReproOptions::full(base)
    };
    run_reproduction_with(base, &opts, quick, dir, progress)
}

fn invalid(reason: impl Into<String>) -> RunError {
    RunError::InvalidStudy {
        reason: reason.into(),
    }
}

/// Run the reproduction with explicit options.
pub fn run_reproduction_with(
    base: &RunConfig,
    opts: &ReproOptions,
    quick: bool,
    dir: &Path,
    progress: &mut (dyn FnMut(&str) + Send),
) -> Result<ReproReport, RunError> {
    let t0 = Instant::now();
    if base.packing.file.is_some() {
        return Err(invalid(
            "the reproduction generates its packings: give a config whose [packing] has \
             particles/seed/radius and no `file`",
        ));
    }
    std::fs::create_dir_all(dir).map_err(|source| pericell_io::IoError::File {
        action: "create folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let mut rep = ReproReport {
        version: REPRODUCE_VERSION,
        quick,
        options: opts.clone(),
        finished: Vec::new(),
        numbers: KeyNumbers::default(),
        figures: Vec::new(),
        seconds: 0.0,
        html: dir.join("report.html"),
        json: dir.join("reproduce.json"),
    };
    let mut cell = base.clone();
    cell.packing.particles = opts.cell_particles;
    let mut study = cell.clone();
    study.loading.steps_per_unit_strain = opts.study_rate;
    let fig = |label: &str, image: &str, shows: &str, paper: &str| FigureEntry {
        label: label.into(),
        image: image.into(),
        shows: shows.into(),
        paper: paper.into(),
    };
    let save = |rep: &mut ReproReport| -> Result<(), RunError> {
        rep.seconds = t0.elapsed().as_secs_f64();
        write_json(&rep.json, rep)?;
        write_text_atomic(&rep.html, &html(base, rep))?;
        Ok(())
    };
    save(&mut rep)?;

    // Fig. 1a, 1b.
    progress("packing study");
    let pk = run_packing_study(
        &PackingStudyOptions {
            particles: opts.packing_particles.clone(),
            seeds: opts.packing_seeds,
            radius: base.packing.radius,
            polydispersity: base.packing.polydispersity,
            interaction_ratio: base.model.interaction_ratio,
        },
        &dir.join("packing"),
        &mut |m: &str| progress(&format!("packing study: {m}")),
    )?;
    if let Some(s) = pk.stats.iter().max_by_key(|s| s.particles) {
        rep.numbers.largest_particles = Some(s.particles);
        rep.numbers.packing_fraction = Some(s.mean);
        rep.numbers.packing_fraction_std = Some(s.std);
    }
    rep.figures.push(fig(
        "1a",
        "packing/fig1a.png",
        "Packing fraction φ of the generated periodic packings against N (mean and spread over seeds).",
        "φ converges to about 0.64 (random close packing) with a spread that shrinks as N grows.",
    ));
    rep.figures.push(fig(
        "1b",
        "packing/fig1b.png",
        "Distribution of contact/bond directions of the largest packing.",
        "Bond directions are uniformly distributed: the packings are statistically isotropic.",
    ));
    rep.finished.push("packing".into());
    save(&mut rep)?;

    // Figs. 6–7.
    progress("elastic study");
    let packing_file = dir
        .join("packing")
        .join("packings")
        .join(format!("packing-n{}-s1.txt", opts.elastic_particles));
    let packing = if packing_file.is_file() {
        read_spherepack(&packing_file)?
    } else {
        let mut c = base.clone();
        c.packing.particles = opts.elastic_particles;
        load_packing(&c)?
    };
    let el = run_elastic_study(
        &packing,
        &ElasticStudyOptions {
            interaction_ratios: vec![1.2, 1.5],
            shear_ratios: opts.elastic_shear_ratios.clone(),
            dynamic_shear_ratios: opts.elastic_dynamic.clone(),
            rotations: opts.elastic_rotations.clone(),
            ..Default::default()
        },
        &dir.join("elastic"),
        &mut |m: &str| progress(&format!("elastic study: {m}")),
    )?;
    elastic_numbers(&el, &mut rep.numbers);
    rep.figures.push(fig(
        "6–7",
        "elastic/fig6-7.png",
        "Macroscopic E/E_b and ν against the shear ratio α = G_b/E_b for I_r 1.2 and 1.5: \
         static solver, affine estimate, closed-form isotropic estimate (and quasi-static DEM).",
        "E/E_b grows and ν falls with α; the closed form follows the trends but overestimates the \
         stiffness, as the affine assumption ignores particle rotations and fluctuations.",
    ));
    rep.finished.push("elastic".into());
    save(&mut rep)?;

    // Fig. 8a, 8b.
    progress("rate runs");
    let mut curves = LinePlot::new(
        "uniaxial tension at several loading rates",
        "axial strain",
        "axial stress (MPa)",
    );
    let mut lateral_done = false;
    let mut lateral = LinePlot::new(
        "stresses of the uniaxial tension run",
        "axial strain",
        "stress (MPa)",
    );
    for (i, &rate) in opts.rates.iter().enumerate() {
        let mut c = cell.clone();
        c.loading.preset = Preset::UniaxialTension;
        c.loading.steps_per_unit_strain = rate;
        let sub = dir.join("rates").join(format!("rate-{rate:e}"));
        progress(&format!(
            "rate runs: {}/{} ({rate:e} steps per unit strain)",
            i + 1,
            opts.rates.len()
        ));
        let s = run_simulation(&c, &sub, &mut |_| {})?;
        rep.numbers.rate_peaks.push(RatePeak {
            steps_per_unit_strain: rate,
            peak_stress: s.peak_stress,
            max_lateral_before_peak: s.max_lateral_before_peak,
        });
        curves.series.push(Series::line(
            format!("{rate:e} steps/unit strain"),
            drive_curve(&sub)?,
        ));
        if !lateral_done
            && (rate == base.loading.steps_per_unit_strain || i + 1 == opts.rates.len())
        {
            let cols = read_csv_columns(
                &sub.join("series.csv"),
                &["drive_strain", "stress_xx", "stress_yy", "stress_zz"],
            )?;
            for (k, name) in ["σ_xx (axial)", "σ_yy", "σ_zz"].iter().enumerate() {
                let pts = cols[0]
                    .iter()
                    .zip(&cols[k + 1])
                    .map(|(e, s)| (*e, s / 1e6))
                    .collect();
                lateral.series.push(Series::line(*name, pts));
            }
            lateral.title = format!("stresses of the tension run ({rate:e} steps/unit strain)");
            lateral_done = true;
        }
    }
    lateral.save(dir.join("fig8a.png"))?;
    curves.save(dir.join("fig8b.png"))?;
    rep.figures.push(fig(
        "8a",
        "fig8a.png",
        "Axial and lateral stresses of the uniaxial tension run against the axial strain.",
        "The predictor of the periodic cell keeps the lateral stresses at (numerically) zero \
         before and after the peak.",
    ));
    rep.figures.push(fig(
        "8b",
        "fig8b.png",
        "Axial stress–strain curves of the tension run at the loading rates.",
        "Slow enough loading (≥ 2e7 steps per unit strain) gives rate-independent curves; fast \
         loading raises the peak and the post-peak stress.",
    ));
    rep.finished.push("rates".into());
    save(&mut rep)?;

    // Fig. 8c, 9b, 9c (+ Fig. 5 crack views).
    let studies = [
        (
            "tension",
            Preset::UniaxialTension,
            &opts.tension_angles,
            None,
            None,
        ),
        (
            "compression",
            Preset::UniaxialCompression,
            &opts.compression_angles,
            Some(4e-3),
            Some(0.5),
        ),
        (
            "shear",
            Preset::SimpleShear,
            &opts.shear_angles,
            Some(3e-3),
            None,
        ),
    ];
    for (name, preset, angles, final_strain, drop) in studies {
        progress(&format!("orientation study ({name})"));
        let mut c = study.clone();
        c.loading.preset = preset;
        if let Some(f) = final_strain {
            c.loading.final_strain = c.loading.final_strain.max(f);
        }
        if let Some(d) = drop {
            c.loading.stop_fraction = d;
        }
        let sub_name = format!("orientation-{name}");
        let sub = dir.join(&sub_name);
        let or = run_orientation_study(
            &c,
            &OrientationOptions {
                angles: angles.clone(),
                drop,
                crack_views: if name == "tension" {
                    vec![0.0, 45.0]
                } else {
                    vec![]
                },
                ..Default::default()
            },
            &sub,
            &mut |p: &SweepProgress| {
                progress(&format!(
                    "orientation study ({name}): {}/{}",
                    p.done, p.total
                ))
            },
        )?;
        let brittle = brittle_of(&or);
        let (label, shows, paper) = match preset {
            Preset::UniaxialTension => (
                "8c",
                "Dissipated energy up to the post-peak drop and peak stress against the cell \
                 orientation in uniaxial tension.",
                "The response depends on the orientation of the periodic cell relative to the \
                 load; the most brittle orientation (least dissipated energy) is used for \
                 calibration.",
            ),
            Preset::UniaxialCompression => (
                "9b",
                "Dissipated energy and peak stress against the cell orientation in uniaxial \
                 compression.",
                "In compression the orientation matters too; the most brittle angle is chosen \
                 the same way as in tension.",
            ),
            _ => (
                "9c",
                "Dissipated energy and peak stress against the cell orientation in simple shear.",
                "In simple shear the most brittle orientation differs from the tension one.",
            ),
        };
        rep.figures.push(fig(
            label,
            &format!("{sub_name}/measure.png"),
            &format!(
                "{shows} Most brittle angle here: {}.",
                brittle
                    .as_ref()
                    .map_or("none reached the drop".to_string(), |b| format!(
                        "{}°",
                        b.angle
                    ))
            ),
            paper,
        ));
        rep.figures.push(fig(
            &format!("{label} (curves)"),
            &format!("{sub_name}/curves.png"),
            "Stress–strain curves of all orientations.",
            "The curves coincide before the peak and differ after it.",
        ));
        if preset == Preset::UniaxialTension {
            for f in &or.files {
                let Some(file) = f.file_name().and_then(|n| n.to_str()) else {
                    continue;
                };
                if file.starts_with("cracks-") && file.ends_with(".png") {
                    rep.figures.push(fig(
                        "5",
                        &format!("{sub_name}/{file}"),
                        &format!("Crack view (bonds with damage ≥ 0.5) at the end of the tension run, {file}."),
                        "Periodic cells crack along planes compatible with the periodicity; the \
                         crack orientation follows the cell orientation.",
                    ));
                }
            }
        }
        match preset {
            Preset::UniaxialTension => rep.numbers.brittle_tension = brittle,
            Preset::UniaxialCompression => rep.numbers.brittle_compression = brittle,
            _ => rep.numbers.brittle_shear = brittle,
        }
        rep.finished.push(sub_name);
        save(&mut rep)?;
    }

    // Fig. 9a.
    progress("size study");
    let mut c = study.clone();
    c.loading.preset = Preset::UniaxialTension;
    let sz = run_size_study(
        &c,
        &SizeOptions {
            particles: opts.size_particles.clone(),
            ..Default::default()
        },
        &dir.join("size"),
        &mut |p: &SweepProgress| progress(&format!("size study: {}/{}", p.done, p.total)),
    )?;
    rep.numbers.size_peaks = sz
        .results
        .iter()
        .filter_map(|r| r.peak_stress.map(|p| (r.member.clone(), p)))
        .collect();
    rep.figures.push(fig(
        "9a",
        "size/curves.png",
        "Tension stress–strain curves for several cell sizes (N at fixed radius) and particle \
         sizes (radius at fixed cell).",
        "The pre-peak response and peak stress hardly depend on the cell size; the post-peak \
         branch becomes more brittle for larger cells (the crack energy is spread over a \
         larger volume).",
    ));
    rep.figures.push(fig(
        "9a (energy)",
        "size/fracture-energy.png",
        "Fracture energy G_F and peak stress against the cell size.",
        "G_F per crack area is about constant: the cell size acts as a crack band width.",
    ));
    rep.finished.push("size".into());
    save(&mut rep)?;

    // Fig. 10.
    progress("envelope study");
    let sets: Vec<ParameterSet> = opts
        .envelope_cohesion_factors
        .iter()
        .map(|&f| {
            let mut c = study.clone();
            c.model.cohesion *= f;
            ParameterSet {
                name: if f == 1.0 {
                    "base".to_string()
                } else {
                    format!("cohesion-x{f}")
                },
                config: c,
            }
        })
        .collect();
    let env = run_envelope_study(
        &sets,
        &EnvelopeOptions {
            angles: envelope_angles(opts.envelope_paths)?,
            min_final_strain: opts.envelope_min_final_strain,
            ..Default::default()
        },
        &dir.join("envelope"),
        &mut |p: &SweepProgress| progress(&format!("envelope study: {}/{}", p.done, p.total)),
    )?;
    rep.numbers.envelope = env
        .sets
        .iter()
        .map(|s| EnvelopeNumbers {
            name: s.name.clone(),
            tensile_strength: s.tensile_strength,
            compressive_strength: s.compressive_strength,
            tension_over_compression: s.tension_over_compression,
            biaxial_over_uniaxial: s.biaxial_over_uniaxial,
            biaxial_over_uniaxial_lower_bound: s.biaxial_over_uniaxial_lower_bound,
        })
        .collect();
    rep.figures.push(fig(
        "10",
        "envelope/envelope.png",
        "Plane-stress failure envelope in the (σ_xx, σ_yy) plane (MPa), one polygon per \
         parameter set.",
        "The envelope has the shape of concrete's: f_t/f_c around 0.1 and a biaxial \
         compressive strength above the uniaxial one.",
    ));
    rep.figures.push(fig(
        "10 (normalized)",
        "envelope/envelope-normalized.png",
        "The envelopes normalized by each set's f_c.",
        "Normalized envelopes of different parameter sets nearly coincide.",
    ));
    rep.finished.push("envelope".into());
    save(&mut rep)?;
    progress("done");
    Ok(rep)
}

fn elastic_numbers(el: &ElasticReport, n: &mut KeyNumbers) {
    let at = |method: &str| {
        el.rows
            .iter()
            .filter(|r| r.method == method)
            .min_by(|a, b| {
                let d = |r: &crate::elastic_study::ElasticRow| {
                    (r.interaction_ratio - 1.5).abs() + (r.shear_ratio - 0.2).abs()
                };
                d(a).total_cmp(&d(b))
            })
            .map(|r| (r.e_over_eb, r.nu))
    };
    if let Some((e, nu)) = at("static") {
        n.e_over_eb_static = Some(e);
        n.nu_static = Some(nu);
    }
    if let Some((e, nu)) = at("isotropic") {
        n.e_over_eb_closed_form = Some(e);
        n.nu_closed_form = Some(nu);
    }
}

fn brittle_of(or: &OrientationReport) -> Option<Brittle> {
    or.chosen.as_ref().map(|c| Brittle {
        angle: c.angle,
        peak_stress: c.peak_stress,
    })
}

/// Escape text for HTML.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn num(v: Option<f64>) -> String {
    v.map_or("—".to_string(), |v| format!("{v:.4}"))
}

fn mpa(v: Option<f64>) -> String {
    v.map_or("—".to_string(), |v| format!("{:.3} MPa", v / 1e6))
}

fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        serde_json::Value::Null => {}
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

/// The key numbers as (quantity, value) rows.
pub fn key_rows(rep: &ReproReport) -> Vec<(String, String)> {
    let n = &rep.numbers;
    let mut rows = Vec::new();
    rows.push((
        format!(
            "φ at the largest N ({})",
            n.largest_particles.map_or("—".into(), |p| p.to_string())
        ),
        match (n.packing_fraction, n.packing_fraction_std) {
            (Some(m), Some(s)) => format!("{m:.4} ± {s:.4}"),
            _ => "—".into(),
        },
    ));
    rows.push((
        "E/E_b, ν at I_r 1.5, α 0.2: static".into(),
        format!("{}, {}", num(n.e_over_eb_static), num(n.nu_static)),
    ));
    rows.push((
        "E/E_b, ν at I_r 1.5, α 0.2: closed form".into(),
        format!(
            "{}, {}",
            num(n.e_over_eb_closed_form),
            num(n.nu_closed_form)
        ),
    ));
    for (name, b) in [
        ("tension", &n.brittle_tension),
        ("compression", &n.brittle_compression),
        ("simple shear", &n.brittle_shear),
    ] {
        rows.push((
            format!("most brittle angle, {name}"),
            b.as_ref().map_or("—".into(), |b| {
                format!("{}° (peak {})", b.angle, mpa(Some(b.peak_stress)))
            }),
        ));
    }
    for r in &n.rate_peaks {
        rows.push((
            format!(
                "peak tension stress at {:e} steps/unit strain",
                r.steps_per_unit_strain
            ),
            format!(
                "{} (max |lateral| before peak {})",
                mpa(Some(r.peak_stress)),
                mpa(Some(r.max_lateral_before_peak))
            ),
        ));
    }
    for e in &n.envelope {
        rows.push((format!("f_t ({})", e.name), mpa(e.tensile_strength)));
        rows.push((format!("f_c ({})", e.name), mpa(e.compressive_strength)));
        rows.push((
            format!("f_t/f_c ({})", e.name),
            num(e.tension_over_compression),
        ));
        rows.push((
            format!("f_bc/f_c ({})", e.name),
            match (e.biaxial_over_uniaxial, e.biaxial_over_uniaxial_lower_bound) {
                (Some(v), _) => format!("{v:.4}"),
                (None, Some(l)) => format!("≥ {l:.4} (lower bound)"),
                _ => "—".into(),
            },
        ));
    }
    rows.push(("wall time".into(), format!("{:.1} s", rep.seconds)));
    rows
}

fn html(base: &RunConfig, rep: &ReproReport) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>pericell: reproduction of the paper's figures</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1000px; margin: 2em auto; }}\n\
         table {{ border-collapse: collapse; }}\n\
         td, th {{ border: 1px solid #aaa; padding: 2px 8px; text-align: left; }}\n\
         figure {{ margin: 2em 0; }} img {{ max-width: 100%; }}\n\
         </style>\n</head>\n<body>\n\
         <h1>pericell: reproduction of the paper's figures</h1>\n\
         <p>Setup: {}. Studies finished: {}. Wall time so far: {:.1} s.</p>\n",
        if rep.quick { "quick" } else { "full" },
        if rep.finished.is_empty() {
            "none yet".to_string()
        } else {
            esc(&rep.finished.join(", "))
        },
        rep.seconds
    );
    h.push_str("<h2>Key numbers</h2>\n<table>\n<tr><th>quantity</th><th>value</th></tr>\n");
    for (k, v) in key_rows(rep) {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(&k), esc(&v));
    }
    h.push_str("</table>\n<h2>Figures</h2>\n");
    for f in &rep.figures {
        let _ = write!(
            h,
            "<figure>\n<img src=\"{}\" alt=\"Fig. {}\">\n<figcaption><b>Fig. {}.</b> {} \
             <i>Paper:</i> {}</figcaption>\n</figure>\n",
            esc(&f.image),
            esc(&f.label),
            esc(&f.label),
            esc(&f.shows),
            esc(&f.paper)
        );
    }
    h.push_str("<h2>Parameters (base config)</h2>\n<table>\n<tr><th>key</th><th>value</th></tr>\n");
    let mut rows = Vec::new();
    if let Ok(v) = serde_json::to_value(base) {
        flatten("", &v, &mut rows);
    }
    for (k, v) in rows {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(&k), esc(&v));
    }
    h.push_str("</table>\n<h2>Setup of the studies</h2>\n<table>\n");
    let mut rows = Vec::new();
    if let Ok(v) = serde_json::to_value(&rep.options) {
        flatten("", &v, &mut rows);
    }
    for (k, v) in rows {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(&k), esc(&v));
    }
    h.push_str("</table>\n</body>\n</html>\n");
    h
}
