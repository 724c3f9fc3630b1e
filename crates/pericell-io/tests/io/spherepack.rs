use crate::{lcg, TempDir};
use pericell_core::{Mat3, Packing, PeriodicCell, Vec3};
use pericell_io::{
    parse_spherepack, read_spherepack, render_spherepack, write_spherepack,
    write_spherepack_for_yade, IoError, SpherePackProblem,
};
use std::path::Path;

/// A random cloud of `n` spheres, none closer to another than the reader
/// accepts (0.5 of the radii's sum, through the periodic boundary).
fn packing(cell: PeriodicCell, n: usize, seed: u64) -> Packing {
    let mut s = seed;
    let mut frac: Vec<Vec3> = Vec::new();
    let mut rad: Vec<f64> = Vec::new();
    while frac.len() < n {
        let f = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s));
        let r = 0.05 + 0.1 * lcg(&mut s);
        let far = frac.iter().zip(&rad).all(|(g, q)| {
            let d = (f - g).map(|x| x - x.round());
            cell.to_cartesian(&d).norm() > 0.6 * (r + q)
        });
        if far {
            frac.push(f);
            rad.push(r);
        }
    }
    let pos = frac.iter().map(|f| cell.to_cartesian(f)).collect();
    Packing::new(cell, pos, rad).unwrap()
}

fn assert_bitwise(a: &Packing, b: &Packing) {
    let bits = |r: [[f64; 3]; 3]| r.map(|row| row.map(f64::to_bits));
    assert_eq!(bits(a.cell().rows()), bits(b.cell().rows()));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.positions().iter().zip(b.positions()) {
        for d in 0..3 {
            assert_eq!(x[d].to_bits(), y[d].to_bits(), "{x:?} vs {y:?}");
        }
    }
    for (r, s) in a.radii().iter().zip(b.radii()) {
        assert_eq!(r.to_bits(), s.to_bits());
    }
}

