//! Rejection thresholds (host side): per class, or per class and pose bin, the
//! score below which a decision is accepted, calibrated on held-apart looks.
//!
//! The held-apart looks are images of the library's own classes that did not
//! train the templates (for example azimuths half a training step off the
//! training grid, with speckle seeds of their own); they are never test looks.
//! Each is classified by atr-core at its true pose and its *own class's* score is
//! kept. At an acceptance target `a` (default [`DEFAULT_ACCEPT`]) the threshold is
//! the nearest-rank `a`-quantile of those scores, so at least a share `a` of the
//! class's held-apart looks are accepted: a decision declaring class `c` in bin `b`
//! is accepted when its score is at most `threshold(b, c)`, else it is "unknown".
//!
//! [`Granularity::Bin`] allows for scores that differ from bin to bin (a nose-on
//! view lights fewer pixels than a broadside one): the class's scores are
//! centred on the median of their own bin, the quantile is taken over the pooled
//! offsets, and each bin's threshold is its median plus that quantile. A bin holds
//! few looks (5 at a 2-degree step and 10-degree bins), too few for a quantile of
//! its own, but enough for a median.

use crate::units::PoseDegrees;
use atr_core::{Algorithm, AutoOptions, Options, PackView, Pose, Scratch, classify, classify_auto};

/// The default acceptance target of calibration.
pub const DEFAULT_ACCEPT: f64 = 0.95;

/// Whether thresholds are per class or per class and bin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Granularity {
    /// One threshold per class, every bin alike.
    Class,
    /// Per class and bin: the bin's median score plus the class's pooled quantile.
    #[default]
    Bin,
}

impl Granularity {
    /// `class` or `bin`.
    pub fn name(self) -> &'static str {
        match self {
            Granularity::Class => "class",
            Granularity::Bin => "bin",
        }
    }
}

/// The pose the held-apart looks are classified at: what the sensor will hand the
/// core (thresholds calibrated at the true pose accept fewer images classified at
/// the core's own estimate, whose scores are higher).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CalibrationPose {
    /// The look's true pose.
    #[default]
    True,
    /// atr-core's estimate from the image ([`classify_auto`], default refinement).
    Core,
}

impl CalibrationPose {
    /// `true` or `core`.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationPose::True => "true",
            CalibrationPose::Core => "core",
        }
    }
}

/// One algorithm's thresholds, `[bin][class]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Thresholds {
    /// The algorithm whose scores they bound.
    pub algorithm: Algorithm,
    /// Pose bins.
    pub n_bins: usize,
    /// Classes.
    pub n_classes: usize,
    /// `n_bins x n_classes` thresholds in the algorithm's integer score units.
    pub values: Vec<i64>,
}

impl Thresholds {
    /// The threshold of `(bin, class)`, if both exist.
    pub fn get(&self, bin: usize, class: usize) -> Option<i64> {
        if class >= self.n_classes {
            return None;
        }
        self.values
            .get(bin.checked_mul(self.n_classes)?.checked_add(class)?)
            .copied()
    }

    /// Whether a decision declaring `class` in `bin` with `score` is accepted at the
    /// thresholds scaled by `k` ([`scaled`]); a missing entry rejects.
    pub fn accepts(&self, bin: usize, class: usize, score: i64, k: f64) -> bool {
        self.get(bin, class).is_some_and(|t| (score as f64) <= scaled(t, k))
    }
}

/// A threshold `t` scaled by `k`: `t + (k - 1) |t|`, which is `k t` for a positive
/// threshold and moves a negative one (MPM scores can be below 0) the same way:
/// `k > 1` loosens, `k < 1` tightens, `k = 1` is `t`.
///
/// ```
/// use atr_model::calibrate::scaled;
/// assert_eq!((scaled(100, 1.5), scaled(-100, 1.5), scaled(7, 1.0)), (150.0, -50.0, 7.0));
/// ```
pub fn scaled(t: i64, k: f64) -> f64 {
    let t = t as f64;
    t + (k - 1.0) * t.abs()
}

/// The thresholds of every algorithm of a pack and how they were made.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The acceptance target.
    pub accept: f64,
    /// Per class or per class and bin.
    pub granularity: Granularity,
    /// The pose the looks were classified at.
    pub pose: CalibrationPose,
    /// Held-apart looks per class.
    pub looks_per_class: Vec<usize>,
    /// One table per algorithm the pack holds (QMSE first).
    pub tables: Vec<Thresholds>,
}

