//! NumPy `.npy` images (`DESIGN.md` section 2): little-endian `<f4` or `<f8`, C order,
//! shape `(rows, cols)`, linear amplitude; and `<u2` raw sensor counts where a reader
//! accepts them ([`read_any_image`]: `host-gen show`, `firmware-sim classify`).
//!
//! Hand-written because the format is small: a magic string, a version, a header
//! length and a Python-literal dict (`descr`, `fortran_order`, `shape`) padded so the
//! data starts on a 64-byte boundary. Writing produces version 1.0; reading accepts
//! versions 1.0, 2.0 and 3.0 (they differ only in the header length field) and
//! validates everything, with one-line errors that name the file.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::image::Image;
use crate::io::atomic::{AtomicWriteError, write_atomic};

const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The element type written to a `.npy` file (`--dtype` of `host-gen ig` and `sal`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Dtype {
    /// `<f4`, little-endian `f32` (the default for images).
    #[default]
    F32,
    /// `<f8`, little-endian `f64`: the image as computed, bit for bit.
    F64,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
        }
    }
    fn size(self) -> usize {
        match self {
            Dtype::F32 => 4,
            Dtype::F64 => 8,
        }
    }
}

/// What is wrong with a `.npy` file.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyErrorKind {
    /// The file could not be read.
    Io(String),
    /// The file does not start with `\x93NUMPY`.
    BadMagic,
    /// A format version other than 1.0, 2.0, 3.0.
    UnsupportedVersion(u8, u8),
    /// The header dict is malformed (what was wrong).
    BadHeader(HeaderError),
    /// A dtype other than `<f4` / `<f8` (the dtype found).
    UnsupportedDtype(String),
    /// A dtype other than `<f4` / `<f8` / `<u2` where raw counts are accepted too.
    UnsupportedImageDtype(String),
    /// `fortran_order` is `True`.
    FortranOrder,
    /// The shape is not `(rows, cols)` (the shape found).
    NotTwoD(Vec<usize>),
    /// Fewer data bytes than the shape needs.
    Truncated {
        /// Bytes the shape and dtype need.
        expected: usize,
        /// Bytes present.
        found: usize,
    },
    /// More data bytes than the shape needs.
    TrailingData {
        /// Bytes the shape and dtype need.
        expected: usize,
        /// Bytes present.
        found: usize,
    },
    /// NaN or infinite pixels (count, first offending pixel).
    NonFinite {
        /// How many pixels.
        count: usize,
        /// The first one, `(row, col)`.
        first: (usize, usize),
    },
    /// Negative pixels in an amplitude image (count, first offending pixel and value).
    Negative {
        /// How many pixels.
        count: usize,
        /// The first one, `(row, col)`.
        first: (usize, usize),
        /// Its value.
        value: f64,
    },
}

/// What is malformed in a `.npy` header.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum HeaderError {
    /// The file ends inside the header length field.
    NoLength,
    /// The file ends inside the header (its stated length).
    Truncated(usize),
    /// The header is not UTF-8 text.
    NotText,
    /// The header is not a `{...}` dict (what was found).
    NotDict(String),
    /// A key appears twice.
    DuplicateKey(String),
    /// A key other than `descr`, `fortran_order`, `shape`.
    UnexpectedKey(String),
    /// One of the three keys is missing.
    MissingKey(&'static str),
    /// A character was expected at a 1-based byte offset of the dict.
    Expected(char, usize),
    /// A quoted string was expected at a 1-based byte offset of the dict.
    ExpectedString(usize),
    /// The dict ends where a string was expected.
    EndsBeforeString,
    /// A string is not terminated.
    UnterminatedString,
    /// `fortran_order` is neither `True` nor `False`.
    NotBool,
    /// `shape` is not a tuple of non-negative integers.
    BadShape,
    /// The shape's byte count overflows.
    TooLarge(usize, usize),
}

