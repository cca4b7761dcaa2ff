//! Multinomial pattern matching (`DESIGN.md` section 6, the study's Section 4.1.3).
//!
//! A template is a table of standardised quadratic penalties, one per pixel and
//! level. Pixels with the same training level counts share a penalty row, so the
//! pack stores a palette of distinct rows (16 signed `i16` penalties per row with
//! `f = mpm_frac_bits` fraction bits, Q(15-f).f; levels above nQ hold 0) and one
//! palette index per pixel (1 or 2 bytes). The score is `sum_p penalty(p, L_p)`, a
//! signed integer in units of `2^-f`; lowest wins. The pack stores the palette row
//! of each template's background and of its foreground pixels only ([`crate::pack`]).
//!
//! Overflow: at most `2^16` terms of `|x| <= 2^15` sum to within `i32`
//! (`65536 * -32768 = i32::MIN`), so the accumulator is an `i32` that cannot wrap.

use crate::pack::{PALETTE_STRIDE, Template};

/// The MPM score of the pixels whose level is above 1 (`positions`, into
/// `levels`) against `template` (rows into `palette`) whose all-level-1 score is
/// `base`: `base + sum_k (penalty(p_k, L_k) - penalty(p_k, 1))`, the same integer
/// as summing every pixel's penalty.
pub(crate) fn score_sparse(
    template: &Template<'_>,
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
        let l = levels.get(p).copied().unwrap_or(1);
        let k = template.row(p) << 4;
        // Both penalties lie in i16, so their difference and the running sum
        // (bounded by the dense sum's range) stay inside i32.
        acc = acc.wrapping_add(pen(k | usize::from(l.wrapping_sub(1) & 15)).wrapping_sub(pen(k)));
    }
    acc
}

/// One MPM template's side of the registration search ([`crate::shift::best_shift`]).
/// A pixel's change is `penalty(row, l) - penalty(row, 1)`; over `n` pixels that is
/// `n` times the background row's change plus, per foreground pixel, its row's
/// change minus the background's.
pub(crate) struct MpmDeltas<'a> {
    template: Template<'a>,
    words: &'a [[u8; 2]],
    lower: &'a [i64; 17],
    /// The change table of [`delta_table`], if it was built.
    table: Option<&'a DeltaTable>,
}

/// Capacity of a [`DeltaTable`] in entries (levels 2..=nQ times palette rows).
pub(crate) const DELTA_TABLE: usize = 640;

/// `penalty(r, l) - penalty(r, 1)` for every palette row `r` and level `l` in
/// `2..=nQ`, at `values[start[l] + r]`: one load per pixel in the shift search
/// instead of two. Each level's block is read as 256 entries from its start, so
/// a `u8` row needs no bounds check.
pub(crate) struct DeltaTable {
    values: [i32; DELTA_TABLE],
    start: [usize; 17],
    /// The highest level with a block (0: none).
    top: u8,
}

impl DeltaTable {
    /// The 256 entries from level `l`'s start (rows beyond the palette's belong to
    /// the next level or are zero; a validated index never reads them).
    fn block(&self, l: u8) -> Option<&[i32; 256]> {
        if !(2..=self.top).contains(&l) {
            return None;
        }
        let start = self.start.get(usize::from(l)).copied()?;
        self.values.get(start..).and_then(|r| r.first_chunk::<256>())
    }
    /// An empty table.
    pub(crate) const fn new() -> Self {
        Self {
            values: [0; DELTA_TABLE],
            start: [0; 17],
            top: 0,
        }
    }
}

/// Fills `table` from the `rows` palette rows in use for levels `2..=n_levels`;
/// false (table unusable) when they do not fit in [`DELTA_TABLE`] entries with
/// the last level's block padded to 256 rows.
pub(crate) fn delta_table(palette: &[u8], rows: usize, n_levels: u8, table: &mut DeltaTable) -> bool {
    let top = usize::from(n_levels).min(16);
    let fits = top
        .checked_sub(1)
        .and_then(|n| n.checked_mul(rows))
        .is_some_and(|n| n <= DELTA_TABLE);
    if !fits {
        return false;
    }
    let (words, _) = palette.as_chunks::<2>();
    let pen = |k: usize| words.get(k).map_or(0, |v| i32::from(i16::from_le_bytes(*v)));
    let mut at = 0usize;
    for l in 2..=top {
        if let Some(s) = table.start.get_mut(l) {
            *s = at;
        }
        for r in 0..rows {
            let k = r.wrapping_mul(PALETTE_STRIDE);
            if let Some(v) = table.values.get_mut(at.wrapping_add(r)) {
                *v = pen(k.wrapping_add(l).wrapping_sub(1)).wrapping_sub(pen(k));
            }
        }
        at = at.wrapping_add(rows);
    }
    table.top = top as u8;
    true
}

/// Palettes with more rows than this get the i16-range bound instead of a scan.
const MAX_SCANNED_ROWS: usize = 4096;

