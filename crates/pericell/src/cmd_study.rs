//! `pericell study`: calibration studies built on sweeps of runs (paper
//! §4.2, §5). One subcommand per study.

use indicatif::{ProgressBar, ProgressStyle};
use pericell_studies::{
    config::RunConfig,
    envelope::{envelope_angles, run_envelope_study, EnvelopeOptions, ParameterSet},
    orientation::{angle_range, run_orientation_study, OrientationOptions},
    size::{run_size_study, SizeOptions},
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
    /// Tension (or the config's path) for several cell and particle sizes (paper Fig. 9a).
    Size(SizeArgs),
    /// Plane-stress failure envelope from proportional (σxx, σyy) paths (paper Fig. 10).
    Envelope(EnvelopeArgs),
    /// E/E_b and ν against G_b/E_b by all methods, and isotropy (paper Figs. 6–7).
    Elastic(crate::cmd_study_elastic::ElasticStudyArgs),
    /// Packing fraction against N over seeds and bond directions (paper Fig. 1).
    Packing(crate::cmd_study_elastic::PackingStudyArgs),
}

#[derive(clap::Args, Debug)]
struct SizeArgs {
    /// Base config (TOML) with a generated packing ([packing] particles/seed/radius).
    config: PathBuf,
    /// Study folder (one sub-folder per member, size.csv/.json, plots).
    #[arg(long)]
    out: PathBuf,
    /// Particle counts at the config's radius (the cell edge grows as N^(1/3)).
    #[arg(long, value_delimiter = ',', default_value = "500,1000,2000,4000")]
    particles: Vec<usize>,
    /// Radii (m) at the fixed cell edge of the first particle count; default:
    /// the radii that give the other counts' C/r.
    #[arg(long, value_delimiter = ',')]
    radii: Option<Vec<f64>>,
    /// Print size.json's content instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct EnvelopeArgs {
    /// One config (TOML) per parameter set, named by its file stem; packing,
    /// model and orientation come from it, the path is set per angle.
    #[arg(required = true)]
    configs: Vec<PathBuf>,
    /// Study folder (one sub-folder per set and angle, envelope.csv/.json, plots).
    #[arg(long)]
    out: PathBuf,
    /// Number of equally spaced stress angles (a multiple of 8 includes 0°, 90°, 180°, 225°).
    #[arg(long, default_value_t = 16)]
    paths: usize,
    /// Each path stops after its peak at this fraction of it.
    #[arg(long, default_value_t = 0.9)]
    stop_fraction: f64,
    /// Each path's final_strain is at least this.
    #[arg(long, default_value_t = 1e-2)]
    min_final_strain: f64,
    /// Print envelope.json's content instead of the table.
    #[arg(long)]
    json: bool,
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
        StudyCommand::Size(a) => size(a),
        StudyCommand::Envelope(a) => envelope(a),
        StudyCommand::Elastic(a) => crate::cmd_study_elastic::elastic(a),
        StudyCommand::Packing(a) => crate::cmd_study_elastic::packing(a),
    }
}

fn progress_bar(name: &str, total: usize) -> ProgressBar {
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} {name} [{{elapsed_precise}}] {{pos}}/{{len}} {{msg}}"
        ))
        .expect("valid template"),
    );
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

/// A sweep-member prefix from a config file name: its stem with characters
/// other than letters, digits, `-`, `_`, `+` replaced by `_`.
fn set_name(path: &std::path::Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if name.is_empty() || name.starts_with("packing") {
        format!("set-{name}")
    } else {
        name
    }
}

