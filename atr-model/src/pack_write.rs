//! The pack writer (host only): rounds trained f64 templates into the pack's Q
//! formats and assembles the bytes `PACK_FORMAT.md` specifies, at the offsets and
//! widths of [`atr_core::pack::field`] (the reader uses the same table).
//!
//! Rounding: QMSE means to nearest in U5.11 (means are k/N, so this is exact to
//! 2^-12); MPM penalties half away from zero in Q(15-f).f, with `f` the largest
//! fraction width (at most [`MAX_MPM_FRAC`]) at which the largest |penalty| still
//! fits; values beyond `i16` saturate and are counted in the report.

use std::collections::HashMap;

use crate::templates::Templates;
use atr_core::pack::field::{
    self, BLOB_ALIGN, PALETTE_ROW_LEN, PALETTE_ROWS_WIDTH_1, PALETTE_STRIDE, PENALTY_WIDTH, PREAMBLE_LEN,
};
use atr_core::pack::{ALGO_MPM, ALGO_QMSE, Blob, CRC32, FORMAT_VERSION, Header, MAGIC};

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
    /// Template source ("ig", "sal", ...).
    pub source: String,
    /// Write QMSE templates.
    pub qmse: bool,
    /// Write MPM penalty tables.
    pub mpm: bool,
}

/// What writing did.
#[derive(Clone, Debug, PartialEq)]
pub struct WriteReport {
    /// Pack size in bytes.
    pub bytes: usize,
    /// MPM fraction bits chosen.
    pub mpm_frac_bits: u8,
    /// Distinct MPM penalty rows.
    pub palette_rows: usize,
    /// MPM index width in bytes.
    pub index_width: u8,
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
    /// More distinct MPM rows than a 2-byte index addresses.
    PaletteTooLarge(usize),
    /// A template value is NaN or infinite.
    NonFinite,
    /// A value does not fit its header field.
    Field(&'static str),
}

impl std::fmt::Display for WriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WriteError::NoAlgorithm => write!(f, "no algorithm selected for the pack"),
            WriteError::PaletteTooLarge(n) => {
                write!(f, "{n} distinct MPM penalty rows exceed 65536")
            }
            WriteError::NonFinite => write!(f, "a template value is not finite"),
            WriteError::Field(s) => write!(f, "{s} does not fit its pack field"),
        }
    }
}

impl std::error::Error for WriteError {}

