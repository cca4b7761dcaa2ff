//! The template pack: a checked, zero-copy view over borrowed bytes.
//!
//! The byte layout is specified in `atr-core/PACK_FORMAT.md` (format version 2);
//! the fixed part of it (the preamble's byte ranges, the table entries' widths) is
//! the one table in [`field`], which the reader here and atr-model's writer both use
//! and a test checks against the spec.
//!
//! Templates are compact: one palette of (QMSE mean, MPM penalty row) pairs serves
//! both algorithms, and each template stores the palette row of its background
//! once plus, for its foreground pixels only, a bitmap with a rank directory and
//! their rows, so any pixel is read in place in constant time.
//!
//! # Contract
//!
//! [`Pack::from_bytes`] (or [`Pack::take_from_bytes`]) checks everything once, in
//! the order `PACK_FORMAT.md` gives (`pack/check.rs` has one function per step):
//! lengths, magic, version, CRC, the header, every dimension against every blob
//! length, and every table entry (bitmaps, rank directories and starts consistent,
//! palette rows inside the palette, QMSE means inside `[1, nQ]`, the stored base
//! scores equal to their sums, the provenance UTF-8). The first failure is returned
//! as its [`PackError`] variant.
//!
//! **After it returns `Ok`, nothing can panic**: no accessor of [`PackView`] and
//! nothing in the per-image path ([`crate::classify()`]) panics or reads out of
//! bounds. The tables are read with `get`, and a validated pack never misses.

use serde::{Deserialize, Serialize};

use crate::classify::Algorithm;

mod check;
mod error;
pub mod field;
pub(crate) mod template;

pub use error::{PackError, Table};
pub use field::{CRC_LEN, PALETTE_STRIDE, PREAMBLE_LEN};
pub(crate) use template::Template;

/// The four magic bytes a pack starts with (at [`field::MAGIC`]).
pub const MAGIC: [u8; 4] = *b"ATRP";
/// The only pack format version this core reads.
pub const FORMAT_VERSION: u16 = 2;
/// Most classes a pack may hold.
pub const MAX_CLASSES: usize = 32;
/// Most pixels an image may have (rows x cols).
pub const MAX_PIXELS: usize = 1 << 16;
/// Largest QMSE fraction bits: `16 << 11` still fits a `u16`.
pub const MAX_QMSE_FRAC_BITS: u8 = 11;
/// Largest MPM fraction bits.
pub const MAX_MPM_FRAC_BITS: u8 = 15;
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

/// Number of blobs a pack's header locates, in header order (see [`Header::blobs`]).
pub const BLOBS: usize = 12;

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
    /// Copies per training aspect (provenance; the K of ig-speckle).
    pub n_dups: u16,
    /// Speckle looks averaged per training image (provenance; 0: no speckle, e.g. IG).
    pub sa: u32,
    /// Quadratic phase error of the training images in milliradians (provenance).
    pub qpe_mrad: i32,
    /// Base seed of the training images (provenance; 0 for noiseless sources).
    pub seed: u64,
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
    /// Bytes per palette index (foreground entries): 1 or 2.
    pub index_width: u8,
    /// Palette rows in use: distinct (QMSE mean, MPM penalty row) pairs.
    pub palette_rows: u32,
    /// The MPM hedge v times 10^6 (provenance).
    pub mpm_hedge_e6: u32,
    /// The in-library acceptance the rejection thresholds were calibrated for,
    /// times 10^6 (0: not calibrated; the thresholds are then all "never reject").
    pub accept_e6: u32,
    /// Where the templates came from, e.g. "ig" or "sal" (provenance).
    #[serde(borrow)]
    pub source: &'a str,
    /// Per template, the foreground bitmap: `ceil(P / 32)` `u32` LE words, bit
    /// `p % 32` of word `p / 32` set when pixel `p` differs from the background.
    pub mask: Blob,
    /// Per template, per mask word, `u16` LE: set bits in the template's earlier words.
    pub rank: Blob,
    /// `templates + 1` `u32` LE: where each template's entries start in `fg_index`.
    pub fg_start: Blob,
    /// The palette rows of the foreground pixels, template by template in pixel
    /// order, `index_width` bytes LE each.
    pub fg_index: Blob,
    /// Per template, `u16` LE: the palette row of its background pixels.
    pub background: Blob,
    /// QMSE means per palette row, `u16` LE (`palette_rows` entries).
    pub qmse_palette: Blob,
    /// MPM palette: rows of [`PALETTE_STRIDE`] `i16` LE penalties (levels 1..=nQ,
    /// then zeros); 256 rows when the index width is 1, `palette_rows` when 2.
    pub mpm_palette: Blob,
    /// Per template (`n_bins x classes`), the QMSE score of an all-level-1 image,
    /// `i64` LE: `sum_p (2^f - T_p)^2`.
    pub qmse_base: Blob,
    /// Per template, the MPM score of an all-level-1 image, `i32` LE.
    pub mpm_base: Blob,
    /// Per template, the QMSE rejection threshold, `i64` LE (`i64::MAX`: never reject).
    pub qmse_threshold: Blob,
    /// Per template, the MPM rejection threshold, `i32` LE (`i32::MAX`: never reject).
    pub mpm_threshold: Blob,
    /// UTF-8 text (JSON from host-gen) saying how the pack was made; may be empty.
    pub provenance: Blob,
}

