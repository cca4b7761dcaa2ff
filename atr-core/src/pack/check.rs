//! The checks [`Pack::take_from_bytes`](super::Pack::take_from_bytes) runs, one
//! function per part of the pack, in the order `PACK_FORMAT.md` lists them: the
//! preamble, the CRC, the header bytes, the header's fields, the compact
//! templates, the QMSE tables, the MPM tables, the provenance. Each returns the first failure as its [`PackError`] variant.

use core::ops::Range;

use super::field::{self, Field};
use super::{ALGO_MPM, ALGO_QMSE, Blob, CRC32, FORMAT_VERSION, Header, MAGIC, MAX_MPM_FRAC_BITS, MAX_PIXELS};
use super::{MAX_QMSE_FRAC_BITS, PackError, Table};

/// The dimensions a valid header implies.
pub(super) struct Dims {
    /// Pixels per template.
    pub pixels: usize,
    /// Foreground-mask words per template.
    pub mask_words: usize,
    /// Templates: bins x classes.
    pub templates: usize,
}

/// Where blobs may lie: after the header, before the CRC.
pub(super) struct Body<'a> {
    /// The whole pack.
    pub pack: &'a [u8],
    /// The byte range blobs must fall inside.
    pub blobs: Range<usize>,
}

/// The compact-template tables of a checked pack.
pub(super) struct Foreground<'a> {
    /// The foreground bitmaps.
    pub mask: &'a [u8],
    /// The rank directories.
    pub rank: &'a [u8],
    /// Where each template's foreground entries start.
    pub start: &'a [u8],
    /// The foreground entries' palette rows.
    pub index: &'a [u8],
    /// The templates' background rows.
    pub background: &'a [u8],
}

/// The QMSE tables of a checked pack (empty when absent).
pub(super) struct QmseTables<'a> {
    /// The means per palette row.
    pub palette: &'a [u8],
    /// The all-background scores.
    pub bases: &'a [u8],
    /// The rejection thresholds.
    pub thresholds: &'a [u8],
}

/// The MPM tables of a checked pack (empty when absent).
pub(super) struct MpmTables<'a> {
    /// The penalty palette.
    pub palette: &'a [u8],
    /// The all-background scores.
    pub bases: &'a [u8],
    /// The rejection thresholds.
    pub thresholds: &'a [u8],
}

/// Steps 1-4: length, magic, version and declared total length; splits `bytes`
/// into the pack and the bytes after it.
pub(super) fn preamble(bytes: &[u8]) -> Result<(&[u8], &[u8]), PackError> {
    let total = declared_len(bytes)?;
    bytes.split_at_checked(total).ok_or(PackError::Truncated {
        needed: total,
        found: bytes.len(),
    })
}

