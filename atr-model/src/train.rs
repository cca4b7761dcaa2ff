//! Template training (host side): QMSE means and MPM penalty tables from quantized
//! training images, in f64 (`DESIGN.md` section 6, the study's Eqs 4.1, 4.3-4.7).
//!
//! Training images are aligned by their true pose and quantized by the same code
//! the classifier runs ([`FrontEnd::Fixed`]: atr-core's [`atr_core::align`] and
//! [`atr_core::quantize`]), so training and test quantize bit for bit alike. The
//! float64 reference pipeline trains with [`FrontEnd::Float`] instead
//! ([`mod@crate::reference`]). Means and penalties are computed in f64 from the level
//! counts; [`crate::pack_write`] rounds them into the pack's Q formats.

use atr_core::pose::Pose;
use atr_core::quantize::{MAX_LEVELS, MIN_LEVELS};

use crate::templates::{Templates, TrainConfig};
use crate::units::PoseDegrees;

/// The study's MPM hedge v (Eq 4.4).
pub const DEFAULT_HEDGE: f64 = 0.01;

/// How training images are aligned and quantized.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrontEnd {
    /// The core's own fixed-point code (what packs are built with).
    Fixed,
    /// The float64 reference formulas.
    Float,
}

/// Why training failed.
#[derive(Clone, Debug, PartialEq)]
pub enum TrainError {
    /// A configuration value is out of range.
    Config(String),
    /// An image has the wrong pixel count.
    ImageSize {
        /// Expected pixels.
        expected: usize,
        /// Pixels given.
        found: usize,
    },
    /// A class index outside the class list.
    NoSuchClass(usize),
    /// A pose that is not finite.
    BadPose(f64),
    /// A (class, bin) received no training image.
    EmptyBin {
        /// Class name.
        class: String,
        /// Bin index.
        bin: usize,
    },
}

impl std::fmt::Display for TrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainError::Config(s) => write!(f, "bad training configuration: {s}"),
            TrainError::ImageSize { expected, found } => {
                write!(f, "training image has {found} pixels, expected {expected}")
            }
            TrainError::NoSuchClass(c) => write!(f, "class index {c} is not in the class list"),
            TrainError::BadPose(p) => write!(f, "training pose {p} is not finite"),
            TrainError::EmptyBin { class, bin } => write!(
                f,
                "class {class}, pose bin {bin} has no training images (azimuth step coarser than the bin?)"
            ),
        }
    }
}

impl std::error::Error for TrainError {}

/// Accumulates quantized training images per (bin, class).
#[derive(Clone, Debug)]
pub struct Trainer {
    cfg: TrainConfig,
    front: FrontEnd,
    n_bins: usize,
    /// `[bin][class][pixel][level-1]` level counts.
    counts: Vec<u32>,
    /// `[bin][class][pixel][level-1]` expected level counts added by
    /// [`Trainer::add_expected`]; empty until the first such call.
    expected: Vec<f64>,
    /// `[bin][class]` image counts.
    n_images: Vec<u32>,
    aligned: Vec<u16>,
    levels: Vec<u8>,
}

