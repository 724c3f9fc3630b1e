//! `pericell`: calibrate bonded particle models of quasi-brittle materials
//! with periodic cells. `main` only parses arguments, sets up logging and
//! the thread pool, and prints a one-line error; each command lives in its
//! own module.

mod cmd_bench;
mod cmd_calibrate;
mod cmd_elastic;
mod cmd_inspect;
mod cmd_pack;
mod cmd_reproduce;
mod cmd_run;
mod cmd_study;
mod progress;

use clap::{Parser, Subcommand};

/// Calibrate bonded particle (DEM) models of concrete and rock with periodic cells.
#[derive(Parser, Debug)]
#[command(name = "pericell", version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate dense random sphere packings in a periodic cube.
    Pack(cmd_pack::PackArgs),
    /// Bond a packing and print the statistics of its bond network.
    Inspect(cmd_inspect::InspectArgs),
    /// Macroscopic elastic stiffness of a bonded packing, or E_b, G_b from E, ν.
    Elastic(cmd_elastic::ElasticArgs),
    /// Calibrate the six bond parameters to macroscopic targets (TOML).
    Calibrate(cmd_calibrate::CalibrateArgs),
    /// Load a bonded periodic cell along a path from a TOML config.
    Run(cmd_run::RunArgs),
    /// Throughput and memory of the DEM engine on generated cells.
    Bench(cmd_bench::BenchArgs),
    /// The studies of the paper: orientation, size, envelope, rate, elastic, packing.
    Study(cmd_study::StudyCmd),
    /// Run the paper's studies and write DIR/report.html with every figure.
    Reproduce(cmd_reproduce::ReproduceArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    if let Some(t) = cli.threads {
        anyhow::ensure!(t >= 1, "--threads must be at least 1");
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| anyhow::anyhow!("cannot start {t} threads: {e}"))?;
    }
    match cli.command {
        Command::Pack(a) => cmd_pack::run(a),
        Command::Inspect(a) => cmd_inspect::run(a),
        Command::Elastic(a) => cmd_elastic::run(a),
        Command::Calibrate(a) => cmd_calibrate::run(a),
        Command::Run(a) => cmd_run::run(a),
        Command::Bench(a) => cmd_bench::run(a),
        Command::Study(a) => cmd_study::run(a),
        Command::Reproduce(a) => cmd_reproduce::run(a),
    }
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PERICELL_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = run(Cli::parse()) {
        let msg = format!("{e:#}").replace('\n', " ");
        eprintln!("error: {msg}");
        std::process::exit(1);
    }
}
