//! The pack writer (host only): rounds trained f64 templates into the pack's Q
//! formats and assembles the bytes `PACK_FORMAT.md` specifies, at the offsets and
//! widths of [`atr_core::pack::field`] (the reader uses the same table).
//!
//! Rounding: QMSE means to nearest in U5.11 (means are k/N, so this is exact to
//! 2^-12); MPM penalties half away from zero in Q(15-f).f, with `f` the largest
//! fraction width (at most [`MAX_MPM_FRAC`]) at which the largest |penalty| still
//! fits; values beyond `i16` saturate and are counted in the report. The rounded
//! values are then stored compactly (format version 2): one palette of distinct
//! (mean, penalty row) pairs, and per template its background row plus the
//! foreground pixels' rows.

use std::collections::HashMap;

use crate::templates::Templates;
use atr_core::pack::field::{
    self, BLOB_ALIGN, PALETTE_ROW_LEN, PALETTE_ROWS_WIDTH_1, PALETTE_STRIDE, PENALTY_WIDTH, PREAMBLE_LEN,
};
use atr_core::pack::{ALGO_MPM, ALGO_QMSE, BLOBS, Blob, CRC32, FORMAT_VERSION, Header, MAGIC};

/// QMSE fraction bits written.
pub const QMSE_FRAC: u8 = 11;
/// Largest MPM fraction bits written.
pub const MAX_MPM_FRAC: u8 = 12;

/// Provenance and selection for a pack.
#[derive(Clone, Debug, PartialEq)]
pub struct PackMeta {
    /// Pixel pitch, metres.
    pub pitch_m: f64,
    /// Training elevation, degrees.
    pub train_el_deg: f64,
    /// Training azimuth step, degrees.
    pub az_step_deg: f64,
    /// Copies per training aspect.
    pub n_dups: u16,
    /// Speckle looks averaged per training image (0: no speckle, e.g. IG).
    pub sa: u32,
    /// Quadratic phase error of the training images, radians.
    pub qpe_rad: f64,
    /// Base seed of the training images (0 for noiseless sources).
    pub seed: u64,
    /// Template source ("ig", "sal", ...).
    pub source: String,
    /// Write QMSE templates.
    pub qmse: bool,
    /// Write MPM penalty tables.
    pub mpm: bool,
    /// Rejection thresholds (`None`: never reject).
    pub thresholds: Option<Thresholds>,
    /// The provenance text (UTF-8; JSON from host-gen), stored as is; may be empty.
    pub provenance: String,
}

impl Default for PackMeta {
    /// A pack of both algorithms, no speckle, no thresholds, no provenance.
    fn default() -> Self {
        Self {
            pitch_m: 0.2,
            train_el_deg: 17.0,
            az_step_deg: 2.0,
            n_dups: 1,
            sa: 0,
            qpe_rad: 0.0,
            seed: 0,
            source: String::new(),
            qmse: true,
            mpm: true,
            thresholds: None,
            provenance: String::new(),
        }
    }
}

/// Per-template rejection thresholds: the decision is "unknown" when the declared
/// class scores above its (bin, class) threshold. Indexed bin-major like the
/// templates (`bin * n_classes + class`); an empty vector means "never reject" for
/// that algorithm, as does the sentinel (`i64::MAX`, `i32::MAX`) in any entry.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Thresholds {
    /// The in-library acceptance the thresholds were calibrated for, times 10^6.
    pub accept_e6: u32,
    /// QMSE thresholds (score units of [`atr_core::qmse`]).
    pub qmse: Vec<i64>,
    /// MPM thresholds (score units of [`atr_core::mpm`]).
    pub mpm: Vec<i32>,
}

/// What writing did.
#[derive(Clone, Debug, PartialEq)]
pub struct WriteReport {
    /// Pack size in bytes.
    pub bytes: usize,
    /// MPM fraction bits chosen.
    pub mpm_frac_bits: u8,
    /// Distinct (QMSE mean, MPM penalty row) palette rows.
    pub palette_rows: usize,
    /// Palette index width in bytes.
    pub index_width: u8,
    /// Foreground pixels over all templates.
    pub foreground_pixels: usize,
    /// Largest |MPM penalty| before rounding.
    pub max_abs_penalty: f64,
    /// Entries that saturated (0 unless a penalty exceeds the i16 range at f = 0).
    pub saturated: usize,
}

