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

/// Writes the test levels shifted by `shift` into `out` (same size): `out(i, j) =
/// levels(i + dr, j + dc)`, 1 outside the image. Row copies, so a shift costs about
/// one memcpy of the image; the scorers then run their unshifted loops.
pub(crate) fn shift_levels(levels: &[u8], rows: usize, cols: usize, shift: Shift, out: &mut [u8]) {
    let dr = isize::from(shift.dr);
    let dc = isize::from(shift.dc);
    let cols_i = cols as isize;
    for (i, out_row) in out.chunks_mut(cols.max(1)).take(rows).enumerate() {
        out_row.fill(1);
        let si = (i as isize).wrapping_add(dr);
        if si < 0 || si as usize >= rows {
            continue;
        }
        let start = (si as usize).wrapping_mul(cols);
        let Some(src) = levels.get(start..start.wrapping_add(cols)) else {
            continue;
        };
        // Destination columns j with 0 <= j + dc < cols.
        let j0 = dc.wrapping_neg().clamp(0, cols_i) as usize;
        let j1 = cols_i.wrapping_sub(dc).clamp(0, cols_i) as usize;
        if j0 >= j1 {
            continue;
        }
        let s0 = (j0 as isize).wrapping_add(dc) as usize;
        let len = j1.wrapping_sub(j0);
        if let (Some(d), Some(s)) = (out_row.get_mut(j0..j1), src.get(s0..s0.wrapping_add(len))) {
            d.copy_from_slice(s);
        }
    }
}

/// Calls `f(p, level)` for every template pixel `p` (row-major) with the test
/// level at `p` shifted by `shift`; outside the image the level is 1 (the float
/// reference's form of [`shift_levels`], kept here as its test oracle).
#[cfg(test)]
fn for_each_shifted(levels: &[u8], rows: usize, cols: usize, shift: Shift, mut f: impl FnMut(usize, u8)) {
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
/// rows and columns from -s to s. Ties keep the earlier shift.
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
    fn shift_levels_matches_for_each_shifted() {
        let lv: Vec<u8> = (0..35u8).map(|v| v % 7 + 1).collect(); // 5 x 7
        for dr in -3i8..=3 {
            for dc in -3i8..=3 {
                let sh = Shift { dr, dc };
                let mut a = vec![0u8; 35];
                shift_levels(&lv, 5, 7, sh, &mut a);
                let mut b = vec![0u8; 35];
                for_each_shifted(&lv, 5, 7, sh, |p, l| b[p] = l);
                assert_eq!(a, b, "shift {dr},{dc}");
            }
        }
    }

    #[test]
    fn shift_order_starts_at_zero_and_covers_the_square() {
        let v: Vec<Shift> = shifts(2).collect();
        assert_eq!(v.len(), 25);
        assert_eq!(v[0], Shift::default());
        assert_eq!(v[1], Shift { dr: -2, dc: -2 });
        assert_eq!(shifts(0).count(), 1);
    }
}
