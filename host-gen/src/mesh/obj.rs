//! Wavefront OBJ, through tobj.
//!
//! tobj does the parsing (fan triangulation, single index, negative indices). Its
//! `LoadError` has no line or path, so the text is first scanned here (`prescan`):
//! `v`, `vt`, `vn` and `f` lines that tobj would reject, or that refer to vertices
//! that do not exist, fail with their line number. The scan also hands tobj faces
//! that are not convex already ear-clipped, and coordinates relative to the mesh's
//! centre when it lies far from the origin (tobj stores `f32`). All models and groups
//! are merged into one [`Mesh`]; each triangle keeps its group (`g`/`o`) and
//! material (`usemtl`) as the group name `group` or `group/material`.
//!
//! Materials come from the `usemtl` names in the OBJ itself; the `.mtl` file is never
//! opened, so a missing one cannot fail the load (the BRDF comes from salatr's own
//! material table, keyed by these names).

use glam::DVec3;

use super::{Mesh, MeshError, text_lines, text_of};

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
    let Prescan {
        materials,
        clean,
        centre,
    } = prescan(&text, file)?;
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
                        .push(DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) + centre);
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

/// A line without its `#` comment, trimmed. A comment starts at a `#` that begins the
/// line or follows white space (`f 1 2 3 # lid`); a `#` inside a word is part of it
/// (`g part#1`, `usemtl paint#2`: Blender writes such names as they are).
fn uncommented(raw: &str) -> &str {
    let mut prev_space = true;
    for (i, c) in raw.char_indices() {
        if c == '#' && prev_space {
            return raw[..i].trim();
        }
        prev_space = c.is_whitespace();
    }
    raw.trim()
}

/// How many of its own sizes from the origin a mesh must lie for [`far_centre`].
const FAR: f64 = 1000.0;

/// Above this many corners a face that is not convex is refused rather than cut
/// into triangles (ear clipping is quadratic to cubic in the corners).
const MAX_CLIPPED_CORNERS: usize = 256;

/// What [`prescan`] hands on: the `usemtl` names in order of first use, the text for
/// tobj, and the point subtracted from every vertex in that text (to be added back).
struct Prescan {
    materials: Vec<String>,
    clean: String,
    centre: DVec3,
}