impl Calibration {
    /// The pack writer's form (pack format v2): per algorithm `[bin][class]`, the
    /// values kept below the writer's "never reject" sentinels (`i64::MAX`,
    /// `i32::MAX`; MPM thresholds saturate into `i32`).
    pub fn pack_thresholds(&self) -> crate::pack_write::Thresholds {
        let vals = |a| self.table(a).map(|t| t.values.clone()).unwrap_or_default();
        crate::pack_write::Thresholds {
            accept_e6: (self.accept * 1e6).round().clamp(0.0, 1e6) as u32,
            qmse: vals(Algorithm::Qmse).into_iter().map(|v| v.min(i64::MAX - 1)).collect(),
            mpm: vals(Algorithm::Mpm)
                .into_iter()
                .map(|v| v.clamp(i64::from(i32::MIN), i64::from(i32::MAX) - 1) as i32)
                .collect(),
        }
    }

    /// The table of `algorithm`, if calibrated.
    pub fn table(&self, algorithm: Algorithm) -> Option<&Thresholds> {
        self.tables.iter().find(|t| t.algorithm == algorithm)
    }
}

/// One held-apart look: its class, true pose (degrees) and pixels.
#[derive(Clone, Copy, Debug)]
pub struct HeldApart<'a> {
    /// Class index in the pack.
    pub class: usize,
    /// True azimuth, degrees.
    pub pose_deg: f64,
    /// `u16` pixels, row-major, the pack's geometry.
    pub pixels: &'a [u16],
}

/// Why calibration failed.
#[derive(Clone, Debug, PartialEq)]
pub enum CalibrateError {
    /// The acceptance target is outside (0, 1].
    Accept(f64),
    /// A class has no held-apart look.
    NoLooks {
        /// Class index.
        class: usize,
    },
    /// A look's class is not in the pack.
    NoSuchClass(usize),
    /// A look's pose is not finite.
    BadPose(f64),
    /// The core refused a look.
    Classify(atr_core::ClassifyError),
    /// The pack's images are larger than calibration's scratch.
    TooLarge(usize),
}

impl std::fmt::Display for CalibrateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CalibrateError::Accept(a) => write!(f, "acceptance target {a} is outside (0, 1]"),
            CalibrateError::NoLooks { class } => write!(f, "class {class} has no held-apart look to calibrate on"),
            CalibrateError::NoSuchClass(c) => write!(f, "held-apart look of class {c}, which the pack does not hold"),
            CalibrateError::BadPose(p) => write!(f, "held-apart look with pose {p}, not finite"),
            CalibrateError::Classify(e) => write!(f, "classifying a held-apart look: {e}"),
            CalibrateError::TooLarge(px) => {
                write!(f, "pack images of {px} pixels exceed calibration's {CAL_PIXELS}")
            }
        }
    }
}

impl std::error::Error for CalibrateError {}

/// Pixels of calibration's scratch (51 x 51, the default image).
pub const CAL_PIXELS: usize = 51 * 51;

/// The nearest-rank `q`-quantile of `sorted` (ascending, non-empty): the
/// `ceil(q n)`-th smallest value, so a share of at least `q` is at or below it.
///
/// ```
/// use atr_model::calibrate::nearest_rank;
/// let v: Vec<i64> = (1..=20).collect();
/// assert_eq!((nearest_rank(&v, 0.95), nearest_rank(&v, 0.5), nearest_rank(&v, 1.0)), (19, 10, 20));
/// ```
pub fn nearest_rank(sorted: &[i64], q: f64) -> i64 {
    let n = sorted.len();
    let k = ((q * n as f64).ceil() as usize).clamp(1, n.max(1));
    sorted.get(k - 1).copied().unwrap_or(0)
}

/// The lower median of `sorted` (ascending, non-empty).
fn median(sorted: &[i64]) -> i64 {
    sorted.get(sorted.len().saturating_sub(1) / 2).copied().unwrap_or(0)
}

