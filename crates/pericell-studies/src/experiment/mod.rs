//! The experiment: one bonded periodic cell loaded along a path.
//!
//! - [`config`] — the run configuration schema and its checks;
//! - [`path`] — the load path of a config and its driving component;
//! - [`simulate`] — the run itself (packing → bonds → engine → control loop);
//! - [`observe`] — what a run writes (series, VTK, plot), as observers;
//! - [`summary`] — `summary.json`.

pub mod config;
pub mod observe;
pub mod path;
pub mod simulate;
pub mod summary;

pub use config::{
    ComponentKind, ConfigError, CustomComponent, CustomPath, EngineConfig, LoadingConfig,
    OutputConfig, PackingConfig, Preset, RunConfig, CONFIG_VERSION,
};
pub use observe::{CellView, Observer, Recorder, Snapshot};
pub use path::{drive_of, path_of};
pub use simulate::{load_packing, run_observed, run_simulation, RunProgress};
pub use summary::{read_summary, RunSummary, StopReason};
