//! Greyscale PNG previews of images (previews only; images travel as `.npy`).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::image::Image;
use crate::io::atomic::{AtomicWriteError, write_atomic};

/// Why an image cannot be drawn as a PNG.
#[derive(Debug)]
#[non_exhaustive]
pub enum PngError {
    /// The image is empty or its pixel count does not match its shape.
    Shape {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Pixels present.
        pixels: usize,
    },
    /// The image is wider or taller than a PNG can be.
    TooLarge,
    /// The encoder failed.
    Encode(png::EncodingError),
}

impl fmt::Display for PngError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PngError::Shape { rows, cols, pixels } => {
                write!(f, "cannot draw a {rows} x {cols} image with {pixels} pixels")
            }
            PngError::TooLarge => f.write_str("image too large for PNG"),
            PngError::Encode(e) => write!(f, "PNG encoder: {e}"),
        }
    }
}

impl std::error::Error for PngError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PngError::Encode(e) => Some(e),
            _ => None,
        }
    }
}

/// Why [`write_png`] failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum PngWriteError {
    /// The image cannot be drawn (the file it was meant for, and why).
    Draw {
        /// The file.
        path: PathBuf,
        /// Why.
        source: PngError,
    },
    /// Writing the file failed.
    Write(AtomicWriteError),
}

impl fmt::Display for PngWriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PngWriteError::Draw { path, source } => write!(f, "{}: {source}", path.display()),
            PngWriteError::Write(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for PngWriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PngWriteError::Draw { source, .. } => Some(source),
            PngWriteError::Write(e) => Some(e),
        }
    }
}

/// How a PNG preview maps amplitude to grey levels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PngScale {
    /// `20 log10(a / max)` clipped to `[-floor_db, 0]` and mapped linearly onto 0..=255
    /// (the image maximum is white; `floor_db` below it and everything under is black).
    /// The default, with a 40 dB floor: IG and SAL images span tens of dB.
    Db {
        /// Dynamic range shown, dB (> 0).
        floor_db: f64,
    },
    /// `a / max` mapped linearly onto 0..=255.
    Linear,
}

impl Default for PngScale {
    fn default() -> Self {
        PngScale::Db { floor_db: 40.0 }
    }
}

/// 8-bit grey levels of `img` under `scale`, row-major, row 0 first (the nearest
/// range at the top of the picture). An all-zero (or empty) image is all black;
/// NaN pixels are black.
pub fn to_gray8(img: &Image, scale: PngScale) -> Vec<u8> {
    let max = img.max();
    // Written so that a NaN maximum draws black too.
    let any = max > 0.0;
    img.data
        .iter()
        .map(|&a| {
            if !any || !a.is_finite() || a <= 0.0 {
                return 0;
            }
            let level = match scale {
                PngScale::Linear => a / max,
                PngScale::Db { floor_db } => {
                    let floor = if floor_db > 0.0 { floor_db } else { 40.0 };
                    (20.0 * (a / max).log10() + floor) / floor
                }
            };
            (level.clamp(0.0, 1.0) * 255.0).round() as u8
        })
        .collect()
}

/// The bytes of an 8-bit greyscale PNG of `img`.
pub fn png_bytes(img: &Image, scale: PngScale) -> Result<Vec<u8>, PngError> {
    if img.rows == 0 || img.cols == 0 || img.data.len() != img.rows * img.cols {
        return Err(PngError::Shape {
            rows: img.rows,
            cols: img.cols,
            pixels: img.data.len(),
        });
    }
    let (w, h) = (
        u32::try_from(img.cols).map_err(|_| PngError::TooLarge)?,
        u32::try_from(img.rows).map_err(|_| PngError::TooLarge)?,
    );
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(PngError::Encode)?;
    writer
        .write_image_data(&to_gray8(img, scale))
        .map_err(PngError::Encode)?;
    writer.finish().map_err(PngError::Encode)?;
    Ok(out)
}

/// Writes a greyscale PNG preview of `img` to `path`, atomically.
pub fn write_png(path: &Path, img: &Image, scale: PngScale) -> Result<(), PngWriteError> {
    let bytes = png_bytes(img, scale).map_err(|source| PngWriteError::Draw {
        path: path.to_path_buf(),
        source,
    })?;
    write_atomic(path, &bytes).map_err(PngWriteError::Write)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn db_scale_maps_max_to_white_and_floor_to_black() {
        let img = Image {
            rows: 1,
            cols: 5,
            data: vec![1.0, 0.1, 0.01, 0.001, 0.0],
        };
        assert_eq!(to_gray8(&img, PngScale::default()), vec![255, 128, 0, 0, 0]);
        assert_eq!(to_gray8(&img, PngScale::Linear), vec![255, 26, 3, 0, 0]);
        assert_eq!(to_gray8(&Image::zeros(2, 2), PngScale::default()), vec![0; 4]);
    }

    #[test]
    fn png_round_trips_through_the_decoder() {
        let mut img = Image::zeros(3, 4);
        img.data[5] = 2.0;
        img.data[6] = 0.2;
        let bytes = png_bytes(&img, PngScale::default()).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(
            (info.width, info.height, info.color_type),
            (4, 3, png::ColorType::Grayscale)
        );
        assert_eq!(&buf[..12], &[0, 0, 0, 0, 0, 255, 128, 0, 0, 0, 0, 0]);
        assert!(png_bytes(&Image::zeros(0, 0), PngScale::Linear).is_err());
    }
}
