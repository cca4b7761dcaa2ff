//! Figures for the study's reports: line charts (F1 vs pose error, one panel per
//! algorithm side by side), grouped bar charts, heatmaps (confusion and similarity
//! matrices), image grids and scatter plots, each as a PNG and an SVG beside it.
//!
//! # Rendering
//! Every figure is drawn twice by the same code: by plotters into an in-memory RGB
//! buffer (`BitMapBackend::with_buffer`), encoded by the `png` crate, and into an SVG
//! string (`SVGBackend::with_string`, written as `F.svg` beside `F.png`); both are
//! written atomically (temporary file + rename, [`host_gen::io::atomic::write_atomic`]).
//! Nothing depends on the clock, the environment or hash-map order, so the same inputs
//! give byte-identical files.
//!
//! # Axes and titles
//! A y axis is a [`YRange`]: fitted to the data, fixed, or a score in [0, 1] (F1,
//! Pearson) that is fitted to the data unless [`set_unit_axes_full`] (the command
//! line's `--y01`) asks for the whole 0-1 range. A title too long for the figure's
//! width is set smaller, and if it would get too small, on two lines.
//!
//! # Fonts
//! plotters' `ab_glyph` text backend only draws fonts registered with
//! `plotters::style::register_font`; it never looks at the system. The text face is
//! DejaVu Sans (Bitstream Vera / DejaVu licence, free to embed), taken from the
//! `dejavu` crate, which ships the TTF files inside the crate and `include_bytes!`s
//! them. So a fresh machine with nothing but cargo and crates.io renders text exactly
//! as here, with no system fonts needed, and the same glyphs everywhere (part of why the
//! output is reproducible). It is registered once, on first use, as `"sans-serif"`.

use std::path::Path;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Why a plot could not be drawn or written (the message names the plot or file).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotError(String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlotError {}

impl From<String> for PlotError {
    fn from(m: String) -> Self {
        PlotError(m)
    }
}

impl From<&str> for PlotError {
    fn from(m: &str) -> Self {
        PlotError(m.to_string())
    }
}

/// Size in pixels of line, bar and scatter charts.
pub const CHART_SIZE: (u32, u32) = (1100, 700);
/// Width of the legend panel at the right of a chart that has labelled series.
const LEGEND_WIDTH: u32 = 260;
const FONT: &str = "sans-serif";

/// A drawing area of any backend (the bitmap for PNG, the SVG string).
type Area<DB> = DrawingArea<DB, Shift>;

fn err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(format!("plot: {e}"))
}

/// Registers the embedded DejaVu Sans as `"sans-serif"` (once per process).
fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), PlotError>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| PlotError::from("plot: the embedded DejaVu Sans font did not load"))
        })
        .clone()
}

static UNIT_AXES_FULL: AtomicBool = AtomicBool::new(false);

/// The plot setting behind `--y01`: when on, every [`YRange::Unit`] axis (F1,
/// Pearson) spans the whole 0-1 range (widened to any value outside it) instead of
/// fitting the data. Off by default.
pub fn set_unit_axes_full(on: bool) {
    UNIT_AXES_FULL.store(on, Ordering::Relaxed);
}

/// Whether [`set_unit_axes_full`] is on.
pub fn unit_axes_full() -> bool {
    UNIT_AXES_FULL.load(Ordering::Relaxed)
}

/// How a chart's y axis is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YRange {
    /// Fitted to the data (5% padding).
    Fit,
    /// A score that lives in [0, 1] (F1, Pearson): fitted to the data, at least 0.1
    /// tall so rounding noise does not look like a trend; the whole 0-1 range under
    /// [`set_unit_axes_full`].
    Unit,
    /// Exactly this range.
    Fixed(f64, f64),
}

impl YRange {
    /// The axis range for data `values`; `None` when there is no finite value, `Err`
    /// for a fixed range that is not increasing and finite.
    fn resolve(self, values: impl Iterator<Item = f64> + Clone) -> Result<Option<(f64, f64)>, PlotError> {
        match self {
            YRange::Fixed(lo, hi) => check_range(Some((lo, hi))),
            YRange::Fit => Ok(padded_range(values)),
            YRange::Unit => Ok(unit_range(values, unit_axes_full())),
        }
    }
}

/// The [`YRange::Unit`] axis of `values`: `full` gives 0-1 (widened to any value
/// outside it), otherwise the padded data range, at least 0.1 tall.
fn unit_range(values: impl Iterator<Item = f64> + Clone, full: bool) -> Option<(f64, f64)> {
    let (lo, hi) = padded_range(values.clone())?;
    if full {
        let (dlo, dhi) = finite_extent(values)?;
        return Some((dlo.min(0.0), dhi.max(1.0)));
    }
    let (c, half) = ((lo + hi) / 2.0, ((hi - lo) / 2.0).max(0.05));
    Some((c - half, c + half))
}

/// Checks a figure's size.
fn check_size((w, h): (u32, u32)) -> Result<(), PlotError> {
    if w == 0 || h == 0 || w > 20_000 || h > 20_000 {
        return Err(format!("plot: image size {w}x{h} out of range").into());
    }
    Ok(())
}

/// Draws `$body` (with `$root` a `&DrawingArea` of a white `$size` canvas, returning
/// `Result<(), PlotError>`) twice, on the bitmap and on the SVG backend, and writes
/// `$path` (PNG) and the SVG beside it.
macro_rules! figure {
    ($path:expr, $size:expr, |$root:ident| $body:block) => {{
        let path: &Path = $path;
        let size: (u32, u32) = $size;
        ensure_font()?;
        check_size(size)?;
        let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let area = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            area.fill(&WHITE).map_err(err)?;
            let draw = |$root: &Area<BitMapBackend>| -> Result<(), PlotError> { $body };
            draw(&area)?;
            area.present().map_err(err)?;
        }
        let png = encode_png(size.0, size.1, &buf)?;
        let mut svg = String::new();
        {
            let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            area.fill(&WHITE).map_err(err)?;
            let draw = |$root: &Area<SVGBackend>| -> Result<(), PlotError> { $body };
            draw(&area)?;
            area.present().map_err(err)?;
        }
        write_file(path, &png)?;
        write_file(&path.with_extension("svg"), svg.as_bytes())
    }};
}

