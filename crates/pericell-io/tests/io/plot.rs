use crate::TempDir;
use pericell_io::{
    Figure, Histogram, IoError, LegendPosition, LinePlot, Panel, Series, SeriesStyle,
};
use std::path::Path;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

fn check_image(path: &Path, text: &str) {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        bytes.len() > 1000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    match path.extension().unwrap().to_str().unwrap() {
        "png" => assert_eq!(bytes[..8], PNG_SIGNATURE),
        "svg" => {
            let s = String::from_utf8(bytes).unwrap();
            assert!(s.starts_with("<svg"), "{}", &s[..40]);
            assert!(s.contains(text), "svg lacks `{text}`");
        }
        other => panic!("unexpected extension {other}"),
    }
}

fn stress_strain() -> LinePlot {
    let curve: Vec<(f64, f64)> = (0..200)
        .map(|i| {
            let e = i as f64 * 1e-5;
            (e, 3e10 * e * (-(e / 1e-3).powi(2)).exp())
        })
        .collect();
    let mut with_gap = curve.clone();
    with_gap[50].1 = f64::NAN;
    with_gap[120].0 = f64::INFINITY;
    LinePlot {
        legend: LegendPosition::UpperLeft,
        ..LinePlot::new("Uniaxial tension", "strain ε_xx", "stress σ_xx (Pa)")
    }
    .with_series(Series::line("DEM", with_gap))
    .with_series(Series::dashed("elastic", vec![(0.0, 0.0), (1e-3, 3e7)]))
    .with_series(Series::points(
        "peaks",
        vec![(1e-3, 1.1e7), (f64::NAN, 1.0)],
    ))
    .with_series(Series::new(
        "both",
        curve
            .iter()
            .step_by(20)
            .map(|&(x, y)| (x, 0.5 * y))
            .collect(),
        SeriesStyle::LineAndPoints,
    ))
}

fn bond_histogram() -> Histogram {
    let edges: Vec<f64> = (0..=10).map(|i| i as f64 / 10.0).collect();
    let values = vec![0.9, 1.1, 1.0, 0.95, 1.05, 1.02, 0.98, 1.0, 0.97, 1.03];
    Histogram::new("Bond directions", "|cos θ|", "density", edges, values)
        .with_reference("uniform", 1.0)
}

#[test]
fn line_plot_png_and_svg() {
    let dir = TempDir::new("plot-line");
    let p = stress_strain();
    for ext in ["png", "svg"] {
        let f = dir.join(&format!("curve.{ext}"));
        p.save(&f).unwrap();
        check_image(&f, "Uniaxial tension");
    }
    // The legend is drawn when more than one series is named.
    let svg = std::fs::read_to_string(dir.join("curve.svg")).unwrap();
    assert!(svg.contains("elastic") && svg.contains("peaks"));
}

#[test]
fn open_points_are_rings_and_points_are_dots() {
    let dir = TempDir::new("plot-open");
    let f = dir.join("bounds.svg");
    LinePlot::new("Envelope", "σ1", "σ2")
        .with_series(Series::points("peaks", vec![(1.0, 1.0)]))
        .with_series(Series::new(
            "no failure up to",
            vec![(2.0, 2.0)],
            SeriesStyle::OpenPoints,
        ))
        .save(&f)
        .unwrap();
    let svg = std::fs::read_to_string(&f).unwrap();
    let circles: Vec<&str> = svg.lines().filter(|l| l.contains("<circle")).collect();
    // One of each in the plot and in the legend.
    let rings = circles
        .iter()
        .filter(|l| l.contains("fill=\"none\""))
        .count();
    assert_eq!((circles.len(), rings), (4, 2), "{circles:#?}");
    assert!(circles
        .iter()
        .any(|l| l.contains("r=\"5\"") && l.contains("fill=\"none\"")));
    assert!(circles
        .iter()
        .any(|l| l.contains("r=\"3\"") && !l.contains("fill=\"none\"")));
}

