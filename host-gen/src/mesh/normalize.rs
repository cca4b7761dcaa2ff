//! Normalisation of a mesh in file units and axes into the target frame
//! (`DESIGN.md` section 2): metres, x forward, y left, z up (right-handed), the
//! footprint's x-y bounding-box centre at the origin and the lowest vertex at z = 0.
//!
//! Degenerate triangles (a repeated index or zero area) are dropped here, once, for
//! every format, and unreferenced vertices are removed so that they cannot shift the
//! bounds.

use std::fmt;

use glam::DVec3;

use super::{Mesh, MeshError};

/// Meshes larger than this (any extent, after units) are rejected as a units mistake.
pub const MAX_EXTENT_M: f64 = 1000.0;

/// Length unit of the file's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Units {
    /// Metres.
    #[default]
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Inches.
    In,
}

impl Units {
    /// Metres per file unit.
    pub fn scale(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
            Units::In => 0.0254,
        }
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Units::M => "m",
            Units::Cm => "cm",
            Units::Mm => "mm",
            Units::In => "in",
        }
    }
}

/// Which file axis points up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum UpAxis {
    /// +z is up (CAD convention).
    #[default]
    Z,
    /// +y is up (graphics convention: OBJ exports from most modelling tools).
    Y,
}

/// Which file axis points to the vehicle's nose.
///
/// `DESIGN.md` lists x, y, -x, -y; z and -z are added for y-up files, whose length
/// usually runs along z.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Forward {
    /// +x.
    #[default]
    X,
    /// +y.
    Y,
    /// +z (y-up files only).
    Z,
    /// -x.
    #[value(name = "-x", alias = "neg-x")]
    NegX,
    /// -y.
    #[value(name = "-y", alias = "neg-y")]
    NegY,
    /// -z (y-up files only).
    #[value(name = "-z", alias = "neg-z")]
    NegZ,
}

impl Forward {
    fn vector(self) -> DVec3 {
        match self {
            Forward::X => DVec3::X,
            Forward::Y => DVec3::Y,
            Forward::Z => DVec3::Z,
            Forward::NegX => DVec3::NEG_X,
            Forward::NegY => DVec3::NEG_Y,
            Forward::NegZ => DVec3::NEG_Z,
        }
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Forward::X => "x",
            Forward::Y => "y",
            Forward::Z => "z",
            Forward::NegX => "-x",
            Forward::NegY => "-y",
            Forward::NegZ => "-z",
        }
    }
}

impl UpAxis {
    fn vector(self) -> DVec3 {
        match self {
            UpAxis::Z => DVec3::Z,
            UpAxis::Y => DVec3::Y,
        }
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            UpAxis::Z => "z",
            UpAxis::Y => "y",
        }
    }
}

/// How to read a file's coordinates (`--units`, `--up`, `--forward`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NormalizeOptions {
    /// File units (a facet file's title overrides this when it names its units).
    pub units: Units,
    /// File up axis.
    pub up: UpAxis,
    /// File axis pointing to the nose.
    pub forward: Forward,
}

/// What normalisation did, for the user (printed to stderr by the CLI).
#[derive(Clone, Debug, PartialEq)]
pub struct NormalizeReport {
    /// File or target name.
    pub file: String,
    /// Triangles read from the file.
    pub triangles_in: usize,
    /// Triangles dropped as degenerate (repeated index or zero area).
    pub degenerate_dropped: usize,
    /// Triangles kept.
    pub triangles_out: usize,
    /// Vertices kept (referenced by a kept triangle).
    pub vertices: usize,
    /// Length (x) x width (y) x height (z), metres.
    pub extents: DVec3,
    /// Metres per file unit applied.
    pub scale: f64,
    /// The units used.
    pub units: Units,
    /// Where the units came from: "--units" (the flag or its default), "file title",
    /// or a SPEC's or manifest's key ([`super::spec::MeshSpec::units_source`]).
    pub units_source: &'static str,
    /// File up axis.
    pub up: UpAxis,
    /// File forward axis.
    pub forward: Forward,
    /// SHA-256 (lowercase hex) of the bytes the mesh was parsed from, when it came
    /// from a file ([`super::load_file`]): the provenance records what was read, not a
    /// second read of the path.
    pub sha256: Option<String>,
}

