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

/// Rounds a Q30 value half away from zero to an integer.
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
    let rows_i = rows as i64;
    let cols_i = cols as i64;
    let mut out_rows = out.chunks_mut(cols.max(1));
    for i in 0..rows_i {
        let Some(out_row) = out_rows.next() else {
            return;
        };
        let di = i.wrapping_sub(ic);
        let dj0 = jc.wrapping_neg();
        // Source coordinates at j = 0; each step in j adds (-sin, +cos).
        let mut si = (ic << 30)
            .wrapping_add(di.wrapping_mul(c))
            .wrapping_sub(dj0.wrapping_mul(s));
        let mut sj = (jc << 30)
            .wrapping_add(di.wrapping_mul(s))
            .wrapping_add(dj0.wrapping_mul(c));
        for px in out_row.iter_mut() {
            let r = round_q30(si);
            let q = round_q30(sj);
            *px = if (0..rows_i).contains(&r) && (0..cols_i).contains(&q) {
                let idx = r.wrapping_mul(cols_i).wrapping_add(q) as usize;
                image.get(idx).copied().unwrap_or(0)
            } else {
                0
            };
            si = si.wrapping_sub(s);
            sj = sj.wrapping_add(c);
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