/// Calibrates thresholds for every algorithm of `pack` on `looks` (every class
/// needs at least one) at acceptance target `accept`, shift radius `max_shift`,
/// each look classified at `pose`.
/// Deterministic: the result depends on the looks and their order only through
/// their scores.
pub fn calibrate(
    pack: &PackView<'_>,
    looks: &[HeldApart<'_>],
    accept: f64,
    granularity: Granularity,
    pose: CalibrationPose,
    max_shift: u8,
) -> Result<Calibration, CalibrateError> {
    if !(accept > 0.0 && accept <= 1.0) {
        return Err(CalibrateError::Accept(accept));
    }
    if pack.pixels() > CAL_PIXELS {
        return Err(CalibrateError::TooLarge(pack.pixels()));
    }
    let (nc, nb) = (pack.n_classes(), pack.n_bins());
    let mut looks_per_class = vec![0usize; nc];
    for l in looks {
        *looks_per_class
            .get_mut(l.class)
            .ok_or(CalibrateError::NoSuchClass(l.class))? += 1;
    }
    if let Some(class) = looks_per_class.iter().position(|&n| n == 0) {
        return Err(CalibrateError::NoLooks { class });
    }
    let mut algos = Vec::new();
    if pack.has_qmse() {
        algos.push(Algorithm::Qmse);
    }
    if pack.has_mpm() {
        algos.push(Algorithm::Mpm);
    }
    let mut scratch = Box::new(Scratch::<CAL_PIXELS>::new());
    let mut tables = Vec::new();
    for algorithm in algos {
        let opts = Options { algorithm, max_shift };
        // [class][bin] -> own-class scores.
        let mut scores: Vec<Vec<Vec<i64>>> = vec![vec![Vec::new(); nb]; nc];
        for l in looks {
            let at = Pose::from_degrees(l.pose_deg).ok_or(CalibrateError::BadPose(l.pose_deg))?;
            let d = match pose {
                CalibrationPose::True => classify(pack, l.pixels, at, &opts, &mut scratch),
                CalibrationPose::Core => {
                    classify_auto(pack, l.pixels, &opts, &AutoOptions::DEFAULT, &mut scratch).map(|a| a.decision)
                }
            }
            .map_err(CalibrateError::Classify)?;
            let s = d.scores().get(l.class).map_or(i64::MAX, |s| s.score);
            scores[l.class][usize::from(d.bin).min(nb - 1)].push(s);
        }
        let mut values = vec![0i64; nb * nc];
        for (c, per_bin) in scores.iter_mut().enumerate() {
            per_bin.iter_mut().for_each(|v| v.sort_unstable());
            let medians: Vec<Option<i64>> = per_bin.iter().map(|v| (!v.is_empty()).then(|| median(v))).collect();
            let mut pooled: Vec<i64> = match granularity {
                Granularity::Class => per_bin.iter().flatten().copied().collect(),
                Granularity::Bin => per_bin
                    .iter()
                    .zip(&medians)
                    .flat_map(|(v, m)| v.iter().map(move |s| s.saturating_sub(m.unwrap_or(0))))
                    .collect(),
            };
            pooled.sort_unstable();
            let q = nearest_rank(&pooled, accept);
            // A bin with no look of this class takes the class's largest median.
            let fallback = medians.iter().flatten().copied().max().unwrap_or(0);
            for b in 0..nb {
                values[b * nc + c] = match granularity {
                    Granularity::Class => q,
                    Granularity::Bin => medians[b].unwrap_or(fallback).saturating_add(q),
                };
            }
        }
        tables.push(Thresholds {
            algorithm,
            n_bins: nb,
            n_classes: nc,
            values,
        });
    }
    Ok(Calibration {
        accept,
        granularity,
        pose,
        looks_per_class,
        tables,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_rank_and_scaling_is_monotone() {
        assert_eq!(nearest_rank(&[5], 0.95), 5);
        assert_eq!(nearest_rank(&[1, 2, 3, 4], 0.75), 3);
        assert_eq!(nearest_rank(&[1, 2, 3, 4], 0.76), 4);
        for t in [-300i64, 0, 300] {
            assert!(scaled(t, 0.5) <= scaled(t, 1.0) && scaled(t, 1.0) <= scaled(t, 2.0));
        }
        let th = Thresholds {
            algorithm: Algorithm::Qmse,
            n_bins: 2,
            n_classes: 2,
            values: vec![10, 20, 30, 40],
        };
        assert_eq!((th.get(1, 0), th.get(0, 2), th.get(2, 0)), (Some(30), None, None));
        assert!(th.accepts(0, 1, 20, 1.0) && !th.accepts(0, 1, 21, 1.0) && th.accepts(0, 1, 21, 1.1));
        assert!(!th.accepts(5, 0, 0, 1.0));
    }
}
