//! STL, binary and ASCII, through stl_io.
//!
//! The variant is sniffed here rather than by stl_io: many binary files start their
//! 80-byte header with "solid", so a binary file is recognised by its size
//! (84 + 50 x triangle count) first. A binary header whose count does not match the
//! file size is an error before anything is allocated. ASCII vertex lines are
//! scanned first so that a bad coordinate gets a line number.

use std::collections::HashMap;
use std::io::Cursor;

use glam::DVec3;

use super::{Mesh, MeshError};

/// Loads an STL file (file coordinates, not normalised).
pub fn load(path: &std::path::Path) -> Result<Mesh, MeshError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| MeshError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse(&bytes, &file)
}

/// True when `bytes` is sized like a binary STL with the triangle count in its header.
pub fn looks_binary(bytes: &[u8]) -> bool {
    binary_count(bytes).is_some_and(|n| bytes.len() as u64 == 84 + 50 * n)
}

fn binary_count(bytes: &[u8]) -> Option<u64> {
    let c = bytes.get(80..84)?;
    Some(u64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]])))
}

/// True when `bytes` starts like an ASCII STL ("solid").
pub fn looks_ascii(bytes: &[u8]) -> bool {
    let bytes = super::strip_bom(bytes);
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    bytes[start..].starts_with(b"solid")
}

/// True for a binary file whose header starts with "solid" (SolidWorks and others
/// write one) but whose size does not match its count: it has a NUL byte before any
/// ASCII STL keyword. An ASCII file with NUL padding at its end has its facets first,
/// and gets the text reader's "binary data at line N" instead.
fn truncated_binary(bytes: &[u8]) -> bool {
    let Some(nul) = bytes.iter().position(|&b| b == 0) else {
        return false;
    };
    let text = String::from_utf8_lossy(&bytes[..nul]);
    !text.split_whitespace().any(|w| w == "facet" || w == "endsolid")
}

/// Parses STL bytes; `file` names them in errors and becomes the mesh name.
pub fn parse(bytes: &[u8], file: &str) -> Result<Mesh, MeshError> {
    let data: Vec<u8>;
    let input: &[u8] = if looks_binary(bytes) {
        // stl_io decides by the "solid " prefix; hide it so it takes the binary path.
        if bytes.starts_with(b"solid") {
            let mut d = bytes.to_vec();
            d[..5].copy_from_slice(b"SOLID");
            data = d;
            &data
        } else {
            bytes
        }
    } else if looks_ascii(bytes) && !truncated_binary(bytes) {
        let text = super::text_of(bytes, file, "ASCII STL")?;
        prescan_ascii(&text, file)?;
        return parse_ascii(&text, file);
    } else {
        let detail = match binary_count(bytes) {
            // SolidWorks and others start a binary header with "solid".
            Some(n) if looks_ascii(bytes) => format!(
                "binary STL (NUL bytes after a \"solid\" header) of the wrong size: header says {n} triangles = {} bytes, file has {} (truncated?)",
                84 + 50 * n,
                bytes.len()
            ),
            Some(n) => format!(
                "not an STL file: not ASCII (no \"solid\") and not binary (header says {n} triangles = {} bytes, file has {})",
                84 + 50 * n,
                bytes.len()
            ),
            None => format!(
                "not an STL file: {} bytes, shorter than a binary STL header",
                bytes.len()
            ),
        };
        return Err(MeshError::Binary {
            file: file.to_string(),
            detail,
        });
    };

    let mut mesh = Mesh {
        name: file.to_string(),
        groups: vec![stem(file)],
        ..Default::default()
    };
    read_triangles(input, file, 0, &mut mesh, &mut HashMap::new())?;
    Ok(mesh)
}

