//! Wavefront OBJ, through tobj.
//!
//! tobj does the parsing (triangulation, single index, negative indices). Its
//! `LoadError` has no line or path, so the text is first scanned here: `v` lines
//! whose coordinates are missing, NaN or infinite, and `f` lines that refer to
//! vertices that do not exist, fail with their line number. All models and groups
//! are merged into one [`Mesh`]; each triangle keeps its group (`g`/`o`) and
//! material (`usemtl`) as the group name `group` or `group/material`.
//!
//! Materials come from the `usemtl` names in the OBJ itself; the `.mtl` file is never
//! opened, so a missing one cannot fail the load (the BRDF comes from salatr's own
//! material table, keyed by these names).

use glam::DVec3;

use super::{Mesh, MeshError, text_of};

/// Loads an OBJ file (file coordinates, not normalised).
pub fn load(path: &std::path::Path) -> Result<Mesh, MeshError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| MeshError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse(&bytes, &file)
}

/// Parses OBJ text; `file` names it in errors and becomes the mesh name.
pub fn parse(bytes: &[u8], file: &str) -> Result<Mesh, MeshError> {
    let text = text_of(bytes, file, "OBJ")?;
    let (materials, clean) = prescan(text, file)?;
    let opts = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::BufReader::new(clean.as_bytes());
    let (models, _) = tobj::load_obj_buf(&mut reader, &opts, |_mtl_path| {
        // Stand-in materials named after the OBJ's own `usemtl` lines.
        let mats = materials
            .iter()
            .map(|n| tobj::Material {
                name: n.clone(),
                ..Default::default()
            })
            .collect::<Vec<_>>();
        let map = materials.iter().enumerate().map(|(i, n)| (n.clone(), i)).collect();
        Ok((mats, map))
    })
    .map_err(|e| MeshError::Obj {
        file: file.to_string(),
        message: e.to_string(),
    })?;

    let mut mesh = Mesh {
        name: file.to_string(),
        ..Default::default()
    };
    let mut weld: std::collections::HashMap<[u32; 3], u32> = std::collections::HashMap::new();
    for model in &models {
        let m = &model.mesh;
        let group_name = match m.material_id.and_then(|id| materials.get(id)) {
            Some(mat) => format!("{}/{}", model.name, mat),
            None => model.name.clone(),
        };
        let g = match mesh.groups.iter().position(|n| *n == group_name) {
            Some(g) => g,
            None => {
                mesh.groups.push(group_name);
                mesh.groups.len() - 1
            }
        } as u32;
        // tobj gives every model its own copy of the vertices it uses; weld them back
        // (by exact position) so that groups share edges as they do in the file.
        let ids: Vec<u32> = m
            .positions
            .chunks_exact(3)
            .map(|p| {
                let key = [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
                let next = mesh.vertices.len() as u32;
                *weld.entry(key).or_insert_with(|| {
                    mesh.vertices
                        .push(DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])));
                    next
                })
            })
            .collect();
        for (t, tri) in m.indices.chunks_exact(3).enumerate() {
            let corner = |i: u32| ids.get(i as usize).copied();
            let (Some(a), Some(b), Some(c)) = (corner(tri[0]), corner(tri[1]), corner(tri[2])) else {
                // The prescan makes this unreachable for well-formed text; keep the
                // check so that a tobj surprise is an error, not a panic.
                return Err(MeshError::IndexOutOfRange {
                    file: file.to_string(),
                    at: format!("group {} triangle {}", model.name, t + 1),
                    index: i64::from(tri.iter().copied().max().unwrap_or(0)) + 1,
                    vertices: ids.len(),
                });
            };
            mesh.triangles.push([a, b, c]);
            mesh.tri_group.push(g);
        }
    }
    Ok(mesh)
}