/// Encodes an 8-bit RGB buffer as PNG.
fn encode_png(w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(rgb).map_err(err)?;
        writer.finish().map_err(err)?;
    }
    Ok(out)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    // A write failure is reported as a plot error naming the file.
    host_gen::io::atomic::write_atomic(path, bytes).map_err(|e| PlotError(e.to_string()))
}

/// The lines and font size of a title that fits `width` pixels: one line at up to
/// `max` points, or, when one line would need less than 15 points, two lines split
/// at the space nearest the middle.
fn title_lines(title: &str, width: u32, max: u32) -> (Vec<String>, u32) {
    let one = fit_font(title, width, max);
    if one >= 15 || !title.contains(' ') {
        return (vec![title.to_string()], one);
    }
    let mid = title.len() / 2;
    let cut = title
        .match_indices(' ')
        .map(|(i, _)| i)
        .min_by_key(|&i| i.abs_diff(mid))
        .unwrap_or(mid);
    let (a, b) = (title[..cut].trim_end(), title[cut..].trim_start());
    let size = fit_font(a, width, max).min(fit_font(b, width, max));
    (vec![a.to_string(), b.to_string()], size)
}

/// The height [`draw_title`] takes for `title` in a figure `width` pixels wide.
fn title_height(title: &str, width: u32, max: u32) -> u32 {
    if title.is_empty() {
        return 0;
    }
    let (lines, size) = title_lines(title, width.saturating_sub(24), max);
    12 + (size + 8) * lines.len() as u32
}

/// Draws `title` centred at the top of `area`, fitted to its width (see
/// [`title_lines`]); returns the height it took ([`title_height`]).
fn draw_title<DB: DrawingBackend>(area: &Area<DB>, title: &str, max: u32) -> Result<u32, PlotError> {
    if title.is_empty() {
        return Ok(0);
    }
    let (w, _) = area.dim_in_pixel();
    let (lines, size) = title_lines(title, w.saturating_sub(24), max);
    let line_h = size as i32 + 8;
    for (i, l) in lines.iter().enumerate() {
        area.draw(&Text::new(
            l.clone(),
            (w as i32 / 2, 10 + line_h * i as i32 + line_h / 2),
            text_style(size, &BLACK).pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(err)?;
    }
    Ok(12 + line_h as u32 * lines.len() as u32)
}

/// Colour of series `i` (a fixed, distinguishable palette).
fn series_color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    COLORS[i % COLORS.len()]
}

fn text_style(size: u32, color: &RGBColor) -> TextStyle<'static> {
    (FONT, size).into_font().color(color)
}

/// One line of a [`line_chart_styled`] chart.
#[derive(Debug, Clone, Copy)]
pub struct StyledSeries<'a> {
    /// Legend label (an empty label leaves the series out of the legend).
    pub label: &'a str,
    /// Points in drawing order; non-finite points are skipped.
    pub points: &'a [(f64, f64)],
    /// Palette index of the colour (series with the same index share a colour).
    pub color: usize,
    /// Dashed instead of solid (e.g. CAD domain vs image domain, Figure 4.28).
    pub dashed: bool,
}

struct LegendEntry {
    label: String,
    color: RGBColor,
    dashed: bool,
    line: bool,
}

/// Draws a legend panel of `entries` into `area`.
fn draw_legend<DB: DrawingBackend>(area: &Area<DB>, entries: &[LegendEntry]) -> Result<(), PlotError> {
    let mut y = 60;
    for e in entries {
        if e.label.is_empty() {
            continue;
        }
        let style = ShapeStyle {
            color: e.color.to_rgba(),
            filled: true,
            stroke_width: 2,
        };
        if e.line {
            if e.dashed {
                for k in 0..3 {
                    let x0 = 10 + k * 11;
                    area.draw(&PathElement::new(vec![(x0, y), (x0 + 6, y)], style))
                        .map_err(err)?;
                }
            } else {
                area.draw(&PathElement::new(vec![(10, y), (40, y)], style))
                    .map_err(err)?;
            }
        }
        area.draw(&Circle::new((25, y), 4, style)).map_err(err)?;
        area.draw(&Text::new(
            e.label.clone(),
            (48, y),
            text_style(15, &BLACK).pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(err)?;
        y += 24;
    }
    Ok(())
}

/// The smallest and largest finite value of `values`.
fn finite_extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo <= hi).then_some((lo, hi))
}

/// The finite range of `values`, widened by 5% (or by 0.5 if it is a single value).
fn padded_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let pad = 0.5f64.max(hi.abs() * 0.05);
        return Some((lo - pad, hi + pad));
    }
    let pad = (hi - lo) * 0.05;
    Some((lo - pad, hi + pad))
}

fn check_range(r: Option<(f64, f64)>) -> Result<Option<(f64, f64)>, PlotError> {
    match r {
        Some((lo, hi)) if !(lo.is_finite() && hi.is_finite() && lo < hi) => {
            Err(format!("plot: axis range ({lo}, {hi}) is not an increasing finite range").into())
        }
        r => Ok(r),
    }
}

/// Splits off a legend panel at the right if any entry has a label.
fn split_legend<DB: DrawingBackend>(root: &Area<DB>, entries: &[LegendEntry]) -> (Area<DB>, Option<Area<DB>>) {
    if entries.iter().any(|e| !e.label.is_empty()) {
        let (w, _) = root.dim_in_pixel();
        let (l, r) = root.split_horizontally(w.saturating_sub(LEGEND_WIDTH));
        (l, Some(r))
    } else {
        (root.clone(), None)
    }
}

