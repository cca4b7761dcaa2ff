//! Pose from the image itself: the orientation of the second moments of the
//! above-floor pixels gives the target's long axis modulo 180 degrees, and
//! classifying at both ends of the axis resolves the ambiguity.
//!
//! Geometry (`DESIGN.md` sections 2 and 6): a ground point `(x, y)` of a target
//! seen from azimuth `phi` lies at `di = -(x cos phi + y sin phi) cos th` rows and
//! `dj = -x sin phi + y cos phi` columns from the centre (plus layover), so the
//! vehicle's long axis (`x`) runs along `(di, dj) ~ -(cos phi, sin phi)`: its angle
//! from the row axis towards the column axis is `phi` modulo 180 degrees, which is
//! the pose [`crate::align`] expects. What the image shows of a vehicle is not its
//! footprint, though: seen from a low elevation its far side is shadowed, so the
//! lit surfaces span less range than cross-range, which pulls the raw moment axis
//! towards the cross-range direction (by up to 15 degrees at 15 degrees
//! elevation). The estimate undoes that by an anisotropic scale: the column
//! offsets are multiplied by `k` before the moments are taken ([`COL_SCALE_E3`],
//! `k = 0.68`, measured on simulated SAL images of the five built-in vehicles at
//! elevation 15 degrees, SA 1 to 80: median axis error 1.7 to 2.4 degrees, where
//! `k = 1` gives 10 to 12).
//!
//! Integer arithmetic throughout: a pixel is "above the floor" when it reaches the
//! first quantization threshold of the pack (`I >= t_1`, [`crate::quantize`]); the
//! moments of those pixels' positions are exact integers (`i64` sums, `i128`
//! products), and `atan2` is a 27-step CORDIC in microdegrees, so every target
//! computes the same axis. Cost: one pass over the image (a compare and, for the
//! pixels above the floor, five additions), then a fixed 27-step loop.
//! [`classify_auto`] then classifies a few poses around both ends of the axis
//! ([`AutoOptions`]) and keeps the lowest score.

use crate::classify::{ClassifyError, Decision, Options, Scratch, classify};
use crate::pack::PackView;
use crate::pose::Pose;
use crate::quantize::thresholds;

/// The default column scale `k` of [`estimate_axis`], in thousandths (see the module
/// docs: 0.68 fits the built-in vehicles' SAL images at elevation 15 degrees; 1000
/// is the plain second-moment axis).
pub const COL_SCALE_E3: u16 = 680;

/// `round(atan(2^-k) * 10^6)` microdegrees, k = 0..27 (checked against `f64` in the tests).
const ATAN_UDEG: [i64; 27] = [
    45000000, 26565051, 14036243, 7125016, 3576334, 1789911, 895174, 447614, 223811, 111906, 55953, 27976, 13988, 6994,
    3497, 1749, 874, 437, 219, 109, 55, 27, 14, 7, 3, 2, 1,
];

/// Microdegrees in a half turn.
const HALF_TURN_UDEG: i64 = 180_000_000;