impl Header<'_> {
    /// The blob references in header order (the order of [`BLOBS`] blobs the
    /// writer lays out).
    pub fn blobs(&self) -> [Blob; BLOBS] {
        [
            self.mask,
            self.rank,
            self.fg_start,
            self.fg_index,
            self.background,
            self.qmse_palette,
            self.mpm_palette,
            self.qmse_base,
            self.mpm_base,
            self.qmse_threshold,
            self.mpm_threshold,
            self.provenance,
        ]
    }
    /// Sets the blob references from an array in [`Header::blobs`] order.
    pub fn set_blobs(&mut self, b: [Blob; BLOBS]) {
        let [
            mask,
            rank,
            fg_start,
            fg_index,
            background,
            qmse_palette,
            mpm_palette,
            qmse_base,
            mpm_base,
            qmse_threshold,
            mpm_threshold,
            provenance,
        ] = b;
        self.mask = mask;
        self.rank = rank;
        self.fg_start = fg_start;
        self.fg_index = fg_index;
        self.background = background;
        self.qmse_palette = qmse_palette;
        self.mpm_palette = mpm_palette;
        self.qmse_base = qmse_base;
        self.mpm_base = mpm_base;
        self.qmse_threshold = qmse_threshold;
        self.mpm_threshold = mpm_threshold;
        self.provenance = provenance;
    }
}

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

    /// The total length the pack at the start of `bytes` declares, after the checks
    /// of its preamble (the first [`PREAMBLE_LEN`] bytes; `bytes` may end there):
    /// length, magic, version, and a declared length of at least a preamble plus CRC.
    /// Each failure is the error [`Pack::from_bytes`] returns for the same preamble.
    /// A reader of a file or a stream learns from it how many bytes to read, before it
    /// reads them.
    ///
    /// ```
    /// use atr_core::{Pack, PackError};
    /// // Magic, version 2, total length 4096, header length 0.
    /// let pre = b"ATRP\x02\x00\x00\x10\x00\x00\x00\x00\x00\x00";
    /// assert_eq!(Pack::declared_len(pre), Ok(4096));
    /// assert_eq!(Pack::from_bytes(pre).unwrap_err(), PackError::Truncated { needed: 4096, found: 14 });
    /// assert_eq!(Pack::declared_len(b"ATRP"), Err(PackError::Truncated { needed: 18, found: 4 }));
    /// assert_eq!(Pack::declared_len(&[0u8; 64]), Err(PackError::BadMagic));
    /// ```
    pub fn declared_len(bytes: &[u8]) -> Result<usize, PackError> {
        check::declared_len(bytes)
    }

    /// Validates the pack at the start of `bytes` (e.g. a flash partition) and
    /// returns the view and the bytes after it.
    pub fn take_from_bytes(bytes: &[u8]) -> Result<(PackView<'_>, &[u8]), PackError> {
        let (pack, rest) = check::preamble(bytes)?;
        check::crc(pack)?;
        let (header, body) = check::header(pack)?;
        let dims = check::dims(&header)?;
        let fg = check::foreground(&header, &dims, &body)?;
        let qmse = check::qmse_tables(&header, &dims, &body, &fg)?;
        let mpm = check::mpm_tables(&header, &dims, &body, &fg)?;
        let provenance = check::provenance(&header, &body)?;
        let view = PackView {
            header,
            bytes: pack,
            mask: fg.mask,
            rank: fg.rank,
            fg_start: fg.start,
            fg_index: fg.index,
            background: fg.background,
            qmse_palette: qmse.palette,
            mpm_palette: mpm.palette,
            qmse_base: qmse.bases,
            mpm_base: mpm.bases,
            qmse_threshold: qmse.thresholds,
            mpm_threshold: mpm.thresholds,
            provenance,
            pixels: dims.pixels,
            mask_words: dims.mask_words,
        };
        Ok((view, rest))
    }
}