/// Why a pack could not be written.
#[derive(Clone, Debug, PartialEq)]
pub enum WriteError {
    /// Neither algorithm selected.
    NoAlgorithm,
    /// More distinct palette rows than a 2-byte index addresses.
    PaletteTooLarge(usize),
    /// A template value is NaN or infinite.
    NonFinite,
    /// A value does not fit its header field.
    Field(&'static str),
    /// A threshold table's length is not the template count.
    Thresholds {
        /// The algorithm's name.
        algorithm: &'static str,
        /// Templates in the pack.
        expected: usize,
        /// Thresholds given.
        found: usize,
    },
}

impl std::fmt::Display for WriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WriteError::NoAlgorithm => write!(f, "no algorithm selected for the pack"),
            WriteError::PaletteTooLarge(n) => {
                write!(f, "{n} distinct template palette rows exceed 65536")
            }
            WriteError::NonFinite => write!(f, "a template value is not finite"),
            WriteError::Field(s) => write!(f, "{s} does not fit its pack field"),
            WriteError::Thresholds {
                algorithm,
                expected,
                found,
            } => write!(
                f,
                "{found} {algorithm} thresholds given, the pack has {expected} templates"
            ),
        }
    }
}

impl std::error::Error for WriteError {}

/// The MPM fraction bits for penalties up to `max_abs`.
fn mpm_frac(max_abs: f64) -> u8 {
    let mut frac = MAX_MPM_FRAC;
    while frac > 0 && (max_abs * f64::from(1u32 << frac)).round() > f64::from(i16::MAX) {
        frac -= 1;
    }
    frac
}