/// `atan2(y, x)` in microdegrees, in `(-180e6, 180e6]`; `(0, 0)` gives 0.
///
/// Inputs of any size: they are first shifted together until the larger has 40
/// bits. Error below 30 microdegrees.
///
/// ```
/// use atr_core::pose_estimate::atan2_udeg;
/// assert!((atan2_udeg(1, 1) - 45_000_000).abs() < 30);
/// assert!((atan2_udeg(-1_000_000, 1_732_051) + 30_000_000).abs() < 50);
/// assert!(atan2_udeg(0, -5).abs() > 179_999_970); // 180 degrees, either sign
/// ```
pub fn atan2_udeg(y: i128, x: i128) -> i64 {
    // Scale so the larger magnitude has exactly 40 bits (the same shift for both
    // keeps the angle).
    let mag = y.unsigned_abs().max(x.unsigned_abs());
    let bits = 128u32.saturating_sub(mag.leading_zeros());
    // Small inputs are scaled up as well, so every CORDIC step has bits to work on.
    let (y, x) = if bits > 40 {
        let sh = bits.wrapping_sub(40);
        (y.checked_shr(sh).unwrap_or(0), x.checked_shr(sh).unwrap_or(0))
    } else {
        let sh = 40u32.wrapping_sub(bits);
        (y.checked_shl(sh).unwrap_or(0), x.checked_shl(sh).unwrap_or(0))
    };
    let (mut y, mut x) = (y as i64, x as i64);
    if x == 0 && y == 0 {
        return 0;
    }
    // Rotate into the right half-plane by +-90 degrees (exact), where CORDIC
    // converges (it covers +-99.9 degrees).
    let mut z: i64 = 0;
    if x < 0 {
        let (nx, ny) = if y >= 0 {
            z = 90_000_000;
            (y, x.wrapping_neg())
        } else {
            z = -90_000_000;
            (y.wrapping_neg(), x)
        };
        x = nx;
        y = ny;
    }
    // |x|, |y| < 2^40 and the CORDIC gain is 1.65: everything stays below 2^42.
    for (k, &a) in ATAN_UDEG.iter().enumerate() {
        let (dx, dy) = (y >> k, x >> k);
        if y > 0 {
            x = x.wrapping_add(dx);
            y = y.wrapping_sub(dy);
            z = z.wrapping_add(a);
        } else {
            x = x.wrapping_sub(dx);
            y = y.wrapping_add(dy);
            z = z.wrapping_sub(a);
        }
    }
    if z <= -HALF_TURN_UDEG {
        z = z.wrapping_add(2 * HALF_TURN_UDEG);
    } else if z > HALF_TURN_UDEG {
        z = z.wrapping_sub(2 * HALF_TURN_UDEG);
    }
    z
}

/// The target's long axis as the image's second moments see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Axis {
    /// The axis angle in millidegrees, `0..180_000`: the pose modulo 180 degrees
    /// (the other candidate is this plus 180 degrees).
    pub mdeg: u32,
    /// Pixels above the floor.
    pub pixels: u32,
    /// Elongation `(l1 - l2) / (l1 + l2)` of the moment ellipse's eigenvalues, in
    /// units of 1/1000 (0: round, no axis; 1000: a line).
    pub elongation_e3: u16,
}

impl Axis {
    /// The two poses the axis allows: the axis angle and its opposite.
    pub fn candidates(self) -> [Pose; 2] {
        let a = i64::from(self.mdeg);
        [
            Pose::from_millidegrees(a),
            Pose::from_millidegrees(a.wrapping_add(180_000)),
        ]
    }
}

