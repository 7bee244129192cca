//! `std` only: SVG figures with plotters' SVG backend (text stays SVG `<text>`, no fonts needed).
//!
//! [`draw_panel`] plots one or more `(x, y)` series in a panel of any drawing area;
//! [`panels_svg`] lays panels out on a grid; [`response_svg`] is the four-panel closed-loop
//! figure of the paper's Figs. 6/7.

use crate::trace::Trace;
use plotters::coord::Shift;
use plotters::prelude::*;

/// A plotting failure (plotters' message).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plot error: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

fn perr<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// One labelled line.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text (empty: no legend entry).
    pub label: String,
    /// The points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
        }
    }
}

/// One panel: a title, axis labels and its series.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Caption above the panel.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// The lines, drawn in order with a fixed colour cycle.
    pub series: Vec<Series>,
    /// Vertical marker lines at x, with a label (e.g. where a run stopped early).
    pub markers: Vec<(f64, String)>,
}

impl Panel {
    /// A panel without series.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            markers: Vec::new(),
        }
    }

    /// Adds a vertical marker line at `x` with a label (builder style).
    pub fn with_marker(mut self, x: f64, label: impl Into<String>) -> Self {
        self.markers.push((x, label.into()));
        self
    }

    /// Adds a series (builder style).
    pub fn with(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(0, 0, 0),
];

fn axis_range(vals: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        0.5 * lo.abs().max(1e-12)
    };
    (lo - pad)..(hi + pad)
}

/// Draws `panel` into `area` (any plotters backend), with axes, labels and a legend when
/// some series has a label.
pub fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), PlotError> {
    let pts = || panel.series.iter().flat_map(|s| s.points.iter());
    let xr = {
        let mut r = axis_range(pts().map(|p| p.0));
        // No padding on x for time axes that start at a round value.
        if let (Some(lo), Some(hi)) = (
            pts()
                .map(|p| p.0)
                .filter(|v| v.is_finite())
                .reduce(f64::min),
            pts()
                .map(|p| p.0)
                .filter(|v| v.is_finite())
                .reduce(f64::max),
        ) {
            if hi > lo {
                r = lo..hi;
            }
        }
        r
    };
    let yr = axis_range(pts().map(|p| p.1));
    let xr = match panel
        .markers
        .iter()
        .map(|m| m.0)
        .filter(|x| x.is_finite())
        .reduce(f64::max)
    {
        Some(m) if m > xr.end => xr.start..m,
        _ => xr,
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(xr, yr.clone())
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(perr)?;
    let mut any_label = false;
    for (i, s) in panel.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let style = ShapeStyle::from(&color).stroke_width(2);
        let line = LineSeries::new(
            s.points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite()),
            style,
        );
        let anno = chart.draw_series(line).map_err(perr)?;
        if !s.label.is_empty() {
            any_label = true;
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    ShapeStyle::from(&color).stroke_width(2),
                )
            });
        }
    }
    for (x, label) in &panel.markers {
        if !x.is_finite() {
            continue;
        }
        let (y0, y1) = (yr.start, yr.end);
        let red = RGBColor(200, 0, 0);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(*x, y0), (*x, y1)],
                ShapeStyle::from(&red).stroke_width(2),
            )))
            .map_err(perr)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (*x, y1),
                ("sans-serif", 14).into_font().color(&red),
            )))
            .map_err(perr)?;
    }
    if any_label {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(perr)?;
    }
    Ok(())
}

/// Renders `panels` row by row on a `(rows, cols)` grid into an SVG string of `size` pixels.
pub fn panels_svg(
    panels: &[Panel],
    grid: (usize, usize),
    size: (u32, u32),
) -> Result<String, PlotError> {
    if grid.0 * grid.1 < panels.len() {
        return Err(PlotError(format!(
            "{} panels do not fit a {}x{} grid",
            panels.len(),
            grid.0,
            grid.1
        )));
    }
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(perr)?;
        let areas = root.split_evenly(grid);
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present().map_err(perr)?;
    }
    Ok(buf)
}

/// The four panels of Figs. 6/7 from a trace: (a) θ and y_d in deg, (b) ω in rad/s,
/// (c) V_ap in V, (d) u in V, all against time in ms.
pub fn response_panels(trace: &Trace) -> [Panel; 4] {
    let ms = |s: &crate::sim::Sample| s.t * 1e3;
    let deg = 180.0 / std::f64::consts::PI;
    [
        Panel::new("(a) tilt angle", "t (ms)", "theta (deg)")
            .with("theta", trace.series(ms, |s| s.theta * deg))
            .with("y_d", trace.series(ms, |s| s.yd * deg)),
        Panel::new("(b) angular velocity", "t (ms)", "omega (rad/s)")
            .with("", trace.series(ms, |s| s.omega)),
        Panel::new("(c) actuation voltage", "t (ms)", "V_ap (V)")
            .with("", trace.series(ms, |s| s.vap)),
        Panel::new("(d) control signal", "t (ms)", "u (V)").with("", trace.series(ms, |s| s.u)),
    ]
}

/// The Figs. 6/7 figure as an SVG string (2×2 panels, 1200×900 px).
pub fn response_svg(trace: &Trace) -> Result<String, PlotError> {
    panels_svg(&response_panels(trace), (2, 2), (1200, 900))
}

/// As [`response_svg`], with a vertical line and the reason in every panel at `stop` =
/// (t in s, reason) when the run stopped early.
pub fn response_svg_stopped(trace: &Trace, stop: Option<(f64, &str)>) -> Result<String, PlotError> {
    let mut panels = response_panels(trace);
    if let Some((t, reason)) = stop {
        for p in &mut panels {
            p.markers.push((t * 1e3, format!("stopped: {reason}")));
        }
    }
    panels_svg(&panels, (2, 2), (1200, 900))
}
