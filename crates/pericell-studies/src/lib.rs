//! Simulation runs from TOML configs and the calibration studies built on
//! them.
//!
//! - [`config`]: the documented run configuration (`version`, `[packing]`,
//!   `[model]`, `[loading]`, `[engine]`, `[output]`), with defaults, units
//!   and errors that name the key;
//! - [`bench`]: engine throughput and memory figures;
//! - [`run`]: one simulation from a config, outputs written as they come;
//! - [`sweep`]: independent runs in parallel into one folder, resumable,
//!   sharing a generated packing;
//! - [`orientation`]: the cell-orientation study (paper §4.2, Fig. 5, 8c)
//!   and the choice of the most brittle orientation;
//! - [`elastic_study`]: Figs. 6–7 and the isotropy of the elastic tensor;
//! - [`packing_study`]: Fig. 1a (φ against N over seeds) and Fig. 1b;
//! - [`size`]: the cell and particle size study (paper Fig. 9a);
//! - [`envelope`]: the plane-stress failure envelope (paper §5, Fig. 10);
//! - [`calibrate`]: inverse calibration from macroscopic targets to the six
//!   bond parameters (`pericell calibrate`);
//! - [`reproduce`]: all of the above with the paper's setups, into one
//!   HTML report.

pub mod bench;
pub mod calibrate;
pub mod config;
pub mod elastic_study;
pub mod envelope;
pub mod orientation;
pub mod packing_study;
pub mod reproduce;
pub mod run;
pub mod size;
pub mod stats;
pub mod sweep;