/// The long axis of the pixels of `image` (`rows x cols`, row-major) at or above
/// the quantization floor of a pack with `n_levels` levels and floor ratio
/// `floor_q32` (header fields; the floor is `max / 10^(tau/20)`), with the column
/// offsets scaled by `col_scale_e3 / 1000` ([`COL_SCALE_E3`] for vehicles in SAL
/// images, 1000 for the plain moments).
///
/// `None` when fewer than 2 pixels are above the floor (an all-zero image) or the
/// moments are isotropic (no axis). Pixels past `rows x cols` are ignored; a short
/// image is read as far as it goes. No input can make this panic.
///
/// ```
/// use atr_core::pose_estimate::estimate_axis;
/// // A bar along the columns: axis 90 degrees.
/// let mut img = [0u16; 9 * 9];
/// img[4 * 9 + 1..4 * 9 + 8].fill(1000);
/// let axis = estimate_axis(&img, 9, 9, 4, 429_496_729, 1000).unwrap();
/// assert_eq!((axis.mdeg, axis.pixels), (90_000, 7));
/// ```
pub fn estimate_axis(
    image: &[u16],
    rows: usize,
    cols: usize,
    n_levels: u8,
    floor_q32: u64,
    col_scale_e3: u16,
) -> Option<Axis> {
    let pixels = rows.saturating_mul(cols).min(image.len());
    let image = image.get(..pixels).unwrap_or(&[]);
    let max = image.iter().copied().max().unwrap_or(0);
    if max == 0 || cols == 0 {
        return None;
    }
    let t1 = thresholds(max, n_levels, floor_q32).thresholds[0];
    let t1 = u16::try_from(t1).unwrap_or(u16::MAX);
    let ic = (rows.saturating_sub(1) / 2) as i64;
    let jc = (cols.saturating_sub(1) / 2) as i64;
    // Sums of di, dj and their products over the above-floor pixels: with
    // |d| < 2^16 and at most 2^32 pixels they stay below 2^64 (saturating past that).
    let (mut n, mut si, mut sj, mut sii, mut sjj, mut sij) = (0i64, 0i64, 0i64, 0i64, 0i64, 0i64);
    for (i, row) in image.chunks(cols).enumerate() {
        let di = (i as i64).wrapping_sub(ic);
        for (j, &v) in row.iter().enumerate() {
            if v >= t1 {
                let dj = (j as i64).wrapping_sub(jc);
                n = n.saturating_add(1);
                si = si.saturating_add(di);
                sj = sj.saturating_add(dj);
                sii = sii.saturating_add(di.wrapping_mul(di));
                sjj = sjj.saturating_add(dj.wrapping_mul(dj));
                sij = sij.saturating_add(di.wrapping_mul(dj));
            }
        }
    }
    if n < 2 {
        return None;
    }
    // n^2 times the central moments, exactly (i128).
    let (n, si, sj) = (i128::from(n), i128::from(si), i128::from(sj));
    let a = n.saturating_mul(i128::from(sii)).saturating_sub(si.saturating_mul(si));
    let b = n.saturating_mul(i128::from(sjj)).saturating_sub(sj.saturating_mul(sj));
    let c = n.saturating_mul(i128::from(sij)).saturating_sub(si.saturating_mul(sj));
    // Scale the column offsets by k = col_scale_e3 / 1000: a stays, b takes k^2
    // and c takes k (everything times 1000^2 to stay integer).
    let k = i128::from(col_scale_e3);
    let a = a.saturating_mul(1_000_000);
    let b = b.saturating_mul(k.saturating_mul(k));
    let c = c.saturating_mul(k.saturating_mul(1_000));
    let (y, x) = (c.saturating_mul(2), a.saturating_sub(b));
    if x == 0 && y == 0 {
        return None;
    }
    // Major axis: half the angle of (2c, a - b), in (-90, 90] degrees.
    let two_theta = atan2_udeg(y, x);
    // Round half up to millidegrees of theta = two_theta / 2.
    let theta_mdeg = two_theta.wrapping_add(1_000).div_euclid(2_000);
    let mdeg = theta_mdeg.rem_euclid(180_000) as u32;
    // Elongation sqrt(x^2 + y^2) / (a + b): through the CORDIC-free identity
    // e^2 = (x^2 + y^2) / (a + b)^2, computed on values scaled below 2^60.
    let trace = a.saturating_add(b);
    let elongation_e3 = elongation(x, y, trace);
    Some(Axis {
        mdeg,
        pixels: u32::try_from(n).unwrap_or(u32::MAX),
        elongation_e3,
    })
}

/// `round(1000 sqrt(x^2 + y^2) / t)` clamped to 0..=1000 (0 for `t <= 0`).
fn elongation(x: i128, y: i128, t: i128) -> u16 {
    if t <= 0 {
        return 0;
    }
    // Shift all three together so that t < 2^30; then x^2 + y^2 < 2^62 when the
    // ratio is at most 1 (it is, for moments; larger ratios clamp).
    let bits = 128u32.saturating_sub(t.unsigned_abs().leading_zeros());
    let sh = bits.saturating_sub(30);
    let (x, y, t) = (
        x.checked_shr(sh).unwrap_or(0).clamp(-(1 << 31), 1 << 31),
        y.checked_shr(sh).unwrap_or(0).clamp(-(1 << 31), 1 << 31),
        t.checked_shr(sh).unwrap_or(0),
    );
    if t <= 0 {
        return 0;
    }
    let r2 = x.saturating_mul(x).saturating_add(y.saturating_mul(y));
    // Largest e in 0..=1000 with (e t)^2 <= 10^6 r2: bisection, 10 steps.
    let target = r2.saturating_mul(1_000_000);
    let (mut lo, mut hi) = (0i128, 1001i128);
    while hi.saturating_sub(lo) > 1 {
        let mid = lo.saturating_add(hi) / 2;
        let m = mid.saturating_mul(t);
        if m.saturating_mul(m) <= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo as u16
}

/// How [`classify_auto`] searches around the axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AutoOptions {
    /// Refinement step, millidegrees.
    pub step_mdeg: u32,
    /// Steps on each side of each end of the axis (at most [`MAX_REFINE_STEPS`]):
    /// each end is classified at `1 + 2 steps` poses.
    pub steps: u8,
}

