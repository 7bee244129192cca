//! `std` only: SVG figures with plotters' SVG backend (text stays SVG `<text>`, no fonts needed).
//!
//! [`draw_panel`] plots one or more `(x, y)` series in a panel of any drawing area;
//! [`panels_svg`] and [`figure_svg`] lay panels out on a grid; [`response_svg`] is the
//! six-panel closed-loop figure of the paper's Figs. 6/7.
//!
//! The SVG is kept to what browsers, librsvg (`rsvg-convert`) and ImageMagick's own renderer
//! draw alike: every line is a `<polyline fill="none">`, colours are opaque (no `opacity`
//! below 1 on lines), and no text is rotated (the y-axis label sits above the axis).
//! Axes are fitted to the data, with tick labels formatted for their range and label areas
//! sized to them.

use crate::trace::Trace;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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
    /// Drawn dashed (e.g. a reference the solid line lies on).
    pub dashed: bool,
}

impl Series {
    /// A solid series from a label and points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            dashed: false,
        }
    }
}

/// A labelled reference line at a value of one axis.
#[derive(Clone, Debug, PartialEq)]
pub struct RefLine {
    /// The x (vertical line) or y (horizontal line) value, in data units.
    pub at: f64,
    /// Text next to the line.
    pub label: String,
}

/// One panel: a title, axis labels, its series and annotations.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Caption above the panel.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label (drawn above the y axis).
    pub y_label: String,
    /// The lines, drawn in order with a fixed colour cycle.
    pub series: Vec<Series>,
    /// Red vertical lines at x, with a label (e.g. where a run stopped early); they widen the
    /// x axis if they lie beyond the data.
    pub markers: Vec<(f64, String)>,
    /// Dashed grey vertical reference lines (drawn only inside the x range of the data).
    pub vlines: Vec<RefLine>,
    /// Dashed grey horizontal reference lines (the y axis always includes them).
    pub hlines: Vec<RefLine>,
    /// Labelled points `(x, y, label)`, drawn as dots.
    pub points: Vec<(f64, f64, String)>,
    /// Logarithmic y axis: values ≤ 0 are skipped, and values more than [`LOG_DECADES`]
    /// decades below the largest are drawn at that floor.
    pub y_log: bool,
}

