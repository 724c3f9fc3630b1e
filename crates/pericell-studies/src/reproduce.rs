//! Reproduction of the paper's figures in one go (`pericell reproduce`).
//!
//! [`run_reproduction`] runs, each into its own sub-folder of `dir`:
//!
//! - `packing/`: the packing study (Fig. 1a, 1b);
//! - `elastic/`: the elastic study on one packing (Figs. 6–7);
//! - `rates/`: the rate study, tension at several loading rates (Fig. 8a, 8b);
//! - `orientation-tension/`, `orientation-compression/`,
//!   `orientation-shear/`: orientation studies (Fig. 8c, 9b, 9c, Fig. 5
//!   crack views);
//! - `size/`: the size study (Fig. 9a);
//! - `envelope/`: the plane-stress failure envelope (Fig. 10).
//!
//! After each study it rewrites `report.html` (one self-contained page with
//! relative `<img>` paths, so an interrupted run leaves a partial report) and
//! `reproduce.json` ([`ReproReport`], the key numbers).

use crate::error::{invalid, RunError};
use crate::experiment::{load_packing, Preset, RunConfig};
use crate::report::{esc, flatten, Page};
use crate::studies::elastic::{ElasticReport, ElasticStudy, ElasticStudyOptions};
use crate::studies::envelope::{
    envelope_path_angles, EnvelopeOptions, EnvelopeStudy, ParameterSet, STRENGTH_RATIO,
};
use crate::studies::orientation::{OrientationOptions, OrientationReport, OrientationStudy};
use crate::studies::packing::{PackingStudy, PackingStudyOptions, PACKING_PARTICLES};
use crate::studies::rate::RateStudy;
use crate::studies::size::{SizeOptions, SizeStudy, SIZE_PARTICLES};
use crate::studies::{run_study, Study, StudyOutcome, StudyProgress};
use crate::sweep::SweepOptions;
use pericell_io::{read_spherepack, write_json, write_text_atomic};
use serde::{Deserialize, Serialize};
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
    /// Equally spaced stress paths of the envelope (Fig. 10).
    pub envelope_paths: usize,
    /// More envelope paths per tension–compression quadrant.
    pub envelope_tc_paths: usize,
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
            packing_particles: PACKING_PARTICLES.to_vec(),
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
            size_particles: SIZE_PARTICLES.to_vec(),
            envelope_paths: 16,
            envelope_tc_paths: 3,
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
            envelope_tc_paths: 1,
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
            envelope_tc_paths: 0,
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
    /// Energy dissipated by damage and slip per unit volume (J/m³).
    #[serde(default)]
    pub dissipated_energy_density: f64,
    /// Share of the post-peak dissipation taken by the damping.
    #[serde(default)]
    pub damping_share_after_peak: Option<f64>,
    /// Dissipated energy over the slowest rate's, minus 1.
    #[serde(default)]
    pub dissipated_vs_slowest: Option<f64>,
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
    sweep: &SweepOptions,
    progress: &mut (dyn FnMut(&str) + Send),
) -> Result<ReproReport, RunError> {
    let opts = if quick {
        ReproOptions::quick(base)
    } else {
        ReproOptions::full(base)
    };
    run_reproduction_with(base, &opts, quick, dir, sweep, progress)
}

/// Run the reproduction with explicit options: each study in turn, the
/// report rewritten after each.
pub fn run_reproduction_with(
    base: &RunConfig,
    opts: &ReproOptions,
    quick: bool,
    dir: &Path,
    sweep: &SweepOptions,
    progress: &mut (dyn FnMut(&str) + Send),
) -> Result<ReproReport, RunError> {
    if base.packing.file.is_some() {
        return Err(invalid(
            "the reproduction generates its packings: give a config whose [packing] has \
             particles/seed/radius and no `file`",
        ));
    }
    let _lock = pericell_io::FolderLock::acquire(dir, "pericell reproduce")?;
    let mut r = Reproduction {
        rep: ReproReport {
            version: REPRODUCE_VERSION,
            quick,
            options: opts.clone(),
            finished: Vec::new(),
            numbers: KeyNumbers::default(),
            figures: Vec::new(),
            seconds: 0.0,
            html: dir.join("report.html"),
            json: dir.join("reproduce.json"),
        },
        base,
        opts,
        dir,
        t0: Instant::now(),
        progress,
        sweep: sweep.clone(),
    };
    r.save()?;
    r.packing()?;
    r.elastic()?;
    r.rates()?;
    for loading in [Loading::Tension, Loading::Compression, Loading::Shear] {
        r.orientation(loading)?;
    }
    r.size()?;
    r.envelope()?;
    (r.progress)("done");
    Ok(r.rep)
}

