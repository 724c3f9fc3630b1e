//! `pericell`: calibrate bonded particle models of quasi-brittle materials
//! with periodic cells. `main` only parses arguments, sets up logging and
//! the thread pool, and prints a one-line error; each command lives in its
//! own module.

#[macro_use]
mod errors;
mod cmd_bench;
mod cmd_calibrate;
mod cmd_compare;
mod cmd_curve;
mod cmd_docs;
mod cmd_elastic;
mod cmd_export;
mod cmd_inspect;
mod cmd_member;
mod cmd_pack;
mod cmd_reproduce;
mod cmd_run;
mod cmd_schema;
mod cmd_study;
mod progress;
mod reference;

use clap::{Parser, Subcommand};
use errors::Verdict;
use tracing_subscriber::fmt::{format, FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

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
    /// One run per row of a parameter table (e.g. GrainLearning's samples), in parallel.
    Batch(pericell_studies::studies::batch::BatchArgs),
    /// Export a run for another code: `pericell export yade CONFIG --out DIR`.
    Export(cmd_export::ExportCmd),
    /// Compare two runs' series.csv (pericell against YADE, …).
    Compare(cmd_compare::CompareArgs),
    /// Published reference curves as CSV targets (`curve hordijk`).
    Curve(cmd_curve::CurveCmd),
    /// The JSON Schema of a run config or a targets file (for editors that check TOML).
    Schema(cmd_schema::SchemaArgs),
    /// Write the book's generated reference pages (`--check`: fail if stale).
    #[command(hide = true)]
    Docs(cmd_docs::DocsArgs),
    /// Run members of a prepared sweep folder (what cluster tasks execute).
    #[command(hide = true)]
    Member(cmd_member::MemberCmd),
}

/// The threads of the pool: as asked, but at most
/// [`thread_cap`](pericell_core::resources::thread_cap), with a warning.
fn threads(asked: usize) -> anyhow::Result<usize> {
    pericell_studies::sweep::capped_threads("--threads", asked)
        .map_err(|e| anyhow::anyhow!(e.to_string()))
}

fn run(cli: Cli) -> anyhow::Result<Verdict> {
    if let Some(t) = cli.threads {
        let t = threads(t)?;
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| anyhow::anyhow!("cannot start {t} threads: {e}"))?;
    }
    match cli.command {
        Command::Pack(a) => cmd_pack::run(a).map(|_| Verdict::Trusted),
        Command::Inspect(a) => cmd_inspect::run(a).map(|_| Verdict::Trusted),
        Command::Elastic(a) => cmd_elastic::run(a).map(|_| Verdict::Trusted),
        Command::Calibrate(a) => cmd_calibrate::run(a),
        Command::Run(a) => cmd_run::run(a),
        Command::Bench(a) => cmd_bench::run(a).map(|_| Verdict::Trusted),
        Command::Study(a) => cmd_study::run(a),
        Command::Reproduce(a) => cmd_reproduce::run(a).map(|_| Verdict::Trusted),
        Command::Batch(a) => {
            use pericell_studies::studies::StudyVisitor;
            cmd_study::Runner.visit(a)
        }
        Command::Schema(a) => cmd_schema::run(a).map(|_| Verdict::Trusted),
        Command::Docs(a) => cmd_docs::run(a).map(|_| Verdict::Trusted),
        Command::Member(a) => cmd_member::run(a),
        Command::Export(a) => cmd_export::run(a).map(|_| Verdict::Trusted),
        Command::Compare(a) => cmd_compare::run(a).map(|_| Verdict::Trusted),
        Command::Curve(a) => cmd_curve::run(a).map(|_| Verdict::Trusted),
    }
}

/// Warnings and log lines on stderr as `warning: …` (`info: …`, …).
struct Plain;

impl<S, N> FormatEvent<S, N> for Plain
where
    S: tracing::Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut w: format::Writer<'_>,
        event: &tracing::Event<'_>,
    ) -> std::fmt::Result {
        let level = event.metadata().level().as_str().to_lowercase();
        let level = if level == "warn" {
            "warning".into()
        } else {
            level
        };
        write!(w, "{level}: ")?;
        ctx.field_format().format_fields(w.by_ref(), event)?;
        writeln!(w)
    }
}

/// Ctrl-C: a sweep waiting on Slurm cancels its array and returns (its
/// folder stays resumable); anything else stops at once with status 130
/// (finished members and logged evaluations are on disk already).
fn on_interrupt() {
    use pericell_studies::sweep::slurm::{STOP, WAITING};
    use std::sync::atomic::Ordering;
    let handler = || {
        if WAITING.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
            eprintln!("stopping: cancelling the Slurm job (Ctrl-C again to quit at once)");
        } else {
            std::process::exit(130);
        }
    };
    if let Err(e) = ctrlc::set_handler(handler) {
        tracing::warn!("cannot catch Ctrl-C: {e}");
    }
}

/// Output piped into a reader that stops early (`pericell … | head`) ends
/// the process quietly, as it does other command-line tools, instead of
/// making `println!` panic. pericell writes to no other pipe or socket.
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: restoring a signal's default action, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// clap's message on one line: its first line and what it lists under it
/// (the missing arguments, for instance), without the usage block.
fn usage_line(clap_message: &str) -> String {
    clap_message
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .map(|l| l.trim_start_matches("error: "))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `PERICELL_LOG`: a level (`info`) or `target=level` directives
/// separated by commas (`pericell_studies=debug,warn`); default `warn`.
fn log_filter() -> tracing_subscriber::filter::Targets {
    let warn = || tracing_subscriber::filter::Targets::new().with_default(tracing::Level::WARN);
    match std::env::var("PERICELL_LOG") {
        Ok(v) => v.parse().unwrap_or_else(|e| {
            eprintln!("warning: PERICELL_LOG = `{v}`: {e}; logging warnings only");
            warn()
        }),
        Err(_) => warn(),
    }
}

fn main() {
    default_sigpipe();
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .event_format(Plain)
        .finish()
        .with(log_filter())
        .init();
    on_interrupt();
    let json = std::env::args().any(|a| a == "--json");
    let (outcome, usage) = match Cli::try_parse() {
        Ok(cli) => (run(cli), false),
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            std::process::exit(0);
        }
        Err(e) => {
            let msg = format!(
                "{} (see `pericell --help` or `pericell <command> --help`)",
                usage_line(&e.to_string())
            );
            (Err(anyhow::anyhow!(msg)), true)
        }
    };
    match outcome {
        Ok(Verdict::Trusted) => {}
        Ok(Verdict::Untrusted) => std::process::exit(errors::UNTRUSTED),
        Err(e) => {
            use std::io::Write;
            // Nothing more can be said if stderr is closed: the status says it.
            let _ = writeln!(std::io::stderr(), "error: {}", errors::one_line(&e));
            if json {
                outln!("{}", errors::as_json(&e, usage));
            }
            std::process::exit(1);
        }
    }
}
