//! One compact template, read in place: a foreground bitmap with a rank
//! directory, the palette rows of its foreground pixels in pixel order, and the
//! palette row of every other (background) pixel.
//!
//! Pixel `q`'s palette row is the background row when bit `q` is clear, else the
//! foreground entry number `rank(q)`, the set bits before `q`: the word's stored
//! count of earlier set bits plus a popcount inside the word. Constant time, so the
//! registration search reads any template pixel directly.

use super::field::MASK_WORD_BITS;

/// A template of a validated pack (an empty one reads as all background).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Template<'a> {
    /// `ceil(P / 32)` `u32` LE words.
    pub mask: &'a [u8],
    /// Per word, `u16` LE: set bits in the earlier words.
    pub rank: &'a [u8],
    /// The foreground pixels' palette rows, 1 or 2 bytes LE each.
    pub index: &'a [u8],
    /// 2-byte entries.
    pub wide: bool,
    /// The palette row of the background pixels.
    pub background: usize,
}

impl Template<'_> {
    /// Mask word `k` (0 past the end).
    #[inline]
    fn word(&self, k: usize) -> u32 {
        super::read_u32(self.mask, k)
    }
    /// Set bits before pixel `q`: the foreground entry of `q` if `q` is set.
    #[inline]
    pub(crate) fn rank(&self, q: usize) -> usize {
        let k = q / MASK_WORD_BITS;
        let below = (1u32 << (q % MASK_WORD_BITS)).wrapping_sub(1);
        usize::from(super::read_u16(self.rank, k)).wrapping_add((self.word(k) & below).count_ones() as usize)
    }
    /// Whether pixel `q` is foreground.
    #[inline]
    pub(crate) fn is_foreground(&self, q: usize) -> bool {
        self.mask.get(q / 8).is_some_and(|b| b >> (q % 8) & 1 != 0)
    }
    /// The palette row of foreground entry `r`.
    #[inline]
    pub(crate) fn entry(&self, r: usize) -> usize {
        if self.wide {
            usize::from(super::read_u16(self.index, r))
        } else {
            usize::from(self.index.get(r).copied().unwrap_or(0))
        }
    }
    /// The palette row of pixel `q`.
    #[inline]
    pub(crate) fn row(&self, q: usize) -> usize {
        if self.is_foreground(q) {
            self.entry(self.rank(q))
        } else {
            self.background
        }
    }
    /// Bits `w = 0..W` (`W <= 8`) say whether pixel `q + w` is foreground.
    #[inline]
    pub(crate) fn window<const W: usize>(&self, q: usize) -> u32 {
        let at = q / 8;
        let lo = u32::from(self.mask.get(at).copied().unwrap_or(0));
        let hi = u32::from(self.mask.get(at.wrapping_add(1)).copied().unwrap_or(0));
        ((lo | hi << 8) >> (q % 8)) & ((1u32 << W).wrapping_sub(1))
    }
}

/// Compact templates for unit tests, built from every pixel's palette row.
#[cfg(test)]
pub(crate) mod build {
    use super::{MASK_WORD_BITS, Template};

    /// The bytes of one compact template.
    pub(crate) struct Owned {
        mask: Vec<u8>,
        rank: Vec<u8>,
        index: Vec<u8>,
        wide: bool,
        background: usize,
    }

    impl Owned {
        /// Pixel `p` has palette row `rows[p]`; the pixels of row `background`
        /// are left out of the foreground.
        pub(crate) fn new(rows: &[usize], background: usize, wide: bool) -> Self {
            let words = rows.len().div_ceil(MASK_WORD_BITS);
            let mut mask = vec![0u8; words * 4];
            let mut rank = Vec::new();
            let mut index = Vec::new();
            let mut count = 0u16;
            for (k, chunk) in rows.chunks(MASK_WORD_BITS).enumerate() {
                rank.extend(count.to_le_bytes());
                for (i, &r) in chunk.iter().enumerate() {
                    if r != background {
                        let p = k * MASK_WORD_BITS + i;
                        mask[p / 8] |= 1 << (p % 8);
                        count += 1;
                        if wide {
                            index.extend((r as u16).to_le_bytes());
                        } else {
                            index.push(r as u8);
                        }
                    }
                }
            }
            Self {
                mask,
                rank,
                index,
                wide,
                background,
            }
        }
        /// The template.
        pub(crate) fn view(&self) -> Template<'_> {
            Template {
                mask: &self.mask,
                rank: &self.rank,
                index: &self.index,
                wide: self.wide,
                background: self.background,
            }
        }
    }

    #[test]
    fn rows_and_windows_read_back() {
        let rows: Vec<usize> = (0..100)
            .map(|p| if p % 7 == 0 || p > 90 { p % 5 + 1 } else { 0 })
            .collect();
        for wide in [false, true] {
            let t = Owned::new(&rows, 0, wide);
            let v = t.view();
            for (p, &r) in rows.iter().enumerate() {
                assert_eq!(v.row(p), r, "pixel {p}");
                assert_eq!(v.is_foreground(p), r != 0);
                let w = v.window::<7>(p);
                for k in 0..7 {
                    let want = rows.get(p + k).is_some_and(|&r| r != 0);
                    assert_eq!(w >> k & 1 != 0, want, "window {p}+{k}");
                }
            }
        }
    }
}
