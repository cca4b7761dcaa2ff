//! The one image type of host-gen.
//!
//! [`Image`]: IG images and simulated SAL/SAR images alike are linear amplitude,
//! row-major, row 0 the nearest range (`DESIGN.md` section 2). Images travel as `.npy`
//! files (`io::npy`); PNGs (`io::png`) are previews only.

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

/// Pearson correlation of two pixel sequences of the same length, the figure the
/// IG/SAL comparisons quote (`NaN` when the lengths differ, a sequence is empty, or
/// either is constant).
///
/// ```
/// use host_gen::image::pearson;
/// assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 7.0]) - 0.9934).abs() < 1e-4);
/// assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
/// assert!(pearson(&[1.0, 2.0], &[1.0]).is_nan());
/// ```
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() {
        return f64::NAN;
    }
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}