/// Per level `l` (index), a number no larger than `penalty(r, l) - penalty(r, 1)` for
/// any of the `rows` palette rows in use: the minimum over the rows for levels
/// `2..=n_levels` (one pass over the palette), and the i16 range's
/// `-32768 - 32767` for higher levels and for palettes above 4096 rows.
pub(crate) fn lower_bounds(palette: &[u8], rows: usize, n_levels: u8) -> [i64; 17] {
    const SAFE: i64 = i16::MIN as i64 - i16::MAX as i64;
    let mut lower = [SAFE; 17];
    if rows > MAX_SCANNED_ROWS {
        return lower;
    }
    let (words, _) = palette.as_chunks::<2>();
    let top = usize::from(n_levels).min(16);
    if let Some(scanned) = lower.get_mut(2..=top) {
        scanned.fill(i64::MAX);
    }
    for row in words.chunks_exact(PALETTE_STRIDE).take(rows) {
        let pen = |l: usize| row.get(l).map_or(0, |v| i64::from(i16::from_le_bytes(*v)));
        let p1 = pen(0);
        for (l, lo) in lower.iter_mut().enumerate().take(top.wrapping_add(1)).skip(2) {
            *lo = (*lo).min(pen(l.wrapping_sub(1)).wrapping_sub(p1));
        }
    }
    // No rows scanned (cannot happen in a validated pack): fall back to the safe bound.
    for lo in lower.iter_mut() {
        if *lo == i64::MAX {
            *lo = SAFE;
        }
    }
    lower
}

impl<'a> MpmDeltas<'a> {
    /// The template `template` (rows into `palette`), with `lower` from
    /// [`lower_bounds`] of the same palette.
    /// `table`, if given, must come from [`delta_table`] of the same palette.
    pub(crate) fn new(
        template: Template<'a>,
        palette: &'a [u8],
        lower: &'a [i64; 17],
        table: Option<&'a DeltaTable>,
    ) -> Self {
        let (words, _) = palette.as_chunks::<2>();
        Self {
            template,
            words,
            lower,
            table,
        }
    }
    /// `penalty(row, l) - penalty(row, 1)` from the palette.
    #[inline]
    fn change(&self, row: usize, l: u8) -> i32 {
        let pen = |k: usize| self.words.get(k).map_or(0, |v| i32::from(i16::from_le_bytes(*v)));
        let k = row << 4;
        pen(k | usize::from(l.wrapping_sub(1) & 15)).wrapping_sub(pen(k))
    }
    /// The sums of [`crate::shift::Deltas::sum_row`] with `change(row)` the change
    /// of a pixel of palette row `row` at the call's level.
    #[inline]
    fn sums<const W: usize>(&self, positions: &[u16], off: usize, change: impl Fn(usize) -> i32) -> [i64; W] {
        let bg = change(self.template.background);
        // At most 2^15 positions per call: i32 sums of i16 differences.
        let mut acc = [(positions.len() as i32).wrapping_mul(bg); W];
        for &p in positions {
            let q = usize::from(p).wrapping_sub(off);
            let mut bits = self.template.window::<W>(q);
            if bits == 0 {
                continue;
            }
            let mut r = self.template.rank(q);
            while bits != 0 {
                let w = bits.trailing_zeros() as usize;
                let v = change(self.template.entry(r)).wrapping_sub(bg);
                if let Some(a) = acc.get_mut(w) {
                    *a = a.wrapping_add(v);
                }
                r = r.wrapping_add(1);
                bits &= bits.wrapping_sub(1);
            }
        }
        acc.map(i64::from)
    }
}

impl crate::shift::Deltas for MpmDeltas<'_> {
    #[inline]
    fn sum(&self, positions: &[u16], off: usize, l: u8) -> i64 {
        // At most 2^15 positions per call (a chunk): differences of two i16 sum
        // inside i32.
        let mut acc: i32 = 0;
        for &p in positions {
            let q = usize::from(p).wrapping_sub(off);
            acc = acc.wrapping_add(self.change(self.template.row(q), l));
        }
        i64::from(acc)
    }
    #[inline]
    fn sum_row<const W: usize>(&self, positions: &[u16], off: usize, l: u8) -> [i64; W] {
        match self.table.and_then(|t| t.block(l)) {
            // A row below 256 indexes the 256-entry block without a check.
            Some(block) => self.sums::<W>(positions, off, |row| block.get(row).copied().unwrap_or(0)),
            None => self.sums::<W>(positions, off, |row| self.change(row, l)),
        }
    }
    fn lower(&self, l: u8) -> i64 {
        self.lower.get(usize::from(l)).copied().unwrap_or(i64::MIN / 4)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::pack::template::build::Owned;

    /// The dense score: every pixel's penalty, the palette row given per pixel.
    pub(crate) fn dense(rows: &[usize], palette: &[u8], levels: &[u8]) -> i32 {
        rows.iter()
            .zip(levels)
            .map(|(&r, &l)| {
                let k = (r * PALETTE_STRIDE + usize::from(l - 1)) * 2;
                i32::from(i16::from_le_bytes([palette[k], palette[k + 1]]))
            })
            .sum()
    }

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
        let palette: Vec<u8> = (0..256 * PALETTE_STRIDE)
            .flat_map(|_| (next() as i16).to_le_bytes())
            .collect();
        let rows: Vec<usize> = (0..px)
            .map(|_| if next() % 2 == 0 { (next() % 256) as usize } else { 3 })
            .collect();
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
            for wide in [false, true] {
                let t = Owned::new(&rows, 3, wide);
                let base = dense(&rows, &palette, &all_one);
                assert_eq!(
                    score_sparse(&t.view(), &palette, base, &levels, &pos),
                    dense(&rows, &palette, &levels),
                    "wide {wide} density {density}"
                );
            }
        }
    }
}