/// Checks `v` and `f` lines with line numbers. Returns the `usemtl` names in order of
/// first use, and the text for tobj with every `v` line cut to its three coordinates:
/// tobj rejects a file in which only some `v` lines carry a colour, and salatr has no
/// use for vertex colours.
///
/// A face's texture-coordinate and normal indices (`v/vt/vn`) are checked as its
/// vertex indices are, against the `vt` and `vn` lines, when the file has any (tobj
/// ignores them otherwise): tobj multiplies them unchecked, so an index near
/// `isize::MAX` (or a negative one beyond the lines before it) overflowed there.
fn prescan(text: &str, file: &str) -> Result<(Vec<String>, String), MeshError> {
    let syntax = |line: usize, message: String| MeshError::Syntax {
        file: file.to_string(),
        line,
        message,
    };
    let mut nv: i64 = 0;
    let mut materials: Vec<String> = Vec::new();
    // Face references are checked against the final vertex count (tobj resolves them
    // after reading the whole file), negative ones against the count so far.
    let mut pending: Vec<(usize, i64)> = Vec::new();
    // The same for texture-coordinate (0) and normal (1) indices: (line, index, lines
    // of that kind so far), and the number of `vt` and `vn` lines.
    let mut pending_tn: [Vec<(usize, i64, i64)>; 2] = [Vec::new(), Vec::new()];
    let mut n_tn: [i64; 2] = [0, 0];
    let mut clean = String::with_capacity(text.len());
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let nums: Vec<&str> = words.collect();
                if nums.len() < 3 {
                    return Err(syntax(
                        line_no,
                        format!("vertex needs 3 coordinates, found {}", nums.len()),
                    ));
                }
                for w in &nums[..3] {
                    let x: f64 = w
                        .parse()
                        .map_err(|_| syntax(line_no, format!("vertex coordinate {w:?} is not a number")))?;
                    if !x.is_finite() || x.abs() > f64::from(f32::MAX) {
                        return Err(MeshError::NonFinite {
                            file: file.to_string(),
                            at: format!("line {line_no}"),
                        });
                    }
                }
                nv += 1;
                clean.push_str("v ");
                clean.push_str(&nums[..3].join(" "));
                clean.push('\n');
                continue;
            }
            Some("f") => {
                let refs: Vec<&str> = words.collect();
                if refs.len() < 3 {
                    return Err(syntax(
                        line_no,
                        format!("face needs at least 3 vertices, found {}", refs.len()),
                    ));
                }
                for r in refs {
                    let mut parts = r.split('/');
                    let v = parts.next().unwrap_or("");
                    let idx: i64 = v
                        .parse()
                        .map_err(|_| syntax(line_no, format!("face vertex {r:?} is not an index")))?;
                    for (kind, part) in parts.take(2).enumerate() {
                        if part.is_empty() {
                            continue;
                        }
                        let k: i64 = part
                            .parse()
                            .map_err(|_| syntax(line_no, format!("face vertex {r:?} is not an index")))?;
                        pending_tn[kind].push((line_no, k, n_tn[kind]));
                    }
                    if idx == 0 || (idx < 0 && nv + idx < 0) {
                        return Err(MeshError::IndexOutOfRange {
                            file: file.to_string(),
                            at: format!("line {line_no}"),
                            index: idx,
                            vertices: nv as usize,
                        });
                    }
                    if idx > 0 {
                        pending.push((line_no, idx));
                    }
                }
            }
            Some("vt") => n_tn[0] += 1,
            Some("vn") => n_tn[1] += 1,
            Some("usemtl") => {
                let name = line
                    .split_once(char::is_whitespace)
                    .map(|(_, n)| n.trim())
                    .unwrap_or("");
                if name.is_empty() {
                    return Err(syntax(line_no, "usemtl without a material name".into()));
                }
                if !materials.iter().any(|m| m == name) {
                    materials.push(name.to_string());
                }
            }
            _ => {}
        }
        clean.push_str(raw);
        clean.push('\n');
    }
    if let Some(&(line_no, idx)) = pending.iter().find(|(_, idx)| *idx > nv) {
        return Err(MeshError::IndexOutOfRange {
            file: file.to_string(),
            at: format!("line {line_no}"),
            index: idx,
            vertices: nv as usize,
        });
    }
    for (kind, (refs, &n)) in pending_tn.iter().zip(&n_tn).enumerate() {
        if n == 0 {
            continue;
        }
        let (name, lines) = [("texture-coordinate", "vt"), ("normal", "vn")][kind];
        let bad = refs
            .iter()
            .find(|&&(_, k, before)| k == 0 || k > n || (k < 0 && before + k < 0));
        if let Some(&(line_no, k, before)) = bad {
            let have = if k < 0 {
                format!("{before} `{lines}` lines before it")
            } else {
                format!("the file has {n} `{lines}` lines")
            };
            return Err(syntax(line_no, format!("face {name} index {k} out of range ({have})")));
        }
    }
    Ok((materials, clean))
}

/// Writes `mesh` as OBJ text with one `g` per group. Coordinates use Rust's shortest
/// round-trip formatting, so reading the file back gives the same positions (to f32,
/// which is what tobj stores).
pub fn to_obj_string(mesh: &Mesh) -> String {
    use std::fmt::Write;
    let mut s = String::with_capacity(mesh.vertices.len() * 40 + mesh.triangles.len() * 24);
    let _ = writeln!(s, "# {} (salatr host-gen; metres, x forward, y left, z up)", mesh.name);
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {} {} {}", v.x, v.y, v.z);
    }
    let mut current: Option<u32> = None;
    // Faces grouped by group, in first-appearance order, so each group has one `g`.
    let ngroups = mesh.groups.len().max(1);
    let mut by_group: Vec<Vec<usize>> = vec![Vec::new(); ngroups];
    for (t, _) in mesh.triangles.iter().enumerate() {
        let g = mesh.tri_group.get(t).copied().unwrap_or(0) as usize;
        by_group[g.min(ngroups - 1)].push(t);
    }
    for (g, tris) in by_group.iter().enumerate() {
        if tris.is_empty() {
            continue;
        }
        if current != Some(g as u32) {
            let name = mesh.groups.get(g).map(String::as_str).unwrap_or("default");
            // OBJ group names are single words.
            let name: String = name.chars().map(|c| if c.is_whitespace() { '_' } else { c }).collect();
            let _ = writeln!(s, "g {name}");
            current = Some(g as u32);
        }
        for &t in tris {
            let [a, b, c] = mesh.triangles[t];
            let _ = writeln!(s, "f {} {} {}", a + 1, b + 1, c + 1);
        }
    }
    s
}
