//! Multinomial pattern matching (`DESIGN.md` section 6, the study's Section 4.1.3).
//!
//! A template is a table of standardised quadratic penalties, one per pixel and
//! level. Pixels with the same training level counts share a penalty row, so the
//! pack stores a palette of distinct rows (`nQ` signed `i16` penalties with
//! `f = mpm_frac_bits` fraction bits, Q(15-f).f) and one palette index per pixel
//! (1 or 2 bytes). The score is `sum_p penalty(p, L_p)`, a signed integer in units
//! of `2^-f`; lowest wins. At most `2^16` terms of `|x| <= 2^15`: an `i64` never
//! overflows.

use crate::shift::{Shift, for_each_shifted};

/// The MPM score of `levels` against one template.
#[allow(clippy::too_many_arguments)]
pub(crate) fn score(
    indices: &[u8],
    index_width: u8,
    palette: &[u8],
    n_levels: u8,
    levels: &[u8],
    rows: usize,
    cols: usize,
    shift: Shift,
) -> i64 {
    let n = usize::from(n_levels);
    let mut acc: i64 = 0;
    let mut add = |row: usize, l: u8| {
        // Validated packs keep row < palette rows and 1 <= l <= nQ.
        let k = row
            .wrapping_mul(n)
            .wrapping_add(usize::from(l.wrapping_sub(1)))
            .wrapping_mul(2);
        if let Some(&[a, b]) = palette.get(k..k.wrapping_add(2)) {
            acc = acc.wrapping_add(i64::from(i16::from_le_bytes([a, b])));
        }
    };
    if index_width == 1 {
        for_each_shifted(levels, rows, cols, shift, |p, l| {
            add(usize::from(indices.get(p).copied().unwrap_or(0)), l);
        });
    } else {
        for_each_shifted(levels, rows, cols, shift, |p, l| {
            let o = p.wrapping_mul(2);
            let row = match indices.get(o..o.wrapping_add(2)) {
                Some(&[a, b]) => usize::from(u16::from_le_bytes([a, b])),
                _ => 0,
            };
            add(row, l);
        });
    }
    acc
}
