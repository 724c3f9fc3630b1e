//! YADE's `SpherePack` text format, for periodic packings.
//!
//! The format, as YADE writes and reads it (`SpherePack::toFile/fromFile`):
//!
//! ```text
//! ##PERIODIC:: sx sy sz
//! x y z r
//! x y z r clumpId
//! ```
//!
//! - `##PERIODIC::` gives the edge lengths of an axis-aligned periodic box;
//!   we require it, since pericell only handles periodic packings.
//! - A 5th column (clump id) may follow the radius; it is checked to be an
//!   integer and ignored.
//! - Blank lines and other lines starting with `#` are skipped.
//! - Spheres outside the box are wrapped into it.
//!
//! YADE's format only holds orthorhombic cells. For a sheared or rotated
//! cell we still write `##PERIODIC::` with the diagonal of `H`, and add
//!
//! ```text
//! ##USER-DATA:: pericell-cell h00 h01 h02 h10 h11 h12 h20 h21 h22
//! ```
//!
//! (rows of `H`). YADE keeps a `##USER-DATA::` line as opaque user data, so
//! the file still loads there; any other comment line would make YADE's
//! reader fail (it only skips blank lines), which is why we write no other
//! comments. [`write_spherepack_for_yade`] refuses non-orthorhombic cells
//! instead, for files meant to be simulated in YADE.
//!
//! Numbers are written as the shortest text that parses back to the same
//! `f64`, so writing and reading is bitwise exact.

use crate::error::{IoError, SpherePackProblem};
use crate::fmt::fmt_f64;
use crate::table::write_text_atomic;
use pericell_core::{CoreError, Mat3, Packing, PeriodicCell, Vec3};
use std::fmt::Write as _;
use std::path::Path;

const PERIODIC: &str = "##PERIODIC::";
const USER_DATA: &str = "##USER-DATA::";
const CELL_TAG: &str = "pericell-cell";

/// Centres closer than this fraction of `r_i + r_j` are refused: such a
/// pair is one sphere written twice (or a broken file), not a packing.
pub const MIN_CENTRE_DISTANCE: f64 = 0.5;

/// Largest over smallest radius a packing may have: beyond it the smallest
/// sphere sets a time step orders of magnitude below the others' and a
/// single sphere changes the results without a word.
pub const MAX_RADIUS_RATIO: f64 = 100.0;

/// How many cell lengths outside the box a sphere may lie (it is wrapped
/// in); beyond, the file is refused at that line.
pub const MAX_CELLS_AWAY: f64 = 1e3;

/// Read a periodic packing from a `SpherePack` text file.
pub fn read_spherepack(path: impl AsRef<Path>) -> Result<Packing, IoError> {
    let path = path.as_ref();
    let text = crate::files::read_input_text(path, crate::files::InputKind::Data)?;
    parse_spherepack(&text, path)
}

/// Parse the text of a `SpherePack` file; `source` names it in errors.
pub fn parse_spherepack(text: &str, source: &Path) -> Result<Packing, IoError> {
    let err = |(line, problem): (usize, SpherePackProblem)| IoError::SpherePack {
        path: source.to_path_buf(),
        line,
        problem,
    };
    // A byte-order mark is not part of the text.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let file = FileLines::read(text).map_err(err)?;
    if file.positions.is_empty() {
        return Err(err((file.last_line.max(1), SpherePackProblem::Empty)));
    }
    let cell = periodic_cell(file.header, file.cell_line).map_err(err)?;
    check_near_box(&cell, &file.positions, &file.lines).map_err(err)?;
    let invalid = |e| IoError::InvalidPacking {
        path: source.to_path_buf(),
        source: e,
    };
    let packing = packing_keeping_inside(cell, file.positions, file.radii).map_err(invalid)?;
    check_geometry(&packing, &file.lines).map_err(err)?;
    Ok(packing)
}

/// What the lines of a file say, each line read on its own; every entry
/// keeps its line number for the messages.
#[derive(Default)]
struct FileLines {
    /// `##PERIODIC::` edge lengths.
    header: Option<(usize, [f64; 3])>,
    /// `##USER-DATA:: pericell-cell` rows of `H`.
    cell_line: Option<(usize, [f64; 9])>,
    positions: Vec<Vec3>,
    radii: Vec<f64>,
    /// Line of each sphere.
    lines: Vec<usize>,
    /// Number of the last line (for an empty file's message).
    last_line: usize,
}

impl FileLines {
    /// Reads every line; the first bad one stops the reading.
    fn read(text: &str) -> Result<Self, (usize, SpherePackProblem)> {
        let mut file = Self::default();
        for (idx, raw) in text.lines().enumerate() {
            let ln = idx + 1;
            file.last_line = ln;
            file.read_line(ln, raw.trim()).map_err(|p| (ln, p))?;
        }
        Ok(file)
    }

