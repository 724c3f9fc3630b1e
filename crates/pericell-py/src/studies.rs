//! The studies (`pericell study …`) and the calibration (`pericell
//! calibrate`): each writes its folder as the CLI does and returns its
//! report (the content of `<study>.json`, `calibration.json`) as a dict.

use crate::errors::Failure;
use crate::packing::packing_of;
use crate::pool::on_threads;
use crate::source::{overrides_of, study_config, Source};
use crate::values::{floats, py_of, py_of_json_file};
use pericell_studies::calibrate::{run_calibration, CalibrateOptions};
use pericell_studies::params::{INTERACTION_RATIO, RADIUS};
use pericell_studies::studies::{
    elastic::{ElasticStudy, ElasticStudyOptions},
    envelope::{
        envelope_path_angles, set_name, EnvelopeData, EnvelopeOptions, EnvelopeStudy, ParameterSet,
    },
    orientation::{OrientationOptions, OrientationStudy},
    packing::{PackingStudy, PackingStudyOptions, PACKING_PARTICLES},
    rate::RateStudy,
    run_study,
    size::{SizeOptions, SizeStudy, SIZE_PARTICLES},
    Study,
};
use pericell_studies::sweep::{ExecutorConfig, Local, SweepOptions};
use pericell_studies::RunError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use std::path::{Path, PathBuf};

/// Runs `study` into `out` without the GIL and returns its report.
fn run<'py, S>(
    py: Python<'py>,
    study: Result<S, RunError>,
    executor: Option<&ExecutorConfig>,
    out: &Path,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>>
where
    S: Study + Sync,
{
    let study = study.map_err(|e| Failure::of(&e).to_py(py))?;
    let sweep = SweepOptions::with_local(executor, Local::default())
        .map_err(|e| Failure::of(&e).to_py(py))?;
    let json = py.detach(|| {
        on_threads(threads, || {
            run_study(&study, out, &sweep, &mut |_| {}).map(|done| done.files.last().cloned())
        })
    })?;
    let json = json.map_err(|e| Failure::of(&e).to_py(py))?;
    let json = json.unwrap_or_else(|| out.join(format!("{}.json", study.name())));
    py_of_json_file(py, &json)
}

/// An optional sequence of floats (None: `default`).
fn floats_or(obj: Option<&Bound<'_, PyAny>>, what: &str, default: Vec<f64>) -> PyResult<Vec<f64>> {
    match obj.filter(|o| !o.is_none()) {
        Some(o) => floats(o, what),
        None => Ok(default),
    }
}

/// The orientation study (`pericell study orientation`): the path of
/// `config` with the cell rotated by each angle; the most brittle is chosen.
/// With `seeds`, every angle runs on each seed's packing and the choice is
/// tested against their scatter.
#[pyfunction]
#[pyo3(
    signature = (config, out, angles=None, *, axis=(0.0, 0.0, 1.0), drop=None, seeds=None, overrides=None, threads=None),
    text_signature = "(config, out, angles=None, *, axis=(0.0, 0.0, 1.0), drop=None, seeds=None, overrides=None, threads=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn study_orientation<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    out: PathBuf,
    angles: Option<&Bound<'py, PyAny>>,
    axis: (f64, f64, f64),
    drop: Option<f64>,
    seeds: Option<Vec<u64>>,
    overrides: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let (base, executor) = study_config(config, overrides).map_err(|e| e.to_py(py))?;
    let defaults = OrientationOptions::default();
    let options = OrientationOptions {
        angles: floats_or(angles, "angles", defaults.angles.clone())?,
        axis: [axis.0, axis.1, axis.2],
        drop,
        seeds: seeds.unwrap_or_default(),
        ..defaults
    };
    run(
        py,
        OrientationStudy::new(base, options),
        Some(&executor),
        &out,
        threads,
    )
}