/// The largest [`AutoOptions::steps`] (more are clamped).
pub const MAX_REFINE_STEPS: u8 = 8;

impl AutoOptions {
    /// Steps of 5 degrees, 2 on each side (10 classifications): on the built-ins'
    /// SAL images at SA 20 this recovers the accuracy of the true pose with QMSE,
    /// where the axis alone (`steps: 0`) loses 7 points.
    pub const DEFAULT: AutoOptions = AutoOptions {
        step_mdeg: 5_000,
        steps: 2,
    };

    /// Poses classified per image.
    pub const fn classifications(&self) -> u32 {
        let s = if self.steps > MAX_REFINE_STEPS {
            MAX_REFINE_STEPS
        } else {
            self.steps
        } as u32;
        s.wrapping_mul(2).wrapping_add(1).wrapping_mul(2)
    }
}

impl Default for AutoOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A classification at a pose estimated from the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AutoDecision {
    /// The decision at the chosen pose.
    pub decision: Decision,
    /// The chosen pose: the candidate whose best class scored lowest.
    pub pose: Pose,
    /// The axis the candidates came from (`None`: no axis, the candidates were
    /// around 0 and 180 degrees).
    pub axis: Option<Axis>,
}

/// The lowest score of a decision (the declared class's).
fn best_score(d: &Decision) -> i64 {
    d.scores().iter().map(|s| s.score).min().unwrap_or(i64::MAX)
}