impl fmt::Display for HeaderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HeaderError::NoLength => f.write_str("file ends in the header length"),
            HeaderError::Truncated(n) => write!(f, "file ends inside the {n}-byte header"),
            HeaderError::NotText => f.write_str("header is not text"),
            HeaderError::NotDict(t) => write!(f, "expected a {{...}} dict, found {t:?}"),
            HeaderError::DuplicateKey(k) => write!(f, "key '{k}' appears twice"),
            HeaderError::UnexpectedKey(k) => write!(f, "unexpected key '{k}'"),
            HeaderError::MissingKey(k) => write!(f, "missing '{k}'"),
            HeaderError::Expected(c, at) => write!(f, "expected '{c}' at byte {at} of the dict"),
            HeaderError::ExpectedString(at) => write!(f, "expected a quoted string at byte {at} of the dict"),
            HeaderError::EndsBeforeString => f.write_str("dict ends where a string was expected"),
            HeaderError::UnterminatedString => f.write_str("unterminated string"),
            HeaderError::NotBool => f.write_str("fortran_order must be True or False"),
            HeaderError::BadShape => f.write_str("shape must be a tuple of non-negative integers"),
            HeaderError::TooLarge(rows, cols) => write!(f, "shape ({rows}, {cols}) is too large"),
        }
    }
}

impl std::error::Error for HeaderError {}

/// A `.npy` read failure: the file and what is wrong with it.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyError {
    /// The file.
    pub path: PathBuf,
    /// The problem.
    pub kind: NpyErrorKind,
}

impl fmt::Display for NpyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            NpyErrorKind::Io(e) => write!(f, "{p}: cannot read: {e}"),
            NpyErrorKind::BadMagic => write!(f, "{p}: not a NumPy .npy file (bad magic; expected \\x93NUMPY)"),
            NpyErrorKind::UnsupportedVersion(a, b) => {
                write!(
                    f,
                    "{p}: unsupported .npy format version {a}.{b} (expected 1.0, 2.0 or 3.0)"
                )
            }
            NpyErrorKind::BadHeader(e) => write!(f, "{p}: malformed .npy header: {e}"),
            NpyErrorKind::UnsupportedDtype(d) => write!(
                f,
                "{p}: unsupported dtype '{d}' (expected little-endian float '<f4' or '<f8')"
            ),
            NpyErrorKind::UnsupportedImageDtype(d) => write!(
                f,
                "{p}: unsupported dtype '{d}' (expected float amplitude '<f4' or '<f8', or raw sensor counts '<u2')"
            ),
            NpyErrorKind::FortranOrder => {
                write!(
                    f,
                    "{p}: fortran_order is True (expected C order; save with np.ascontiguousarray)"
                )
            }
            NpyErrorKind::NotTwoD(s) => {
                write!(f, "{p}: shape {s:?} is not 2-D (expected (rows, cols))")
            }
            NpyErrorKind::Truncated { expected, found } => {
                write!(
                    f,
                    "{p}: truncated data: {found} bytes, the header's shape needs {expected}"
                )
            }
            NpyErrorKind::TrailingData { expected, found } => {
                write!(f, "{p}: {found} data bytes, the header's shape needs only {expected}")
            }
            NpyErrorKind::NonFinite { count, first } => write!(
                f,
                "{p}: {count} NaN or infinite pixel(s), first at (row {}, col {}) (expected finite amplitudes)",
                first.0, first.1
            ),
            NpyErrorKind::Negative { count, first, value } => write!(
                f,
                "{p}: {count} negative pixel(s), first {value} at (row {}, col {}) (expected linear amplitude >= 0)",
                first.0, first.1
            ),
        }
    }
}

impl std::error::Error for NpyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            NpyErrorKind::BadHeader(e) => Some(e),
            _ => None,
        }
    }
}

/// Why [`write()`] failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum NpyWriteError {
    /// The image's pixel count does not match its shape.
    Shape {
        /// The file.
        path: PathBuf,
        /// Pixels present.
        pixels: usize,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// Writing the file failed.
    Write(AtomicWriteError),
}

impl fmt::Display for NpyWriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NpyWriteError::Shape {
                path,
                pixels,
                rows,
                cols,
            } => write!(
                f,
                "{}: image has {pixels} pixels, its shape ({rows}, {cols}) needs {}",
                path.display(),
                rows * cols
            ),
            NpyWriteError::Write(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for NpyWriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            NpyWriteError::Write(e) => Some(e),
            NpyWriteError::Shape { .. } => None,
        }
    }
}

