//! Simulation runs from TOML configs and the calibration studies built on
//! them.
//!
//! - [`config`]: the documented run configuration (`version`, `[packing]`,
//!   `[model]`, `[loading]`, `[engine]`, `[output]`), with defaults, units
//!   and errors that name the key;
//! - [`bench`]: engine throughput and memory figures;
//! - [`run`]: one simulation from a config, outputs written as they come.

pub mod bench;
pub mod config;
pub mod run;
