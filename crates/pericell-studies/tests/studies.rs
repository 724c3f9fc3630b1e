//! Sweeps and the orientation study on tiny cells (N = 300, a coarse rate):
//! structural tests of the outputs, resume equality and the angle
//! independence of the elastic response.

use pericell_io::{read_table, BondPoint};
use pericell_studies::{
    experiment::RunConfig,
    studies::orientation::{OrientationOptions, OrientationReport, OrientationStudy},
    studies::{run_study, StudyProgress},
    sweep::{run_sweep, MemberStatus, SweepManifest, SweepMember, SweepOptions},
};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pericell-studies-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Tension of a generated N = 300 cell, 2e6 steps per unit strain (coarse,
/// fine for structure and elasticity), stopping at 20 % of the peak.
fn tiny_tension() -> RunConfig {
    RunConfig::parse(
        "version = 1\n[packing]\nparticles = 300\nseed = 7\n\
         [loading]\npreset = \"uniaxial-tension\"\nfinal_strain = 2e-3\n\
         steps_per_unit_strain = 2e6\nstop_fraction = 0.2\n\
         [output]\nevery = 20\nplot = false\n",
        Path::new("tiny.toml"),
    )
    .unwrap()
}

/// The orientation study of `base` with `opts`, into `dir`; the progress
/// of its sweep as `(done, total)`.
fn orientation(
    base: RunConfig,
    opts: OrientationOptions,
    dir: &Path,
    calls: &mut Vec<(usize, usize)>,
) -> OrientationReport {
    let study = OrientationStudy::new(base, opts).unwrap();
    run_study(&study, dir, &SweepOptions::default(), &mut |p| {
        if let StudyProgress::Members(m) = p {
            calls.push((m.done, m.total))
        }
    })
    .unwrap()
    .report
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn orientation_study_on_several_packings_tests_its_choice() {
    let dir = tmp("orientation-seeds");
    let opts = OrientationOptions {
        angles: vec![0.0, 45.0],
        seeds: vec![7, 8],
        crack_views: vec![],
        ..OrientationOptions::default()
    };
    let report = orientation(tiny_tension(), opts, &dir, &mut Vec::new());
    assert_eq!(report.results.len(), 4);
    assert_eq!(report.seeds, vec![7, 8]);
    assert_eq!(report.angles.len(), 2);
    assert_eq!(report.t_quantile, Some(12.706));
    assert_eq!(report.chosen_per_packing.len(), 2);
    for f in ["seed-7-theta-0", "seed-8-theta-45"] {
        assert!(dir.join(f).join("summary.json").is_file(), "missing {f}");
    }
    let m: SweepManifest = serde_json::from_value(json(&dir.join("sweep.json"))).unwrap();
    assert_eq!(m.packings.len(), 2, "one packing per seed");
    // The per-angle means are the means of the runs.
    for a in report.angles.iter().filter(|a| a.included) {
        let runs: Vec<f64> = report
            .results
            .iter()
            .filter(|r| r.angle == a.angle)
            .map(|r| r.summary.as_ref().unwrap().dissipated_energy_density)
            .collect();
        let mean = runs.iter().sum::<f64>() / runs.len() as f64;
        assert!((a.dissipated_mean.unwrap() / mean - 1.0).abs() < 1e-12);
    }
    // With two packings there is a verdict whenever there is a choice.
    assert_eq!(report.significant.is_some(), report.chosen.is_some());
    // A file packing cannot be reseeded.
    let mut filed = tiny_tension();
    filed.packing.file = Some("packing.txt".into());
    let opts = OrientationOptions {
        seeds: vec![1, 2],
        ..OrientationOptions::default()
    };
    assert!(OrientationStudy::new(filed, opts).is_err());
}

#[test]
fn orientation_study_writes_its_outputs_and_picks_an_included_angle() {
    let dir = tmp("orientation");
    let opts = OrientationOptions {
        angles: vec![0.0, 45.0],
        ..OrientationOptions::default()
    };
    let mut calls = Vec::new();
    let t0 = std::time::Instant::now();
    let report = orientation(tiny_tension(), opts, &dir, &mut calls);
    eprintln!("study: {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(calls.first(), Some(&(0, 2)));
    assert_eq!(calls.last(), Some(&(2, 2)));
    assert_eq!(report.results.len(), 2);
    assert_eq!(report.drop, 0.2);
    for f in [
        "orientation.csv",
        "orientation-angles.csv",
        "orientation.json",
        "curves.png",
        "curves.svg",
        "measure.png",
        "sweep.json",
        "packing.txt",
        "cracks-theta-0.png",
        "cracks-theta-45.png",
        "theta-0/summary.json",
        "theta-45/series.csv",
        "theta-45/end-bonds.vtu",
        "theta-45/end-bonds.csv",
    ] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    // CSV: a header and one row per angle.
    let csv = std::fs::read_to_string(dir.join("orientation.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "angle_deg,seed,peak_stress_Pa,peak_strain,strain_at_50_post_peak,\
         strain_at_20_post_peak,dissipated_energy_density_J_per_m3,energy_balance_error,steps,\
         stop,included"
    );
    assert_eq!(lines.len(), 3);
    assert!(lines[1].starts_with("0,") && lines[2].starts_with("45,"));
    // JSON: the report as returned.
    let j = json(&dir.join("orientation.json"));
    assert_eq!(j["results"].as_array().unwrap().len(), 2);
    assert_eq!(j["drop"], 0.2);
    let included: Vec<_> = report.results.iter().filter(|r| r.included).collect();
    match &report.chosen {
        Some(c) => {
            let best = included
                .iter()
                .map(|r| r.summary.as_ref().unwrap().dissipated_energy_density)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(c.dissipated_energy_density, best);
            assert!(included.iter().any(|r| r.angle == c.angle));
            assert_eq!(j["chosen"]["angle"], c.angle);
        }
        None => assert!(included.is_empty()),
    }
    for r in &report.results {
        assert_eq!(r.included, r.excluded_reason.is_none());
        assert!(r.summary.as_ref().unwrap().peak_stress > 0.0);
    }
    // Both members ran on the one shared packing.
    let m: SweepManifest = serde_json::from_value(json(&dir.join("sweep.json"))).unwrap();
    assert_eq!(m.packings.len(), 1);
    assert_eq!(m.packings[0].seed, 7);
    assert!(m
        .members
        .iter()
        .all(|x| x.packing_seed == Some(7) && x.status == MemberStatus::Done));
    // The end bonds table has one row per bond.
    let s = json(&dir.join("theta-0/summary.json"));
    let points: Vec<BondPoint> = read_table(dir.join("theta-0/end-bonds.csv")).unwrap();
    assert_eq!(points.len() as u64, s["bonds"].as_u64().unwrap());
    // Elastic response independent of the angle (paper §5: the pre-peak
    // branch is the same for all orientations).
    let e: Vec<f64> = report
        .results
        .iter()
        .map(|r| r.summary.as_ref().unwrap().initial_modulus)
        .collect();
    eprintln!("initial moduli {e:?}");
    let spread = (e[0] - e[1]).abs() / e[0];
    assert!(
        spread < 0.02,
        "initial modulus differs by {spread:.3}: {e:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resumed_sweep_equals_the_uninterrupted_one() {
    let dir = tmp("resume");
    let members: Vec<SweepMember> = [0.0, 30.0]
        .iter()
        .map(|&a| {
            let mut config = tiny_tension();
            config.loading.orientation = a;
            config.loading.final_strain = 3e-4;
            config.output.vtk = false;
            SweepMember {
                name: format!("m{a}"),
                config,
            }
        })
        .collect();
    let opts = SweepOptions::default();
    let t0 = std::time::Instant::now();
    let first = run_sweep(&members, &dir, &opts, &mut |_| {}).unwrap();
    eprintln!("sweep: {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(first.manifest.executor, "local");
    std::fs::remove_dir_all(dir.join("m30")).unwrap();
    let second = run_sweep(&members, &dir, &opts, &mut |_| {}).unwrap();
    let status: Vec<_> = second.members.iter().map(|m| m.status).collect();
    assert_eq!(status, [MemberStatus::Resumed, MemberStatus::Done]);
    for (a, b) in first.members.iter().zip(&second.members) {
        let mut a = serde_json::to_value(a.outcome.as_ref().unwrap()).unwrap();
        let mut b = serde_json::to_value(b.outcome.as_ref().unwrap()).unwrap();
        for v in [&mut a, &mut b] {
            v.as_object_mut().unwrap().remove("seconds");
        }
        assert_eq!(a, b);
    }
    // A finished member rerun with another config is refused.
    let mut changed = members.clone();
    let mut micro = changed[0].config.model.law.micro();
    micro.eps0 *= 2.0;
    changed[0].config.model.law = changed[0].config.model.law.with_micro(&micro);
    let err = run_sweep(&changed, &dir, &opts, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("different config"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_member_names_are_refused() {
    let dir = tmp("names");
    let m = |name: &str| SweepMember {
        name: name.into(),
        config: tiny_tension(),
    };
    for bad in [
        vec![m("a/b")],
        vec![m("")],
        vec![m("x"), m("x")],
        vec![m("..")],
    ] {
        let e = run_sweep(&bad, &dir, &SweepOptions::default(), &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("invalid sweep"), "{e}");
    }
}

#[test]
fn an_angle_that_never_reaches_the_drop_is_excluded() {
    let dir = tmp("excluded");
    let mut base = tiny_tension();
    // The peak of this cell is near 2.6e-4; it cannot fall to 20 % by 3e-4.
    base.loading.final_strain = 3e-4;
    let opts = OrientationOptions {
        angles: vec![15.0],
        crack_views: vec![],
        ..OrientationOptions::default()
    };
    let report = orientation(base, opts, &dir, &mut Vec::new());
    assert!(report.chosen.is_none());
    assert_eq!(report.excluded, [15.0]);
    let reason = report.results[0].excluded_reason.as_deref().unwrap();
    assert!(reason.contains("final_strain"), "{reason}");
    // A single member runs alone, with all threads for its inner loops.
    let m: SweepManifest = serde_json::from_value(json(&dir.join("sweep.json"))).unwrap();
    assert_eq!(m.members.len(), 1);
    assert!(!pericell_studies::sweep::Local::default().runs_in_parallel(1));
    let _ = std::fs::remove_dir_all(&dir);
}
