//! The config and targets parsers on any input: `Ok` or an error whose
//! message is one line naming the file — never a panic. The corpus in
//! `tests/corpus/` holds hostile inputs found by hand (replayed every run);
//! proptest adds arbitrary text and random edits of valid files.

use pericell_studies::{calibrate::TargetsFile, experiment::RunConfig};
use proptest::prelude::*;
use std::path::Path;

const CONFIG: &str = "version = 1\n[packing]\nparticles = 300\nseed = 2\n[model]\n\
                      interaction_ratio = 1.5\neps0 = 1e-4\nepsf = 1e-3\n[loading]\n\
                      preset = \"uniaxial-tension\"\nfinal_strain = 1e-3\n[output]\nevery = 10\n";

const TARGETS: &str = "version = 1\n[targets]\nyoung = { value = 30e9 }\n\
                       poisson = { value = 0.2, tolerance = 0.01 }\n\
                       tensile_strength = { value = 3e6 }\n\
                       compressive_strength = { value = 30e6 }\n\
                       fracture_energy = { value = 100 }\n[model]\nparticles = 500\n";

/// Parses `text` both ways; errors must be one line and name the file.
fn parse_all(text: &str) {
    let path = Path::new("fuzz.toml");
    for message in [
        RunConfig::parse(text, path).err().map(|e| e.to_string()),
        TargetsFile::parse(text, path).err().map(|e| e.to_string()),
    ]
    .into_iter()
    .flatten()
    {
        assert!(!message.contains('\n'), "{message}");
        assert!(message.starts_with("fuzz.toml"), "{message}");
        assert!(message.len() < 1000, "{} characters", message.len());
    }
}

#[test]
fn the_corpus_parses_or_is_refused() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut n = 0;
    for dir in ["configs", "targets"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let bytes = std::fs::read(entry.unwrap().path()).unwrap();
            parse_all(&String::from_utf8_lossy(&bytes));
            n += 1;
        }
    }
    assert!(n >= 20, "corpus of {n} files");
    parse_all(CONFIG);
    assert!(RunConfig::parse(CONFIG, Path::new("c.toml")).is_ok());
    assert!(TargetsFile::parse(TARGETS, Path::new("t.toml")).is_ok());
}

/// A valid file with one line replaced by `line`.
fn edited(base: &str, at: usize, line: &str) -> String {
    let mut lines: Vec<&str> = base.lines().collect();
    let k = at % lines.len();
    lines[k] = line;
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn any_text_is_parsed_or_refused(text in ".{0,400}") {
        parse_all(&text);
    }

    #[test]
    fn any_bytes_are_parsed_or_refused(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        parse_all(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn edited_files_are_parsed_or_refused(
        at in 0usize..20,
        key in "[a-z_.]{1,20}",
        value in prop_oneof![
            Just("nan".to_string()), Just("-inf".to_string()), Just("1e308".to_string()),
            Just("-1".to_string()), Just("0".to_string()), Just("\"x\"".to_string()),
            Just("[]".to_string()), Just("{}".to_string()), "-?[0-9]{1,25}(\\.[0-9]{1,5})?(e-?[0-9]{1,3})?",
        ],
    ) {
        let line = format!("{key} = {value}");
        parse_all(&edited(CONFIG, at, &line));
        parse_all(&edited(TARGETS, at, &line));
    }
}
