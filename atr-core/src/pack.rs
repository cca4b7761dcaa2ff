//! The template pack: a checked, zero-copy view over borrowed bytes.
//!
//! The byte layout is specified in `atr-core/PACK_FORMAT.md`. In short:
//!
//! ```text
//! offset  size  field
//! 0       4     magic "ATRP"
//! 4       2     format version, u16 LE (this core reads FORMAT_VERSION only)
//! 6       4     total length in bytes, u32 LE, CRC included
//! 10      4     header length H, u32 LE
//! 14      H     postcard-encoded [`Header`]
//! ...           table blobs (little-endian), at offsets the header gives
//! total-4 4     CRC-32/ISO-HDLC, u32 LE, over bytes [0, total-4)
//! ```
//!
//! [`Pack::from_bytes`] checks everything once: lengths, magic, version, CRC, the
//! header, every dimension against every blob length, and every table entry
//! (QMSE means inside `[1, nQ]`, MPM palette indices inside the palette). After
//! it returns `Ok`, no accessor and nothing in the per-image path can panic or read
//! out of bounds: the tables are read with `get` and a validated pack never misses.

use serde::{Deserialize, Serialize};

/// The four magic bytes a pack starts with.
pub const MAGIC: [u8; 4] = *b"ATRP";
/// The only pack format version this core reads.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes before the postcard header: magic, version, total length, header length.
pub const PREAMBLE_LEN: usize = 14;
/// Bytes of the trailing CRC.
pub const CRC_LEN: usize = 4;
/// Most classes a pack may hold.
pub const MAX_CLASSES: usize = 32;
/// Most pixels an image may have (rows x cols).
pub const MAX_PIXELS: usize = 1 << 16;
/// Largest QMSE fraction bits: `16 << 11` still fits a `u16`.
pub const MAX_QMSE_FRAC_BITS: u8 = 11;
/// Largest MPM fraction bits.
pub const MAX_MPM_FRAC_BITS: u8 = 15;
/// Penalties per MPM palette row, whatever nQ (levels above nQ hold 0).
pub const PALETTE_STRIDE: usize = 16;
/// Header flag: the pack holds QMSE templates.
pub const ALGO_QMSE: u8 = 1;
/// Header flag: the pack holds MPM penalty tables.
pub const ALGO_MPM: u8 = 2;

/// The CRC-32 the pack uses (CRC-32/ISO-HDLC, the zlib / PNG CRC).
pub static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Where a table blob lies in the pack: absolute byte offset and length.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Blob {
    /// Offset from the first byte of the pack.
    #[serde(with = "postcard::fixint::le")]
    pub offset: u32,
    /// Length in bytes (0 for an absent table).
    #[serde(with = "postcard::fixint::le")]
    pub len: u32,
}

/// The pack header (postcard encoding; `PACK_FORMAT.md` gives every field).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Header<'a> {
    /// Image rows (range).
    pub rows: u16,
    /// Image columns (cross-range).
    pub cols: u16,
    /// Pixel pitch in micrometres (provenance; the core does not use it).
    pub pitch_um: u32,
    /// Training elevation in millidegrees (provenance).
    pub train_el_mdeg: i32,
    /// Training azimuth step in millidegrees (provenance).
    pub az_step_mdeg: u32,
    /// Copies per training aspect (provenance).
    pub n_dups: u16,
    /// Quantization levels nQ, 2..=16.
    pub n_levels: u8,
    /// tau in centi-dB (provenance; the core uses `floor_q32`).
    pub tau_cdb: u32,
    /// `10^(-tau/20)` as U32.32, at most `1 << 32`.
    pub floor_q32: u64,
    /// Pose-bin size in millidegrees, 1..=360_000.
    pub bin_mdeg: u32,
    /// Number of bins, `ceil(360_000 / bin_mdeg)`.
    pub n_bins: u16,
    /// Class names, in class-index order.
    #[serde(borrow)]
    pub class_names: heapless::Vec<&'a str, MAX_CLASSES>,
    /// Which tables the pack holds: [`ALGO_QMSE`] | [`ALGO_MPM`].
    pub algorithms: u8,
    /// Fraction bits of the QMSE means (unsigned, `u16`).
    pub qmse_frac_bits: u8,
    /// Fraction bits of the MPM penalties (signed, `i16`).
    pub mpm_frac_bits: u8,
    /// Bytes per MPM palette index: 1 or 2.
    pub mpm_index_width: u8,
    /// Rows in the MPM penalty palette (each row: nQ `i16` penalties).
    pub mpm_palette_rows: u32,
    /// The MPM hedge v times 10^6 (provenance).
    pub mpm_hedge_e6: u32,
    /// Where the templates came from, e.g. "ig" or "sal" (provenance).
    #[serde(borrow)]
    pub source: &'a str,
    /// QMSE means: `n_bins x classes x pixels` `u16` LE.
    pub qmse: Blob,
    /// MPM palette indices: `n_bins x classes x pixels`, 1 or 2 bytes LE each.
    pub mpm_index: Blob,
    /// MPM palette: rows of [`PALETTE_STRIDE`] `i16` LE penalties (levels 1..=nQ,
    /// then zeros); 256 rows when the index width is 1, `mpm_palette_rows` when 2.
    pub mpm_palette: Blob,
    /// Per template (`n_bins x classes`), the QMSE score of an all-level-1 image,
    /// `i64` LE: `sum_p (2^f - T_p)^2`.
    pub qmse_base: Blob,
    /// Per template, the MPM score of an all-level-1 image, `i32` LE.
    pub mpm_base: Blob,
}

