//! SVG figures (plotters, SVG backend only: no system font libraries).
//! Two kinds: line charts of several series (circular dashed, noncircular
//! solid, by convention of the callers) and equal-aspect x–y drawings for
//! pitch curves in mesh.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One curve of a figure.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Index into the palette.
    pub color: usize,
    pub dashed: bool,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 90, 181),
    RGBColor(220, 50, 32),
    RGBColor(0, 140, 70),
    RGBColor(150, 60, 170),
    RGBColor(230, 140, 0),
    RGBColor(90, 90, 90),
];

fn bounds(series: &[Series], pad: f64) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if x0 > x1 {
        return (0.0, 1.0, 0.0, 1.0);
    }
    let fix = |a: f64, b: f64| {
        if (b - a).abs() < 1e-300 {
            (a - 0.5 * a.abs().max(1e-12), b + 0.5 * b.abs().max(1e-12))
        } else {
            let d = (b - a) * pad;
            (a - d, b + d)
        }
    };
    let (xr, yr) = (fix(x0, x1), fix(y0, y1));
    let (xr, yr) = (drawable(xr.0, xr.1), drawable(yr.0, yr.1));
    (xr.start, xr.end, yr.start, yr.end)
}

/// An axis range plotters can draw: finite, within ±1e300 (a padding of
/// a range near f64::MAX overflows to ∞), in order, and wider than a few
/// ulps of its ends — plotters steps its tick marks through the range and
/// never arrives when a step adds nothing (a limit of 1e308 in a problem
/// file hung a chart for ever).
fn drawable(a: f64, b: f64) -> std::ops::Range<f64> {
    const LIM: f64 = 1e300;
    let clamp = |v: f64, fallback: f64| {
        if v.is_nan() {
            fallback
        } else {
            v.clamp(-LIM, LIM)
        }
    };
    let (a, b) = (clamp(a, 0.0), clamp(b, 1.0));
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    let min_span = 1e-9 * a.abs().max(b.abs()).max(1e-290);
    if b - a >= min_span {
        a..b
    } else {
        let c = 0.5 * (a + b);
        (c - min_span).max(-LIM)..(c + min_span).min(LIM)
    }
}

