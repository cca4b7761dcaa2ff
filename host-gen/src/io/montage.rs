//! Labelled image montages with a colour bar (`host-gen show`, `host-gen inspect
//! --templates`): each image upscaled by nearest neighbour, its label (file name,
//! peak) above it, and one grey-scale bar at the right that says what the grey levels
//! mean.
//!
//! With [`MontageScale::Peak`] each image is normalised to its own peak, with the same
//! mapping as the PNG previews ([`crate::io::png::to_gray8`]): linear (`a / peak`) or
//! dB (`20 log10(a / peak)` over `range` dB below the peak). The bar is then in units
//! of each image's peak ("x peak" or "dB re peak"), and each label gives that peak,
//! so absolute values can be read back. [`MontageScale::Levels`] (templates) maps
//! quantization level 1 to black and nQ to white for every image alike.
//!
//! Pixels are written straight into an RGB buffer; plotters (`BitMapBackend::
//! with_buffer`) only draws the text, with DejaVu Sans embedded from the `dejavu`
//! crate (no system fonts needed; the same inputs give the same PNG bytes).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::image::Image;
use crate::io::atomic::{AtomicWriteError, write_atomic};
use crate::io::png::{PngScale, to_gray8};

/// Outer margin and gap between cells, pixels.
const MARGIN: usize = 12;
/// Height of the two label lines above each image, pixels.
const LABEL_H: usize = 36;
/// A cell is at least this wide, so that labels have room.
const MIN_CELL_W: usize = 150;
/// Colour bar: bar width, then room for the tick labels and the bar's title.
const BAR_W: usize = 18;
const BAR_LABELS_W: usize = 92;
/// The bar is at least this tall.
const MIN_BAR_H: usize = 160;
/// Largest montage side, pixels (a larger montage is refused with [`MontageError::Size`]).
pub const MAX_SIDE: usize = 16_000;
const FONT: &str = "sans-serif";
const FONT_PX: f64 = 14.0;

/// One image of a montage and its label.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Shown above the image (a file name, a class and bin).
    pub label: String,
    /// The image (linear amplitude, non-negative).
    pub image: Image,
}

/// How a montage maps values to grey.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MontageScale {
    /// Relative to each image's peak, as the PNG previews: linear or dB.
    Peak(PngScale),
    /// Quantization levels: 1 black to `n` white, the same for every image (a
    /// template's mean or most likely level); ticks at the integer levels.
    Levels(u8),
}

impl From<PngScale> for MontageScale {
    fn from(s: PngScale) -> Self {
        MontageScale::Peak(s)
    }
}

/// Grey levels of `img` under `scale`.
fn grey(img: &Image, scale: MontageScale) -> Vec<u8> {
    match scale {
        MontageScale::Peak(s) => to_gray8(img, s),
        MontageScale::Levels(n) => {
            let span = f64::from(n.max(2) - 1);
            img.data
                .iter()
                .map(|&v| {
                    let t = if v.is_finite() { (v - 1.0) / span } else { 0.0 };
                    (t.clamp(0.0, 1.0) * 255.0).round() as u8
                })
                .collect()
        }
    }
}

/// How a montage is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MontageOptions {
    /// Grey mapping (each image's peak, linear or dB; or fixed levels).
    pub scale: MontageScale,
    /// Nearest-neighbour upscale factor (>= 1).
    pub upscale: usize,
    /// Images per row (`None`: `ceil(sqrt(n))`).
    pub columns: Option<usize>,
}

impl MontageOptions {
    /// [`MontageOptions::auto_upscale`] for `panels`, lowered until the montage fits in
    /// [`MAX_SIDE`] pixels a side (720 panels of 51 x 51 at x5 do not), but not below 1.
    pub fn fitting_upscale(panels: &[Panel], opts: &MontageOptions) -> usize {
        let mut o = MontageOptions {
            upscale: Self::auto_upscale(panels),
            ..*opts
        };
        while o.upscale > 1 && layout(panels, &o).is_err() {
            o.upscale -= 1;
        }
        o.upscale
    }

