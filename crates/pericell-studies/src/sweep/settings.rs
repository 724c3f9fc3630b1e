//! `[executor]`: where a sweep's members run, and for Slurm how they are
//! submitted. It sits in the same file as the run config of a study (or in
//! a targets file) but belongs to the sweeps: a single run skips it, and
//! changing it does not change a result.

use super::{Executor, Local, Slurm, SweepOptions};
use crate::error::{shorten, ConfigError, RunError};
use crate::experiment::overrides::{parse_with, read_source, Override};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// Where a sweep's members run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, JsonSchema)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ExecutorKind {
    /// In this process, on its threads.
    #[default]
    Local,
    /// As a Slurm job array, one array per sweep.
    Slurm,
}

impl ExecutorKind {
    /// Its name in `[executor] kind` and `--executor`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Local => "local",
            Self::Slurm => "slurm",
        }
    }
}

/// `[executor]`: where the members of a sweep run, and for Slurm how they
/// are submitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ExecutorConfig {
    /// `local` (default) or `slurm`.
    #[serde(default)]
    pub kind: ExecutorKind,
    /// Slurm partition (`--partition`); default the cluster's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<String>,
    /// Wall-time limit per member in minutes; a task's limit is this times
    /// its members (`--time`). Default none (the partition's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minutes_per_member: Option<f64>,
    /// CPUs of each task (`--cpus-per-task`), the threads its members use.
    /// Default 1.
    #[serde(default = "d_one")]
    pub cpus_per_member: usize,
    /// Memory per task (`--mem`, e.g. `4G`). Default the partition's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory: Option<String>,
    /// Account to charge (`--account`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub account: Option<String>,
    /// Further `sbatch` arguments, e.g. `["--qos=short"]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sbatch_args: Vec<String>,
    /// Members run one after the other by one array task (for short
    /// members: each task costs about a second of scheduling). Default 1.
    #[serde(default = "d_one")]
    pub members_per_task: usize,
    /// Array tasks running at once (`--array=…%K`). Default no limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_running: Option<usize>,
    /// Times a failed member is submitted again. Default 1.
    #[serde(default = "d_one")]
    pub retries: usize,
    /// Seconds between two looks at the queue. Default 1.
    #[serde(default = "d_poll")]
    pub poll_seconds: f64,
}

