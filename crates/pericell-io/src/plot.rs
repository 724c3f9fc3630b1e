//! Plots as PNG or SVG, chosen by the file extension.
//!
//! The plot types are plain data (title, labels, points), so that every
//! study (stress–strain curves, elastic sweeps, failure envelopes, packing
//! fraction against N, bond direction histograms) builds them the same way
//! and tests can inspect them without drawing.
//!
//! Text is drawn with the bundled DejaVu Sans font (registered once as
//! `"sans-serif"`, the family plotters uses for its defaults), so output
//! does not depend on the fonts installed on the machine.
//!
//! Robustness: non-finite points are skipped (a line is broken there),
//! empty series and all-equal values get a sensible range, and bad
//! histogram or grid shapes are reported as [`IoError::InvalidData`] before
//! any file is created.

use crate::error::IoError;
use crate::table::{temp_beside, write_text_atomic};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::OnceLock;

/// The bundled font (DejaVu Sans, Bitstream Vera licence, see `assets/`).
const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family name every text style uses.
const FONT: &str = "sans-serif";
/// Default size of a single plot (pixels).
pub const DEFAULT_SIZE: (u32, u32) = (900, 600);
/// Default size of one panel of a [`Figure`] (pixels).
pub const DEFAULT_PANEL_SIZE: (u32, u32) = (700, 500);

/// Line colours, in order of the series (Tableau 10, readable on white and
/// distinguishable in print).
pub const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesStyle {
    /// A solid line.
    #[default]
    Line,
    /// Markers only (measurements, sweeps).
    Points,
    /// A solid line with markers at the data points.
    LineAndPoints,
    /// A dashed line (references, analytical estimates).
    Dashed,
    /// Hollow markers: bounds rather than values (e.g. the stress reached
    /// by a path that did not fail).
    OpenPoints,
}

/// One named data series.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty name keeps the series out of the legend.
    pub name: String,
    /// `(x, y)` points; non-finite ones are skipped.
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub style: SeriesStyle,
}

impl Series {
    /// A series drawn in `style`.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, style: SeriesStyle) -> Self {
        Self {
            name: name.into(),
            points,
            style,
        }
    }

    /// A solid line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(name, points, SeriesStyle::Line)
    }

    /// Markers only.
    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(name, points, SeriesStyle::Points)
    }

    /// A dashed line.
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(name, points, SeriesStyle::Dashed)
    }
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegendPosition {
    /// The corner where the fewest data points lie.
    #[default]
    Auto,
    /// Top left corner of the plotting area.
    UpperLeft,
    /// Top right corner.
    UpperRight,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner.
    LowerRight,
}

/// A 2-D plot of lines and markers.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlot {
    /// Title above the plot (empty for none).
    pub title: String,
    /// Horizontal axis label, with units.
    pub x_label: String,
    /// Vertical axis label, with units.
    pub y_label: String,
    /// The data.
    pub series: Vec<Series>,
    /// Fixed horizontal range; `None` fits the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed vertical range; `None` fits the data.
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes (failure envelopes in stress space): the
    /// ranges are widened so that one unit is as long on both axes.
    pub equal_aspect: bool,
    /// Legend corner (drawn when more than one series has a name).
    pub legend: LegendPosition,
    /// Image size in pixels when saved on its own.
    pub size: (u32, u32),
}

impl Default for LinePlot {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            equal_aspect: false,
            legend: LegendPosition::default(),
            size: DEFAULT_SIZE,
        }
    }
}

impl LinePlot {
    /// An empty plot with a title and axis labels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    /// Add a series (builder style).
    pub fn with_series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Save as `.png` or `.svg`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), IoError> {
        save_grid(path.as_ref(), self.size, 1, 1, &[PanelRef::Line(self)])
    }
}

/// A histogram: bars over bins plus an optional horizontal reference line
/// (e.g. the density 1 of uniformly distributed `|cos θ|`).
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Title above the plot (empty for none).
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Bin edges, strictly increasing; one more than `values`.
    pub bin_edges: Vec<f64>,
    /// Bar heights.
    pub values: Vec<f64>,
    /// Reference line: legend text and height.
    pub reference: Option<(String, f64)>,
    /// Image size in pixels when saved on its own.
    pub size: (u32, u32),
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            bin_edges: Vec::new(),
            values: Vec::new(),
            reference: None,
            size: DEFAULT_SIZE,
        }
    }
}