/// A validated pack: the header and its tables, borrowed from the pack bytes.
/// Only [`Pack::from_bytes`] and [`Pack::take_from_bytes`] make one.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PackView<'a> {
    header: Header<'a>,
    bytes: &'a [u8],
    mask: &'a [u8],
    rank: &'a [u8],
    fg_start: &'a [u8],
    fg_index: &'a [u8],
    background: &'a [u8],
    qmse_palette: &'a [u8],
    mpm_palette: &'a [u8],
    qmse_base: &'a [u8],
    mpm_base: &'a [u8],
    qmse_threshold: &'a [u8],
    mpm_threshold: &'a [u8],
    provenance: &'a str,
    pixels: usize,
    mask_words: usize,
}

impl<'a> PackView<'a> {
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
    /// Whether the pack holds the tables of `algorithm`.
    pub fn has(&self, algorithm: Algorithm) -> bool {
        match algorithm {
            Algorithm::Qmse => self.has_qmse(),
            Algorithm::Mpm => self.has_mpm(),
        }
    }
    /// The MPM penalties of `pixel` in template `(bin, class)`: entry `l - 1` is the
    /// penalty of level `l` (signed, `mpm_frac_bits` fraction bits; lower is more
    /// likely; entries above nQ are 0). `None` when the pack has no MPM tables or an
    /// index is out of range. For viewers (`host-gen inspect --templates`).
    pub fn mpm_penalties(&self, bin: usize, class: usize, pixel: usize) -> Option<[i16; PALETTE_STRIDE]> {
        let row = self.palette_row(bin, class, pixel)?;
        if !self.has_mpm() {
            return None;
        }
        let mut out = [0i16; PALETTE_STRIDE];
        for (k, o) in out.iter_mut().enumerate().take(usize::from(self.n_levels())) {
            *o = read_u16(self.mpm_palette, row.wrapping_mul(PALETTE_STRIDE).wrapping_add(k)) as i16;
        }
        Some(out)
    }
    /// The provenance text (UTF-8, JSON from host-gen; empty if none was written).
    pub fn provenance(&self) -> &'a str {
        self.provenance
    }
    /// The rejection threshold of `(bin, class)` for `algorithm`: the decision is
    /// "unknown" when the declared class scores above it. `None`: never reject
    /// (the sentinel, or no such template or algorithm).
    pub fn threshold(&self, algorithm: Algorithm, bin: usize, class: usize) -> Option<i64> {
        if bin >= self.n_bins() || class >= self.n_classes() {
            return None;
        }
        let t = self.template_index(bin, class);
        match algorithm {
            Algorithm::Qmse => Some(read_i64(self.qmse_threshold, t)).filter(|&v| v != i64::MAX),
            Algorithm::Mpm => Some(read_i32(self.mpm_threshold, t))
                .filter(|&v| v != i32::MAX)
                .map(i64::from),
        }
        .filter(|_| self.has(algorithm))
    }
    /// Pixels of `(bin, class)` stored as foreground (differing from its background).
    pub fn foreground_pixels(&self, bin: usize, class: usize) -> usize {
        let t = self.template_index(bin, class);
        read_u32(self.fg_start, t.wrapping_add(1)).wrapping_sub(read_u32(self.fg_start, t)) as usize
    }
    /// The stored QMSE mean (U(16-f).f) of `pixel` in `(bin, class)`; `None` when
    /// out of range or the pack holds no QMSE tables.
    pub fn qmse_mean(&self, bin: usize, class: usize, pixel: usize) -> Option<u16> {
        let row = self.palette_row(bin, class, pixel)?;
        self.has_qmse().then(|| read_u16(self.qmse_palette, row))
    }
    /// The stored MPM penalty (Q(15-g).g) of level `level` (1..=nQ) at `pixel` in
    /// `(bin, class)`; `None` when out of range or the pack holds no MPM tables.
    pub fn mpm_penalty(&self, bin: usize, class: usize, pixel: usize, level: u8) -> Option<i16> {
        let row = self.palette_row(bin, class, pixel)?;
        if !self.has_mpm() || level == 0 || level > self.n_levels() {
            return None;
        }
        let k = row
            .wrapping_mul(PALETTE_STRIDE)
            .wrapping_add(usize::from(level).wrapping_sub(1));
        Some(read_u16(self.mpm_palette, k) as i16)
    }
    /// The palette row of `pixel` in `(bin, class)`, if all three exist.
    fn palette_row(&self, bin: usize, class: usize, pixel: usize) -> Option<usize> {
        (bin < self.n_bins() && class < self.n_classes() && pixel < self.pixels)
            .then(|| self.template(bin, class).row(pixel))
    }
    /// The compact template of `(bin, class)` (empty if out of range).
    pub(crate) fn template(&self, bin: usize, class: usize) -> Template<'a> {
        let t = self.template_index(bin, class);
        let words = self.mask_words;
        let slice = |b: &'a [u8], at: usize, len: usize| b.get(at..at.wrapping_add(len)).unwrap_or(&[]);
        let width = usize::from(self.header.index_width);
        let start = read_u32(self.fg_start, t) as usize;
        let end = read_u32(self.fg_start, t.wrapping_add(1)) as usize;
        Template {
            mask: slice(self.mask, t.wrapping_mul(words).wrapping_mul(4), words.wrapping_mul(4)),
            rank: slice(self.rank, t.wrapping_mul(words).wrapping_mul(2), words.wrapping_mul(2)),
            index: self
                .fg_index
                .get(start.wrapping_mul(width)..end.wrapping_mul(width))
                .unwrap_or(&[]),
            wide: width == 2,
            background: usize::from(read_u16(self.background, t)),
        }
    }
    /// The QMSE means of the palette rows, `u16` LE.
    pub(crate) fn qmse_palette(&self) -> &'a [u8] {
        self.qmse_palette
    }
    /// The MPM palette bytes.
    pub(crate) fn mpm_palette(&self) -> &'a [u8] {
        self.mpm_palette
    }
    /// The QMSE score of an all-level-1 image against `(bin, class)`.
    pub(crate) fn qmse_base(&self, bin: usize, class: usize) -> i64 {
        read_i64(self.qmse_base, self.template_index(bin, class))
    }
    /// The MPM score of an all-level-1 image against `(bin, class)`.
    pub(crate) fn mpm_base(&self, bin: usize, class: usize) -> i32 {
        read_i32(self.mpm_base, self.template_index(bin, class))
    }
    fn template_index(&self, bin: usize, class: usize) -> usize {
        bin.wrapping_mul(self.n_classes()).wrapping_add(class)
    }
}

