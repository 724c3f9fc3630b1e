//! The size study and the failure envelope on tiny cells (N = 200–400, a
//! coarse rate of 2e6 steps per unit strain): structural tests of the
//! outputs, the closure and σ_xx ↔ σ_yy symmetry of the envelope, and the
//! size independence of the elastic branch.

use pericell_io::read_table;
use pericell_studies::{
    experiment::RunConfig,
    studies::envelope::{envelope_arcs, EnvelopeOptions, EnvelopeStudy, ParameterSet},
    studies::size::{SizeGroup, SizeOptions, SizeStudy},
    studies::{run_study, Study},
};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "pericell-size-envelope-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run<S: Study>(study: &S, dir: &Path) -> S::Report {
    run_study(study, dir, &Default::default(), &mut |_| {})
        .unwrap()
        .report
}

/// Two columns of a table written by a study.
fn columns(path: &Path, a: &str, b: &str) -> (Vec<f64>, Vec<f64>) {
    let rows: Vec<std::collections::HashMap<String, String>> = read_table(path).unwrap();
    let col = |k: &str| {
        rows.iter()
            .map(|r| r[k].parse().unwrap_or(f64::NAN))
            .collect()
    };
    (col(a), col(b))
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A generated cell of `n` particles, coarse rate, no VTK or plots.
fn tiny(n: usize, extra_model: &str) -> RunConfig {
    RunConfig::parse(
        &format!(
            "version = 1\n[packing]\nparticles = {n}\nseed = 3\n\
             [model]\n{extra_model}\n\
             [loading]\npreset = \"uniaxial-tension\"\nfinal_strain = 2e-3\n\
             steps_per_unit_strain = 2e6\nstop_fraction = 0.2\n\
             [output]\nevery = 10\nplot = false\nvtk = false\n"
        ),
        Path::new("tiny.toml"),
    )
    .unwrap()
}

#[test]
fn envelope_is_closed_symmetric_and_written() {
    let dir = tmp("envelope");
    let sets = vec![
        ParameterSet {
            name: "base".into(),
            config: tiny(300, ""),
        },
        ParameterSet {
            name: "weak".into(),
            config: tiny(300, "cohesion = 2.5e6"),
        },
    ];
    let opts = EnvelopeOptions {
        angles: vec![0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0],
        ..EnvelopeOptions::default()
    };
    let t0 = std::time::Instant::now();
    let study = EnvelopeStudy::new(sets, opts).unwrap();
    let report = run(&study, &dir);
    eprintln!("envelope: {:.1} s", t0.elapsed().as_secs_f64());
    for f in [
        "envelope.csv",
        "envelope.json",
        "envelope.png",
        "envelope.svg",
        "envelope-normalized.png",
        "sweep.json",
        "packing.txt",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    // One shared packing for both sets.
    assert!(!dir.join("packing-1.txt").exists());
    let j = json(&dir.join("envelope.json"));
    assert_eq!(j["sets"].as_array().unwrap().len(), 2);
    let (angles, _) = columns(&dir.join("envelope.csv"), "angle_deg", "peak_stress_Pa");
    assert_eq!(angles.len(), 16);

    for s in &report.sets {
        assert_eq!(s.paths.len(), 8);
        // Every path peaks except, possibly, equibiaxial compression, where
        // this bond law hardens (see the envelope module's doc).
        for p in &s.paths {
            assert!(
                p.reached_peak || p.angle == 225.0,
                "{} θ = {}: {:?}",
                s.name,
                p.angle,
                p.excluded_reason
            );
        }
        assert_eq!(s.complete, s.paths.iter().all(|p| p.reached_peak));
        let fc = s.compressive_strength.unwrap();
        let ft = s.tensile_strength.unwrap();
        assert!(
            fc > 0.0 && ft > 0.0 && ft < fc,
            "{}: f_t {ft}, f_c {fc}",
            s.name
        );
        let r = s
            .biaxial_over_uniaxial
            .or(s.biaxial_over_uniaxial_lower_bound)
            .unwrap();
        assert!(r > 0.5, "{}: f_bc/f_c = {r}", s.name);
        assert_eq!(s.tension_over_compression, Some(ft / fc));
        // One vertex per peaked path; closed only when every path peaked.
        let arcs = envelope_arcs(s, 1e6);
        let peaked = s.paths.iter().filter(|p| p.reached_peak).count();
        let vertices: usize = arcs.iter().map(Vec::len).sum();
        assert_eq!(vertices, peaked + usize::from(s.complete));
        if s.complete {
            assert_eq!(arcs[0].first(), arcs[0].last());
        }
        // The peak stresses lie along the path directions: the sign of σ_xx
        // and σ_yy follows (cos θ, sin θ), and θ = 180° has σ_xx = −f_c.
        for p in &s.paths {
            let (sx, sy) = (p.stress_xx.unwrap(), p.stress_yy.unwrap());
            let (sn, cs) = p.angle.to_radians().sin_cos();
            let tau = p.peak_stress().unwrap();
            assert!(
                (sx - tau * cs).abs() < 0.1 * tau && (sy - tau * sn).abs() < 0.1 * tau,
                "{} θ = {}: σ = ({sx}, {sy}), τ = {tau}",
                s.name,
                p.angle
            );
        }
        let p180 = s.paths.iter().find(|p| p.angle == 180.0).unwrap();
        assert!((p180.stress_xx_over_fc.unwrap() + 1.0).abs() < 0.05);
        // Mirror pairs 0/90, 135/315 and 180/270 (45° and 225° are their own
        // mirrors). Tolerance: a 300-particle cell has ~1000 bonds, and the
        // peak in tension is set by the few weakest bond clusters crossing
        // the loaded face, so peaks along x and y differ by several per cent
        // from sampling alone (the orientation study sees a similar spread);
        // compression, governed by many more bonds, is closer. 15 % flags a
        // real anisotropy (e.g. σ_xx and σ_yy swapped in the control), not
        // the noise.
        assert_eq!(s.mirror_pairs.len(), 3, "{:?}", s.mirror_pairs);
        for m in &s.mirror_pairs {
            assert!(
                m.relative_difference < 0.15,
                "{}: θ = {} vs {}: {}",
                s.name,
                m.angle,
                m.mirror,
                m.relative_difference
            );
        }
    }
    // Lower cohesion: weaker in compression.
    let fc: Vec<f64> = report
        .sets
        .iter()
        .map(|s| s.compressive_strength.unwrap())
        .collect();
    assert!(fc[1] < fc[0], "f_c {fc:?}");
    let svg = std::fs::read_to_string(dir.join("envelope.svg")).unwrap();
    assert!(svg.contains("base") && svg.contains("weak"));
    let mut again = run(&study, &dir);
    // Resumed members keep their summaries, wall time included.
    assert_eq!(again.sets.len(), report.sets.len());
    for (a, b) in again.sets.iter_mut().zip(&report.sets) {
        assert_eq!(a.paths.len(), b.paths.len());
        assert_eq!(a.compressive_strength, b.compressive_strength);
        for (p, q) in a.paths.iter_mut().zip(&b.paths) {
            assert_eq!(p.summary, q.summary, "resume reads the same results");
        }
        assert_eq!(a, b);
    }
}

#[test]
fn size_study_writes_its_outputs_and_the_elastic_branch_is_size_independent() {
    let dir = tmp("size");
    let opts = SizeOptions {
        particles: vec![200, 400],
        ..SizeOptions::default()
    };
    let t0 = std::time::Instant::now();
    let report = run(&SizeStudy::new(tiny(200, ""), opts).unwrap(), &dir);
    eprintln!("size: {:.1} s", t0.elapsed().as_secs_f64());
    for f in [
        "size.csv",
        "size.json",
        "curves.png",
        "curves.svg",
        "fracture-energy.png",
        "sweep.json",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    // n-200, n-400 and one fixed-cell member with 400 smaller particles.
    let names: Vec<&str> = report.results.iter().map(|r| r.member.as_str()).collect();
    assert_eq!(names.len(), 3, "{names:?}");
    assert_eq!(&names[..2], &["n-200", "n-400"]);
    let (a, b, c) = (&report.results[0], &report.results[1], &report.results[2]);
    assert_eq!(c.group, SizeGroup::FixedCell);
    assert_eq!(c.particles, 400);
    // Fixed cell: the edge of n-200; same C/r as n-400.
    let rel = |x: f64, y: f64| (x - y).abs() / y;
    assert!(rel(c.cell_edge.unwrap(), a.cell_edge.unwrap()) < 0.02);
    assert!(rel(c.cell_over_radius.unwrap(), b.cell_over_radius.unwrap()) < 0.02);
    assert!(b.cell_edge.unwrap() > a.cell_edge.unwrap());
    let (particles, _) = columns(
        &dir.join("size.csv"),
        "particles",
        "fracture_energy_J_per_m2",
    );
    assert_eq!(particles, vec![200.0, 400.0, 400.0]);
    for r in &report.results {
        assert!(
            r.excluded_reason.is_none(),
            "{}: {:?}",
            r.member,
            r.excluded_reason
        );
        let (wp, we) = (r.dissipated_at_peak.unwrap(), r.dissipated_at_end.unwrap());
        assert!(we > wp && wp >= 0.0, "{}: {wp} → {we}", r.member);
        let gf = r.fracture_energy.unwrap();
        let c = r.cell_edge.unwrap();
        assert!((gf - (we - wp) / (c * c)).abs() < 1e-6 * gf, "cube: A = C²");
    }
    // The elastic branch: the initial modulus of 200- and 400-particle cells
    // differs only by packing sampling (a few per cent at this size; the
    // elastic study sees similar scatter), so 10 % flags a real size
    // dependence — e.g. a modulus that scaled with r or C.
    let spread = report.initial_modulus_spread.unwrap();
    assert!(spread < 0.1, "initial modulus spread {spread}");
}
