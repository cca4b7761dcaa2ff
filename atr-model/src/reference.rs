//! The float64 reference of the whole pipeline (host only): the same formulas as
//! the fixed-point core with no fixed point anywhere, used by tests to bound what
//! the integer arithmetic costs.

use crate::templates::Templates;
use atr_core::Algorithm;
use atr_core::Shift;

/// Pose alignment in f64 with `f64::sin_cos` and `f64::round` (half away from
/// zero), the formula of [`atr_core::align`].
pub fn align(image: &[f64], rows: usize, cols: usize, pose_deg: f64) -> Vec<f64> {
    let (s, c) = pose_deg.to_radians().sin_cos();
    let ic = ((rows - 1) / 2) as f64;
    let jc = ((cols - 1) / 2) as f64;
    let mut out = vec![0.0; rows * cols];
    for i in 0..rows {
        for j in 0..cols {
            let di = i as f64 - ic;
            let dj = j as f64 - jc;
            let si = (ic + di * c - dj * s).round();
            let sj = (jc + di * s + dj * c).round();
            if si >= 0.0 && sj >= 0.0 && (si as usize) < rows && (sj as usize) < cols {
                out[i * cols + j] = image[si as usize * cols + sj as usize];
            }
        }
    }
    out
}

/// Quantization in f64: `minPixel = max / 10^(tau/20)`, boundaries
/// `linspace(minPixel, max, nQ)`, level `1 + #{q < nQ : I >= b_q}`.
pub fn quantize(image: &[f64], n_levels: u8, tau_db: f64) -> Vec<u8> {
    let max = image.iter().copied().fold(0.0f64, f64::max);
    if max <= 0.0 {
        return vec![1; image.len()];
    }
    let n = usize::from(n_levels);
    let b1 = max / 10f64.powf(tau_db / 20.0);
    let bounds: Vec<f64> = (0..n - 1)
        .map(|q| b1 + q as f64 * (max - b1) / (n - 1) as f64)
        .collect();
    image
        .iter()
        .map(|&v| 1 + bounds.iter().filter(|&&b| v >= b).count() as u8)
        .collect()
}

/// The pose bin of a pose in degrees.
pub fn bin_of(pose_deg: f64, bin_deg: f64, n_bins: usize) -> usize {
    let p = pose_deg.rem_euclid(360.0);
    ((p / bin_deg).floor() as usize).min(n_bins - 1)
}

/// The shifts searched for `max_shift = s`, in the core's search order: (0, 0)
/// first, then rows and columns from -s to s ([`atr_core::MAX_SHIFT`] is the
/// largest `s`). Ties keep the earlier shift.
pub fn shift_search_order(max_shift: u8) -> Vec<Shift> {
    let s = max_shift as i8;
    let mut out = vec![Shift::default()];
    for dr in -s..=s {
        for dc in -s..=s {
            if (dr, dc) != (0, 0) {
                out.push(Shift { dr, dc });
            }
        }
    }
    out
}

/// Calls `f(p, level)` for every template pixel `p` (row-major) with the test
/// level at `p` shifted by `shift`: template pixel `(i, j)` meets test pixel
/// `(i + dr, j + dc)`, and a test pixel outside the image is level 1.
pub fn for_each_shifted(levels: &[u8], rows: usize, cols: usize, shift: Shift, mut f: impl FnMut(usize, u8)) {
    for i in 0..rows {
        for j in 0..cols {
            let si = i as isize + isize::from(shift.dr);
            let sj = j as isize + isize::from(shift.dc);
            let inside = si >= 0 && sj >= 0 && (si as usize) < rows && (sj as usize) < cols;
            f(
                i * cols + j,
                if inside {
                    levels[si as usize * cols + sj as usize]
                } else {
                    1
                },
            );
        }
    }
}

/// A float reference decision.
#[derive(Clone, Debug, PartialEq)]
pub struct RefDecision {
    /// Declared class (lowest score, ties to the lowest index).
    pub class: usize,
    /// Pose bin.
    pub bin: usize,
    /// Best score per class (QMSE: sum of squared level differences; MPM: sum of
    /// penalties).
    pub scores: Vec<f64>,
    /// Best shift per class.
    pub shifts: Vec<Shift>,
}

/// Classifies `image` with float templates, exactly as [`atr_core::classify()`] does.
pub fn classify(t: &Templates, image: &[f64], pose_deg: f64, algorithm: Algorithm, max_shift: u8) -> RefDecision {
    let (rows, cols) = (t.cfg.rows, t.cfg.cols);
    let aligned = align(image, rows, cols, pose_deg);
    let levels = quantize(&aligned, t.cfg.n_levels, t.cfg.tau_db);
    let bin = bin_of(pose_deg, t.cfg.bin_deg, t.n_bins);
    let nq = usize::from(t.cfg.n_levels);
    let mut scores = Vec::new();
    let mut shifts = Vec::new();
    for class in 0..t.cfg.class_names.len() {
        let mut best: Option<(f64, Shift)> = None;
        for shift in shift_search_order(max_shift) {
            let mut acc = 0.0;
            for_each_shifted(&levels, rows, cols, shift, |p, l| {
                acc += match algorithm {
                    Algorithm::Qmse => {
                        let d = f64::from(l) - t.qmse_template(bin, class)[p];
                        d * d
                    }
                    Algorithm::Mpm => t.mpm_template(bin, class)[p * nq + usize::from(l) - 1],
                };
            });
            if best.is_none_or(|(b, _)| acc < b) {
                best = Some((acc, shift));
            }
        }
        let (s, sh) = best.unwrap_or((0.0, Shift::default()));
        scores.push(s);
        shifts.push(sh);
    }
    let mut class = 0;
    for (c, &s) in scores.iter().enumerate() {
        if s < scores[class] {
            class = c;
        }
    }
    RefDecision {
        class,
        bin,
        scores,
        shifts,
    }
}