fn size(args: SizeArgs) -> anyhow::Result<()> {
    let base = RunConfig::load(&args.config)?;
    let options = SizeOptions {
        particles: args.particles,
        radii: args.radii,
        ..SizeOptions::default()
    };
    let total = options.particles.len()
        + options
            .radii
            .as_ref()
            .map_or(0, Vec::len)
            .max(options.particles.len().saturating_sub(1));
    let pb = progress_bar("size", total);
    let report = run_size_study(&base, &options, &args.out, &mut |p| {
        pb.set_length(p.total as u64);
        pb.set_position(p.done as u64);
        if let Some(name) = &p.last {
            pb.set_message(format!("{name} done"));
        }
    })?;
    pb.finish_and_clear();
    if args.json {
        let text = std::fs::read_to_string(args.out.join("size.json"))?;
        print!("{text}");
        return Ok(());
    }
    let opt = |v: Option<f64>, scale: f64, prec: usize| {
        v.map_or("—".to_string(), |v| format!("{:.prec$}", v / scale))
    };
    let sci = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4e}"));
    println!(
        "{:?}, every member stopped at {} of its peak after it; fixed cell = that of N = {} at r = {} m",
        report.preset, report.stop_fraction, report.fixed_cell_particles, report.base_radius
    );
    println!(
        "{:>6}  {:>10}  {:>10}  {:>7}  {:>10}  {:>11}  {:>11}  {:>12}  {:>10}  note",
        "N",
        "r (m)",
        "C (m)",
        "C/r",
        "peak (MPa)",
        "peak strain",
        "ε at 20 %",
        "diss. (J/m³)",
        "G_F (J/m²)"
    );
    for r in &report.results {
        println!(
            "{:>6}  {:>10.3e}  {:>10}  {:>7}  {:>10}  {:>11}  {:>11}  {:>12}  {:>10}  {}",
            r.particles,
            r.radius,
            sci(r.cell_edge),
            opt(r.cell_over_radius, 1.0, 2),
            opt(r.peak_stress, 1e6, 4),
            sci(r.peak_strain),
            sci(r.strain_at_20_post_peak),
            sci(r.dissipated_energy_density),
            opt(r.fracture_energy, 1.0, 3),
            r.excluded_reason.as_deref().unwrap_or(""),
        );
    }
    if let Some(s) = report.initial_modulus_spread {
        println!("initial modulus spread  {:.2} % of the mean", 100.0 * s);
    }
    println!("output  {}", args.out.display());
    Ok(())
}

fn envelope(args: EnvelopeArgs) -> anyhow::Result<()> {
    let mut sets: Vec<ParameterSet> = Vec::new();
    for path in &args.configs {
        let config = RunConfig::load(path)?;
        let base = set_name(path);
        let mut name = base.clone();
        let mut k = 2;
        while sets.iter().any(|s| s.name == name) {
            name = format!("{base}-{k}");
            k += 1;
        }
        sets.push(ParameterSet { name, config });
    }
    let options = EnvelopeOptions {
        angles: envelope_angles(args.paths)?,
        stop_fraction: args.stop_fraction,
        min_final_strain: args.min_final_strain,
        sweep: SweepOptions::default(),
    };
    let pb = progress_bar("envelope", sets.len() * options.angles.len());
    let report = run_envelope_study(&sets, &options, &args.out, &mut |p| {
        pb.set_position(p.done as u64);
        if let Some(name) = &p.last {
            pb.set_message(format!("{name} done"));
        }
    })?;
    pb.finish_and_clear();
    if args.json {
        let text = std::fs::read_to_string(args.out.join("envelope.json"))?;
        print!("{text}");
        return Ok(());
    }
    let mpa = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{:.3}", v / 1e6));
    let ratio = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
    for s in &report.sets {
        println!(
            "set {} (cohesion {} MPa, friction angle {}°, orientation {}°)",
            s.name,
            s.model.cohesion / 1e6,
            s.model.friction_angle,
            s.orientation
        );
        println!(
            "{:>8}  {:>10}  {:>10}  {:>10}  {:>7}  {:>7}  note",
            "θ (°)", "peak (MPa)", "σxx (MPa)", "σyy (MPa)", "σxx/fc", "σyy/fc"
        );
        for p in &s.paths {
            println!(
                "{:>8}  {:>10}  {:>10}  {:>10}  {:>7}  {:>7}  {}",
                p.angle,
                mpa(p.peak_stress),
                mpa(p.stress_xx),
                mpa(p.stress_yy),
                ratio(p.stress_xx_over_fc),
                ratio(p.stress_yy_over_fc),
                p.excluded_reason
                    .as_ref()
                    .map_or(String::new(), |e| format!("no peak: {e}")),
            );
        }
        println!(
            "f_c {} MPa, f_t {} MPa, f_bc {} MPa; f_t/f_c {}, f_bc/f_c {}{}",
            mpa(s.compressive_strength),
            mpa(s.tensile_strength),
            mpa(s.biaxial_compressive_strength),
            ratio(s.tension_over_compression),
            ratio(s.biaxial_over_uniaxial),
            s.biaxial_over_uniaxial_lower_bound
                .map_or(String::new(), |r| format!(" (no peak; ≥ {r:.3})")),
        );
        if let Some(m) = s.max_mirror_difference {
            println!("σxx ↔ σyy mirror difference: at most {:.1} %", 100.0 * m);
        }
        println!();
    }
    println!("output  {}", args.out.display());
    Ok(())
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