/// Builds the pack for `t`.
///
/// Every pixel's rounded values (its QMSE mean, its row of MPM penalties) form a
/// key; the distinct keys, in first-seen order, are the palette rows. Each
/// template's background is its most common row (ties: the lowest row), and only
/// the other pixels are stored, in the foreground bitmap and index list.
pub fn write_pack(t: &Templates, meta: &PackMeta) -> Result<(Vec<u8>, WriteReport), WriteError> {
    if !meta.qmse && !meta.mpm {
        return Err(WriteError::NoAlgorithm);
    }
    let nq = usize::from(t.cfg.n_levels);
    let px = t.cfg.pixels();
    let n_templates = t.n_bins * t.cfg.class_names.len();
    let mut report = WriteReport {
        bytes: 0,
        mpm_frac_bits: 0,
        palette_rows: 0,
        index_width: 0,
        foreground_pixels: 0,
        max_abs_penalty: 0.0,
        saturated: 0,
    };
    if meta.qmse && t.qmse.iter().any(|m| !m.is_finite()) {
        return Err(WriteError::NonFinite);
    }
    if meta.mpm && t.mpm.iter().any(|v| !v.is_finite()) {
        return Err(WriteError::NonFinite);
    }
    let max_abs = if meta.mpm {
        t.mpm.iter().fold(0.0f64, |a, v| a.max(v.abs()))
    } else {
        0.0
    };
    let frac = if meta.mpm { mpm_frac(max_abs) } else { 0 };
    let scale = f64::from(1u32 << frac);
    // The palette: key = (QMSE mean or 0, MPM penalties or none).
    type Key = (u16, Vec<i16>);
    let mut ids: HashMap<Key, u32> = HashMap::new();
    let mut keys: Vec<Key> = Vec::new();
    let mut rows_of: Vec<u32> = Vec::with_capacity(n_templates * px);
    for p in 0..n_templates * px {
        let mean = if meta.qmse {
            (t.qmse[p] * f64::from(1u32 << QMSE_FRAC))
                .round()
                .clamp(0.0, f64::from(u16::MAX)) as u16
        } else {
            0
        };
        let pens: Vec<i16> = if meta.mpm {
            t.mpm[p * nq..(p + 1) * nq]
                .iter()
                .map(|&v| {
                    let r = (v * scale).round();
                    if r > f64::from(i16::MAX) || r < f64::from(i16::MIN) {
                        report.saturated += 1;
                    }
                    r.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
                })
                .collect()
        } else {
            Vec::new()
        };
        let key = (mean, pens);
        let next = keys.len() as u32;
        let id = *ids.entry(key.clone()).or_insert_with(|| {
            keys.push(key);
            next
        });
        rows_of.push(id);
    }
    if keys.len() > 65_536 {
        return Err(WriteError::PaletteTooLarge(keys.len()));
    }
    let width: u8 = if keys.len() <= 256 { 1 } else { 2 };
    let n_rows = keys.len();

    // Compact templates.
    let words = px.div_ceil(field::MASK_WORD_BITS);
    let (mut mask, mut rank, mut fg_start, mut fg_index, mut background) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut n_fg = 0u32;
    fg_start.extend_from_slice(&n_fg.to_le_bytes());
    let mut counts = vec![0u32; n_rows];
    for tmpl in rows_of.chunks_exact(px) {
        counts.fill(0);
        for &r in tmpl {
            counts[r as usize] += 1;
        }
        // Most common row; ties to the lowest.
        let bg = (0..n_rows).rev().max_by_key(|&r| counts[r]).unwrap_or(0) as u32;
        background.extend_from_slice(&(bg as u16).to_le_bytes());
        let mut bits = vec![0u32; words];
        let mut in_template = 0u32;
        for (p, &r) in tmpl.iter().enumerate() {
            if r != bg {
                bits[p / field::MASK_WORD_BITS] |= 1 << (p % field::MASK_WORD_BITS);
                if width == 1 {
                    fg_index.push(r as u8);
                } else {
                    fg_index.extend_from_slice(&(r as u16).to_le_bytes());
                }
            }
        }
        for w in &bits {
            // Before the last word at most 65536 - 32 bits are set: fits a u16.
            rank.extend_from_slice(&(in_template as u16).to_le_bytes());
            mask.extend_from_slice(&w.to_le_bytes());
            in_template += w.count_ones();
        }
        n_fg += in_template;
        fg_start.extend_from_slice(&n_fg.to_le_bytes());
    }
    report.foreground_pixels = n_fg as usize;

    // Palettes and base scores (over every pixel, as the core checks them).
    let (mut qmse_palette, mut mpm_palette) = (Vec::new(), Vec::new());
    let (mut qmse_base, mut mpm_base) = (Vec::new(), Vec::new());
    if meta.qmse {
        for (mean, _) in &keys {
            qmse_palette.extend_from_slice(&mean.to_le_bytes());
        }
        let lo = 1i64 << QMSE_FRAC;
        for tmpl in rows_of.chunks_exact(px) {
            let sum: i64 = tmpl.iter().map(|&r| (lo - i64::from(keys[r as usize].0)).pow(2)).sum();
            qmse_base.extend_from_slice(&sum.to_le_bytes());
        }
    }
    if meta.mpm {
        let stored_rows = if width == 1 { PALETTE_ROWS_WIDTH_1 } else { n_rows };
        mpm_palette.resize(stored_rows * PALETTE_ROW_LEN, 0);
        for (r, (_, row)) in keys.iter().enumerate() {
            for (q, v) in row.iter().enumerate() {
                let at = (r * PALETTE_STRIDE + q) * PENALTY_WIDTH;
                mpm_palette[at..at + PENALTY_WIDTH].copy_from_slice(&v.to_le_bytes());
            }
        }
        for tmpl in rows_of.chunks_exact(px) {
            let sum: i32 = tmpl.iter().map(|&r| i32::from(keys[r as usize].1[0])).sum();
            mpm_base.extend_from_slice(&sum.to_le_bytes());
        }
        report.mpm_frac_bits = frac;
        report.max_abs_penalty = max_abs;
    }
    report.palette_rows = n_rows;
    report.index_width = width;

    // Thresholds: sentinels unless given.
    let th = meta.thresholds.clone().unwrap_or_default();
    let check = |algorithm: &'static str, found: usize| {
        if found == 0 || found == n_templates {
            Ok(())
        } else {
            Err(WriteError::Thresholds {
                algorithm,
                expected: n_templates,
                found,
            })
        }
    };
    check("QMSE", th.qmse.len())?;
    check("MPM", th.mpm.len())?;
    let (mut qmse_threshold, mut mpm_threshold) = (Vec::new(), Vec::new());
    if meta.qmse {
        for k in 0..n_templates {
            qmse_threshold.extend_from_slice(&th.qmse.get(k).copied().unwrap_or(i64::MAX).to_le_bytes());
        }
    }
    if meta.mpm {
        for k in 0..n_templates {
            mpm_threshold.extend_from_slice(&th.mpm.get(k).copied().unwrap_or(i32::MAX).to_le_bytes());
        }
    }

    let names: heapless::Vec<&str, { atr_core::pack::MAX_CLASSES }> = t
        .cfg
        .class_names
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .as_slice()
        .try_into()
        .map_err(|_| WriteError::Field("class names"))?;
    let header = Header {
        rows: u16::try_from(t.cfg.rows).map_err(|_| WriteError::Field("rows"))?,
        cols: u16::try_from(t.cfg.cols).map_err(|_| WriteError::Field("cols"))?,
        pitch_um: (meta.pitch_m * 1e6).round() as u32,
        train_el_mdeg: (meta.train_el_deg * 1000.0).round() as i32,
        az_step_mdeg: (meta.az_step_deg * 1000.0).round() as u32,
        n_dups: meta.n_dups,
        sa: meta.sa,
        qpe_mrad: (meta.qpe_rad * 1000.0).round() as i32,
        seed: meta.seed,
        n_levels: t.cfg.n_levels,
        tau_cdb: (t.cfg.tau_db * 100.0).round() as u32,
        floor_q32: crate::units::floor_ratio_q32(t.cfg.tau_db),
        bin_mdeg: t.cfg.bin_mdeg(),
        n_bins: u16::try_from(t.n_bins).map_err(|_| WriteError::Field("bins"))?,
        class_names: names,
        algorithms: if meta.qmse { ALGO_QMSE } else { 0 } | if meta.mpm { ALGO_MPM } else { 0 },
        qmse_frac_bits: QMSE_FRAC,
        mpm_frac_bits: report.mpm_frac_bits,
        index_width: width,
        palette_rows: n_rows as u32,
        mpm_hedge_e6: (t.cfg.hedge * 1e6).round() as u32,
        accept_e6: th.accept_e6,
        source: &meta.source,
        mask: Blob::default(),
        rank: Blob::default(),
        fg_start: Blob::default(),
        fg_index: Blob::default(),
        background: Blob::default(),
        qmse_palette: Blob::default(),
        mpm_palette: Blob::default(),
        qmse_base: Blob::default(),
        mpm_base: Blob::default(),
        qmse_threshold: Blob::default(),
        mpm_threshold: Blob::default(),
        provenance: Blob::default(),
    };
    let bytes = assemble(
        header,
        &[
            &mask,
            &rank,
            &fg_start,
            &fg_index,
            &background,
            &qmse_palette,
            &mpm_palette,
            &qmse_base,
            &mpm_base,
            &qmse_threshold,
            &mpm_threshold,
            meta.provenance.as_bytes(),
        ],
    )?;
    report.bytes = bytes.len();
    Ok((bytes, report))
}

