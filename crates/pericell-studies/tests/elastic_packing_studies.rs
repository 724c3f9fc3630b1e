//! Small end-to-end versions of the elastic and packing studies.

use pericell_core::{generate_packing, PackingSpec};
use pericell_studies::studies::{
    elastic::{ElasticStudy, ElasticStudyOptions},
    packing::{PackingStudy, PackingStudyOptions},
    run_study,
};

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("pericell-es-{}-{name}", std::process::id()))
}

#[test]
fn elastic_study_agrees_across_methods_and_angles() {
    let spec = PackingSpec {
        particles: 300,
        radius: 1e-3,
        polydispersity: 0.0,
        seed: 4,
    };
    let (packing, _) = generate_packing(&spec, &Default::default(), &mut |_| {}).unwrap();
    let opts = ElasticStudyOptions {
        interaction_ratios: vec![1.5],
        shear_ratios: vec![0.0, 0.5],
        dynamic_shear_ratios: vec![0.5],
        rotations: vec![0.0, 30.0, 60.0],
        ..Default::default()
    };
    let dir = tmp("elastic");
    let study = ElasticStudy::new(packing, opts).unwrap();
    let r = run_study(&study, &dir, &Default::default(), &mut |_| {})
        .unwrap()
        .report;
    let get = |m: &str, a: f64| {
        r.rows
            .iter()
            .find(|x| x.method == m && x.shear_ratio == a)
            .unwrap()
            .clone()
    };
    for a in [0.0, 0.5] {
        assert!(get("static", a).e_over_eb < get("affine", a).e_over_eb);
        assert!((get("affine", a).e_over_eb / get("isotropic", a).e_over_eb - 1.0).abs() < 1e-9);
    }
    let (s, d) = (get("static", 0.5), get("dynamic", 0.5));
    assert!((d.e_over_eb / s.e_over_eb - 1.0).abs() < 5e-3);
    assert!((d.nu - s.nu).abs() < 2e-3);
    // The isotropic part is invariant under rotation; E along x varies only
    // by the (small-cell) anisotropy.
    let iso: Vec<f64> = r.isotropy.iter().map(|x| x.e_over_eb).collect();
    assert!(iso.iter().all(|e| (e / iso[0] - 1.0).abs() < 1e-6));
    assert!(r.isotropy_spread < 0.1, "spread {}", r.isotropy_spread);
    for f in [
        "elastic.csv",
        "isotropy.csv",
        "elastic.json",
        "fig6-7.png",
        "fig6-7.svg",
        "isotropy.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
}

#[test]
fn packing_study_writes_fig1_and_statistics() {
    let opts = PackingStudyOptions {
        particles: vec![100, 200],
        seeds: 2,
        ..Default::default()
    };
    let dir = tmp("packing");
    let study = PackingStudy::new(opts).unwrap();
    let r = run_study(&study, &dir, &Default::default(), &mut |_| {})
        .unwrap()
        .report;
    assert_eq!(r.rows.len(), 4);
    assert_eq!(r.stats.len(), 2);
    assert!(r.stats.iter().all(|s| s.mean > 0.58 && s.std >= 0.0));
    assert!(r.direction_density.iter().all(|d| d.len() == 10));
    for f in [
        "packing.csv",
        "packing.json",
        "fig1a.png",
        "fig1b.svg",
        "packings/packing-n200-s2.txt",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
}
