//! One simulation from a [`RunConfig`]: packing → bonds → engine → rotated
//! cell → mixed control along the path, with results written as they come
//! (CSV rows flushed as they are written, VTK at the peak and the end, the
//! summary JSON at the end — and also when the run fails, with what it had).

use crate::config::{ComponentKind, Preset, RunConfig};
use pericell_core::{
    cell::rotation,
    control::{ControlParams, LoadPath, MixedControl, Prescribed, Ramp},
    dem::{elastic::affine_stiffness, DemParams, Engine},
    generate::CompactionParams,
    generate_packing,
    law::{BondLaw, DamagePlasticLaw},
    tensor::strain_to_voigt,
    BondNetwork, CoreError, Packing, PackingSpec, PeriodicCell, Vec3,
};
use pericell_io::{
    read_spherepack, write_bonds, write_cell_box, write_json, write_particles, IoError, LinePlot,
    Series, SeriesStyle, TableWriter,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// What can stop a run.
#[derive(Debug, Error)]
pub enum RunError {
    /// Physics or parameters.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// Files.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The static solver.
    #[error(transparent)]
    Static(#[from] pericell_static::StaticError),
    /// A sweep's member list is unusable (empty or duplicate names, names
    /// that are not plain folder names).
    #[error("invalid sweep: {reason}")]
    InvalidSweep {
        /// What is wrong and how to fix it.
        reason: String,
    },
    /// A sweep folder holds a finished member of the same name that was run
    /// with another config, so resuming would mix two studies.
    #[error(
        "`{}` holds member `{name}` run with a different config; use another output folder \
         or delete `{}`",
        dir.display(),
        dir.join(name).display()
    )]
    SweepMismatch {
        /// The sweep folder.
        dir: PathBuf,
        /// The member.
        name: String,
    },
    /// A study's options or base config are unusable.
    #[error("invalid study: {reason}")]
    InvalidStudy {
        /// What is wrong and how to fix it.
        reason: String,
    },
    /// Stopped on request after some evaluations (used to test resuming).
    #[error("interrupted after {after} evaluations; run again with --resume to continue")]
    Interrupted {
        /// Evaluations finished and logged.
        after: usize,
    },
    /// A result file written by a run could not be parsed.
    #[error("cannot read `{}`: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// Progress of a run, for display.
#[derive(Debug, Clone, Copy)]
pub struct RunProgress {
    /// Steps done.
    pub step: u64,
    /// Driving strain reached over its final value.
    pub fraction: f64,
    /// Driving strain and stress.
    pub strain: f64,
    /// Driving stress (Pa), positive along the drive.
    pub stress: f64,
    /// Peak so far (Pa).
    pub peak: f64,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The driving strain reached `final_strain`.
    FinalStrain,
    /// The stress fell below `stop_fraction` of the peak.
    PostPeak,
    /// `max_steps` reached.
    MaxSteps,
}

/// The summary of a run (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Path preset.
    pub preset: Preset,
    /// Cell rotation angle (degrees) and axis.
    pub orientation: f64,
    /// Rotation axis.
    pub rotation_axis: [f64; 3],
    /// Particles and bonds.
    pub particles: usize,
    /// Bonds.
    pub bonds: usize,
    /// Peak driving stress (Pa, positive along the drive).
    pub peak_stress: f64,
    /// Driving strain at the peak.
    pub peak_strain: f64,
    /// Driving strain where the stress first fell to 50 % of the peak after it.
    pub strain_at_50_post_peak: Option<f64>,
    /// … and to 20 %.
    pub strain_at_20_post_peak: Option<f64>,
    /// Energy dissipated by damage and slip per unit cell volume (J/m³).
    pub dissipated_energy_density: f64,
    /// Energy dissipated by damping per unit volume (J/m³).
    pub damping_energy_density: f64,
    /// External work per unit volume (J/m³).
    pub external_work_density: f64,
    /// Relative energy balance error at the end.
    pub energy_balance_error: f64,
    /// Largest |lateral stress| (non-driving stress-controlled components)
    /// before the peak, over the peak.
    pub max_lateral_before_peak: f64,
    /// … after the peak, over the peak.
    pub max_lateral_after_peak: f64,
    /// Initial tangent (driving stress over strain in the first 10 % of the
    /// peak), Pa.
    pub initial_modulus: f64,
    /// Steps run.
    pub steps: u64,
    /// Time step (s).
    pub dt: f64,
    /// Why it stopped.
    pub stop: StopReason,
    /// Wall time (s).
    pub seconds: f64,
    /// Broken bonds at the end.
    pub broken_bonds: u64,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// The packing of a config: read or generated.
pub fn load_packing(cfg: &RunConfig) -> Result<Packing, RunError> {
    let p = &cfg.packing;
    Ok(match &p.file {
        Some(f) => read_spherepack(f)?,
        None => {
            let spec = PackingSpec {
                particles: p.particles,
                radius: p.radius,
                polydispersity: p.polydispersity,
                seed: p.seed,
            };
            generate_packing(&spec, &CompactionParams::default(), &mut |_| {})?.0
        }
    })
}

/// The bond law of a config.
pub fn law_of(cfg: &RunConfig) -> Result<DamagePlasticLaw, CoreError> {
    let m = &cfg.model;
    let law = DamagePlasticLaw {
        young: m.young_bond,
        shear: m.shear_ratio * m.young_bond,
        eps0: m.eps0,
        epsf: m.epsf,
        cohesion: m.cohesion,
        friction_angle: m.friction_angle.to_radians(),
    };
    law.validate()?;
    Ok(law)
}

/// The load path of a config, and the sign of its drive.
pub fn path_of(cfg: &RunConfig) -> LoadPath {
    let l = &cfg.loading;
    match l.preset {
        Preset::UniaxialTension => LoadPath::uniaxial(1.0),
        Preset::UniaxialCompression => LoadPath::uniaxial(-1.0),
        Preset::SimpleShear => LoadPath::simple_shear(1.0),
        Preset::PureShear => LoadPath::pure_shear(1.0),
        Preset::Hydrostatic => LoadPath::hydrostatic(-1.0),
        Preset::Biaxial => LoadPath::plane_stress(l.stress_angle.to_radians(), 1.0),
        Preset::Custom => {
            let c = l.custom.as_ref().expect("validated: custom path present");
            let ramp = |k: usize| Ramp {
                knots: c.components[k].knots.iter().map(|p| (p[0], p[1])).collect(),
            };
            let comp = |k: usize| match c.components[k].kind {
                ComponentKind::Strain => Prescribed::Strain(ramp(k)),
                ComponentKind::Stress => Prescribed::Stress(ramp(k)),
            };
            let mut p = LoadPath::cartesian(std::array::from_fn(comp));
            if let Some(b) = c.basis {
                p.basis = b;
            }
            p
        }
    }
}

/// The driving component `k` of a path and its slope `a_k = slope · t`:
/// the first strain-prescribed component that grows. The driving strain is
/// `a_k / slope` (= the progress: ε_xx in uniaxial and pure shear, γ_xy in
/// simple shear, −ε_xx in hydrostatic compression) and the driving stress its
/// work conjugate `b_k · slope` (σ_xx, σ_xx − σ_yy, σ_xy, −σ_xx), so both are
/// positive along the drive. Custom paths are driven by their component 0
/// with slope ±1 (the sign of its ramp).
pub fn drive_of(path: &LoadPath, preset: Preset) -> (usize, f64) {
    if preset == Preset::Custom {
        let r = match &path.components[0] {
            Prescribed::Strain(r) | Prescribed::Stress(r) => r,
        };
        let first = r.knots.first().map_or(0.0, |k| k.1);
        let last = r.knots.last().map_or(0.0, |k| k.1);
        return (0, if last < first { -1.0 } else { 1.0 });
    }
    path.components
        .iter()
        .enumerate()
        .find_map(|(k, c)| match c {
            Prescribed::Strain(r) if r.at(1.0) != r.at(0.0) => Some((k, r.at(1.0) - r.at(0.0))),
            _ => None,
        })
        .unwrap_or((0, 1.0))
}

/// What the VTK writer needs from a moment of the run.
struct Snapshot {
    positions: Vec<Vec3>,
    cell: PeriodicCell,
    radii: Vec<f64>,
    segments: Vec<(Vec3, Vec3)>,
    ends: Vec<(u32, u32)>,
    damage: Vec<f64>,
    normal_stress: Vec<f64>,
}

fn snapshot<L: BondLaw>(engine: &Engine<L>, radii: &[f64]) -> Result<Snapshot, CoreError> {
    let h = engine.cell_matrix();
    let cell = PeriodicCell::new(h)?;
    let positions = engine.positions_wrapped();
    let s = &engine.particles().s;
    let nb = engine.bond_count();
    let mut segments = Vec::with_capacity(nb);
    let mut damage = Vec::with_capacity(nb);
    let mut ends = Vec::with_capacity(nb);
    let mut normal_stress = Vec::with_capacity(nb);
    let forces = engine.bond_forces();
    for (k, b) in engine.bonds().iter().enumerate() {
        let branch = h * (s[b.j as usize] + b.shift - s[b.i as usize]);
        let xi = positions[b.i as usize];
        segments.push((xi, xi + branch));
        ends.push((b.i, b.j));
        damage.push(engine.law().damage(&engine.bond_states()[k]));
        let n = branch.normalize();
        normal_stress.push(forces[k].force.dot(&n) / b.area);
    }
    Ok(Snapshot {
        positions,
        cell,
        radii: radii.to_vec(),
        segments,
        ends,
        damage,
        normal_stress,
    })
}

fn write_snapshot(
    dir: &Path,
    name: &str,
    s: &Snapshot,
    files: &mut Vec<PathBuf>,
) -> Result<(), IoError> {
    let n = s.positions.len();
    let mut sum = vec![0.0; n];
    let mut cnt = vec![0.0f64; n];
    // Mean damage of a particle's bonds, for colouring spheres.
    for (&(i, j), d) in s.ends.iter().zip(&s.damage) {
        for p in [i as usize, j as usize] {
            sum[p] += d;
            cnt[p] += 1.0;
        }
    }
    let mean: Vec<f64> = sum.iter().zip(&cnt).map(|(s, c)| s / c.max(1.0)).collect();
    let broken: Vec<f64> = s
        .damage
        .iter()
        .map(|d| if *d >= 1.0 { 1.0 } else { 0.0 })
        .collect();
    let pf = dir.join(format!("{name}-particles.vtu"));
    write_particles(&pf, &s.positions, &s.radii, &[("damage", &mean)])?;
    let bf = dir.join(format!("{name}-bonds.vtu"));
    write_bonds(
        &bf,
        &s.segments,
        &[
            ("damage", &s.damage),
            ("normal_stress", &s.normal_stress),
            ("broken", &broken),
        ],
    )?;
    let cf = dir.join(format!("{name}-cell.vtu"));
    write_cell_box(&cf, &s.cell)?;
    // Bond midpoints and damage, for plots without ParaView.
    let tf = dir.join(format!("{name}-bonds.csv"));
    let mut t = TableWriter::create(&tf, &["x", "y", "z", "damage"])?;
    for ((a, b), d) in s.segments.iter().zip(&s.damage) {
        let m = 0.5 * (a + b);
        t.write_row(&[m.x, m.y, m.z, *d])?;
    }
    files.extend([pf, bf, cf, tf]);
    Ok(())
}

/// Column names of `series.csv`.
pub const SERIES_COLUMNS: [&str; 29] = [
    "step",
    "progress",
    "strain_xx",
    "strain_yy",
    "strain_zz",
    "strain_yz",
    "strain_zx",
    "strain_xy",
    "stress_xx",
    "stress_yy",
    "stress_zz",
    "stress_yz",
    "stress_zx",
    "stress_xy",
    "drive_strain",
    "drive_stress",
    "intact",
    "damaged",
    "broken",
    "external_work",
    "stored",
    "damage_dissipation",
    "plastic_work",
    "damping_work",
    "kinetic",
    "balance_error",
    "unbalanced",
    "dt",
    "time",
];

/// Run the simulation of `cfg`, writing into `out` (created if needed).
/// The whole run goes on a thread of the rayon pool, so its steps' passes
/// do not hand work over to the pool from outside at every step.
pub fn run_simulation(
    cfg: &RunConfig,
    out: &Path,
    progress: &mut (dyn FnMut(&RunProgress) + Send),
) -> Result<RunSummary, RunError> {
    pericell_core::dem::on_pool(|| simulate(cfg, out, progress))
}

fn simulate(
    cfg: &RunConfig,
    out: &Path,
    progress: &mut (dyn FnMut(&RunProgress) + Send),
) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    std::fs::create_dir_all(out).map_err(|source| IoError::File {
        action: "create folder",
        path: out.to_path_buf(),
        source,
    })?;
    let packing = load_packing(cfg)?;
    let network = BondNetwork::build(&packing, cfg.model.interaction_ratio)?;
    let law = law_of(cfg)?;
    let params = DemParams {
        density: cfg.model.density,
        damping: cfg.engine.damping,
        safety: cfg.engine.timestep_safety,
        ..DemParams::default()
    };
    let mut engine = Engine::new(&packing, &network, law, params)?;
    let l = &cfg.loading;
    let axis = Vec3::from(l.rotation_axis);
    let r = rotation(&axis, l.orientation.to_radians());
    engine.rotate(&r)?;
    let rotated = packing.rotated(&r)?;
    let c0 = affine_stiffness(&rotated, &network, law.young, law.shear);
    let path = path_of(cfg);
    let (drive, slope) = drive_of(&path, cfg.loading.preset);
    let mut ctrl = MixedControl::new(path, &c0, ControlParams::default());
    let volume = packing.cell().volume();

    let mut files = Vec::new();
    let series_path = out.join("series.csv");
    let mut table = TableWriter::create(&series_path, &SERIES_COLUMNS)?;
    files.push(series_path);

    let dt_progress = 1.0 / l.steps_per_unit_strain;
    let t_final = l.final_strain;
    let mut t = 0.0;
    let mut strain = [0.0; 6];
    let mut stress = [0.0; 6];
    let mut peak = 0.0f64;
    let mut peak_strain = 0.0;
    let mut peak_step = 0u64;
    let mut at50 = None;
    let mut at20 = None;
    let mut lateral_before = 0.0f64;
    let mut lateral_after = 0.0f64;
    let mut peak_snapshot: Option<Snapshot> = None;
    let mut curve: Vec<(f64, f64)> = Vec::new();
    let radii = packing.radii().to_vec();
    let (rep, stop) = loop {
        let de = ctrl.increment(t, t + dt_progress, &strain, &stress);
        let de_m = pericell_core::tensor::voigt_to_strain(&de);
        let rep = engine.step(&de_m)?;
        t += dt_progress;
        strain = strain_to_voigt(&rep.strain_after);
        stress = rep.stress_voigt;
        let (a, b) = ctrl.components(&strain, &stress);
        let drive_strain = a[drive] / slope;
        let drive_stress = b[drive] * slope;
        let lateral = (0..6)
            .filter(|&k| !ctrl.target(k, t).1)
            .map(|k| (b[k] - ctrl.target(k, t).0).abs())
            .fold(0.0, f64::max);
        if drive_stress > peak {
            peak = drive_stress;
            peak_strain = drive_strain;
            if cfg.output.vtk && rep.step >= peak_step + cfg.output.every as u64 {
                peak_snapshot = Some(snapshot(&engine, &radii)?);
                peak_step = rep.step;
            }
        }
        let post_peak = drive_stress < 0.98 * peak && peak > 0.0;
        if !post_peak {
            lateral_before = lateral_before.max(lateral);
        } else {
            lateral_after = lateral_after.max(lateral);
            if at50.is_none() && drive_stress <= 0.5 * peak {
                at50 = Some(drive_strain);
            }
            if at20.is_none() && drive_stress <= 0.2 * peak {
                at20 = Some(drive_strain);
            }
        }
        let reason = if t >= t_final - 0.5 * dt_progress {
            Some(StopReason::FinalStrain)
        } else if l.stop_fraction > 0.0 && post_peak && drive_stress <= l.stop_fraction * peak {
            Some(StopReason::PostPeak)
        } else if rep.step >= l.max_steps as u64 {
            Some(StopReason::MaxSteps)
        } else {
            None
        };
        if rep.step % cfg.output.every as u64 == 0 || reason.is_some() {
            let e = &rep.energies;
            let mut row = vec![rep.step as f64, t];
            row.extend_from_slice(&strain);
            row.extend_from_slice(&stress);
            row.extend_from_slice(&[
                drive_strain,
                drive_stress,
                rep.counts.intact as f64,
                rep.counts.damaged as f64,
                rep.counts.broken as f64,
                e.external_work,
                e.stored,
                e.damage,
                e.plastic,
                e.damping,
                e.kinetic,
                e.balance_error(),
                rep.unbalanced,
                rep.dt,
                rep.step as f64 * rep.dt,
            ]);
            table.write_row(&row)?;
            curve.push((drive_strain, drive_stress));
            progress(&RunProgress {
                step: rep.step,
                fraction: t / t_final,
                strain: drive_strain,
                stress: drive_stress,
                peak,
            });
        }
        if let Some(r) = reason {
            break (rep, r);
        }
    };
    if cfg.output.vtk {
        if let Some(s) = &peak_snapshot {
            write_snapshot(out, "peak", s, &mut files)?;
        }
        write_snapshot(out, "end", &snapshot(&engine, &radii)?, &mut files)?;
    }
    if cfg.output.plot {
        let plot = LinePlot::new(
            format!(
                "{:?}, orientation {}°",
                cfg.loading.preset, cfg.loading.orientation
            ),
            "driving strain",
            "driving stress (MPa)",
        )
        .with_series(Series::new(
            "σ–ε",
            curve.iter().map(|(e, s)| (*e, s / 1e6)).collect(),
            SeriesStyle::Line,
        ));
        for ext in ["png", "svg"] {
            let f = out.join(format!("stress-strain.{ext}"));
            plot.save(&f)?;
            files.push(f);
        }
    }
    // Secant modulus at the first recorded point above 10 % of the peak.
    let initial_modulus = curve
        .iter()
        .find(|(e, s)| *s >= 0.1 * peak && *e > 0.0)
        .map_or(0.0, |(e, s)| s / e);
    let e = rep.energies;
    let summary = RunSummary {
        preset: cfg.loading.preset,
        orientation: cfg.loading.orientation,
        rotation_axis: cfg.loading.rotation_axis,
        particles: packing.len(),
        bonds: network.bonds.len(),
        peak_stress: peak,
        peak_strain,
        strain_at_50_post_peak: at50,
        strain_at_20_post_peak: at20,
        dissipated_energy_density: (e.damage + e.plastic) / volume,
        damping_energy_density: e.damping / volume,
        external_work_density: e.external_work / volume,
        energy_balance_error: e.balance_error(),
        max_lateral_before_peak: if peak > 0.0 {
            lateral_before / peak
        } else {
            0.0
        },
        max_lateral_after_peak: if peak > 0.0 {
            lateral_after / peak
        } else {
            0.0
        },
        initial_modulus,
        steps: rep.step,
        dt: rep.dt,
        stop,
        seconds: t0.elapsed().as_secs_f64(),
        broken_bonds: rep.counts.broken,
        files: files.clone(),
    };
    write_json(out.join("summary.json"), &summary)?;
    Ok(summary)
}
