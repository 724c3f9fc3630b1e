//! One cell simulation: packing → bonds → engine → rotated cell → mixed
//! control along the path until a stopping rule fires. What it writes is
//! up to its [observers](super::observe); the summary is always written.

use super::{
    config::{LoadingConfig, RunConfig},
    observe::{clear_previous, run_files, standard_observers, EngineView, Observer, Recorder},
    path::{drive_of, path_of},
    summary::{
        run_digest, QuasiStaticLimits, RunStats, RunSummary, StopReason, KINETIC_RATIO_LIMIT,
        LATERAL_LIMIT, SUMMARY_FILE,
    },
};
use crate::{
    error::RunError,
    model::{LawFamily, WithLaw},
};
use pericell_core::{
    cell::rotation,
    control::{MixedControl, RateControl},
    dem::{elastic::affine_stiffness, Engine, StepReport},
    generate::CompactionParams,
    generate_packing,
    law::BondLaw,
    tensor::{strain_to_voigt, voigt_to_strain, Voigt6},
    BondNetwork, Packing, PackingSpec, Vec3,
};
use pericell_io::{read_spherepack, write_json, FolderLock, SeriesRow};
use std::path::Path;
use std::time::Instant;

/// Progress of a run, for display.
#[derive(Debug, Clone, Copy)]
pub struct RunProgress {
    /// Steps done.
    pub step: u64,
    /// Driving strain reached over its final value.
    pub fraction: f64,
    /// Driving strain.
    pub strain: f64,
    /// Driving stress (Pa), positive along the drive.
    pub stress: f64,
    /// Peak so far (Pa).
    pub peak: f64,
}

/// The packing of a config: read or generated.
pub fn load_packing(cfg: &RunConfig) -> Result<Packing, RunError> {
    let p = &cfg.packing;
    let packing = match &p.file {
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
    };
    tracing::info!(
        particles = packing.len(),
        packing_fraction = packing.packing_fraction(),
        "packing"
    );
    Ok(packing)
}

/// Runs `cfg` into `out` (created if needed; locked against other
/// processes; the files of an earlier run removed) with the outputs its
/// `[output]` asks for, and writes `out/summary.json`. The whole run goes
/// on a thread of the rayon pool, so its steps' passes do not hand work
/// over to the pool from outside at every step.
///
/// ```no_run
/// use pericell_studies::experiment::{run_simulation, RunConfig};
/// let cfg = RunConfig::load("examples/tension.toml".as_ref())?;
/// let summary = run_simulation(&cfg, "out/tension".as_ref(), &mut |_| {})?;
/// println!("peak {:.4} MPa", summary.peak_stress / 1e6);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run_simulation(
    cfg: &RunConfig,
    out: &Path,
    progress: &mut (dyn FnMut(&RunProgress) + Send),
) -> Result<RunSummary, RunError> {
    let _lock = open_run_folder(out)?;
    let mut observers = standard_observers(cfg, out)?;
    let summary = run_observed(cfg, &mut observers, progress)?;
    write_json(out.join(SUMMARY_FILE), &summary)?;
    Ok(summary)
}

/// Locks `out` (created if needed) for a run and removes the files of an
/// earlier run there. Refused: a folder another command wrote, and a
/// folder pericell never wrote that holds a file of a run's names.
pub fn open_run_folder(out: &Path) -> Result<FolderLock, RunError> {
    let names = run_files();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let lock = FolderLock::claim(out, "pericell run", &names)?;
    clear_previous(out)?;
    Ok(lock)
}

/// Runs `cfg`, handing its rows, peaks and end to `observers`; the
/// summary lists the files the observers wrote (nothing else is written).
pub fn run_observed(
    cfg: &RunConfig,
    observers: &mut [Box<dyn Observer>],
    progress: &mut (dyn FnMut(&RunProgress) + Send),
) -> Result<RunSummary, RunError> {
    let cell = BondedCell::of(cfg)?;
    cell.run_observed(cfg, observers, progress)
}

/// Runs `cfg` without writing anything: its summary and its recorded rows
/// (every `output.every` steps and the last), in memory.
pub fn run_in_memory(cfg: &RunConfig) -> Result<(RunSummary, Vec<SeriesRow>), RunError> {
    BondedCell::of(cfg)?.run_in_memory(cfg)
}