/// Decades a logarithmic panel shows below its largest value.
pub const LOG_DECADES: f64 = 16.0;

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
            vlines: Vec::new(),
            hlines: Vec::new(),
            points: Vec::new(),
            y_log: false,
        }
    }

    /// Adds a vertical marker line at `x` with a label (builder style).
    pub fn with_marker(mut self, x: f64, label: impl Into<String>) -> Self {
        self.markers.push((x, label.into()));
        self
    }

    /// Adds a solid series (builder style).
    pub fn with(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }

    /// Adds a dashed series (builder style).
    pub fn with_dashed(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        let mut s = Series::new(label, points);
        s.dashed = true;
        self.series.push(s);
        self
    }

    /// Adds a dashed vertical reference line at `x` (builder style).
    pub fn with_vline(mut self, x: f64, label: impl Into<String>) -> Self {
        self.vlines.push(RefLine {
            at: x,
            label: label.into(),
        });
        self
    }

    /// Adds a dashed horizontal reference line at `y` (builder style).
    pub fn with_hline(mut self, y: f64, label: impl Into<String>) -> Self {
        self.hlines.push(RefLine {
            at: y,
            label: label.into(),
        });
        self
    }

    /// Adds a labelled dot at `(x, y)` (builder style).
    pub fn with_point(mut self, x: f64, y: f64, label: impl Into<String>) -> Self {
        self.points.push((x, y, label.into()));
        self
    }

    /// Makes the y axis logarithmic (builder style).
    pub fn log_y(mut self) -> Self {
        self.y_log = true;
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
const STOP_RED: RGBColor = RGBColor(200, 0, 0);
const REF_GREY: RGBColor = RGBColor(90, 90, 90);
const GRID_GREY: RGBColor = RGBColor(225, 225, 225);
const FONT: &str = "sans-serif";
const LABEL_PX: u32 = 12;
/// Advance of a character of the tick-label font, px (DejaVu Sans digits at 12 px: 7.6).
const CHAR_PX: f64 = 7.6;
const TICKS: usize = 8;
/// Height of a panel's head: its caption and the y label.
const HEAD_PX: u32 = 46;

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

/// The smallest and largest finite value, if any.
fn extent(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    vals.filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Tick labels of one axis: fixed or scientific notation with as few digits as tell the
/// ticks apart; on a logarithmic axis (values are log10) the labels are powers of ten.
#[derive(Clone, Copy, Debug)]
struct TickFormat {
    log: bool,
    sci: bool,
    digits: usize,
}

impl TickFormat {
    fn for_range(range: &std::ops::Range<f64>, log: bool) -> (Self, Vec<f64>) {
        let keys = RangedCoordf64::from(range.clone()).key_points(TICKS);
        let step = keys
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
        let step = if step.is_finite() {
            step
        } else {
            (range.end - range.start).abs().max(f64::MIN_POSITIVE)
        };
        if log {
            return (
                TickFormat {
                    log,
                    sci: true,
                    digits: 0,
                },
                keys,
            );
        }
        let mag = keys.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let sci = mag > 0.0 && !(1e-3..1e5).contains(&mag);
        let mut f = TickFormat {
            log,
            sci,
            digits: 6,
        };
        for d in 0..=6 {
            let t = TickFormat { digits: d, ..f };
            let exact = keys.iter().all(|&v| {
                t.label(v)
                    .parse::<f64>()
                    .is_ok_and(|p| (p - v).abs() <= 1e-6 * step)
            });
            if exact {
                f = t;
                break;
            }
        }
        (f, keys)
    }

    fn label(&self, v: f64) -> String {
        if self.log {
            let r = v.round();
            return if (v - r).abs() < 1e-9 {
                match r as i64 {
                    0 => "1".into(),
                    e => format!("1e{e}"),
                }
            } else {
                format!("{:.0e}", 10f64.powf(v))
            };
        }
        if v == 0.0 || v.abs() < 1e-300 {
            return "0".into();
        }
        if self.sci {
            format!("{:.*e}", self.digits, v)
        } else {
            format!("{:.*}", self.digits, v)
        }
    }

    fn widest(&self, keys: &[f64]) -> usize {
        keys.iter()
            .map(|&v| self.label(v).chars().count())
            .max()
            .unwrap_or(1)
    }
}

/// The corner of the plot (in data coordinates) with the fewest data points, for the legend.
fn legend_corner(
    pts: &[(f64, f64)],
    xr: &std::ops::Range<f64>,
    yr: &std::ops::Range<f64>,
) -> SeriesLabelPosition {
    let (w, h) = (xr.end - xr.start, yr.end - yr.start);
    let region = |right: bool, top: bool| {
        let x = if right {
            (xr.end - 0.35 * w)..=xr.end
        } else {
            xr.start..=(xr.start + 0.35 * w)
        };
        let y = if top {
            (yr.end - 0.3 * h)..=yr.end
        } else {
            yr.start..=(yr.start + 0.3 * h)
        };
        pts.iter()
            .filter(|(px, py)| x.contains(px) && y.contains(py))
            .count()
    };
    [
        (true, true, SeriesLabelPosition::UpperRight),
        (false, true, SeriesLabelPosition::UpperLeft),
        (true, false, SeriesLabelPosition::LowerRight),
        (false, false, SeriesLabelPosition::LowerLeft),
    ]
    .into_iter()
    .min_by_key(|(r, t, _)| region(*r, *t))
    .map_or(SeriesLabelPosition::UpperRight, |c| c.2)
}

/// Draws `panel` into `area` (any plotters backend), with axes, labels and a legend when
/// some series has a label.
#[expect(
    clippy::too_many_lines,
    reason = "over the 150-line rule; to be split along its seams"
)]
pub fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), PlotError> {
    // y values as drawn: log10 on a logarithmic axis, clamped to its floor (the smallest
    // positive value, but at most LOG_DECADES below the largest).
    let log_floor = panel.y_log.then(|| {
        extent(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(panel.hlines.iter().map(|l| l.at))
                .chain(panel.points.iter().map(|p| p.1))
                .filter(|v| *v > 0.0)
                .map(f64::log10),
        )
        .map_or(0.0, |(lo, hi)| lo.max(hi - LOG_DECADES))
    });
    let ty = |y: f64| match log_floor {
        Some(floor) if y > 0.0 => y.log10().max(floor),
        Some(_) => f64::NAN,
        None => y,
    };
    let series: Vec<Vec<(f64, f64)>> = panel
        .series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .map(|&(x, y)| (x, ty(y)))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect()
        })
        .collect();
    let all: Vec<(f64, f64)> = series.iter().flatten().copied().collect();
    let dots: Vec<(f64, f64, &str)> = panel
        .points
        .iter()
        .map(|(x, y, l)| (*x, ty(*y), l.as_str()))
        .filter(|(x, y, _)| x.is_finite() && y.is_finite())
        .collect();

    // x: the data's extent (no padding), widened to stop markers beyond it.
    let xs = || all.iter().map(|p| p.0).chain(dots.iter().map(|d| d.0));
    let mut xr = match extent(xs()) {
        Some((lo, hi)) if hi > lo => lo..hi,
        _ => axis_range(xs()),
    };
    if let Some(m) = extent(panel.markers.iter().map(|m| m.0)) {
        xr = xr.start.min(m.0)..xr.end.max(m.1);
    }
    let yr = axis_range(
        all.iter()
            .map(|p| p.1)
            .chain(dots.iter().map(|d| d.1))
            .chain(panel.hlines.iter().map(|l| ty(l.at))),
    );

    let (xf, xkeys) = TickFormat::for_range(&xr, false);
    let (yf, ykeys) = TickFormat::for_range(&yr, panel.y_log);
    let y_area = (14.0 + CHAR_PX * yf.widest(&ykeys) as f64).ceil() as u32;
    let last_x = xkeys.last().map_or(1, |&v| xf.label(v).chars().count());
    let right = (12.0 + 0.5 * CHAR_PX * last_x as f64).ceil() as u32;
    let fx = move |v: &f64| xf.label(*v);
    let fy = move |v: &f64| yf.label(*v);

    // The caption and, below it at the left, the y label (horizontal: rotated text renders
    // differently across SVG renderers), then the chart.
    let (head, body) = area.split_vertically(HEAD_PX);
    let width = area.dim_in_pixel().0 as i32;
    head.draw(&Text::new(
        panel.title.clone(),
        (width / 2, 4),
        (FONT, 18)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(perr)?;
    let mut chart = ChartBuilder::on(&body)
        .margin(10)
        .margin_top(4)
        .margin_right(right)
        .x_label_area_size(42)
        .y_label_area_size(y_area)
        .build_cartesian_2d(xr.clone(), yr.clone())
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .x_labels(TICKS)
        .y_labels(TICKS)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .max_light_lines(0)
        .bold_line_style(GRID_GREY)
        .axis_style(BLACK)
        .label_style((FONT, LABEL_PX))
        .axis_desc_style((FONT, 13))
        .draw()
        .map_err(perr)?;

    let mut any_label = false;
    for (i, (s, pts)) in panel.series.iter().zip(&series).enumerate() {
        let color = COLORS[i % COLORS.len()];
        let style = ShapeStyle::from(&color).stroke_width(2);
        let anno = if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.iter().copied(), 9, 6, style))
                .map_err(perr)?
        } else {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .map_err(perr)?
        };
        if !s.label.is_empty() {
            any_label = true;
            let dashed = s.dashed;
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                let st = ShapeStyle::from(&color).stroke_width(2);
                if dashed {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (8, 0)], st)
                        + PathElement::new(vec![(12, 0), (20, 0)], st)
                } else {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (20, 0)], st)
                        + PathElement::new(vec![(20, 0), (20, 0)], st)
                }
            });
        }
    }

    // What the legend must not cover: the data, the dots, and the labels of the reference
    // lines (a horizontal line's at its left end, a vertical line's at its top).
    let mut occupied = all.clone();
    let along = |a: f64, b: f64| (0..=20).map(move |i| a + (b - a) * i as f64 / 20.0);
    let (w, h) = (xr.end - xr.start, yr.end - yr.start);
    for l in &panel.hlines {
        occupied.extend(along(xr.start, xr.start + 0.3 * w).map(|x| (x, ty(l.at))));
    }
    for x in panel
        .markers
        .iter()
        .map(|m| m.0)
        .chain(panel.vlines.iter().map(|l| l.at))
    {
        occupied.extend(along(yr.end - 0.15 * h, yr.end).map(|y| (x, y)));
    }
    occupied.extend(dots.iter().map(|d| (d.0, d.1)));
    // Labels go to the side of their point that faces the middle of the plot; only near the
    // right edge do they extend to the left.
    let mid_x = xr.start + 0.7 * (xr.end - xr.start);
    let mid_y = 0.5 * (yr.start + yr.end);
    let side = |x: f64, y: f64| {
        let h = if x > mid_x {
            (HPos::Right, -6)
        } else {
            (HPos::Left, 6)
        };
        let v = if y > mid_y {
            (VPos::Top, 6)
        } else {
            (VPos::Bottom, -6)
        };
        (Pos::new(h.0, v.0), (h.1, v.1))
    };
    let vertical = |x: f64, color: RGBColor, dashed: bool, label: &str, row: i32| {
        let style = ShapeStyle::from(&color).stroke_width(if dashed { 1 } else { 2 });
        let (pos, (dx, _)) = side(x, yr.end);
        let pts = vec![(x, yr.start), (x, yr.end)];
        (pts, style, pos, dx, row, label.to_string())
    };
    let mut verticals = Vec::new();
    for (row, (x, label)) in panel.markers.iter().enumerate() {
        if x.is_finite() {
            verticals.push((vertical(*x, STOP_RED, false, label, row as i32), false));
        }
    }
    for (row, l) in panel.vlines.iter().enumerate() {
        if l.at.is_finite() && xr.start <= l.at && l.at <= xr.end {
            let row = (row + panel.markers.len()) as i32;
            verticals.push((vertical(l.at, REF_GREY, true, &l.label, row), true));
        }
    }
    for ((pts, style, pos, dx, row, label), dashed) in verticals {
        if dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.iter().copied(), 6, 4, style))
                .map_err(perr)?;
        } else {
            chart
                .draw_series(std::iter::once(PathElement::new(pts.clone(), style)))
                .map_err(perr)?;
        }
        let font = (FONT, LABEL_PX)
            .into_font()
            .color(&style.color)
            .pos(Pos::new(pos.h_pos, VPos::Top));
        chart
            .draw_series(std::iter::once(
                EmptyElement::at(pts[1]) + Text::new(label, (dx, 4 + 16 * row), font),
            ))
            .map_err(perr)?;
    }
    for l in &panel.hlines {
        let y = ty(l.at);
        if !y.is_finite() {
            continue;
        }
        let style = ShapeStyle::from(&REF_GREY).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                [(xr.start, y), (xr.end, y)],
                6,
                4,
                style,
            ))
            .map_err(perr)?;
        let font = (FONT, LABEL_PX)
            .into_font()
            .color(&REF_GREY)
            .pos(Pos::new(HPos::Left, VPos::Bottom));
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((xr.start, y)) + Text::new(l.label.clone(), (6, -3), font),
            ))
            .map_err(perr)?;
    }
    for &(x, y, label) in &dots {
        let (pos, off) = side(x, y);
        let font = (FONT, LABEL_PX).into_font().color(&BLACK).pos(pos);
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((x, y))
                    + Circle::new((0, 0), 4, ShapeStyle::from(&BLACK).filled())
                    + Text::new(label.to_string(), off, font),
            ))
            .map_err(perr)?;
    }
    if any_label {
        chart
            .configure_series_labels()
            .position(legend_corner(&occupied, &xr, &yr))
            .label_font((FONT, LABEL_PX))
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()
            .map_err(perr)?;
    }
    let (px, _) = chart.plotting_area().get_pixel_range();
    let (hx, _) = head.get_pixel_range();
    head.draw(&Text::new(
        panel.y_label.clone(),
        (px.start - hx.start - y_area as i32 + 4, HEAD_PX as i32 - 2),
        (FONT, 13)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Bottom)),
    ))
    .map_err(perr)?;
    Ok(())
}

