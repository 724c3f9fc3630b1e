//! What every `pericell study` subcommand shares: the common flags, the
//! `StudyArgs` each study's clap arguments implement (defined beside the
//! study; the subcommands are listed by `studies!` in `studies/mod.rs`).
//! Arguments are what the user typed; [`StudyArgs::study`] checks them into
//! the study.

use super::Study;
use crate::error::RunError;
use crate::experiment::{Override, RunConfig};
use crate::sweep::{ExecutorConfig, ExecutorKind, Local};
use std::path::{Path, PathBuf};

/// The flags every study takes.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// Study folder (members, tables, figures, <study>.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the study's JSON report instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Change a key of the config(s) before it is checked: `model.eps0=1e-4`
    /// (TOML value; repeat for several).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Override>,
    /// Where the members run: `local` (this process) or `slurm` (a job
    /// array; settings from the config's `[executor]`). Default: the
    /// config's `executor.kind`, else local.
    #[arg(long, value_enum)]
    pub executor: Option<ExecutorKind>,
}

impl CommonArgs {
    /// The config at `path` (`-`: standard input) with the `--set`s (and
    /// `--executor`) applied.
    pub fn config(&self, path: &std::path::Path) -> Result<RunConfig, RunError> {
        Ok(RunConfig::load_with(path, &self.overrides())?)
    }

    /// The `[executor]` of the config at `path` (`-`: standard input) with
    /// the `--set`s of `executor.*` and `--executor` applied; none without
    /// a config (the study then runs in this process).
    pub fn executor(&self, path: Option<&Path>) -> Result<Option<ExecutorConfig>, RunError> {
        let Some(path) = path else {
            return Ok(None);
        };
        Ok(Some(ExecutorConfig::load_with(path, &self.overrides())?))
    }

    /// The `--set`s, `--executor` last.
    pub fn overrides(&self) -> Vec<Override> {
        let mut all = self.set.clone();
        if let Some(kind) = self.executor {
            all.push(Override {
                key: "executor.kind".into(),
                value: toml::Value::String(kind.name().into()),
            });
        }
        all
    }
}

/// The most strains `--at` and `--at-file` may ask for.
pub const MAX_AT: usize = 100_000;

/// Where a run reports its state: `--at` / `--at-file`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct AtArgs {
    /// Driving strains at which the summary reports the interpolated state
    /// (`at` in the JSON): a list `1e-4,2e-4` or a range `start:stop:count`.
    #[arg(long, value_name = "STRAINS", allow_hyphen_values = true)]
    pub at: Option<String>,
    /// A text file of driving strains: the first number of each line (`#`
    /// lines are comments; GrainLearning's observation file works as is).
    #[arg(long, value_name = "FILE", conflicts_with = "at")]
    pub at_file: Option<PathBuf>,
}

impl AtArgs {
    /// The strains asked for, if any: finite, not negative, at most
    /// [`MAX_AT`] of them.
    pub fn strains(&self) -> Result<Option<Vec<f64>>, RunError> {
        let Some(at) = self.read()? else {
            return Ok(None);
        };
        let flag = if self.at.is_some() {
            "--at".to_string()
        } else {
            format!(
                "--at-file {}",
                self.at_file.as_deref().unwrap_or(Path::new("")).display()
            )
        };
        let bad = |m: String| crate::error::usage(format!("{flag}: {m}"));
        if at.is_empty() {
            return Err(bad("no strains given".into()));
        }
        if at.len() > MAX_AT {
            return Err(bad(format!(
                "{} strains, at most {MAX_AT}: the summary holds a state per strain",
                at.len()
            )));
        }
        if let Some(x) = at.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
            return Err(bad(format!(
                "{x} is not a driving strain: give finite strains of 0 or more, positive along \
                 the drive (compression too)"
            )));
        }
        Ok(Some(at))
    }

    fn read(&self) -> Result<Option<Vec<f64>>, RunError> {
        let bad = |m: String| crate::error::usage(m);
        if let Some(s) = &self.at {
            let parts: Vec<&str> = s.split(':').collect();
            let num = |t: &str| {
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| bad(format!("--at {s}: `{t}` is not a number")))
            };
            return Ok(Some(match parts[..] {
                [a, b, n] => {
                    let (a, b) = (num(a)?, num(b)?);
                    let n: usize = n
                        .trim()
                        .parse()
                        .ok()
                        .filter(|n| (2..=MAX_AT).contains(n))
                        .ok_or_else(|| bad(format!("--at {s}: the count must be 2 to {MAX_AT}")))?;
                    (0..n)
                        .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
                        .collect()
                }
                [_] => s.split(',').map(num).collect::<Result<_, _>>()?,
                _ => {
                    return Err(bad(format!(
                        "--at {s}: give a list 1e-4,2e-4 or start:stop:count"
                    )))
                }
            }));
        }
        let Some(f) = &self.at_file else {
            return Ok(None);
        };
        let text = pericell_io::read_input_text(f, pericell_io::InputKind::Table)?;
        let mut out = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let first = line
                .split([',', ' ', '\t'])
                .find(|t| !t.is_empty())
                .unwrap_or("");
            out.push(first.parse::<f64>().map_err(|_| RunError::Parse {
                path: f.clone(),
                reason: format!("line {}: `{first}` is not a number", k + 1),
            })?);
        }
        Ok(Some(out))
    }
}

/// A study's command-line arguments.
pub trait StudyArgs {
    /// The study they describe.
    type Study: Study;
    /// The common flags.
    fn common(&self) -> &CommonArgs;
    /// The study, its options checked.
    fn study(self) -> Result<Self::Study, RunError>;
    /// The config file whose `[executor]` says where the members run
    /// (none: in this process).
    fn config_file(&self) -> Option<&Path> {
        None
    }
    /// How its members run when they run in this process.
    fn local(&self) -> Local {
        Local::default()
    }
}

/// Code run with the arguments of whichever study was asked for.
pub trait StudyVisitor {
    /// What it returns.
    type Output;
    /// The code, for the study of `args`.
    fn visit<A: StudyArgs>(self, args: A) -> Self::Output;
}