/// Builds the pack for `t`.
pub fn write_pack(t: &Templates, meta: &PackMeta) -> Result<(Vec<u8>, WriteReport), WriteError> {
    if !meta.qmse && !meta.mpm {
        return Err(WriteError::NoAlgorithm);
    }
    let nq = usize::from(t.cfg.n_levels);
    let mut qmse_blob = Vec::new();
    if meta.qmse {
        qmse_blob.reserve(t.qmse.len() * field::QMSE_MEAN_WIDTH);
        for &m in &t.qmse {
            if !m.is_finite() {
                return Err(WriteError::NonFinite);
            }
            let v = (m * f64::from(1u32 << QMSE_FRAC))
                .round()
                .clamp(0.0, f64::from(u16::MAX)) as u16;
            qmse_blob.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut report = WriteReport {
        bytes: 0,
        mpm_frac_bits: 0,
        palette_rows: 0,
        index_width: 0,
        max_abs_penalty: 0.0,
        saturated: 0,
    };
    let (mut index_blob, mut palette_blob) = (Vec::new(), Vec::new());
    if meta.mpm {
        if t.mpm.iter().any(|v| !v.is_finite()) {
            return Err(WriteError::NonFinite);
        }
        let max_abs = t.mpm.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut frac = MAX_MPM_FRAC;
        while frac > 0 && (max_abs * f64::from(1u32 << frac)).round() > f64::from(i16::MAX) {
            frac -= 1;
        }
        let scale = f64::from(1u32 << frac);
        let mut rows: HashMap<Vec<i16>, u32> = HashMap::new();
        let mut order: Vec<Vec<i16>> = Vec::new();
        let mut indices: Vec<u32> = Vec::with_capacity(t.mpm.len() / nq);
        for px in t.mpm.chunks_exact(nq) {
            let row: Vec<i16> = px
                .iter()
                .map(|&v| {
                    let r = (v * scale).round();
                    if r > f64::from(i16::MAX) || r < f64::from(i16::MIN) {
                        report.saturated += 1;
                    }
                    r.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
                })
                .collect();
            let next = order.len() as u32;
            let id = *rows.entry(row.clone()).or_insert_with(|| {
                order.push(row);
                next
            });
            indices.push(id);
        }
        if order.len() > 65_536 {
            return Err(WriteError::PaletteTooLarge(order.len()));
        }
        let width: u8 = if order.len() <= 256 { 1 } else { 2 };
        for id in indices {
            if width == 1 {
                index_blob.push(id as u8);
            } else {
                index_blob.extend_from_slice(&(id as u16).to_le_bytes());
            }
        }
        let stored_rows = if width == 1 { PALETTE_ROWS_WIDTH_1 } else { order.len() };
        palette_blob.resize(stored_rows * PALETTE_ROW_LEN, 0);
        for (r, row) in order.iter().enumerate() {
            for (q, v) in row.iter().enumerate() {
                let at = (r * PALETTE_STRIDE + q) * PENALTY_WIDTH;
                palette_blob[at..at + PENALTY_WIDTH].copy_from_slice(&v.to_le_bytes());
            }
        }
        report.mpm_frac_bits = frac;
        report.palette_rows = order.len();
        report.index_width = width;
        report.max_abs_penalty = max_abs;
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
        n_levels: t.cfg.n_levels,
        tau_cdb: (t.cfg.tau_db * 100.0).round() as u32,
        floor_q32: crate::units::floor_ratio_q32(t.cfg.tau_db),
        bin_mdeg: t.cfg.bin_mdeg(),
        n_bins: u16::try_from(t.n_bins).map_err(|_| WriteError::Field("bins"))?,
        class_names: names,
        algorithms: if meta.qmse { ALGO_QMSE } else { 0 } | if meta.mpm { ALGO_MPM } else { 0 },
        qmse_frac_bits: QMSE_FRAC,
        mpm_frac_bits: report.mpm_frac_bits,
        mpm_index_width: report.index_width.max(1),
        mpm_palette_rows: report.palette_rows.max(1) as u32,
        mpm_hedge_e6: (t.cfg.hedge * 1e6).round() as u32,
        source: &meta.source,
        qmse: Blob::default(),
        mpm_index: Blob::default(),
        mpm_palette: Blob::default(),
        qmse_base: Blob::default(),
        mpm_base: Blob::default(),
    };
    let templates = t.n_bins * t.cfg.class_names.len();
    let px = t.cfg.pixels();
    let mut qmse_base = Vec::new();
    if meta.qmse {
        let lo = 1i64 << QMSE_FRAC;
        for tmpl in qmse_blob.chunks_exact(px * field::QMSE_MEAN_WIDTH) {
            let sum: i64 = tmpl
                .chunks_exact(2)
                .map(|v| (lo - i64::from(u16::from_le_bytes([v[0], v[1]]))).pow(2))
                .sum();
            qmse_base.extend_from_slice(&sum.to_le_bytes());
        }
        debug_assert_eq!(qmse_base.len(), templates * field::QMSE_BASE_WIDTH);
    }
    let mut mpm_base = Vec::new();
    if meta.mpm {
        let w = usize::from(report.index_width);
        let level1 = |idx: usize| {
            let at = idx * PALETTE_ROW_LEN;
            i32::from(i16::from_le_bytes([palette_blob[at], palette_blob[at + 1]]))
        };
        for tmpl in index_blob.chunks_exact(px * w) {
            let sum: i32 = tmpl
                .chunks_exact(w)
                .map(|c| {
                    level1(if w == 1 {
                        usize::from(c[0])
                    } else {
                        usize::from(u16::from_le_bytes([c[0], c[1]]))
                    })
                })
                .sum();
            mpm_base.extend_from_slice(&sum.to_le_bytes());
        }
    }
    let bytes = assemble(header, &[&qmse_blob, &index_blob, &palette_blob, &qmse_base, &mpm_base])?;
    report.bytes = bytes.len();
    Ok((bytes, report))
}

/// Assembles a pack from a header and the five blobs (QMSE means, MPM index,
/// MPM palette, QMSE base scores, MPM base scores), filling in the blob offsets, the lengths and the CRC. The header's
/// other fields are written as given, unchecked: tests and fuzz seeds use this to
/// build deliberately inconsistent packs.
pub fn assemble(mut header: Header<'_>, blobs: &[&[u8]; 5]) -> Result<Vec<u8>, WriteError> {
    // Blob refs are fixed-width, so the header's size does not depend on the offsets.
    let probe = postcard::to_stdvec(&header).map_err(|_| WriteError::Field("header"))?;
    let mut at = align(PREAMBLE_LEN + probe.len());
    let mut refs = [Blob::default(); 5];
    for (r, b) in refs.iter_mut().zip(blobs) {
        if !b.is_empty() {
            *r = Blob {
                offset: at as u32,
                len: b.len() as u32,
            };
            at = align(at + b.len());
        }
    }
    header.qmse = refs[0];
    header.mpm_index = refs[1];
    header.mpm_palette = refs[2];
    header.qmse_base = refs[3];
    header.mpm_base = refs[4];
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