    /// Reads line `ln` (trimmed): a header, a cell, a sphere, or nothing.
    fn read_line(&mut self, ln: usize, line: &str) -> Result<(), SpherePackProblem> {
        if line.is_empty() {
            return Ok(());
        }
        if let Some(rest) = line.strip_prefix(PERIODIC) {
            if let Some((first_line, _)) = self.header {
                return Err(SpherePackProblem::DuplicateHeader { first_line });
            }
            let v = parse_numbers(rest, "cell size")?;
            let sizes: [f64; 3] = v
                .try_into()
                .map_err(|v: Vec<f64>| SpherePackProblem::HeaderColumns { found: v.len() })?;
            self.header = Some((ln, sizes));
            return Ok(());
        }
        if let Some(rest) = line.strip_prefix(USER_DATA) {
            let rest = rest.trim_start();
            if let Some(entries) = rest.strip_prefix(CELL_TAG) {
                if let Some((first_line, _)) = self.cell_line {
                    return Err(SpherePackProblem::DuplicateCell { first_line });
                }
                let v = parse_numbers(entries, "cell matrix entry")?;
                let h: [f64; 9] = v
                    .try_into()
                    .map_err(|v: Vec<f64>| SpherePackProblem::CellColumns { found: v.len() })?;
                self.cell_line = Some((ln, h));
            }
            return Ok(());
        }
        if line.starts_with('#') {
            return Ok(());
        }
        let (x, r) = parse_sphere(line)?;
        self.positions.push(x);
        self.radii.push(r);
        self.lines.push(ln);
        Ok(())
    }
}

/// A sphere line: `x y z r`, optionally followed by an integer clump id.
fn parse_sphere(line: &str) -> Result<(Vec3, f64), SpherePackProblem> {
    let tokens: Vec<&str> = line.split_whitespace().collect();
    if tokens.len() != 4 && tokens.len() != 5 {
        return Err(SpherePackProblem::ColumnCount {
            found: tokens.len(),
        });
    }
    let num = |i: usize, what| parse_number(tokens[i], what);
    let x = Vec3::new(
        num(0, "x coordinate")?,
        num(1, "y coordinate")?,
        num(2, "z coordinate")?,
    );
    let r = num(3, "radius")?;
    if r <= 0.0 {
        return Err(SpherePackProblem::NonPositiveRadius { value: r });
    }
    if let Some(id) = tokens.get(4) {
        if id.parse::<i64>().is_err() {
            return Err(SpherePackProblem::BadClumpId {
                token: (*id).to_string(),
            });
        }
    }
    Ok((x, r))
}

/// The cell of the file: the `pericell-cell` matrix where there is one
/// (its diagonal must match a `##PERIODIC::` header), else the header's box.
fn periodic_cell(
    header: Option<(usize, [f64; 3])>,
    cell_line: Option<(usize, [f64; 9])>,
) -> Result<PeriodicCell, (usize, SpherePackProblem)> {
    match (header, cell_line) {
        (None, None) => Err((1, SpherePackProblem::MissingHeader)),
        (_, Some((cl, h))) => {
            let m = Mat3::from_fn(|i, j| h[3 * i + j]);
            if let Some((hl, sizes)) = header {
                let diagonal = [m[(0, 0)], m[(1, 1)], m[(2, 2)]];
                if sizes != diagonal {
                    let problem = SpherePackProblem::Inconsistent {
                        periodic: sizes,
                        diagonal,
                        cell_line: cl,
                    };
                    return Err((hl, problem));
                }
            }
            PeriodicCell::new(m).map_err(|e| (cl, invalid_cell(e)))
        }
        (Some((hl, sizes)), None) => {
            if let Some(&value) = sizes.iter().find(|s| **s <= 0.0) {
                return Err((hl, SpherePackProblem::NonPositiveCellSize { value }));
            }
            PeriodicCell::orthorhombic(sizes[0], sizes[1], sizes[2])
                .map_err(|e| (hl, invalid_cell(e)))
        }
    }
}

/// Refuses centres more than [`MAX_CELLS_AWAY`] cells outside the box: far
/// outside, wrapping would keep only the rounding of the coordinate (a typo
/// or a broken file, not a position).
fn check_near_box(
    cell: &PeriodicCell,
    positions: &[Vec3],
    lines: &[usize],
) -> Result<(), (usize, SpherePackProblem)> {
    for (x, ln) in positions.iter().zip(lines) {
        let s = cell.to_fractional(x);
        if let Some(cells) = s
            .iter()
            .map(|v| v.abs())
            .find(|v| v.is_nan() || *v > MAX_CELLS_AWAY)
        {
            let problem = SpherePackProblem::FarOutside {
                cells,
                max: MAX_CELLS_AWAY,
            };
            return Err((*ln, problem));
        }
    }
    Ok(())
}