fn d_one() -> usize {
    1
}
fn d_poll() -> f64 {
    1.0
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

impl ExecutorConfig {
    /// Whether it is the default local executor (not written out then).
    pub fn is_local(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the settings; the error names the key.
    pub fn check(&self, path: &Path) -> Result<(), ConfigError> {
        for (key, v) in [
            ("executor.cpus_per_member", self.cpus_per_member),
            ("executor.members_per_task", self.members_per_task),
        ] {
            if v == 0 {
                return Err(bad(path, key, v, "must be at least 1"));
            }
        }
        if self.max_running == Some(0) {
            return Err(bad(path, "executor.max_running", 0, "must be at least 1"));
        }
        if let Some(m) = self
            .minutes_per_member
            .filter(|m| !(m.is_finite() && *m > 0.0))
        {
            return Err(bad(
                path,
                "executor.minutes_per_member",
                m,
                "must be positive",
            ));
        }
        if !(self.poll_seconds.is_finite() && (0.05..=600.0).contains(&self.poll_seconds)) {
            return Err(bad(
                path,
                "executor.poll_seconds",
                self.poll_seconds,
                "must be in [0.05, 600]",
            ));
        }
        self.check_script_values(path)
    }

    /// The values that go into a job script: one word each (partition,
    /// memory, account), one argument each (`sbatch_args`), no control
    /// characters — a newline would end the script's line and start a
    /// command of its own.
    fn check_script_values(&self, path: &Path) -> Result<(), ConfigError> {
        let words = [
            ("executor.partition", &self.partition),
            ("executor.memory", &self.memory),
            ("executor.account", &self.account),
        ];
        for (key, v) in words {
            if let Some(v) = v.as_deref().filter(|v| !is_word(v)) {
                return Err(bad(
                    path,
                    key,
                    v.escape_debug(),
                    "must be one word of letters, digits and -_.,:=+@%/ (no spaces, quotes or \
                     control characters)",
                ));
            }
        }
        for a in &self.sbatch_args {
            if !a.starts_with('-') || a.chars().any(char::is_control) {
                return Err(bad(
                    path,
                    "executor.sbatch_args",
                    a.escape_debug(),
                    "each entry must be one sbatch option (starting with `-`) without control \
                     characters, e.g. \"--qos=short\"",
                ));
            }
        }
        Ok(())
    }
}

/// A value safe as one word of a job script.
fn is_word(v: &str) -> bool {
    !v.is_empty()
        && v.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.,:=+@%/".contains(c))
}

impl SweepOptions {
    /// The executor `settings` name: [`Local`] (`parallel_members` as
    /// there) or [`Slurm`].
    pub fn from_config(
        settings: &ExecutorConfig,
        parallel_members: Option<bool>,
    ) -> Result<Self, RunError> {
        Self::with_local(
            Some(settings),
            Local {
                parallel_members,
                threads: None,
            },
        )
    }

    /// The one place an executor is chosen: the kind `settings` name
    /// (none: local), with `local` as the local executor's settings. Every
    /// command (CLI and Python) comes here, so a new kind is one arm.
    pub fn with_local(settings: Option<&ExecutorConfig>, local: Local) -> Result<Self, RunError> {
        let executor: Arc<dyn Executor> = match settings {
            None => Arc::new(local),
            Some(s) => match s.kind {
                ExecutorKind::Local => Arc::new(local),
                ExecutorKind::Slurm => Arc::new(Slurm::new(s.clone())?),
            },
        };
        Ok(Self { executor })
    }
}

/// The `[executor]` table of a config file; every other key is the run
/// config's.
#[derive(Deserialize)]
struct Section {
    #[serde(default)]
    executor: ExecutorConfig,
}

impl ExecutorConfig {
    /// The `[executor]` of the config file at `path` (`-`: standard input)
    /// with those of `overrides` that set `executor.*`; checked.
    pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Self, ConfigError> {
        let (text, _) = read_source(path)?;
        Self::parse_with(&text, path, overrides)
    }

    /// [`ExecutorConfig::load_with`] of config text; `path` labels errors.
    pub fn parse_with(
        text: &str,
        path: &Path,
        overrides: &[Override],
    ) -> Result<Self, ConfigError> {
        let own: Vec<Override> = overrides
            .iter()
            .filter(|o| o.key.starts_with("executor."))
            .cloned()
            .collect();
        let (section, _): (Section, _) = parse_with(text, path, &own)?;
        section.executor.check(path)?;
        Ok(section.executor)
    }
}

fn bad(path: &Path, key: &str, value: impl ToString, reason: impl Into<String>) -> ConfigError {
    ConfigError::Value {
        path: path.to_path_buf(),
        key: key.to_string(),
        value: shorten(&value.to_string(), 40),
        reason: reason.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn executor_names_are_the_config_values() {
        for kind in [ExecutorKind::Local, ExecutorKind::Slurm] {
            assert_eq!(serde_json::to_value(kind).unwrap(), kind.name());
        }
    }

    #[test]
    fn the_section_is_read_beside_the_run_config_and_checked() {
        let text = "version = 1\n[packing]\nparticles = 200\n[executor]\nkind = \"slurm\"\n\
                    partition = \"short\"\n";
        let p = Path::new("base.toml");
        let e = ExecutorConfig::parse_with(text, p, &[]).unwrap();
        assert_eq!(
            (e.kind, e.partition.as_deref()),
            (ExecutorKind::Slurm, Some("short"))
        );
        let cfg = crate::experiment::RunConfig::parse(text, p).unwrap();
        assert_eq!(cfg.packing.particles, 200);
        let local: Override = "executor.kind=\"local\"".parse().unwrap();
        let other: Override = "model.eps0=1e-4".parse().unwrap();
        let e = ExecutorConfig::parse_with(text, p, &[other, local]).unwrap();
        assert_eq!(e.kind, ExecutorKind::Local);
        assert!(ExecutorConfig::parse_with("version = 1\n", p, &[])
            .unwrap()
            .is_local());
        let err = ExecutorConfig::parse_with("[executor]\nmax_running = 0\n", p, &[]);
        assert!(err
            .unwrap_err()
            .to_string()
            .contains("executor.max_running"));
        let err = ExecutorConfig::parse_with("[executor]\nkind = \"pbs\"\n", p, &[]);
        let err = err.unwrap_err().to_string();
        assert!(err.contains("line 2"), "{err}");
    }
}
