//! Images in memory, and their PNG previews.
//!
//! [`Image`] is the one image type of host-gen: IG images and simulated SAL/SAR images
//! alike are linear amplitude, row-major, row 0 the nearest range (`DESIGN.md`
//! section 2). Images travel as `.npy` files ([`crate::npy`]); PNGs are previews only.

/// A real image, row-major (`data[i * cols + j]` is row `i`, column `j`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Image {
    /// Rows (range samples, row 0 nearest).
    pub rows: usize,
    /// Columns (cross-range samples, column 0 most negative).
    pub cols: usize,
    /// Pixel values, row-major, `rows * cols` of them.
    pub data: Vec<f64>,
}

impl Image {
    /// An all-zero `rows x cols` image.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// Pixel `(i, j)`, or `None` outside the image.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        if i < self.rows && j < self.cols {
            self.data.get(i * self.cols + j).copied()
        } else {
            None
        }
    }

    /// Largest pixel value (0 for an empty image; NaN pixels are ignored).
    pub fn max(&self) -> f64 {
        self.data.iter().copied().fold(0.0, f64::max)
    }

    /// Sum of all pixels.
    pub fn sum(&self) -> f64 {
        self.data.iter().sum()
    }

    /// Sum of squared pixels (the image's power for an amplitude image).
    pub fn power(&self) -> f64 {
        self.data.iter().map(|x| x * x).sum()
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
pub fn png_bytes(img: &Image, scale: PngScale) -> Result<Vec<u8>, String> {
    if img.rows == 0 || img.cols == 0 || img.data.len() != img.rows * img.cols {
        return Err(format!(
            "cannot draw a {} x {} image with {} pixels",
            img.rows,
            img.cols,
            img.data.len()
        ));
    }
    let (w, h) = (
        u32::try_from(img.cols).map_err(|_| "image too wide for PNG".to_string())?,
        u32::try_from(img.rows).map_err(|_| "image too tall for PNG".to_string())?,
    );
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(|e| e.to_string())?;
    writer
        .write_image_data(&to_gray8(img, scale))
        .map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

/// Writes a greyscale PNG preview of `img` to `path`, atomically.
pub fn write_png(path: &std::path::Path, img: &Image, scale: PngScale) -> Result<(), String> {
    let bytes = png_bytes(img, scale).map_err(|e| format!("{}: {e}", path.display()))?;
    crate::fsutil::write_atomic(path, &bytes)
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