    /// The factor that makes the largest side of `panels` about 256 pixels (at least 1).
    pub fn auto_upscale(panels: &[Panel]) -> usize {
        let side = panels
            .iter()
            .map(|p| p.image.rows.max(p.image.cols))
            .max()
            .unwrap_or(1)
            .max(1);
        (256 / side).max(1)
    }
}

/// Why a montage cannot be drawn or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum MontageError {
    /// No images.
    Empty,
    /// An image is empty or its pixel count does not match its shape (its label).
    Shape(String),
    /// The upscale factor is 0, or the montage would exceed [`MAX_SIDE`] pixels.
    Size(String),
    /// Drawing the text failed.
    Draw(String),
    /// The PNG encoder failed.
    Encode(png::EncodingError),
    /// Writing the file failed.
    Write(AtomicWriteError),
}

impl fmt::Display for MontageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MontageError::Empty => f.write_str("montage: no images"),
            MontageError::Shape(l) => write!(f, "montage: {l}: empty image or pixel count not rows x cols"),
            MontageError::Size(m) => write!(f, "montage: {m}"),
            MontageError::Draw(m) => write!(f, "montage: drawing text: {m}"),
            MontageError::Encode(e) => write!(f, "montage: PNG encoder: {e}"),
            MontageError::Write(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for MontageError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            MontageError::Encode(e) => Some(e),
            MontageError::Write(e) => Some(e),
            _ => None,
        }
    }
}

/// Where everything goes, pixels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Whole picture.
    pub width: usize,
    /// Whole picture.
    pub height: usize,
    /// Images per row and rows of images.
    pub grid: (usize, usize),
    /// One cell (label band and image area).
    pub cell: (usize, usize),
    /// Top-left corner of each panel's image, in panel order.
    pub origins: Vec<(usize, usize)>,
    /// The colour bar: left, top, height.
    pub bar: (usize, usize, usize),
}

/// The layout of `panels` under `opts`.
pub fn layout(panels: &[Panel], opts: &MontageOptions) -> Result<Layout, MontageError> {
    if panels.is_empty() {
        return Err(MontageError::Empty);
    }
    for p in panels {
        let i = &p.image;
        if i.rows == 0 || i.cols == 0 || i.data.len() != i.rows * i.cols {
            return Err(MontageError::Shape(p.label.clone()));
        }
    }
    let s = opts.upscale;
    if s == 0 {
        return Err(MontageError::Size("upscale factor 0 (expected >= 1)".into()));
    }
    let n = panels.len();
    let cols = opts
        .columns
        .unwrap_or_else(|| n.isqrt() + usize::from(n.isqrt() * n.isqrt() < n));
    let cols = cols.clamp(1, n);
    let rows = n.div_ceil(cols);
    let too_big = || MontageError::Size(format!("{n} images at x{s} exceed {MAX_SIDE} pixels a side"));
    let img_w = panels.iter().map(|p| p.image.cols).max().unwrap_or(1);
    let img_h = panels.iter().map(|p| p.image.rows).max().unwrap_or(1);
    let (img_w, img_h) = (
        img_w.checked_mul(s).ok_or_else(too_big)?,
        img_h.checked_mul(s).ok_or_else(too_big)?,
    );
    let cell = (img_w.max(MIN_CELL_W), LABEL_H + img_h);
    let grid_w = cols * cell.0 + (cols - 1) * MARGIN;
    let grid_h = rows * cell.1 + (rows - 1) * MARGIN;
    let bar_h = img_h.max(MIN_BAR_H);
    let width = MARGIN + grid_w + 2 * MARGIN + BAR_W + BAR_LABELS_W;
    let height = MARGIN + grid_h.max(LABEL_H + bar_h) + MARGIN;
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(too_big());
    }
    let origins = (0..n)
        .map(|k| {
            let (r, c) = (k / cols, k % cols);
            (MARGIN + c * (cell.0 + MARGIN), MARGIN + r * (cell.1 + MARGIN) + LABEL_H)
        })
        .collect();
    Ok(Layout {
        width,
        height,
        grid: (cols, rows),
        cell,
        origins,
        bar: (MARGIN + grid_w + 2 * MARGIN, MARGIN + LABEL_H, bar_h),
    })
}

