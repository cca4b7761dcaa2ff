//! Registration shifts: the test image moved by `(dr, dc)` pixels against a
//! template, as the MSTAR baseline classifier searches. Test pixels shifted in from
//! outside the image read as level 1 (background).

/// A registration shift in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Shift {
    /// Rows: the template pixel `(i, j)` is compared with test pixel `(i + dr, j + dc)`.
    pub dr: i8,
    /// Columns.
    pub dc: i8,
}

/// The pixels of a test image above level 1, laid out once for the registration
/// search: first the *border* pixels (within `s` of an edge, which some shift moves
/// off the template), then the *interior* pixels grouped by level, highest level
/// first. An interior pixel lands on the template at every shift, at position
/// `p - (dr * cols + dc)`.
pub(crate) struct Foreground<'a> {
    positions: &'a [u16],
    n_border: usize,
    /// Interior pixels per level (index = level).
    counts: [u16; 17],
    cols: usize,
    rows: usize,
}

/// Fills `out` (at least `levels.len()` entries) with the layout of [`Foreground`]
/// for search radius `max_shift`: one pass counting the interior pixels of each
/// level and the border pixels, one placing them; both skip background eight
/// pixels at a time.
pub(crate) fn foreground<'a>(
    levels: &[u8],
    rows: usize,
    cols: usize,
    max_shift: u8,
    out: &'a mut [u16],
) -> Foreground<'a> {
    let s = usize::from(max_shift);
    let cols1 = cols.max(1);
    // Interior rows r0..r1 and columns c0..c1 (empty when the image is within 2s).
    let has_inner = rows.saturating_sub(s) > s && cols.saturating_sub(s) > s;
    let (r0, r1, c0, c1) = if has_inner {
        (s, rows.wrapping_sub(s), s, cols.wrapping_sub(s))
    } else {
        (0, 0, 0, 0)
    };
    let image = levels.get(..rows.wrapping_mul(cols)).unwrap_or(levels);
    // Pass 1: interior pixels per level, and the border's count.
    let mut counts = [0u16; 17];
    let mut n_border = 0usize;
    for (i, row) in image.chunks(cols1).enumerate() {
        let inner_row = (r0..r1).contains(&i);
        for_each_foreground(row, |j, l| match counts.get_mut(usize::from(l)) {
            Some(c) if inner_row && (c0..c1).contains(&j) => *c = c.wrapping_add(1),
            // Levels above 16 do not come out of quantization; they would go with
            // the border pixels, whose every term is computed exactly.
            _ => n_border = n_border.wrapping_add(1),
        });
    }
    // Start of each level's group: border pixels, then levels 16 down to 2.
    let mut next = [0usize; 17];
    let mut at = n_border;
    for l in (2..=16usize).rev() {
        if let (Some(n), Some(c)) = (next.get_mut(l), counts.get(l)) {
            *n = at;
            at = at.wrapping_add(usize::from(*c));
        }
    }
    let total = at;
    // Pass 2: place every position.
    let mut border_at = 0usize;
    let mut p0 = 0usize;
    for (i, row) in image.chunks(cols1).enumerate() {
        let inner_row = (r0..r1).contains(&i);
        for_each_foreground(row, |j, l| {
            let k = match next.get_mut(usize::from(l)) {
                Some(k) if inner_row && (c0..c1).contains(&j) => k,
                _ => &mut border_at,
            };
            if let Some(o) = out.get_mut(*k) {
                *o = p0.wrapping_add(j) as u16;
            }
            *k = k.wrapping_add(1);
        });
        p0 = p0.wrapping_add(cols1);
    }
    Foreground {
        positions: out.get(..total).unwrap_or(&[]),
        n_border,
        counts,
        cols,
        rows,
    }
}