/// Magic, version 1.0, header length and the padded header dict for a 2-D C-order array.
fn header_bytes(descr: &str, rows: usize, cols: usize) -> Vec<u8> {
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // Pad with spaces and a final newline so magic + version + length + dict is a
    // multiple of 64 (what NumPy writes; lets readers map the data aligned).
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    // A 51 x 51 header is ~70 bytes; u16 overflow would need absurd dimensions.
    out.extend_from_slice(&(dict.len().min(u16::MAX as usize) as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// The bytes of a version 1.0 `.npy` file holding `img` as `dtype`.
pub fn to_bytes(img: &Image, dtype: Dtype) -> Vec<u8> {
    let mut out = header_bytes(dtype.descr(), img.rows, img.cols);
    out.reserve(img.data.len() * dtype.size());
    match dtype {
        Dtype::F32 => img
            .data
            .iter()
            .for_each(|&x| out.extend_from_slice(&(x as f32).to_le_bytes())),
        Dtype::F64 => img.data.iter().for_each(|&x| out.extend_from_slice(&x.to_le_bytes())),
    }
    out
}

/// Writes `img` to `path` as `dtype`, atomically.
pub fn write(path: &Path, img: &Image, dtype: Dtype) -> Result<(), NpyWriteError> {
    if img.data.len() != img.rows * img.cols {
        return Err(NpyWriteError::Shape {
            path: path.to_path_buf(),
            pixels: img.data.len(),
            rows: img.rows,
            cols: img.cols,
        });
    }
    write_atomic(path, &to_bytes(img, dtype)).map_err(NpyWriteError::Write)
}

/// The header and data of a 2-D C-order `.npy` file: `(descr, rows, cols, data)`,
/// with the dtype not yet checked.
fn parse_raw<'a>(bytes: &'a [u8], path: &Path) -> Result<(String, usize, usize, &'a [u8]), NpyError> {
    let err = |kind| NpyError {
        path: path.to_path_buf(),
        kind,
    };
    if bytes.len() < 8 || &bytes[..6] != MAGIC {
        return Err(err(NpyErrorKind::BadMagic));
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (hlen, start) = match (major, minor) {
        (1, 0) => {
            let b = bytes
                .get(8..10)
                .ok_or_else(|| err(NpyErrorKind::BadHeader(HeaderError::NoLength)))?;
            (u16::from_le_bytes([b[0], b[1]]) as usize, 10usize)
        }
        (2, 0) | (3, 0) => {
            let b = bytes
                .get(8..12)
                .ok_or_else(|| err(NpyErrorKind::BadHeader(HeaderError::NoLength)))?;
            (u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize, 12usize)
        }
        _ => return Err(err(NpyErrorKind::UnsupportedVersion(major, minor))),
    };
    let header = bytes
        .get(start..start.saturating_add(hlen))
        .ok_or_else(|| err(NpyErrorKind::BadHeader(HeaderError::Truncated(hlen))))?;
    let header = std::str::from_utf8(header).map_err(|_| err(NpyErrorKind::BadHeader(HeaderError::NotText)))?;
    let h = parse_header(header).map_err(|e| err(NpyErrorKind::BadHeader(e)))?;
    if h.fortran_order {
        return Err(err(NpyErrorKind::FortranOrder));
    }
    let [rows, cols] = h.shape[..] else {
        return Err(err(NpyErrorKind::NotTwoD(h.shape)));
    };
    Ok((h.descr, rows, cols, &bytes[start + hlen..]))
}

/// Checks that `data` holds exactly `rows x cols` elements of `size` bytes.
fn check_len(data: &[u8], rows: usize, cols: usize, size: usize, path: &Path) -> Result<(), NpyError> {
    let err = |kind| NpyError {
        path: path.to_path_buf(),
        kind,
    };
    let expected = rows
        .checked_mul(cols)
        .and_then(|n| n.checked_mul(size))
        .ok_or_else(|| err(NpyErrorKind::BadHeader(HeaderError::TooLarge(rows, cols))))?;
    if data.len() < expected {
        return Err(err(NpyErrorKind::Truncated {
            expected,
            found: data.len(),
        }));
    }
    if data.len() > expected {
        return Err(err(NpyErrorKind::TrailingData {
            expected,
            found: data.len(),
        }));
    }
    Ok(())
}

fn float_image(dtype: Dtype, rows: usize, cols: usize, data: &[u8]) -> Image {
    let values: Vec<f64> = match dtype {
        Dtype::F32 => data
            .chunks_exact(4)
            .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
            .collect(),
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
            .collect(),
    };
    Image {
        rows,
        cols,
        data: values,
    }
}

/// Parses `.npy` bytes (`path` only names the file in errors). Any finite or
/// non-finite values are returned as they are; see [`read_amplitude_image`].
pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Image, NpyError> {
    let (descr, rows, cols, data) = parse_raw(bytes, path)?;
    let dtype = match descr.as_str() {
        "<f4" => Dtype::F32,
        "<f8" => Dtype::F64,
        _ => {
            return Err(NpyError {
                path: path.to_path_buf(),
                kind: NpyErrorKind::UnsupportedDtype(descr),
            });
        }
    };
    check_len(data, rows, cols, dtype.size(), path)?;
    Ok(float_image(dtype, rows, cols, data))
}

/// A `<u2` image: raw sensor counts, row-major, as the sensor hands them to atr-core.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CountImage {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Counts, row-major, `rows * cols` of them.
    pub data: Vec<u16>,
}

impl CountImage {
    /// The counts as a float image (count `n` becomes amplitude `n`), for previews.
    pub fn to_image(&self) -> Image {
        Image {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|&n| f64::from(n)).collect(),
        }
    }
}

/// A `.npy` image as found: linear amplitude (`<f4`, `<f8`) or raw sensor counts (`<u2`).
#[derive(Clone, Debug, PartialEq)]
pub enum AnyImage {
    /// `<f4` / `<f8` linear amplitude, finite and non-negative ([`validate_amplitude`]).
    Amplitude(Image),
    /// `<u2` raw counts.
    Counts(CountImage),
}

impl AnyImage {
    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        match self {
            AnyImage::Amplitude(i) => (i.rows, i.cols),
            AnyImage::Counts(c) => (c.rows, c.cols),
        }
    }

    /// As a float image (counts become amplitudes), for previews.
    pub fn to_image(&self) -> Image {
        match self {
            AnyImage::Amplitude(i) => i.clone(),
            AnyImage::Counts(c) => c.to_image(),
        }
    }
}