impl fmt::Display for NormalizeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} triangles ({} read, {} degenerate dropped), {} vertices; units {} (from {}, scale {} m/unit), up {}, forward {}; extents {:.3} x {:.3} x {:.3} m (L x W x H)",
            self.file,
            self.triangles_out,
            self.triangles_in,
            self.degenerate_dropped,
            self.vertices,
            self.units.name(),
            self.units_source,
            self.scale,
            self.up.name(),
            self.forward.name(),
            self.extents.x,
            self.extents.y,
            self.extents.z
        )
    }
}

impl NormalizeReport {
    /// A one-line warning when the mesh is smaller than any vehicle (largest side
    /// under 0.5 m, less than three 0.2 m pixels of the default image): almost always
    /// a file in metres read with `units=mm` (or cm, in), whose images come out all
    /// zero or a few pixels. `None` otherwise.
    pub fn size_warning(&self) -> Option<String> {
        let longest = self.extents.max_element();
        (longest < 0.5).then(|| {
            format!(
                "{}: the mesh is only {longest:.3} m across after units {} (from {}): wrong units?",
                self.file,
                self.units.name(),
                self.units_source
            )
        })
    }

    /// A one-line warning when the mesh looks mis-oriented for a vehicle: its height
    /// is above its width, or its width above its length, after orientation. It names
    /// the file's longest and shortest axes and the SPEC keys (and flags) that would
    /// make them forward and up. `None` when the proportions look like a vehicle's.
    pub fn orientation_warning(&self) -> Option<String> {
        let e = self.extents;
        let what = if e.z > e.y {
            format!("height {:.2} m is above width {:.2} m", e.z, e.y)
        } else if e.y > e.x {
            format!("width {:.2} m is above length {:.2} m", e.y, e.x)
        } else {
            return None;
        };
        // The file axis each target axis was read from: x <- forward, z <- up,
        // y <- the remaining one. Index 0, 1, 2 = file x, y, z.
        let axis = |v: DVec3| -> usize {
            let a = v.abs();
            if a.x >= a.y && a.x >= a.z {
                0
            } else if a.y >= a.z {
                1
            } else {
                2
            }
        };
        let (fw, _, up) = basis(&self.file, self.up, self.forward).ok()?;
        let (fx, fz) = (axis(fw), axis(up));
        let fy = 3 - fx - fz;
        let mut file_ext = [0.0; 3];
        file_ext[fx] = e.x;
        file_ext[fy] = e.y;
        file_ext[fz] = e.z;
        let names = ["x", "y", "z"];
        let longest = (0..3).max_by(|&a, &b| file_ext[a].total_cmp(&file_ext[b])).unwrap_or(0);
        let shortest = (0..3).min_by(|&a, &b| file_ext[a].total_cmp(&file_ext[b])).unwrap_or(2);
        let fix = match (names[shortest], names[longest]) {
            (up @ ("z" | "y"), fw) if shortest != longest => {
                let same = up == self.up.name() && fw == self.forward.name().trim_start_matches('-');
                if same {
                    "the axes already say so: check the file".to_string()
                } else {
                    format!(
                        "try up={up},forward={fw} in the mesh SPEC or manifest (flags --up {up} --forward {fw}; \
                         forward=-{fw} if the nose points to -{fw})"
                    )
                }
            }
            (up, _) => format!("its shortest axis is {up}, which --up cannot name (z or y): rotate the file"),
        };
        Some(format!(
            "{}: looks mis-oriented (up {}, forward {}): {what}; the file's longest axis is {} and its shortest {}: {fix}",
            self.file,
            self.up.name(),
            self.forward.name(),
            names[longest],
            names[shortest]
        ))
    }
}

