//! The float64 reference of the whole pipeline (host only): the same formulas as
//! the fixed-point core with no fixed point anywhere, used by tests to bound what
//! the integer arithmetic costs.

#![allow(clippy::arithmetic_side_effects, clippy::indexing_slicing)]

use crate::classify::Algorithm;
use crate::shift::Shift;
use crate::train::Templates;

/// Pose alignment in f64 with `f64::sin_cos` and `f64::round` (half away from
/// zero), the formula of [`crate::align`].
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

/// Classifies `image` with float templates, exactly as [`crate::classify()`] does.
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
        for shift in crate::shift::shifts(max_shift) {
            let mut acc = 0.0;
            crate::shift::for_each_shifted(&levels, rows, cols, shift, |p, l| {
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
