//! The experiment: one bonded periodic cell loaded along a path.
//!
//! - [`overrides`] — configs from stdin and `--set key=value`;
//! - [`config`] — the run configuration schema and its checks;
//! - [`path`] — the load path of a config and its driving component;
//! - [`simulate`] — the run itself (packing → bonds → engine → control loop);
//! - [`observe`] — what a run writes (series, VTK, plot), as observers;
//! - [`summary`] — `summary.json`.

pub mod config;
pub mod observe;
pub mod overrides;
pub mod path;
pub mod simulate;
pub mod summary;

pub use config::{
    ComponentKind, ConfigError, CustomComponent, CustomPath, EngineConfig, LoadingConfig,
    OutputConfig, OutputLevel, PackingConfig, Preset, RunConfig, CONFIG_VERSION,
};
pub use observe::{AtSampler, CellView, Observer, Recorder, Snapshot};
pub use overrides::Override;
pub use path::{drive_of, path_of};
pub use simulate::{
    load_packing, open_run_folder, run_in_memory, run_observed, run_simulation, BondedCell,
    RunProgress,
};
pub use summary::{
    digest_with, packing_digest, read_summary, run_digest, AtPoint, QuasiStaticLimits, RunSummary,
    SnapBack, StopReason, SUMMARY_FILE,
};
