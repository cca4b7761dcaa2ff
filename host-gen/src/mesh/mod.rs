//! Triangle meshes in the target frame, and their loaders.
//!
//! Every loader returns a [`Mesh`] already normalised into the target frame of
//! `DESIGN.md` section 2 (metres, x forward, y left, z up, footprint centred on the
//! origin, lowest vertex at z = 0).

use glam::DVec3;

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
    /// The three corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Axis-aligned bounds `(min, max)`; `None` for a mesh with no vertices.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.vertices.first()?;
        Some(self.vertices.iter().fold((first, first), |(lo, hi), v| (lo.min(*v), hi.max(*v))))
    }
}
