//! The error of everything above one cell run: runs, sweeps, studies and
//! calibration. Each message says what to change.

use pericell_core::CoreError;
use pericell_io::IoError;
use std::path::PathBuf;
use thiserror::Error;

/// What can stop a run, a sweep, a study or a calibration.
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
    /// A config (or a value derived from one) is unusable.
    #[error(transparent)]
    Config(#[from] crate::experiment::ConfigError),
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
    /// A run cannot start: the model does not fit the packing.
    #[error("cannot run: {reason}")]
    InvalidRun {
        /// What is wrong and how to fix it.
        reason: String,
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

/// An [`RunError::InvalidStudy`] with `reason`.
pub(crate) fn invalid(reason: impl Into<String>) -> RunError {
    RunError::InvalidStudy {
        reason: reason.into(),
    }
}

/// An OS error on `path`, for `map_err`.
pub(crate) fn io_err<'a>(
    action: &'static str,
    path: &'a std::path::Path,
) -> impl FnOnce(std::io::Error) -> RunError + 'a {
    move |source| {
        RunError::Io(IoError::File {
            action,
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Creates `dir` and its parents.
pub(crate) fn create_dir(dir: &std::path::Path) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(io_err("create folder", dir))
}