/// A table of the pack, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Table {
    /// The QMSE means.
    Qmse,
    /// The MPM palette indices.
    MpmIndex,
    /// The MPM penalty palette.
    MpmPalette,
    /// The QMSE all-background scores.
    QmseBase,
    /// The MPM all-background scores.
    MpmBase,
}

impl core::fmt::Display for Table {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Table::Qmse => "QMSE table",
            Table::MpmIndex => "MPM index table",
            Table::MpmPalette => "MPM palette",
            Table::QmseBase => "QMSE base scores",
            Table::MpmBase => "MPM base scores",
        })
    }
}

/// Why a byte string is not a valid pack. Each variant names the check that failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum PackError {
    /// Fewer bytes than the preamble, or than the total length it declares.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        found: usize,
    },
    /// The first four bytes are not "ATRP".
    BadMagic,
    /// A format version this core does not read (a newer writer, or an old one).
    UnsupportedVersion {
        /// Version in the pack.
        found: u16,
        /// The version this core reads.
        supported: u16,
    },
    /// The declared total length is smaller than a preamble plus CRC.
    BadTotalLength {
        /// Declared length.
        declared: u32,
    },
    /// More bytes than the declared total length ([`Pack::from_bytes`] only).
    TrailingBytes {
        /// Declared length.
        declared: usize,
        /// Bytes given.
        found: usize,
    },
    /// The CRC does not match: the pack is corrupted.
    BadCrc {
        /// CRC stored in the pack.
        stored: u32,
        /// CRC of the bytes.
        computed: u32,
    },
    /// The header does not decode (or its length field is wrong).
    BadHeader,
    /// Rows or columns zero, or more than [`MAX_PIXELS`] pixels.
    BadGeometry {
        /// Rows.
        rows: u16,
        /// Columns.
        cols: u16,
    },
    /// The pack holds no classes.
    NoClasses,
    /// A class name is empty.
    EmptyClassName {
        /// The class index.
        class: u8,
    },
    /// nQ outside 2..=16.
    BadLevels {
        /// nQ in the pack.
        n_levels: u8,
    },
    /// Bin size 0 or more than a turn.
    BadBinSize {
        /// Bin size in millidegrees.
        bin_mdeg: u32,
    },
    /// The bin count does not match the bin size.
    BinCountMismatch {
        /// `ceil(360 / bin)`.
        expected: u32,
        /// Bins in the pack.
        found: u16,
    },
    /// The floor ratio is above 1.0.
    BadFloor,
    /// No algorithm flag set, or an unknown one.
    BadAlgorithms {
        /// The flags.
        flags: u8,
    },
    /// A Q format or index width this core does not read.
    BadQFormat {
        /// The table.
        table: Table,
    },
    /// A blob lies outside the pack body or overlaps the header.
    BlobOutOfBounds {
        /// The table.
        table: Table,
    },
    /// A blob's length does not match the header's dimensions.
    BlobLength {
        /// The table.
        table: Table,
        /// Length the dimensions imply.
        expected: usize,
        /// Length in the header.
        found: usize,
    },
    /// A table entry outside its valid range.
    BadTableEntry {
        /// The table.
        table: Table,
        /// Entry index.
        index: usize,
    },
}