/// Renders `panels` row by row on a `(rows, cols)` grid into an SVG string of `size` pixels.
pub fn panels_svg(
    panels: &[Panel],
    grid: (usize, usize),
    size: (u32, u32),
) -> Result<String, PlotError> {
    figure_svg("", panels, grid, size)
}

/// As [`panels_svg`], under a figure title (none when `title` is empty).
pub fn figure_svg(
    title: &str,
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
        let body = if title.is_empty() {
            root.clone()
        } else {
            root.titled(title, (FONT, 20)).map_err(perr)?
        };
        let areas = body.split_evenly(grid);
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present().map_err(perr)?;
    }
    Ok(fold_text_dy(&buf))
}

/// The value of attribute `name` in one SVG tag.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(&tag[start..end])
}

/// One `<text …` tag with its `dy` (in em, or ex taken as ½ em, of its font size) folded
/// into `y`; `None` if it has no such `dy`.
fn fold_tag(tag: &str) -> Option<String> {
    let y_text = attr(tag, "y")?;
    let y: f64 = y_text.parse().ok()?;
    let size: f64 = attr(tag, "font-size")?.parse().ok()?;
    let dy = attr(tag, "dy")?;
    let em = match (dy.strip_suffix("em"), dy.strip_suffix("ex")) {
        (Some(v), _) => v.parse::<f64>().ok()?,
        (None, Some(v)) => 0.5 * v.parse::<f64>().ok()?,
        _ => return None,
    };
    let folded = tag.replacen(&format!(" dy=\"{dy}\""), "", 1);
    Some(folded.replacen(
        &format!(" y=\"{y_text}\""),
        &format!(" y=\"{:.1}\"", y + em * size),
        1,
    ))
}

