//! Pose alignment (`DESIGN.md` section 6): rotate an image by its (estimated) pose
//! into the common facing of the templates, nearest neighbour about the centre.
//!
//! With `di = i - ic`, `dj = j - jc` and `ic = (rows - 1) / 2`, `jc = (cols - 1) / 2`:
//!
//! `aligned(i, j) = I(round(ic + di cos phi - dj sin phi), round(jc + di sin phi + dj cos phi))`
//!
//! rounded half away from zero; source pixels outside the image read as 0. The
//! coordinates are Q33.30 (`i64`) sums of the Q1.30 sine and cosine of
//! [`crate::trig`], so every target computes the same source pixel. Cost: two
//! 64-bit additions, two shifts and one bounds test per pixel.

use crate::pose::Pose;
use crate::trig::{cos_q30, sin_q30};

/// Half of one in Q30, for rounding.
const HALF_Q30: i64 = 1 << 29;

/// Rounds a Q30 value half away from zero to an integer (the rule `align`
/// implements with its biased coordinates; kept for tests).
#[cfg(test)]
fn round_q30(x: i64) -> i64 {
    if x >= 0 {
        x.saturating_add(HALF_Q30) >> 30
    } else {
        (x.saturating_neg().saturating_add(HALF_Q30) >> 30).saturating_neg()
    }
}

/// Rotates `image` (`rows x cols`, row-major) by `pose` into `out` (same size).
///
/// Lengths are the caller's contract: the classifier checks them first; here a
/// short `image` reads as 0 and a short `out` is filled as far as it goes, so no
/// input can make this panic.
///
/// ```
/// use atr_core::{align::align, Pose};
/// let img: Vec<u16> = (0..9).collect();
/// let mut out = [0u16; 9];
/// align(&img, 3, 3, Pose::from_millidegrees(0), &mut out);
/// assert_eq!(&out[..], &img[..]);
/// align(&img, 3, 3, Pose::from_millidegrees(90_000), &mut out);
/// // aligned(i, j) = I(1 - (j - 1), 1 + (i - 1)) = I(2 - j, i)
/// assert_eq!(out, [6, 3, 0, 7, 4, 1, 8, 5, 2]);
/// ```
pub fn align(image: &[u16], rows: usize, cols: usize, pose: Pose, out: &mut [u16]) {
    let s = i64::from(sin_q30(pose));
    let c = i64::from(cos_q30(pose));
    let ic = (rows.saturating_sub(1) / 2) as i64;
    let jc = (cols.saturating_sub(1) / 2) as i64;
    // Track u = coordinate + 1/2. For every coordinate that can land inside the
    // image, half-away-from-zero rounding is then floor(u) = u >> 30, and the
    // coordinate is inside exactly when 0 < u < size << 30 (u = 0 is -1/2, which
    // rounds away to -1): one unsigned compare per axis, no sign branch.
    let lim_r = ((rows as i64) << 30).wrapping_sub(1) as u64;
    let lim_c = ((cols as i64) << 30).wrapping_sub(1) as u64;
    let cols_i = cols as i64;
    let dj0 = jc.wrapping_neg();
    for (i, out_row) in out.chunks_mut(cols.max(1)).take(rows).enumerate() {
        let di = (i as i64).wrapping_sub(ic);
        // Source coordinates at j = 0; each step in j adds (-sin, +cos).
        let mut ur = (ic << 30)
            .wrapping_add(di.wrapping_mul(c))
            .wrapping_sub(dj0.wrapping_mul(s))
            .wrapping_add(HALF_Q30);
        let mut uc = (jc << 30)
            .wrapping_add(di.wrapping_mul(s))
            .wrapping_add(dj0.wrapping_mul(c))
            .wrapping_add(HALF_Q30);
        for px in out_row.iter_mut() {
            let inside = (ur.wrapping_sub(1) as u64) < lim_r && (uc.wrapping_sub(1) as u64) < lim_c;
            *px = if inside {
                let idx = (ur >> 30).wrapping_mul(cols_i).wrapping_add(uc >> 30) as usize;
                image.get(idx).copied().unwrap_or(0)
            } else {
                0
            };
            ur = ur.wrapping_sub(s);
            uc = uc.wrapping_add(c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_is_half_away_from_zero() {
        assert_eq!(round_q30(HALF_Q30), 1);
        assert_eq!(round_q30(-HALF_Q30), -1);
        assert_eq!(round_q30(HALF_Q30 - 1), 0);
        assert_eq!(round_q30((5 << 30) + HALF_Q30), 6);
    }

    /// The biased-coordinate loop against the plain formula with `round_q30`.
    #[test]
    fn matches_the_plain_formula() {
        let (rows, cols) = (13usize, 9usize);
        let img: Vec<u16> = (0..rows * cols).map(|v| v as u16 + 1).collect();
        let mut out = vec![0u16; rows * cols];
        for mdeg in (0..360_000).step_by(977).chain([45_000, 90_000, 135_000, 270_000]) {
            let pose = Pose::from_millidegrees(mdeg);
            align(&img, rows, cols, pose, &mut out);
            let (s, c) = (i64::from(sin_q30(pose)), i64::from(cos_q30(pose)));
            let (ic, jc) = (6i64, 4i64);
            for i in 0..rows as i64 {
                for j in 0..cols as i64 {
                    let (di, dj) = (i - ic, j - jc);
                    let r = round_q30((ic << 30) + di * c - dj * s);
                    let q = round_q30((jc << 30) + di * s + dj * c);
                    let want = if (0..rows as i64).contains(&r) && (0..cols as i64).contains(&q) {
                        img[(r * cols as i64 + q) as usize]
                    } else {
                        0
                    };
                    assert_eq!(out[(i * cols as i64 + j) as usize], want, "pose {mdeg} pixel {i},{j}");
                }
            }
        }
    }

    #[test]
    fn identity_at_zero_and_full_turn() {
        let img: Vec<u16> = (0..51 * 51).map(|v| v as u16).collect();
        let mut out = vec![0u16; 51 * 51];
        for mdeg in [0, 360_000, -360_000] {
            align(&img, 51, 51, Pose::from_millidegrees(mdeg), &mut out);
            assert_eq!(out, img);
        }
    }

    #[test]
    fn half_turn_is_point_reflection() {
        let img: Vec<u16> = (0..7 * 5).map(|v| v as u16 + 1).collect();
        let mut out = vec![0u16; 7 * 5];
        align(&img, 7, 5, Pose::from_millidegrees(180_000), &mut out);
        for i in 0..7 {
            for j in 0..5 {
                assert_eq!(out[i * 5 + j], img[(6 - i) * 5 + (4 - j)]);
            }
        }
    }

    #[test]
    fn short_buffers_do_not_panic() {
        let mut out = [7u16; 3];
        align(&[1, 2], 5, 5, Pose::from_millidegrees(12_345), &mut out);
        align(&[], 0, 0, Pose::from_millidegrees(1), &mut []);
    }
}