#[test]
fn degenerate_plots_do_not_panic() {
    let dir = TempDir::new("plot-degenerate");
    let plots = [
        LinePlot::new("empty", "x", "y"),
        LinePlot::new("no points", "x", "y").with_series(Series::line("a", vec![])),
        LinePlot::new("one point", "x", "y").with_series(Series::points("a", vec![(2.0, 2.0)])),
        LinePlot::new("flat", "x", "y")
            .with_series(Series::line("", vec![(0.0, 5.0), (1.0, 5.0), (2.0, 5.0)])),
        LinePlot::new("all NaN", "x", "y")
            .with_series(Series::line("a", vec![(f64::NAN, 1.0), (2.0, f64::NAN)])),
        LinePlot {
            x_range: Some((1.0, 1.0)),
            y_range: Some((f64::NAN, 3.0)),
            ..LinePlot::new("bad ranges", "x", "y")
        }
        .with_series(Series::line("a", vec![(1.0, 1.0), (1.0, 2.0)])),
        LinePlot::new("tiny", "x", "y")
            .with_series(Series::line("a", vec![(1e-300, 0.0), (2e-300, 1e-300)])),
    ];
    for (i, p) in plots.iter().enumerate() {
        for ext in ["png", "svg"] {
            let f = dir.join(&format!("p{i}.{ext}"));
            p.save(&f).unwrap_or_else(|e| panic!("{}: {e}", p.title));
            check_image(&f, &p.title);
        }
    }
}

#[test]
fn failure_envelope_with_equal_aspect() {
    let dir = TempDir::new("plot-envelope");
    let env: Vec<(f64, f64)> = (0..=64)
        .map(|k| {
            let t = k as f64 / 64.0 * std::f64::consts::TAU;
            (4e6 * t.cos() - 2e7, 1e7 * t.sin() - 2e7)
        })
        .collect();
    let p = LinePlot {
        equal_aspect: true,
        ..LinePlot::new("Failure envelope", "σ_1 (Pa)", "σ_2 (Pa)")
    }
    .with_series(Series::new("envelope", env, SeriesStyle::LineAndPoints));
    for ext in ["png", "svg"] {
        let f = dir.join(&format!("env.{ext}"));
        p.save(&f).unwrap();
        check_image(&f, "Failure envelope");
    }
}

#[test]
fn histogram_png_and_svg() {
    let dir = TempDir::new("plot-hist");
    let h = bond_histogram();
    for ext in ["png", "svg"] {
        let f = dir.join(&format!("hist.{ext}"));
        h.save(&f).unwrap();
        check_image(&f, "Bond directions");
    }
    let empty = Histogram::new("nothing", "x", "y", vec![], vec![]);
    empty.save(dir.join("empty.png")).unwrap();
    check_image(&dir.join("empty.png"), "");
}

#[test]
fn figure_grid_png_and_svg() {
    let dir = TempDir::new("plot-grid");
    let e = LinePlot::new("Young's modulus", "G_b/E_b", "E/E_b")
        .with_series(Series::points(
            "static",
            vec![(0.0, 0.1), (0.5, 0.2), (1.0, 0.3)],
        ))
        .with_series(Series::dashed("analytical", vec![(0.0, 0.12), (1.0, 0.33)]));
    let nu = LinePlot::new("Poisson's ratio", "G_b/E_b", "ν")
        .with_series(Series::line("", vec![(0.0, 0.25), (1.0, 0.0)]));
    let fig = Figure::grid(
        2,
        2,
        vec![Panel::from(e), nu.into(), bond_histogram().into()],
    );
    assert_eq!(fig.size, (1400, 1000));
    for ext in ["png", "svg"] {
        let f = dir.join(&format!("grid.{ext}"));
        fig.save(&f).unwrap();
        check_image(&f, "Poisson");
    }
}

#[test]
fn bad_plot_requests_are_errors_and_create_no_file() {
    let dir = TempDir::new("plot-bad");
    let f = dir.join("plot.pdf");
    let e = stress_strain().save(&f).unwrap_err();
    assert!(matches!(e, IoError::PlotFormat { .. }));
    assert!(e.to_string().contains("`.png` or `.svg`"), "{e}");
    assert!(!f.exists());

    let f = dir.join("h.png");
    let bad = Histogram::new("bad", "x", "y", vec![0.0, 1.0], vec![1.0, 2.0]);
    let e = bad.save(&f).unwrap_err();
    assert!(e.to_string().contains("2 bin edges for 2 values"), "{e}");
    let bad = Histogram::new("bad", "x", "y", vec![0.0, 1.0, 1.0], vec![1.0, 2.0]);
    assert!(bad
        .save(&f)
        .unwrap_err()
        .to_string()
        .contains("strictly increasing"));
    assert!(!f.exists());

    let fig = Figure::grid(1, 1, vec![bond_histogram().into(), bond_histogram().into()]);
    let e = fig.save(&f).unwrap_err();
    assert!(e.to_string().contains("cannot hold 2 panels"), "{e}");
    assert!(Figure::grid(0, 2, vec![]).save(&f).is_err());
    assert!(!f.exists());
}
