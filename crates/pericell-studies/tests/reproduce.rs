//! A tiny end-to-end reproduction: every image the report references exists.

use pericell_studies::experiment::RunConfig;
use pericell_studies::reproduce::{run_reproduction_with, ReproOptions};
use std::path::Path;

#[test]
fn tiny_reproduction_writes_a_complete_report() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/paper.toml");
    let mut base = RunConfig::load(&root).unwrap();
    base.packing.particles = 200;
    let dir = std::env::temp_dir().join(format!("pericell-repro-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = ReproOptions::tiny();
    let rep =
        run_reproduction_with(&base, &opts, true, &dir, &Default::default(), &mut |_| {}).unwrap();
    assert_eq!(rep.finished.len(), 8, "{:?}", rep.finished);

    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("<title>"));
    let imgs: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    for label in [
        "1a", "1b", "6–7", "8a", "8b", "8c", "9a", "9b", "9c", "10", "5",
    ] {
        assert!(
            html.contains(&format!("<b>Fig. {label}.</b>")),
            "no Fig. {label} in the report"
        );
    }
    assert_eq!(imgs.len(), rep.figures.len());
    for f in &rep.figures {
        assert!(
            imgs.contains(&f.image.as_str()),
            "{} not referenced",
            f.image
        );
    }
    for img in imgs {
        assert!(!img.starts_with('/'), "{img} is not relative");
        let p = dir.join(img);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{} missing or empty", p.display());
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reproduce.json")).unwrap())
            .unwrap();
    assert!(json["numbers"]["packing_fraction"].is_number());
    let _ = std::fs::remove_dir_all(&dir);
}
