//! Quantized mean square error (`DESIGN.md` section 6, the study's Section 4.1.2).
//!
//! A template is the mean quantized image of its pose bin, stored as unsigned
//! `u16` with `f` fraction bits (U(16-f).f, `f = qmse_frac_bits`, 11 by default:
//! U5.11). The score of a test image is
//! `sum_p ((L_p << f) - T_p)^2`, an unsigned integer in units of `2^-2f`; dividing
//! by `2^2f` times the pixel count gives the study's mean squared error. Lowest wins.
//! Every term is below `2^30`, the sum of at most `2^16` terms fits an `i64`.

use crate::shift::{Shift, for_each_shifted};

/// The QMSE score of `levels` against one template (`u16` LE bytes).
pub(crate) fn score(template: &[u8], levels: &[u8], rows: usize, cols: usize, frac_bits: u8, shift: Shift) -> i64 {
    let mut acc: i64 = 0;
    for_each_shifted(levels, rows, cols, shift, |p, l| {
        let o = p.wrapping_mul(2);
        let t = match template.get(o..o.wrapping_add(2)) {
            Some(&[a, b]) => i32::from(u16::from_le_bytes([a, b])),
            _ => 0,
        };
        let d = (i32::from(l) << frac_bits).wrapping_sub(t);
        acc = acc.wrapping_add(i64::from(d.wrapping_mul(d)));
    });
    acc
}