/// The three orientation studies of the paper.
#[derive(Debug, Clone, Copy)]
enum Loading {
    Tension,
    Compression,
    Shear,
}

impl Loading {
    fn name(self) -> &'static str {
        match self {
            Loading::Tension => "tension",
            Loading::Compression => "compression",
            Loading::Shear => "shear",
        }
    }

    fn preset(self) -> Preset {
        match self {
            Loading::Tension => Preset::UniaxialTension,
            Loading::Compression => Preset::UniaxialCompression,
            Loading::Shear => Preset::SimpleShear,
        }
    }
}

/// A reproduction under way.
struct Reproduction<'a> {
    rep: ReproReport,
    base: &'a RunConfig,
    opts: &'a ReproOptions,
    dir: &'a Path,
    t0: Instant,
    progress: &'a mut (dyn FnMut(&str) + Send),
    sweep: SweepOptions,
}

fn fig(label: &str, image: &str, shows: &str, paper: &str) -> FigureEntry {
    FigureEntry {
        label: label.into(),
        image: image.into(),
        shows: shows.into(),
        paper: paper.into(),
    }
}

impl Reproduction<'_> {
    /// Rewrites `reproduce.json` and `report.html`.
    fn save(&mut self) -> Result<(), RunError> {
        self.rep.seconds = self.t0.elapsed().as_secs_f64();
        write_json(&self.rep.json, &self.rep)?;
        write_text_atomic(&self.rep.html, &html(self.base, &self.rep))?;
        Ok(())
    }

    /// Runs `study` into `sub`, reporting its progress as `name`.
    fn study<S: Study>(
        &mut self,
        name: &str,
        study: &S,
        sub: &str,
    ) -> Result<StudyOutcome<S::Report>, RunError> {
        (self.progress)(name);
        let progress = &mut *self.progress;
        run_study(study, &self.dir.join(sub), &self.sweep, &mut |p| match p {
            StudyProgress::Members(m) => progress(&format!("{name}: {}/{}", m.done, m.total)),
            StudyProgress::Step(s) => progress(&format!("{name}: {s}")),
        })
    }

    /// Marks `name` finished and saves.
    fn finished(&mut self, name: &str) -> Result<(), RunError> {
        self.rep.finished.push(name.into());
        self.save()
    }

    /// The cell of the loading studies at the studies' rate.
    fn study_cell(&self) -> RunConfig {
        let mut c = self.base.clone();
        c.packing.particles = self.opts.cell_particles;
        c.loading.steps_per_unit_strain = self.opts.study_rate;
        c
    }

    /// Fig. 1a, 1b.
    fn packing(&mut self) -> Result<(), RunError> {
        let (b, o) = (self.base, self.opts);
        let study = PackingStudy::new(PackingStudyOptions {
            particles: o.packing_particles.clone(),
            seeds: o.packing_seeds,
            radius: b.packing.radius,
            polydispersity: b.packing.polydispersity,
            interaction_ratio: b.model.interaction_ratio,
        })?;
        let pk = self.study("packing study", &study, "packing")?.report;
        if let Some(s) = pk.stats.iter().max_by_key(|s| s.particles) {
            let n = &mut self.rep.numbers;
            n.largest_particles = Some(s.particles);
            n.packing_fraction = Some(s.mean);
            n.packing_fraction_std = Some(s.std);
        }
        self.rep.figures.push(fig(
            "1a",
            "packing/fig1a.png",
            "Packing fraction φ of the generated periodic packings against N (mean and spread over seeds).",
            "φ converges to about 0.64 (random close packing) with a spread that shrinks as N grows.",
        ));
        self.rep.figures.push(fig(
            "1b",
            "packing/fig1b.png",
            "Distribution of contact/bond directions of the largest packing.",
            "Bond directions are uniformly distributed: the packings are statistically isotropic.",
        ));
        self.finished("packing")
    }

    /// Figs. 6–7, on the packing study's packing of that size if there is one.
    fn elastic(&mut self) -> Result<(), RunError> {
        let o = self.opts;
        let file = self
            .dir
            .join("packing/packings")
            .join(format!("packing-n{}-s1.txt", o.elastic_particles));
        let packing = if file.is_file() {
            read_spherepack(&file)?
        } else {
            let mut c = self.base.clone();
            c.packing.particles = o.elastic_particles;
            load_packing(&c)?
        };
        let options = ElasticStudyOptions {
            interaction_ratios: vec![1.2, 1.5],
            shear_ratios: o.elastic_shear_ratios.clone(),
            dynamic_shear_ratios: o.elastic_dynamic.clone(),
            rotations: o.elastic_rotations.clone(),
            ..Default::default()
        };
        let study = ElasticStudy::new(packing, options)?;
        let el = self.study("elastic study", &study, "elastic")?.report;
        elastic_numbers(&el, &mut self.rep.numbers);
        self.rep.figures.push(fig(
            "6–7",
            "elastic/fig6-7.png",
            "Macroscopic E/E_b and ν against the shear ratio α = G_b/E_b for I_r 1.2 and 1.5: \
             static solver, affine estimate, closed-form isotropic estimate (and quasi-static DEM).",
            "E/E_b grows and ν falls with α; the closed form follows the trends but overestimates \
             the stiffness, as the affine assumption ignores particle rotations and fluctuations.",
        ));
        self.finished("elastic")
    }

    /// Fig. 8a, 8b: the rate study on the tension cell.
    fn rates(&mut self) -> Result<(), RunError> {
        let mut c = self.base.clone();
        c.packing.particles = self.opts.cell_particles;
        c.loading.preset = Preset::UniaxialTension;
        let study = RateStudy::new(c, self.opts.rates.clone())?;
        let done = self.study("rate runs", &study, "rates")?;
        self.rep.numbers.rate_peaks = done
            .report
            .results
            .iter()
            .filter_map(|r| {
                let s = r.summary.as_ref()?;
                Some(RatePeak {
                    steps_per_unit_strain: r.steps_per_unit_strain,
                    peak_stress: s.peak_stress,
                    max_lateral_before_peak: s.max_lateral_before_peak,
                    dissipated_energy_density: s.dissipated_energy_density,
                    damping_share_after_peak: s.damping_share_after_peak,
                    dissipated_vs_slowest: r.dissipated_vs_slowest,
                })
            })
            .collect();
        self.rep.figures.push(fig(
            "8a",
            "rates/fig8a.png",
            "Axial and lateral stresses of the uniaxial tension run against the axial strain.",
            "The predictor of the periodic cell keeps the lateral stresses at (numerically) zero \
             before and after the peak.",
        ));
        self.rep.figures.push(fig(
            "8b",
            "rates/fig8b.png",
            "Axial stress–strain curves of the tension run at the loading rates.",
            "Slow enough loading (≥ 2e7 steps per unit strain) gives rate-independent curves; \
             fast loading raises the peak and the post-peak stress.",
        ));
        self.finished("rates")
    }

    /// Fig. 8c, 9b, 9c (and the Fig. 5 crack views in tension).
    fn orientation(&mut self, loading: Loading) -> Result<(), RunError> {
        let o = self.opts;
        let (name, preset) = (loading.name(), loading.preset());
        let (angles, final_strain, drop) = match loading {
            Loading::Tension => (&o.tension_angles, None, None),
            Loading::Compression => (&o.compression_angles, Some(4e-3), Some(0.5)),
            Loading::Shear => (&o.shear_angles, Some(3e-3), None),
        };
        let mut c = self.study_cell();
        c.loading.preset = preset;
        if let Some(f) = final_strain {
            c.loading.final_strain = c.loading.final_strain.max(f);
        }
        if let Some(d) = drop {
            c.loading.stop_fraction = d;
        }
        let tension = matches!(loading, Loading::Tension);
        let options = OrientationOptions {
            angles: angles.clone(),
            drop,
            crack_views: if tension { vec![0.0, 45.0] } else { vec![] },
            ..Default::default()
        };
        let sub = format!("orientation-{name}");
        let study = OrientationStudy::new(c, options)?;
        let done = self.study(&format!("orientation study ({name})"), &study, &sub)?;
        let brittle = brittle_of(&done.report);
        self.orientation_figures(loading, &sub, &done.files, brittle.as_ref());
        let n = &mut self.rep.numbers;
        *match loading {
            Loading::Tension => &mut n.brittle_tension,
            Loading::Compression => &mut n.brittle_compression,
            Loading::Shear => &mut n.brittle_shear,
        } = brittle;
        self.finished(&sub)
    }

    fn orientation_figures(
        &mut self,
        loading: Loading,
        sub: &str,
        files: &[PathBuf],
        brittle: Option<&Brittle>,
    ) {
        let (label, shows, paper) = match loading {
            Loading::Tension => (
                "8c",
                "Dissipated energy up to the post-peak drop and peak stress against the cell \
                 orientation in uniaxial tension.",
                "The response depends on the orientation of the periodic cell relative to the \
                 load; the most brittle orientation (least dissipated energy) is used for \
                 calibration.",
            ),
            Loading::Compression => (
                "9b",
                "Dissipated energy and peak stress against the cell orientation in uniaxial \
                 compression.",
                "In compression the orientation matters too; the most brittle angle is chosen \
                 the same way as in tension.",
            ),
            Loading::Shear => (
                "9c",
                "Dissipated energy and peak stress against the cell orientation in simple shear.",
                "In simple shear the most brittle orientation differs from the tension one.",
            ),
        };
        let angle = brittle.map_or("none reached the drop".to_string(), |b| {
            format!("{}°", b.angle)
        });
        self.rep.figures.push(fig(
            label,
            &format!("{sub}/measure.png"),
            &format!("{shows} Most brittle angle here: {angle}."),
            paper,
        ));
        self.rep.figures.push(fig(
            &format!("{label} (curves)"),
            &format!("{sub}/curves.png"),
            "Stress–strain curves of all orientations.",
            "The curves coincide before the peak and differ after it.",
        ));
        if !matches!(loading, Loading::Tension) {
            return;
        }
        for f in files {
            let Some(file) = f.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if file.starts_with("cracks-") && file.ends_with(".png") {
                self.rep.figures.push(fig(
                    "5",
                    &format!("{sub}/{file}"),
                    &format!(
                        "Crack view (bonds with damage ≥ 0.5) at the end of the tension run, {file}."
                    ),
                    "Periodic cells crack along planes compatible with the periodicity; the crack \
                     orientation follows the cell orientation.",
                ));
            }
        }
    }

    /// Fig. 9a.
    fn size(&mut self) -> Result<(), RunError> {
        let mut c = self.study_cell();
        c.loading.preset = Preset::UniaxialTension;
        let options = SizeOptions {
            particles: self.opts.size_particles.clone(),
            ..Default::default()
        };
        let study = SizeStudy::new(c, options)?;
        let sz = self.study("size study", &study, "size")?.report;
        self.rep.numbers.size_peaks = sz
            .results
            .iter()
            .filter_map(|r| {
                r.summary
                    .as_ref()
                    .map(|s| (r.member.clone(), s.peak_stress))
            })
            .collect();
        self.rep.figures.push(fig(
            "9a",
            "size/curves.png",
            "Tension stress–strain curves for several cell sizes (N at fixed radius) and particle \
             sizes (radius at fixed cell).",
            "The pre-peak response and peak stress hardly depend on the cell size; the post-peak \
             branch becomes more brittle for larger cells (the crack energy is spread over a \
             larger volume).",
        ));
        self.rep.figures.push(fig(
            "9a (energy)",
            "size/fracture-energy.png",
            "Fracture energy G_F and peak stress against the cell size.",
            "G_F per crack area is about constant: the cell size acts as a crack band width.",
        ));
        self.finished("size")
    }

    /// Fig. 10: the base cohesion and its fractions.
    fn envelope(&mut self) -> Result<(), RunError> {
        let o = self.opts;
        let cell = self.study_cell();
        let sets: Vec<ParameterSet> = o
            .envelope_cohesion_factors
            .iter()
            .map(|&f| {
                let mut c = cell.clone();
                let mut micro = c.model.law.micro();
                micro.cohesion *= f;
                c.model.law = c.model.law.with_micro(&micro);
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
        let options = EnvelopeOptions {
            angles: envelope_path_angles(o.envelope_paths, o.envelope_tc_paths, STRENGTH_RATIO)?,
            min_final_strain: o.envelope_min_final_strain,
            ..Default::default()
        };
        let study = EnvelopeStudy::new(sets, options)?;
        let env = self.study("envelope study", &study, "envelope")?.report;
        self.rep.numbers.envelope = env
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
        self.rep.figures.push(fig(
            "10",
            "envelope/envelope.png",
            "Plane-stress failure envelope in the (σ_xx, σ_yy) plane (MPa), one polygon per \
             parameter set; paths without a peak are separate markers at the stress they reached.",
            "The envelope has the shape of concrete's: f_t/f_c around 0.1 and a biaxial \
             compressive strength above the uniaxial one.",
        ));
        self.rep.figures.push(fig(
            "10 (normalized)",
            "envelope/envelope-normalized.png",
            "The envelopes normalized by each set's f_c.",
            "Normalized envelopes of different parameter sets nearly coincide.",
        ));
        self.finished("envelope")
    }
}
fn elastic_numbers(el: &ElasticReport, n: &mut KeyNumbers) {
    let at = |method: &str| {
        el.rows
            .iter()
            .filter(|r| r.method == method)
            .min_by(|a, b| {
                let d = |r: &crate::studies::elastic::ElasticRow| {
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

fn num(v: Option<f64>) -> String {
    v.map_or("—".to_string(), |v| format!("{v:.4}"))
}

fn mpa(v: Option<f64>) -> String {
    v.map_or("—".to_string(), |v| format!("{:.3} MPa", v / 1e6))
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
                "{} (max |lateral| before peak {}); dissipated {:.4e} J/m³ ({} vs the \
                 slowest), damping share after the peak {}",
                mpa(Some(r.peak_stress)),
                mpa(Some(r.max_lateral_before_peak)),
                r.dissipated_energy_density,
                r.dissipated_vs_slowest
                    .map_or("—".into(), |d| format!("{:+.1} %", 100.0 * d)),
                r.damping_share_after_peak
                    .map_or("—".into(), |d| format!("{:.1} %", 100.0 * d)),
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
    let mut page = Page::new("pericell: reproduction of the paper's figures");
    page.text(&format!(
        "Setup: {}. Studies finished: {}. Wall time so far: {:.1} s.",
        if rep.quick { "quick" } else { "full" },
        if rep.finished.is_empty() {
            "none yet".to_string()
        } else {
            rep.finished.join(", ")
        },
        rep.seconds
    ));
    let pairs = |v: Vec<(String, String)>| -> Vec<Vec<String>> {
        v.into_iter().map(|(k, v)| vec![k, v]).collect()
    };
    page.heading("Key numbers")
        .table(&["quantity", "value"], &pairs(key_rows(rep)));
    page.heading("Figures");
    for f in &rep.figures {
        page.figure(
            &f.image,
            &format!("Fig. {}", f.label),
            &format!(
                "<b>Fig. {}.</b> {} <i>Paper:</i> {}",
                esc(&f.label),
                esc(&f.shows),
                esc(&f.paper)
            ),
        );
    }
    let json =
        |v: serde_json::Result<serde_json::Value>| v.map(|v| flatten(&v)).unwrap_or_default();
    page.heading("Parameters (base config)")
        .table(&["key", "value"], &pairs(json(serde_json::to_value(base))));
    page.heading("Setup of the studies")
        .table(&[], &pairs(json(serde_json::to_value(&rep.options))));
    page.finish()
}