fn draw_series<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    series: &[Series],
) -> Result<(), String> {
    for s in series {
        let color = PALETTE[s.color % PALETTE.len()];
        let style = ShapeStyle::from(&color).stroke_width(2);
        let pts = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(|e| e.to_string())?;
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// The legend of a bar chart's series, boxed at the upper right (right of
/// `x_max`, where no bar reaches).
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// How a legend entry shows its curve.
#[derive(Clone)]
enum Swatch {
    Line(ShapeStyle),
    Dashed(ShapeStyle),
    /// A filled disc with an outline (a hub).
    Disc(ShapeStyle, ShapeStyle),
    Cross(ShapeStyle),
}

#[derive(Clone)]
struct LegendEntry {
    label: String,
    swatch: Swatch,
}

/// Height of a row of a legend strip.
const LEGEND_ROW: u32 = 22;

/// Crude width of a legend entry at 13 px sans-serif: the SVG backend has
/// no font metrics, so 7 px a character, generously.
fn legend_entry_width(label: &str) -> u32 {
    34 + (7.0 * label.chars().count() as f64).ceil() as u32 + 20
}

/// Legend entries in rows that wrap at `width` pixels (a label given twice
/// is shown once, where it first came).
fn legend_rows(entries: Vec<LegendEntry>, width: u32) -> Vec<Vec<LegendEntry>> {
    let mut rows: Vec<Vec<LegendEntry>> = Vec::new();
    let mut used = 0;
    let mut seen: Vec<String> = Vec::new();
    for e in entries {
        if e.label.is_empty() || seen.contains(&e.label) {
            continue;
        }
        seen.push(e.label.clone());
        let ew = legend_entry_width(&e.label);
        if rows.is_empty() || used + ew > width {
            rows.push(Vec::new());
            used = 0;
        }
        used += ew;
        rows.last_mut().expect("a row was pushed").push(e);
    }
    rows
}

/// Draws legend rows on `area` from pixel row `top`, `left` pixels in: a
/// strip of its own beside the plot, so that no entry can cover a curve
/// however many there are.
fn draw_legend_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    rows: &[Vec<LegendEntry>],
    top: u32,
    left: u32,
) -> Result<(), String> {
    let font =
        TextStyle::from(("sans-serif", 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    for (i, row) in rows.iter().enumerate() {
        let y = (top + i as u32 * LEGEND_ROW + LEGEND_ROW / 2) as i32;
        let mut x = left as i32;
        for e in row {
            match &e.swatch {
                Swatch::Line(style) => area
                    .draw(&PathElement::new(vec![(x, y), (x + 28, y)], *style))
                    .map_err(err)?,
                Swatch::Dashed(style) => {
                    for k in 0..3 {
                        let a = x + 2 + 10 * k;
                        area.draw(&PathElement::new(vec![(a, y), (a + 6, y)], *style))
                            .map_err(err)?;
                    }
                }
                Swatch::Disc(fill, outline) => {
                    area.draw(&Circle::new((x + 14, y), 6, *fill))
                        .map_err(err)?;
                    area.draw(&Circle::new((x + 14, y), 6, *outline))
                        .map_err(err)?;
                }
                Swatch::Cross(style) => area
                    .draw(&Cross::new((x + 14, y), 5, *style))
                    .map_err(err)?,
            }
            area.draw(&Text::new(e.label.clone(), (x + 34, y), font.clone()))
                .map_err(err)?;
            x += legend_entry_width(&e.label) as i32;
        }
    }
    Ok(())
}

/// A line chart with reference marks: horizontal limit lines (a limit, a
/// band's edges), vertical event lines (T_req), fixed ranges (a zoom) and
/// integer x ticks (iterations).
#[derive(Clone, Debug, Default)]
pub struct Chart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
    /// (y, label): drawn dotted grey across the plot, labelled at the right.
    pub hlines: Vec<(f64, String)>,
    /// (x, label): drawn dotted grey top to bottom, labelled at the top.
    pub vlines: Vec<(f64, String)>,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    pub integer_x: bool,
    /// A dot at every point of the curves (a sweep's points, which are
    /// the data; the lines only guide the eye).
    pub markers: bool,
    /// Points drawn as crosses only, no line (a sweep's points that did
    /// not converge or verify: shown, never joined to the curve).
    pub scatter: &'a [Series],
}

/// A line chart written as SVG text.
pub fn line_chart_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String, String> {
    chart_svg(&Chart {
        title,
        x_label,
        y_label,
        series,
        ..Chart::default()
    })
}

/// Size of a [`chart_svg`] without its legend, and its title's height.
const CHART_SIZE: (u32, u32) = (820, 480);
const CHART_TITLE: u32 = 34;
const CHART_MARGIN: u32 = 12;

/// A [`Chart`] written as SVG text. The legend is a strip of its own
/// between the title and the plot (the figure grows by its rows), so it
/// can cover no curve and no limit line.
pub fn chart_svg(c: &Chart<'_>) -> Result<String, String> {
    let series_style =
        |s: &Series| ShapeStyle::from(&PALETTE[s.color % PALETTE.len()]).stroke_width(2);
    let entries = c
        .series
        .iter()
        .map(|s| LegendEntry {
            label: s.label.clone(),
            swatch: if s.dashed {
                Swatch::Dashed(series_style(s))
            } else {
                Swatch::Line(series_style(s))
            },
        })
        .chain(c.scatter.iter().map(|s| LegendEntry {
            label: s.label.clone(),
            swatch: Swatch::Cross(series_style(s)),
        }))
        .collect();
    let rows = legend_rows(entries, CHART_SIZE.0 - 2 * CHART_MARGIN);
    let legend_h = rows.len() as u32 * LEGEND_ROW;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (CHART_SIZE.0, CHART_SIZE.1 + legend_h))
            .into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (top, plot_area) = root.split_vertically(CHART_TITLE + legend_h);
        top.draw(&Text::new(
            c.title.to_string(),
            (CHART_SIZE.0 as i32 / 2, 10),
            TextStyle::from(("sans-serif", 20).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(|e| e.to_string())?;
        draw_legend_strip(&top, &rows, CHART_TITLE, CHART_MARGIN)?;
        let all: Vec<Series> = c.series.iter().chain(c.scatter).cloned().collect();
        let (mut x0, mut x1, mut y0, mut y1) = bounds(&all, 0.05);
        // Limit lines inside the view: widen the range to show them.
        for (y, _) in &c.hlines {
            if y.is_finite() {
                let pad = 0.05 * (y1 - y0);
                y0 = y0.min(y - pad);
                y1 = y1.max(y + pad);
            }
        }
        if let Some((a, b)) = c.x_range {
            (x0, x1) = (a, b);
        }
        if let Some((a, b)) = c.y_range {
            (y0, y1) = (a, b);
        }
        let (xr, yr) = (drawable(x0, x1), drawable(y0, y1));
        (x0, x1, y0, y1) = (xr.start, xr.end, yr.start, yr.end);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(CHART_MARGIN)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        let int_fmt = |v: &f64| format!("{:.0}", v);
        // Small or huge values in scientific notation (plotters' default
        // prints 1e-6 as "0.0").
        let span = y0.abs().max(y1.abs());
        let sci = span > 0.0 && !(1e-2..1e5).contains(&span);
        let sci_fmt = |v: &f64| format!("{:.1e}", v);
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(c.x_label).y_desc(c.y_label);
        if c.integer_x {
            mesh.x_label_formatter(&int_fmt);
        }
        if sci {
            mesh.y_label_formatter(&sci_fmt);
        }
        mesh.draw().map_err(|e| e.to_string())?;
        let grey = RGBColor(110, 110, 110);
        let style = ShapeStyle::from(&grey).stroke_width(1);
        for (y, label) in &c.hlines {
            if !(y.is_finite() && *y >= y0 && *y <= y1) {
                continue;
            }
            chart
                .draw_series(DashedLineSeries::new([(x0, *y), (x1, *y)], 3, 3, style))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (x0 + 0.01 * (x1 - x0), *y + 0.035 * (y1 - y0)),
                    ("sans-serif", 13).into_font().color(&grey),
                )))
                .map_err(|e| e.to_string())?;
        }
        for (x, label) in &c.vlines {
            if !(x.is_finite() && *x >= x0 && *x <= x1) {
                continue;
            }
            chart
                .draw_series(DashedLineSeries::new([(*x, y0), (*x, y1)], 3, 3, style))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (*x + 0.005 * (x1 - x0), y1 - 0.02 * (y1 - y0)),
                    ("sans-serif", 13).into_font().color(&grey),
                )))
                .map_err(|e| e.to_string())?;
        }
        // Curves clipped to a zoomed view.
        let clipped: Vec<Series> = c
            .series
            .iter()
            .map(|s| Series {
                points: s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0 >= x0 && p.0 <= x1)
                    .map(|(x, y)| (x, y.clamp(y0, y1)))
                    .collect(),
                ..s.clone()
            })
            .collect();
        draw_series(&mut chart, &clipped)?;
        let inside = |p: &(f64, f64)| {
            p.0.is_finite() && p.1.is_finite() && p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1
        };
        if c.markers {
            for s in c.series {
                let color = PALETTE[s.color % PALETTE.len()];
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .filter(|p| inside(p))
                            .map(|&p| Circle::new(p, 3, color.filled())),
                    )
                    .map_err(|e| e.to_string())?;
            }
        }
        for s in c.scatter {
            let color = PALETTE[s.color % PALETTE.len()];
            chart
                .draw_series(
                    s.points
                        .iter()
                        .filter(|p| inside(p))
                        .map(|&p| Cross::new(p, 5, color.stroke_width(2))),
                )
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// A curve of an x–y drawing ([`equal_aspect_svg`]), styled beyond a
/// [`Series`]: wide and translucent (a band lying on a pitch curve), thin
/// and dashed (a margin), or closed and filled (a hub).
#[derive(Clone, Debug)]
pub struct Stroke {
    /// Shown in the legend when not empty; the first stroke of a label
    /// gives its entry.
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Index into the palette.
    pub color: usize,
    /// Pixels.
    pub width: u32,
    /// 1 opaque; below 1 the curves underneath show through.
    pub opacity: f64,
    pub dashed: bool,
    /// The points close a polygon filled at `opacity`, outlined opaque.
    pub filled: bool,
    /// Drawn before every stroke without it, whatever the order (a band
    /// beneath the curve it lies on; the legend keeps the given order).
    pub under: bool,
}

impl Stroke {
    /// An opaque solid line of width 2, the look of a [`Series`].
    pub fn line(label: &str, points: Vec<(f64, f64)>, color: usize) -> Self {
        Stroke {
            label: label.into(),
            points,
            color,
            width: 2,
            opacity: 1.0,
            dashed: false,
            filled: false,
            under: false,
        }
    }

    fn style(&self) -> ShapeStyle {
        let color = PALETTE[self.color % PALETTE.len()];
        ShapeStyle::from(&color.mix(self.opacity)).stroke_width(self.width)
    }

    fn outline(&self) -> ShapeStyle {
        ShapeStyle::from(&PALETTE[self.color % PALETTE.len()]).stroke_width(1)
    }
}

/// Plotting area of an [`equal_aspect_svg`]: the longer side, the shortest
/// side (a row of pairs is wide and flat), the margin and label areas.
const EQ_PX: f64 = 900.0;
const EQ_MIN_PX: f64 = 160.0;
const EQ_MARGIN: u32 = 12;
const EQ_Y_LABELS: u32 = 60;
const EQ_X_LABELS: u32 = 40;
const EQ_TITLE: u32 = 34;

/// An x–y drawing with equal scales on both axes (square pixels), for
/// pitch curves: strokes drawn in order (those `under` first), then
/// `markers` (black dots). The
/// legend is a strip of its own between the title and the plot, so it can
/// cover no curve and no pivot however many entries it has; the view is
/// widened along one axis so that a metre is as many pixels across as up.
pub fn equal_aspect_svg(
    title: &str,
    strokes: &[Stroke],
    markers: &[(f64, f64)],
) -> Result<String, String> {
    let pts: Vec<(f64, f64)> = strokes
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(markers.iter().copied())
        .collect();
    let (x0, x1, y0, y1) = bounds(
        &[Series {
            label: String::new(),
            points: pts,
            color: 0,
            dashed: false,
        }],
        0.06,
    );
    let (w, h) = (x1 - x0, y1 - y0);
    let (pw, ph) = if w >= h {
        (EQ_PX, (EQ_PX * h / w).max(EQ_MIN_PX))
    } else {
        ((EQ_PX * w / h).max(EQ_MIN_PX), EQ_PX)
    };
    let (pw, ph) = (pw.round(), ph.round());
    // One scale for both axes: the smaller, the other range widened.
    let scale = (pw / w).min(ph / h);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hw, hh) = (0.5 * pw / scale, 0.5 * ph / scale);
    let (x0, x1, y0, y1) = (cx - hw, cx + hw, cy - hh, cy + hh);

    let width = pw as u32 + EQ_Y_LABELS + 2 * EQ_MARGIN;
    let entries = strokes
        .iter()
        .map(|s| LegendEntry {
            label: s.label.clone(),
            swatch: if s.filled {
                Swatch::Disc(s.style().filled(), s.outline())
            } else if s.dashed {
                Swatch::Dashed(s.style())
            } else {
                Swatch::Line(s.style())
            },
        })
        .collect();
    let rows = legend_rows(entries, width - 2 * EQ_MARGIN);
    let legend_h = rows.len() as u32 * LEGEND_ROW;
    let height = EQ_TITLE + legend_h + ph as u32 + EQ_X_LABELS + 2 * EQ_MARGIN;

    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (top, plot_area) = root.split_vertically(EQ_TITLE + legend_h);
        top.draw(&Text::new(
            title.to_string(),
            (width as i32 / 2, 10),
            TextStyle::from(("sans-serif", 18).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(|e| e.to_string())?;
        draw_legend_strip(&top, &rows, EQ_TITLE, EQ_MARGIN)?;
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(EQ_MARGIN)
            .x_label_area_size(EQ_X_LABELS)
            .y_label_area_size(EQ_Y_LABELS)
            .build_cartesian_2d(drawable(x0, x1), drawable(y0, y1))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(|e| e.to_string())?;
        let (under, over): (Vec<&Stroke>, Vec<&Stroke>) = strokes.iter().partition(|s| s.under);
        for s in under.into_iter().chain(over) {
            let pts = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite());
            if s.filled {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        pts.clone().collect::<Vec<_>>(),
                        s.style().filled(),
                    )))
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series(LineSeries::new(pts, s.outline()))
                    .map_err(|e| e.to_string())?;
            } else if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 4, 3, s.style()))
                    .map_err(|e| e.to_string())?;
            } else {
                chart
                    .draw_series(LineSeries::new(pts, s.style()))
                    .map_err(|e| e.to_string())?;
            }
        }
        chart
            .draw_series(markers.iter().map(|&p| Circle::new(p, 4, BLACK.filled())))
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// A grouped bar chart, bars horizontal: one group per category down the
/// y axis (labels at the left, readable), one bar per series in each group
/// (values in `values[series][category]`, from 0 to `x_max`); the legend
/// sits right of `x_max`, where no bar reaches. Written as SVG text.
pub fn bar_chart_svg(
    title: &str,
    x_label: &str,
    categories: &[String],
    series: &[String],
    values: &[Vec<f64>],
    x_max: f64,
) -> Result<String, String> {
    let mut out = String::new();
    {
        let n = categories.len().max(1);
        let height = (120 + 26 * n * series.len().max(1)).clamp(360, 1400) as u32;
        let root = SVGBackend::with_string(&mut out, (820, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(160)
            .build_cartesian_2d(drawable(0.0, 1.45 * x_max), 0.0..n as f64)
            .map_err(|e| e.to_string())?;
        let cats = categories.to_vec();
        // The first category at the top; ticks fall at group centres.
        let label = move |y: &f64| {
            let k = y.floor() as usize;
            if (y - (k as f64 + 0.5)).abs() < 1e-6 && k < cats.len() {
                cats[cats.len() - 1 - k].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(2 * n + 1)
            .y_label_formatter(&label)
            .x_desc(x_label)
            .draw()
            .map_err(|e| e.to_string())?;
        let m = series.len().max(1) as f64;
        let width = 0.8 / m;
        for (s, name) in series.iter().enumerate() {
            let color = PALETTE[s % PALETTE.len()];
            let bars = values.get(s).cloned().unwrap_or_default();
            chart
                .draw_series(bars.iter().enumerate().map(|(k, &v)| {
                    let row = (n - 1 - k) as f64;
                    let y1 = row + 0.9 - s as f64 * width;
                    Rectangle::new(
                        [(0.0, y1 - 0.9 * width), (v.clamp(0.0, x_max), y1)],
                        color.filled(),
                    )
                }))
                .map_err(|e| e.to_string())?
                .label(name.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                });
        }
        draw_legend(&mut chart)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The y pixel of every vertex of every `<polyline>` in `svg` of more
    /// than two vertices (the solid curves; a legend swatch or a dash has
    /// two).
    fn polyline_ys(svg: &str) -> Vec<f64> {
        let mut ys = Vec::new();
        for part in svg.split("<polyline").skip(1) {
            let pts = part.split("points=\"").nth(1).expect("a points attribute");
            let pts: Vec<&str> = pts[..pts.find('"').expect("closed")]
                .split_whitespace()
                .collect();
            if pts.len() > 2 {
                for xy in pts {
                    let y = xy.split(',').nth(1).expect("x,y");
                    ys.push(y.parse().expect("a number"));
                }
            }
        }
        ys
    }

    /// The y pixel of the `<text>` element that holds `label` (given once).
    fn text_y(svg: &str, label: &str) -> f64 {
        let end = svg.find(label).unwrap_or_else(|| panic!("no text {label}"));
        let open = svg[..end].rfind("<text").expect("an opening tag");
        let tag = &svg[open..end];
        let y = tag.split(" y=\"").nth(1).expect("a y attribute");
        y[..y.find('"').expect("closed")].parse().expect("a number")
    }

    /// Charts of extreme values finish: a limit line at 1.7e308 (its
    /// padding overflowed to ∞), values a few ulps apart at 1e20 (a tick
    /// step that adds nothing) and an explicit reversed range. Each is
    /// drawn on a thread given 20 s (each takes milliseconds; on the old
    /// code plotters stepped its ticks for ever).
    #[test]
    fn extreme_ranges_are_drawn_and_end() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let flat = Series {
                label: "near 1e20".into(),
                points: vec![(0.0, 1e20), (1.0, 1e20 + 16384.0)],
                color: 0,
                dashed: false,
            };
            let big = Series {
                label: "small".into(),
                points: vec![(0.0, 1.0), (1.0, 2.0)],
                color: 1,
                dashed: false,
            };
            let limit = chart_svg(&Chart {
                title: "limit",
                x_label: "t",
                y_label: "v",
                series: std::slice::from_ref(&big),
                hlines: vec![(1.7e308, "limit".into()), (-1.7e308, "-limit".into())],
                ..Chart::default()
            });
            let ulps = line_chart_svg("ulps", "t", "v", std::slice::from_ref(&flat));
            let reversed = chart_svg(&Chart {
                title: "reversed",
                x_label: "t",
                y_label: "v",
                series: std::slice::from_ref(&big),
                x_range: Some((1.0, 0.0)),
                y_range: Some((f64::NAN, f64::INFINITY)),
                ..Chart::default()
            });
            let bars = bar_chart_svg(
                "bars",
                "x",
                &["a".into()],
                &["s".into()],
                &[vec![1.0]],
                1e308,
            );
            tx.send([limit.is_ok(), ulps.is_ok(), reversed.is_ok(), bars.is_ok()])
                .unwrap();
        });
        let done = rx
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("a chart of extreme values did not finish in 20 s");
        assert_eq!(done, [true; 4]);
        let r = drawable(1.7e308, f64::INFINITY);
        assert!(r.start.is_finite() && r.end.is_finite() && r.start < r.end);
        let r = drawable(1e20, 1e20);
        assert!(r.end - r.start >= 1e11, "{r:?}");
    }

    /// A curve through the upper right corner (where a boxed legend
    /// would sit) and many entries: every entry lies above every curve
    /// vertex, and the figure grows by the legend's rows.
    #[test]
    fn chart_legend_covers_no_curve() {
        let series: Vec<Series> = (0..8)
            .map(|k| Series {
                label: format!("case {k} with a long enough label"),
                points: (0..=50)
                    .map(|i| (i as f64, (i as f64 / 50.0).powi(k + 1)))
                    .collect(),
                color: k as usize,
                dashed: k % 2 == 1,
            })
            .collect();
        let scatter = [Series {
            label: "round begins".into(),
            points: vec![(50.0, 1.0)],
            color: 0,
            dashed: false,
        }];
        let svg = chart_svg(&Chart {
            title: "t",
            x_label: "x",
            y_label: "y",
            series: &series,
            scatter: &scatter,
            ..Chart::default()
        })
        .unwrap();
        let top_curve = polyline_ys(&svg).into_iter().fold(f64::INFINITY, f64::min);
        for s in series.iter().chain(&scatter) {
            let y = text_y(&svg, &s.label);
            assert!(
                y < top_curve,
                "{}: legend at y {y}, a curve at {top_curve}",
                s.label
            );
        }
        // Eight entries of 271 px wrap two to a row at 796 px, and the
        // cross's 138 px fits beside the last two: 4 rows.
        assert!(svg.contains(&format!("height=\"{}\"", CHART_SIZE.1 + 4 * LEGEND_ROW)));
        let plain = line_chart_svg("t", "x", "y", &series[..1]).unwrap();
        assert!(plain.contains(&format!("height=\"{}\"", CHART_SIZE.1 + LEGEND_ROW)));
    }
}