/// Steps 1-4 on the preamble alone (`bytes` may end after it): length, magic,
/// version and a declared total length of at least a preamble plus CRC, which it
/// returns.
pub(super) fn declared_len(bytes: &[u8]) -> Result<usize, PackError> {
    let pre = bytes.get(..field::PREAMBLE_LEN).ok_or(PackError::Truncated {
        needed: field::MIN_LEN,
        found: bytes.len(),
    })?;
    if pre.get(field::MAGIC) != Some(&MAGIC[..]) {
        return Err(PackError::BadMagic);
    }
    let version = u16::from_le_bytes(array(pre, field::VERSION));
    if version != FORMAT_VERSION {
        return Err(PackError::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let declared = u32::from_le_bytes(array(pre, field::TOTAL_LEN));
    let total = declared as usize;
    if total < field::MIN_LEN {
        return Err(PackError::BadTotalLength { declared });
    }
    Ok(total)
}

/// Step 5: the stored CRC against the CRC of everything before it.
pub(super) fn crc(pack: &[u8]) -> Result<(), PackError> {
    let at = field::crc(pack.len());
    let body = pack.get(..at.start).ok_or(PackError::BadHeader)?;
    let stored = u32::from_le_bytes(array(pack, at));
    let computed = CRC32.checksum(body);
    if stored != computed {
        return Err(PackError::BadCrc { stored, computed });
    }
    Ok(())
}

/// Step 6: the header decodes and fills exactly the header length; returns it and
/// the region the blobs must lie in.
pub(super) fn header(pack: &[u8]) -> Result<(Header<'_>, Body<'_>), PackError> {
    let header_len = u32::from_le_bytes(array(pack, field::HEADER_LEN)) as usize;
    let at = field::header(header_len);
    let body_end = field::crc(pack.len()).start;
    if at.end > body_end {
        // Runs into the CRC (or overflowed: `field::header` saturates).
        return Err(PackError::BadHeader);
    }
    let bytes = pack.get(at.clone()).ok_or(PackError::BadHeader)?;
    let (header, extra): (Header<'_>, &[u8]) = postcard::take_from_bytes(bytes).map_err(|_| PackError::BadHeader)?;
    if !extra.is_empty() {
        return Err(PackError::BadHeader);
    }
    Ok((
        header,
        Body {
            pack,
            blobs: at.end..body_end,
        },
    ))
}

/// Step 7: geometry, classes, levels, bins, floor and algorithm flags.
pub(super) fn dims(h: &Header<'_>) -> Result<Dims, PackError> {
    let (rows, cols) = (usize::from(h.rows), usize::from(h.cols));
    let pixels = rows.wrapping_mul(cols); // both < 2^16: no overflow in usize >= 32 bits
    if rows == 0 || cols == 0 || pixels > MAX_PIXELS {
        return Err(PackError::BadGeometry {
            rows: h.rows,
            cols: h.cols,
        });
    }
    if h.class_names.is_empty() {
        return Err(PackError::NoClasses);
    }
    if let Some(i) = h.class_names.iter().position(|n| n.is_empty()) {
        return Err(PackError::EmptyClassName { class: i as u8 });
    }
    if !(crate::quantize::MIN_LEVELS..=crate::quantize::MAX_LEVELS).contains(&h.n_levels) {
        return Err(PackError::BadLevels { n_levels: h.n_levels });
    }
    if h.bin_mdeg == 0 || h.bin_mdeg > crate::pose::FULL_TURN_MDEG {
        return Err(PackError::BadBinSize { bin_mdeg: h.bin_mdeg });
    }
    let expected_bins = crate::pose::bin_count(h.bin_mdeg);
    if u32::from(h.n_bins) != expected_bins {
        return Err(PackError::BinCountMismatch {
            expected: expected_bins,
            found: h.n_bins,
        });
    }
    if h.floor_q32 > 1 << 32 {
        return Err(PackError::BadFloor);
    }
    if h.algorithms == 0 || h.algorithms & !(ALGO_QMSE | ALGO_MPM) != 0 {
        return Err(PackError::BadAlgorithms { flags: h.algorithms });
    }
    // bins * classes <= 65535 * 32 fits every usize >= 32 bits.
    let templates = usize::from(h.n_bins).wrapping_mul(h.class_names.len());
    Ok(Dims {
        pixels,
        mask_words: pixels.div_ceil(field::MASK_WORD_BITS),
        templates,
    })
}

/// Step 8, the compact templates: index width and palette rows, then `mask`,
/// `rank`, `fg_start`, `background` and `fg_index` (length, then position), then
/// every entry: mask bits past the last pixel clear, rank entries equal to the
/// counts, starts from 0 advancing by each template's set bits, background and
/// foreground rows inside the palette.
pub(super) fn foreground<'a>(h: &Header<'_>, d: &Dims, body: &Body<'a>) -> Result<Foreground<'a>, PackError> {
    let width = usize::from(h.index_width);
    let rows_ok = match width {
        1 => (1..=256).contains(&h.palette_rows),
        2 => (1..=65_536).contains(&h.palette_rows),
        _ => false,
    };
    if !rows_ok {
        return Err(PackError::BadQFormat { table: Table::FgIndex });
    }
    let n_rows = h.palette_rows as usize;
    // templates * words <= 65535 * 32 * 2048 < 2^32: checked for 32-bit targets.
    let words = d.templates.checked_mul(d.mask_words);
    let mask = blob(
        body,
        Table::Mask,
        h.mask,
        words.and_then(|w| w.checked_mul(field::MASK_WORD_WIDTH)),
    )?;
    let rank = blob(
        body,
        Table::Rank,
        h.rank,
        words.and_then(|w| w.checked_mul(field::RANK_WIDTH)),
    )?;
    let n_starts = d.templates.checked_add(1);
    let start = blob(
        body,
        Table::FgStart,
        h.fg_start,
        n_starts.and_then(|n| n.checked_mul(field::FG_START_WIDTH)),
    )?;
    let background = blob(
        body,
        Table::Background,
        h.background,
        d.templates.checked_mul(field::BACKGROUND_WIDTH),
    )?;
    let n_entries = super::read_u32(start, d.templates) as usize;
    let index = blob(body, Table::FgIndex, h.fg_index, n_entries.checked_mul(width))?;
    let per_template = d.mask_words.wrapping_mul(field::MASK_WORD_WIDTH);
    // Bits of the last word past the last pixel (none when P is a multiple of 32).
    let used = d
        .pixels
        .wrapping_sub(d.mask_words.saturating_sub(1).wrapping_mul(field::MASK_WORD_BITS));
    let spare = if used >= field::MASK_WORD_BITS {
        0
    } else {
        !((1u32 << used).wrapping_sub(1))
    };
    let mut at = 0usize;
    if super::read_u32(start, 0) != 0 {
        return Err(PackError::BadTableEntry {
            table: Table::FgStart,
            index: 0,
        });
    }
    for (t, tmpl) in mask.chunks_exact(per_template).enumerate() {
        let (ws, _) = tmpl.as_chunks::<{ field::MASK_WORD_WIDTH }>();
        let mut count = 0usize;
        for (k, w) in ws.iter().enumerate() {
            let w = u32::from_le_bytes(*w);
            let entry = t.wrapping_mul(d.mask_words).wrapping_add(k);
            if k.wrapping_add(1) == d.mask_words && w & spare != 0 {
                return Err(PackError::BadTableEntry {
                    table: Table::Mask,
                    index: entry,
                });
            }
            if usize::from(super::read_u16(rank, entry)) != count {
                return Err(PackError::BadTableEntry {
                    table: Table::Rank,
                    index: entry,
                });
            }
            count = count.wrapping_add(w.count_ones() as usize);
        }
        at = at.wrapping_add(count);
        if super::read_u32(start, t.wrapping_add(1)) as usize != at {
            return Err(PackError::BadTableEntry {
                table: Table::FgStart,
                index: t.wrapping_add(1),
            });
        }
        if usize::from(super::read_u16(background, t)) >= n_rows {
            return Err(PackError::BadTableEntry {
                table: Table::Background,
                index: t,
            });
        }
    }
    for (i, chunk) in index.chunks_exact(width).enumerate() {
        let row = if width == 1 {
            usize::from(byte(chunk, 0))
        } else {
            usize::from(u16::from_le_bytes([byte(chunk, 0), byte(chunk, 1)]))
        };
        if row >= n_rows {
            return Err(PackError::BadTableEntry {
                table: Table::FgIndex,
                index: i,
            });
        }
    }
    Ok(Foreground {
        mask,
        rank,
        start,
        index,
        background,
    })
}

/// Calls `f(template, background count, foreground rows)` for every template of a
/// checked [`Foreground`]: the background pixels' count and row, and the palette
/// rows of its foreground entries.
fn each_template(
    d: &Dims,
    fg: &Foreground<'_>,
    width: usize,
    mut f: impl FnMut(usize, usize, usize, &[u8]) -> bool,
) -> bool {
    for t in 0..d.templates {
        let s = super::read_u32(fg.start, t) as usize;
        let e = super::read_u32(fg.start, t.wrapping_add(1)) as usize;
        let entries = fg
            .index
            .get(s.wrapping_mul(width)..e.wrapping_mul(width))
            .unwrap_or(&[]);
        let bg_count = d.pixels.saturating_sub(e.wrapping_sub(s));
        let bg_row = usize::from(super::read_u16(fg.background, t));
        if !f(t, bg_count, bg_row, entries) {
            return false;
        }
    }
    true
}

/// The palette row of an entry of `width` bytes.
fn row_of(chunk: &[u8], width: usize) -> usize {
    if width == 1 {
        usize::from(byte(chunk, 0))
    } else {
        usize::from(u16::from_le_bytes([byte(chunk, 0), byte(chunk, 1)]))
    }
}

/// Step 9, the QMSE tables: Q format, `qmse_palette`, `qmse_base` and
/// `qmse_threshold` (length, then position), then every entry: means in
/// `[1 << f, nQ << f]`, base scores equal to their sums; all three empty when the
/// pack holds no QMSE tables.
pub(super) fn qmse_tables<'a>(
    h: &Header<'_>,
    d: &Dims,
    body: &Body<'a>,
    fg: &Foreground<'_>,
) -> Result<QmseTables<'a>, PackError> {
    if h.algorithms & ALGO_QMSE == 0 {
        return Ok(QmseTables {
            palette: blob(body, Table::QmsePalette, h.qmse_palette, Some(0))?,
            bases: blob(body, Table::QmseBase, h.qmse_base, Some(0))?,
            thresholds: blob(body, Table::QmseThreshold, h.qmse_threshold, Some(0))?,
        });
    }
    if h.qmse_frac_bits > MAX_QMSE_FRAC_BITS {
        return Err(PackError::BadQFormat {
            table: Table::QmsePalette,
        });
    }
    let n_rows = h.palette_rows as usize;
    let palette = blob(
        body,
        Table::QmsePalette,
        h.qmse_palette,
        n_rows.checked_mul(field::QMSE_MEAN_WIDTH),
    )?;
    let bases = blob(
        body,
        Table::QmseBase,
        h.qmse_base,
        d.templates.checked_mul(field::QMSE_BASE_WIDTH),
    )?;
    let thresholds = blob(
        body,
        Table::QmseThreshold,
        h.qmse_threshold,
        d.templates.checked_mul(field::QMSE_THRESHOLD_WIDTH),
    )?;
    let lo = 1u16 << h.qmse_frac_bits;
    let hi = u16::from(h.n_levels) << h.qmse_frac_bits;
    let (means, _) = palette.as_chunks::<{ field::QMSE_MEAN_WIDTH }>();
    if let Some(index) = means.iter().position(|v| !(lo..=hi).contains(&u16::from_le_bytes(*v))) {
        return Err(PackError::BadTableEntry {
            table: Table::QmsePalette,
            index,
        });
    }
    // (lo - T)^2 < 2^30 per pixel, at most 2^16 pixels: no i64 overflow.
    let term = |row: usize| {
        let diff = i64::from(lo).wrapping_sub(i64::from(super::read_u16(palette, row)));
        diff.wrapping_mul(diff)
    };
    let width = usize::from(h.index_width);
    let mut bad = 0usize;
    let ok = each_template(d, fg, width, |t, bg_count, bg_row, entries| {
        let mut sum = (bg_count as i64).wrapping_mul(term(bg_row));
        for chunk in entries.chunks_exact(width) {
            sum = sum.wrapping_add(term(row_of(chunk, width)));
        }
        bad = t;
        super::read_i64(bases, t) == sum
    });
    if !ok {
        return Err(PackError::BadTableEntry {
            table: Table::QmseBase,
            index: bad,
        });
    }
    Ok(QmseTables {
        palette,
        bases,
        thresholds,
    })
}

/// Step 10, the MPM tables: Q format, `mpm_palette`, `mpm_base` and
/// `mpm_threshold` (length, then position), then the base scores equal to their
/// sums; all three empty when the pack holds no MPM tables.
pub(super) fn mpm_tables<'a>(
    h: &Header<'_>,
    d: &Dims,
    body: &Body<'a>,
    fg: &Foreground<'_>,
) -> Result<MpmTables<'a>, PackError> {
    if h.algorithms & ALGO_MPM == 0 {
        return Ok(MpmTables {
            palette: blob(body, Table::MpmPalette, h.mpm_palette, Some(0))?,
            bases: blob(body, Table::MpmBase, h.mpm_base, Some(0))?,
            thresholds: blob(body, Table::MpmThreshold, h.mpm_threshold, Some(0))?,
        });
    }
    if h.mpm_frac_bits > MAX_MPM_FRAC_BITS {
        return Err(PackError::BadQFormat {
            table: Table::MpmPalette,
        });
    }
    // Rows have a fixed stride of 16 levels; a 1-byte index addresses a full
    // 256-row palette, so no index or level can fall outside it.
    let width = usize::from(h.index_width);
    let stored_rows = if width == 1 {
        field::PALETTE_ROWS_WIDTH_1
    } else {
        h.palette_rows as usize
    };
    let palette = blob(
        body,
        Table::MpmPalette,
        h.mpm_palette,
        stored_rows.checked_mul(field::PALETTE_ROW_LEN),
    )?;
    let bases = blob(
        body,
        Table::MpmBase,
        h.mpm_base,
        d.templates.checked_mul(field::MPM_BASE_WIDTH),
    )?;
    let thresholds = blob(
        body,
        Table::MpmThreshold,
        h.mpm_threshold,
        d.templates.checked_mul(field::MPM_THRESHOLD_WIDTH),
    )?;
    let level1 = |row: usize| i64::from(super::read_u16(palette, row.wrapping_mul(field::PALETTE_STRIDE)) as i16);
    let mut bad = 0usize;
    // At most 2^16 terms of an i16 per template: the i64 sums cannot overflow.
    let ok = each_template(d, fg, width, |t, bg_count, bg_row, entries| {
        let mut sum = (bg_count as i64).wrapping_mul(level1(bg_row));
        for chunk in entries.chunks_exact(width) {
            sum = sum.wrapping_add(level1(row_of(chunk, width)));
        }
        bad = t;
        i64::from(super::read_i32(bases, t)) == sum
    });
    if !ok {
        return Err(PackError::BadTableEntry {
            table: Table::MpmBase,
            index: bad,
        });
    }
    Ok(MpmTables {
        palette,
        bases,
        thresholds,
    })
}