/// A packing bonded once, to be loaded many times with different law
/// parameters and paths (a sampler's inner loop).
#[derive(Debug, Clone)]
pub struct BondedCell {
    packing: Packing,
    network: BondNetwork,
    interaction_ratio: f64,
}

impl BondedCell {
    /// `packing` bonded at `interaction_ratio`; refuses a network without a
    /// single bond.
    pub fn new(packing: Packing, interaction_ratio: f64) -> Result<Self, RunError> {
        let network = BondNetwork::build(&packing, interaction_ratio)?;
        if network.bonds.is_empty() {
            return Err(RunError::InvalidRun {
                reason: format!(
                    "the packing has no bonds at interaction_ratio = {interaction_ratio} (no two \
                     spheres are closer than I_r (r_i + r_j)): nothing would carry load; raise \
                     model.interaction_ratio or check the packing"
                ),
            });
        }
        tracing::info!(bonds = network.bonds.len(), "bonds");
        Ok(Self {
            packing,
            network,
            interaction_ratio,
        })
    }

    /// The packing of `cfg`, bonded at its interaction ratio.
    pub fn of(cfg: &RunConfig) -> Result<Self, RunError> {
        Self::new(load_packing(cfg)?, cfg.model.interaction_ratio)
    }

    /// The packing.
    pub fn packing(&self) -> &Packing {
        &self.packing
    }

    /// Bonds of the network.
    pub fn bonds(&self) -> usize {
        self.network.bonds.len()
    }

    /// The interaction ratio it was bonded at.
    pub fn interaction_ratio(&self) -> f64 {
        self.interaction_ratio
    }

    /// Runs `cfg` on this cell (its `[packing]` is not read; its interaction
    /// ratio must be the cell's) with `observers`.
    pub fn run_observed(
        &self,
        cfg: &RunConfig,
        observers: &mut [Box<dyn Observer>],
        progress: &mut (dyn FnMut(&RunProgress) + Send),
    ) -> Result<RunSummary, RunError> {
        if cfg.model.interaction_ratio != self.interaction_ratio {
            return Err(RunError::InvalidRun {
                reason: format!(
                    "model.interaction_ratio = {} differs from the {} this cell was bonded at; \
                     bond the packing again for another ratio",
                    cfg.model.interaction_ratio, self.interaction_ratio
                ),
            });
        }
        pericell_core::dem::on_pool(|| {
            cfg.model.law.with(Simulation {
                cfg,
                cell: self,
                observers,
                progress,
            })
        })
    }

    /// [`BondedCell::run_observed`] keeping the recorded rows in memory and
    /// writing nothing.
    pub fn run_in_memory(&self, cfg: &RunConfig) -> Result<(RunSummary, Vec<SeriesRow>), RunError> {
        let mut obs: Vec<Box<dyn Observer>> = vec![Box::new(Recorder::default())];
        if !cfg.output.at.is_empty() {
            let sampler = super::observe::AtSampler::new(&cfg.output.at);
            obs.push(Box::new(
                sampler.with_rate(cfg.loading.steps_per_unit_strain),
            ));
        }
        let summary = self.run_observed(cfg, &mut obs, &mut |_| {})?;
        let rows = obs
            .into_iter()
            .next()
            .and_then(|o| o.into_rows())
            .unwrap_or_default();
        Ok((summary, rows))
    }
}

/// A run waiting for its law.
struct Simulation<'a> {
    cfg: &'a RunConfig,
    cell: &'a BondedCell,
    observers: &'a mut [Box<dyn Observer>],
    progress: &'a mut (dyn FnMut(&RunProgress) + Send),
}

impl WithLaw for Simulation<'_> {
    type Output = Result<RunSummary, RunError>;
    fn run<F: LawFamily>(self, p: &F::Params) -> Self::Output {
        let law = F::law(p)?;
        simulate(self.cfg, self.cell, law, self.observers, self.progress)
    }
}

