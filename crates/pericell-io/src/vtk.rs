//! VTK XML files for ParaView: unstructured grids (`.vtu`, ASCII) of
//! particles, bonds and the cell box, and `.pvd` collections that put them
//! on a time axis.
//!
//! ASCII keeps the writer small and the files diffable; numbers are written
//! in their shortest exact form. In ParaView, show particles with the
//! "Point Gaussian" representation (or a Glyph filter) scaled by `radius`,
//! and the cell box with the "Wireframe" representation.

use crate::error::IoError;
use crate::fmt::fmt_f64;
use crate::table::write_text_atomic;
use pericell_core::{PeriodicCell, Vec3};
use std::fmt::Write as _;
use std::path::Path;

const VTK_VERTEX: u8 = 1;
const VTK_LINE: u8 = 3;
const VTK_HEXAHEDRON: u8 = 12;

/// Particles as vertex cells, with a `radius` point array and extra named
/// scalar point arrays (one value per particle, e.g. damage; `radius` is
/// reserved).
pub fn write_particles(
    path: impl AsRef<Path>,
    positions: &[Vec3],
    radii: &[f64],
    fields: &[(&str, &[f64])],
) -> Result<(), IoError> {
    let path = path.as_ref();
    let n = positions.len();
    check_len(path, "radii", radii.len(), n, "particle")?;
    check_fields(path, fields, n, "particle")?;
    let mut point_data: Vec<(&str, &[f64])> = vec![("radius", radii)];
    point_data.extend_from_slice(fields);
    let grid = Grid {
        points: positions,
        connectivity: (0..n).collect(),
        offsets: (1..=n).collect(),
        cell_type: VTK_VERTEX,
        point_data: &point_data,
        cell_data: &[],
    };
    write_text_atomic(path, &grid.render())
}

/// Bonds as line cells between the given end points, with named scalar
/// cell arrays (one value per bond, e.g. damage, normal stress, broken
/// flag). A bond through the periodic boundary should be passed as
/// `(x_i, x_i + branch)` so it is drawn at its true length.
pub fn write_bonds(
    path: impl AsRef<Path>,
    segments: &[(Vec3, Vec3)],
    fields: &[(&str, &[f64])],
) -> Result<(), IoError> {
    let path = path.as_ref();
    let m = segments.len();
    check_fields(path, fields, m, "bond")?;
    let points: Vec<Vec3> = segments.iter().flat_map(|(a, b)| [*a, *b]).collect();
    let grid = Grid {
        points: &points,
        connectivity: (0..2 * m).collect(),
        offsets: (1..=m).map(|c| 2 * c).collect(),
        cell_type: VTK_LINE,
        point_data: &[],
        cell_data: fields,
    };
    write_text_atomic(path, &grid.render())
}

/// The periodic cell as one hexahedron (its 12 edges show as a wireframe),
/// with the cell volume as cell data.
pub fn write_cell_box(path: impl AsRef<Path>, cell: &PeriodicCell) -> Result<(), IoError> {
    // VTK hexahedron order: bottom face counter-clockwise, then top face.
    const CORNERS: [[f64; 3]; 8] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    let points: Vec<Vec3> = CORNERS
        .iter()
        .map(|s| cell.to_cartesian(&Vec3::new(s[0], s[1], s[2])))
        .collect();
    let volume = [cell.volume()];
    let cell_data: [(&str, &[f64]); 1] = [("volume", &volume)];
    let grid = Grid {
        points: &points,
        connectivity: (0..8).collect(),
        offsets: vec![8],
        cell_type: VTK_HEXAHEDRON,
        point_data: &[],
        cell_data: &cell_data,
    };
    write_text_atomic(path.as_ref(), &grid.render())
}

