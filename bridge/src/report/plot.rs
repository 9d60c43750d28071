//! SVG figures (plotters).
//!
//! * [`error_band_svg`]: one value per trial (e.g. mean prediction error, or mean safety
//!   distance) with a shaded ±1 std band per series, over coloured background spans for the
//!   trial classes (the paper's Fig. 4).
//! * [`scatter_svg`]: labelled point clouds (e.g. safety vs efficiency per trial).

use plotters::prelude::*;
use std::path::Path;

/// Errors drawing a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The plotting backend failed (I/O or layout).
    #[error("{path}: drawing failed: {message}")]
    Draw {
        /// Output file.
        path: String,
        /// Backend message.
        message: String,
    },
    /// Nothing to draw or inconsistent lengths.
    #[error("{0}")]
    Input(String),
}

/// One series of per-trial values: `mean[i] ± std[i]` for trial `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSeries {
    /// Legend label.
    pub label: String,
    /// Per-trial centre value.
    pub mean: Vec<f64>,
    /// Per-trial standard deviation (band half-width).
    pub std: Vec<f64>,
}

/// A run of consecutive trials of one class, drawn as a background rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassSpan {
    /// First trial index (inclusive).
    pub start: usize,
    /// Last trial index (exclusive).
    pub end: usize,
    /// Class name (written at the top of the span).
    pub label: String,
}

/// Axis and title text of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Labels {
    /// Title.
    pub title: String,
    /// X axis description.
    pub x: String,
    /// Y axis description.
    pub y: String,
}

/// Spans of equal consecutive class ids, e.g. `[0,0,1,1,1] → [0..2, 2..5]`.
pub fn spans_of(classes: &[u32], name: impl Fn(u32) -> String) -> Vec<ClassSpan> {
    let mut out: Vec<ClassSpan> = Vec::new();
    for (i, &c) in classes.iter().enumerate() {
        match out.last_mut() {
            Some(s) if i > 0 && classes[i - 1] == c => s.end = i + 1,
            _ => out.push(ClassSpan {
                start: i,
                end: i + 1,
                label: name(c),
            }),
        }
    }
    out
}

const SERIES_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
const CLASS_COLOURS: [RGBColor; 5] = [
    RGBColor(230, 240, 255),
    RGBColor(255, 240, 225),
    RGBColor(230, 250, 230),
    RGBColor(248, 230, 248),
    RGBColor(245, 245, 220),
];

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError::Draw {
        path: path.display().to_string(),
        message,
    }
}

/// Draws per-trial bands (x = trial index, y = value) over class backgrounds into an SVG file.
pub fn error_band_svg(
    path: &Path,
    labels: &Labels,
    series: &[BandSeries],
    classes: &[ClassSpan],
) -> Result<(), PlotError> {
    let n = series.first().map(|s| s.mean.len()).unwrap_or(0);
    if n == 0 || series.iter().any(|s| s.mean.len() != n || s.std.len() != n) {
        return Err(PlotError::Input(
            "band plot needs ≥ 1 series of equal, non-zero length".into(),
        ));
    }
    let e = draw_err(path);
    let ymax = series
        .iter()
        .flat_map(|s| s.mean.iter().zip(&s.std).map(|(m, d)| m + d))
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max)
        .max(1e-6)
        * 1.08;
    let root = SVGBackend::new(path, (1100, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&labels.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..ymax)
        .map_err(|x| e(x.to_string()))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc(&labels.x)
        .y_desc(&labels.y)
        .draw()
        .map_err(|x| e(x.to_string()))?;
    for (k, c) in classes.iter().enumerate() {
        let colour = CLASS_COLOURS[k % CLASS_COLOURS.len()];
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(c.start as f64 - 0.5, 0.0), (c.end as f64 - 0.5, ymax)],
                colour.filled(),
            )))
            .map_err(|x| e(x.to_string()))?;
        chart
            .draw_series(std::iter::once(Text::new(
                c.label.clone(),
                (c.start as f64, ymax * 0.97),
                ("sans-serif", 14).into_font().color(&BLACK.mix(0.6)),
            )))
            .map_err(|x| e(x.to_string()))?;
    }
    for (k, s) in series.iter().enumerate() {
        let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
        let mut band: Vec<(f64, f64)> = (0..n)
            .map(|i| (i as f64, (s.mean[i] + s.std[i]).min(ymax)))
            .collect();
        band.extend(
            (0..n)
                .rev()
                .map(|i| (i as f64, (s.mean[i] - s.std[i]).max(0.0))),
        );
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.18).filled(),
            )))
            .map_err(|x| e(x.to_string()))?;
        chart
            .draw_series(LineSeries::new(
                (0..n).map(|i| (i as f64, s.mean[i])),
                colour.stroke_width(2),
            ))
            .map_err(|x| e(x.to_string()))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

