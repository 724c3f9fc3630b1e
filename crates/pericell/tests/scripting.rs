//! The scripting features of the command line: `--set`, configs on stdin,
//! `--at`, output levels, `--json` errors, ratio inputs and `pericell
//! batch` (plain and GrainLearning tables).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn pericell() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pericell"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pericell-script-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bundled() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/packing-2000.txt")
}

/// Tension of the bundled cell to 3e-4 at 1e7 steps per unit strain.
fn config(dir: &Path) -> PathBuf {
    let f = dir.join("tension.toml");
    std::fs::write(
        &f,
        format!(
            "version = 1\n[packing]\nfile = \"{}\"\n[loading]\nfinal_strain = 3e-4\n\
             steps_per_unit_strain = 1e7\nstop_fraction = 0\n",
            bundled().display()
        ),
    )
    .unwrap();
    f
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn set_stdin_at_and_output_levels() {
    let d = tmp("run");
    let cfg = config(&d);
    let at = ["--at", "1e-4:3e-4:3", "--outputs", "summary", "--json"];
    let a = pericell()
        .arg("run")
        .arg(&cfg)
        .args(["--set", "model.eps0=1.2e-4", "--set", "model.epsf_ratio=9"])
        .args(at)
        .arg("--out")
        .arg(d.join("a"))
        .output()
        .unwrap();
    let a = json(&a);
    // Only the summary is written.
    let files: Vec<_> = std::fs::read_dir(d.join("a")).unwrap().collect();
    assert!(d.join("a/summary.json").is_file() && !d.join("a/series.csv").exists());
    assert!(files.len() <= 2, "{files:?}");
    let pts = a["at"].as_array().unwrap();
    assert_eq!(pts.len(), 3);
    assert!(pts.iter().all(|p| p["reached"] == true));
    let s1 = pts[0]["state"]["drive_stress"].as_f64().unwrap();
    assert!((pts[0]["state"]["drive_strain"].as_f64().unwrap() - 1e-4).abs() < 1e-9);
    assert!(s1 > 1e6, "{s1}");
    // The same run from stdin, its model written out in full: the same result.
    let text = std::fs::read_to_string(&cfg).unwrap().replace(
        "[loading]",
        "[model]\neps0 = 1.2e-4\nepsf = 1.08e-3\n[loading]",
    );
    let mut child = pericell()
        .args(["run", "-"])
        .args(at)
        .arg("--out")
        .arg(d.join("b"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    let b = json(&child.wait_with_output().unwrap());
    assert_eq!(a["peak_stress"], b["peak_stress"]);
    assert_eq!(a["at"], b["at"]);
    // A point the run never reaches says so.
    let c = pericell()
        .arg("run")
        .arg(&cfg)
        .args([
            "--at",
            "1e-4,5e-4",
            "--outputs",
            "series",
            "--json",
            "--out",
        ])
        .arg(d.join("c"))
        .output()
        .unwrap();
    let c = json(&c);
    assert_eq!(c["at"][1]["reached"], false);
    assert!(c["at"][1]["state"].is_null());
    assert!(d.join("c/series.csv").is_file() && !d.join("c/stress-strain.png").exists());
}

#[test]
fn json_errors_name_the_key_and_file() {
    let d = tmp("errors");
    let cfg = config(&d);
    let out = pericell()
        .arg("run")
        .arg(&cfg)
        .args(["--set", "model.epsf=1e-5", "--json", "--out"])
        .arg(d.join("e"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["error"]["kind"], "config");
    assert_eq!(v["error"]["key"], "model.epsf");
    let out = pericell()
        .args([
            "run", "x.toml", "--set", "nonsense", "--json", "--out", "/tmp/x",
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["error"]["kind"], "usage");
}

#[test]
fn batch_runs_plain_and_grainlearning_tables_and_resumes() {
    let d = tmp("batch");
    let cfg = config(&d);
    let table = d.join("t.csv");
    std::fs::write(&table, "eps0,epsf_ratio\n1e-4,10\n1.2e-4,8\n1e-4,0.5\n").unwrap();
    let run = |out: &str, extra: &[&str]| {
        pericell()
            .arg("batch")
            .arg(&cfg)
            .arg("--table")
            .arg(&table)
            .args(["--jobs", "2", "--json", "--out"])
            .arg(d.join(out))
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run("plain", &[]);
    // One row's ratio is refused: the batch finishes, says so, exits 3.
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["failed"], 1);
    let rows = v["rows"].as_array().unwrap();
    assert!(rows[2]["error"].as_str().unwrap().contains("epsf_ratio"));
    let peak = rows[0]["summary"]["peak_stress"].clone();
    assert!(d.join("plain/row-0000/summary.json").is_file());
    // Again: every finished row is read back, not rerun.
    let again: serde_json::Value = serde_json::from_slice(&run("plain", &[]).stdout).unwrap();
    assert_eq!(again["rows"][0]["summary"]["peak_stress"], peak);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("plain/sweep.json")).unwrap())
            .unwrap();
    assert!(m["members"]
        .as_array()
        .unwrap()
        .iter()
        .all(|x| x["status"] == "resumed"));

    // GrainLearning's table and observation file.
    let samples = d.join("pericell_Iter0_Samples.txt");
    std::fs::write(
        &samples,
        "!OMP_NUM_THREADS description key eps0 epsf \n\
          1 pericell_Iter0_Sample0         0     1.0000000000e-04     1.0000000000e-03 \n\
          1 pericell_Iter0_Sample1         1     1.2000000000e-04     9.0000000000e-04 \n",
    )
    .unwrap();
    let obs = d.join("obs.txt");
    std::fs::write(&obs, "# strain stress\n1e-4 1\n2e-4 2\n3e-4 3\n").unwrap();
    let out = pericell()
        .arg("batch")
        .arg(&cfg)
        .arg("--table")
        .arg(&samples)
        .args([
            "--format",
            "grainlearning",
            "--obs",
            "drive_stress",
            "--out",
        ])
        .arg(d.join("gl"))
        .arg("--at-file")
        .arg(&obs)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sim = std::fs::read_to_string(d.join("gl/pericell_Iter0_Sample1_sim.txt")).unwrap();
    let lines: Vec<&str> = sim.lines().collect();
    assert_eq!(lines[0], "# drive_stress");
    assert_eq!(lines.len(), 4);
    assert!(lines[1..].iter().all(|l| l.parse::<f64>().unwrap() > 0.0));
    let param = std::fs::read_to_string(d.join("gl/pericell_Iter0_Sample1_param.txt")).unwrap();
    assert_eq!(param, "# eps0 epsf\n1.2000000000e-04 9.0000000000e-04\n");
}

/// Runs `pericell ARGS` with `text` on standard input.
fn with_stdin(args: &[&str], out: &Path, text: &str) -> Output {
    let mut child = pericell()
        .args(args)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn a_study_reads_its_config_and_executor_from_standard_input() {
    // A study reads the text twice (run config, then `[executor]`); a pipe
    // gives it once.
    let d = tmp("study-stdin");
    let base = std::fs::read_to_string(config(&d))
        .unwrap()
        .replace("final_strain = 3e-4", "final_strain = 5e-5");
    let args = ["study", "rate", "-", "--rates", "1e6", "--json"];
    let text = format!("{base}[executor]\nkind = \"local\"\n");
    let report = json(&with_stdin(&args, &d.join("a"), &text));
    assert_eq!(report["results"][0]["member"], "rate-1e6", "{report}");
    // The section is read from the piped text, and checked.
    let bad = with_stdin(
        &args,
        &d.join("b"),
        &format!("{base}[executor]\nmax_running = 0\n"),
    );
    assert_eq!(bad.status.code(), Some(1));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("executor.max_running"), "{err}");
}