/// Checks `v`, `vt`, `vn` and `f` lines with line numbers and returns the text for
/// tobj ([`Prescan`]):
/// - every line without its comment (tobj rejects `f 1 2 3 # lid`), at `\n` line ends;
/// - every `v` line cut to its three coordinates: tobj rejects a file in which only
///   some `v` lines carry a colour, and salatr has no use for vertex colours;
/// - coordinates relative to the bounding box's centre when the box lies farther from
///   the origin than its own size (a geo-referenced export): tobj stores `f32`, which
///   at 10^6 m from the origin rounds to 6 cm; relative to the centre it keeps
///   `6e-8` of the mesh's size. Other files keep their coordinates as written.
/// - faces of more than three corners that are not convex cut into triangles by ear
///   clipping (in the plane of their Newell normal, keeping their winding); tobj
///   would fan them from the first corner, which fills in a notch. Convex faces are
///   left to tobj's fan, which is right for them.
///
/// A face's texture-coordinate and normal indices (`v/vt/vn`) are checked as its
/// vertex indices are, against the `vt` and `vn` lines, when the file has any (tobj
/// ignores them otherwise): tobj multiplies them unchecked, so an index near
/// `isize::MAX` (or a negative one beyond the lines before it) overflowed there.
fn prescan(text: &str, file: &str) -> Result<Prescan, MeshError> {
    let syntax = |line: usize, message: String| MeshError::Syntax {
        file: file.to_string(),
        line,
        message,
    };
    let number = |line: usize, w: &str, what: &str| {
        w.parse::<f64>()
            .map_err(|_| syntax(line, format!("{what} {w:?} is not a number")))
    };
    // First pass: the vertices (faces may refer forward), `vt` and `vn` lines.
    let mut pos: Vec<DVec3> = Vec::new();
    let mut n_tn: [i64; 2] = [0, 0];
    for (i, raw) in text_lines(text).enumerate() {
        let line_no = i + 1;
        let mut words = uncommented(raw).split_whitespace();
        match words.next() {
            Some("v") => {
                let nums: Vec<&str> = words.collect();
                if nums.len() < 3 {
                    return Err(syntax(
                        line_no,
                        format!("vertex needs 3 coordinates, found {}", nums.len()),
                    ));
                }
                let mut p = [0.0; 3];
                for (x, w) in p.iter_mut().zip(&nums[..3]) {
                    *x = number(line_no, w, "vertex coordinate")?;
                    if !x.is_finite() {
                        return Err(MeshError::NonFinite {
                            file: file.to_string(),
                            at: format!("line {line_no}"),
                        });
                    }
                    if x.abs() > f64::from(f32::MAX) {
                        return Err(syntax(
                            line_no,
                            format!("vertex coordinate {w} is beyond f32's range (3.4e38)"),
                        ));
                    }
                }
                pos.push(DVec3::from_array(p));
            }
            Some(kind @ ("vt" | "vn")) => {
                let (k, need, what) = if kind == "vt" {
                    (0, 2, "texture coordinate")
                } else {
                    (1, 3, "normal")
                };
                let nums: Vec<&str> = words.take(need).collect();
                if nums.len() < need {
                    return Err(syntax(
                        line_no,
                        format!("`{kind}` needs {need} numbers, found {}", nums.len()),
                    ));
                }
                for w in nums {
                    number(line_no, w, what)?;
                }
                n_tn[k] += 1;
            }
            _ => {}
        }
    }
    let nv = pos.len() as i64;
    let centre = far_centre(&pos);
    // Second pass: faces, materials, and the text for tobj.
    let mut materials: Vec<String> = Vec::new();
    let mut pending_tn: [Vec<(usize, i64, i64)>; 2] = [Vec::new(), Vec::new()];
    let mut nv_so_far: i64 = 0;
    let mut tn_so_far: [i64; 2] = [0, 0];
    let mut clean = String::with_capacity(text.len());
    let mut next_v = 0usize;
    for (i, raw) in text_lines(text).enumerate() {
        let line_no = i + 1;
        let line = uncommented(raw);
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let p = pos.get(next_v).copied().unwrap_or_default() - centre;
                next_v += 1;
                nv_so_far += 1;
                if centre == DVec3::ZERO {
                    let nums: Vec<&str> = words.take(3).collect();
                    clean.push_str("v ");
                    clean.push_str(&nums.join(" "));
                } else {
                    clean.push_str(&format!("v {} {} {}", p.x, p.y, p.z));
                }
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
                let mut corners = Vec::with_capacity(refs.len());
                for r in &refs {
                    let mut parts = r.split('/');
                    let v = parts.next().unwrap_or("");
                    let idx: i64 = v
                        .parse()
                        .map_err(|_| syntax(line_no, format!("face vertex {r:?} is not an index")))?;
                    for (kind, part) in parts.by_ref().take(2).enumerate() {
                        if part.is_empty() {
                            continue;
                        }
                        let k: i64 = part
                            .parse()
                            .map_err(|_| syntax(line_no, format!("face vertex {r:?} is not an index")))?;
                        pending_tn[kind].push((line_no, k, tn_so_far[kind]));
                    }
                    if parts.next().is_some() {
                        return Err(syntax(
                            line_no,
                            format!("face vertex {r:?} has more than three indices (v/vt/vn)"),
                        ));
                    }
                    let at = if idx > 0 { idx - 1 } else { nv_so_far + idx };
                    if idx == 0 || at < 0 || at >= nv {
                        return Err(MeshError::IndexOutOfRange {
                            file: file.to_string(),
                            at: format!("line {line_no}"),
                            index: idx,
                            vertices: if idx < 0 { nv_so_far as usize } else { nv as usize },
                        });
                    }
                    corners.push(pos[at as usize]);
                }
                if refs.len() > 3
                    && let Some(tris) = clip_if_concave(&corners, file, line_no)?
                {
                    for [a, b, c] in tris {
                        clean.push_str(&format!("f {} {} {}\n", refs[a], refs[b], refs[c]));
                    }
                    continue;
                }
            }
            Some("vt") => tn_so_far[0] += 1,
            Some("vn") => tn_so_far[1] += 1,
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
        clean.push_str(line);
        clean.push('\n');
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
    Ok(Prescan {
        materials,
        clean,
        centre,
    })
}
/// The centre of `pos`'s bounding box when the box lies farther from the origin than
/// [`FAR`] times its own largest side (then `f32` coordinates would lose more than
/// `6e-5` of the mesh's size), else zero: the coordinates go to tobj as written, so
/// an ordinary file (a part placed a few sizes from the origin) reads as it always did.
fn far_centre(pos: &[DVec3]) -> DVec3 {
    let Some(&first) = pos.first() else {
        return DVec3::ZERO;
    };
    let (lo, hi) = pos.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let centre = 0.5 * (lo + hi);
    if centre.abs().max_element() > FAR * (hi - lo).max_element() && centre.is_finite() {
        centre
    } else {
        DVec3::ZERO
    }
}

