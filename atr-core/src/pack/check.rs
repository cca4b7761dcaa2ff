//! The checks [`Pack::take_from_bytes`](super::Pack::take_from_bytes) runs, one
//! function per part of the pack, in the order `PACK_FORMAT.md` lists them: the
//! preamble, the CRC, the header bytes, the header's fields, the QMSE tables, the
//! MPM tables. Each returns the first failure as its [`PackError`] variant.

use core::ops::Range;

use super::field::{self, Field};
use super::{ALGO_MPM, ALGO_QMSE, Blob, CRC32, FORMAT_VERSION, Header, MAGIC, MAX_MPM_FRAC_BITS, MAX_PIXELS};
use super::{MAX_QMSE_FRAC_BITS, PackError, Table};

/// The dimensions a valid header implies.
pub(super) struct Dims {
    /// Pixels per template.
    pub pixels: usize,
    /// Templates: bins x classes.
    pub templates: usize,
    /// Table cells, templates x pixels (`None` if it overflows `usize`).
    pub cells: Option<usize>,
}

/// Where blobs may lie: after the header, before the CRC.
pub(super) struct Body<'a> {
    /// The whole pack.
    pub pack: &'a [u8],
    /// The byte range blobs must fall inside.
    pub blobs: Range<usize>,
}

/// The QMSE tables of a checked pack (empty when absent).
pub(super) struct QmseTables<'a> {
    /// The means.
    pub means: &'a [u8],
    /// The all-background scores.
    pub bases: &'a [u8],
}

/// The MPM tables of a checked pack (empty when absent).
pub(super) struct MpmTables<'a> {
    /// The palette indices.
    pub index: &'a [u8],
    /// The penalty palette.
    pub palette: &'a [u8],
    /// The all-background scores.
    pub bases: &'a [u8],
}

/// Steps 1-4: length, magic, version and declared total length; splits `bytes`
/// into the pack and the bytes after it.
pub(super) fn preamble(bytes: &[u8]) -> Result<(&[u8], &[u8]), PackError> {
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
    bytes.split_at_checked(total).ok_or(PackError::Truncated {
        needed: total,
        found: bytes.len(),
    })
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
    // templates * pixels <= 65535 * 32 * 65536 < 2^37: checked for 32-bit targets.
    // bins * classes <= 65535 * 32 fits every usize >= 32 bits.
    let templates = usize::from(h.n_bins).wrapping_mul(h.class_names.len());
    Ok(Dims {
        pixels,
        templates,
        cells: templates.checked_mul(pixels),
    })
}

/// Step 8 for the QMSE tables: Q format, the means and the base scores (length,
/// position, every entry); both blobs empty when the pack holds no QMSE tables.
pub(super) fn qmse_tables<'a>(h: &Header<'_>, d: &Dims, body: &Body<'a>) -> Result<QmseTables<'a>, PackError> {
    if h.algorithms & ALGO_QMSE == 0 {
        return Ok(QmseTables {
            means: blob(body, Table::Qmse, h.qmse, Some(0))?,
            bases: blob(body, Table::QmseBase, h.qmse_base, Some(0))?,
        });
    }
    if h.qmse_frac_bits > MAX_QMSE_FRAC_BITS {
        return Err(PackError::BadQFormat { table: Table::Qmse });
    }
    let means_len = d.cells.and_then(|c| c.checked_mul(field::QMSE_MEAN_WIDTH));
    let means = blob(body, Table::Qmse, h.qmse, means_len)?;
    let base_len = d.templates.checked_mul(field::QMSE_BASE_WIDTH);
    let bases = blob(body, Table::QmseBase, h.qmse_base, base_len)?;
    let lo = 1u16 << h.qmse_frac_bits;
    let hi = u16::from(h.n_levels) << h.qmse_frac_bits;
    let per_template = d.pixels.wrapping_mul(field::QMSE_MEAN_WIDTH);
    for (k, (tmpl, base)) in means
        .chunks_exact(per_template)
        .zip(bases.chunks_exact(field::QMSE_BASE_WIDTH))
        .enumerate()
    {
        let mut sum: i64 = 0;
        for (i, v) in tmpl.chunks_exact(field::QMSE_MEAN_WIDTH).enumerate() {
            let v = u16::from_le_bytes([byte(v, 0), byte(v, 1)]);
            if v < lo || v > hi {
                let index = k.wrapping_mul(d.pixels).wrapping_add(i);
                return Err(PackError::BadTableEntry {
                    table: Table::Qmse,
                    index,
                });
            }
            let diff = i64::from(lo).wrapping_sub(i64::from(v));
            sum = sum.wrapping_add(diff.wrapping_mul(diff));
        }
        if i64::from_le_bytes(*base.first_chunk::<8>().unwrap_or(&[0; 8])) != sum {
            return Err(PackError::BadTableEntry {
                table: Table::QmseBase,
                index: k,
            });
        }
    }
    Ok(QmseTables { means, bases })
}