impl Histogram {
    /// A histogram from bin edges and bar heights.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        bin_edges: Vec<f64>,
        values: Vec<f64>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            bin_edges,
            values,
            ..Self::default()
        }
    }

    /// Add a reference line (builder style).
    pub fn with_reference(mut self, name: impl Into<String>, value: f64) -> Self {
        self.reference = Some((name.into(), value));
        self
    }

    /// Save as `.png` or `.svg`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), IoError> {
        save_grid(path.as_ref(), self.size, 1, 1, &[PanelRef::Hist(self)])
    }

    fn check(&self) -> Result<(), String> {
        if self.values.is_empty() && self.bin_edges.len() <= 1 {
            return Ok(());
        }
        if self.bin_edges.len() != self.values.len() + 1 {
            return Err(format!(
                "histogram `{}` has {} bin edges for {} values; give one edge more than values",
                self.title,
                self.bin_edges.len(),
                self.values.len()
            ));
        }
        let ok = self.bin_edges.iter().all(|e| e.is_finite())
            && self.bin_edges.windows(2).all(|w| w[0] < w[1]);
        if !ok {
            return Err(format!(
                "histogram `{}`: bin edges must be finite and strictly increasing",
                self.title
            ));
        }
        Ok(())
    }
}

/// One panel of a [`Figure`].
#[derive(Debug, Clone, PartialEq)]
pub enum Panel {
    /// A line plot.
    Line(LinePlot),
    /// A histogram.
    Histogram(Histogram),
}

impl From<LinePlot> for Panel {
    fn from(p: LinePlot) -> Self {
        Panel::Line(p)
    }
}

impl From<Histogram> for Panel {
    fn from(h: Histogram) -> Self {
        Panel::Histogram(h)
    }
}

/// Several panels in a grid, saved as one image (e.g. `E/E_b` and `ν`
/// against `G_b/E_b` side by side). Panels fill rows left to right; the
/// panels' own `size` is ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Rows of the grid.
    pub rows: usize,
    /// Columns of the grid.
    pub cols: usize,
    /// At most `rows · cols` panels; missing ones stay blank.
    pub panels: Vec<Panel>,
    /// Image size in pixels; by default [`DEFAULT_PANEL_SIZE`] per panel.
    pub size: (u32, u32),
}

impl Figure {
    /// A `rows × cols` grid of panels.
    pub fn grid(rows: usize, cols: usize, panels: Vec<Panel>) -> Self {
        let c = cols.clamp(1, 64) as u32;
        let r = rows.clamp(1, 64) as u32;
        Self {
            rows,
            cols,
            panels,
            size: (DEFAULT_PANEL_SIZE.0 * c, DEFAULT_PANEL_SIZE.1 * r),
        }
    }

    /// Save as `.png` or `.svg`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), IoError> {
        let refs: Vec<PanelRef> = self
            .panels
            .iter()
            .map(|p| match p {
                Panel::Line(l) => PanelRef::Line(l),
                Panel::Histogram(h) => PanelRef::Hist(h),
            })
            .collect();
        save_grid(path.as_ref(), self.size, self.rows, self.cols, &refs)
    }
}