/// Parses `.npy` bytes holding an amplitude image (`<f4`, `<f8`, validated as
/// [`read_amplitude_image`] does) or raw counts (`<u2`).
pub fn any_from_bytes(bytes: &[u8], path: &Path) -> Result<AnyImage, NpyError> {
    let (descr, rows, cols, data) = parse_raw(bytes, path)?;
    let err = |kind| NpyError {
        path: path.to_path_buf(),
        kind,
    };
    let dtype = match descr.as_str() {
        "<f4" => Dtype::F32,
        "<f8" => Dtype::F64,
        "<u2" => {
            check_len(data, rows, cols, 2, path)?;
            let counts = data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
            return Ok(AnyImage::Counts(CountImage {
                rows,
                cols,
                data: counts,
            }));
        }
        _ => return Err(err(NpyErrorKind::UnsupportedImageDtype(descr))),
    };
    check_len(data, rows, cols, dtype.size(), path)?;
    let img = float_image(dtype, rows, cols, data);
    validate_amplitude(&img).map_err(err)?;
    Ok(AnyImage::Amplitude(img))
}

/// Reads an amplitude (`<f4`, `<f8`) or raw-count (`<u2`) image; see [`any_from_bytes`].
pub fn read_any_image(path: &Path) -> Result<AnyImage, NpyError> {
    let bytes = std::fs::read(path).map_err(|e| NpyError {
        path: path.to_path_buf(),
        kind: NpyErrorKind::Io(e.to_string()),
    })?;
    any_from_bytes(&bytes, path)
}

/// The bytes of a version 1.0 `<u2` `.npy` file holding `img`.
pub fn counts_to_bytes(img: &CountImage) -> Vec<u8> {
    let mut out = header_bytes("<u2", img.rows, img.cols);
    out.extend(img.data.iter().flat_map(|v| v.to_le_bytes()));
    out
}

/// Writes `img` as `<u2` to `path`, atomically.
pub fn write_counts(path: &Path, img: &CountImage) -> Result<(), NpyWriteError> {
    if img.data.len() != img.rows * img.cols {
        return Err(NpyWriteError::Shape {
            path: path.to_path_buf(),
            pixels: img.data.len(),
            rows: img.rows,
            cols: img.cols,
        });
    }
    write_atomic(path, &counts_to_bytes(img)).map_err(NpyWriteError::Write)
}