/// The rotation from file axes to target axes, as the target's basis in file
/// coordinates: `(forward, left, up)`.
fn basis(file: &str, up: UpAxis, forward: Forward) -> Result<(DVec3, DVec3, DVec3), MeshError> {
    let u = up.vector();
    let fw = forward.vector();
    if u.dot(fw).abs() > 0.5 {
        return Err(MeshError::Axes {
            file: file.to_string(),
            message: format!(
                "--forward {} is the --up axis {}: the nose must point along a horizontal axis",
                forward.name(),
                up.name()
            ),
        });
    }
    // y = z x x in a right-handed frame, so left = up x forward.
    Ok((fw, u.cross(fw), u))
}

/// True when a triangle has a repeated index or (numerically) zero area.
///
/// "Zero" is relative to the longest edge so that the test does not depend on units:
/// a sliver whose height is 1e-9 of its length carries no signal.
pub fn is_degenerate(mesh: &Mesh, t: [u32; 3]) -> bool {
    let [a, b, c] = t;
    if a == b || b == c || a == c {
        return true;
    }
    let (Some(pa), Some(pb), Some(pc)) = (
        mesh.vertices.get(a as usize),
        mesh.vertices.get(b as usize),
        mesh.vertices.get(c as usize),
    ) else {
        return true;
    };
    let e1 = *pb - *pa;
    let e2 = *pc - *pa;
    let e3 = *pc - *pb;
    let longest2 = e1.length_squared().max(e2.length_squared()).max(e3.length_squared());
    let cross = e1.cross(e2).length();
    cross == 0.0 || cross <= 1e-9 * longest2
}

/// Normalises `mesh` (file coordinates) into the target frame.
///
/// `units_source` says where `opts.units` came from, for the report. Fails on
/// non-finite coordinates, bad axes, no triangles left, or an extent over
/// [`MAX_EXTENT_M`].
pub fn normalize(
    mesh: Mesh,
    opts: &NormalizeOptions,
    units_source: &'static str,
) -> Result<(Mesh, NormalizeReport), MeshError> {
    normalize_scaled(mesh, opts, units_source, 1.0)
}