/// The engine of `cfg` on `packing`, rotated to the configured
/// orientation, the affine stiffness of the rotated cell (the controller's
/// start) and the number of bonds.
fn build_engine<L: BondLaw>(
    cfg: &RunConfig,
    cell: &BondedCell,
    law: L,
) -> Result<(Engine<L>, Voigt6, usize), RunError> {
    let (packing, network) = (&cell.packing, &cell.network);
    let (eb, gb) = law.moduli();
    let mut engine = Engine::new(packing, network, law, cfg.engine_params())?;
    let l = &cfg.loading;
    let r = rotation(&Vec3::from(l.rotation_axis), l.orientation.to_radians());
    engine.rotate(&r)?;
    let c0 = affine_stiffness(&packing.rotated(&r)?, network, eb, gb);
    tracing::info!(bonds = network.bonds.len(), dt = engine.dt(), "engine");
    Ok((engine, c0, network.bonds.len()))
}

/// The row of `rep` at progress `t`.
fn row_of(rep: &StepReport, t: f64, strain: &[f64; 6], drive: (f64, f64)) -> SeriesRow {
    let e = &rep.energies;
    SeriesRow {
        step: rep.step,
        progress: t,
        strain: *strain,
        stress: rep.stress_voigt,
        drive_strain: drive.0,
        drive_stress: drive.1,
        intact: rep.counts.intact,
        damaged: rep.counts.damaged,
        broken: rep.counts.broken,
        external_work: e.external_work,
        stored: e.stored,
        damage_dissipation: e.damage,
        plastic_work: e.plastic,
        damping_work: e.damping,
        kinetic: e.kinetic,
        balance_error: e.balance_error(),
        unbalanced: rep.unbalanced,
        dt: rep.dt,
        time: rep.step as f64 * rep.dt,
    }
}

fn simulate<L: BondLaw>(
    cfg: &RunConfig,
    cell: &BondedCell,
    law: L,
    observers: &mut [Box<dyn Observer>],
    progress: &mut (dyn FnMut(&RunProgress) + Send),
) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    let packing = &cell.packing;
    let (mut engine, c0, bonds) = build_engine(cfg, cell, law)?;
    let unbonded = unbonded_particles(&engine);
    let path = path_of(cfg);
    let (drive, slope) = drive_of(&path, cfg.loading.preset);
    let mut ctrl = MixedControl::new(path, &c0, cfg.control.clone());
    ctrl.set_nominal_step(1.0 / cfg.loading.steps_per_unit_strain);
    let radii = packing.radii().to_vec();
    let l = &cfg.loading;
    let every = cfg.output.every as u64;
    let dt_progress = 1.0 / l.steps_per_unit_strain;
    let (mut t, mut strain, mut stress) = (0.0, [0.0; 6], [0.0; 6]);
    let mut stats = RunStats::default();
    let mut peak_step = 0u64;
    let mut rate = rate_control(cfg);
    let (mut energies, mut past_peak) = ((0.0, 0.0), false);
    let (rep, stop) = loop {
        let factor = if past_peak {
            rate.factor(energies.0)
        } else {
            1.0
        };
        ctrl.hold_estimate(factor < 1.0);
        let dt = dt_progress * factor;
        let de = ctrl.increment(t, t + dt, &strain, &stress);
        let rep = engine.step(&voigt_to_strain(&de))?;
        t += dt;
        energies = (rep.energies.kinetic, rep.energies.stored);
        rate.observe(rep.energies.damage + rep.energies.plastic);
        // Under rate control, a state counts for the post-peak stop only on
        // the response's branch: a stress passing through the stop during a
        // dynamic event or an unloading is not an equilibrium.
        let settled = rate.on_branch(factor);
        strain = strain_to_voigt(&rep.strain_after);
        stress = rep.stress_voigt;
        let (a, b) = ctrl.components(&strain, &stress);
        let drive_ss = (a[drive] / slope, b[drive] * slope);
        let (raised, post_peak) = stats.update(drive_ss.0, drive_ss.1, lateral_error(&ctrl, &b, t));
        if raised {
            rate.at_peak(energies.1, energies.0, t / dt_progress);
        }
        past_peak = post_peak;
        stats.energies(&rep.energies, raised, post_peak);
        let row = || row_of(&rep, t, &strain, drive_ss);
        step_observers(observers, &row);
        if raised && rep.step >= peak_step + every {
            let view = EngineView {
                engine: &engine,
                radii: &radii,
            };
            peak_observers(observers, &view)?;
            peak_step = rep.step;
        }
        let softened = post_peak && settled && drive_ss.1 <= l.stop_fraction * stats.peak;
        let reason = stop_reason(l, t, softened, rep.step);
        if rep.step % every == 0 || reason.is_some() {
            record_row(observers, &row(), &mut stats)?;
            progress(&RunProgress {
                step: rep.step,
                fraction: t / l.final_strain,
                strain: drive_ss.0,
                stress: drive_ss.1,
                peak: stats.peak,
            });
        }
        if let Some(r) = reason {
            break (rep, r);
        }
    };
    tracing::info!(
        steps = rep.step,
        stop = stop.name(),
        peak = stats.peak,
        "run ended"
    );
    let end = End {
        rep,
        stop,
        volume: packing.cell().volume(),
        particles: packing.len(),
        bonds,
        unbonded,
    };
    let view = EngineView {
        engine: &engine,
        radii: &radii,
    };
    close_run(cfg, packing, (&stats, &end), &view, observers, t0)
}