/// Calls `f(j, level)` for every pixel of `row` above level 1, skipping eight
/// background pixels at a time.
#[inline]
fn for_each_foreground(row: &[u8], mut f: impl FnMut(usize, u8)) {
    const BACKGROUND: u64 = u64::from_le_bytes([1; 8]);
    let (words, tail) = row.as_chunks::<8>();
    for (w, word) in words.iter().enumerate() {
        if u64::from_le_bytes(*word) != BACKGROUND {
            for (k, &l) in word.iter().enumerate() {
                if l > 1 {
                    f(w.wrapping_mul(8).wrapping_add(k), l);
                }
            }
        }
    }
    let j0 = words.len().wrapping_mul(8);
    for (k, &l) in tail.iter().enumerate() {
        if l > 1 {
            f(j0.wrapping_add(k), l);
        }
    }
}

/// One template's side of the registration search: exact sums of the change from
/// the all-background score when test pixels of one level land on template pixels,
/// and a lower bound of one such change.
pub(crate) trait Deltas {
    /// `sum_k [term(q_k, l) - term(q_k, 1)]` over the template pixels `q_k = p_k - off`
    /// (`off = dr * cols + dc`; every `q_k` is inside the template; at most `2^15`
    /// positions).
    fn sum(&self, positions: &[u16], off: usize, l: u8) -> i64;
    /// `W` sums at once: element `w` is [`Deltas::sum`] with offset `off - w`, i.e.
    /// over the template pixels `p_k - off + w`, `W` neighbours in one row.
    fn sum_row<const W: usize>(&self, positions: &[u16], off: usize, l: u8) -> [i64; W] {
        core::array::from_fn(|w| self.sum(positions, off.wrapping_sub(w), l))
    }
    /// A number no larger than `term(q, l) - term(q, 1)` for any template pixel `q`.
    fn lower(&self, l: u8) -> i64;
}

/// Pixels scored between two bound checks.
const CHUNK: usize = 32;

/// The best `(score, shift)` of one template over the shifts of `max_shift`
/// (at most 3; larger radii search 3), exactly as scoring every shift in full and
/// keeping the first strictly lowest in the search order ((0, 0), then rows and
/// columns from -s to s) would give it.
///
/// Only the foreground changes the score against the all-background `base`. The
/// `2s + 1` shifts of one row `dr` are scored together in one pass over the
/// foreground (each pixel's `2s + 1` template neighbours are adjacent), and a row
/// is abandoned once none of its shifts can beat the best so far (branch and
/// bound). The bound is safe because it is monotone: a shift's running value is
/// `base + (border changes) + (changes of the interior pixels scored so far) +
/// (lower bounds of the interior pixels not yet scored)`. Replacing a pixel's
/// lower bound by its actual change never decreases it, so it never exceeds the
/// shift's final score, and once it reaches the best score of a shift earlier in
/// the search order this shift cannot be strictly lower. Row 0 is scored first
/// (it holds (0, 0), the first shift of the order) and compared in its place.
pub(crate) fn best_shift(
    fg: &Foreground<'_>,
    levels: &[u8],
    max_shift: u8,
    base: i64,
    d: &impl Deltas,
) -> (i64, Shift) {
    match max_shift {
        0 => search::<1>(fg, levels, base, d),
        1 => search::<3>(fg, levels, base, d),
        2 => search::<5>(fg, levels, base, d),
        _ => search::<7>(fg, levels, base, d),
    }
}

