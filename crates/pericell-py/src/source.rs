//! Where a config (or a targets file) comes from — a dict nested like the
//! TOML, a path, or TOML text — and `overrides`, a dict of dotted keys to
//! values applied as `--set` is.

use crate::errors::Failure;
use crate::values::{toml_table, toml_value};
use pericell_studies::calibrate::TargetsFile;
use pericell_studies::experiment::{ConfigError, Override, RunConfig};
use pericell_studies::sweep::ExecutorConfig;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};

/// A config as given from Python.
#[derive(Debug, Clone)]
pub enum Source {
    /// TOML text (from a dict or a string) and the label of its errors;
    /// relative paths in it refer to the working folder.
    Text {
        /// The TOML.
        text: String,
        /// `<dict>` or `<string>`.
        label: PathBuf,
    },
    /// A file; relative paths in it refer to its folder.
    File(PathBuf),
}

impl Source {
    /// `obj` as a source: a dict is converted to TOML, a `str` holding a
    /// newline is TOML text, any other `str` or `os.PathLike` a path.
    pub fn of(obj: &Bound<'_, PyAny>) -> Result<Self, Failure> {
        if let Ok(d) = obj.cast::<PyDict>() {
            let table = toml_table(d, "")?;
            let text = toml::to_string(&table)
                .map_err(|e| Failure::config(format!("the config dict: {e}"), None))?;
            return Ok(Self::Text {
                text,
                label: "<dict>".into(),
            });
        }
        if let Ok(s) = obj.cast::<PyString>() {
            let s = s.to_string();
            if s.contains('\n') {
                return Ok(Self::Text {
                    text: s,
                    label: "<string>".into(),
                });
            }
            return Ok(Self::File(s.into()));
        }
        obj.extract::<PathBuf>().map(Self::File).map_err(|_| {
            Failure::config(
                "give a config as a dict, a path (str or os.PathLike) or TOML text",
                None,
            )
        })
    }

    /// The run config, `overrides` applied before the checks; a relative
    /// packing file becomes absolute (against the working folder for text,
    /// the file's folder for a file).
    pub fn run_config(&self, overrides: &[Override]) -> Result<RunConfig, ConfigError> {
        match self {
            Self::File(path) => RunConfig::load_with(path, overrides),
            Self::Text { text, label } => {
                let mut cfg = RunConfig::parse_with(text, label, overrides)?;
                cfg.packing.file = cfg.packing.file.map(absolute);
                Ok(cfg)
            }
        }
    }

    /// Its `[executor]` (where a study's members run), the `executor.*`
    /// keys of `overrides` applied.
    pub fn executor(&self, overrides: &[Override]) -> Result<ExecutorConfig, ConfigError> {
        match self {
            Self::File(path) => ExecutorConfig::load_with(path, overrides),
            Self::Text { text, label } => ExecutorConfig::parse_with(text, label, overrides),
        }
    }

    /// Calibration targets, `overrides` applied before the checks.
    pub fn targets(&self, overrides: &[Override]) -> Result<TargetsFile, ConfigError> {
        match self {
            Self::File(path) => TargetsFile::load_with(path, overrides),
            Self::Text { text, label } => TargetsFile::parse_with(text, label, overrides),
        }
    }

    /// A name for the config: the file stem, if it is a file.
    pub fn file(&self) -> Option<&Path> {
        match self {
            Self::File(p) => Some(p),
            Self::Text { .. } => None,
        }
    }
}

/// `path` made absolute against the working folder.
fn absolute(path: PathBuf) -> PathBuf {
    if path.is_absolute() {
        return path;
    }
    std::path::absolute(&path).unwrap_or(path)
}

/// `overrides` (a dict of dotted keys to Python values, or None) as
/// `--set` overrides: each value is written in TOML syntax and parsed as
/// `key=value` would be on the command line.
pub fn overrides_of(obj: Option<&Bound<'_, PyAny>>) -> Result<Vec<Override>, Failure> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let d = obj
        .cast::<PyDict>()
        .map_err(|_| Failure::config("overrides: give a dict of dotted keys to values", None))?;
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| Failure::config("overrides: keys must be strings", None))?;
        let value = toml_value(&v, &key)?;
        let o: Override = format!("{key}={value}")
            .parse()
            .map_err(|e: String| Failure::config(format!("overrides: {e}"), Some(&key)))?;
        out.push(o);
    }
    Ok(out)
}

/// The run config and `[executor]` of `config` with `overrides`, as
/// Python arguments.
pub fn study_config(
    config: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
) -> Result<(RunConfig, ExecutorConfig), Failure> {
    let source = Source::of(config)?;
    let overrides = overrides_of(overrides)?;
    let of = |e: ConfigError| Failure::of(&e);
    Ok((
        source.run_config(&overrides).map_err(of)?,
        source.executor(&overrides).map_err(of)?,
    ))
}

/// The run config of `config` with `overrides`, as Python arguments.
pub fn run_config(
    config: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
) -> Result<RunConfig, Failure> {
    let source = Source::of(config)?;
    let overrides = overrides_of(overrides)?;
    source.run_config(&overrides).map_err(|e| Failure::of(&e))
}