impl Trainer {
    /// A trainer for `cfg`.
    pub fn new(cfg: TrainConfig, front: FrontEnd) -> Result<Self, TrainError> {
        if !(MIN_LEVELS..=MAX_LEVELS).contains(&cfg.n_levels) {
            return Err(TrainError::Config(format!("nQ = {} is outside 2..=16", cfg.n_levels)));
        }
        if cfg.rows == 0
            || cfg.cols == 0
            || cfg.pixels() > atr_core::pack::MAX_PIXELS
            || cfg.rows > 65_535
            || cfg.cols > 65_535
        {
            return Err(TrainError::Config(format!(
                "image size {} x {} is invalid",
                cfg.rows, cfg.cols
            )));
        }
        if !(cfg.bin_deg.is_finite() && cfg.bin_mdeg() >= 1 && cfg.bin_deg <= 360.0) {
            return Err(TrainError::Config(format!(
                "bin size {} degrees is outside (0, 360]",
                cfg.bin_deg
            )));
        }
        if cfg.class_names.is_empty() || cfg.class_names.len() > atr_core::pack::MAX_CLASSES {
            return Err(TrainError::Config(format!(
                "{} classes given, 1..={} supported",
                cfg.class_names.len(),
                atr_core::pack::MAX_CLASSES
            )));
        }
        if !(cfg.tau_db.is_finite() && cfg.tau_db >= 0.0) {
            return Err(TrainError::Config(format!(
                "tau = {} dB must be finite and >= 0",
                cfg.tau_db
            )));
        }
        if !(cfg.hedge.is_finite() && cfg.hedge > 0.0) {
            return Err(TrainError::Config(format!("MPM hedge v = {} must be > 0", cfg.hedge)));
        }
        let n_bins = cfg.n_bins();
        let nc = cfg.class_names.len();
        let px = cfg.pixels();
        Ok(Self {
            counts: vec![0; n_bins * nc * px * usize::from(cfg.n_levels)],
            expected: Vec::new(),
            n_images: vec![0; n_bins * nc],
            aligned: vec![0; px],
            levels: vec![0; px],
            n_bins,
            front,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    /// Adds one training image of `class` at its true pose `pose_deg`.
    pub fn add(&mut self, class: usize, pose_deg: f64, image: &[u16]) -> Result<(), TrainError> {
        let px = self.cfg.pixels();
        if image.len() != px {
            return Err(TrainError::ImageSize {
                expected: px,
                found: image.len(),
            });
        }
        if class >= self.cfg.class_names.len() {
            return Err(TrainError::NoSuchClass(class));
        }
        let pose = Pose::from_degrees(pose_deg).ok_or(TrainError::BadPose(pose_deg))?;
        let bin = match self.front {
            FrontEnd::Fixed => {
                atr_core::align::align(image, self.cfg.rows, self.cfg.cols, pose, &mut self.aligned);
                let floor = crate::units::floor_ratio_q32(self.cfg.tau_db);
                atr_core::quantize::quantize(&self.aligned, self.cfg.n_levels, floor, &mut self.levels);
                pose.bin(self.cfg.bin_mdeg()) as usize
            }
            FrontEnd::Float => {
                let img: Vec<f64> = image.iter().map(|&v| f64::from(v)).collect();
                let al = crate::reference::align(&img, self.cfg.rows, self.cfg.cols, pose_deg);
                self.levels = crate::reference::quantize(&al, self.cfg.n_levels, self.cfg.tau_db);
                crate::reference::bin_of(pose_deg, self.cfg.bin_deg, self.n_bins)
            }
        };
        self.add_levels(class, bin.min(self.n_bins - 1));
        Ok(())
    }

    /// Adds the expected level counts of `n` random training images of `class` at
    /// pose `pose_deg`, as if `n` images had been drawn and added by [`Trainer::add`]:
    /// `probs[p * nQ + q - 1]` is the probability that pixel `p` of the *aligned*
    /// image (row-major, aligned as [`align_sources`] maps it) takes level `q`; each
    /// pixel's row must sum to 1 (within 1e-6). Pixel `p`'s level counts grow by
    /// `n probs[p]` and the image count by `n`, so the MPM hedge weighs against `n`
    /// images exactly as for `n` Monte Carlo draws. Binned like [`Trainer::add`].
    pub fn add_expected(&mut self, class: usize, pose_deg: f64, probs: &[f64], n: u32) -> Result<(), TrainError> {
        let px = self.cfg.pixels();
        let nq = usize::from(self.cfg.n_levels);
        if probs.len() != px * nq {
            return Err(TrainError::ImageSize {
                expected: px * nq,
                found: probs.len(),
            });
        }
        if class >= self.cfg.class_names.len() {
            return Err(TrainError::NoSuchClass(class));
        }
        if n == 0 {
            return Err(TrainError::Config("expected levels of 0 images".to_string()));
        }
        for (p, row) in probs.chunks(nq).enumerate() {
            let sum: f64 = row.iter().sum();
            if row.iter().any(|&v| !(v.is_finite() && v >= 0.0)) || (sum - 1.0).abs() > 1e-6 {
                return Err(TrainError::Config(format!(
                    "level probabilities of pixel {p} are not a distribution (sum {sum})"
                )));
            }
        }
        let pose = Pose::from_degrees(pose_deg).ok_or(TrainError::BadPose(pose_deg))?;
        let bin = match self.front {
            FrontEnd::Fixed => pose.bin(self.cfg.bin_mdeg()) as usize,
            FrontEnd::Float => crate::reference::bin_of(pose_deg, self.cfg.bin_deg, self.n_bins),
        }
        .min(self.n_bins - 1);
        if self.expected.is_empty() {
            self.expected = vec![0.0; self.counts.len()];
        }
        let t = bin * self.cfg.class_names.len() + class;
        self.n_images[t] += n;
        let base = t * px * nq;
        let w = f64::from(n);
        for (e, &p) in self.expected[base..base + px * nq].iter_mut().zip(probs) {
            *e += w * p;
        }
        Ok(())
    }

    fn add_levels(&mut self, class: usize, bin: usize) {
        let nq = usize::from(self.cfg.n_levels);
        let t = bin * self.cfg.class_names.len() + class;
        self.n_images[t] += 1;
        let base = t * self.cfg.pixels() * nq;
        for (p, &l) in self.levels.iter().enumerate() {
            self.counts[base + p * nq + usize::from(l) - 1] += 1;
        }
    }

    /// Means and penalty tables of every (bin, class).
    pub fn finish(&self) -> Result<Templates, TrainError> {
        let nc = self.cfg.class_names.len();
        let nq = usize::from(self.cfg.n_levels);
        let px = self.cfg.pixels();
        for (t, &n) in self.n_images.iter().enumerate() {
            if n == 0 {
                return Err(TrainError::EmptyBin {
                    class: self.cfg.class_names[t % nc].clone(),
                    bin: t / nc,
                });
            }
        }
        let mut qmse = vec![0.0; self.n_bins * nc * px];
        let mut mpm = vec![0.0; self.n_bins * nc * px * nq];
        let mut c = vec![0.0; nq];
        for t in 0..self.n_bins * nc {
            let n = f64::from(self.n_images[t]);
            for p in 0..px {
                let r = (t * px + p) * nq..(t * px + p + 1) * nq;
                // Integer counts are exact in f64 (below 2^53), so packs trained by
                // `add` alone are bit for bit those of integer arithmetic.
                for (q, cq) in c.iter_mut().enumerate() {
                    let e = self.expected.get(r.start + q).copied().unwrap_or(0.0);
                    *cq = f64::from(self.counts[r.start + q]) + e;
                }
                let sum: f64 = c.iter().enumerate().map(|(q, &k)| (q as f64 + 1.0) * k).sum();
                qmse[t * px + p] = sum / n;
                mpm_penalties_f64(&c, n, self.cfg.hedge, &mut mpm[r]);
            }
        }
        Ok(Templates {
            cfg: self.cfg.clone(),
            n_bins: self.n_bins,
            n_images: self.n_images.clone(),
            qmse,
            mpm,
        })
    }
}

/// The source pixel of every pixel of an image aligned by pose `pose_deg` with
/// [`FrontEnd::Fixed`] (atr-core's nearest-neighbour [`atr_core::align::align`], the
/// map [`Trainer::add`] applies): `out[i]` is the row-major index of the pixel that
/// aligned pixel `i` reads, `None` where it reads outside the image (as 0). Found by
/// aligning images of the row and column numbers, so it is the core's map exactly.
pub fn align_sources(rows: usize, cols: usize, pose_deg: f64) -> Result<Vec<Option<usize>>, TrainError> {
    if rows == 0 || cols == 0 || rows >= 65_535 || cols >= 65_535 {
        return Err(TrainError::Config(format!("image size {rows} x {cols} is invalid")));
    }
    let pose = Pose::from_degrees(pose_deg).ok_or(TrainError::BadPose(pose_deg))?;
    let px = rows * cols;
    // 1-based row and column numbers; 0 is what the core reads outside the image.
    let ri: Vec<u16> = (0..px).map(|k| (k / cols + 1) as u16).collect();
    let ci: Vec<u16> = (0..px).map(|k| (k % cols + 1) as u16).collect();
    let (mut ra, mut ca) = (vec![0u16; px], vec![0u16; px]);
    atr_core::align::align(&ri, rows, cols, pose, &mut ra);
    atr_core::align::align(&ci, rows, cols, pose, &mut ca);
    Ok(ra
        .iter()
        .zip(&ca)
        .map(|(&r, &c)| (r > 0 && c > 0).then(|| (usize::from(r) - 1) * cols + usize::from(c) - 1))
        .collect())
}

/// The MPM penalties of one pixel from its level counts (Eqs 4.4-4.7, hedged
/// probabilities throughout): `P_q = (c_q + v) / (N + nQ v)`, `x_q = (1 - P_q)^2`,
/// `mu = sum P_q x_q`, `sigma^2 = sum P_q x_q^2 - mu^2`, penalty `(x_q - mu) / sigma`;
/// a pixel with `sigma = 0` gets penalty 0 at every level.
pub fn mpm_penalties(counts: &[u32], n: u32, hedge: f64, out: &mut [f64]) {
    let c: Vec<f64> = counts.iter().map(|&c| f64::from(c)).collect();
    mpm_penalties_f64(&c, f64::from(n), hedge, out);
}

/// [`mpm_penalties`] of real (expected) level counts `counts` of `n` images.
pub fn mpm_penalties_f64(counts: &[f64], n: f64, hedge: f64, out: &mut [f64]) {
    let nq = counts.len() as f64;
    let den = n + nq * hedge;
    let p: Vec<f64> = counts.iter().map(|&c| (c + hedge) / den).collect();
    let x: Vec<f64> = p.iter().map(|&pq| (1.0 - pq) * (1.0 - pq)).collect();
    let mu: f64 = p.iter().zip(&x).map(|(pq, xq)| pq * xq).sum();
    let var: f64 = p.iter().zip(&x).map(|(pq, xq)| pq * xq * xq).sum::<f64>() - mu * mu;
    // Relative guard: equal x_q give var = 0 up to rounding.
    let sigma = if var > 1e-24 { var.sqrt() } else { 0.0 };
    for (o, xq) in out.iter_mut().zip(&x) {
        *o = if sigma > 0.0 { (xq - mu) / sigma } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penalties_are_standardised_under_the_hedged_distribution() {
        let mut out = [0.0; 4];
        mpm_penalties(&[3, 1, 1, 0], 5, 0.01, &mut out);
        let den = 5.0 + 4.0 * 0.01;
        let p = [3.01 / den, 1.01 / den, 1.01 / den, 0.01 / den];
        let mean: f64 = p.iter().zip(&out).map(|(a, b)| a * b).sum();
        let var: f64 = p.iter().zip(&out).map(|(a, b)| a * b * b).sum();
        assert!(mean.abs() < 1e-12 && (var - 1.0).abs() < 1e-12, "{mean} {var}");
        // The most frequent level is the cheapest.
        assert!(out[0] < out[1] && out[1] < out[3]);
    }

    #[test]
    fn sigma_zero_pixel_gets_zero_penalty() {
        // nQ = 2 with equal counts: x_1 = x_2, so sigma = 0.
        let mut out = [9.0; 2];
        mpm_penalties(&[2, 2], 4, 0.01, &mut out);
        assert_eq!(out, [0.0, 0.0]);
    }

    fn cfg(rows: usize, cols: usize) -> TrainConfig {
        TrainConfig {
            rows,
            cols,
            n_levels: 4,
            tau_db: 20.0,
            bin_deg: 10.0,
            hedge: 0.01,
            class_names: vec!["a".into(), "b".into()],
        }
    }

    fn test_image(px: usize, k: u64) -> Vec<u16> {
        (0..px as u64)
            .map(|i| ((i.wrapping_mul(2_654_435_761).wrapping_add(k * 977)) % 65_536) as u16)
            .collect()
    }

    #[test]
    fn align_sources_is_the_cores_map() {
        let (rows, cols) = (7, 9);
        let img = test_image(rows * cols, 1);
        for deg in [0.0, 33.0, 90.0, 181.5, 359.0] {
            let mut want = vec![0u16; rows * cols];
            atr_core::align::align(&img, rows, cols, Pose::from_degrees(deg).unwrap(), &mut want);
            let map = align_sources(rows, cols, deg).unwrap();
            let got: Vec<u16> = map.iter().map(|s| s.map_or(0, |k| img[k])).collect();
            assert_eq!(got, want, "{deg}");
            // Off-centre rotations read some pixels outside.
            if deg == 33.0 {
                assert!(map.iter().any(Option::is_none));
            }
        }
        assert!(align_sources(0, 3, 0.0).is_err());
        assert!(align_sources(3, 3, f64::NAN).is_err());
    }

    #[test]
    fn one_hot_expected_levels_train_like_the_images() {
        let (rows, cols) = (6, 5);
        let px = rows * cols;
        let mut by_images = Trainer::new(cfg(rows, cols), FrontEnd::Fixed).unwrap();
        let mut by_expected = Trainer::new(cfg(rows, cols), FrontEnd::Fixed).unwrap();
        let floor = crate::units::floor_ratio_q32(20.0);
        for (k, (class, deg)) in [(0, 3.0), (1, 47.0), (0, 181.0), (1, 359.0), (0, 95.0)]
            .into_iter()
            .enumerate()
        {
            let img = test_image(px, k as u64);
            by_images.add(class, deg, &img).unwrap();
            by_images.add(class, deg, &img).unwrap();
            let mut aligned = vec![0u16; px];
            let mut levels = vec![0u8; px];
            atr_core::align::align(&img, rows, cols, Pose::from_degrees(deg).unwrap(), &mut aligned);
            atr_core::quantize::quantize(&aligned, 4, floor, &mut levels);
            let mut probs = vec![0.0; px * 4];
            for (p, &l) in levels.iter().enumerate() {
                probs[p * 4 + usize::from(l) - 1] = 1.0;
            }
            by_expected.add_expected(class, deg, &probs, 2).unwrap();
        }
        // Every bin needs an image: fill the rest alike in both.
        for bin in 0..36u32 {
            for class in 0..2 {
                let deg = f64::from(bin) * 10.0 + 5.0;
                let img = test_image(px, 100 + u64::from(bin));
                by_images.add(class, deg, &img).unwrap();
                by_expected.add(class, deg, &img).unwrap();
            }
        }
        assert_eq!(by_images.finish().unwrap(), by_expected.finish().unwrap());
    }

    #[test]
    fn expected_levels_are_checked() {
        let mut t = Trainer::new(cfg(2, 2), FrontEnd::Fixed).unwrap();
        let good = [0.25; 16];
        assert!(t.add_expected(0, 0.0, &good, 1).is_ok());
        assert!(matches!(
            t.add_expected(0, 0.0, &good[..12], 1),
            Err(TrainError::ImageSize { .. })
        ));
        assert!(matches!(
            t.add_expected(2, 0.0, &good, 1),
            Err(TrainError::NoSuchClass(2))
        ));
        assert!(t.add_expected(0, 0.0, &good, 0).is_err());
        let mut bad = good;
        bad[5] = 0.5;
        assert!(t.add_expected(0, 0.0, &bad, 1).is_err());
        bad[5] = f64::NAN;
        assert!(t.add_expected(0, 0.0, &bad, 1).is_err());
    }

    #[test]
    fn empty_bin_is_an_error() {
        let cfg = TrainConfig {
            rows: 3,
            cols: 3,
            n_levels: 4,
            tau_db: 20.0,
            bin_deg: 180.0,
            hedge: 0.01,
            class_names: vec!["a".into()],
        };
        let mut t = Trainer::new(cfg, FrontEnd::Fixed).unwrap();
        t.add(0, 10.0, &[1; 9]).unwrap();
        assert!(matches!(t.finish(), Err(TrainError::EmptyBin { bin: 1, .. })));
        assert!(matches!(t.add(0, 10.0, &[1; 8]), Err(TrainError::ImageSize { .. })));
        assert!(matches!(t.add(2, 10.0, &[1; 9]), Err(TrainError::NoSuchClass(2))));
    }
}