/// [`best_shift`] for `max_shift = (W - 1) / 2`.
fn search<const W: usize>(fg: &Foreground<'_>, levels: &[u8], base: i64, d: &impl Deltas) -> (i64, Shift) {
    let s = (W / 2) as i8;
    let (border, interior) = fg.positions.split_at(fg.n_border.min(fg.positions.len()));
    // The non-empty interior groups (level, lower bound, positions), and the
    // interior pixels' lower bounds, the same for every shift.
    let mut groups: [(u8, i64, &[u16]); 15] = [(0, 0, &[]); 15];
    let mut n_groups = 0usize;
    let mut start = base;
    let mut rest = interior;
    for l in (2..=16u8).rev() {
        let n = usize::from(fg.counts.get(usize::from(l)).copied().unwrap_or(0));
        if n == 0 {
            continue;
        }
        let (group, tail) = rest.split_at(n.min(rest.len()));
        rest = tail;
        let lower = d.lower(l);
        start = start.wrapping_add((group.len() as i64).wrapping_mul(lower));
        if let Some(g) = groups.get_mut(n_groups) {
            *g = (l, lower, group);
            n_groups = n_groups.wrapping_add(1);
        }
    }
    let groups = groups.get(..n_groups).unwrap_or(&[]);
    let cols = fg.cols as isize;
    let rows = fg.rows as isize;
    // The W shifts (dr, s - w) of row dr, w = 0..W; None once every one of them
    // has reached `threshold`.
    let row_scores = |dr: i8, threshold: i64| -> Option<[i64; W]> {
        let dr = isize::from(dr);
        let off = dr.wrapping_mul(cols).wrapping_add(isize::from(s)) as usize;
        let mut v = [start; W];
        for &p in border {
            let p = usize::from(p);
            let c = fg.cols.max(1);
            let (i, j) = (
                p.checked_div(c).unwrap_or(0) as isize,
                p.checked_rem(c).unwrap_or(0) as isize,
            );
            let l = levels.get(p).copied().unwrap_or(1);
            let ti = i.wrapping_sub(dr);
            if !(0..rows).contains(&ti) {
                continue;
            }
            for (w, vw) in v.iter_mut().enumerate() {
                let dc = isize::from(s).wrapping_sub(w as isize);
                let tj = j.wrapping_sub(dc);
                if (0..cols).contains(&tj) {
                    let q = ti.wrapping_mul(cols).wrapping_add(tj) as u16;
                    *vw = vw.wrapping_add(d.sum(&[q], 0, l));
                }
            }
        }
        let add = |v: &mut [i64; W], sums: [i64; W], bounds: i64| -> bool {
            let mut live = false;
            for (vw, sw) in v.iter_mut().zip(sums) {
                *vw = vw.wrapping_add(sw.wrapping_sub(bounds));
                live |= *vw < threshold;
            }
            live
        };
        for &(l, lower, group) in groups {
            let (chunks, tail) = group.as_chunks::<CHUNK>();
            let full = (CHUNK as i64).wrapping_mul(lower);
            for chunk in chunks {
                if !add(&mut v, d.sum_row::<W>(chunk, off, l), full) {
                    return None;
                }
            }
            if !tail.is_empty() {
                let bounds = (tail.len() as i64).wrapping_mul(lower);
                if !add(&mut v, d.sum_row::<W>(tail, off, l), bounds) {
                    return None;
                }
            }
        }
        // Every interior bound has been replaced: the values are exact scores.
        Some(v)
    };
    // (0, 0) is w = s of row 0.
    let row0 = row_scores(0, i64::MAX);
    let mut best = (
        row0.and_then(|r| r.get(usize::from(s as u8)).copied())
            .unwrap_or(i64::MAX),
        Shift::default(),
    );
    for dr in s.wrapping_neg()..=s {
        let scores = if dr == 0 { row0 } else { row_scores(dr, best.0) };
        let Some(scores) = scores else { continue };
        // Columns in search order: dc = -s..=s is w = 2s down to 0.
        for (w, &v) in scores.iter().enumerate().rev() {
            let dc = s.wrapping_sub(w as i8);
            if (dr, dc) != (0, 0) && v < best.0 {
                best = (v, Shift { dr, dc });
            }
        }
    }
    best
}