/// Reads a 2-D `<f4` / `<f8` C-order `.npy` file.
pub fn read(path: &Path) -> Result<Image, NpyError> {
    let bytes = std::fs::read(path).map_err(|e| NpyError {
        path: path.to_path_buf(),
        kind: NpyErrorKind::Io(e.to_string()),
    })?;
    from_bytes(&bytes, path)
}

/// Reads a linear-amplitude image: as [`read`], and every pixel must be finite
/// ([`NpyErrorKind::NonFinite`]) and non-negative ([`NpyErrorKind::Negative`]).
pub fn read_amplitude_image(path: &Path) -> Result<Image, NpyError> {
    let img = read(path)?;
    validate_amplitude(&img).map_err(|kind| NpyError {
        path: path.to_path_buf(),
        kind,
    })?;
    Ok(img)
}

/// Checks that every pixel is finite and non-negative.
pub fn validate_amplitude(img: &Image) -> Result<(), NpyErrorKind> {
    let at = |k: usize| k.checked_div(img.cols).map_or((0, 0), |i| (i, k % img.cols));
    let bad: Vec<usize> = (0..img.data.len()).filter(|&k| !img.data[k].is_finite()).collect();
    if let Some(&k) = bad.first() {
        return Err(NpyErrorKind::NonFinite {
            count: bad.len(),
            first: at(k),
        });
    }
    let neg: Vec<usize> = (0..img.data.len()).filter(|&k| img.data[k] < 0.0).collect();
    if let Some(&k) = neg.first() {
        return Err(NpyErrorKind::Negative {
            count: neg.len(),
            first: at(k),
            value: img.data[k],
        });
    }
    Ok(())
}

struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

/// Parses the header dict, e.g. `{'descr': '<f4', 'fortran_order': False, 'shape': (51, 51), }`.
/// Only the three keys NumPy writes are accepted, each exactly once.
fn parse_header(text: &str) -> Result<Header, HeaderError> {
    let t = text.trim_end_matches(['\n', ' ', '\0']).trim();
    let inner = t
        .strip_prefix('{')
        .and_then(|s| s.strip_suffix('}'))
        .ok_or_else(|| HeaderError::NotDict(t.to_string()))?;
    let mut p = Cursor {
        s: inner.as_bytes(),
        i: 0,
    };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        p.ws();
        if p.done() {
            break;
        }
        let key = p.string()?;
        p.ws();
        p.expect(b':')?;
        p.ws();
        match key.as_str() {
            "descr" if descr.is_none() => descr = Some(p.string()?),
            "fortran_order" if fortran.is_none() => fortran = Some(p.boolean()?),
            "shape" if shape.is_none() => shape = Some(p.tuple()?),
            "descr" | "fortran_order" | "shape" => {
                return Err(HeaderError::DuplicateKey(key));
            }
            _ => return Err(HeaderError::UnexpectedKey(key)),
        }
        p.ws();
        if p.done() {
            break;
        }
        p.expect(b',')?;
    }
    Ok(Header {
        descr: descr.ok_or(HeaderError::MissingKey("descr"))?,
        fortran_order: fortran.ok_or(HeaderError::MissingKey("fortran_order"))?,
        shape: shape.ok_or(HeaderError::MissingKey("shape"))?,
    })
}

