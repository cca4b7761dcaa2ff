//! Triangle meshes in the target frame, and their loaders.
//!
//! [`load_file`] reads OBJ ([`obj`], via tobj), STL ([`stl`], binary and ASCII, via
//! stl_io) and ACAD facet files ([`facet`]), picked by extension or, failing that, by
//! content, and normalises the result ([`mod@normalize`]) into the target frame of
//! `DESIGN.md` section 2 (metres, x forward, y left, z up, footprint centred on the
//! origin, lowest vertex at z = 0). Every failure is a [`MeshError`] whose `Display`
//! is one line naming the file and, where there is one, the line or face.

use std::path::Path;

use glam::DVec3;

pub mod error;
pub mod facet;
pub mod normalize;
pub mod obj;
pub mod spec;
pub mod stl;

pub use error::MeshError;
pub use normalize::{
    Forward, MAX_EXTENT_M, NormalizeOptions, NormalizeReport, Units, UpAxis, check_fits_scene, normalize,
    normalize_scaled,
};

/// A triangle mesh in the target frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// A name for messages and reports (file stem or built-in target name).
    pub name: String,
    /// Vertex positions, metres, target frame.
    pub vertices: Vec<DVec3>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// Per triangle: index into `groups`.
    pub tri_group: Vec<u32>,
    /// Group / material / part names (a material table maps them to a BRDF).
    pub groups: Vec<String>,
}

impl Mesh {
    /// Asks for the cache line of triangle `tri`'s group index, for a loop over hits a
    /// few hits ahead of its lookup (hits come in ray order, groups in mesh order, so
    /// the lookups are scattered). Only a hint.
    #[inline(always)]
    pub(crate) fn prefetch_group(&self, tri: u32) {
        if let Some(g) = self.tri_group.get(tri as usize) {
            crate::wide::prefetch(g);
        }
    }

    /// The three corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Axis-aligned bounds `(min, max)`; `None` for a mesh with no vertices.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), v| (lo.min(*v), hi.max(*v))),
        )
    }

    /// Length (x) x width (y) x height (z); zero for an empty mesh.
    pub fn extents(&self) -> DVec3 {
        self.bounds().map(|(lo, hi)| hi - lo).unwrap_or(DVec3::ZERO)
    }

    /// The name of triangle `t`'s group ("" when it has none).
    pub fn group_of(&self, t: usize) -> &str {
        self.tri_group
            .get(t)
            .and_then(|&g| self.groups.get(g as usize))
            .map(String::as_str)
            .unwrap_or("")
    }
}

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Wavefront OBJ.
    Obj,
    /// STL, binary or ASCII.
    Stl,
    /// ACAD / DEMACO facet file.
    Facet,
}

/// Picks the format by extension (.obj, .stl, .facet/.fac), else by content.
pub fn detect_format(path: &Path, bytes: &[u8]) -> Option<Format> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("obj") => return Some(Format::Obj),
        Some("stl") => return Some(Format::Stl),
        Some("facet") | Some("fac") => return Some(Format::Facet),
        _ => {}
    }
    if stl::looks_binary(bytes) || stl::looks_ascii(bytes) {
        return Some(Format::Stl);
    }
    // A facet title on the first line (not a comment: "# Faceted model" starts an
    // OBJ), then OBJ statements in a head long enough for the comment blocks
    // exporters write; lines end at `\n`, `\r\n` or a lone `\r`.
    let text = strip_bom(bytes);
    let head = String::from_utf8_lossy(&text[..text.len().min(65536)]);
    let mut lines = text_lines(&head);
    let first = lines.clone().find(|l| !l.trim().is_empty()).unwrap_or("");
    if !first.trim_start().starts_with('#') && first.to_ascii_uppercase().contains("FACET") {
        return Some(Format::Facet);
    }
    let obj_like = lines.any(|l| {
        let l = l.trim_start();
        l.starts_with("v ") || l.starts_with("f ") || l.starts_with("g ") || l.starts_with("o ")
    });
    obj_like.then_some(Format::Obj)
}