/// Refuses coincident spheres and absurd radius ratios, naming the lines.
fn check_geometry(p: &Packing, lines: &[usize]) -> Result<(), (usize, SpherePackProblem)> {
    let r = p.radii();
    let ratio = p.radius_ratio();
    if ratio > MAX_RADIUS_RATIO {
        let small = (0..r.len())
            .min_by(|&a, &b| r[a].total_cmp(&r[b]))
            .unwrap_or(0);
        let problem = SpherePackProblem::RadiusRatio {
            ratio,
            max: MAX_RADIUS_RATIO,
        };
        return Err((lines[small], problem));
    }
    // The cell list needs a cell wider than the search; a cell that small is
    // refused later with its own message.
    if let Ok(Some((i, j, d))) = p.close_pair(MIN_CENTRE_DISTANCE) {
        let problem = SpherePackProblem::Coincident {
            other_line: lines[i],
            distance: d,
            overlap: 1.0 - d / (r[i] + r[j]),
        };
        return Err((lines[j], problem));
    }
    Ok(())
}

/// The text of a `SpherePack` file for `packing` (see the module docs).
pub fn render_spherepack(packing: &Packing) -> String {
    let rows = packing.cell().rows();
    let mut s = String::with_capacity(64 + 80 * packing.len());
    let f = fmt_f64;
    // Writing to a String cannot fail.
    let _ = writeln!(
        s,
        "{PERIODIC} {} {} {}",
        f(rows[0][0]),
        f(rows[1][1]),
        f(rows[2][2])
    );
    if !is_orthorhombic(&rows) {
        let entries: Vec<String> = rows.iter().flatten().map(|v| f(*v)).collect();
        let _ = writeln!(s, "{USER_DATA} {CELL_TAG} {}", entries.join(" "));
    }
    for (x, r) in packing.positions().iter().zip(packing.radii()) {
        let _ = writeln!(s, "{} {} {} {}", f(x[0]), f(x[1]), f(x[2]), f(*r));
    }
    s
}

/// Write `packing` as a `SpherePack` file (atomically: a reader never sees
/// half a file). Triclinic cells are kept in a `##USER-DATA::` line.
pub fn write_spherepack(path: impl AsRef<Path>, packing: &Packing) -> Result<(), IoError> {
    write_text_atomic(path.as_ref(), &render_spherepack(packing))
}

/// Like [`write_spherepack`], but refuses a non-orthorhombic cell, which
/// YADE would silently read as the box of its diagonal.
pub fn write_spherepack_for_yade(path: impl AsRef<Path>, packing: &Packing) -> Result<(), IoError> {
    let path = path.as_ref();
    let rows = packing.cell().rows();
    if !is_orthorhombic(&rows) {
        return Err(IoError::NotOrthorhombic {
            path: path.to_path_buf(),
            rows,
        });
    }
    write_spherepack(path, packing)
}

/// Whether every off-diagonal entry of `H` is exactly zero.
fn is_orthorhombic(rows: &[[f64; 3]; 3]) -> bool {
    (0..3).all(|i| (0..3).all(|j| i == j || rows[i][j] == 0.0))
}

fn invalid_cell(e: CoreError) -> SpherePackProblem {
    SpherePackProblem::InvalidCell {
        reason: e.to_string(),
    }
}

fn parse_number(token: &str, what: &'static str) -> Result<f64, SpherePackProblem> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(SpherePackProblem::NonFinite {
            what,
            token: token.to_string(),
        }),
        Err(_) => Err(SpherePackProblem::BadNumber {
            what,
            token: token.to_string(),
        }),
    }
}

fn parse_numbers(text: &str, what: &'static str) -> Result<Vec<f64>, SpherePackProblem> {
    text.split_whitespace()
        .map(|t| parse_number(t, what))
        .collect()
}

/// A packing whose centres are the given ones bit for bit where they already
/// lie in the cell, and wrapped otherwise.
///
/// `Packing::new` wraps every centre, and `H (H⁻¹ x)` can differ from `x`
/// in the last bit, which would break bitwise round trips. So we validate
/// and wrap with `Packing::new`, and where wrapping only moved a centre by
/// rounding (not by a lattice vector) we put the original back, through the
/// packing's serde form, which does not re-wrap.
fn packing_keeping_inside(
    cell: PeriodicCell,
    positions: Vec<Vec3>,
    radii: Vec<f64>,
) -> Result<Packing, CoreError> {
    let scale = (0..3).map(|d| cell.edge(d).norm()).fold(0.0, f64::max);
    let tol = 1e-12 * scale;
    let wrapped = Packing::new(cell, positions.clone(), radii)?;
    let exact: Vec<Vec3> = positions
        .iter()
        .zip(wrapped.positions())
        .map(|(orig, w)| if (orig - w).norm() <= tol { *orig } else { *w })
        .collect();
    let same_bits = |a: &Vec3, b: &Vec3| {
        a.iter()
            .zip(b.iter())
            .all(|(x, y)| x.to_bits() == y.to_bits())
    };
    if exact
        .iter()
        .zip(wrapped.positions())
        .all(|(a, b)| same_bits(a, b))
    {
        return Ok(wrapped);
    }
    let rebuilt = serde_json::to_value(&wrapped).and_then(|mut v| {
        v["positions"] = serde_json::to_value(&exact)?;
        serde_json::from_value::<Packing>(v)
    });
    // The serde form cannot fail for finite data; if it ever did, the
    // wrapped packing is still correct, only not bitwise identical.
    Ok(rebuilt.unwrap_or(wrapped))
}