struct Cursor<'a> {
    s: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn done(&self) -> bool {
        self.i >= self.s.len()
    }
    fn ws(&mut self) {
        while self.s.get(self.i).is_some_and(|c| c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }
    fn expect(&mut self, c: u8) -> Result<(), HeaderError> {
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            Ok(())
        } else {
            Err(HeaderError::Expected(c as char, self.i + 1))
        }
    }
    fn string(&mut self) -> Result<String, HeaderError> {
        let q = *self.s.get(self.i).ok_or(HeaderError::EndsBeforeString)?;
        if q != b'\'' && q != b'"' {
            return Err(HeaderError::ExpectedString(self.i + 1));
        }
        let start = self.i + 1;
        let len = self.s[start..]
            .iter()
            .position(|&c| c == q)
            .ok_or(HeaderError::UnterminatedString)?;
        self.i = start + len + 1;
        Ok(String::from_utf8_lossy(&self.s[start..start + len]).into_owned())
    }
    fn boolean(&mut self) -> Result<bool, HeaderError> {
        for (word, v) in [(&b"True"[..], true), (&b"False"[..], false)] {
            if self.s[self.i..].starts_with(word) {
                self.i += word.len();
                return Ok(v);
            }
        }
        Err(HeaderError::NotBool)
    }
    fn tuple(&mut self) -> Result<Vec<usize>, HeaderError> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        loop {
            self.ws();
            if self.s.get(self.i) == Some(&b')') {
                self.i += 1;
                return Ok(dims);
            }
            let start = self.i;
            while self.s.get(self.i).is_some_and(|c| c.is_ascii_digit()) {
                self.i += 1;
            }
            let digits = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
            dims.push(digits.parse::<usize>().map_err(|_| HeaderError::BadShape)?);
            self.ws();
            match self.s.get(self.i) {
                Some(b',') => self.i += 1,
                Some(b')') => {}
                _ => return Err(HeaderError::BadShape),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img() -> Image {
        Image {
            rows: 2,
            cols: 3,
            data: vec![0.0, 1.5, 2.25, 3.0, 0.125, 7.0],
        }
    }

    fn header_bytes(dict: &str) -> Vec<u8> {
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&[1, 0]);
        b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        b.extend_from_slice(dict.as_bytes());
        b
    }

    fn kind(bytes: &[u8]) -> NpyErrorKind {
        from_bytes(bytes, Path::new("x.npy")).unwrap_err().kind
    }

    #[test]
    fn u2_counts_round_trip_and_any_reader_names_the_file_and_the_dtypes() {
        let c = CountImage {
            rows: 2,
            cols: 2,
            data: vec![0, 1, 65535, 300],
        };
        let b = counts_to_bytes(&c);
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(
            any_from_bytes(&b, Path::new("c.npy")).unwrap(),
            AnyImage::Counts(c.clone())
        );
        // The float-only reader refuses counts, naming the file.
        let e = from_bytes(&b, Path::new("c.npy")).unwrap_err();
        assert_eq!(e.kind, NpyErrorKind::UnsupportedDtype("<u2".into()));
        assert!(e.to_string().starts_with("c.npy: unsupported dtype '<u2'"), "{e}");
        // Floats through the any-reader are validated as amplitudes.
        let f = to_bytes(&img(), Dtype::F32);
        assert_eq!(
            any_from_bytes(&f, Path::new("f.npy")).unwrap(),
            AnyImage::Amplitude(img())
        );
        let neg = Image {
            data: vec![-1.0; 6],
            ..img()
        };
        let e = any_from_bytes(&to_bytes(&neg, Dtype::F64), Path::new("n.npy")).unwrap_err();
        assert!(matches!(e.kind, NpyErrorKind::Negative { count: 6, .. }), "{e}");
        let mut i4 = header_bytes("{'descr': '<i4', 'fortran_order': False, 'shape': (1, 1), }\n");
        i4.extend_from_slice(&[0; 4]);
        let e = any_from_bytes(&i4, Path::new("i.npy")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "i.npy: unsupported dtype '<i4' (expected float amplitude '<f4' or '<f8', or raw sensor counts '<u2')"
        );
        let mut short = b.clone();
        short.pop();
        assert!(matches!(
            any_from_bytes(&short, Path::new("c.npy")).unwrap_err().kind,
            NpyErrorKind::Truncated { expected: 8, found: 7 }
        ));
    }

    #[test]
    fn round_trips_f32_and_f64_and_aligns_data() {
        for dt in [Dtype::F32, Dtype::F64] {
            let b = to_bytes(&img(), dt);
            let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
            assert_eq!((10 + hlen) % 64, 0);
            assert_eq!(b[10 + hlen - 1], b'\n');
            let back = from_bytes(&b, Path::new("x.npy")).unwrap();
            assert_eq!(back, img(), "{dt:?}");
        }
    }

    #[test]
    fn reads_numpy_written_headers() {
        // Exactly what np.save writes for a (2, 3) float32 array, and a v2.0 file.
        let mut b = header_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }          \n");
        b.extend(img().data.iter().flat_map(|&x| (x as f32).to_le_bytes()));
        assert_eq!(from_bytes(&b, Path::new("x.npy")).unwrap(), img());
        let dict = "{\"shape\": (2,3), \"fortran_order\": False, \"descr\": \"<f8\"}\n";
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&[2, 0]);
        b.extend_from_slice(&(dict.len() as u32).to_le_bytes());
        b.extend_from_slice(dict.as_bytes());
        b.extend(img().data.iter().flat_map(|&x| x.to_le_bytes()));
        assert_eq!(from_bytes(&b, Path::new("x.npy")).unwrap(), img());
    }

    #[test]
    fn each_defect_is_its_own_error() {
        assert_eq!(kind(b"PK\x03\x04 not npy"), NpyErrorKind::BadMagic);
        assert_eq!(
            kind(b"\x93NUMPY\x04\x00\x00\x00"),
            NpyErrorKind::UnsupportedVersion(4, 0)
        );
        let d = |descr: &str, fo: &str, shape: &str| {
            header_bytes(&format!(
                "{{'descr': '{descr}', 'fortran_order': {fo}, 'shape': {shape}, }}\n"
            ))
        };
        assert_eq!(
            kind(&d("<i2", "False", "(2, 3)")),
            NpyErrorKind::UnsupportedDtype("<i2".into())
        );
        assert_eq!(
            kind(&d(">f4", "False", "(2, 3)")),
            NpyErrorKind::UnsupportedDtype(">f4".into())
        );
        assert_eq!(kind(&d("<f4", "True", "(2, 3)")), NpyErrorKind::FortranOrder);
        assert_eq!(kind(&d("<f4", "False", "(6,)")), NpyErrorKind::NotTwoD(vec![6]));
        assert_eq!(
            kind(&d("<f4", "False", "(1, 2, 3)")),
            NpyErrorKind::NotTwoD(vec![1, 2, 3])
        );
        let mut b = to_bytes(&img(), Dtype::F32);
        b.truncate(b.len() - 3);
        assert_eq!(
            kind(&b),
            NpyErrorKind::Truncated {
                expected: 24,
                found: 21
            }
        );
        let mut b = to_bytes(&img(), Dtype::F32);
        b.push(0);
        assert_eq!(
            kind(&b),
            NpyErrorKind::TrailingData {
                expected: 24,
                found: 25
            }
        );
        assert!(matches!(
            kind(&header_bytes("{'descr': '<f4'\n")),
            NpyErrorKind::BadHeader(_)
        ));
        assert!(matches!(
            kind(&header_bytes("{'descr': '<f4', 'shape': (2, 3)}\n")),
            NpyErrorKind::BadHeader(_)
        ));
        assert!(matches!(
            kind(&b"\x93NUMPY\x01\x00\xff\x00{"[..]),
            NpyErrorKind::BadHeader(_)
        ));
    }

    #[test]
    fn amplitude_read_rejects_nan_inf_and_negative_and_names_the_file() {
        let dir = std::env::temp_dir().join(format!("salatr-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npy");
        write(&p, &img(), Dtype::F32).unwrap();
        assert_eq!(read_amplitude_image(&p).unwrap(), img());
        let mut bad = img();
        bad.data[4] = f64::NAN;
        bad.data[5] = f64::INFINITY;
        write(&p, &bad, Dtype::F64).unwrap();
        let e = read_amplitude_image(&p).unwrap_err();
        assert_eq!(
            e.kind,
            NpyErrorKind::NonFinite {
                count: 2,
                first: (1, 1)
            }
        );
        assert!(e.to_string().starts_with(&p.display().to_string()) && !e.to_string().contains('\n'));
        let mut bad = img();
        bad.data[2] = -0.5;
        write(&p, &bad, Dtype::F32).unwrap();
        let e = read_amplitude_image(&p).unwrap_err();
        assert_eq!(
            e.kind,
            NpyErrorKind::Negative {
                count: 1,
                first: (0, 2),
                value: -0.5
            }
        );
        assert!(read(&p).is_ok(), "plain read does not judge values");
        let e = read(&dir.join("missing.npy")).unwrap_err();
        assert!(matches!(e.kind, NpyErrorKind::Io(_)) && e.to_string().contains("missing.npy"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
