//! SAL scatterers from a mesh (`DESIGN.md` section 5): the first hits of the IG ray
//! grid refined `refine` x in each direction, each with amplitude `fc sqrt(A_ray)`.
//!
//! `fc` is the IG's ([`crate::ig::fc`]: `|cos gamma| f_m`, two-sided unless
//! `one_sided`, materials by mesh group), so the expected SAL intensity
//! `sum fc^2 A_ray |h|^2 |h|^2` is the IG amplitude image squared and does not depend
//! on the ray spacing. Every hit passes the shared extent check, as in IG.

use super::{SalParams, Scatterer, SimError};
use crate::geometry::{ExtentReport, Look, check_extent};
use crate::ig::{Material, fc};
use crate::mesh::Mesh;
use crate::raycast::{Hit, Scene};

/// The scatterers of `mesh` (whose scene is `scene`) seen from `look`, with the
/// extent report of all first hits. Hits with `fc = 0` are left out.
pub fn from_scene(
    scene: &Scene,
    mesh: &Mesh,
    look: Look,
    p: &SalParams,
) -> Result<(Vec<Scatterer>, ExtentReport), SimError> {
    let rg = scene.cast_grid(look, &p.grid_spec());
    from_hits(&rg.hits, rg.a_ray, mesh, look, p)
}

/// The scatterers of given first hits of beam area `a_ray` each.
pub fn from_hits(
    hits: &[Hit],
    a_ray: f64,
    mesh: &Mesh,
    look: Look,
    p: &SalParams,
) -> Result<(Vec<Scatterer>, ExtentReport), SimError> {
    let rep = check_extent(look, &p.grid, hits.iter().map(|h| look.slant(h.point)), p.extent)?;
    let group_mat: Vec<Material> = mesh.groups.iter().map(|g| p.materials.get(g)).collect();
    let sqrt_a = a_ray.max(0.0).sqrt();
    let mut out = Vec::with_capacity(hits.len());
    for (j, h) in hits.iter().enumerate() {
        if let Some(next) = hits.get(j + crate::wide::PREFETCH_AHEAD) {
            mesh.prefetch_group(next.tri);
        }
        let t = h.tri as usize;
        if t >= mesh.triangles.len() {
            return Err(SimError::Params(format!(
                "mesh {}: hit triangle {t} is not in the mesh ({} triangles): the scene was built from another mesh",
                mesh.name,
                mesh.triangles.len()
            )));
        }
        if rep.outside > 0 {
            let (r, c) = look.slant(h.point);
            if !p.grid.contains(r, c) {
                continue;
            }
        }
        let mat = mesh
            .tri_group
            .get(t)
            .and_then(|&g| group_mat.get(g as usize))
            .copied()
            .unwrap_or(p.materials.default);
        let f = fc(h.cos_gamma, p.one_sided, &mat);
        if f > 0.0 {
            out.push(Scatterer {
                pos: h.point,
                amp: f * sqrt_a,
            });
        }
    }
    Ok((out, rep))
}