#[test]
fn coincident_spheres_and_absurd_radius_ratios_name_their_lines() {
    let text = "##PERIODIC:: 1 1 1\n0.1 0.1 0.1 0.1\n0.5 0.5 0.5 0.1\n0.1 0.1 0.1 0.1\n";
    let e = parse_spherepack(text, Path::new("c.txt"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("c.txt:4:") && e.contains("line 2"), "{e}");
    let text = "\u{feff}##PERIODIC:: 1 1 1\n0.1 0.1 0.1 0.1\n0.5 0.5 0.5 1e-7\n";
    let e = parse_spherepack(text, Path::new("r.txt"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("r.txt:3:") && e.contains("times the smallest"),
        "{e}"
    );
    // A byte-order mark is skipped.
    let ok = "\u{feff}##PERIODIC:: 1 1 1\n0.1 0.1 0.1 0.1\n0.5 0.5 0.5 0.1\n";
    assert_eq!(parse_spherepack(ok, Path::new("b.txt")).unwrap().len(), 2);
}

#[test]
fn triclinic_round_trip_is_bitwise() {
    let dir = TempDir::new("tri");
    let h = Mat3::new(2.1, 0.37, -0.23, 0.11, 1.9, 0.29, 0.0, -0.17, 2.3);
    let p = packing(PeriodicCell::new(h).unwrap(), 200, 7);
    let f = dir.join("tri.spheres");
    write_spherepack(&f, &p).unwrap();
    let text = std::fs::read_to_string(&f).unwrap();
    let mut lines = text.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("##PERIODIC:: 2.1 1.9 2.3"));
    assert!(lines
        .next()
        .unwrap()
        .starts_with("##USER-DATA:: pericell-cell 2.1 0.37 -0.23 "));
    let q = read_spherepack(&f).unwrap();
    assert_bitwise(&p, &q);
    assert_eq!(p, q);
}

#[test]
fn rotated_cell_round_trip_is_bitwise() {
    // A rotated cube has non-positive diagonal entries: the header must not
    // be checked for positivity when the full cell is given.
    let r = pericell_core::cell::rotation(&Vec3::new(0.3, -0.5, 1.0), 2.5);
    let p = packing(PeriodicCell::cube(3.0).unwrap(), 50, 3)
        .rotated(&r)
        .unwrap();
    let text = render_spherepack(&p);
    let q = parse_spherepack(&text, Path::new("rot.spheres")).unwrap();
    assert_bitwise(&p, &q);
}

#[test]
fn yade_orthorhombic_round_trip_is_bitwise() {
    let dir = TempDir::new("ortho");
    let p = packing(PeriodicCell::orthorhombic(1.3, 0.7, 2.9).unwrap(), 300, 11);
    let f = dir.join("ortho.txt");
    write_spherepack_for_yade(&f, &p).unwrap();
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(text.starts_with("##PERIODIC:: 1.3 0.7 2.9\n"));
    assert!(!text.contains("USER-DATA"));
    // YADE requires 4 (or 5) columns on every sphere line and no comments.
    assert!(text
        .lines()
        .skip(1)
        .all(|l| l.split_whitespace().count() == 4));
    assert_eq!(text.lines().count(), 301);
    assert_bitwise(&p, &read_spherepack(&f).unwrap());
}

#[test]
fn yade_writer_refuses_triclinic_cells() {
    let dir = TempDir::new("refuse");
    let h = Mat3::new(1.0, 0.2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    let p = packing(PeriodicCell::new(h).unwrap(), 3, 1);
    let f = dir.join("x.spheres");
    let e = write_spherepack_for_yade(&f, &p).unwrap_err();
    assert!(matches!(e, IoError::NotOrthorhombic { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("x.spheres") && msg.contains("not orthorhombic"),
        "{msg}"
    );
    assert!(msg.contains("write_spherepack"), "{msg}");
    assert!(!f.exists());
}

#[test]
fn reads_yade_file_with_clump_ids_comments_and_crlf() {
    let text = "##PERIODIC:: 10 10 10\r\n\
                # a comment\r\n\
                \r\n\
                1.5 2 3 0.5 -1\r\n\
                4 5 6 0.25 3\r\n\
                ##USER-DATA:: some yade user data\r\n\
                \t7 8 9 1e-1\r\n";
    let p = parse_spherepack(text, Path::new("yade.spheres")).unwrap();
    assert_eq!(p.len(), 3);
    assert_eq!(p.radii(), &[0.5, 0.25, 0.1]);
    assert_eq!(p.positions()[0], Vec3::new(1.5, 2.0, 3.0));
    assert_eq!(p.positions()[2], Vec3::new(7.0, 8.0, 9.0));
    assert_eq!(
        p.cell().rows(),
        [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]]
    );
}

#[test]
fn wraps_spheres_outside_the_cell() {
    let text = "##PERIODIC:: 10 4 5\n-1 2 3 0.5\n12.5 -3 7 0.5\n10 4 5 0.5\n";
    let p = parse_spherepack(text, Path::new("out.spheres")).unwrap();
    let expect = [
        Vec3::new(9.0, 2.0, 3.0),
        Vec3::new(2.5, 1.0, 2.0),
        Vec3::new(0.0, 0.0, 0.0),
    ];
    for (x, e) in p.positions().iter().zip(expect) {
        assert!((x - e).norm() < 1e-12, "{x:?} vs {e:?}");
    }
}

/// Every malformed input: (file text, line, expected message fragment).
#[test]
fn bad_files_name_file_line_and_problem() {
    let cases: &[(&str, usize, &str)] = &[
        ("", 1, "holds no spheres"),
        ("\n\n# only a comment\n", 3, "holds no spheres"),
        ("##PERIODIC:: 1 1 1\n", 1, "holds no spheres"),
        ("0.5 0.5 0.5 0.1\n", 1, "no `##PERIODIC:: sx sy sz` header"),
        ("##PERIODIC:: 1 1 1\n0 0 0\n", 2, "expected 4 columns `x y z r` (or 5, with a clump id), found 3"),
        ("##PERIODIC:: 1 1 1\n0 0 0 0.1 1 2\n", 2, "found 6"),
        ("##PERIODIC:: 1 1 1\n0 0 abc 0.1\n", 2, "cannot read the z coordinate from `abc`"),
        ("##PERIODIC:: 1 1 1\n0 0 0 0,1\n", 2, "cannot read the radius from `0,1`"),
        ("##PERIODIC:: 1 1 1\n0 0 0 0\n", 2, "radius 0 must be positive"),
        ("##PERIODIC:: 1 1 1\n0 0 0 0.1\n0 0 0 -0.2\n", 3, "radius -0.2 must be positive"),
        ("##PERIODIC:: 1 1 1\nNaN 0 0 0.1\n", 2, "the x coordinate is `NaN`; every value must be finite"),
        ("##PERIODIC:: 1 1 1\n0 0 0 inf\n", 2, "the radius is `inf`"),
        ("##PERIODIC:: 1 1 1\n0 0 0 0.1 a\n", 2, "clump id `a` is not an integer"),
        ("##PERIODIC:: 1 0 1\n0 0 0 0.1\n", 1, "cell size 0 must be positive"),
        ("##PERIODIC:: 1 -2 1\n0 0 0 0.1\n", 1, "cell size -2 must be positive"),
        ("##PERIODIC:: 1 1\n0 0 0 0.1\n", 1, "needs 3 cell sizes `sx sy sz`, found 2"),
        ("##PERIODIC:: 1 x 1\n0 0 0 0.1\n", 1, "cannot read the cell size from `x`"),
        ("##PERIODIC:: 1 1 inf\n0 0 0 0.1\n", 1, "the cell size is `inf`"),
        ("##PERIODIC:: 1 1 1\n0 0 0 0.1\n##PERIODIC:: 2 2 2\n", 3, "a second `##PERIODIC::` header (the first is on line 1)"),
        ("##PERIODIC:: 1 1 1\n##USER-DATA:: pericell-cell 1 0 0 0 1 0 0 0\n0 0 0 0.1\n", 2, "needs the 9 entries"),
        ("##PERIODIC:: 1 1 1\n##USER-DATA:: pericell-cell 1 0 0 0 1 0 0 0 1\n##USER-DATA:: pericell-cell 1 0 0 0 1 0 0 0 1\n0 0 0 0.1\n", 3, "a second `##USER-DATA:: pericell-cell` line (the first is on line 2)"),
        ("##PERIODIC:: 1 1 0\n##USER-DATA:: pericell-cell 1 0 0 0 1 0 0 0 0\n0 0 0 0.1\n", 2, "invalid cell"),
        ("##PERIODIC:: 1 1 2\n##USER-DATA:: pericell-cell 1 0.1 0 0 1 0 0 0 1\n0 0 0 0.1\n", 1, "differ from the diagonal"),
        ("##PERIODIC:: 1 1 1\n##USER-DATA:: pericell-cell 1 0 0 0 1 0 0 0 q\n0 0 0 0.1\n", 2, "cannot read the cell matrix entry from `q`"),
    ];
    for (text, line, fragment) in cases {
        let e = parse_spherepack(text, Path::new("dir/bad.spheres")).unwrap_err();
        let msg = e.to_string();
        let want = format!("dir/bad.spheres:{line}: ");
        assert!(
            msg.starts_with(&want),
            "{text:?}: `{msg}` should start with `{want}`"
        );
        assert!(
            msg.contains(fragment),
            "{text:?}: `{msg}` should contain `{fragment}`"
        );
        assert!(matches!(e, IoError::SpherePack { line: l, .. } if l == *line));
    }
}

#[test]
fn messages_say_what_to_do() {
    let e = parse_spherepack("0 0 0 1\n", Path::new("a.txt")).unwrap_err();
    assert!(e.to_string().contains("add that line"), "{e}");
    match e {
        IoError::SpherePack { problem, .. } => {
            assert_eq!(problem, SpherePackProblem::MissingHeader)
        }
        other => panic!("{other:?}"),
    }
    let e = parse_spherepack("##PERIODIC:: 1 1 1\n0 0 0 -1\n", Path::new("a.txt")).unwrap_err();
    assert!(e.to_string().contains("fix or remove this sphere"), "{e}");
}

#[test]
fn missing_file_names_the_path() {
    let dir = TempDir::new("missing");
    let f = dir.join("nope.spheres");
    let e = read_spherepack(&f).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("cannot read `") && msg.contains("nope.spheres"),
        "{msg}"
    );
}

#[test]
fn read_file_errors_carry_the_real_path() {
    let dir = TempDir::new("realpath");
    let f = dir.join("p.spheres");
    std::fs::write(&f, "##PERIODIC:: 1 1 1\n0 0 0 0.1\n0 0\n").unwrap();
    let msg = read_spherepack(&f).unwrap_err().to_string();
    assert!(msg.starts_with(&format!("{}:3: ", f.display())), "{msg}");
}
