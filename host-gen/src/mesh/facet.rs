//! ACAD / DEMACO ".facet" files (`reference/facet-format.md`).
//!
//! ```text
//! <title>                      units only stated here, e.g. "... (Units mm)"
//! <nparts>
//! per part: <name> / 0 / <npoints> [0 0] / npoints x y z lines /
//!           <nsubparts> / per sub-part: <name> / <nfacets> <nvpf> /
//!           nfacets lines "i1 .. i_nvpf <mat> <comp> [more ints]"
//! ```
//! Both vertex-count variants are accepted, extra integers on facet lines are ignored,
//! indices are 1-based and local to the part, blank lines are skipped. Each part
//! becomes a group. Polygons with more than 3 vertices are split into a fan. A
//! non-zero mirror flag is rejected: no public source says what it means.

use glam::DVec3;

use super::{Mesh, MeshError, Units};

/// A parsed facet file: the mesh in file units and the units its title names.
#[derive(Clone, Debug, PartialEq)]
pub struct FacetFile {
    /// Mesh in file coordinates (not normalised).
    pub mesh: Mesh,
    /// Units stated by the title, if it states any.
    pub units: Option<Units>,
}

/// Loads a facet file (file coordinates, not normalised).
pub fn load(path: &std::path::Path) -> Result<Mesh, MeshError> {
    Ok(load_with_units(path)?.mesh)
}

/// Loads a facet file and the units its title names.
pub fn load_with_units(path: &std::path::Path) -> Result<FacetFile, MeshError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| MeshError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse(&bytes, &file)
}

/// The units a title line names ("Units mm", "inches", ...), if any.
pub fn units_from_title(title: &str) -> Option<Units> {
    let lower = title.to_ascii_lowercase();
    let words: Vec<&str> = lower
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    let unit_word = |w: &str| match w {
        "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => Some(Units::Mm),
        "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => Some(Units::Cm),
        "inch" | "inches" => Some(Units::In),
        "meter" | "meters" | "metre" | "metres" => Some(Units::M),
        _ => None,
    };
    // "units in" / "units m": short words are only trusted right after "units".
    for pair in words.windows(2) {
        if pair[0] == "units" || pair[0] == "unit" {
            match pair[1] {
                "in" => return Some(Units::In),
                "m" => return Some(Units::M),
                w => {
                    if let Some(u) = unit_word(w) {
                        return Some(u);
                    }
                }
            }
        }
    }
    words.iter().find_map(|w| unit_word(w))
}

struct Lines<'a> {
    file: &'a str,
    inner: std::iter::Enumerate<std::str::Lines<'a>>,
    last: usize,
}

impl<'a> Lines<'a> {
    /// The next non-blank line and its 1-based number.
    fn next(&mut self, what: &str) -> Result<(usize, &'a str), MeshError> {
        for (i, l) in self.inner.by_ref() {
            self.last = i + 1;
            let t = l.trim();
            if !t.is_empty() {
                return Ok((i + 1, t));
            }
        }
        Err(MeshError::Syntax {
            file: self.file.to_string(),
            line: self.last + 1,
            message: format!("file ends where {what} was expected"),
        })
    }

    fn err(&self, line: usize, message: String) -> MeshError {
        MeshError::Syntax {
            file: self.file.to_string(),
            line,
            message,
        }
    }

    /// A line of integers, at least `min` of them.
    fn ints(&mut self, what: &str, min: usize) -> Result<(usize, Vec<i64>), MeshError> {
        let (n, l) = self.next(what)?;
        let v: Result<Vec<i64>, _> = l.split_whitespace().map(str::parse::<i64>).collect();
        match v {
            Ok(v) if v.len() >= min => Ok((n, v)),
            _ => Err(self.err(n, format!("expected {what} (integers), found {l:?}"))),
        }
    }

    fn count(&mut self, what: &str) -> Result<(usize, usize), MeshError> {
        let (n, v) = self.ints(what, 1)?;
        usize::try_from(v[0])
            .map(|c| (n, c))
            .map_err(|_| self.err(n, format!("{what} {} is negative", v[0])))
    }
}

/// Parses facet-file bytes; `file` names them in errors and becomes the mesh name.
pub fn parse(bytes: &[u8], file: &str) -> Result<FacetFile, MeshError> {
    let text = super::text_of(bytes, file, "facet")?;
    let mut lines = Lines {
        file,
        inner: text.lines().enumerate(),
        last: 0,
    };
    let (_, title) = lines.next("the title line")?;
    let units = units_from_title(title);
    let (_, nparts) = lines.count("the number of parts")?;
    let mut mesh = Mesh {
        name: file.to_string(),
        ..Default::default()
    };
    for _ in 0..nparts {
        let (_, name) = lines.next("a part name")?;
        let name = name.to_string();
        let (n, mirror) = lines.ints("the mirror flag", 1)?;
        if mirror[0] != 0 {
            return Err(lines.err(
                n,
                format!("part {name:?}: mirror flag {} is not supported (only 0)", mirror[0]),
            ));
        }
        let (_, npoints) = lines.count("the vertex count")?;
        let base = mesh.vertices.len();
        for _ in 0..npoints {
            let (n, l) = lines.next("a vertex")?;
            let nums: Result<Vec<f64>, _> = l.split_whitespace().map(str::parse::<f64>).collect();
            let nums = match nums {
                Ok(v) if v.len() == 3 => v,
                _ => {
                    return Err(lines.err(n, format!("part {name:?}: expected a vertex \"x y z\", found {l:?}")));
                }
            };
            if nums.iter().any(|x| !x.is_finite()) {
                return Err(MeshError::NonFinite {
                    file: file.to_string(),
                    at: format!("line {n}"),
                });
            }
            mesh.vertices.push(DVec3::new(nums[0], nums[1], nums[2]));
        }
        let group = match mesh.groups.iter().position(|g| *g == name) {
            Some(g) => g,
            None => {
                mesh.groups.push(name.clone());
                mesh.groups.len() - 1
            }
        } as u32;
        let (_, nsub) = lines.count("the number of sub-parts")?;
        for _ in 0..nsub {
            let _ = lines.next("a sub-part name")?;
            let (n, counts) = lines.ints("\"nfacets nvertices-per-facet\"", 2)?;
            let (Ok(nfacets), Ok(nvpf)) = (usize::try_from(counts[0]), usize::try_from(counts[1])) else {
                return Err(lines.err(n, "negative facet count".into()));
            };
            if nvpf < 3 {
                return Err(lines.err(n, format!("part {name:?}: {nvpf} vertices per facet (need 3 or more)")));
            }
            for f in 0..nfacets {
                let (n, ids) = lines.ints("a facet line", nvpf)?;
                let mut local = Vec::with_capacity(nvpf);
                for &i in &ids[..nvpf] {
                    if i < 1 || i as u64 > npoints as u64 {
                        return Err(MeshError::IndexOutOfRange {
                            file: file.to_string(),
                            at: format!("line {n} (part {name:?} facet {})", f + 1),
                            index: i,
                            vertices: npoints,
                        });
                    }
                    local.push((base + i as usize - 1) as u32);
                }
                for k in 1..nvpf - 1 {
                    mesh.triangles.push([local[0], local[k], local[k + 1]]);
                    mesh.tri_group.push(group);
                }
            }
        }
    }
    Ok(FacetFile { mesh, units })
}