/// A line chart with markers, one line per series, and a legend at the right (e.g. F1
/// vs pose error, one series per nQ / bin-size combination).
///
/// `y` chooses the y axis ([`YRange`]). Errors if there is no finite point, a range
/// is invalid, or a file cannot be written. Writes `path` and the SVG beside it.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    y: YRange,
) -> Result<(), PlotError> {
    let styled: Vec<StyledSeries> = series
        .iter()
        .enumerate()
        .map(|(i, (label, points))| StyledSeries {
            label,
            points,
            color: i,
            dashed: false,
        })
        .collect();
    line_chart_styled(path, title, x_label, y_label, &styled, y)
}

/// [`line_chart`] with a chosen colour and solid/dashed line per series.
pub fn line_chart_styled(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[StyledSeries],
    y: YRange,
) -> Result<(), PlotError> {
    let panel = LinePanel {
        title: String::new(),
        series: series.to_vec(),
    };
    line_panels(path, title, x_label, y_label, &[panel], y)
}

/// One panel of [`line_panels`]: its title and its series.
#[derive(Debug, Clone)]
pub struct LinePanel<'a> {
    /// The panel's title (e.g. "QMSE"); empty for none.
    pub title: String,
    /// Its lines.
    pub series: Vec<StyledSeries<'a>>,
}

/// Width of one panel of a [`line_panels`] figure with more than one panel.
pub const PANEL_WIDTH: u32 = 640;

/// Line charts side by side in one figure under one `title` (e.g. QMSE and MPM), on
/// the same x and y ranges so they compare at a glance, with one legend at the right
/// holding every distinct (label, colour, dash) of the panels. One panel is
/// [`CHART_SIZE`]; more are [`PANEL_WIDTH`] each plus the legend.
///
/// Errors if there is no panel or no finite point, a range is invalid, or a file
/// cannot be written. Writes `path` and the SVG beside it.
pub fn line_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[LinePanel],
    y: YRange,
) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err("plot: line chart has no panel".into());
    }
    let all = || {
        panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let (x0, x1) = padded_range(all().map(|p| p.0)).ok_or("plot: line chart has no finite point")?;
    let (y0, y1) = y
        .resolve(all().map(|p| p.1))?
        .ok_or("plot: line chart has no finite point")?;
    let mut entries: Vec<LegendEntry> = Vec::new();
    for s in panels.iter().flat_map(|p| p.series.iter()) {
        let e = LegendEntry {
            label: s.label.to_string(),
            color: series_color(s.color),
            dashed: s.dashed,
            line: true,
        };
        if !entries
            .iter()
            .any(|o| o.label == e.label && o.color == e.color && o.dashed == e.dashed)
        {
            entries.push(e);
        }
    }
    let n = panels.len() as u32;
    let size = if n == 1 {
        CHART_SIZE
    } else {
        (PANEL_WIDTH * n + LEGEND_WIDTH, CHART_SIZE.1)
    };
    figure!(path, size, |root| {
        let head = draw_title(root, title, 26)?;
        let (_, body) = root.split_vertically(head);
        let (plot_area, legend) = split_legend(&body, &entries);
        let areas = plot_area.split_evenly((1, panels.len()));
        for (area, panel) in areas.iter().zip(panels) {
            let mut builder = ChartBuilder::on(area);
            if !panel.title.is_empty() {
                let size = fit_font(&panel.title, area.dim_in_pixel().0.saturating_sub(20), 22);
                builder.caption(&panel.title, (FONT, size));
            }
            let mut chart = builder
                .margin(15)
                .x_label_area_size(55)
                .y_label_area_size(75)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style((FONT, 15))
                .axis_desc_style((FONT, 18))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            for s in &panel.series {
                let color = series_color(s.color);
                let style = ShapeStyle {
                    color: color.to_rgba(),
                    filled: false,
                    stroke_width: 2,
                };
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect();
                if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, style))
                        .map_err(err)?;
                } else {
                    chart.draw_series(LineSeries::new(pts.clone(), style)).map_err(err)?;
                }
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(err)?;
            }
        }
        if let Some(legend) = legend {
            draw_legend(&legend, &entries)?;
        }
        Ok(())
    })
}

/// A grouped bar chart: one group per category, one bar per series in each group, with
/// a legend at the right. `series[i].1[j]` is series i's value in category j.
///
/// `y_range` fixes the y axis; `None` spans 0 and the data. Errors if a series does not
/// have one value per category, there are no categories, or the file cannot be written.
/// Non-finite values draw no bar.
pub fn bar_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
    y_range: Option<(f64, f64)>,
) -> Result<(), PlotError> {
    render_bar_chart(path, title, x_label, y_label, categories, series, y_range)
}

fn render_bar_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
    y_range: Option<(f64, f64)>,
) -> Result<(), PlotError> {
    if categories.is_empty() || series.is_empty() {
        return Err("plot: bar chart needs at least one category and one series".into());
    }
    if let Some((name, v)) = series.iter().find(|s| s.1.len() != categories.len()) {
        return Err(format!(
            "plot: bar series {name:?} has {} values for {} categories",
            v.len(),
            categories.len()
        )
        .into());
    }
    let (y0, y1) = match check_range(y_range)? {
        Some(r) => r,
        None => {
            let vals = series.iter().flat_map(|s| s.1.iter().copied()).chain([0.0]);
            let (lo, hi) = padded_range(vals).unwrap_or((0.0, 1.0));
            // Bars start at zero: do not pad below zero if all values are positive.
            (
                if lo < 0.0 && series.iter().flat_map(|s| &s.1).all(|v| !v.is_finite() || *v >= 0.0) {
                    0.0
                } else {
                    lo
                },
                hi,
            )
        }
    };
    let entries: Vec<LegendEntry> = series
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry {
            label: s.0.clone(),
            color: series_color(i),
            dashed: false,
            line: false,
        })
        .collect();
    let n_cat = categories.len();
    let n_ser = series.len();
    figure!(path, CHART_SIZE, |root| {
        let head = draw_title(root, title, 26)?;
        let (_, body) = root.split_vertically(head);
        let (plot_area, legend) = split_legend(&body, &entries);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(75)
            .build_cartesian_2d(-0.5..n_cat as f64 - 0.5, y0..y1)
            .map_err(err)?;
        // Category names are drawn below each group by hand; the axis gets no numbers.
        let no_label = |_: &f64| String::new();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&no_label)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let (px0, _) = chart.backend_coord(&(-0.5, y0));
        let (px1, py) = chart.backend_coord(&(n_cat as f64 - 0.5, y0));
        let group_px = ((px1 - px0) / n_cat as i32).max(1) as u32;
        for (i, name) in categories.iter().enumerate() {
            let (x, _) = chart.backend_coord(&(i as f64, y0));
            let size = fit_font(name, group_px.saturating_sub(4), 15);
            root.draw(&Text::new(
                name.clone(),
                (x, py + 14),
                text_style(size, &BLACK).pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
        }
        let width = 0.8 / n_ser as f64;
        let base = 0.0f64.clamp(y0, y1);
        for (j, (_, values)) in series.iter().enumerate() {
            let color = series_color(j);
            let bars = values.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(i, &v)| {
                let left = i as f64 - 0.4 + j as f64 * width;
                Rectangle::new([(left, base), (left + width * 0.92, v.clamp(y0, y1))], color.filled())
            });
            chart.draw_series(bars).map_err(err)?;
        }
        if let Some(legend) = legend {
            draw_legend(&legend, &entries)?;
        }
        Ok(())
    })
}

