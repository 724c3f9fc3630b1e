//! `pericell study`: calibration studies built on sweeps of runs (paper
//! §4.2, §5). One subcommand per study.

use indicatif::{ProgressBar, ProgressStyle};
use pericell_studies::{
    config::RunConfig,
    orientation::{angle_range, run_orientation_study, OrientationOptions},
    sweep::SweepOptions,
};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: StudyCommand,
}

#[derive(clap::Subcommand, Debug)]
enum StudyCommand {
    /// Rotate the cell over a range of angles and find the most brittle orientation.
    Orientation(OrientationArgs),
}

#[derive(clap::Args, Debug)]
struct OrientationArgs {
    /// Base config (TOML); its path, cell and model are used at every angle.
    config: PathBuf,
    /// Study folder (one sub-folder per angle, orientation.csv/.json, plots).
    #[arg(long)]
    out: PathBuf,
    /// Explicit angles in degrees (e.g. 0,15,30); overrides --step/--max.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    angles: Option<Vec<f64>>,
    /// Angle step of the range 0..=max (degrees).
    #[arg(long, default_value_t = 7.5)]
    step: f64,
    /// Largest angle of the range (degrees).
    #[arg(long, default_value_t = 90.0)]
    max: f64,
    /// Rotation axis, three components.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 1,
        default_value = "0,0,1",
        allow_hyphen_values = true
    )]
    axis: Vec<f64>,
    /// Print orientation.json's content instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    match args.command {
        StudyCommand::Orientation(a) => orientation(a),
    }
}

fn orientation(args: OrientationArgs) -> anyhow::Result<()> {
    let base = RunConfig::load(&args.config)?;
    anyhow::ensure!(
        args.axis.len() == 3,
        "--axis takes three components (e.g. 0,0,1), got {}",
        args.axis.len()
    );
    let angles = match args.angles {
        Some(a) => a,
        None => angle_range(0.0, args.step, args.max)?,
    };
    let options = OrientationOptions {
        angles,
        axis: [args.axis[0], args.axis[1], args.axis[2]],
        sweep: SweepOptions::default(),
        ..OrientationOptions::default()
    };
    let pb = ProgressBar::new(options.angles.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{spinner} orientation [{elapsed_precise}] {pos}/{len} {msg}")
            .expect("valid template"),
    );
    pb.enable_steady_tick(Duration::from_millis(120));
    let report = run_orientation_study(&base, &options, &args.out, &mut |p| {
        pb.set_position(p.done as u64);
        if let Some(name) = &p.last {
            pb.set_message(format!("{name} done"));
        }
    })?;
    pb.finish_and_clear();
    if args.json {
        let text = std::fs::read_to_string(args.out.join("orientation.json"))?;
        print!("{text}");
        return Ok(());
    }
    let opt = |v: Option<f64>, scale: f64, prec: usize| {
        v.map_or("—".to_string(), |v| format!("{:.prec$}", v / scale))
    };
    println!(
        "{:?}, axis {:?}, every member stopped at {} of its peak after it",
        report.preset, report.rotation_axis, report.drop
    );
    println!(
        "{:>8}  {:>10}  {:>11}  {:>16}  {:>8}  note",
        "θ (°)", "peak (MPa)", "peak strain", "dissipated (J/m³)", "steps"
    );
    for r in &report.results {
        let note = if report.chosen.as_ref().is_some_and(|c| c.angle == r.angle) {
            "◀ most brittle".to_string()
        } else {
            r.excluded_reason
                .as_ref()
                .map_or(String::new(), |e| format!("excluded: {e}"))
        };
        println!(
            "{:>8}  {:>10}  {:>11}  {:>16}  {:>8}  {note}",
            r.angle,
            opt(r.peak_stress, 1e6, 4),
            r.peak_strain.map_or("—".into(), |v| format!("{v:.4e}")),
            r.dissipated_energy_density
                .map_or("—".into(), |v| format!("{v:.5e}")),
            r.steps.map_or("—".into(), |s| s.to_string()),
        );
    }
    match &report.chosen {
        Some(c) => println!(
            "most brittle    θ = {}° (least dissipated energy {:.5e} J/m³, peak {:.4} MPa)",
            c.angle,
            c.dissipated_energy_density,
            c.peak_stress / 1e6
        ),
        None => {
            println!("most brittle    none: no angle reached the post-peak drop (see the notes)")
        }
    }
    if let Some(s) = report.peak_stress_spread {
        println!("peak spread     {:.2} % of the mean peak", 100.0 * s);
    }
    println!("output          {}", args.out.display());
    Ok(())
}