/// Step 8 for the MPM tables: index width, palette rows and Q format, the
/// palette, the indices and the base scores (length, position, every entry);
/// all three blobs empty when the pack holds no MPM tables.
pub(super) fn mpm_tables<'a>(h: &Header<'_>, d: &Dims, body: &Body<'a>) -> Result<MpmTables<'a>, PackError> {
    if h.algorithms & ALGO_MPM == 0 {
        return Ok(MpmTables {
            index: blob(body, Table::MpmIndex, h.mpm_index, Some(0))?,
            palette: blob(body, Table::MpmPalette, h.mpm_palette, Some(0))?,
            bases: blob(body, Table::MpmBase, h.mpm_base, Some(0))?,
        });
    }
    let width = usize::from(h.mpm_index_width);
    let rows_ok = match width {
        1 => (1..=256).contains(&h.mpm_palette_rows),
        2 => (1..=65_536).contains(&h.mpm_palette_rows),
        _ => false,
    };
    if !rows_ok {
        return Err(PackError::BadQFormat { table: Table::MpmIndex });
    }
    if h.mpm_frac_bits > MAX_MPM_FRAC_BITS {
        return Err(PackError::BadQFormat {
            table: Table::MpmPalette,
        });
    }
    // Rows have a fixed stride of 16 levels; a 1-byte index addresses a full
    // 256-row palette, so no index or level can fall outside it.
    let stored_rows = if width == 1 {
        field::PALETTE_ROWS_WIDTH_1
    } else {
        h.mpm_palette_rows as usize
    };
    let palette = blob(
        body,
        Table::MpmPalette,
        h.mpm_palette,
        stored_rows.checked_mul(field::PALETTE_ROW_LEN),
    )?;
    let index_len = d.cells.and_then(|c| c.checked_mul(width));
    let index = blob(body, Table::MpmIndex, h.mpm_index, index_len)?;
    let base_len = d.templates.checked_mul(field::MPM_BASE_WIDTH);
    let bases = blob(body, Table::MpmBase, h.mpm_base, base_len)?;
    let n_rows = h.mpm_palette_rows as usize;
    let (words, _) = palette.as_chunks::<{ field::PENALTY_WIDTH }>();
    let per_template = d.pixels.wrapping_mul(width);
    for (k, (tmpl, base)) in index
        .chunks_exact(per_template)
        .zip(bases.chunks_exact(field::MPM_BASE_WIDTH))
        .enumerate()
    {
        let mut sum: i32 = 0;
        for (i, chunk) in tmpl.chunks_exact(width).enumerate() {
            let idx = if width == 1 {
                usize::from(byte(chunk, 0))
            } else {
                usize::from(u16::from_le_bytes([byte(chunk, 0), byte(chunk, 1)]))
            };
            if idx >= n_rows {
                let index = k.wrapping_mul(d.pixels).wrapping_add(i);
                return Err(PackError::BadTableEntry {
                    table: Table::MpmIndex,
                    index,
                });
            }
            let level1 = words
                .get(idx.wrapping_mul(field::PALETTE_STRIDE))
                .copied()
                .unwrap_or([0; 2]);
            // At most 2^16 terms of an i16: the i32 sum cannot overflow.
            sum = sum.wrapping_add(i32::from(i16::from_le_bytes(level1)));
        }
        if i32::from_le_bytes(*base.first_chunk::<4>().unwrap_or(&[0; 4])) != sum {
            return Err(PackError::BadTableEntry {
                table: Table::MpmBase,
                index: k,
            });
        }
    }
    Ok(MpmTables { index, palette, bases })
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