/// An ASCII STL file's solids, each read by stl_io (which reads only the first solid
/// of a file; CAD tools write an assembly as one solid per part). One solid keeps the
/// group named after the file, as a binary file does; several get a group each, named
/// after the solid (or `FILE-k` when it has no name).
fn parse_ascii(text: &str, file: &str) -> Result<Mesh, MeshError> {
    // (name, first line, text for stl_io) per solid.
    let mut solids: Vec<(String, String)> = Vec::new();
    let mut open = false;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        let first = t.split_whitespace().next();
        let syntax = |message: String| MeshError::Syntax {
            file: file.to_string(),
            line: i + 1,
            message,
        };
        if !open {
            match first {
                Some("solid") => {
                    // stl_io wants "solid NAME" with a space; a bare "solid" is legal STL.
                    let name = t["solid".len()..].trim().to_string();
                    let shown = if name.is_empty() { "unnamed" } else { name.as_str() };
                    solids.push((name.clone(), format!("solid {shown}\n")));
                    open = true;
                }
                // Before the first solid only blank lines (the sniff saw "solid" first).
                Some(w) if solids.is_empty() => {
                    return Err(syntax(format!("expected `solid NAME`, found {w:?}")));
                }
                // After the last `endsolid`, what exporters add (a comment line, a DOS
                // end-of-file byte) is not geometry: skipped, as stl_io skips it.
                _ => {}
            }
            continue;
        }
        if first == Some("solid") {
            let name = solids.last().map_or("", |s| s.0.as_str());
            return Err(syntax(format!(
                "`solid` inside solid {name:?}, which has no `endsolid` before it"
            )));
        }
        if let Some((_, body)) = solids.last_mut() {
            body.push_str(line);
            body.push('\n');
        }
        if first == Some("endsolid") {
            open = false;
        }
    }
    let stem = stem(file);
    let mut mesh = Mesh {
        name: file.to_string(),
        ..Default::default()
    };
    let mut index = HashMap::new();
    let several = solids.len() > 1;
    for (k, (name, body)) in solids.iter().enumerate() {
        let group = match (several, name.is_empty()) {
            (false, _) => stem.clone(),
            (true, true) => format!("{stem}-{}", k + 1),
            (true, false) => name.clone(),
        };
        let g = match mesh.groups.iter().position(|n| *n == group) {
            Some(g) => g,
            None => {
                mesh.groups.push(group);
                mesh.groups.len() - 1
            }
        } as u32;
        let before = mesh.triangles.len();
        read_triangles(body.as_bytes(), file, before, &mut mesh, &mut index)?;
        mesh.tri_group.truncate(before);
        mesh.tri_group.resize(mesh.triangles.len(), g);
    }
    if mesh.groups.is_empty() {
        mesh.groups.push(stem);
    }
    Ok(mesh)
}

/// Appends the triangles stl_io reads from `input` to `mesh` (group 0), welding
/// corners with identical bits through `index` so that the mesh is indexed like the
/// others; `before` triangles precede them (for the numbers in errors).
fn read_triangles(
    input: &[u8],
    file: &str,
    before: usize,
    mesh: &mut Mesh,
    index: &mut HashMap<[u32; 3], u32>,
) -> Result<(), MeshError> {
    let mut cursor = Cursor::new(input);
    let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| MeshError::Stl {
        file: file.to_string(),
        message: e.to_string(),
    })?;
    for (t, tri) in reader.enumerate() {
        let t = before + t;
        let tri = tri.map_err(|e| MeshError::Stl {
            file: file.to_string(),
            message: format!("triangle {}: {e}", t + 1),
        })?;
        let mut ids = [0u32; 3];
        for (k, v) in tri.vertices.iter().enumerate() {
            let p = v.0;
            if !p.iter().all(|x| x.is_finite()) {
                return Err(MeshError::NonFinite {
                    file: file.to_string(),
                    at: format!("triangle {}", t + 1),
                });
            }
            let key = [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
            let next = mesh.vertices.len() as u32;
            ids[k] = *index.entry(key).or_insert_with(|| {
                mesh.vertices
                    .push(DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])));
                next
            });
        }
        mesh.triangles.push(ids);
        mesh.tri_group.push(0);
    }
    Ok(())
}

fn stem(file: &str) -> String {
    std::path::Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "stl".to_string())
}

fn prescan_ascii(text: &str, file: &str) -> Result<(), MeshError> {
    for (i, raw) in text.lines().enumerate() {
        let mut words = raw.split_whitespace();
        if words.next() != Some("vertex") {
            continue;
        }
        let nums: Vec<&str> = words.collect();
        if nums.len() != 3 {
            return Err(MeshError::Syntax {
                file: file.to_string(),
                line: i + 1,
                message: format!("vertex needs 3 coordinates, found {}", nums.len()),
            });
        }
        for w in nums {
            let x: f64 = w.parse().map_err(|_| MeshError::Syntax {
                file: file.to_string(),
                line: i + 1,
                message: format!("vertex coordinate {w:?} is not a number"),
            })?;
            if !x.is_finite() || x.abs() > f64::from(f32::MAX) {
                return Err(MeshError::NonFinite {
                    file: file.to_string(),
                    at: format!("line {}", i + 1),
                });
            }
        }
    }
    Ok(())
}