fn ensure_font() -> Result<(), MontageError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok());
    if ok {
        Ok(())
    } else {
        Err(MontageError::Draw("the embedded DejaVu Sans font did not load".into()))
    }
}

/// The colour bar's ticks: `(fraction of the bar from the bottom, label)`, and its title.
pub fn bar_ticks(scale: MontageScale) -> (Vec<(f64, String)>, &'static str) {
    let scale = match scale {
        MontageScale::Peak(s) => s,
        MontageScale::Levels(n) => {
            let n = n.max(2);
            // At most 9 labelled levels, evenly spaced ending at nQ when a step allows.
            let span = n - 1;
            let step = (1..=5u8)
                .find(|&k| span / k <= 8 && span % k == 0)
                .unwrap_or_else(|| span.div_ceil(8));
            let mut ticks: Vec<(f64, String)> = (1..=n)
                .step_by(usize::from(step))
                .map(|l| (f64::from(l - 1) / f64::from(span), l.to_string()))
                .collect();
            if ticks.last().is_some_and(|t| t.0 < 1.0) {
                ticks.push((1.0, n.to_string()));
            }
            return (ticks, "level");
        }
    };
    match scale {
        PngScale::Linear => (
            (0..=4)
                .map(|k| (f64::from(k) / 4.0, format!("{:.2}", f64::from(k) / 4.0)))
                .collect(),
            "x peak",
        ),
        PngScale::Db { floor_db } => {
            let range = if floor_db > 0.0 { floor_db } else { 40.0 };
            // A 1-2-5 step giving at most 8 intervals.
            let step = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0]
                .into_iter()
                .find(|s| range / s <= 8.0)
                .unwrap_or(1000.0);
            let mut ticks = Vec::new();
            let mut db = 0.0;
            while db <= range + 1e-9 {
                // `0.0 - db`: the top tick reads "0", not "-0".
                ticks.push((1.0 - db / range, format!("{:.0}", 0.0 - db)));
                db += step;
            }
            (ticks, "dB re peak")
        }
    }
}