#[derive(Clone, Copy)]
enum PanelRef<'a> {
    Line(&'a LinePlot),
    Hist(&'a Histogram),
}

enum Format {
    Png,
    Svg,
}

/// Check everything, then draw the panels into the backend the extension
/// asks for.
fn save_grid(
    path: &Path,
    size: (u32, u32),
    rows: usize,
    cols: usize,
    panels: &[PanelRef],
) -> Result<(), IoError> {
    let invalid = |reason: String| IoError::InvalidData {
        path: path.to_path_buf(),
        reason,
    };
    let format = match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Format::Png,
        Some("svg") => Format::Svg,
        _ => {
            return Err(IoError::PlotFormat {
                path: path.to_path_buf(),
            })
        }
    };
    if rows == 0 || cols == 0 || panels.len() > rows * cols {
        return Err(invalid(format!(
            "a {rows}×{cols} grid cannot hold {} panels; give at least one row and column and \
             no more panels than cells",
            panels.len()
        )));
    }
    if size.0 < 50 || size.1 < 50 || size.0 > 20_000 || size.1 > 20_000 {
        return Err(invalid(format!(
            "image size {}×{} pixels is out of range (50 to 20000 per side)",
            size.0, size.1
        )));
    }
    for p in panels {
        if let PanelRef::Hist(h) = p {
            h.check().map_err(invalid)?;
        }
    }
    register_font().map_err(|message| IoError::Plot {
        path: path.to_path_buf(),
        message,
    })?;
    let plot_err = |message| IoError::Plot {
        path: path.to_path_buf(),
        message,
    };
    match format {
        Format::Svg => {
            let mut text = String::new();
            draw_grid(
                SVGBackend::with_string(&mut text, size).into_drawing_area(),
                rows,
                cols,
                panels,
            )
            .map_err(plot_err)?;
            write_text_atomic(path, &text)
        }
        Format::Png => {
            // Drawn into a fresh hidden file beside `path`, then renamed
            // over it: a reader never sees half a picture, and a link in
            // `path`'s place is replaced, not followed.
            let (tmp, _file) = temp_beside(path)?;
            let drawn = draw_grid(
                BitMapBackend::new(&tmp, size).into_drawing_area(),
                rows,
                cols,
                panels,
            )
            .map_err(plot_err)
            .and_then(|()| std::fs::rename(&tmp, path).map_err(IoError::file("replace", path)));
            if drawn.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            drawn
        }
    }
}

/// Register the bundled font once per process.
fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .map_err(|_| "the bundled DejaVu Sans font could not be loaded".to_string())
    })
    .clone()
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn draw_grid<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    rows: usize,
    cols: usize,
    panels: &[PanelRef],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        match panel {
            PanelRef::Line(p) => draw_line_plot(area, p)?,
            PanelRef::Hist(h) => draw_histogram(area, h)?,
        }
    }
    root.present().map_err(err)
}

const MARGIN: i32 = 15;
const X_LABEL_AREA: u32 = 55;
const Y_LABEL_AREA: u32 = 90;

/// The area below the title (inside the margins).
fn titled_area<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, String> {
    let inner = area.margin(MARGIN, MARGIN, MARGIN, MARGIN);
    if title.is_empty() {
        Ok(inner)
    } else {
        inner.titled(title, (FONT, 22)).map_err(err)
    }
}

/// The chart every plot draws in: `f64` data on both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
/// The range `(lo, hi)` of an axis.
type AxisRange = (f64, f64);

/// Draws `plot` into `area`: axes and grid, the series in palette order,
/// and the legend when more than one series is named.
fn draw_line_plot<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plot: &LinePlot,
) -> Result<(), String> {
    let area = titled_area(area, &plot.title)?;
    let (mut chart, xr, yr) = line_chart(&area, plot)?;
    draw_mesh(&mut chart, &plot.x_label, &plot.y_label, xr, yr, true)?;
    let named = plot.series.iter().filter(|s| !s.name.is_empty()).count();
    for (k, s) in plot.series.iter().enumerate() {
        let label = if named > 1 && !s.name.is_empty() {
            Some(s.name.as_str())
        } else {
            None
        };
        draw_series(&mut chart, s, color(k), label)?;
    }
    if named > 1 {
        let corner = match plot.legend {
            LegendPosition::Auto => emptiest_corner(plot, xr, yr),
            other => other,
        };
        draw_legend(&mut chart, corner)?;
    }
    Ok(())
}

/// The chart of a line plot and its ranges: those of the data or the fixed
/// ones, widened to equal units per pixel where `equal_aspect` asks.
fn line_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    plot: &LinePlot,
) -> Result<(Chart<'a, DB>, AxisRange, AxisRange), String> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let xs = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).map(|p| p.0));
    let ys = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).map(|p| p.1));
    let mut xr = axis_range(plot.x_range, xs);
    let mut yr = axis_range(plot.y_range, ys);

    let mut builder = ChartBuilder::on(area);
    builder
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA);
    if plot.equal_aspect {
        // Building a chart draws nothing, so a probe gives the exact size
        // of the plotting area.
        let probe = builder
            .build_cartesian_2d(0f64..1f64, 0f64..1f64)
            .map_err(err)?;
        let (pw, ph) = probe.plotting_area().dim_in_pixel();
        (xr, yr) = equalize(xr, yr, (pw.max(1) as f64, ph.max(1) as f64));
    }
    let chart = builder
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(err)?;
    Ok((chart, xr, yr))
}

