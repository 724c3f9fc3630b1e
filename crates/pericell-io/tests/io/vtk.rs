use crate::TempDir;
use pericell_core::{Mat3, PeriodicCell, Vec3};
use pericell_io::{write_bonds, write_cell_box, write_collection, write_particles, IoError};

/// The text between `<DataArray ... Name="name" ...>` and `</DataArray>`.
fn array<'a>(xml: &'a str, name: &str) -> &'a str {
    let key = format!("Name=\"{name}\"");
    let start = xml.find(&key).unwrap_or_else(|| panic!("no array {name}"));
    let body = &xml[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</DataArray>").unwrap();
    &body[open..close]
}

fn numbers(xml: &str, name: &str) -> Vec<f64> {
    array(xml, name)
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect()
}

fn piece_counts(xml: &str) -> (usize, usize) {
    let get = |key: &str| {
        let s = &xml[xml.find(key).unwrap() + key.len()..];
        s[..s.find('"').unwrap()].parse().unwrap()
    };
    (get("NumberOfPoints=\""), get("NumberOfCells=\""))
}

fn check_xml_shape(xml: &str) {
    assert!(xml.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\""));
    assert!(xml.trim_end().ends_with("</VTKFile>"));
    assert_eq!(
        xml.matches("<DataArray").count(),
        xml.matches("</DataArray>").count()
    );
    assert_eq!(xml.matches("<Piece").count(), 1);
}

#[test]
fn particles_with_radius_and_fields() {
    let dir = TempDir::new("vtk-particles");
    let f = dir.join("particles.vtu");
    let pos = vec![
        Vec3::new(0.1, 0.2, 0.3),
        Vec3::new(1.0 / 3.0, -0.0, 2.5e-7),
        Vec3::new(9.0, 8.0, 7.0),
    ];
    let radii = [0.5, 0.25, 0.125];
    let damage = [0.0, 0.5, 1.0];
    write_particles(&f, &pos, &radii, &[("damage", &damage)]).unwrap();
    let xml = std::fs::read_to_string(&f).unwrap();
    check_xml_shape(&xml);
    assert_eq!(piece_counts(&xml), (3, 3));
    assert_eq!(numbers(&xml, "radius"), radii);
    assert_eq!(numbers(&xml, "damage"), damage);
    assert_eq!(numbers(&xml, "types"), vec![1.0; 3]);
    assert_eq!(numbers(&xml, "offsets"), vec![1.0, 2.0, 3.0]);
    let pts = numbers(&xml, "Points");
    assert_eq!(pts.len(), 9);
    for (k, p) in pos.iter().enumerate() {
        for d in 0..3 {
            assert_eq!(pts[3 * k + d].to_bits(), p[d].to_bits());
        }
    }
}

#[test]
fn particle_arrays_must_match() {
    let dir = TempDir::new("vtk-bad");
    let f = dir.join("p.vtu");
    let pos = vec![Vec3::zeros(); 2];
    let e = write_particles(&f, &pos, &[1.0], &[]).unwrap_err();
    assert!(matches!(e, IoError::InvalidData { .. }));
    assert!(
        e.to_string()
            .contains("`radii` has 1 values but there are 2 particles"),
        "{e}"
    );
    let e = write_particles(
        &f,
        &pos,
        &[1.0, 1.0],
        &[("d", &[1.0, 2.0]), ("d", &[1.0, 2.0])],
    );
    assert!(e.unwrap_err().to_string().contains("used twice"));
    let e = write_particles(&f, &pos, &[1.0, 1.0], &[("damage", &[1.0])]);
    assert!(e.unwrap_err().to_string().contains("`damage` has 1 values"));
    assert!(!f.exists());
}

#[test]
fn bonds_as_lines_with_cell_data() {
    let dir = TempDir::new("vtk-bonds");
    let f = dir.join("bonds.vtu");
    let segs = vec![
        (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0)),
        (Vec3::new(0.9, 0.5, 0.5), Vec3::new(1.2, 0.5, 0.5)),
    ];
    let damage = [0.1, 0.9];
    let broken = [0.0, 1.0];
    write_bonds(&f, &segs, &[("damage", &damage), ("broken", &broken)]).unwrap();
    let xml = std::fs::read_to_string(&f).unwrap();
    check_xml_shape(&xml);
    assert_eq!(piece_counts(&xml), (4, 2));
    assert!(xml.contains("<CellData Scalars=\"damage\">"));
    assert!(!xml.contains("<PointData"));
    assert_eq!(numbers(&xml, "connectivity"), vec![0.0, 1.0, 2.0, 3.0]);
    assert_eq!(numbers(&xml, "offsets"), vec![2.0, 4.0]);
    assert_eq!(numbers(&xml, "types"), vec![3.0, 3.0]);
    assert_eq!(numbers(&xml, "broken"), broken);
    assert_eq!(numbers(&xml, "Points")[9], 1.2);
    let e = write_bonds(&f, &segs, &[("damage", &[1.0])]).unwrap_err();
    assert!(e.to_string().contains("there are 2 bonds"), "{e}");
    // No bonds at all is a valid (empty) grid.
    write_bonds(dir.join("none.vtu"), &[], &[]).unwrap();
    let xml = std::fs::read_to_string(dir.join("none.vtu")).unwrap();
    assert_eq!(piece_counts(&xml), (0, 0));
}

#[test]
fn cell_box_is_one_hexahedron() {
    let dir = TempDir::new("vtk-box");
    let f = dir.join("cell.vtu");
    let h = Mat3::new(2.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0);
    let cell = PeriodicCell::new(h).unwrap();
    write_cell_box(&f, &cell).unwrap();
    let xml = std::fs::read_to_string(&f).unwrap();
    check_xml_shape(&xml);
    assert_eq!(piece_counts(&xml), (8, 1));
    assert_eq!(numbers(&xml, "types"), vec![12.0]);
    assert_eq!(
        numbers(&xml, "connectivity"),
        (0..8).map(f64::from).collect::<Vec<_>>()
    );
    let pts = numbers(&xml, "Points");
    // Corner 6 is a + b + c.
    assert_eq!(&pts[18..21], &[2.5, 1.0, 3.0]);
    assert_eq!(numbers(&xml, "volume"), vec![6.0]);
}

#[test]
fn collection_lists_time_steps_and_parts() {
    let dir = TempDir::new("vtk-pvd");
    let f = dir.join("run.pvd");
    write_collection(
        &f,
        &[
            (0.0, "particles_0.vtu"),
            (0.0, "bonds_0.vtu"),
            (1e-3, "particles_1.vtu"),
            (1e-3, "a&b.vtu"),
        ],
    )
    .unwrap();
    let xml = std::fs::read_to_string(&f).unwrap();
    assert!(xml.contains("<VTKFile type=\"Collection\""));
    assert_eq!(xml.matches("<DataSet ").count(), 4);
    assert!(xml.contains("timestep=\"0\" group=\"\" part=\"0\" file=\"particles_0.vtu\""));
    assert!(xml.contains("timestep=\"0\" group=\"\" part=\"1\" file=\"bonds_0.vtu\""));
    assert!(xml.contains("timestep=\"0.001\" group=\"\" part=\"0\" file=\"particles_1.vtu\""));
    assert!(xml.contains("part=\"1\" file=\"a&amp;b.vtu\""));
    assert!(write_collection(&f, &[(f64::NAN, "x.vtu")]).is_err());
}