/// The size study (`pericell study size`): the path of `config` (which
/// must generate its packing) on cells of several sizes.
#[pyfunction]
#[pyo3(
    signature = (config, out, particles=SIZE_PARTICLES.to_vec(), *, radii=None, stop_fraction=None, overrides=None, threads=None),
    text_signature = "(config, out, particles=(500, 1000, 2000, 4000), *, radii=None, stop_fraction=None, overrides=None, threads=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn study_size<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    out: PathBuf,
    particles: Vec<usize>,
    radii: Option<&Bound<'py, PyAny>>,
    stop_fraction: Option<f64>,
    overrides: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let (base, executor) = study_config(config, overrides).map_err(|e| e.to_py(py))?;
    let radii = match radii.filter(|r| !r.is_none()) {
        Some(r) => Some(floats(r, "radii")?),
        None => None,
    };
    let options = SizeOptions {
        particles,
        radii,
        stop_fraction,
    };
    run(
        py,
        SizeStudy::new(base, options),
        Some(&executor),
        &out,
        threads,
    )
}

/// The parameter sets of the envelope study: one per config, named by
/// `names`, the file stem, or `set-<k>`, made unique; and the `[executor]`
/// of the first config.
fn parameter_sets(
    configs: &Bound<'_, PyAny>,
    names: Option<Vec<String>>,
    overrides: Option<&Bound<'_, PyAny>>,
) -> Result<(Vec<ParameterSet>, Option<ExecutorConfig>), Failure> {
    let list: Vec<Bound<'_, PyAny>> =
        if configs.is_instance_of::<PyList>() || configs.is_instance_of::<PyTuple>() {
            configs
                .try_iter()
                .and_then(|it| it.collect::<PyResult<Vec<_>>>())
                .map_err(|_| Failure::config("configs: could not iterate", None))?
        } else {
            vec![configs.clone()]
        };
    if let Some(n) = names.as_ref().filter(|n| n.len() != list.len()) {
        return Err(Failure::config(
            format!("{} names for {} configs", n.len(), list.len()),
            None,
        ));
    }
    let overrides = overrides_of(overrides)?;
    let mut sets: Vec<ParameterSet> = Vec::new();
    let mut executor = None;
    for (k, c) in list.iter().enumerate() {
        let source = Source::of(c)?;
        if k == 0 {
            executor = Some(source.executor(&overrides).map_err(|e| Failure::of(&e))?);
        }
        let config = source.run_config(&overrides).map_err(|e| Failure::of(&e))?;
        let base = match (&names, source.file()) {
            (Some(n), _) => n[k].clone(),
            (None, Some(f)) => set_name(f),
            (None, None) => format!("set-{}", k + 1),
        };
        let mut name = base.clone();
        let mut i = 2;
        while sets.iter().any(|s| s.name == name) {
            name = format!("{base}-{i}");
            i += 1;
        }
        sets.push(ParameterSet { name, config });
    }
    Ok((sets, executor))
}

/// The plane-stress failure envelope (`pericell study envelope`): `paths`
/// equally spaced proportional biaxial paths and `tc_paths` more per
/// tension–compression quadrant (placed for f_t/f_c = `strength_ratio`), per
/// parameter set (one config or a list); `data`, a CSV of measured failure
/// points, drawn over the envelopes with a path through each.
#[pyfunction]
#[pyo3(signature = (configs, out, paths=16, *, tc_paths=3, strength_ratio=0.1, names=None, stop_fraction=0.9, min_final_strain=1e-2, data=None, overrides=None, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn study_envelope<'py>(
    py: Python<'py>,
    configs: &Bound<'py, PyAny>,
    out: PathBuf,
    paths: usize,
    tc_paths: usize,
    strength_ratio: f64,
    names: Option<Vec<String>>,
    stop_fraction: f64,
    min_final_strain: f64,
    data: Option<PathBuf>,
    overrides: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let (sets, executor) = parameter_sets(configs, names, overrides).map_err(|e| e.to_py(py))?;
    let study = envelope_path_angles(paths, tc_paths, strength_ratio).and_then(|angles| {
        let mut options = EnvelopeOptions {
            angles,
            stop_fraction,
            min_final_strain,
            data: None,
        };
        if let Some(f) = &data {
            options = options.with_data(EnvelopeData::read(f)?);
        }
        EnvelopeStudy::new(sets, options)
    });
    run(py, study, executor.as_ref(), &out, threads)
}

