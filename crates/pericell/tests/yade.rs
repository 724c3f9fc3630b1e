//! pericell's YADE mode against YADE itself (Debian's `yade` 2023.02a):
//! small cells exported with `pericell export yade`, run in YADE, compared
//! with `pericell compare`. Run alone with `cargo test -p pericell --test
//! yade`. Without `yade` on the PATH the tests say so and pass, unless
//! `PERICELL_REQUIRE_YADE=1` (set by CI) makes them fail.

use std::path::{Path, PathBuf};
use std::process::Command;

fn pericell() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pericell"))
}

/// Whether YADE runs here; panics when CI requires it and it does not.
pub fn yade_here() -> bool {
    let ok = Command::new("yade")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var("PERICELL_REQUIRE_YADE").as_deref() != Ok("1"),
            "PERICELL_REQUIRE_YADE=1 but `yade` does not run (apt-get install yade)"
        );
        eprintln!("skipped: no YADE here (apt-get install yade to run the YADE cross-checks)");
    }
    ok
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pericell-yade-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A YADE-mode run of a generated 400-sphere cell.
fn config(dir: &Path, loading: &str) -> PathBuf {
    let f = dir.join("cell.toml");
    std::fs::write(
        &f,
        format!(
            "version = 1\n[packing]\nparticles = 400\nseed = 7\nradius = 1e-3\n\
             [model]\nlaw = \"yade-cpm\"\ninteraction_ratio = 1.5\nyoung = 30e9\npoisson = 0.2\n\
             frictionAngle = 0.5236\nsigmaT = 5e6\nepsCrackOnset = 1e-4\nrelDuctility = 10\n\
             damLaw = 0\n[loading]\n{loading}\n[output]\nevery = 50\nvtk = false\nplot = false\n"
        ),
    )
    .unwrap();
    f
}

fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{:?}: {}{}",
        c,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs `cfg` in pericell and in YADE; the comparison (A pericell, B YADE).
fn both(dir: &Path, cfg: &Path) -> serde_json::Value {
    ok(pericell()
        .arg("run")
        .arg(cfg)
        .arg("--out")
        .arg(dir.join("pericell")));
    ok(pericell()
        .args(["export", "yade"])
        .arg(cfg)
        .arg("--out")
        .arg(dir.join("yade")));
    ok(Command::new("yade")
        .args(["-n", "-x"])
        .arg(dir.join("yade/run.py")));
    let out = ok(pericell()
        .arg("compare")
        .arg(dir.join("pericell/series.csv"))
        .arg(dir.join("yade/series.csv"))
        .arg("--json"));
    serde_json::from_str(&out).unwrap()
}

fn diff(c: &serde_json::Value, measure: &str) -> f64 {
    c["differences"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["measure"] == measure)
        .and_then(|d| d["difference"].as_f64())
        .unwrap_or_else(|| panic!("{measure} missing: {c}"))
}

#[test]
fn tension_matches_yade() {
    if !yade_here() {
        return;
    }
    let d = tmp("tension");
    let cfg = config(
        &d,
        "preset = \"uniaxial-tension\"\nfinal_strain = 1e-3\nsteps_per_unit_strain = 2e7\n\
         stop_fraction = 0.3",
    );
    let c = both(&d, &cfg);
    let say = |m: &str| format!("{m}: {}", serde_json::to_string_pretty(&c).unwrap());
    assert!(
        diff(&c, "initial_modulus_Pa").abs() < 0.005,
        "{}",
        say("modulus")
    );
    assert!(diff(&c, "poisson").abs() < 0.005, "{}", say("poisson"));
    assert!(diff(&c, "peak_Pa").abs() < 0.02, "{}", say("peak"));
    assert!(
        diff(&c, "peak_strain").abs() < 0.03,
        "{}",
        say("peak strain")
    );
    assert!(
        diff(&c, "broken_at_50").abs() < 0.2,
        "{}",
        say("deleted bonds")
    );
}

#[test]
fn compression_peak_matches_yade() {
    if !yade_here() {
        return;
    }
    let d = tmp("compression");
    let cfg = config(
        &d,
        "preset = \"uniaxial-compression\"\nfinal_strain = 8e-3\nsteps_per_unit_strain = 5e6\n\
         stop_fraction = 0.7",
    );
    let c = both(&d, &cfg);
    let say = serde_json::to_string_pretty(&c).unwrap();
    assert!(diff(&c, "peak_Pa").abs() < 0.03, "{say}");
    assert!(diff(&c, "initial_modulus_Pa").abs() < 0.005, "{say}");
}
