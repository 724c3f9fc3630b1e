//! Many runs at once: `pericell.run_batch` and the `Cell` class (a packing
//! bonded once). Runs go side by side on `threads` threads with the GIL
//! released ([`map_runs`]); the engine makes each result bitwise
//! independent of the thread count, so the list depends on the inputs
//! only.

use crate::errors::Failure;
use crate::packing::{packing_of, PyPacking};
use crate::pool::{map_runs, on_threads, threads_or_all};
use crate::run::{at_of, Outcome, PyRun};
use crate::source::{overrides_of, run_config, Source};
use pericell_studies::experiment::{BondedCell, Override, RunConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

/// A run's config, or why it has none.
type Prepared = Result<RunConfig, Failure>;

/// `obj` as a list of items when it is a list or tuple, else `None`.
fn items<'py>(obj: &Bound<'py, PyAny>) -> Option<Vec<Bound<'py, PyAny>>> {
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        obj.try_iter().ok()?.collect::<PyResult<Vec<_>>>().ok()
    } else {
        None
    }
}

/// The configs of a batch: one config per item of `configs` (or the one
/// config), each with its item of `overrides` (a list of dicts, one run
/// each, or one dict for all).
fn prepare(
    configs: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    at: Option<&[f64]>,
) -> PyResult<Vec<Prepared>> {
    let configs = items(configs).unwrap_or_else(|| vec![configs.clone()]);
    let overrides: Vec<Option<Bound<'_, PyAny>>> = match overrides.filter(|o| !o.is_none()) {
        None => vec![None],
        Some(o) => items(o).map_or_else(
            || vec![Some(o.clone())],
            |v| v.into_iter().map(Some).collect(),
        ),
    };
    let n = match (configs.len(), overrides.len()) {
        (c, o) if c == o || o == 1 => c,
        (1, o) => o,
        (c, o) => {
            return Err(PyValueError::new_err(format!(
                "{c} configs and {o} overrides: give one config, one overrides dict, or as many \
                 of each"
            )))
        }
    };
    let pick = |v: usize, i: usize| if v == 1 { 0 } else { i };
    Ok((0..n)
        .map(|i| {
            let mut cfg = run_config(
                &configs[pick(configs.len(), i)],
                overrides[pick(overrides.len(), i)].as_ref(),
            )?;
            if let Some(at) = at {
                cfg.output.at = at.to_vec();
            }
            Ok(cfg)
        })
        .collect())
}

/// The distinct packings (config and interaction ratio) of `cfgs`, and
/// the index of each config's.
fn groups(cfgs: &[Prepared]) -> (Vec<&RunConfig>, Vec<Option<usize>>) {
    let mut firsts: Vec<&RunConfig> = Vec::new();
    let index = cfgs
        .iter()
        .map(|c| {
            let c = c.as_ref().ok()?;
            let same = |f: &&RunConfig| {
                f.packing == c.packing && f.model.interaction_ratio == c.model.interaction_ratio
            };
            Some(firsts.iter().position(same).unwrap_or_else(|| {
                firsts.push(c);
                firsts.len() - 1
            }))
        })
        .collect();
    (firsts, index)
}

/// Runs every prepared config on `threads` threads, each distinct packing
/// bonded once.
fn run_all(threads: usize, cfgs: &[Prepared]) -> Result<Vec<Outcome>, String> {
    let (firsts, index) = groups(cfgs);
    let cells = map_runs(threads, &firsts, |c| {
        BondedCell::of(c).map_err(|e| Failure::of(&e))
    })?;
    let jobs: Vec<(&Prepared, Option<usize>)> = cfgs.iter().zip(index).collect();
    map_runs(threads, &jobs, |(cfg, g)| {
        let cfg = cfg.as_ref().map_err(Clone::clone)?;
        let cell = cells[g.unwrap_or_default()]
            .as_ref()
            .map_err(Clone::clone)?;
        cell.run_in_memory(cfg).map_err(|e| Failure::of(&e))
    })
}

/// `outcomes` as runs; with `strict`, the first failure (in input order)
/// is raised instead.
fn finish(
    py: Python<'_>,
    outcomes: Vec<Outcome>,
    at: &[f64],
    strict: bool,
) -> PyResult<Vec<PyRun>> {
    if strict {
        if let Some((i, Err(e))) = outcomes.iter().enumerate().find(|(_, o)| o.is_err()) {
            let mut e = e.clone();
            e.index = Some(i);
            return Err(e.to_py(py));
        }
    }
    Ok(outcomes.into_iter().map(|o| PyRun::new(o, at)).collect())
}

/// Raises the first refused config (with `strict`), before anything runs.
fn check_prepared(py: Python<'_>, cfgs: &[Prepared], strict: bool) -> PyResult<()> {
    if !strict {
        return Ok(());
    }
    match cfgs
        .iter()
        .enumerate()
        .find_map(|(i, c)| c.as_ref().err().map(|e| (i, e)))
    {
        Some((i, e)) => {
            let mut e = e.clone();
            e.index = Some(i);
            Err(e.to_py(py))
        }
        None => Ok(()),
    }
}