/// Shortens `text` (ending it with "...") until `fits` says it fits.
fn fit_text(text: &str, fits: impl Fn(&str) -> bool) -> String {
    if fits(text) {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    for keep in (1..chars.len()).rev() {
        let t: String = chars[..keep].iter().collect::<String>() + "...";
        if fits(&t) {
            return t;
        }
    }
    "...".into()
}

/// The PNG bytes of the montage of `panels`.
pub fn montage_png(panels: &[Panel], opts: &MontageOptions) -> Result<Vec<u8>, MontageError> {
    let lay = layout(panels, opts)?;
    ensure_font()?;
    let (w, h) = (lay.width, lay.height);
    let mut buf = vec![255u8; w * h * 3];
    let mut put = |x: usize, y: usize, g: u8| {
        let k = 3 * (y * w + x);
        buf[k..k + 3].copy_from_slice(&[g, g, g]);
    };
    let s = opts.upscale;
    for (p, &(x0, y0)) in panels.iter().zip(&lay.origins) {
        let grey = grey(&p.image, opts.scale);
        for i in 0..p.image.rows * s {
            for j in 0..p.image.cols * s {
                put(x0 + j, y0 + i, grey[(i / s) * p.image.cols + j / s]);
            }
        }
    }
    let (bx, by, bh) = lay.bar;
    for y in 0..bh {
        // Top white (the peak), bottom black.
        let g = (255.0 * (1.0 - y as f64 / (bh - 1).max(1) as f64)).round() as u8;
        for x in 0..BAR_W {
            put(bx + x, by + y, g);
        }
    }
    let draw_err = |e: plotters::drawing::DrawingAreaErrorKind<_>| MontageError::Draw(e.to_string());
    {
        let size = (
            u32::try_from(w).map_err(|_| MontageError::Size("too wide".into()))?,
            u32::try_from(h).map_err(|_| MontageError::Size("too tall".into()))?,
        );
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        let style = TextStyle::from((FONT, FONT_PX).into_font()).color(&BLACK);
        let px = |v: usize| i32::try_from(v).unwrap_or(i32::MAX);
        for (p, &(x0, y0)) in panels.iter().zip(&lay.origins) {
            let second = match opts.scale {
                MontageScale::Peak(_) => format!("{}x{}  peak {:.4e}", p.image.rows, p.image.cols, p.image.max()),
                MontageScale::Levels(_) => format!("{}x{}  max level {:.2}", p.image.rows, p.image.cols, p.image.max()),
            };
            let lines = [p.label.clone(), second];
            for (k, line) in lines.iter().enumerate() {
                let fits = |t: &str| {
                    root.estimate_text_size(t, &style)
                        .is_ok_and(|(tw, _)| tw as usize <= lay.cell.0)
                };
                let t = fit_text(line, fits);
                let y = y0 - LABEL_H + 2 + k * 17;
                root.draw_text(&t, &style, (px(x0), px(y))).map_err(draw_err)?;
            }
        }
        let right = style.pos(Pos::new(HPos::Left, VPos::Center));
        let (ticks, title) = bar_ticks(opts.scale);
        for (frac, label) in ticks {
            let y = by + ((1.0 - frac) * (bh - 1) as f64).round() as usize;
            root.draw(&PathElement::new(
                vec![(px(bx + BAR_W), px(y)), (px(bx + BAR_W + 4), px(y))],
                BLACK,
            ))
            .map_err(draw_err)?;
            root.draw_text(&label, &right, (px(bx + BAR_W + 7), px(y)))
                .map_err(draw_err)?;
        }
        root.draw_text(title, &style, (px(bx), px(by - LABEL_H + 2)))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(MontageError::Encode)?;
        writer.write_image_data(&buf).map_err(MontageError::Encode)?;
        writer.finish().map_err(MontageError::Encode)?;
    }
    Ok(out)
}

/// Writes the montage of `panels` to `path` as PNG, atomically.
pub fn write_montage(path: &Path, panels: &[Panel], opts: &MontageOptions) -> Result<(), MontageError> {
    let bytes = montage_png(panels, opts)?;
    write_atomic(path, &bytes).map_err(MontageError::Write)
}

/// A montage failure with the file it was meant for.
#[derive(Debug)]
pub struct MontageWriteError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub source: MontageError,
}

impl fmt::Display for MontageWriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.source {
            // The atomic writer's message already names the file.
            MontageError::Write(e) => e.fmt(f),
            e => write!(f, "{}: {e}", self.path.display()),
        }
    }
}