/// The blobs of a pack in [`Header::blobs`] order (tests: rebuild a pack with a
/// changed header). Out-of-range references give empty slices.
pub fn blobs_of<'a>(bytes: &'a [u8], header: &Header<'_>) -> [&'a [u8]; BLOBS] {
    header.blobs().map(|b| {
        bytes
            .get(b.offset as usize..(b.offset as usize).saturating_add(b.len as usize))
            .unwrap_or(&[])
    })
}

/// Assembles a pack from a header and the blobs in [`Header::blobs`] order,
/// filling in the blob offsets, the lengths and the CRC. The header's other fields
/// are written as given, unchecked: tests and fuzz seeds use this to build
/// deliberately inconsistent packs.
pub fn assemble(mut header: Header<'_>, blobs: &[&[u8]; BLOBS]) -> Result<Vec<u8>, WriteError> {
    // Blob refs are fixed-width, so the header's size does not depend on the offsets.
    let probe = postcard::to_stdvec(&header).map_err(|_| WriteError::Field("header"))?;
    let mut at = align(PREAMBLE_LEN + probe.len());
    let mut refs = [Blob::default(); BLOBS];
    for (r, b) in refs.iter_mut().zip(blobs) {
        if !b.is_empty() {
            *r = Blob {
                offset: u32::try_from(at).map_err(|_| WriteError::Field("blob offset"))?,
                len: u32::try_from(b.len()).map_err(|_| WriteError::Field("blob length"))?,
            };
            at = align(at + b.len());
        }
    }
    header.set_blobs(refs);
    let hbytes = postcard::to_stdvec(&header).map_err(|_| WriteError::Field("header"))?;
    debug_assert_eq!(hbytes.len(), probe.len());
    let total = at + field::CRC_LEN;
    let total_u32 = u32::try_from(total).map_err(|_| WriteError::Field("total length"))?;
    let header_len = u32::try_from(hbytes.len()).map_err(|_| WriteError::Field("header length"))?;
    let mut out = Vec::with_capacity(total);
    out.resize(PREAMBLE_LEN, 0);
    out[field::MAGIC].copy_from_slice(&MAGIC);
    out[field::VERSION].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    out[field::TOTAL_LEN].copy_from_slice(&total_u32.to_le_bytes());
    out[field::HEADER_LEN].copy_from_slice(&header_len.to_le_bytes());
    out.extend_from_slice(&hbytes);
    debug_assert_eq!(out.len(), field::header(hbytes.len()).end);
    for (r, b) in refs.iter().zip(blobs) {
        if r.len > 0 {
            out.resize(r.offset as usize, 0);
            out.extend_from_slice(b);
        }
    }
    out.resize(at, 0);
    let crc = CRC32.checksum(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    debug_assert_eq!(field::crc(out.len()), at..total);
    Ok(out)
}

fn align(n: usize) -> usize {
    n.div_ceil(BLOB_ALIGN) * BLOB_ALIGN
}

/// Rewrites the CRC of a pack in place (tests: tamper with a field, then re-seal).
pub fn reseal(bytes: &mut [u8]) {
    if bytes.len() >= field::CRC_LEN {
        let at = field::crc(bytes.len());
        let crc = CRC32.checksum(&bytes[..at.start]);
        bytes[at].copy_from_slice(&crc.to_le_bytes());
    }
}
