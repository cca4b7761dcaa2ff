//! Deterministic fixed-point sine and cosine from a quarter-wave table.
//!
//! Angles are [`Pose`]s (millidegrees); results are Q1.30 (`1 << 30` = 1.0). The
//! table holds `round(sin(k * 0.25 deg) * 2^30)` and values between entries are
//! interpolated linearly with round-half-up integer arithmetic, so every target
//! computes the same bits. Worst-case error against `f64::sin`: below 3e-6.

use crate::pose::Pose;
use crate::trig_table::SIN_Q30;

/// One in Q1.30.
pub const ONE_Q30: i32 = 1 << 30;

/// Millidegrees per table step (0.25 degree).
const STEP_MDEG: u32 = 250;
/// Millidegrees in a quarter turn.
const QUARTER_MDEG: u32 = 90_000;

/// `sin(a)` for `a` in `0..=90_000` millidegrees, Q1.30.
fn sin_quarter(a: u32) -> i32 {
    let a = if a > QUARTER_MDEG { QUARTER_MDEG } else { a };
    let k = (a / STEP_MDEG) as usize;
    let frac = i64::from(a % STEP_MDEG);
    let lo = i64::from(SIN_Q30.get(k).copied().unwrap_or(ONE_Q30));
    let hi = i64::from(SIN_Q30.get(k.wrapping_add(1)).copied().unwrap_or(ONE_Q30));
    // |hi - lo| < 2^23 and frac < 250: the product fits i64 with room to spare.
    let num = (hi.wrapping_sub(lo))
        .wrapping_mul(frac)
        .wrapping_add(i64::from(STEP_MDEG / 2));
    let v = lo.wrapping_add(num.div_euclid(i64::from(STEP_MDEG)));
    v as i32
}

/// `sin(pose)` in Q1.30.
///
/// ```
/// use atr_core::{trig::{sin_q30, ONE_Q30}, Pose};
/// assert_eq!(sin_q30(Pose::from_millidegrees(90_000)), ONE_Q30);
/// assert_eq!(sin_q30(Pose::from_millidegrees(180_000)), 0);
/// ```
pub fn sin_q30(pose: Pose) -> i32 {
    let a = pose.millidegrees();
    let quadrant = a / QUARTER_MDEG;
    let r = a % QUARTER_MDEG;
    match quadrant {
        0 => sin_quarter(r),
        1 => sin_quarter(QUARTER_MDEG.wrapping_sub(r)),
        2 => sin_quarter(r).wrapping_neg(),
        _ => sin_quarter(QUARTER_MDEG.wrapping_sub(r)).wrapping_neg(),
    }
}

/// `cos(pose)` in Q1.30.
pub fn cos_q30(pose: Pose) -> i32 {
    sin_q30(Pose::from_millidegrees(
        i64::from(pose.millidegrees()).wrapping_add(90_000),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_f64() {
        for (k, &v) in SIN_Q30.iter().enumerate() {
            let exact = (k as f64 * 0.25).to_radians().sin() * f64::from(ONE_Q30);
            assert!((f64::from(v) - exact).abs() <= 1.0, "entry {k}: {v} vs {exact}");
        }
    }

    #[test]
    fn sin_cos_error_below_3e_6_everywhere() {
        let mut worst = 0.0f64;
        for mdeg in (0..360_000).step_by(7) {
            let p = Pose::from_millidegrees(mdeg);
            let rad = (mdeg as f64 / 1000.0).to_radians();
            let es = (f64::from(sin_q30(p)) / f64::from(ONE_Q30) - rad.sin()).abs();
            let ec = (f64::from(cos_q30(p)) / f64::from(ONE_Q30) - rad.cos()).abs();
            worst = worst.max(es).max(ec);
        }
        assert!(worst < 3e-6, "worst {worst}");
    }

    #[test]
    fn exact_at_quadrants() {
        for (mdeg, s, c) in [
            (0, 0, ONE_Q30),
            (90_000, ONE_Q30, 0),
            (180_000, 0, -ONE_Q30),
            (270_000, -ONE_Q30, 0),
        ] {
            let p = Pose::from_millidegrees(mdeg);
            assert_eq!((sin_q30(p), cos_q30(p)), (s, c), "at {mdeg}");
        }
    }
}