/// The summary of a finished run, with what its observers add.
fn close_run<L: BondLaw>(
    cfg: &RunConfig,
    packing: &Packing,
    (stats, end): (&RunStats, &End),
    view: &EngineView<'_, L>,
    observers: &mut [Box<dyn Observer>],
    t0: Instant,
) -> Result<RunSummary, RunError> {
    let mut summary = summary_of(cfg, stats, end);
    summary.config_digest = Some(run_digest(cfg, packing));
    finish_observers(observers, view, &mut summary)?;
    summary.seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}

/// The drive's rate control: the config's limits, else the law's defaults.
fn rate_control(cfg: &RunConfig) -> RateControl {
    let defaults = cfg.model.law.engine_defaults();
    RateControl::new(
        &cfg.control,
        cfg.control.kinetic_limit.unwrap_or(defaults.kinetic_limit),
        cfg.control
            .dissipation_limit
            .unwrap_or(defaults.dissipation_limit),
        cfg.loading.steps_per_unit_strain,
    )
}

/// The largest error of the stress-controlled components against their
/// targets at `t` (the lateral stress error).
fn lateral_error(ctrl: &MixedControl, stress: &nalgebra::Vector6<f64>, t: f64) -> f64 {
    (0..6)
        .filter(|&k| !ctrl.target(k, t).1)
        .map(|k| (stress[k] - ctrl.target(k, t).0).abs())
        .fold(0.0, f64::max)
}

/// Every step to the observers that want every step (the row made only
/// if one does).
fn step_observers(observers: &mut [Box<dyn Observer>], row: &dyn Fn() -> SeriesRow) {
    if observers.iter().any(|o| o.every_step()) {
        let row = row();
        for o in observers.iter_mut().filter(|o| o.every_step()) {
            o.step(&row);
        }
    }
}

/// A new peak to every observer.
fn peak_observers<L: BondLaw>(
    observers: &mut [Box<dyn Observer>],
    view: &EngineView<'_, L>,
) -> Result<(), RunError> {
    for o in observers.iter_mut() {
        o.peak(view)?;
    }
    Ok(())
}

/// A recorded row: to every observer, and to the run's drive curve.
fn record_row(
    observers: &mut [Box<dyn Observer>],
    row: &SeriesRow,
    stats: &mut RunStats,
) -> Result<(), RunError> {
    for o in observers.iter_mut() {
        o.row(row)?;
    }
    stats.curve.push((row.drive_strain, row.drive_stress));
    Ok(())
}

/// Why a run stops after this step, if it does: the drive's pseudo-time `t`
/// at the final strain (to half a nominal step), the stress `softened`
/// below `stop_fraction` of the peak on the response's branch (with a stop
/// fraction set), or the step limit.
fn stop_reason(l: &LoadingConfig, t: f64, softened: bool, step: u64) -> Option<StopReason> {
    let dt_nominal = 1.0 / l.steps_per_unit_strain;
    if t >= l.final_strain - 0.5 * dt_nominal {
        Some(StopReason::FinalStrain)
    } else if l.stop_fraction > 0.0 && softened {
        Some(StopReason::PostPeak)
    } else if step >= l.max_steps as u64 {
        Some(StopReason::MaxSteps)
    } else {
        None
    }
}

