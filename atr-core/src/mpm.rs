//! Multinomial pattern matching (`DESIGN.md` section 6, the study's Section 4.1.3).
//!
//! A template is a table of standardised quadratic penalties, one per pixel and
//! level. Pixels with the same training level counts share a penalty row, so the
//! pack stores a palette of distinct rows (16 signed `i16` penalties per row with
//! `f = mpm_frac_bits` fraction bits, Q(15-f).f; levels above nQ hold 0) and one
//! palette index per pixel (1 or 2 bytes). The score is `sum_p penalty(p, L_p)`, a
//! signed integer in units of `2^-f`; lowest wins.
//!
//! Overflow: at most `2^16` terms of `|x| <= 2^15` sum to within `i32`
//! (`65536 * -32768 = i32::MIN`), so the accumulator is an `i32` that cannot wrap.

use crate::pack::PALETTE_STRIDE;

/// Entries of a full 1-byte-index palette.
const FULL_PALETTE: usize = 256 * PALETTE_STRIDE;

/// The MPM score of `levels` against one template whose palette indices are
/// `indices` (`levels.len()` entries of `index_width` bytes).
pub(crate) fn score(indices: &[u8], index_width: u8, palette: &[u8], levels: &[u8]) -> i32 {
    let (words, _) = palette.as_chunks::<2>();
    let mut acc: i32 = 0;
    if index_width == 1 {
        // A validated 1-byte-index pack holds exactly 256 rows: as a fixed-size
        // array every `idx << 4 | level` is provably in bounds, so the lookup
        // compiles without a bounds check.
        let Ok(pal) = <&[[u8; 2]; FULL_PALETTE]>::try_from(words) else {
            return 0;
        };
        for (&idx, &l) in indices.iter().zip(levels) {
            let k = (usize::from(idx) << 4) | usize::from(l.wrapping_sub(1) & 15);
            if let Some(v) = pal.get(k) {
                acc = acc.wrapping_add(i32::from(i16::from_le_bytes(*v)));
            }
        }
    } else {
        let (idx2, _) = indices.as_chunks::<2>();
        for (idx, &l) in idx2.iter().zip(levels) {
            let k = (usize::from(u16::from_le_bytes(*idx)) << 4) | usize::from(l.wrapping_sub(1) & 15);
            if let Some(v) = words.get(k) {
                acc = acc.wrapping_add(i32::from(i16::from_le_bytes(*v)));
            }
        }
    }
    acc
}

/// The same score from the pixels whose level is above 1 (`positions`, into
/// `levels`) and the template's all-level-1 score `base`:
/// `base + sum_k (penalty(p_k, L_k) - penalty(p_k, 1))`. Bit-identical to
/// [`score`]; cheaper when most pixels are background.
pub(crate) fn score_sparse(
    indices: &[u8],
    index_width: u8,
    palette: &[u8],
    base: i32,
    levels: &[u8],
    positions: &[u16],
) -> i32 {
    let (words, _) = palette.as_chunks::<2>();
    let mut acc = base;
    let pen = |k: usize| words.get(k).map_or(0, |v| i32::from(i16::from_le_bytes(*v)));
    for &p in positions {
        let p = usize::from(p);
        let row = if index_width == 1 {
            usize::from(indices.get(p).copied().unwrap_or(0))
        } else {
            let o = p.wrapping_mul(2);
            indices
                .get(o..o.wrapping_add(2))
                .and_then(|b| b.first_chunk::<2>())
                .map_or(0, |b| usize::from(u16::from_le_bytes(*b)))
        };
        let l = levels.get(p).copied().unwrap_or(1);
        let k = row << 4;
        // Both penalties lie in i16, so their difference and the running sum
        // (bounded by the dense sum's range) stay inside i32.
        acc = acc.wrapping_add(pen(k | usize::from(l.wrapping_sub(1) & 15)).wrapping_sub(pen(k)));
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_equals_dense_for_both_index_widths() {
        let px = 300;
        let mut x = 987u32;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x
        };
        let palette: Vec<u8> = (0..FULL_PALETTE).flat_map(|_| (next() as i16).to_le_bytes()).collect();
        let idx1: Vec<u8> = (0..px).map(|_| (next() % 256) as u8).collect();
        let idx2: Vec<u8> = idx1.iter().flat_map(|&i| u16::from(i).to_le_bytes()).collect();
        let all_one = vec![1u8; px];
        for density in [0u32, 5, 50, 100] {
            let levels: Vec<u8> = (0..px)
                .map(|_| {
                    if next() % 100 < density {
                        (next() % 16 + 1) as u8
                    } else {
                        1
                    }
                })
                .collect();
            let pos: Vec<u16> = (0..px as u16).filter(|&p| levels[p as usize] > 1).collect();
            for (idx, w) in [(&idx1, 1u8), (&idx2, 2)] {
                let base = score(idx, w, &palette, &all_one);
                let dense = score(idx, w, &palette, &levels);
                assert_eq!(
                    score_sparse(idx, w, &palette, base, &levels, &pos),
                    dense,
                    "width {w} density {density}"
                );
            }
        }
    }
}