impl core::fmt::Display for PackError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            PackError::Truncated { needed, found } => {
                write!(f, "truncated pack: {found} bytes, expected {needed}")
            }
            PackError::BadMagic => write!(f, "not a template pack: magic is not \"ATRP\""),
            PackError::UnsupportedVersion { found, supported } => write!(
                f,
                "pack format version {found} is not supported (this core reads version {supported})"
            ),
            PackError::BadTotalLength { declared } => {
                write!(f, "pack declares a total length of {declared} bytes, too small")
            }
            PackError::TrailingBytes { declared, found } => {
                write!(f, "pack declares {declared} bytes but {found} were given")
            }
            PackError::BadCrc { stored, computed } => write!(
                f,
                "pack is corrupted: CRC-32 is {computed:#010x}, the pack says {stored:#010x}"
            ),
            PackError::BadHeader => write!(f, "pack header does not decode"),
            PackError::BadGeometry { rows, cols } => {
                write!(f, "pack geometry {rows} x {cols} is invalid (1..={MAX_PIXELS} pixels)")
            }
            PackError::NoClasses => write!(f, "pack holds no classes"),
            PackError::EmptyClassName { class } => write!(f, "class {class} has an empty name"),
            PackError::BadLevels { n_levels } => {
                write!(f, "nQ = {n_levels} is outside 2..=16")
            }
            PackError::BadBinSize { bin_mdeg } => {
                write!(f, "bin size {bin_mdeg} millidegrees is outside 1..=360000")
            }
            PackError::BinCountMismatch { expected, found } => {
                write!(f, "pack has {found} pose bins, its bin size implies {expected}")
            }
            PackError::BadFloor => write!(f, "quantization floor ratio is above 1"),
            PackError::BadAlgorithms { flags } => {
                write!(f, "algorithm flags {flags:#04x} are invalid (1 = QMSE, 2 = MPM)")
            }
            PackError::BadQFormat { table } => write!(f, "{table}: unsupported Q format or width"),
            PackError::BlobOutOfBounds { table } => write!(f, "{table} lies outside the pack body"),
            PackError::BlobLength { table, expected, found } => {
                write!(f, "{table} is {found} bytes, the pack's dimensions imply {expected}")
            }
            PackError::BadTableEntry { table, index } => {
                write!(f, "{table}: entry {index} is out of range")
            }
        }
    }
}

impl core::error::Error for PackError {}

/// Entry point for reading packs.
pub struct Pack;