/// The loading-rate study (`pericell study rate`): the path of `config` at
/// each rate (steps per unit driving strain).
#[pyfunction]
#[pyo3(signature = (config, out, rates, *, overrides=None, threads=None))]
pub fn study_rate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    out: PathBuf,
    rates: &Bound<'py, PyAny>,
    overrides: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let (base, executor) = study_config(config, overrides).map_err(|e| e.to_py(py))?;
    let rates = floats(rates, "rates")?;
    run(
        py,
        RateStudy::new(base, rates),
        Some(&executor),
        &out,
        threads,
    )
}

/// The elastic study (`pericell study elastic`): E/E_b and ν against
/// G_b/E_b by the static solver, the affine bound, the closed form and DEM,
/// and the isotropy check.
#[pyfunction]
#[pyo3(
    signature = (packing, out, *, interaction_ratios=None, shear_ratios=None, dynamic=None, rotations=None, axis=(1.0, 1.0, 1.0), threads=None),
    text_signature = "(packing, out, *, interaction_ratios=None, shear_ratios=None, dynamic=None, rotations=None, axis=(1.0, 1.0, 1.0), threads=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn study_elastic<'py>(
    py: Python<'py>,
    packing: &Bound<'py, PyAny>,
    out: PathBuf,
    interaction_ratios: Option<&Bound<'py, PyAny>>,
    shear_ratios: Option<&Bound<'py, PyAny>>,
    dynamic: Option<&Bound<'py, PyAny>>,
    rotations: Option<&Bound<'py, PyAny>>,
    axis: (f64, f64, f64),
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let packing = packing_of(py, packing)?;
    let d = ElasticStudyOptions::default();
    let options = ElasticStudyOptions {
        interaction_ratios: floats_or(
            interaction_ratios,
            "interaction_ratios",
            d.interaction_ratios.clone(),
        )?,
        shear_ratios: floats_or(shear_ratios, "shear_ratios", d.shear_ratios.clone())?,
        dynamic_shear_ratios: floats_or(dynamic, "dynamic", d.dynamic_shear_ratios.clone())?,
        rotations: floats_or(rotations, "rotations", d.rotations.clone())?,
        axis: [axis.0, axis.1, axis.2],
        ..d
    };
    run(py, ElasticStudy::new(packing, options), None, &out, threads)
}

/// The packing study (`pericell study packing`): packings for every N and
/// seed, their packing fractions and bond statistics.
#[pyfunction]
#[pyo3(
    signature = (out, particles=PACKING_PARTICLES.to_vec(), *, seeds=3, radius=RADIUS.default, polydispersity=0.0, interaction_ratio=INTERACTION_RATIO.default, threads=None),
    text_signature = "(out, particles=(250, 500, 1000, 2000, 4000), *, seeds=3, radius=0.001, polydispersity=0.0, interaction_ratio=1.5, threads=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn study_packing<'py>(
    py: Python<'py>,
    out: PathBuf,
    particles: Vec<usize>,
    seeds: u64,
    radius: f64,
    polydispersity: f64,
    interaction_ratio: f64,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let options = PackingStudyOptions {
        particles,
        seeds,
        radius,
        polydispersity,
        interaction_ratio,
    };
    run(py, PackingStudy::new(options), None, &out, threads)
}

/// Calibrates the six bond parameters to macroscopic targets (`pericell
/// calibrate`); returns the content of `calibration.json`.
#[pyfunction]
#[pyo3(signature = (targets, out, overrides=None, *, resume=false, threads=None))]
pub fn calibrate<'py>(
    py: Python<'py>,
    targets: &Bound<'py, PyAny>,
    out: PathBuf,
    overrides: Option<&Bound<'py, PyAny>>,
    resume: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let source = Source::of(targets).map_err(|e| e.to_py(py))?;
    let overrides = overrides_of(overrides).map_err(|e| e.to_py(py))?;
    let targets = source
        .targets(&overrides)
        .map_err(|e| Failure::of(&e).to_py(py))?;
    let options = CalibrateOptions {
        resume,
        interrupt_after: None,
    };
    let done = py.detach(|| {
        on_threads(threads, || {
            run_calibration(&targets, &out, &options, &mut |_| {}).map(|o| o.summary)
        })
    })?;
    let summary = done.map_err(|e| Failure::of(&e).to_py(py))?;
    py_of(py, &summary)
}