/// Each observer's last files and notes, in the summary.
fn finish_observers(
    observers: &mut [Box<dyn Observer>],
    view: &EngineView<'_, impl BondLaw>,
    summary: &mut RunSummary,
) -> Result<(), RunError> {
    for o in observers.iter_mut() {
        let files = o.finish(view, summary)?;
        summary.files.extend(files);
        o.annotate(summary);
    }
    Ok(())
}

/// Particles of the engine without a bond.
fn unbonded_particles<L: BondLaw>(engine: &Engine<L>) -> usize {
    let mut bonded = vec![false; engine.particle_count()];
    for b in engine.bonds() {
        bonded[b.i as usize] = true;
        bonded[b.j as usize] = true;
    }
    bonded.iter().filter(|b| !**b).count()
}

/// How a run ended.
struct End {
    rep: StepReport,
    stop: StopReason,
    volume: f64,
    particles: usize,
    bonds: usize,
    unbonded: usize,
}

/// The summary of a finished run (files and wall time still empty), with
/// its verdict and warnings.
fn summary_of(cfg: &RunConfig, stats: &RunStats, end: &End) -> RunSummary {
    let (e, l) = (&end.rep.energies, &cfg.loading);
    let (quasi_static, needed) = stats.verdict(l.steps_per_unit_strain);
    let mut warnings = Vec::new();
    if let Some(n) = needed {
        warnings.push(format!(
            "not quasi-static before the peak (kinetic/external work up to {:.2e}, lateral \
             stress error up to {:.2e} of the peak; limits {KINETIC_RATIO_LIMIT} and \
             {LATERAL_LIMIT}): the results are not those of the material; raise \
             loading.steps_per_unit_strain from {:e} to about {n:e}",
            stats.kinetic_ratio(),
            stats.relative(stats.lateral_before),
            l.steps_per_unit_strain
        ));
    }
    let truncated = end.stop == StopReason::MaxSteps && !stats.past_peak;
    if truncated {
        let reached = stats.strain_max.0.abs().max(f64::MIN_POSITIVE);
        let needed = end.rep.step as f64 * l.final_strain / reached;
        warnings.push(format!(
            "stopped at loading.max_steps = {} at a driving strain of {:.3e} (final_strain {:e}) \
             before the peak: `peak` is only the last step's stress, not a strength; raise \
             loading.max_steps to about {:.0}",
            l.max_steps,
            stats.strain_max.0,
            l.final_strain,
            needed.min(1e15).ceil()
        ));
    }
    if end.unbonded > 0 {
        warnings.push(format!(
            "{} of {} particles have no bond at interaction_ratio = {}: they take no part in \
             the response; raise the interaction ratio or check the packing",
            end.unbonded, end.particles, cfg.model.interaction_ratio
        ));
    }
    for w in &warnings {
        tracing::warn!("{w}");
    }
    RunSummary {
        preset: l.preset,
        orientation: l.orientation,
        rotation_axis: l.rotation_axis,
        particles: end.particles,
        bonds: end.bonds,
        peak_stress: stats.peak,
        peak_strain: stats.peak_strain,
        strain_at_50_post_peak: stats.at50,
        strain_at_20_post_peak: stats.at20,
        dissipated_energy_density: (e.damage + e.plastic) / end.volume,
        damping_energy_density: e.damping / end.volume,
        external_work_density: e.external_work / end.volume,
        energy_balance_error: e.balance_error(),
        max_lateral_before_peak: stats.relative(stats.lateral_before),
        max_lateral_after_peak: stats.relative(stats.lateral_after),
        initial_modulus: stats.initial_modulus(),
        steps: end.rep.step,
        dt: end.rep.dt,
        stop: end.stop,
        seconds: 0.0,
        broken_bonds: end.rep.counts.broken,
        kinetic_ratio_before_peak: stats.kinetic_ratio(),
        peak_kinetic_ratio: stats.kinetic_stored,
        damping_share_after_peak: stats.damping_share(e),
        quasi_static,
        quasi_static_limits: QuasiStaticLimits::default(),
        snap_back: stats.snap_back,
        needed_steps_per_unit_strain: needed,
        unbonded_particles: end.unbonded,
        warnings,
        at: Vec::new(),
        files: Vec::new(),
        truncated,
        config_digest: None,
    }
}