/// Entry `i` of a table of `N`-byte little-endian entries (zeros past the end).
fn entry<const N: usize>(b: &[u8], i: usize) -> [u8; N] {
    let at = i.wrapping_mul(N);
    b.get(at..at.wrapping_add(N))
        .and_then(|s| s.first_chunk::<N>())
        .copied()
        .unwrap_or([0; N])
}

pub(crate) fn read_u16(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes(entry(b, i))
}

pub(crate) fn read_u32(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes(entry(b, i))
}

pub(crate) fn read_i32(b: &[u8], i: usize) -> i32 {
    i32::from_le_bytes(entry(b, i))
}

pub(crate) fn read_i64(b: &[u8], i: usize) -> i64 {
    i64::from_le_bytes(entry(b, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-pixel accessors read what the classifier scores: their sums over an
    /// all-level-1 image are the stored base scores (which the checks validated),
    /// for a 2-byte-index pack (nq8) and a 1-byte one (nq4).
    #[test]
    fn pixel_accessors_sum_to_the_stored_base_scores() {
        for bytes in [
            &include_bytes!("../../../tests/golden/nq8_15x15.atrpack")[..],
            &include_bytes!("../../../tests/golden/nq4_21x21.atrpack")[..],
        ] {
            let p = Pack::from_bytes(bytes).unwrap();
            let one = 1i64 << p.header().qmse_frac_bits;
            for bin in 0..p.n_bins() {
                for class in 0..p.n_classes() {
                    let q: i64 = (0..p.pixels())
                        .map(|px| (one - i64::from(p.qmse_mean(bin, class, px).unwrap())).pow(2))
                        .sum();
                    assert_eq!(q, p.qmse_base(bin, class));
                    let m: i32 = (0..p.pixels())
                        .map(|px| i32::from(p.mpm_penalties(bin, class, px).unwrap()[0]))
                        .sum();
                    assert_eq!(m, p.mpm_base(bin, class));
                    let row = p.mpm_penalties(bin, class, 0).unwrap();
                    assert!(row[usize::from(p.n_levels())..].iter().all(|&v| v == 0));
                }
            }
            assert_eq!(p.qmse_mean(p.n_bins(), 0, 0), None);
            assert_eq!(p.qmse_mean(0, p.n_classes(), 0), None);
            assert_eq!(p.mpm_penalties(0, 0, p.pixels()), None);
        }
    }
}