/// Axes, labels and the light grid (vertical grid lines only with
/// `x_mesh`), with tick labels as short as the ranges `xr`, `yr` allow.
fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x_label: &str,
    y_label: &str,
    xr: (f64, f64),
    yr: (f64, f64),
    x_mesh: bool,
) -> Result<(), String> {
    let (xspan, yspan) = (xr.1 - xr.0, yr.1 - yr.0);
    let mut mesh = chart.configure_mesh();
    if !x_mesh {
        mesh.disable_x_mesh();
    }
    mesh.x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|v| tick_label(*v, xspan))
        .y_label_formatter(&|v| tick_label(*v, yspan))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(err)
}

/// One series in `color`, in the legend under `label` if given; a
/// non-finite point breaks its lines.
fn draw_series<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    s: &Series,
    color: RGBColor,
    label: Option<&str>,
) -> Result<(), String> {
    let runs = finite_runs(&s.points);
    match s.style {
        SeriesStyle::Line => draw_solid(chart, &runs, color, false, label),
        SeriesStyle::LineAndPoints => draw_solid(chart, &runs, color, true, label),
        // Filled dots, or larger rings for values that are bounds.
        SeriesStyle::Points => draw_markers(chart, &runs, 3, color.filled(), label),
        SeriesStyle::OpenPoints => draw_markers(chart, &runs, 5, color.stroke_width(2), label),
        SeriesStyle::Dashed => draw_dashed(chart, &runs, color, label),
    }
}

/// Solid lines through `runs`, with dots at the points if `with_points`.
fn draw_solid<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    runs: &[Vec<(f64, f64)>],
    color: RGBColor,
    with_points: bool,
    label: Option<&str>,
) -> Result<(), String> {
    let line = color.stroke_width(2);
    let mark = color.filled();
    if with_points {
        chart
            .draw_series(runs.iter().flatten().map(|p| Circle::new(*p, 3, mark)))
            .map_err(err)?;
    }
    let ann = chart
        .draw_series(runs.iter().map(|r| PathElement::new(r.clone(), line)))
        .map_err(err)?;
    match label {
        Some(name) if with_points => {
            ann.label(name).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(-10, 0), (10, 0)], line)
                    + Circle::new((0, 0), 3, mark)
            });
        }
        Some(name) => {
            ann.label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], line));
        }
        None => {}
    }
    Ok(())
}

/// Circles of radius `size` (pixels) in `style` at the points of `runs`.
fn draw_markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    runs: &[Vec<(f64, f64)>],
    size: i32,
    style: ShapeStyle,
    label: Option<&str>,
) -> Result<(), String> {
    let ann = chart
        .draw_series(runs.iter().flatten().map(|p| Circle::new(*p, size, style)))
        .map_err(err)?;
    if let Some(name) = label {
        ann.label(name)
            .legend(move |(x, y)| Circle::new((x, y), size, style));
    }
    Ok(())
}

/// Dashed lines through `runs` (references, analytical estimates).
fn draw_dashed<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    runs: &[Vec<(f64, f64)>],
    color: RGBColor,
    label: Option<&str>,
) -> Result<(), String> {
    let line = color.stroke_width(2);
    let ann = chart
        .draw_series(
            runs.iter()
                .map(|r| DashedPathElement::new(r.clone(), 8, 6, line)),
        )
        .map_err(err)?;
    if let Some(name) = label {
        ann.label(name).legend(move |(x, y)| {
            DashedPathElement::new(vec![(x - 12, y), (x + 12, y)], 6, 4, line)
        });
    }
    Ok(())
}

