//! Quantized mean square error (`DESIGN.md` section 6, the study's Section 4.1.2).
//!
//! A template is the mean quantized image of its pose bin, stored as unsigned
//! `u16` with `f` fraction bits (U(16-f).f, `f = qmse_frac_bits`, 11 by default:
//! U5.11). The score of a test image is `sum_p ((L_p << f) - T_p)^2`, an integer
//! in units of `2^-2f`; dividing by `2^2f` times the pixel count gives the study's
//! mean squared error. Lowest wins. Each term is below `2^30` and at most `2^16`
//! terms are summed, so the `i64` accumulator cannot overflow.
//!
//! The pack stores a template compactly ([`crate::pack`]): each pixel's mean is an
//! entry of the QMSE palette, addressed through the template's background row or
//! its foreground entries.

use crate::pack::{Template, read_u16};

/// The QMSE score of the pixels whose level is above 1 (`positions`, into
/// `levels`) against `template` (rows into `means`, `u16` LE) whose all-level-1
/// score is `base`: `base + sum_k [((L_k << f) - T_k)^2 - ((1 << f) - T_k)^2]`,
/// the same integer as summing every pixel's term.
pub(crate) fn score_sparse(
    template: &Template<'_>,
    means: &[u8],
    base: i64,
    levels: &[u8],
    positions: &[u16],
    frac_bits: u8,
) -> i64 {
    let f = u32::from(frac_bits & 15);
    let one = 1i32 << f;
    let mut acc = base;
    for &p in positions {
        let p = usize::from(p);
        let t = i32::from(read_u16(means, template.row(p)));
        let l = i32::from(levels.get(p).copied().unwrap_or(1));
        let d = (l << f).wrapping_sub(t);
        let d1 = one.wrapping_sub(t);
        acc = acc.wrapping_add(i64::from(d.wrapping_mul(d)).wrapping_sub(i64::from(d1.wrapping_mul(d1))));
    }
    acc
}

/// One QMSE template's side of the registration search ([`crate::shift::best_shift`]).
/// A test level `l` on template value `T` changes the all-background term by
/// `((l << f) - T)^2 - ((1 << f) - T)^2 = ((l - 1) << f) * (((l + 1) << f) - 2T)`,
/// which falls as `T` rises: a validated pack's `T <= nQ << f` bounds it below.
/// The sums need only `sum T` over the pixels, which is the background mean times
/// their count plus, per foreground pixel, its mean minus the background's.
pub(crate) struct QmseDeltas<'a> {
    template: Template<'a>,
    means: &'a [u8],
    background: i64,
    frac_bits: u32,
    t_max: i64,
}

impl<'a> QmseDeltas<'a> {
    /// The template `template` (rows into `means`, `u16` LE) of a pack with
    /// `n_levels` levels.
    pub(crate) fn new(template: Template<'a>, means: &'a [u8], frac_bits: u8, n_levels: u8) -> Self {
        let frac_bits = u32::from(frac_bits & 15);
        Self {
            template,
            means,
            background: i64::from(read_u16(means, template.background)),
            frac_bits,
            t_max: i64::from(n_levels) << frac_bits,
        }
    }
    /// The mean of palette row `row`.
    #[inline]
    fn mean(&self, row: usize) -> i64 {
        i64::from(read_u16(self.means, row))
    }
}

impl crate::shift::Deltas for QmseDeltas<'_> {
    #[inline]
    fn sum(&self, positions: &[u16], off: usize, l: u8) -> i64 {
        let mut t_sum: i64 = 0;
        for &p in positions {
            let q = usize::from(p).wrapping_sub(off);
            t_sum = t_sum.wrapping_add(self.mean(self.template.row(q)));
        }
        let l = i64::from(l);
        let a = l.wrapping_sub(1) << self.frac_bits;
        let b = l.wrapping_add(1) << self.frac_bits;
        let n = positions.len() as i64;
        a.wrapping_mul(n.wrapping_mul(b).wrapping_sub(t_sum.wrapping_mul(2)))
    }
    #[inline]
    fn sum_row<const W: usize>(&self, positions: &[u16], off: usize, l: u8) -> [i64; W] {
        let n = positions.len() as i64;
        let mut t_sum = [n.wrapping_mul(self.background); W];
        for &p in positions {
            let q = usize::from(p).wrapping_sub(off);
            let mut bits = self.template.window::<W>(q);
            if bits == 0 {
                continue;
            }
            let mut r = self.template.rank(q);
            while bits != 0 {
                let w = bits.trailing_zeros() as usize;
                let v = self.mean(self.template.entry(r)).wrapping_sub(self.background);
                if let Some(t) = t_sum.get_mut(w) {
                    *t = t.wrapping_add(v);
                }
                r = r.wrapping_add(1);
                bits &= bits.wrapping_sub(1);
            }
        }
        let l = i64::from(l);
        let a = l.wrapping_sub(1) << self.frac_bits;
        let b = l.wrapping_add(1) << self.frac_bits;
        let nb = n.wrapping_mul(b);
        t_sum.map(|t| a.wrapping_mul(nb.wrapping_sub(t.wrapping_mul(2))))
    }
    fn lower(&self, l: u8) -> i64 {
        let l = i64::from(l);
        let a = l.wrapping_sub(1) << self.frac_bits;
        let b = l.wrapping_add(1) << self.frac_bits;
        a.wrapping_mul(b.wrapping_sub(self.t_max.wrapping_mul(2)))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::pack::template::build::Owned;

    /// The dense score: every pixel's term, the template given per pixel.
    pub(crate) fn dense(means: &[u16], levels: &[u8], f: u8) -> i64 {
        means
            .iter()
            .zip(levels)
            .map(|(&t, &l)| {
                let d = (i64::from(l) << f) - i64::from(t);
                d * d
            })
            .sum()
    }

    #[test]
    fn sparse_equals_dense() {
        let px = 300;
        let mut x = 12345u32;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x
        };
        let palette: Vec<u16> = (0..40).map(|_| (next() % (15 << 11)) as u16 + (1 << 11)).collect();
        let bytes: Vec<u8> = palette.iter().flat_map(|v| v.to_le_bytes()).collect();
        let rows: Vec<usize> = (0..px)
            .map(|_| if next() % 3 == 0 { (next() % 40) as usize } else { 7 })
            .collect();
        let per_pixel: Vec<u16> = rows.iter().map(|&r| palette[r]).collect();
        let t = Owned::new(&rows, 7, false);
        let base = dense(&per_pixel, &vec![1u8; px], 11);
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
            assert_eq!(
                score_sparse(&t.view(), &bytes, base, &levels, &pos, 11),
                dense(&per_pixel, &levels, 11)
            );
        }
    }
}