#[cfg(test)]
pub(crate) fn for_each_shifted(levels: &[u8], rows: usize, cols: usize, shift: Shift, mut f: impl FnMut(usize, u8)) {
    if shift == Shift::default() {
        for (p, &l) in levels.iter().take(rows.wrapping_mul(cols)).enumerate() {
            f(p, l);
        }
        return;
    }
    let dr = isize::from(shift.dr);
    let dc = isize::from(shift.dc);
    let mut p = 0usize;
    for i in 0..rows {
        let si = (i as isize).wrapping_add(dr);
        let src_row = if si >= 0 && (si as usize) < rows {
            let start = (si as usize).wrapping_mul(cols);
            levels.get(start..start.wrapping_add(cols))
        } else {
            None
        };
        for j in 0..cols {
            let sj = (j as isize).wrapping_add(dc);
            let l = match src_row {
                Some(row) if sj >= 0 => row.get(sj as usize).copied().unwrap_or(1),
                _ => 1,
            };
            f(p, l);
            p = p.wrapping_add(1);
        }
    }
}

/// The shifts searched for `max_shift = s`, in search order: (0, 0) first, then
/// rows and columns from -s to s. Ties keep the earlier shift. (The float
/// reference's order; [`best_shift`] keeps the same one.)
#[cfg(test)]
pub(crate) fn shifts(max_shift: u8) -> impl Iterator<Item = Shift> {
    let s = max_shift as i8;
    core::iter::once(Shift::default()).chain(
        (s.wrapping_neg()..=s)
            .flat_map(move |dr| (s.wrapping_neg()..=s).map(move |dc| Shift { dr, dc }))
            .filter(|sh| *sh != Shift::default()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_reads_neighbour_and_background() {
        let lv = [1u8, 2, 3, 4, 5, 6]; // 2 x 3
        let mut got = [0u8; 6];
        for_each_shifted(&lv, 2, 3, Shift { dr: 1, dc: -1 }, |p, l| got[p] = l);
        assert_eq!(got, [1, 4, 5, 1, 1, 1]);
        for_each_shifted(&lv, 2, 3, Shift::default(), |p, l| got[p] = l);
        assert_eq!(got, lv);
    }

    #[test]
    fn shift_order_starts_at_zero_and_covers_the_square() {
        let v: Vec<Shift> = shifts(2).collect();
        assert_eq!(v.len(), 25);
        assert_eq!(v[0], Shift::default());
        assert_eq!(v[1], Shift { dr: -2, dc: -2 });
        assert_eq!(shifts(0).count(), 1);
    }

    /// The straightforward search the branch and bound must reproduce: every shift
    /// scored in full (dense), in the documented order, the first strictly lowest kept.
    fn exhaustive(levels: &[u8], rows: usize, cols: usize, s: u8, score: impl Fn(&[u8]) -> i64) -> (i64, Shift) {
        let s = s as i8;
        let mut order = vec![Shift::default()];
        for dr in -s..=s {
            for dc in -s..=s {
                if (dr, dc) != (0, 0) {
                    order.push(Shift { dr, dc });
                }
            }
        }
        let mut best = (i64::MAX, Shift::default());
        for sh in order {
            let mut buf = vec![1u8; rows * cols];
            for_each_shifted(levels, rows, cols, sh, |p, l| buf[p] = l);
            let v = score(&buf);
            if v < best.0 {
                best = (v, sh);
            }
        }
        best
    }

    /// A test image: a blob of levels (the template's, moved by up to 3 pixels) plus
    /// noise at a random density, or all background.
    fn image(rng: &mut impl rand::Rng, rows: usize, cols: usize, n_levels: u8, blob: &[u8]) -> Vec<u8> {
        let (dr, dc) = (
            rng.random_range(-3i32..=3) as isize,
            rng.random_range(-3i32..=3) as isize,
        );
        let density = [0u32, 0, 5, 30, 70, 100][rng.random_range(0..6)];
        let mut lv = vec![1u8; rows * cols];
        for i in 0..rows {
            for j in 0..cols {
                let (si, sj) = (i as isize - dr, j as isize - dc);
                if si >= 0 && sj >= 0 && (si as usize) < rows && (sj as usize) < cols && rng.random_bool(0.8) {
                    lv[i * cols + j] = blob[si as usize * cols + sj as usize];
                }
                if rng.random_range(0..100) < density {
                    lv[i * cols + j] = rng.random_range(1..=n_levels);
                }
            }
        }
        lv
    }

    /// A template blob: level 1 outside a random rectangle, random levels inside.
    fn blob(rng: &mut impl rand::Rng, rows: usize, cols: usize, n_levels: u8) -> Vec<u8> {
        let (r0, c0) = (rng.random_range(0..rows), rng.random_range(0..cols));
        let (r1, c1) = (rng.random_range(r0..rows), rng.random_range(c0..cols));
        (0..rows * cols)
            .map(|p| {
                let (i, j) = (p / cols, p % cols);
                if (r0..=r1).contains(&i) && (c0..=c1).contains(&j) {
                    rng.random_range(2..=n_levels)
                } else {
                    1
                }
            })
            .collect()
    }

    fn dims(rng: &mut impl rand::Rng) -> (usize, usize, u8) {
        (
            rng.random_range(1..=14),
            rng.random_range(1..=14),
            rng.random_range(2..=16),
        )
    }

    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(600))]

        #[test]
        fn mpm_search_equals_exhaustive(seed in any::<u64>(), s in 1u8..=3, wide in any::<bool>()) {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (rows, cols, nq) = dims(&mut rng);
            let px = rows * cols;
            // Small penalty ranges make ties between shifts common; the 2-byte case
            // sometimes has more rows than the palette scan covers.
            let range: i16 = [1, 3, 100, i16::MAX][rng.random_range(0..4)];
            let n_rows = if wide { [2usize, 300, 5000][rng.random_range(0..3)] } else { rng.random_range(1..=256) };
            let stored = if wide { n_rows } else { 256 };
            let mut palette = Vec::new();
            for _ in 0..stored {
                for l in 0..16u8 {
                    let v: i16 = if l < nq { rng.random_range(-range..=range) } else { 0 };
                    palette.extend(v.to_le_bytes());
                }
            }
            // Pixels of the blob take rows that favour their level: a matched shift exists.
            let b = blob(&mut rng, rows, cols, nq);
            let rows_of: Vec<usize> = (0..px).map(|_| rng.random_range(0..n_rows)).collect();
            // The background: a random row, or the most common one (the writer's choice).
            let background = if rng.random_bool(0.5) {
                rng.random_range(0..n_rows)
            } else {
                let mut counts = std::collections::HashMap::new();
                for &r in &rows_of {
                    *counts.entry(r).or_insert(0usize) += 1;
                }
                counts.into_iter().max_by_key(|&(r, c)| (c, std::cmp::Reverse(r))).map_or(0, |(r, _)| r)
            };
            let compact = crate::pack::template::build::Owned::new(&rows_of, background, wide);
            let lv = image(&mut rng, rows, cols, nq, &b);
            let base = i64::from(crate::mpm::tests::dense(&rows_of, &palette, &vec![1u8; px]));
            let lower = crate::mpm::lower_bounds(&palette, n_rows, nq);
            let mut table = crate::mpm::DeltaTable::new();
            let has_table = !wide && crate::mpm::delta_table(&palette, n_rows, nq, &mut table);
            let mut pos = vec![0u16; px];
            let fg = foreground(&lv, rows, cols, s, &mut pos);
            let want = exhaustive(&lv, rows, cols, s, |t| i64::from(crate::mpm::tests::dense(&rows_of, &palette, t)));
            // With the change table where it fits, and with the two-lookup path.
            for t in [has_table.then_some(&table), None] {
                let d = crate::mpm::MpmDeltas::new(compact.view(), &palette, &lower, t);
                prop_assert_eq!(best_shift(&fg, &lv, s, base, &d), want);
            }
        }

        #[test]
        fn qmse_search_equals_exhaustive(seed in any::<u64>(), s in 1u8..=3) {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (rows, cols, nq) = dims(&mut rng);
            let px = rows * cols;
            let f: u8 = rng.random_range(0..=11);
            let b = blob(&mut rng, rows, cols, nq);
            // Template values in the validated range [1 << f, nQ << f]: near the
            // blob's levels, or anywhere, or exactly integer levels (ties).
            let mode = rng.random_range(0..3);
            let means: Vec<u16> = b
                .iter()
                .map(|&l| {
                    let (lo, hi) = (1u32 << f, u32::from(nq) << f);
                    let t = match mode {
                        0 => (u32::from(l) << f).saturating_add(rng.random_range(0..=(1u32 << f) / 2)).min(hi),
                        1 => rng.random_range(lo..=hi),
                        _ => u32::from(rng.random_range(1..=nq)) << f,
                    };
                    t as u16
                })
                .collect();
            // One palette row per distinct mean; the background is the row of the
            // first pixel, whether or not it is the most common.
            let mut palette: Vec<u16> = means.clone();
            palette.sort_unstable();
            palette.dedup();
            let rows_of: Vec<usize> = means.iter().map(|m| palette.binary_search(m).unwrap()).collect();
            let bytes: Vec<u8> = palette.iter().flat_map(|v| v.to_le_bytes()).collect();
            let wide = palette.len() > 256 || rng.random_bool(0.3);
            let compact = crate::pack::template::build::Owned::new(&rows_of, rows_of[0], wide);
            let lv = image(&mut rng, rows, cols, nq, &b);
            let base = crate::qmse::tests::dense(&means, &vec![1u8; px], f);
            let d = crate::qmse::QmseDeltas::new(compact.view(), &bytes, f, nq);
            let mut pos = vec![0u16; px];
            let fg = foreground(&lv, rows, cols, s, &mut pos);
            let got = best_shift(&fg, &lv, s, base, &d);
            let want = exhaustive(&lv, rows, cols, s, |t| crate::qmse::tests::dense(&means, t, f));
            prop_assert_eq!(got, want);
        }
    }

    #[test]
    fn all_background_image_keeps_the_zero_shift() {
        // Every shift scores the base: the tie goes to (0, 0).
        let (rows, cols) = (6, 7);
        let means: Vec<u16> = (0..42u16).map(|k| (k % 4 + 1) << 11).collect();
        let palette: Vec<u8> = [1u16, 2, 3, 4].iter().flat_map(|v| (v << 11).to_le_bytes()).collect();
        let rows_of: Vec<usize> = (0..42).map(|k| k % 4).collect();
        let compact = crate::pack::template::build::Owned::new(&rows_of, 0, false);
        let lv = vec![1u8; 42];
        let mut pos = vec![0u16; 42];
        let fg = foreground(&lv, rows, cols, 2, &mut pos);
        let base = crate::qmse::tests::dense(&means, &lv, 11);
        let d = crate::qmse::QmseDeltas::new(compact.view(), &palette, 11, 4);
        let got = best_shift(&fg, &lv, 2, base, &d);
        assert_eq!(got, (base, Shift::default()));
    }

    #[test]
    fn foreground_puts_border_first_then_levels_high_to_low() {
        // 5 x 5, s = 1: the interior is the 3 x 3 centre.
        let mut lv = vec![1u8; 25];
        lv[0] = 3; // border
        lv[6] = 2;
        lv[12] = 4;
        lv[18] = 2;
        lv[24] = 2; // border
        let mut pos = vec![0u16; 25];
        let fg = foreground(&lv, 5, 5, 1, &mut pos);
        assert_eq!(fg.positions, &[0, 24, 12, 6, 18]);
        assert_eq!(fg.n_border, 2);
        assert_eq!((fg.counts[2], fg.counts[3], fg.counts[4]), (2, 0, 1));
    }
}