/// [`normalize`] for a mesh that will then be scaled by `scale` (a SPEC's `scale=`,
/// applied by the caller): the size limit applies to the scaled mesh, so `scale=` can
/// bring a file whose units are wrong within it. The limit is checked over every
/// vertex a triangle refers to, also those of triangles dropped as degenerate: one
/// corrupted coordinate turns its triangles into needles, which must not pass as
/// "zero area" and leave a plausible mesh behind.
pub fn normalize_scaled(
    mesh: Mesh,
    opts: &NormalizeOptions,
    units_source: &'static str,
    scale: f64,
) -> Result<(Mesh, NormalizeReport), MeshError> {
    let file = mesh.name.clone();
    let (fw, left, up) = basis(&file, opts.up, opts.forward)?;
    if let Some(i) = mesh.vertices.iter().position(|v| !v.is_finite()) {
        return Err(MeshError::NonFinite {
            file,
            at: format!("vertex {}", i + 1),
        });
    }
    let triangles_in = mesh.triangles.len();
    let nv = mesh.vertices.len();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if let Some(&bad) = tri.iter().find(|&&i| i as usize >= nv) {
            return Err(MeshError::IndexOutOfRange {
                file,
                at: format!("triangle {}", t + 1),
                index: i64::from(bad) + 1,
                vertices: nv,
            });
        }
    }
    // The axes are a signed permutation, so the file-frame extents are the target
    // frame's, reordered.
    let used: Vec<DVec3> = mesh
        .triangles
        .iter()
        .flatten()
        .map(|&i| mesh.vertices[i as usize])
        .collect();
    let (lo, hi) = bounds_of(&used);
    let spread = (hi - lo) * (opts.units.scale() * scale);
    if spread.max_element() > MAX_EXTENT_M || !spread.is_finite() {
        let extents = DVec3::new(spread.dot(fw.abs()), spread.dot(left.abs()), spread.dot(up.abs()));
        return Err(MeshError::TooLarge {
            file,
            extents,
            limit_m: MAX_EXTENT_M,
            units_source,
        });
    }

    // Keep the non-degenerate triangles, then only the vertices they use, in their
    // original order (so a mesh with nothing to drop comes back unchanged).
    let mut keep_tris = Vec::with_capacity(triangles_in);
    let mut keep_groups = Vec::with_capacity(triangles_in);
    for (t, &tri) in mesh.triangles.iter().enumerate() {
        if !is_degenerate(&mesh, tri) {
            keep_tris.push(tri);
            keep_groups.push(mesh.tri_group.get(t).copied().unwrap_or(0));
        }
    }
    let degenerate_dropped = triangles_in - keep_tris.len();
    if keep_tris.is_empty() {
        return Err(MeshError::NoTriangles {
            file,
            read: triangles_in,
            degenerate: degenerate_dropped,
        });
    }
    let mut remap = vec![u32::MAX; nv];
    for tri in &keep_tris {
        for &i in tri {
            remap[i as usize] = 0;
        }
    }
    let scale = opts.units.scale();
    let mut vertices = Vec::with_capacity(nv);
    for (i, v) in mesh.vertices.iter().enumerate() {
        if remap[i] == 0 {
            remap[i] = vertices.len() as u32;
            vertices.push(DVec3::new(v.dot(fw), v.dot(left), v.dot(up)) * scale);
        }
    }
    for tri in &mut keep_tris {
        for i in tri.iter_mut() {
            *i = remap[*i as usize];
        }
    }

    let (lo, hi) = bounds_of(&vertices);
    let extents = hi - lo;
    let shift = DVec3::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y), lo.z);
    for v in &mut vertices {
        *v -= shift;
    }

    // Groups with no triangle left stay: their indices are what tri_group refers to.
    let mut groups = mesh.groups;
    if groups.is_empty() {
        groups.push(file.clone());
    }
    let ngroups = groups.len() as u32;
    for g in &mut keep_groups {
        if *g >= ngroups {
            *g = 0;
        }
    }
    let report = NormalizeReport {
        file: file.clone(),
        triangles_in,
        degenerate_dropped,
        triangles_out: keep_tris.len(),
        vertices: vertices.len(),
        extents,
        scale,
        units: opts.units,
        units_source,
        up: opts.up,
        forward: opts.forward,
        sha256: None,
    };
    let out = Mesh {
        name: mesh.name,
        vertices,
        triangles: keep_tris,
        tri_group: keep_groups,
        groups,
    };
    Ok((out, report))
}

fn bounds_of(vertices: &[DVec3]) -> (DVec3, DVec3) {
    let first = vertices.first().copied().unwrap_or(DVec3::ZERO);
    vertices
        .iter()
        .fold((first, first), |(lo, hi), v| (lo.min(*v), hi.max(*v)))
}

/// Fails when the target does not fit into a scene of half-side `half_extent_m`
/// (5.1 m for the default 51 x 51 x 0.2 m image): its footprint diagonal (any azimuth
/// must fit) or its height is larger than the scene's side.
pub fn check_fits_scene(mesh: &Mesh, half_extent_m: f64) -> Result<(), MeshError> {
    let (lo, hi) = mesh.bounds().unwrap_or((DVec3::ZERO, DVec3::ZERO));
    let extents = hi - lo;
    let side = 2.0 * half_extent_m;
    if extents.x.hypot(extents.y) > side || extents.z > side {
        return Err(MeshError::LargerThanScene {
            file: mesh.name.clone(),
            extents,
            scene_m: side,
        });
    }
    Ok(())
}