/// A polygon's triangles as corner triples, by ear clipping in the plane of its Newell
/// normal, or `None` when tobj's fan from the first corner is right for it: every fan
/// triangle turns the polygon's way (or has no area) and together they sweep less than
/// a full turn about that corner, so they tile it. That holds for every convex face,
/// and for a nearly convex one whose exported decimals make a few corners turn back by
/// a hair, so neither changes; a face with no area also gets `None` (degenerate
/// triangles are dropped later). The triangles keep the polygon's winding. Repeated and
/// collinear corners are cut away without a triangle when no ear is left (they hold no
/// area). A polygon that is not simple (no ear and no such corner) gets `None`: there
/// is no right answer for it, and the fan is what every OBJ reader does.
fn clip_if_concave(p: &[DVec3], file: &str, line: usize) -> Result<Option<Vec<[usize; 3]>>, MeshError> {
    let n = p.len();
    // About the polygon's own centre, so tolerances scale with the polygon, not with
    // its distance from the origin.
    let c = p.iter().sum::<DVec3>() / n as f64;
    let p: Vec<DVec3> = p.iter().map(|&v| v - c).collect();
    let normal = (0..n).fold(DVec3::ZERO, |acc, i| {
        let (a, b) = (p[i], p[(i + 1) % n]);
        acc + DVec3::new(
            (a.y - b.y) * (a.z + b.z),
            (a.z - b.z) * (a.x + b.x),
            (a.x - b.x) * (a.y + b.y),
        )
    });
    if normal.length_squared() <= 0.0 || !normal.is_finite() {
        return Ok(None);
    }
    // Drop the normal's largest axis; swap the other two if that axis points down, so
    // the polygon runs counter-clockwise in the plane.
    let ax = normal.abs().max_position();
    let (u, w) = [(1, 2), (2, 0), (0, 1)][ax];
    let q: Vec<(f64, f64)> = if normal[ax] > 0.0 {
        p.iter().map(|v| (v[u], v[w])).collect()
    } else {
        p.iter().map(|v| (v[w], v[u])).collect()
    };
    let cross = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
    let size = q
        .iter()
        .map(|&(x, y)| x.abs().max(y.abs()))
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    // Twice the area below which a triangle counts as flat: rounding of coordinates
    // written to 1e-9 of the polygon's size.
    let tol = 1e-9 * size * size;
    let fan_ok = {
        let o = q[0];
        let mut sweep = 0.0;
        let mut ok = true;
        for i in 1..n - 1 {
            let (a, b) = ((q[i].0 - o.0, q[i].1 - o.1), (q[i + 1].0 - o.0, q[i + 1].1 - o.1));
            let z = a.0 * b.1 - a.1 * b.0;
            ok &= z >= -tol;
            sweep += z.atan2(a.0 * b.0 + a.1 * b.1);
        }
        ok && sweep < std::f64::consts::TAU - 1e-6
    };
    if fan_ok {
        return Ok(None);
    }
    if n > MAX_CLIPPED_CORNERS {
        return Err(MeshError::Syntax {
            file: file.to_string(),
            line,
            message: format!(
                "a face of {n} corners that a fan from its first corner does not cover (more than {MAX_CLIPPED_CORNERS} to cut into ears): triangulate it when exporting"
            ),
        });
    }
    // A point blocks an ear when it lies in the ear's triangle or on its edges.
    let inside = |a: (f64, f64), b: (f64, f64), c: (f64, f64), x: (f64, f64)| {
        cross(a, b, x) >= -tol && cross(b, c, x) >= -tol && cross(c, a, x) >= -tol
    };
    let mut left: Vec<usize> = (0..n).collect();
    let mut tris = Vec::with_capacity(n - 2);
    // The search for the next ear starts beside the last one cut, where a new ear
    // usually is (a spiral has ears only at its ends): quadratic in the corners
    // rather than cubic.
    let mut last = 0;
    while left.len() > 3 {
        let m = left.len();
        let from = last.min(m - 1);
        let corner = |i: usize| (left[(i + m - 1) % m], left[i], left[(i + 1) % m]);
        let ear = (from..m).chain(0..from).find(|&i| {
            let (a, b, c) = corner(i);
            cross(q[a], q[b], q[c]) > tol
                && left.iter().all(|&o| {
                    o == a
                        || o == b
                        || o == c
                        || q[o] == q[a]
                        || q[o] == q[b]
                        || q[o] == q[c]
                        || !inside(q[a], q[b], q[c], q[o])
                })
        });
        match ear {
            Some(i) => {
                let (a, b, c) = corner(i);
                tris.push([a, b, c]);
                left.remove(i);
                last = i.saturating_sub(1);
            }
            None => {
                // A repeated or collinear corner holds no area: cut it away.
                let Some(i) = (0..m).find(|&i| {
                    let (a, b, c) = corner(i);
                    cross(q[a], q[b], q[c]).abs() <= tol
                }) else {
                    return Ok(None);
                };
                left.remove(i);
                last = i.saturating_sub(1);
            }
        }
    }
    tris.push([left[0], left[1], left[2]]);
    Ok(Some(tris))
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