/// A scatter plot, one colour per series, with a legend at the right. With `fit_line`
/// each series also gets its least-squares line, and its legend label gains Pearson's
/// r (e.g. IG similarity vs SAL similarity, one series per look).
///
/// Errors if there is no finite point or the file cannot be written.
pub fn scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    fit_line: bool,
) -> Result<(), PlotError> {
    render_scatter(path, title, x_label, y_label, series, fit_line)
}

/// Least-squares line (slope, intercept) of finite points; `None` if x has no spread.
fn fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let pts: Vec<&(f64, f64)> = points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

fn render_scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    fit_line: bool,
) -> Result<(), PlotError> {
    let all = || {
        series
            .iter()
            .flat_map(|s| s.1.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let (x0, x1) = padded_range(all().map(|p| p.0)).ok_or("plot: scatter has no finite point")?;
    let (y0, y1) = padded_range(all().map(|p| p.1)).ok_or("plot: scatter has no finite point")?;
    let entries: Vec<LegendEntry> = series
        .iter()
        .enumerate()
        .map(|(i, (label, pts))| {
            let mut label = label.clone();
            if fit_line && !label.is_empty() {
                let finite: Vec<&(f64, f64)> = pts.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
                let xs: Vec<f64> = finite.iter().map(|p| p.0).collect();
                let ys: Vec<f64> = finite.iter().map(|p| p.1).collect();
                if let Some(r) = crate::stats::pearson(&xs, &ys) {
                    label = format!("{label} (r = {r:.3})");
                }
            }
            LegendEntry {
                label,
                color: series_color(i),
                dashed: false,
                line: fit_line,
            }
        })
        .collect();
    figure!(path, CHART_SIZE, |root| {
        let head = draw_title(root, title, 26)?;
        let (_, body) = root.split_vertically(head);
        let (plot_area, legend) = split_legend(&body, &entries);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(75)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for (i, (_, pts)) in series.iter().enumerate() {
            let color = series_color(i);
            let finite = pts.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite());
            chart
                .draw_series(finite.map(|p| Circle::new(p, 4, color.mix(0.75).filled())))
                .map_err(err)?;
            if fit_line && let Some((slope, icpt)) = fit(pts) {
                let line = vec![(x0, slope * x0 + icpt), (x1, slope * x1 + icpt)];
                chart
                    .draw_series(LineSeries::new(line, color.stroke_width(2)))
                    .map_err(err)?;
            }
        }
        if let Some(legend) = legend {
            draw_legend(&legend, &entries)?;
        }
        Ok(())
    })
}

/// Viridis colour map at t in [0, 1] (piecewise-linear through 9 anchors).
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// Largest font size (at most `max`, at least 9) at which `text` fits in `width` pixels.
fn fit_font(text: &str, width: u32, max: u32) -> u32 {
    // Measuring needs the font (a figure computes its layout before drawing); if it
    // does not load, drawing the figure reports it.
    let _ = ensure_font();
    let mut size = max;
    while size > 9 {
        // The font's own layout: what either backend measures.
        match (FONT, size).into_font().box_size(text) {
            Ok((w, _)) if w <= width => break,
            _ => size -= 1,
        }
    }
    size
}

/// A heatmap of a `row_labels.len()` x `col_labels.len()` matrix (row-major `values`),
/// each cell showing its value with `decimals` decimals, coloured by viridis over the
/// finite values' range, with a colour bar (e.g. a row-normalised confusion matrix:
/// rows true class, columns declared; or a similarity matrix). Non-finite cells are grey.
///
/// `axes` are the titles of the row axis (written upwards at the left, e.g. "true
/// class") and of the column axis (above the column labels, e.g. "declared class");
/// an empty title is left out.
///
/// Errors if `values.len()` is not rows x cols, the matrix is empty, or the file cannot
/// be written. Writes `path` and the SVG beside it.
pub fn heatmap(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    row_labels: &[String],
    col_labels: &[String],
    values: &[f64],
    decimals: usize,
) -> Result<(), PlotError> {
    render_heatmap(path, title, axes, row_labels, col_labels, values, decimals)
}

fn render_heatmap(
    path: &Path,
    title: &str,
    (row_axis, col_axis): (&str, &str),
    row_labels: &[String],
    col_labels: &[String],
    values: &[f64],
    decimals: usize,
) -> Result<(), PlotError> {
    let (nr, nc) = (row_labels.len(), col_labels.len());
    if nr == 0 || nc == 0 {
        return Err("plot: heatmap needs at least one row and one column".into());
    }
    if values.len() != nr * nc {
        return Err(format!("plot: heatmap has {} values for {nr}x{nc} cells", values.len()).into());
    }
    let decimals = decimals.min(8);
    let (lo, hi) = {
        let f = values.iter().copied().filter(|v| v.is_finite());
        let lo = f.clone().fold(f64::INFINITY, f64::min);
        let hi = f.fold(f64::NEG_INFINITY, f64::max);
        if lo > hi { (0.0, 1.0) } else { (lo, hi) }
    };
    let cell = (640 / nr.max(nc) as u32).clamp(24, 110);
    let max_label = row_labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as u32;
    let axis_w = if row_axis.is_empty() { 0 } else { 30 };
    let left = axis_w + (max_label * 9 + 24).clamp(60, 260);
    let bar_w = 110;
    let w = (left + cell * nc as u32 + 30 + bar_w).max(420);
    let axis_h = if col_axis.is_empty() { 0 } else { 28 };
    let head = title_height(title, w, 24).max(40);
    let top = head + axis_h + 34;
    let h = top + cell * nr as u32 + 30;
    figure!(path, (w, h.max(220)), |root| {
        draw_title(root, title, 24)?;
        let cell_i = cell as i32;
        let grid_w = (cell * nc as u32) as i32;
        if !col_axis.is_empty() {
            root.draw(&Text::new(
                col_axis.to_string(),
                (left as i32 + grid_w / 2, head as i32 + axis_h as i32 / 2),
                text_style(fit_font(col_axis, grid_w.max(60) as u32, 17), &BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
        }
        if !row_axis.is_empty() {
            let grid_h = cell * nr as u32;
            root.draw(&Text::new(
                row_axis.to_string(),
                (axis_w as i32 / 2 + 2, top as i32 + grid_h as i32 / 2),
                text_style(fit_font(row_axis, grid_h.max(60), 17), &BLACK)
                    .transform(FontTransform::Rotate270)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
        }
        let (left, top) = (left as i32, top as i32);
        let value_font = fit_font(&format!("{:.*}", decimals, -hi.abs().max(lo.abs())), cell - 4, 18);
        for r in 0..nr {
            for c in 0..nc {
                let v = values[r * nc + c];
                let color = if v.is_finite() {
                    viridis(if hi > lo { (v - lo) / (hi - lo) } else { 0.5 })
                } else {
                    RGBColor(190, 190, 190)
                };
                let x = left + c as i32 * cell_i;
                let y = top + r as i32 * cell_i;
                root.draw(&Rectangle::new([(x, y), (x + cell_i, y + cell_i)], color.filled()))
                    .map_err(err)?;
                let luminance = 0.299 * color.0 as f64 + 0.587 * color.1 as f64 + 0.114 * color.2 as f64;
                let ink = if luminance > 140.0 { BLACK } else { WHITE };
                let text = if v.is_finite() {
                    format!("{v:.decimals$}")
                } else {
                    "-".into()
                };
                root.draw(&Text::new(
                    text,
                    (x + cell_i / 2, y + cell_i / 2),
                    text_style(value_font, &ink).pos(Pos::new(HPos::Center, VPos::Center)),
                ))
                .map_err(err)?;
            }
        }
        root.draw(&Rectangle::new(
            [(left, top), (left + nc as i32 * cell_i, top + nr as i32 * cell_i)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
        for (r, label) in row_labels.iter().enumerate() {
            let size = fit_font(label, (left - axis_w as i32) as u32 - 12, 16);
            root.draw(&Text::new(
                label.clone(),
                (left - 8, top + r as i32 * cell_i + cell_i / 2),
                text_style(size, &BLACK).pos(Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(err)?;
        }
        for (c, label) in col_labels.iter().enumerate() {
            let size = fit_font(label, cell - 2, 16);
            root.draw(&Text::new(
                label.clone(),
                (left + c as i32 * cell_i + cell_i / 2, top - 14),
                text_style(size, &BLACK).pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
        }
        // Colour bar.
        let bx = left + nc as i32 * cell_i + 30;
        let bh = nr as i32 * cell_i;
        for k in 0..bh.max(1) {
            let t = 1.0 - k as f64 / (bh.max(2) - 1) as f64;
            let y = top + k;
            root.draw(&Rectangle::new([(bx, y), (bx + 22, y + 1)], viridis(t).filled()))
                .map_err(err)?;
        }
        root.draw(&Rectangle::new([(bx, top), (bx + 22, top + bh)], BLACK.stroke_width(1)))
            .map_err(err)?;
        for (v, y) in [(hi, top), (lo, top + bh)] {
            root.draw(&Text::new(
                format!("{v:.decimals$}"),
                (bx + 28, y),
                text_style(14, &BLACK).pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(err)?;
        }
        Ok(())
    })
}

/// How [`image_grid`] maps an image's magnitudes to grey levels. Each image is
/// normalised to its own maximum |value|.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImageScale {
    /// grey = |v| / max, black = 0, white = the maximum.
    Linear,
    /// grey from 20 log10(|v| / max) over [-`dynamic_range_db`, 0] dB.
    Db {
        /// dB below the maximum that maps to black (e.g. 40).
        dynamic_range_db: f64,
    },
}

/// A grid of grayscale images with captions, `cols_per_row` to a row: each entry is
/// `(caption, rows, cols, row-major pixels)`. Each image is normalised to its own
/// maximum magnitude and scaled by `scale`; small images are enlarged by an integer
/// factor (nearest neighbour) to about 160 px.
///
/// Errors if there are no images, `cols_per_row` is 0, an image's size does not match
/// its pixels, or the file cannot be written. An all-zero image is drawn black.
pub fn image_grid(
    path: &Path,
    title: &str,
    images: &[(String, usize, usize, &[f64])],
    cols_per_row: usize,
    scale: ImageScale,
) -> Result<(), PlotError> {
    render_image_grid(path, title, images, cols_per_row, scale)
}

/// Grey level (0-255) of every pixel of one image.
fn grey_levels(data: &[f64], scale: ImageScale) -> Vec<u8> {
    let max = data
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    data.iter()
        .map(|v| {
            if max <= 0.0 || !v.is_finite() {
                return 0;
            }
            let r = v.abs() / max;
            let g = match scale {
                ImageScale::Linear => r,
                ImageScale::Db { dynamic_range_db } => {
                    let dr = if dynamic_range_db.is_finite() && dynamic_range_db > 0.0 {
                        dynamic_range_db
                    } else {
                        40.0
                    };
                    if r > 0.0 {
                        (1.0 + 20.0 * r.log10() / dr).max(0.0)
                    } else {
                        0.0
                    }
                }
            };
            (g.clamp(0.0, 1.0) * 255.0).round() as u8
        })
        .collect()
}

fn render_image_grid(
    path: &Path,
    title: &str,
    images: &[(String, usize, usize, &[f64])],
    cols_per_row: usize,
    scale: ImageScale,
) -> Result<(), PlotError> {
    if images.is_empty() {
        return Err("plot: image grid has no images".into());
    }
    if cols_per_row == 0 {
        return Err("plot: image grid needs cols_per_row >= 1".into());
    }
    for (cap, r, c, data) in images {
        if *r == 0 || *c == 0 || r.checked_mul(*c) != Some(data.len()) || *r > 4096 || *c > 4096 {
            return Err(format!("plot: image {cap:?} is {r}x{c} but has {} pixels", data.len()).into());
        }
    }
    let max_side = images.iter().map(|i| i.1.max(i.2)).max().unwrap_or(1);
    let factor = (160 / max_side).max(1) as u32;
    let tile_w = images.iter().map(|i| i.2).max().unwrap_or(1) as u32 * factor;
    let tile_h = images.iter().map(|i| i.1).max().unwrap_or(1) as u32 * factor;
    let grid_cols = cols_per_row.min(images.len()) as u32;
    let grid_rows = images.len().div_ceil(cols_per_row) as u32;
    let (pad, caption_h) = (14u32, 26u32);
    let cell_w = tile_w.max(120) + pad;
    let cell_h = tile_h + caption_h + pad;
    let w = (pad + grid_cols * cell_w).max(300);
    let title_h = title_height(title, w, 22).max(50);
    let h = title_h + grid_rows * cell_h + pad;
    figure!(path, (w, h), |root| {
        draw_title(root, title, 22)?;
        for (k, (caption, rows, cols, data)) in images.iter().enumerate() {
            let gx = (k % cols_per_row) as u32;
            let gy = (k / cols_per_row) as u32;
            let x0 = (pad + gx * cell_w + (cell_w - pad - *cols as u32 * factor) / 2) as i32;
            let y0 = (title_h + gy * cell_h) as i32;
            let greys = grey_levels(data, scale);
            let f = factor as i32;
            for i in 0..*rows {
                for j in 0..*cols {
                    let g = greys[i * cols + j];
                    let (x, y) = (x0 + j as i32 * f, y0 + i as i32 * f);
                    root.draw(&Rectangle::new([(x, y), (x + f, y + f)], RGBColor(g, g, g).filled()))
                        .map_err(err)?;
                }
            }
            let size = fit_font(caption, cell_w - 6, 15);
            root.draw(&Text::new(
                caption.clone(),
                (
                    (pad + gx * cell_w + (cell_w - pad) / 2) as i32,
                    y0 + tile_h as i32 + caption_h as i32 / 2 + 2,
                ),
                text_style(size, &BLACK).pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn out_dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("firmware-sim-plot-tests-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Decodes a PNG file; returns (width, height, rgb bytes).
    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let file = std::fs::File::open(path).unwrap();
        let decoder = png::Decoder::new(std::io::BufReader::new(file));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Pixels that are not white, and the number of distinct colours.
    fn ink(rgb: &[u8]) -> (usize, usize) {
        let px: Vec<[u8; 3]> = rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let non_white = px.iter().filter(|p| **p != [255, 255, 255]).count();
        let mut distinct = px.clone();
        distinct.sort_unstable();
        distinct.dedup();
        (non_white, distinct.len())
    }

    /// Renders twice to two files; asserts identical bytes, a valid PNG of `size` (if
    /// given), and real content. Returns the decoded pixels.
    fn check<F: Fn(&Path) -> Result<(), PlotError>>(name: &str, size: Option<(u32, u32)>, f: F) -> Vec<u8> {
        // A directory per check: tests run in parallel, and another test's in-flight
        // temporary file must not count as a leftover of this one.
        let dir = out_dir().join(name.replace(|c: char| !c.is_ascii_alphanumeric(), "_"));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join(format!("{name}-a.png"));
        let b = dir.join(format!("{name}-b.png"));
        f(&a).unwrap();
        f(&b).unwrap();
        let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(ba, bb, "{name}: output is not deterministic");
        let (w, h, rgb) = decode(&a);
        if let Some(s) = size {
            assert_eq!((w, h), s, "{name}");
        }
        assert_eq!(rgb.len(), (w * h * 3) as usize);
        let (non_white, distinct) = ink(&rgb);
        assert!(
            non_white > (w * h / 200) as usize,
            "{name}: nearly blank ({non_white} px)"
        );
        assert!(distinct > 5, "{name}: only {distinct} colours");
        // No temporary file left behind.
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
        let _ = std::fs::remove_file(&a);
        let _ = std::fs::remove_file(&b);
        rgb
    }

    fn curves() -> Vec<(String, Vec<(f64, f64)>)> {
        (0..6)
            .map(|s| {
                let pts = (0..6)
                    .map(|i| (2.0 * i as f64, 1.0 - 0.05 * (s + 1) as f64 * i as f64 / 2.0))
                    .collect();
                (format!("nQ={} bin={}", [2, 4, 8][s % 3], [10, 20][s / 3]), pts)
            })
            .collect()
    }

    #[test]
    fn line_chart_renders_deterministically() {
        let series = curves();
        check("line", Some(CHART_SIZE), |p| {
            line_chart(
                p,
                "F1 vs pose error",
                "pose error (deg)",
                "F1",
                &series,
                YRange::Fixed(0.0, 1.0),
            )
        });
        let styled: Vec<StyledSeries> = series
            .iter()
            .enumerate()
            .map(|(i, (l, pts))| StyledSeries {
                label: l,
                points: pts,
                color: i / 2,
                dashed: i % 2 == 1,
            })
            .collect();
        check("line-styled", Some(CHART_SIZE), |p| {
            line_chart_styled(p, "CAD vs SAL", "x", "y", &styled, YRange::Fit)
        });
    }

    #[test]
    fn line_chart_data_changes_pixels() {
        let series = curves();
        let a = check("line-data-a", None, |p| {
            line_chart(p, "t", "x", "y", &series, YRange::Fixed(0.0, 1.0))
        });
        let mut other = series.clone();
        other[0].1[3].1 = 0.1;
        let b = check("line-data-b", None, |p| {
            line_chart(p, "t", "x", "y", &other, YRange::Fixed(0.0, 1.0))
        });
        assert_ne!(a, b);
    }

    #[test]
    fn line_chart_rejects_bad_input() {
        let p = out_dir().join("bad-line.png");
        let empty: Vec<(String, Vec<(f64, f64)>)> = vec![("x".into(), vec![])];
        assert!(line_chart(&p, "t", "x", "y", &empty, YRange::Fit).is_err());
        let nan = vec![("x".to_string(), vec![(f64::NAN, 1.0)])];
        assert!(line_chart(&p, "t", "x", "y", &nan, YRange::Fit).is_err());
        assert!(line_chart(&p, "t", "x", "y", &curves(), YRange::Fixed(1.0, 0.0)).is_err());
        assert!(line_chart(&p, "t", "x", "y", &curves(), YRange::Fixed(0.0, f64::NAN)).is_err());
        assert!(!p.exists());
        // A single point still gets a usable (padded) range.
        let one = vec![("only".to_string(), vec![(3.0, 0.5)])];
        check("line-one", None, |p| line_chart(p, "t", "x", "y", &one, YRange::Fit));
        // Missing directory: an error, not a panic.
        let missing = out_dir().join("no-such-dir").join("x.png");
        assert!(line_chart(&missing, "t", "x", "y", &curves(), YRange::Fit).is_err());
    }

    #[test]
    fn bar_chart_renders() {
        let cats: Vec<String> = ["QMSE", "MPM"].iter().map(|s| s.to_string()).collect();
        let series = vec![
            ("nQ=2".to_string(), vec![0.8, 0.6]),
            ("nQ=4".to_string(), vec![0.7, 0.9]),
            ("nQ=8".to_string(), vec![0.65, f64::NAN]),
        ];
        check("bar", Some(CHART_SIZE), |p| {
            bar_chart(p, "Mean F1", "algorithm", "F1", &cats, &series, None)
        });
        let neg = vec![("delta".to_string(), vec![-0.2, 0.3])];
        check("bar-neg", None, |p| {
            bar_chart(p, "Delta", "", "", &cats, &neg, Some((-1.0, 1.0)))
        });
        let p = out_dir().join("bad-bar.png");
        assert!(bar_chart(&p, "t", "x", "y", &cats, &[("a".into(), vec![1.0])], None).is_err());
        assert!(bar_chart(&p, "t", "x", "y", &[], &series, None).is_err());
    }

    #[test]
    fn heatmap_renders_values_and_colours() {
        let labels: Vec<String> = ["Avalon", "Sentra", "Tacoma", "Camry", "MPV"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let mut values = vec![0.0; 25];
        for r in 0..5 {
            for c in 0..5 {
                values[r * 5 + c] = if r == c { 0.8 } else { 0.05 };
            }
        }
        let rgb = check("heatmap", None, |p| {
            heatmap(
                p,
                "Confusion (row-normalised)",
                ("true class", "declared class"),
                &labels,
                &labels,
                &values,
                2,
            )
        });
        // Both ends of the colour map appear (the diagonal is the maximum: yellow).
        let px: Vec<&[u8]> = rgb.chunks_exact(3).collect();
        assert!(px.iter().any(|p| *p == [253, 231, 37]), "max colour missing");
        assert!(px.iter().any(|p| *p == [68, 1, 84]), "min colour missing");
        // Non-finite and constant matrices are fine.
        let odd = vec![f64::NAN, 1.0, 1.0, 1.0];
        let two: Vec<String> = vec!["a".into(), "b".into()];
        check("heatmap-odd", None, |p| {
            heatmap(p, "odd", ("", ""), &two, &two, &odd, 3)
        });
        let p = out_dir().join("bad-heat.png");
        assert!(heatmap(&p, "t", ("", ""), &two, &two, &[1.0, 2.0, 3.0], 2).is_err());
        assert!(heatmap(&p, "t", ("", ""), &[], &two, &[], 2).is_err());
    }

    #[test]
    fn image_grid_renders_and_scales() {
        let n = 51;
        let blob: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = ((k / n) as f64 - 25.0, (k % n) as f64 - 25.0);
                (-(i * i + j * j) / 60.0).exp() * 7.0
            })
            .collect();
        let ramp: Vec<f64> = (0..20 * 30).map(|k| (k % 30) as f64).collect();
        let zeros = vec![0.0; 16];
        let images: Vec<(String, usize, usize, &[f64])> = vec![
            ("Avalon".into(), n, n, &blob),
            ("ramp".into(), 20, 30, &ramp),
            ("zeros".into(), 4, 4, &zeros),
        ];
        let lin = check("grid-lin", None, |p| {
            image_grid(p, "SAL images", &images, 2, ImageScale::Linear)
        });
        let db = check("grid-db", None, |p| {
            image_grid(p, "SAL images", &images, 2, ImageScale::Db { dynamic_range_db: 30.0 })
        });
        assert_ne!(lin, db);
        let p = out_dir().join("bad-grid.png");
        let wrong: Vec<(String, usize, usize, &[f64])> = vec![("x".into(), 3, 3, &zeros)];
        assert!(image_grid(&p, "t", &wrong, 2, ImageScale::Linear).is_err());
        assert!(image_grid(&p, "t", &images, 0, ImageScale::Linear).is_err());
        assert!(image_grid(&p, "t", &[], 2, ImageScale::Linear).is_err());
    }

    #[test]
    fn grey_levels_normalise_to_max() {
        assert_eq!(
            grey_levels(&[0.0, 1.0, 2.0, -4.0], ImageScale::Linear),
            vec![0, 64, 128, 255]
        );
        // 20 dB range: 0.1 of max = -20 dB -> black; 10^(-0.5) = -10 dB -> half.
        let g = grey_levels(
            &[1.0, 0.1, 10f64.powf(-0.5), 0.0],
            ImageScale::Db { dynamic_range_db: 20.0 },
        );
        assert_eq!(g, vec![255, 0, 128, 0]);
        assert_eq!(grey_levels(&[0.0, 0.0], ImageScale::Linear), vec![0, 0]);
        assert_eq!(grey_levels(&[f64::NAN, 2.0], ImageScale::Linear), vec![0, 255]);
    }

    #[test]
    fn scatter_renders_with_fit() {
        let look1: Vec<(f64, f64)> = (0..40)
            .map(|i| (i as f64 / 40.0, 0.9 * i as f64 / 40.0 + 0.05))
            .collect();
        let look2: Vec<(f64, f64)> = (0..40)
            .map(|i| (i as f64 / 40.0, ((i * 7) % 40) as f64 / 40.0))
            .collect();
        let series = vec![("look 1".to_string(), look1), ("look 2".to_string(), look2)];
        let with = check("scatter-fit", Some(CHART_SIZE), |p| {
            scatter(p, "IG vs SAL", "IG", "SAL", &series, true)
        });
        let without = check("scatter", Some(CHART_SIZE), |p| {
            scatter(p, "IG vs SAL", "IG", "SAL", &series, false)
        });
        assert_ne!(with, without);
        assert!(scatter(&out_dir().join("bad-sc.png"), "t", "x", "y", &[], false).is_err());
    }

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), RGBColor(68, 1, 84));
        assert_eq!(viridis(2.0), RGBColor(253, 231, 37));
    }

    #[test]
    fn every_figure_writes_an_svg_beside_its_png() {
        let dir = out_dir().join("svg");
        std::fs::create_dir_all(&dir).unwrap();
        let two: Vec<String> = vec!["a, \"x\"".into(), "b".into()];
        let png = dir.join("conf.png");
        heatmap(
            &png,
            "cell 0 (macro F1 0.750)",
            ("true class", "declared class"),
            &two,
            &two,
            &[3.0, 1.0, 0.0, 4.0],
            0,
        )
        .unwrap();
        let line = dir.join("line.png");
        line_chart(&line, "t", "x", "y", &curves(), YRange::Unit).unwrap();
        for p in [&png, &line] {
            let svg = std::fs::read_to_string(p.with_extension("svg")).unwrap();
            assert!(
                svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
                "{}",
                p.display()
            );
            assert!(decode(p).0 > 0);
        }
        let svg = std::fs::read_to_string(png.with_extension("svg")).unwrap();
        // The axis titles and the title are text in the SVG (the name escaped).
        for t in ["true class", "declared class", "macro F1 0.750", "a, &quot;x&quot;"] {
            assert!(svg.contains(t), "{t} missing");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn unit_axes_fit_the_data_or_span_0_to_1() {
        let v = [0.62, 0.70, 0.81];
        let (lo, hi) = unit_range(v.iter().copied(), false).unwrap();
        assert!(lo > 0.55 && lo < 0.62 && hi > 0.81 && hi < 0.85, "{lo} {hi}");
        // Nearly flat data: at least 0.1 tall, centred.
        let (lo, hi) = unit_range([0.9, 0.9001].into_iter(), false).unwrap();
        assert!((hi - lo - 0.1).abs() < 1e-12 && (lo + hi - 1.8001).abs() < 1e-9);
        assert_eq!(unit_range(v.iter().copied(), true), Some((0.0, 1.0)));
        // A negative Pearson widens the full range rather than being cut off.
        assert_eq!(unit_range([-0.2, 0.5].into_iter(), true), Some((-0.2, 1.0)));
        assert_eq!(unit_range([f64::NAN].into_iter(), true), None);
        assert!(YRange::Fixed(1.0, 0.0).resolve(v.iter().copied()).is_err());
    }

    #[test]
    fn long_titles_shrink_then_wrap_to_fit() {
        let short = "macro F1 against pose error";
        assert_eq!(title_lines(short, 1000, 26), (vec![short.to_string()], 26));
        let long =
            "macro F1 against pose error: modality sal, train ig-speckle-sa5-qpe0, test sal-sa5-qpe3.1416 and more";
        let (lines, size) = title_lines(long, 480, 26);
        assert_eq!(lines.len(), 2);
        assert!(size >= 15, "{size}");
        assert_eq!(lines.join(" "), long);
        for l in &lines {
            let (w, _) = (FONT, size).into_font().box_size(l).unwrap();
            assert!(w <= 480, "{l}: {w}");
        }
        assert!(title_height(long, 480, 26) > title_height(short, 480, 26));
    }

    #[test]
    fn panels_share_one_figure() {
        let series = curves();
        let styled: Vec<StyledSeries> = series
            .iter()
            .enumerate()
            .map(|(i, (l, p))| StyledSeries {
                label: l,
                points: p,
                color: i,
                dashed: false,
            })
            .collect();
        let panels = [
            LinePanel {
                title: "QMSE".into(),
                series: styled.clone(),
            },
            LinePanel {
                title: "MPM".into(),
                series: styled[..3].to_vec(),
            },
        ];
        let rgb = check("panels", Some((2 * PANEL_WIDTH + LEGEND_WIDTH, CHART_SIZE.1)), |p| {
            line_panels(
                p,
                "F1 vs pose error",
                "pose error (deg)",
                "macro F1",
                &panels,
                YRange::Unit,
            )
        });
        assert!(!rgb.is_empty());
        assert!(line_panels(&out_dir().join("none.png"), "t", "x", "y", &[], YRange::Fit).is_err());
    }
}