impl Pack {
    /// Validates `bytes` as exactly one pack and returns a zero-copy view.
    ///
    /// ```
    /// use atr_core::{Pack, PackError};
    /// assert_eq!(Pack::from_bytes(b"ATRP").unwrap_err(), PackError::Truncated { needed: 18, found: 4 });
    /// assert_eq!(Pack::from_bytes(&[0u8; 64]).unwrap_err(), PackError::BadMagic);
    /// ```
    pub fn from_bytes(bytes: &[u8]) -> Result<PackView<'_>, PackError> {
        let (view, rest) = Self::take_from_bytes(bytes)?;
        if !rest.is_empty() {
            return Err(PackError::TrailingBytes {
                declared: view.bytes.len(),
                found: bytes.len(),
            });
        }
        Ok(view)
    }

    /// Validates the pack at the start of `bytes` (e.g. a flash partition) and
    /// returns the view and the bytes after it.
    pub fn take_from_bytes(bytes: &[u8]) -> Result<(PackView<'_>, &[u8]), PackError> {
        let min = PREAMBLE_LEN.wrapping_add(CRC_LEN);
        let pre = bytes.get(..PREAMBLE_LEN).ok_or(PackError::Truncated {
            needed: min,
            found: bytes.len(),
        })?;
        if pre.get(..4) != Some(&MAGIC[..]) {
            return Err(PackError::BadMagic);
        }
        let version = u16::from_le_bytes([byte(pre, 4), byte(pre, 5)]);
        if version != FORMAT_VERSION {
            return Err(PackError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let declared = le_u32(pre, 6);
        let total = declared as usize;
        if total < min {
            return Err(PackError::BadTotalLength { declared });
        }
        if bytes.len() < total {
            return Err(PackError::Truncated {
                needed: total,
                found: bytes.len(),
            });
        }
        let (pack, rest) = bytes.split_at_checked(total).ok_or(PackError::Truncated {
            needed: total,
            found: bytes.len(),
        })?;
        let body_end = total.wrapping_sub(CRC_LEN);
        let (body, crc_bytes) = pack.split_at_checked(body_end).ok_or(PackError::BadHeader)?;
        let stored = le_u32(crc_bytes, 0);
        let computed = CRC32.checksum(body);
        if stored != computed {
            return Err(PackError::BadCrc { stored, computed });
        }
        let header_len = le_u32(pre, 10) as usize;
        let header_end = PREAMBLE_LEN.checked_add(header_len).ok_or(PackError::BadHeader)?;
        let header_bytes = body.get(PREAMBLE_LEN..header_end).ok_or(PackError::BadHeader)?;
        let (header, extra): (Header<'_>, &[u8]) =
            postcard::take_from_bytes(header_bytes).map_err(|_| PackError::BadHeader)?;
        if !extra.is_empty() {
            return Err(PackError::BadHeader);
        }
        let view = PackView::check(header, pack, header_end, body_end)?;
        Ok((view, rest))
    }
}

fn byte(b: &[u8], i: usize) -> u8 {
    b.get(i).copied().unwrap_or(0)
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([
        byte(b, at),
        byte(b, at.wrapping_add(1)),
        byte(b, at.wrapping_add(2)),
        byte(b, at.wrapping_add(3)),
    ])
}

/// A validated pack: the header and its tables, borrowed from the pack bytes.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PackView<'a> {
    header: Header<'a>,
    bytes: &'a [u8],
    qmse: &'a [u8],
    mpm_index: &'a [u8],
    mpm_palette: &'a [u8],
    qmse_base: &'a [u8],
    mpm_base: &'a [u8],
    pixels: usize,
}

impl<'a> PackView<'a> {
    fn check(header: Header<'a>, pack: &'a [u8], body_start: usize, body_end: usize) -> Result<Self, PackError> {
        let h = &header;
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
        let cells = templates.checked_mul(pixels);
        let blob = |table: Table, b: Blob, expected: Option<usize>| -> Result<&'a [u8], PackError> {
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
            if start < body_start || end > body_end {
                return Err(PackError::BlobOutOfBounds { table });
            }
            pack.get(start..end).ok_or(PackError::BlobOutOfBounds { table })
        };

        let (qmse, qmse_base) = if h.algorithms & ALGO_QMSE != 0 {
            if h.qmse_frac_bits > MAX_QMSE_FRAC_BITS {
                return Err(PackError::BadQFormat { table: Table::Qmse });
            }
            let t = blob(Table::Qmse, h.qmse, cells.and_then(|c| c.checked_mul(2)))?;
            let bases = blob(Table::QmseBase, h.qmse_base, templates.checked_mul(8))?;
            let lo = 1u16 << h.qmse_frac_bits;
            let hi = u16::from(h.n_levels) << h.qmse_frac_bits;
            for (k, (tmpl, base)) in t
                .chunks_exact(pixels.wrapping_mul(2))
                .zip(bases.chunks_exact(8))
                .enumerate()
            {
                let mut sum: i64 = 0;
                for (i, v) in tmpl.chunks_exact(2).enumerate() {
                    let v = u16::from_le_bytes([byte(v, 0), byte(v, 1)]);
                    if v < lo || v > hi {
                        let index = k.wrapping_mul(pixels).wrapping_add(i);
                        return Err(PackError::BadTableEntry {
                            table: Table::Qmse,
                            index,
                        });
                    }
                    let d = i64::from(lo).wrapping_sub(i64::from(v));
                    sum = sum.wrapping_add(d.wrapping_mul(d));
                }
                if i64::from_le_bytes(*base.first_chunk::<8>().unwrap_or(&[0; 8])) != sum {
                    return Err(PackError::BadTableEntry {
                        table: Table::QmseBase,
                        index: k,
                    });
                }
            }
            (t, bases)
        } else {
            (
                blob(Table::Qmse, h.qmse, Some(0))?,
                blob(Table::QmseBase, h.qmse_base, Some(0))?,
            )
        };

        let (mpm_index, mpm_palette, mpm_base) = if h.algorithms & ALGO_MPM != 0 {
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
            let stored_rows = if width == 1 { 256 } else { h.mpm_palette_rows as usize };
            let pal_len = stored_rows.checked_mul(PALETTE_STRIDE).and_then(|v| v.checked_mul(2));
            let palette = blob(Table::MpmPalette, h.mpm_palette, pal_len)?;
            let index = blob(Table::MpmIndex, h.mpm_index, cells.and_then(|c| c.checked_mul(width)))?;
            let bases = blob(Table::MpmBase, h.mpm_base, templates.checked_mul(4))?;
            let n_rows = h.mpm_palette_rows as usize;
            let (words, _) = palette.as_chunks::<2>();
            let per_template = pixels.wrapping_mul(width);
            for (k, (tmpl, base)) in index.chunks_exact(per_template).zip(bases.chunks_exact(4)).enumerate() {
                let mut sum: i32 = 0;
                for (i, chunk) in tmpl.chunks_exact(width).enumerate() {
                    let idx = if width == 1 {
                        usize::from(byte(chunk, 0))
                    } else {
                        usize::from(u16::from_le_bytes([byte(chunk, 0), byte(chunk, 1)]))
                    };
                    if idx >= n_rows {
                        let index = k.wrapping_mul(pixels).wrapping_add(i);
                        return Err(PackError::BadTableEntry {
                            table: Table::MpmIndex,
                            index,
                        });
                    }
                    let level1 = words.get(idx.wrapping_mul(PALETTE_STRIDE)).copied().unwrap_or([0; 2]);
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
            (index, palette, bases)
        } else {
            (
                blob(Table::MpmIndex, h.mpm_index, Some(0))?,
                blob(Table::MpmPalette, h.mpm_palette, Some(0))?,
                blob(Table::MpmBase, h.mpm_base, Some(0))?,
            )
        };

        Ok(Self {
            header,
            bytes: pack,
            qmse,
            mpm_index,
            mpm_palette,
            qmse_base,
            mpm_base,
            pixels,
        })
    }

    /// The decoded header.
    pub fn header(&self) -> &Header<'a> {
        &self.header
    }
    /// The pack's bytes (exactly the declared total length).
    pub fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }
    /// Image rows.
    pub fn rows(&self) -> usize {
        usize::from(self.header.rows)
    }
    /// Image columns.
    pub fn cols(&self) -> usize {
        usize::from(self.header.cols)
    }
    /// Pixels per image.
    pub fn pixels(&self) -> usize {
        self.pixels
    }
    /// Number of classes.
    pub fn n_classes(&self) -> usize {
        self.header.class_names.len()
    }
    /// Name of class `i`, if it exists.
    pub fn class_name(&self, i: usize) -> Option<&'a str> {
        self.header.class_names.get(i).copied()
    }
    /// Quantization levels nQ.
    pub fn n_levels(&self) -> u8 {
        self.header.n_levels
    }
    /// Number of pose bins.
    pub fn n_bins(&self) -> usize {
        usize::from(self.header.n_bins)
    }
    /// Whether the pack holds QMSE templates.
    pub fn has_qmse(&self) -> bool {
        self.header.algorithms & ALGO_QMSE != 0
    }
    /// Whether the pack holds MPM penalty tables.
    pub fn has_mpm(&self) -> bool {
        self.header.algorithms & ALGO_MPM != 0
    }
    /// The QMSE means of `(bin, class)`: `pixels` `u16` LE (empty if absent).
    pub(crate) fn qmse_template(&self, bin: usize, class: usize) -> &'a [u8] {
        let start = self
            .template_index(bin, class)
            .wrapping_mul(self.pixels)
            .wrapping_mul(2);
        self.qmse
            .get(start..start.wrapping_add(self.pixels.wrapping_mul(2)))
            .unwrap_or(&[])
    }
    /// The MPM palette indices of `(bin, class)` (empty if absent).
    pub(crate) fn mpm_indices(&self, bin: usize, class: usize) -> &'a [u8] {
        let w = usize::from(self.header.mpm_index_width);
        let start = self
            .template_index(bin, class)
            .wrapping_mul(self.pixels)
            .wrapping_mul(w);
        self.mpm_index
            .get(start..start.wrapping_add(self.pixels.wrapping_mul(w)))
            .unwrap_or(&[])
    }
    /// The MPM palette bytes.
    pub(crate) fn mpm_palette(&self) -> &'a [u8] {
        self.mpm_palette
    }
    /// The QMSE score of an all-level-1 image against `(bin, class)`.
    pub(crate) fn qmse_base(&self, bin: usize, class: usize) -> i64 {
        let at = self.template_index(bin, class).wrapping_mul(8);
        let b = self
            .qmse_base
            .get(at..at.wrapping_add(8))
            .and_then(|b| b.first_chunk::<8>());
        i64::from_le_bytes(*b.unwrap_or(&[0; 8]))
    }
    /// The MPM score of an all-level-1 image against `(bin, class)`.
    pub(crate) fn mpm_base(&self, bin: usize, class: usize) -> i32 {
        let at = self.template_index(bin, class).wrapping_mul(4);
        let b = self
            .mpm_base
            .get(at..at.wrapping_add(4))
            .and_then(|b| b.first_chunk::<4>());
        i32::from_le_bytes(*b.unwrap_or(&[0; 4]))
    }
    fn template_index(&self, bin: usize, class: usize) -> usize {
        bin.wrapping_mul(self.n_classes()).wrapping_add(class)
    }
}
