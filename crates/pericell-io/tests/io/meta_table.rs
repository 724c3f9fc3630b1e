use crate::TempDir;
use pericell_core::{Packing, PeriodicCell, Vec3};
use pericell_io::{
    meta_path, read_meta, write_json, write_meta, IoError, PackingMeta, TableWriter,
};
use std::path::Path;

fn sample_meta() -> PackingMeta {
    PackingMeta {
        version: pericell_io::META_VERSION,
        generator: "pericell".into(),
        generator_version: "0.1.0".into(),
        seed: u64::MAX - 3,
        particles: 1000,
        radius: 1e-3,
        polydispersity: 0.1,
        packing_fraction: 0.1 + 0.2,
        mean_overlap: 2.0e-4,
        max_overlap: 1.7e-3,
        seconds: 12.5,
        created: 1_700_000_000,
        report: Some(serde_json::json!({"compaction_steps": 1234, "unbalanced": 1e-5})),
    }
}

#[test]
fn meta_path_sits_beside_the_packing() {
    assert_eq!(meta_path("runs/p1.spheres"), Path::new("runs/p1.meta.json"));
    assert_eq!(meta_path("p"), Path::new("p.meta.json"));
    assert_eq!(meta_path("a.b.txt"), Path::new("a.b.meta.json"));
}

#[test]
fn meta_round_trip() {
    let dir = TempDir::new("meta");
    let packing = dir.join("p.spheres");
    let m = sample_meta();
    write_meta(&packing, &m).unwrap();
    assert!(dir.join("p.meta.json").exists());
    assert_eq!(read_meta(&packing).unwrap(), Some(m.clone()));
    // Without a report the key is left out and reads back as None.
    let m2 = PackingMeta { report: None, ..m };
    write_meta(&packing, &m2).unwrap();
    let text = std::fs::read_to_string(dir.join("p.meta.json")).unwrap();
    assert!(!text.contains("report"));
    assert_eq!(read_meta(&packing).unwrap(), Some(m2));
}

#[test]
fn meta_is_optional_and_bad_meta_is_reported() {
    let dir = TempDir::new("meta-bad");
    let packing = dir.join("q.spheres");
    assert_eq!(read_meta(&packing).unwrap(), None);
    std::fs::write(dir.join("q.meta.json"), "{\"generator\": 3}").unwrap();
    let e = read_meta(&packing).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, IoError::Json { .. }));
    assert!(
        msg.contains("q.meta.json") && msg.contains("delete it"),
        "{msg}"
    );
}

#[test]
fn meta_for_packing_measures_it() {
    let cell = PeriodicCell::cube(10.0).unwrap();
    let p = Packing::new(
        cell,
        vec![Vec3::new(1.0, 1.0, 1.0), Vec3::new(2.9, 1.0, 1.0)],
        vec![1.0, 1.0],
    )
    .unwrap();
    let m = PackingMeta::for_packing(&p, "test", "1", 5, 0.0, 0.5).unwrap();
    assert_eq!(m.particles, 2);
    assert_eq!(m.radius, 1.0);
    assert!((m.max_overlap - 0.1).abs() < 1e-12);
    assert!((m.packing_fraction - p.packing_fraction()).abs() == 0.0);
    assert!(m.created > 1_600_000_000);
}

#[test]
fn table_rows_are_on_disk_while_the_writer_lives() {
    let dir = TempDir::new("table");
    let f = dir.join("sub/curve.csv");
    let mut t = TableWriter::create(&f, &["strain", "stress_Pa"]).unwrap();
    assert_eq!(std::fs::read_to_string(&f).unwrap(), "strain,stress_Pa\n");
    t.write_row(&[1e-5, 0.1 + 0.2]).unwrap();
    t.write_row(&[2e-5, f64::NAN]).unwrap();
    let text = std::fs::read_to_string(&f).unwrap();
    assert_eq!(
        text,
        "strain,stress_Pa\n1e-5,0.30000000000000004\n2e-5,NaN\n"
    );
    t.write_record(&["label, with comma".to_string(), "3".to_string()])
        .unwrap();
    t.write_record(&["plain", "4"]).unwrap();
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(
        text.ends_with("\"label, with comma\",3\nplain,4\n"),
        "{text}"
    );
    assert_eq!(t.rows(), 4);
    // Numbers read back exactly with the csv crate.
    let mut r = csv::Reader::from_path(&f).unwrap();
    let first = r.records().next().unwrap().unwrap();
    assert_eq!(first[1].parse::<f64>().unwrap(), 0.1 + 0.2);
    drop(t);
}

#[test]
fn table_refuses_rows_of_the_wrong_length() {
    let dir = TempDir::new("table-len");
    let f = dir.join("t.csv");
    let mut t = TableWriter::create(&f, &["a", "b", "c"]).unwrap();
    let e = t.write_row(&[1.0, 2.0]).unwrap_err();
    assert!(
        e.to_string()
            .contains("a row has 2 values but the header has 3 columns"),
        "{e}"
    );
    assert_eq!(t.rows(), 0);
}

#[test]
fn json_is_written_atomically() {
    let dir = TempDir::new("json");
    let f = dir.join("result.json");
    write_json(&f, &sample_meta()).unwrap();
    write_json(&f, &serde_json::json!({"E": 3.0e10, "nu": 0.2})).unwrap();
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
    assert_eq!(v["nu"], 0.2);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        names,
        vec![std::ffi::OsString::from("result.json")],
        "temp file left behind"
    );
}
