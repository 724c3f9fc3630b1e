//! `pericell study elastic` and `pericell study packing`: the studies that
//! need no loading path (paper Figs. 1, 6, 7 and the isotropy check).

use crate::progress;
use pericell_io::read_spherepack;
use pericell_studies::{
    elastic_study::{run_elastic_study, ElasticStudyOptions},
    packing_study::{run_packing_study, PackingStudyOptions},
};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ElasticStudyArgs {
    /// Packing file (YADE SpherePack text).
    packing: PathBuf,
    /// Study folder (elastic.csv/.json, isotropy.csv, fig6-7.png/.svg, isotropy.png).
    #[arg(long)]
    out: PathBuf,
    /// Interaction ratios.
    #[arg(long, value_delimiter = ',', default_value = "1.2,1.5")]
    interaction_ratio: Vec<f64>,
    /// Shear ratios α = G_b/E_b.
    #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.2,0.5,1")]
    shear_ratio: Vec<f64>,
    /// The α values also computed by quasi-static DEM (slower).
    #[arg(long, value_delimiter = ',', default_value = "0.2")]
    dynamic: Vec<f64>,
    /// Rotation angles (degrees) of the isotropy check.
    #[arg(long, value_delimiter = ',', default_value = "0,15,30,45,60,75,90")]
    rotations: Vec<f64>,
    /// Rotation axis of the isotropy check.
    #[arg(long, value_delimiter = ',', default_value = "1,1,1", num_args = 3)]
    axis: Vec<f64>,
    /// Print elastic.json's content instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
pub struct PackingStudyArgs {
    /// Study folder (packings/, packing.csv/.json, fig1a and fig1b as PNG and SVG).
    #[arg(long)]
    out: PathBuf,
    /// Particle counts.
    #[arg(long, value_delimiter = ',', default_value = "250,500,1000,2000,4000")]
    particles: Vec<usize>,
    /// Seeds per count (1..=K).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Mean radius (m).
    #[arg(long, default_value_t = 1e-3)]
    radius: f64,
    /// Interaction ratio of the bond statistics.
    #[arg(long, default_value_t = 1.5)]
    interaction_ratio: f64,
    /// Print packing.json's content instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn elastic(a: ElasticStudyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.axis.len() == 3, "--axis takes three numbers");
    let packing = read_spherepack(&a.packing)?;
    let opts = ElasticStudyOptions {
        interaction_ratios: a.interaction_ratio,
        shear_ratios: a.shear_ratio,
        dynamic_shear_ratios: a.dynamic,
        rotations: a.rotations,
        axis: [a.axis[0], a.axis[1], a.axis[2]],
        ..Default::default()
    };
    let pb = progress::spinner("study elastic");
    let r = run_elastic_study(&packing, &opts, &a.out, &mut |m| {
        pb.set_message(m.to_string())
    })?;
    pb.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!(
        "{:>6} {:>6} {:>10} {:>9} {:>8} {:>8}",
        "I_r", "α", "method", "E/E_b", "ν", "aniso"
    );
    for x in &r.rows {
        println!(
            "{:>6} {:>6} {:>10} {:>9.4} {:>8.4} {:>8.4}",
            x.interaction_ratio, x.shear_ratio, x.method, x.e_over_eb, x.nu, x.anisotropy
        );
    }
    println!("isotropy (cell rotated about {:?}):", opts.axis);
    for x in &r.isotropy {
        println!(
            "  {:>5.1}°  E_x/E_b {:.4}  E_y/E_b {:.4}  E_z/E_b {:.4}  anisotropy {:.4}",
            x.angle, x.axial_e_over_eb[0], x.axial_e_over_eb[1], x.axial_e_over_eb[2], x.anisotropy
        );
    }
    println!(
        "E_x spread over rotations {:.2} %; {:.1} s; output {}",
        100.0 * r.isotropy_spread,
        r.seconds,
        a.out.display()
    );
    Ok(())
}

pub fn packing(a: PackingStudyArgs) -> anyhow::Result<()> {
    let opts = PackingStudyOptions {
        particles: a.particles,
        seeds: a.seeds,
        radius: a.radius,
        polydispersity: 0.0,
        interaction_ratio: a.interaction_ratio,
    };
    let pb = progress::spinner("study packing");
    let r = run_packing_study(&opts, &a.out, &mut |m| pb.set_message(m.to_string()))?;
    pb.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("{:>9} {:>9} {:>9}", "particles", "mean φ", "std φ");
    for s in &r.stats {
        println!("{:>9} {:>9.4} {:>9.4}", s.particles, s.mean, s.std);
    }
    println!("{:.1} s; output {}", r.seconds, a.out.display());
    Ok(())
}