/// Runs many configs in parallel, in memory (`pericell batch`): one run per
/// config of `configs`, or one per dict of `overrides` on the one config,
/// or pairwise. Runs go on a pool of `threads` threads (default all cores)
/// with the GIL released, sharing a bonded packing where they agree on it;
/// results come in input order and are bitwise the same for any `threads`.
/// With `strict` the first failure (in input order) is raised with its
/// `index`; with `strict=False` a failed run is a `Run` whose `error` is
/// set and whose values are NaN.
#[pyfunction]
#[pyo3(signature = (configs, overrides=None, *, threads=None, at=None, strict=true))]
pub fn run_batch(
    py: Python<'_>,
    configs: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    at: Option<&Bound<'_, PyAny>>,
    strict: bool,
) -> PyResult<Vec<PyRun>> {
    let at = at_of(at)?;
    let cfgs = prepare(configs, overrides, at.as_deref())?;
    check_prepared(py, &cfgs, strict)?;
    let threads = threads_or_all(threads)?;
    let outcomes = py
        .detach(|| run_all(threads, &cfgs))
        .map_err(PyValueError::new_err)?;
    finish(py, outcomes, at.as_deref().unwrap_or_default(), strict)
}

/// A packing bonded once, to be loaded many times (`BondedCell`).
#[pyclass(frozen, module = "pericell", name = "Cell")]
pub struct PyCell {
    cell: BondedCell,
}

impl PyCell {
    /// `config` (the cell's defaults when None) with `overrides`, for
    /// this cell.
    fn config(
        &self,
        config: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyAny>>,
    ) -> Prepared {
        match config.filter(|c| !c.is_none()) {
            Some(c) => run_config(c, overrides),
            None => {
                let mut all = vec![Override {
                    key: "model.interaction_ratio".into(),
                    value: toml::Value::Float(self.cell.interaction_ratio()),
                }];
                all.extend(overrides_of(overrides)?);
                let text = Source::Text {
                    text: "version = 1\n[packing]\n".into(),
                    label: "<default>".into(),
                };
                text.run_config(&all).map_err(|e| Failure::of(&e))
            }
        }
    }

    /// Runs `cfgs` on this cell on `threads` threads.
    fn run_all(&self, threads: usize, cfgs: &[Prepared]) -> Result<Vec<Outcome>, String> {
        map_runs(threads, cfgs, |c| {
            let c = c.as_ref().map_err(Clone::clone)?;
            self.cell.run_in_memory(c).map_err(|e| Failure::of(&e))
        })
    }
}

#[pymethods]
impl PyCell {
    /// Bonds `packing` (a `Packing` or a path) at `interaction_ratio`.
    #[new]
    fn new(py: Python<'_>, packing: &Bound<'_, PyAny>, interaction_ratio: f64) -> PyResult<Self> {
        let packing = packing_of(py, packing)?;
        let cell = py
            .detach(|| BondedCell::new(packing, interaction_ratio))
            .map_err(|e| Failure::of(&e).to_py(py))?;
        Ok(Self { cell })
    }

    /// Runs `config` (its `[packing]` ignored, its interaction ratio the
    /// cell's; None: the defaults) with `overrides` on this cell.
    #[pyo3(signature = (config=None, overrides=None, *, at=None, threads=None))]
    fn run(
        &self,
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyAny>>,
        at: Option<&Bound<'_, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<PyRun> {
        let mut cfg = self.config(config, overrides).map_err(|e| e.to_py(py))?;
        if let Some(at) = at_of(at)? {
            cfg.output.at = at;
        }
        let done = py.detach(|| on_threads(threads, || self.cell.run_in_memory(&cfg)))?;
        let done = done.map_err(|e| Failure::of(&e).to_py(py))?;
        Ok(PyRun::new(Ok(done), &cfg.output.at))
    }

    /// One run per dict of `overrides_list` on `config` (None: the
    /// defaults), in parallel on this cell.
    #[pyo3(signature = (overrides_list, threads=None, at=None, strict=true, *, config=None))]
    fn run_batch(
        &self,
        py: Python<'_>,
        overrides_list: &Bound<'_, PyAny>,
        threads: Option<usize>,
        at: Option<&Bound<'_, PyAny>>,
        strict: bool,
        config: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<PyRun>> {
        let at = at_of(at)?;
        let list = items(overrides_list)
            .ok_or_else(|| PyValueError::new_err("overrides_list: give a list of dicts"))?;
        let cfgs: Vec<Prepared> = list
            .iter()
            .map(|o| {
                let mut cfg = self.config(config, Some(o))?;
                if let Some(at) = &at {
                    cfg.output.at = at.clone();
                }
                Ok(cfg)
            })
            .collect();
        check_prepared(py, &cfgs, strict)?;
        let threads = threads_or_all(threads)?;
        let outcomes = py
            .detach(|| self.run_all(threads, &cfgs))
            .map_err(PyValueError::new_err)?;
        finish(py, outcomes, at.as_deref().unwrap_or_default(), strict)
    }

    /// The bonded packing.
    #[getter]
    fn packing(&self) -> PyPacking {
        PyPacking {
            inner: self.cell.packing().clone(),
        }
    }

    /// Bonds of the network.
    #[getter]
    fn bonds(&self) -> usize {
        self.cell.bonds()
    }

    /// The interaction ratio it was bonded at.
    #[getter]
    fn interaction_ratio(&self) -> f64 {
        self.cell.interaction_ratio()
    }

    fn __repr__(&self) -> String {
        format!(
            "Cell({} particles, {} bonds at I_r = {})",
            self.cell.packing().len(),
            self.cell.bonds(),
            self.cell.interaction_ratio()
        )
    }
}
