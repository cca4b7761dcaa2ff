//! The template pack: a checked, zero-copy view over borrowed bytes.
//!
//! The byte layout is specified in `atr-core/PACK_FORMAT.md`; the fixed part of it
//! (the preamble's byte ranges, the table entries' widths) is the one table in
//! [`field`], which the reader here and atr-model's writer both use and a test
//! checks against the spec.
//!
//! # Contract
//!
//! [`Pack::from_bytes`] (or [`Pack::take_from_bytes`]) checks everything once, in
//! the order `PACK_FORMAT.md` gives (`pack/check.rs` has one function per step):
//! lengths, magic, version, CRC, the header, every dimension against every blob
//! length, and every table entry (QMSE means inside `[1, nQ]`, MPM palette indices inside the
//! palette, the stored base scores equal to their sums). The first failure is
//! returned as its [`PackError`] variant.
//!
//! **After it returns `Ok`, nothing can panic**: no accessor of [`PackView`] and
//! nothing in the per-image path ([`crate::classify()`]) panics or reads out of
//! bounds. The tables are read with `get`, and a validated pack never misses.

use serde::{Deserialize, Serialize};

mod check;
mod error;
pub mod field;

pub use error::{PackError, Table};
pub use field::{CRC_LEN, PALETTE_STRIDE, PREAMBLE_LEN};

/// The four magic bytes a pack starts with (at [`field::MAGIC`]).
pub const MAGIC: [u8; 4] = *b"ATRP";
/// The only pack format version this core reads.
pub const FORMAT_VERSION: u16 = 1;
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
        let (pack, rest) = check::preamble(bytes)?;
        check::crc(pack)?;
        let (header, body) = check::header(pack)?;
        let dims = check::dims(&header)?;
        let qmse = check::qmse_tables(&header, &dims, &body)?;
        let mpm = check::mpm_tables(&header, &dims, &body)?;
        let view = PackView {
            header,
            bytes: pack,
            qmse: qmse.means,
            mpm_index: mpm.index,
            mpm_palette: mpm.palette,
            qmse_base: qmse.bases,
            mpm_base: mpm.bases,
            pixels: dims.pixels,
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
    qmse: &'a [u8],
    mpm_index: &'a [u8],
    mpm_palette: &'a [u8],
    qmse_base: &'a [u8],
    mpm_base: &'a [u8],
    pixels: usize,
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
    /// The QMSE mean level of `pixel` in template `(bin, class)`, unsigned with
    /// `qmse_frac_bits` fraction bits (level `L` is `L << qmse_frac_bits`); `None`
    /// when the pack has no QMSE table or an index is out of range. For viewers
    /// (`host-gen inspect --templates`); the classifier reads the table directly.
    pub fn qmse_mean(&self, bin: usize, class: usize, pixel: usize) -> Option<u16> {
        if bin >= self.n_bins() || class >= self.n_classes() || pixel >= self.pixels {
            return None;
        }
        let at = pixel.checked_mul(2)?;
        let b = self.qmse_template(bin, class).get(at..)?.first_chunk::<2>()?;
        Some(u16::from_le_bytes(*b))
    }
    /// The MPM penalties of `pixel` in template `(bin, class)`: entry `l - 1` is the
    /// penalty of level `l` (signed, `mpm_frac_bits` fraction bits; lower is more
    /// likely; entries above nQ are 0). `None` when the pack has no MPM tables or an
    /// index is out of range. For viewers; the classifier reads the tables directly.
    pub fn mpm_penalties(&self, bin: usize, class: usize, pixel: usize) -> Option<[i16; PALETTE_STRIDE]> {
        if bin >= self.n_bins() || class >= self.n_classes() || pixel >= self.pixels {
            return None;
        }
        let w = usize::from(self.header.mpm_index_width);
        let at = pixel.checked_mul(w)?;
        let idx = self.mpm_indices(bin, class).get(at..)?;
        let row = match w {
            1 => usize::from(*idx.first()?),
            _ => usize::from(u16::from_le_bytes(*idx.first_chunk::<2>()?)),
        };
        let start = row.checked_mul(field::PALETTE_ROW_LEN)?;
        let bytes = self
            .mpm_palette
            .get(start..)?
            .first_chunk::<{ field::PALETTE_ROW_LEN }>()?;
        let mut out = [0i16; PALETTE_STRIDE];
        for (o, b) in out.iter_mut().zip(bytes.as_chunks::<2>().0) {
            *o = i16::from_le_bytes(*b);
        }
        Some(out)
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