fn draw_histogram<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    h: &Histogram,
) -> Result<(), String> {
    let area = titled_area(area, &h.title)?;
    let xr = axis_range(None, h.bin_edges.iter().copied().filter(|v| v.is_finite()));
    let xr = match (h.bin_edges.first(), h.bin_edges.last()) {
        (Some(a), Some(b)) if a < b => (*a, *b),
        _ => xr,
    };
    let reference = h.reference.as_ref().filter(|(_, v)| v.is_finite());
    let heights = h
        .values
        .iter()
        .copied()
        .chain(reference.map(|r| r.1))
        .filter(|v| v.is_finite());
    let (lo, hi) = heights.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let yr = if hi > lo {
        (
            if lo < 0.0 { lo * 1.08 } else { 0.0 },
            if hi > 0.0 { hi * 1.08 } else { 0.0 },
        )
    } else {
        (0.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&area)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(err)?;
    draw_mesh(&mut chart, &h.x_label, &h.y_label, xr, yr, false)?;
    // Opaque light blue (palette blue at 55 % on white) so grid lines stay behind.
    let fill = RGBColor(132, 180, 214).filled();
    let edge = color(0).stroke_width(1);
    let bars = || {
        h.bin_edges
            .windows(2)
            .zip(&h.values)
            .filter(|(_, v)| v.is_finite())
            .map(|(w, v)| [(w[0], 0.0), (w[1], *v)])
    };
    chart
        .draw_series(bars().map(|r| Rectangle::new(r, fill)))
        .map_err(err)?;
    chart
        .draw_series(bars().map(|r| Rectangle::new(r, edge)))
        .map_err(err)?;
    if let Some((name, v)) = reference {
        let color = color(3);
        let line = color.stroke_width(2);
        let ann = chart
            .draw_series(std::iter::once(DashedPathElement::new(
                vec![(xr.0, *v), (xr.1, *v)],
                8,
                6,
                line,
            )))
            .map_err(err)?;
        if !name.is_empty() {
            ann.label(name.as_str()).legend(move |(x, y)| {
                DashedPathElement::new(vec![(x - 12, y), (x + 12, y)], 6, 4, line)
            });
            draw_legend(&mut chart, LegendPosition::UpperRight)?;
        }
    }
    Ok(())
}

fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: LegendPosition,
) -> Result<(), String> {
    let pos = match position {
        LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
        LegendPosition::UpperRight | LegendPosition::Auto => SeriesLabelPosition::UpperRight,
        LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
        LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
    };
    chart
        .configure_series_labels()
        .position(pos)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(err)
}