/// One labelled point cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterSeries {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
}

/// Draws labelled point clouds into an SVG file (axes fitted to the data with 5 % margins).
pub fn scatter_svg(
    path: &Path,
    labels: &Labels,
    series: &[ScatterSeries],
) -> Result<(), PlotError> {
    xy_svg(path, labels, series, false)
}

/// Draws labelled polylines with markers (e.g. a metric against a swept parameter; points in
/// the order given) into an SVG file, axes fitted as for [`scatter_svg`].
pub fn line_svg(path: &Path, labels: &Labels, series: &[ScatterSeries]) -> Result<(), PlotError> {
    xy_svg(path, labels, series, true)
}

fn xy_svg(
    path: &Path,
    labels: &Labels,
    series: &[ScatterSeries],
    lines: bool,
) -> Result<(), PlotError> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(PlotError::Input(
            "scatter plot needs at least one finite point".into(),
        ));
    }
    let e = draw_err(path);
    let range = |f: fn(&(f64, f64)) -> f64| {
        let lo = pts.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        let pad = ((hi - lo) * 0.05).max(1e-6);
        (lo - pad)..(hi + pad)
    };
    let root = SVGBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&labels.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(range(|p| p.0), range(|p| p.1))
        .map_err(|x| e(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(&labels.x)
        .y_desc(&labels.y)
        .draw()
        .map_err(|x| e(x.to_string()))?;
    for (k, s) in series.iter().enumerate() {
        let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
        if lines {
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()),
                    colour.stroke_width(2),
                ))
                .map_err(|x| e(x.to_string()))?;
        }
        chart
            .draw_series(s.points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .map_err(|x| e(x.to_string()))?
            .label(s.label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_group_consecutive_classes() {
        let s = spans_of(&[0, 0, 1, 1, 1, 0], |c| format!("c{c}"));
        assert_eq!(
            s.iter().map(|s| (s.start, s.end)).collect::<Vec<_>>(),
            vec![(0, 2), (2, 5), (5, 6)]
        );
        assert_eq!(s[1].label, "c1");
    }

    #[test]
    fn writes_svg_files() {
        let dir = tempfile::tempdir().unwrap();
        let labels = Labels {
            title: "t".into(),
            x: "trial".into(),
            y: "error (m)".into(),
        };
        let band = BandSeries {
            label: "a".into(),
            mean: vec![0.1, 0.2, 0.15],
            std: vec![0.01, 0.02, 0.0],
        };
        let p = dir.path().join("band.svg");
        error_band_svg(
            &p,
            &labels,
            std::slice::from_ref(&band),
            &spans_of(&[0, 0, 1], |c| c.to_string()),
        )
        .unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("<polygon") && text.contains("error (m)")
        );
        let mut short = band;
        short.std.pop();
        assert!(matches!(
            error_band_svg(&p, &labels, &[short], &[]),
            Err(PlotError::Input(_))
        ));
        let q = dir.path().join("scatter.svg");
        scatter_svg(
            &q,
            &labels,
            &[ScatterSeries {
                label: "s".into(),
                points: vec![(0.0, 1.0), (1.0, 2.0)],
            }],
        )
        .unwrap();
        assert!(std::fs::read_to_string(&q).unwrap().contains("<circle"));
    }
}
