//! The Python module `pericell`: packings, runs, batches of runs, the
//! studies and the calibration of the pericell crates, with numpy arrays
//! and Python exceptions. The binding only converts types and releases the
//! GIL around the work; everything else is in the Rust crates.
//!
//! - [`errors`] — `pericell.Error` and its subclasses, from pericell's errors;
//! - [`values`] — Python ↔ TOML/JSON values and numpy arrays;
//! - [`source`] — configs from dicts, paths or TOML text, and overrides;
//! - [`packing`] — `Packing`, `pack`, `inspect`, `elastic`, `elastic_inverse`;
//! - [`pool`] — thread pools: one call on `threads` threads, runs side by side;
//! - [`run`] — `run` and the `Run` result;
//! - [`batch`] — `run_batch` and `Cell` (a packing bonded once);
//! - [`studies`] — `study_*` and `calibrate`.

pub mod batch;
pub mod errors;
pub mod packing;
pub mod pool;
pub mod run;
pub mod source;
pub mod studies;
pub mod values;

use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// Calibration of bonded particle (DEM) models of quasi-brittle materials
/// with periodic cells.
#[pymodule]
#[pyo3(name = "_pericell")]
fn pericell_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "SERIES_COLUMNS",
        PyTuple::new(m.py(), pericell_io::SERIES_COLUMNS)?,
    )?;
    errors::register(m)?;
    m.add_class::<packing::PyPacking>()?;
    m.add_class::<run::PyRun>()?;
    m.add_class::<batch::PyCell>()?;
    m.add_function(wrap_pyfunction!(packing::pack, m)?)?;
    m.add_function(wrap_pyfunction!(packing::inspect, m)?)?;
    m.add_function(wrap_pyfunction!(packing::elastic, m)?)?;
    m.add_function(wrap_pyfunction!(packing::elastic_inverse, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(batch::run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study_orientation, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study_size, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study_envelope, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study_rate, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study_elastic, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study_packing, m)?)?;
    m.add_function(wrap_pyfunction!(studies::calibrate, m)?)?;
    Ok(())
}