/// The corner (of the plot range `xr` × `yr`) whose box of 40 % × 40 % of
/// the range holds the fewest points (and the points of lines in between),
/// ties in the order upper right, upper left, lower right, lower left.
fn emptiest_corner(plot: &LinePlot, xr: (f64, f64), yr: (f64, f64)) -> LegendPosition {
    let (wx, wy) = (xr.1 - xr.0, yr.1 - yr.0);
    let mut count = [0usize; 4];
    let mut add = |x: f64, y: f64| {
        let (u, v) = ((x - xr.0) / wx, (y - yr.0) / wy);
        let (left, right, low, high) = (u < 0.4, u > 0.6, v < 0.4, v > 0.6);
        for (k, inside) in [high && right, high && left, low && right, low && left]
            .into_iter()
            .enumerate()
        {
            count[k] += usize::from(inside);
        }
    };
    for s in &plot.series {
        for w in s.points.windows(2) {
            // Sample the segment, so sparse lines still count.
            for t in [0.0, 0.25, 0.5, 0.75] {
                let (a, b) = (w[0], w[1]);
                add(a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            }
        }
        if let Some(p) = s.points.last() {
            add(p.0, p.1);
        }
    }
    let corners = [
        LegendPosition::UpperRight,
        LegendPosition::UpperLeft,
        LegendPosition::LowerRight,
        LegendPosition::LowerLeft,
    ];
    let best = (0..4).min_by_key(|&k| count[k]).unwrap_or(0);
    corners[best]
}

/// Colour `k` of the palette, cycling.
fn color(k: usize) -> RGBColor {
    let (r, g, b) = PALETTE[k % PALETTE.len()];
    RGBColor(r, g, b)
}

/// Runs of consecutive finite points: a non-finite point breaks the line.
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for p in points {
        if p.0.is_finite() && p.1.is_finite() {
            cur.push(*p);
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

/// The range of an axis: the fixed one when given and usable, else the data
/// range padded by 5 %; never empty or reversed.
fn axis_range(fixed: Option<(f64, f64)>, data: impl Iterator<Item = f64>) -> (f64, f64) {
    if let Some((a, b)) = fixed {
        if a.is_finite() && b.is_finite() {
            return widen_degenerate(a.min(b), a.max(b));
        }
    }
    let (lo, hi) = data.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi {
        return (0.0, 1.0);
    }
    let pad = 0.05 * (hi - lo);
    widen_degenerate(lo - pad, hi + pad)
}

/// Give an all-equal range a width: ±10 % of the value, or ±1 around 0.
fn widen_degenerate(lo: f64, hi: f64) -> (f64, f64) {
    if hi - lo > 1e-12 * lo.abs().max(hi.abs()) && (hi - lo).is_finite() {
        (lo, hi)
    } else {
        let c = 0.5 * (lo + hi);
        let d = if c == 0.0 || !c.is_finite() {
            1.0
        } else {
            0.1 * c.abs()
        };
        let c = if c.is_finite() { c } else { 0.0 };
        (c - d, c + d)
    }
}

/// Widen one range so that a data unit has the same length in pixels on
/// both axes of a `px.0 × px.1` plotting area.
fn equalize(x: (f64, f64), y: (f64, f64), px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let ux = (x.1 - x.0) / px.0;
    let uy = (y.1 - y.0) / px.1;
    let grow = |r: (f64, f64), span: f64| {
        let c = 0.5 * (r.0 + r.1);
        (c - 0.5 * span, c + 0.5 * span)
    };
    if ux > uy {
        (x, grow(y, ux * px.1))
    } else {
        (grow(x, uy * px.0), y)
    }
}

/// A tick label with as many digits as the axis span needs (trailing zeros
/// trimmed); scientific notation for very large or small magnitudes
/// (stresses in Pa, strains).
fn tick_label(v: f64, span: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if span <= 0.0 || !span.is_finite() || v.abs() <= 1e-9 * span {
        return "0".into();
    }
    // Ticks are at most ~span/50 apart; that many digits always suffice.
    let step_exp = (span / 50.0).log10().floor();
    let exp = v.abs().max(span).log10().floor();
    if !(-2.0..5.0).contains(&exp) {
        let digits = (v.abs().log10().floor() - step_exp).clamp(0.0, 6.0) as usize;
        let s = format!("{v:.digits$e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim_zeros(m)),
            None => s,
        }
    } else {
        let decimals = (-step_exp).clamp(0.0, 10.0) as usize;
        trim_zeros(&format!("{v:.decimals$}")).to_string()
    }
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_never_degenerate() {
        assert_eq!(axis_range(None, std::iter::empty()), (0.0, 1.0));
        let (a, b) = axis_range(None, [2.0, 2.0].into_iter());
        assert!(a < 2.0 && b > 2.0);
        let (a, b) = axis_range(None, [0.0].into_iter());
        assert_eq!((a, b), (-1.0, 1.0));
        assert_eq!(axis_range(Some((3.0, 1.0)), std::iter::empty()), (1.0, 3.0));
        let (a, b) = axis_range(Some((f64::NAN, 1.0)), [5.0, 6.0].into_iter());
        assert!(a < 5.0 && b > 6.0);
    }

    #[test]
    fn equal_aspect_matches_units_per_pixel() {
        let (x, y) = equalize((0.0, 1.0), (0.0, 4.0), (800.0, 400.0));
        assert!(((x.1 - x.0) / 800.0 - (y.1 - y.0) / 400.0).abs() < 1e-12);
        assert_eq!(y, (0.0, 4.0));
    }

    #[test]
    fn runs_break_at_nan() {
        let r = finite_runs(&[
            (0.0, 1.0),
            (f64::NAN, 0.0),
            (1.0, 2.0),
            (2.0, f64::INFINITY),
        ]);
        assert_eq!(r, vec![vec![(0.0, 1.0)], vec![(1.0, 2.0)]]);
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(0.25, 1.0), "0.25");
        assert_eq!(tick_label(0.1 + 0.2, 1.0), "0.3");
        assert_eq!(tick_label(3.0e7, 5.0e7), "3e7");
        assert_eq!(tick_label(-2.5e7, 5.0e7), "-2.5e7");
        assert_eq!(tick_label(2.5e-4, 1e-3), "2.5e-4");
        assert_eq!(tick_label(1e-20, 1.0), "0");
        assert_eq!(tick_label(150.0, 300.0), "150");
    }
}