/// Reads `path` (any supported format) in file coordinates, with the units the file
/// itself states (facet titles), if any.
pub fn load_raw(path: &Path) -> Result<(Mesh, Option<Units>), MeshError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| MeshError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    load_raw_bytes(&bytes, path)
}

/// As [`load_raw`], from bytes already read; `path` names them and picks the format.
pub fn load_raw_bytes(bytes: &[u8], path: &Path) -> Result<(Mesh, Option<Units>), MeshError> {
    let file = path.display().to_string();
    match detect_format(path, bytes) {
        Some(Format::Obj) => Ok((obj::parse(bytes, &file)?, None)),
        Some(Format::Stl) => Ok((stl::parse(bytes, &file)?, None)),
        Some(Format::Facet) => {
            let f = facet::parse(bytes, &file)?;
            Ok((f.mesh, f.units))
        }
        None if is_binary(bytes) => Err(MeshError::Binary {
            file,
            detail: "binary data that is no mesh format salatr reads (expected .obj, .stl or .facet)".into(),
        }),
        None => Err(MeshError::UnknownFormat { file }),
    }
}

/// Loads `path` and normalises it into the target frame. A facet file whose title
/// names its units overrides `opts.units` (taken to be the `--units` flag's). The
/// report carries the SHA-256 of the bytes parsed.
pub fn load_file(path: &Path, opts: &NormalizeOptions) -> Result<(Mesh, NormalizeReport), MeshError> {
    load_file_scaled(path, opts, "--units", 1.0)
}

/// [`load_file`] for a mesh the caller then scales by `scale` (a SPEC's `scale=`):
/// the size limit applies after the scale ([`normalize_scaled`]). `units_source`
/// says where `opts.units` came from (`"--units"`, a SPEC's or a manifest's key), for
/// the report and its warnings; a facet title naming its units wins, as
/// `"file title"`.
pub fn load_file_scaled(
    path: &Path,
    opts: &NormalizeOptions,
    units_source: &'static str,
    scale: f64,
) -> Result<(Mesh, NormalizeReport), MeshError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| MeshError::Io {
        file,
        message: e.to_string(),
    })?;
    let (mesh, file_units) = load_raw_bytes(&bytes, path)?;
    let (opts, source) = match file_units {
        Some(units) => (NormalizeOptions { units, ..*opts }, "file title"),
        None => (*opts, units_source),
    };
    let (mesh, mut report) = normalize_scaled(mesh, &opts, source, scale)?;
    report.sha256 = Some(crate::provenance::sha256_hex(&bytes));
    Ok((mesh, report))
}

fn is_binary(bytes: &[u8]) -> bool {
    bytes.iter().take(4096).any(|&b| b == 0) || std::str::from_utf8(bytes).is_err()
}

/// The bytes as text without a leading UTF-8 byte-order mark (Windows editors and
/// exporters write one), or a [`MeshError::Binary`] saying where a NUL byte is. Bytes
/// that are not UTF-8 (a Latin-1 `é` in a comment or a group name) become U+FFFD:
/// the formats' own syntax is ASCII, so nothing salatr reads changes.
pub(crate) fn text_of<'a>(bytes: &'a [u8], file: &str, format: &str) -> Result<std::borrow::Cow<'a, str>, MeshError> {
    if let Some(at) = bytes.iter().position(|&b| b == 0) {
        let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        return Err(MeshError::Binary {
            file: file.to_string(),
            detail: format!("line {line}: binary data (byte {at}) in what should be a text {format} file"),
        });
    }
    let bytes = strip_bom(bytes);
    Ok(String::from_utf8_lossy(bytes))
}

/// Lines of `text` as an editor counts them: split at `\n`, `\r\n` or a lone `\r`
/// (classic Mac OS files, which `str::lines` would read as one line).
pub(crate) fn text_lines(text: &str) -> impl Iterator<Item = &str> + Clone {
    text.split_terminator('\n')
        .flat_map(|l| l.strip_suffix('\r').unwrap_or(l).split('\r'))
}

/// `bytes` without a leading UTF-8 byte-order mark.
pub(crate) fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes)
}
