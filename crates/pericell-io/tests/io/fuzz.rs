//! The packing reader on any input: a packing or an error naming the file
//! and line — never a panic. The corpus in `tests/corpus/` is replayed;
//! proptest adds arbitrary text and random edits of a valid file.

use pericell_io::parse_spherepack;
use proptest::prelude::*;
use std::path::Path;

const VALID: &str = "##PERIODIC:: 1 1 1\n0.1 0.1 0.1 0.1\n0.5 0.5 0.5 0.1\n0.2 0.7 0.3 0.12\n";

fn parse(text: &str) {
    if let Err(e) = parse_spherepack(text, Path::new("fuzz.txt")) {
        let m = e.to_string();
        assert!(
            m.starts_with("fuzz.txt") || m.starts_with("`fuzz.txt`"),
            "{m}"
        );
        assert!(!m.contains('\n'), "{m}");
    }
}

#[test]
fn the_corpus_parses_or_is_refused() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut n = 0;
    for entry in std::fs::read_dir(root).unwrap() {
        parse(&String::from_utf8_lossy(
            &std::fs::read(entry.unwrap().path()).unwrap(),
        ));
        n += 1;
    }
    assert!(n >= 10, "corpus of {n} files");
    assert!(parse_spherepack(VALID, Path::new("v.txt")).is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn any_text_is_read_or_refused(text in "(##PERIODIC::)?[-0-9e. \\n#a-z]{0,300}") {
        parse(&text);
    }

    #[test]
    fn edited_files_are_read_or_refused(
        at in 0usize..4,
        line in "[-+0-9eE. ]{0,40}|##PERIODIC::[-0-9e. ]{0,30}|##USER-DATA:: pericell-cell[-0-9e. ]{0,60}",
    ) {
        let mut lines: Vec<&str> = VALID.lines().collect();
        lines[at] = &line;
        parse(&lines.join("\n"));
    }
}