/// A `.pvd` collection listing `(time, file)` entries; file paths are
/// written as given (relative to the `.pvd` is what ParaView expects).
/// Entries sharing a time become parts 0, 1, … of that time step, so
/// particles, bonds and box of one step load together.
pub fn write_collection(path: impl AsRef<Path>, entries: &[(f64, &str)]) -> Result<(), IoError> {
    let path = path.as_ref();
    if let Some((t, f)) = entries.iter().find(|(t, _)| !t.is_finite()) {
        return Err(IoError::InvalidData {
            path: path.to_path_buf(),
            reason: format!("time {t} of `{f}` is not finite; give every entry a finite time"),
        });
    }
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    s.push_str("  <Collection>\n");
    for (k, (t, file)) in entries.iter().enumerate() {
        let part = entries[..k]
            .iter()
            .filter(|(t2, _)| t2.to_bits() == t.to_bits())
            .count();
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{}\" group=\"\" part=\"{part}\" file=\"{}\"/>",
            fmt_f64(*t),
            escape(file)
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    write_text_atomic(path, &s)
}

/// One piece of an unstructured grid whose cells all have one type.
struct Grid<'a> {
    points: &'a [Vec3],
    connectivity: Vec<usize>,
    offsets: Vec<usize>,
    cell_type: u8,
    point_data: &'a [(&'a str, &'a [f64])],
    cell_data: &'a [(&'a str, &'a [f64])],
}

impl Grid<'_> {
    fn render(&self) -> String {
        let mut s = String::with_capacity(64 * self.points.len() + 1024);
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str(
            "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
             header_type=\"UInt64\">\n",
        );
        s.push_str("  <UnstructuredGrid>\n");
        let _ = writeln!(
            s,
            "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
            self.points.len(),
            self.offsets.len()
        );
        data_section(&mut s, "PointData", self.point_data);
        data_section(&mut s, "CellData", self.cell_data);
        s.push_str("      <Points>\n");
        s.push_str(
            "        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" \
             format=\"ascii\">\n",
        );
        for p in self.points {
            let _ = writeln!(
                s,
                "          {} {} {}",
                fmt_f64(p[0]),
                fmt_f64(p[1]),
                fmt_f64(p[2])
            );
        }
        s.push_str("        </DataArray>\n      </Points>\n");
        s.push_str("      <Cells>\n");
        int_array(
            &mut s,
            "Int64",
            "connectivity",
            self.connectivity.iter().copied(),
        );
        int_array(&mut s, "Int64", "offsets", self.offsets.iter().copied());
        int_array(
            &mut s,
            "UInt8",
            "types",
            std::iter::repeat_n(self.cell_type as usize, self.offsets.len()),
        );
        s.push_str("      </Cells>\n");
        s.push_str("    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
        s
    }
}

fn data_section(s: &mut String, tag: &str, arrays: &[(&str, &[f64])]) {
    if arrays.is_empty() {
        return;
    }
    let _ = writeln!(s, "      <{tag} Scalars=\"{}\">", escape(arrays[0].0));
    for (name, values) in arrays {
        let _ = writeln!(
            s,
            "        <DataArray type=\"Float64\" Name=\"{}\" format=\"ascii\">",
            escape(name)
        );
        for chunk in values.chunks(6) {
            let line: Vec<String> = chunk.iter().map(|v| fmt_f64(*v)).collect();
            let _ = writeln!(s, "          {}", line.join(" "));
        }
        s.push_str("        </DataArray>\n");
    }
    let _ = writeln!(s, "      </{tag}>");
}

fn int_array(s: &mut String, ty: &str, name: &str, values: impl Iterator<Item = usize>) {
    let _ = writeln!(
        s,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" format=\"ascii\">"
    );
    let values: Vec<String> = values.map(|v| v.to_string()).collect();
    for chunk in values.chunks(12) {
        let _ = writeln!(s, "          {}", chunk.join(" "));
    }
    s.push_str("        </DataArray>\n");
}

fn check_len(path: &Path, what: &str, got: usize, want: usize, per: &str) -> Result<(), IoError> {
    if got == want {
        return Ok(());
    }
    Err(IoError::InvalidData {
        path: path.to_path_buf(),
        reason: format!(
            "`{what}` has {got} values but there are {want} {per}s; pass one per {per}"
        ),
    })
}

fn check_fields(
    path: &Path,
    fields: &[(&str, &[f64])],
    want: usize,
    per: &str,
) -> Result<(), IoError> {
    for (i, (name, values)) in fields.iter().enumerate() {
        check_len(path, name, values.len(), want, per)?;
        if name.is_empty()
            || fields[..i].iter().any(|(n, _)| n == name)
            || *name == "radius" && per == "particle"
        {
            return Err(IoError::InvalidData {
                path: path.to_path_buf(),
                reason: format!(
                    "array name `{name}` is empty, reserved or used twice; give every array its own name (`radius` is written for particles already)"
                ),
            });
        }
    }
    Ok(())
}

/// Escape text for an XML attribute.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}