/// Classifies `image` at a pose estimated from the image itself. The long axis of
/// [`estimate_axis`] (with [`COL_SCALE_E3`]) gives two ends 180 degrees apart;
/// around each end the poses `end + k step` for `k = 0, -1, +1, .., -steps,
/// +steps` are classified with [`classify`], and the pose whose declared class
/// scores lowest is kept (ties: the axis angle's end, then the earlier `k`). With
/// no axis the ends are 0 and 180 degrees. Cost: one pass over the image plus
/// [`AutoOptions::classifications`] classifications.
///
/// The errors are [`classify`]'s (checked by the first classification, before any
/// other work).
pub fn classify_auto<const N: usize>(
    pack: &PackView<'_>,
    image: &[u16],
    opts: &Options,
    auto: &AutoOptions,
    scratch: &mut Scratch<N>,
) -> Result<AutoDecision, ClassifyError> {
    let h = pack.header();
    let axis = if image.len() == pack.pixels() {
        estimate_axis(image, pack.rows(), pack.cols(), h.n_levels, h.floor_q32, COL_SCALE_E3)
    } else {
        None
    };
    let ends = axis.map_or(
        [Pose::from_millidegrees(0), Pose::from_millidegrees(180_000)],
        Axis::candidates,
    );
    let steps = auto.steps.min(MAX_REFINE_STEPS);
    let step = i64::from(auto.step_mdeg);
    // The axis angle itself first: it holds the best until a strictly lower score.
    // One decision lives in this frame besides the candidate's (each is ~530
    // bytes of stack on a 32-bit target: the stack budget of the Cortex-M4F).
    let mut decision = classify(pack, image, ends[0], opts, scratch)?;
    let (mut best_s, mut pose) = (best_score(&decision), ends[0]);
    for (e, end) in ends.into_iter().enumerate() {
        let base = i64::from(end.millidegrees());
        for m in 0..=u32::from(steps).wrapping_mul(2) {
            if e == 0 && m == 0 {
                continue;
            }
            // m = 0, 1, 2, 3, 4 .. -> k = 0, -1, +1, -2, +2 ..
            let k = i64::from(m.div_ceil(2));
            let k = if m % 2 == 1 { k.wrapping_neg() } else { k };
            let p = Pose::from_millidegrees(base.wrapping_add(k.wrapping_mul(step)));
            let d = classify(pack, image, p, opts, scratch)?;
            let s = best_score(&d);
            if s < best_s {
                decision = d;
                (best_s, pose) = (s, p);
            }
        }
    }
    Ok(AutoDecision { decision, pose, axis })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const FLOOR_20DB: u64 = 429_496_729;

    #[test]
    fn atan_table_matches_f64() {
        for (k, &v) in ATAN_UDEG.iter().enumerate() {
            let exact = (2f64.powi(-(k as i32))).atan().to_degrees() * 1e6;
            assert!((v as f64 - exact).abs() <= 0.5, "entry {k}: {v} vs {exact}");
        }
    }

    #[test]
    fn atan2_within_30_udeg_everywhere() {
        let mut worst = 0f64;
        for k in 0..3600 {
            let a = (k as f64 * 0.1 + 0.037).to_radians();
            for r in [1e3f64, 1e6, 3e9, 1e15, 1e25] {
                let (y, x) = ((r * a.sin()).round() as i128, (r * a.cos()).round() as i128);
                let want = (y as f64).atan2(x as f64).to_degrees() * 1e6;
                let got = atan2_udeg(y, x) as f64;
                let mut d = (got - want).abs();
                if d > 180e6 {
                    d = 360e6 - d;
                }
                worst = worst.max(d);
            }
        }
        assert!(worst < 30.0, "worst {worst} udeg");
        assert_eq!(atan2_udeg(0, 0), 0);
        for (y, x, want) in [
            (0, 7, 0),
            (7, 0, 90_000_000),
            (-7, 0, -90_000_000),
            (i128::MAX, i128::MIN, 135_000_000),
        ] {
            assert!((atan2_udeg(y, x) - want).abs() < 30, "({y}, {x})");
        }
    }

    /// A filled rectangle of `len x wid` pixels (centre at the image centre) whose
    /// long side makes `deg` with the row axis towards the column axis.
    fn rectangle(n: usize, deg: f64, len: f64, wid: f64) -> Vec<u16> {
        let (s, c) = deg.to_radians().sin_cos();
        let h = (n as f64 - 1.0) / 2.0;
        let mut img = vec![0u16; n * n];
        for i in 0..n {
            for j in 0..n {
                let (di, dj) = (i as f64 - h, j as f64 - h);
                let (u, v) = (di * c + dj * s, -di * s + dj * c);
                if u.abs() <= len / 2.0 && v.abs() <= wid / 2.0 {
                    img[i * n + j] = 40_000;
                }
            }
        }
        img
    }

    fn axis_error(got: u32, want_deg: f64) -> f64 {
        let d = (f64::from(got) / 1000.0 - want_deg).rem_euclid(180.0);
        d.min(180.0 - d)
    }

    /// Rasterised rectangles: the bound is the raster's (a 3:1 bar's pixel set
    /// hardly changes over a degree near the axes), the mean is well below it.
    #[test]
    fn rectangles_recover_their_angle() {
        let (mut worst, mut sum) = (0f64, 0f64);
        for k in 0..360 {
            let deg = k as f64 * 0.5 + 0.3;
            let img = rectangle(51, deg, 36.0, 12.0);
            let axis = estimate_axis(&img, 51, 51, 4, FLOOR_20DB, 1000).unwrap();
            let e = axis_error(axis.mdeg, deg);
            worst = worst.max(e);
            sum += e;
            assert!(axis.elongation_e3 > 600, "{deg}: {axis:?}");
        }
        assert!(
            worst < 2.5 && sum / 360.0 < 0.8,
            "worst {worst}, mean {} degrees",
            sum / 360.0
        );
    }

    /// A rectangle squeezed to 0.68 of its size along the rows (as shadowing
    /// squeezes a vehicle in range): the plain axis is pulled towards the columns,
    /// the scaled one is not.
    #[test]
    fn col_scale_undoes_a_row_compression() {
        let (n, h) = (51usize, 25.0f64);
        let (mut plain, mut scaled) = (0f64, 0f64);
        for deg in [20.0f64, 35.0, 50.0, 130.0, 160.0] {
            let (s, c) = deg.to_radians().sin_cos();
            let mut img = vec![0u16; n * n];
            for i in 0..n {
                for j in 0..n {
                    let (di, dj) = ((i as f64 - h) / 0.68, j as f64 - h);
                    let (u, v) = (di * c + dj * s, -di * s + dj * c);
                    if u.abs() <= 20.0 && v.abs() <= 6.0 {
                        img[i * n + j] = 9_000;
                    }
                }
            }
            plain = plain.max(axis_error(
                estimate_axis(&img, n, n, 4, FLOOR_20DB, 1000).unwrap().mdeg,
                deg,
            ));
            scaled = scaled.max(axis_error(
                estimate_axis(&img, n, n, 4, FLOOR_20DB, 680).unwrap().mdeg,
                deg,
            ));
        }
        assert!(plain > 8.0 && scaled < 2.0, "plain {plain}, scaled {scaled}");
    }

    #[test]
    fn elongation_of_a_line_and_a_square() {
        let mut img = vec![0u16; 21 * 21];
        img[10 * 21..11 * 21].fill(9);
        assert_eq!(
            estimate_axis(&img, 21, 21, 4, FLOOR_20DB, 1000).unwrap().elongation_e3,
            1000
        );
        let sq = rectangle(21, 0.0, 7.0, 7.0);
        // A square centred on the grid is isotropic: no axis.
        assert_eq!(estimate_axis(&sq, 21, 21, 4, FLOOR_20DB, 1000), None);
    }

    #[test]
    fn nothing_above_the_floor_is_no_axis() {
        assert_eq!(estimate_axis(&[0; 25], 5, 5, 4, FLOOR_20DB, 1000), None);
        let mut one = [0u16; 25];
        one[7] = 3;
        assert_eq!(estimate_axis(&one, 5, 5, 4, FLOOR_20DB, 1000), None);
        assert_eq!(estimate_axis(&[], 5, 5, 4, FLOOR_20DB, 1000), None);
        assert_eq!(estimate_axis(&[1, 2], 0, 0, 4, FLOOR_20DB, 1000), None);
    }

    #[test]
    fn dim_pixels_below_the_floor_do_not_count() {
        // A bright bar at 30 degrees plus a dim bar at 120: only the bright one counts.
        let mut img = rectangle(41, 30.0, 20.0, 5.0);
        for (p, v) in rectangle(41, 120.0, 30.0, 3.0).iter().enumerate() {
            if *v > 0 && img[p] == 0 {
                img[p] = 3_000; // below 40_000 / 10
            }
        }
        let axis = estimate_axis(&img, 41, 41, 4, FLOOR_20DB, 1000).unwrap();
        assert!(axis_error(axis.mdeg, 30.0) < 2.0, "{axis:?}");
    }

    proptest! {
        #[test]
        fn arbitrary_images_never_panic(
            img in proptest::collection::vec(any::<u16>(), 0..400),
            rows in 0usize..30,
            cols in 0usize..30,
            nq in any::<u8>(),
            floor in any::<u64>(),
            k in any::<u16>(),
        ) {
            if let Some(a) = estimate_axis(&img, rows, cols, nq, floor, k) {
                prop_assert!(a.mdeg < 180_000);
                prop_assert!(a.elongation_e3 <= 1000);
                prop_assert!(a.pixels >= 2);
            }
        }

        #[test]
        fn atan2_never_panics(y in any::<i128>(), x in any::<i128>()) {
            let z = atan2_udeg(y, x);
            prop_assert!(z > -HALF_TURN_UDEG && z <= HALF_TURN_UDEG);
        }
    }
}
