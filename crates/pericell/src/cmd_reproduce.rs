//! `pericell reproduce`: run the paper's studies and write one HTML report
//! (`DIR/report.html`, `DIR/reproduce.json`).

use crate::progress;
use pericell_studies::{
    experiment::RunConfig,
    reproduce::{key_rows, run_reproduction},
    sweep::{ExecutorConfig, ExecutorKind, SweepOptions},
};
use std::path::{Path, PathBuf};

/// The bundled base config (`examples/paper.toml`).
const PAPER_TOML: &str = include_str!("../../../examples/paper.toml");

#[derive(clap::Args, Debug)]
pub struct ReproduceArgs {
    /// Output folder (one sub-folder per study, report.html, reproduce.json).
    #[arg(long)]
    out: PathBuf,
    /// Small cells and few members (a few minutes instead of ~30).
    #[arg(long)]
    quick: bool,
    /// Base config (TOML with a generated [packing]); default: the bundled
    /// examples/paper.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where the studies' members run: `local` or `slurm` (settings from
    /// the config's `[executor]`).
    #[arg(long, value_enum)]
    executor: Option<ExecutorKind>,
}

pub fn run(a: ReproduceArgs) -> anyhow::Result<()> {
    let (base, mut executor) = match &a.config {
        Some(p) => (RunConfig::load(p)?, ExecutorConfig::load_with(p, &[])?),
        None => (
            RunConfig::parse(PAPER_TOML, Path::new("examples/paper.toml"))?,
            ExecutorConfig::default(),
        ),
    };
    if let Some(kind) = a.executor {
        executor.kind = kind;
    }
    let sweep = SweepOptions::from_config(&executor, None)?;
    let pb = progress::spinner("reproduce");
    let r = run_reproduction(&base, a.quick, &a.out, &sweep, &mut |m| {
        pb.set_message(m.to_string())
    })?;
    pb.finish_and_clear();
    for (k, v) in key_rows(&r) {
        outln!("{k:<50} {v}");
    }
    outln!("report {}", r.html.display());
    Ok(())
}