/// Step 11: the provenance text lies in the body and is UTF-8.
pub(super) fn provenance<'a>(h: &Header<'_>, body: &Body<'a>) -> Result<&'a str, PackError> {
    let bytes = blob(body, Table::Provenance, h.provenance, Some(h.provenance.len as usize))?;
    core::str::from_utf8(bytes).map_err(|e| PackError::BadProvenance {
        valid_up_to: e.valid_up_to(),
    })
}

/// One blob: its length against `expected` (`None`: the dimensions overflow),
/// then its position inside the body.
fn blob<'a>(body: &Body<'a>, table: Table, b: Blob, expected: Option<usize>) -> Result<&'a [u8], PackError> {
    let expected = expected.ok_or(PackError::BlobLength {
        table,
        expected: usize::MAX,
        found: b.len as usize,
    })?;
    if b.len as usize != expected {
        return Err(PackError::BlobLength {
            table,
            expected,
            found: b.len as usize,
        });
    }
    if b.len == 0 {
        return Ok(&[]);
    }
    let start = b.offset as usize;
    let end = start
        .checked_add(b.len as usize)
        .ok_or(PackError::BlobOutOfBounds { table })?;
    if start < body.blobs.start || end > body.blobs.end {
        return Err(PackError::BlobOutOfBounds { table });
    }
    body.pack.get(start..end).ok_or(PackError::BlobOutOfBounds { table })
}

fn byte(b: &[u8], i: usize) -> u8 {
    b.get(i).copied().unwrap_or(0)
}

/// The bytes of `f` in `b` (zeros if `b` is too short, which the callers rule out).
fn array<const N: usize>(b: &[u8], f: Field) -> [u8; N] {
    b.get(f).and_then(|s| s.first_chunk::<N>()).copied().unwrap_or([0; N])
}