impl std::error::Error for MontageWriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(label: &str, rows: usize, cols: usize) -> Panel {
        let mut image = Image::zeros(rows, cols);
        for (k, v) in image.data.iter_mut().enumerate() {
            *v = k as f64;
        }
        Panel {
            label: label.into(),
            image,
        }
    }

    fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        (info.width, info.height, buf)
    }

    #[test]
    fn many_panels_get_the_largest_upscale_that_fits() {
        // A class of a pack with 1-degree bins: 720 panels of 51 x 51, 12 a row. At
        // the usual x5 the montage is over the limit (inspect --templates failed there).
        let panels: Vec<Panel> = (0..720).map(|k| panel(&format!("bin {k}"), 51, 51)).collect();
        let opts = MontageOptions {
            scale: PngScale::Linear.into(),
            upscale: 1,
            columns: Some(12),
        };
        let auto = MontageOptions::auto_upscale(&panels);
        assert!(layout(&panels, &MontageOptions { upscale: auto, ..opts }).is_err());
        let s = MontageOptions::fitting_upscale(&panels, &opts);
        assert!(s >= 1 && s < auto);
        assert!(layout(&panels, &MontageOptions { upscale: s, ..opts }).is_ok());
        assert!(layout(&panels, &MontageOptions { upscale: s + 1, ..opts }).is_err());
        // A few panels keep the usual factor.
        assert_eq!(MontageOptions::fitting_upscale(&panels[..24], &opts), auto);
    }

    #[test]
    fn three_images_make_a_two_by_two_grid_of_the_stated_size() {
        let panels = vec![panel("a.npy", 10, 12), panel("b.npy", 10, 12), panel("c.npy", 8, 8)];
        let opts = MontageOptions {
            scale: PngScale::Linear.into(),
            upscale: 20,
            columns: None,
        };
        let lay = layout(&panels, &opts).unwrap();
        assert_eq!(lay.grid, (2, 2));
        assert_eq!(lay.cell, (240, LABEL_H + 200));
        let grid_w = 2 * 240 + MARGIN;
        assert_eq!(lay.width, MARGIN + grid_w + 2 * MARGIN + BAR_W + BAR_LABELS_W);
        assert_eq!(lay.height, MARGIN + 2 * (LABEL_H + 200) + MARGIN + MARGIN);
        assert_eq!(lay.origins[2], (MARGIN, MARGIN + LABEL_H + 200 + MARGIN + LABEL_H));
        let (w, h, rgb) = decode(&montage_png(&panels, &opts).unwrap());
        assert_eq!((w as usize, h as usize), (lay.width, lay.height));
        // Nearest-neighbour upscaling: every pixel of the block of source pixel (i, j)
        // has that pixel's grey level (linear: k / peak).
        let grey = to_gray8(&panels[0].image, PngScale::Linear);
        let (x0, y0) = lay.origins[0];
        for (i, j) in [(0, 0), (3, 7), (9, 11)] {
            for (di, dj) in [(0, 0), (19, 19), (7, 13)] {
                let k = 3 * ((y0 + 20 * i + di) * w as usize + x0 + 20 * j + dj);
                assert_eq!(rgb[k..k + 3], [grey[i * 12 + j]; 3], "({i}, {j}) + ({di}, {dj})");
            }
        }
        // The colour bar runs from white (top) to black (bottom).
        let (bx, by, bh) = lay.bar;
        let at = |y: usize| rgb[3 * (y * w as usize + bx + 5)];
        assert_eq!((at(by), at(by + bh - 1)), (255, 0));
    }

    #[test]
    fn bad_input_is_refused_with_its_label() {
        let opts = MontageOptions {
            scale: PngScale::default().into(),
            upscale: 1,
            columns: None,
        };
        assert!(matches!(layout(&[], &opts), Err(MontageError::Empty)));
        let mut p = panel("bad.npy", 2, 2);
        p.image.data.pop();
        let e = layout(&[p], &opts).unwrap_err();
        assert!(e.to_string().contains("bad.npy"), "{e}");
        let zero = MontageOptions { upscale: 0, ..opts };
        assert!(matches!(layout(&[panel("a", 2, 2)], &zero), Err(MontageError::Size(_))));
        let huge = MontageOptions { upscale: 1000, ..opts };
        assert!(matches!(
            layout(&[panel("a", 51, 51)], &huge),
            Err(MontageError::Size(_))
        ));
    }

    #[test]
    fn db_ticks_span_the_range_in_a_1_2_5_step() {
        let (t, title) = bar_ticks(PngScale::Db { floor_db: 40.0 }.into());
        let labels: Vec<&str> = t.iter().map(|x| x.1.as_str()).collect();
        assert_eq!(labels, ["0", "-5", "-10", "-15", "-20", "-25", "-30", "-35", "-40"]);
        assert_eq!((t[0].0, t[8].0, title), (1.0, 0.0, "dB re peak"));
        let (t, _) = bar_ticks(PngScale::Db { floor_db: 25.0 }.into());
        assert_eq!(t.last().map(|x| x.1.as_str()), Some("-25"));
        assert_eq!(bar_ticks(PngScale::Linear.into()).0.len(), 5);
        let (t, title) = bar_ticks(MontageScale::Levels(4));
        assert_eq!(t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(), ["1", "2", "3", "4"]);
        assert_eq!((t[0].0, t[3].0, title), (0.0, 1.0, "level"));
        let (t, _) = bar_ticks(MontageScale::Levels(16));
        assert_eq!(
            t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(),
            ["1", "4", "7", "10", "13", "16"]
        );
        // Levels map 1 to black and nQ to white whatever the image's peak.
        let img = Image {
            rows: 1,
            cols: 3,
            data: vec![1.0, 2.5, 4.0],
        };
        assert_eq!(grey(&img, MontageScale::Levels(4)), [0, 128, 255]);
    }
}