/// Folds every text's `dy` into its `y`: ImageMagick's renderer ignores `dy`, so text
/// placed by a baseline shift would sit elsewhere there than in a browser or librsvg.
fn fold_text_dy(svg: &str) -> String {
    let mut out = String::with_capacity(svg.len());
    let mut rest = svg;
    while let Some(i) = rest.find("<text ") {
        out.push_str(&rest[..i]);
        let end = rest[i..].find('>').map_or(rest.len(), |j| i + j);
        let tag = &rest[i..end];
        match fold_tag(tag) {
            Some(t) => out.push_str(&t),
            None => out.push_str(tag),
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

/// The six panels of Figs. 6/7 from a trace and the barrier bounds κ: (a) θ and y_d (dashed)
/// in deg, (b) the tracking error θ − y_d in rad, (c) ω in rad/s, (d) V_ap in V, (e) u in V,
/// (f) |z_i|/κ_i on a log scale with the barrier at 1, all against time in ms.
pub fn response_panels(trace: &Trace, kappa: [f64; 3]) -> [Panel; 6] {
    let ms = |s: &crate::sim::Sample| s.t * 1e3;
    let deg = 180.0 / core::f64::consts::PI;
    let ratio =
        |z: fn(&crate::sim::Sample) -> f64, k: f64| trace.series(ms, move |s| z(s).abs() / k);
    [
        Panel::new("(a) tilt angle", "t (ms)", "theta (deg)")
            .with("theta", trace.series(ms, |s| s.theta * deg))
            .with_dashed("y_d", trace.series(ms, |s| s.yd * deg)),
        Panel::new("(b) tracking error", "t (ms)", "theta - y_d (rad)")
            .with("", trace.series(ms, |s| s.theta - s.yd)),
        Panel::new("(c) angular velocity", "t (ms)", "omega (rad/s)")
            .with("", trace.series(ms, |s| s.omega)),
        Panel::new("(d) actuation voltage", "t (ms)", "V_ap (V)")
            .with("", trace.series(ms, |s| s.vap)),
        Panel::new("(e) control signal", "t (ms)", "u (V)").with("", trace.series(ms, |s| s.u)),
        Panel::new(
            "(f) barrier errors (log scale)",
            "t (ms)",
            "|z_i| / kappa_i",
        )
        .log_y()
        .with("|z1|/kappa1", ratio(|s| s.z1, kappa[0]))
        .with("|z2|/kappa2", ratio(|s| s.z2, kappa[1]))
        .with("|z3|/kappa3", ratio(|s| s.z3, kappa[2]))
        .with_hline(1.0, "barrier |z_i| = kappa_i"),
    ]
}

/// The Figs. 6/7 figure as an SVG string (3×2 panels, 1200×1260 px) under `title` (e.g. the
/// device and the scenario), with a vertical line and the reason in every panel at `stop` =
/// (t in s, reason) when the run stopped early.
pub fn response_svg(
    trace: &Trace,
    title: &str,
    kappa: [f64; 3],
    stop: Option<(f64, &str)>,
) -> Result<String, PlotError> {
    let mut panels = response_panels(trace, kappa);
    if let Some((t, reason)) = stop {
        for p in &mut panels {
            p.markers.push((t * 1e3, format!("stopped: {reason}")));
        }
    }
    figure_svg(title, &panels, (3, 2), (1200, 1260))
}
