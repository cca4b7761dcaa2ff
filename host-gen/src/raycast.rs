//! BVH ray casting of a mesh with far-field parallel rays (`DESIGN.md` section 4).
//!
//! A [`Scene`] holds one obvhs CWBVH over the mesh's triangles (as `f32`), built once.
//! [`Scene::cast_grid`] shoots rays parallel to `-s` from a regular grid on the plane
//! spanned by `v` and `n` through the origin and returns every first hit in a
//! deterministic order (row by row along `n`, then along `v`), whatever the number of
//! rayon threads.
//!
//! The rays of a grid are parallel, so [`Scene::cast_grid`] finds their first hits with
//! a z-buffer ([`crate::raster`]) and [`Scene::cast_grid_bvh`] with one traversal per
//! ray; [`Scene::first_hit`] (any ray) traverses the BVH.
//!
//! Traversal runs in `f32`; hit points are rebuilt in `f64` as `origin + t dir` (obvhs'
//! `Triangle::compute_barycentric` is scaled wrongly, see crate notes), and facet
//! normals come from the mesh's `f64` vertices.

use glam::{DVec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    cwbvh::{CwBvh, builder::build_cwbvh_from_tris},
    ray::{Ray, RayHit},
    triangle::Triangle,
};
use rayon::prelude::*;

use crate::geometry::Look;
use crate::mesh::Mesh;
use crate::raster::{NO_TRIANGLE, OrthoGrid, RasterMesh, Scratch, TIE, rasterize, rasterize_into};

/// Largest ray grid [`Scene::cast_grid`] will cast; beyond it (a near-zero elevation
/// or a tiny pitch) the grid is returned empty rather than exhausting memory.
pub const MAX_RAYS: usize = 200_000_000;

/// The ray grid's spacing (`DESIGN.md` section 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpec {
    /// Image pixel pitch in metres (0.2 by default).
    pub pitch: f64,
    /// Ray spacing as a fraction of the pitch (0.7 by default, the study's grid scale).
    pub scale: f64,
    /// Extra subdivision in each direction: 1 for IG, 2 for SAL scatterers.
    pub refine: usize,
}

impl Default for GridSpec {
    fn default() -> Self {
        Self {
            pitch: 0.2,
            scale: 0.7,
            refine: 1,
        }
    }
}

impl GridSpec {
    /// The IG grid: pitch 0.2 m, scale 0.7, refine 1.
    pub fn ig() -> Self {
        Self::default()
    }

    /// The SAL scatterer grid: the IG grid refined 2x in each direction.
    pub fn sal() -> Self {
        Self {
            refine: 2,
            ..Self::default()
        }
    }

    /// Ray spacing `(g_v, g_n)` at elevation `el_deg`: `g_v = scale pitch / refine`,
    /// `g_n = scale pitch sin(theta) / refine`, so that horizontal surfaces are hit
    /// every `scale pitch / refine` in range.
    pub fn steps(&self, el_deg: f64) -> (f64, f64) {
        let refine = self.refine.max(1) as f64;
        let g_v = self.scale * self.pitch / refine;
        (g_v, g_v * el_deg.to_radians().sin())
    }
}

/// One first hit of a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Hit point, metres, target frame (`origin + t dir` in `f64`).
    pub point: DVec3,
    /// Unit geometric facet normal (from the winding `(v1 - v0) x (v2 - v0)`), not
    /// flipped towards the sensor.
    pub normal: DVec3,
    /// Index of the hit triangle in the mesh.
    pub tri: u32,
    /// `N . s` with `s` the unit vector towards the sensor (`-dir`); signed: negative
    /// means the ray hit the back face.
    pub cos_gamma: f64,
}

/// The hits of one ray grid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RayGrid {
    /// First hits, in grid order (rows along `n`, then columns along `v`); rays that
    /// miss leave no entry.
    pub hits: Vec<Hit>,
    /// Ray spacing along `v`, metres.
    pub g_v: f64,
    /// Ray spacing along `n`, metres.
    pub g_n: f64,
    /// Beam area of each ray, `g_v g_n`, square metres.
    pub a_ray: f64,
    /// Rays cast (hits and misses).
    pub rays: usize,
}

/// A mesh ready for ray casting: its BVH, built once.
pub struct Scene {
    /// The BVH; `None` for a mesh with no usable triangle.
    bvh: Option<CwBvh>,
    /// Triangles in BVH primitive order (reordered so no indirection is needed).
    tris: Vec<Triangle>,
    /// Per BVH primitive: its unit normal in `f64` and the triangle index in the mesh
    /// (side by side and in `tris`' order: a hit reads both from where it reads its
    /// triangle, not from a second, mesh-ordered array).
    prims: Vec<(DVec3, u32)>,
    /// `tris` indexed for the z-buffer (triangle `k` is `tris[k]`).
    raster: RasterMesh,
    /// Corners of the mesh's bounding box (all zero for an empty mesh).
    corners: [DVec3; 8],
    /// Bounding-sphere centre and radius.
    centre: DVec3,
    radius: f64,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("triangles", &self.tris.len())
            .field("centre", &self.centre)
            .field("radius", &self.radius)
            .finish()
    }
}

impl Scene {
    /// Builds the BVH of `mesh`. Degenerate triangles (zero area), triangles with
    /// non-finite vertices and out-of-range indices are left out: they cannot be hit.
    pub fn new(mesh: &Mesh) -> Scene {
        let nv = mesh.vertices.len();
        let mut normals = vec![DVec3::ZERO; mesh.triangles.len()];
        let mut tris = Vec::with_capacity(mesh.triangles.len());
        let mut ids = Vec::with_capacity(mesh.triangles.len());
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for (t, idx) in mesh.triangles.iter().enumerate() {
            if idx.iter().any(|&i| i as usize >= nv) {
                continue;
            }
            let [a, b, c] = idx.map(|i| mesh.vertices[i as usize]);
            if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                continue;
            }
            let cross = (b - a).cross(c - a);
            let len = cross.length();
            // Relative threshold: a sliver whose normal is numerically meaningless.
            let scale = (b - a).length_squared().max((c - a).length_squared());
            if len.is_nan() || len <= 1e-12 * scale {
                continue;
            }
            normals[t] = cross / len;
            for p in [a, b, c] {
                lo = lo.min(p);
                hi = hi.max(p);
            }
            tris.push(Triangle {
                v0: Vec3A::from(a.as_vec3()),
                v1: Vec3A::from(b.as_vec3()),
                v2: Vec3A::from(c.as_vec3()),
            });
            ids.push(t as u32);
        }
        if tris.is_empty() {
            return Scene {
                bvh: None,
                tris,
                prims: Vec::new(),
                raster: RasterMesh::default(),
                corners: [DVec3::ZERO; 8],
                centre: DVec3::ZERO,
                radius: 0.0,
            };
        }
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        // Reorder the primitives into BVH order so traversal indexes them directly.
        let ordered: Vec<Triangle> = bvh.primitive_indices.iter().map(|&k| tris[k as usize]).collect();
        let prims: Vec<(DVec3, u32)> = bvh
            .primitive_indices
            .iter()
            .map(|&k| (normals[ids[k as usize] as usize], ids[k as usize]))
            .collect();
        let corners = std::array::from_fn(|k| {
            DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        });
        Scene {
            bvh: Some(bvh),
            raster: RasterMesh::new(&ordered),
            tris: ordered,
            prims,
            corners,
            centre: (lo + hi) / 2.0,
            radius: (hi - lo).length() / 2.0,
        }
    }

    /// Number of triangles in the BVH (the mesh's triangles less degenerate ones).
    pub fn triangles(&self) -> usize {
        self.tris.len()
    }

    /// The first triangle hit by the ray `origin + t dir`, `t > 0` (`dir` need not be
    /// unit). `cos_gamma` is `N . (-dir / |dir|)`.
    pub fn first_hit(&self, origin: DVec3, dir: DVec3) -> Option<Hit> {
        let len = dir.length();
        if !len.is_finite() || len <= 0.0 || !origin.is_finite() {
            return None;
        }
        self.trace(origin, dir, -dir / len)
    }

    fn trace(&self, origin: DVec3, dir: DVec3, s: DVec3) -> Option<Hit> {
        let hit = self.nearest(origin, dir, f32::INFINITY)?;
        self.hit_at(hit.primitive_id as usize, hit.t, origin, dir, s)
    }

    /// As [`Scene::trace`], first with the ray cut short at `t_max`, so that the
    /// traversal skips every node that starts beyond it (a tie's ray crosses most of
    /// the mesh behind its first hit). The nearest hit before `t_max`, when there is
    /// one, is the ray's nearest hit, and the same one: the cut traversal meets the
    /// nodes that reach nearer than `t_max` in the same order, and its bound is below
    /// the full one's only by nodes beyond `t_max`. So `t_max` decides how much is
    /// skipped, never which triangle is hit; a ray that meets nothing before it (one
    /// that slips past the z-buffer's triangle at an edge) is traced again in full.
    fn trace_before(&self, origin: DVec3, dir: DVec3, s: DVec3, t_max: f64) -> Option<Hit> {
        if t_max > 0.0
            && t_max < f64::from(f32::MAX)
            && let Some(hit) = self.nearest(origin, dir, t_max as f32)
        {
            return self.hit_at(hit.primitive_id as usize, hit.t, origin, dir, s);
        }
        self.trace(origin, dir, s)
    }

    /// The BVH traversal's nearest hit on the ray from `origin` along `dir` before
    /// `tmax` ([`Scene::ray`], its bound replaced), if any.
    fn nearest(&self, origin: DVec3, dir: DVec3, tmax: f32) -> Option<RayHit> {
        let bvh = self.bvh.as_ref()?;
        let ray = Ray {
            tmax,
            ..Self::ray(origin, dir)
        };
        let mut hit = RayHit::none();
        bvh.ray_traverse(ray, &mut hit, |r, id| self.tris[id].intersect(r))
            .then_some(hit)
    }

    /// The [`Hit`] on BVH primitive `id` at distance `t` along the ray `origin + t
    /// dir` (the point rebuilt in `f64`).
    fn hit_at(&self, id: usize, t: f32, origin: DVec3, dir: DVec3, s: DVec3) -> Option<Hit> {
        let (normal, tri) = *self.prims.get(id)?;
        Some(Hit {
            point: origin + f64::from(t) * dir,
            normal,
            tri,
            cos_gamma: normal.dot(s),
        })
    }

    /// The `f32` ray the caster traces from `origin` along `dir`.
    fn ray(origin: DVec3, dir: DVec3) -> Ray {
        // `+ 0.0` turns -0.0 components into +0.0: obvhs picks the slab order from
        // `direction < 0` but the inverse from the sign bit, so a -0.0 component (e.g.
        // `-s` at azimuth 0) made every ray miss.
        Ray::new(
            Vec3A::from(origin.as_vec3()),
            Vec3A::from(dir.as_vec3()) + Vec3A::ZERO,
            0.0,
            f32::INFINITY,
        )
    }

    /// The first hits of a grid's covered cells `cells` (`put(j, hit)` for each cell
    /// `j` whose ray meets the mesh, in order; `dist` is a buffer). Every cell's
    /// distance to its z-buffer triangle comes first, [`HIT_LANES`] cells at a time
    /// ([`intersect_lanes`]: the caster's own `f32` test, bit for bit), then the hit
    /// point is rebuilt in `f64`. A [`TIE`], or a ray that the test finds grazing past
    /// an edge of the z-buffer's triangle within `f32` rounding, is traced through the
    /// BVH, as the ray caster would settle it.
    ///
    /// `depth` is the z-buffer's depth per cell (`Scratch::depth`): a traced ray's
    /// first search stops a little past it ([`Scene::trace_before`]).
    fn covered_hits(
        &self,
        cells: &[Covered],
        depth: &[f64],
        gr: &GridRays,
        dist: &mut Vec<f32>,
        mut put: impl FnMut(usize, Hit),
    ) {
        let (s, dir) = (gr.grid.s, -gr.grid.s);
        let along = Self::ray(DVec3::ZERO, dir);
        dist.clear();
        crate::wide::wide(
            #[inline(always)]
            || {
                for (b, block) in cells.chunks(HIT_LANES).enumerate() {
                    // The triangles are read in cell order, far apart in memory: the
                    // next blocks' asked for now, their loads overlap this one's work.
                    let lo = (b * HIT_LANES + HIT_AHEAD).min(cells.len());
                    for &(id, _, _) in &cells[lo..(lo + HIT_LANES).min(cells.len())] {
                        if let Some(t) = self.tris.get(id as usize) {
                            crate::wide::prefetch(t);
                        }
                    }
                    let t = self.distances(block, gr, &along);
                    dist.extend_from_slice(&t[..block.len()]);
                }
            },
        );
        for (j, (&(id, i, k), &t)) in cells.iter().zip(dist.iter()).enumerate() {
            let origin = gr.origin(i as usize, k as usize);
            let hit = if id & TIE != 0 || t >= along.tmax {
                let d = depth.get(k as usize * gr.grid.nv + i as usize);
                self.trace_before(origin, dir, s, gr.t_max(d))
            } else {
                self.hit_at(id as usize, t, origin, dir, s)
            };
            if let Some(h) = hit {
                put(j, h);
            }
        }
    }

    /// The distances ([`Triangle::intersect`]) of up to [`HIT_LANES`] covered cells'
    /// rays to their z-buffer triangles, lane by lane ([`intersect_lanes`]); a tie's
    /// lane (settled by the BVH) and lanes past `block` are left infinite.
    #[inline(always)]
    fn distances(&self, block: &[Covered], gr: &GridRays, along: &Ray) -> [f32; HIT_LANES] {
        let mut v = [[[0f32; HIT_LANES]; 3]; 3];
        let mut o = [[0f32; HIT_LANES]; 3];
        let mut live = [false; HIT_LANES];
        for (l, &(id, i, k)) in block.iter().enumerate().take(HIT_LANES) {
            let Some(tri) = self.tris.get(id as usize).filter(|_| id & TIE == 0) else {
                continue;
            };
            live[l] = true;
            // The hit loop reads the primitive's normal soon after: asked for now,
            // its load overlaps this pass.
            if let Some(p) = self.prims.get(id as usize) {
                crate::wide::prefetch(p);
            }
            for (vj, c) in v.iter_mut().zip([tri.v0, tri.v1, tri.v2]) {
                (vj[0][l], vj[1][l], vj[2][l]) = (c.x, c.y, c.z);
            }
            let p = gr.origin(i as usize, k as usize).as_vec3();
            (o[0][l], o[1][l], o[2][l]) = (p.x, p.y, p.z);
        }
        let d = [along.direction.x, along.direction.y, along.direction.z];
        let mut t = intersect_lanes(&v, &o, d, (along.tmin, along.tmax));
        for (t, &live) in t.iter_mut().zip(&live) {
            if !live {
                *t = f32::INFINITY;
            }
        }
        t
    }

    /// The rays of the grid of `spec` for `look` (`DESIGN.md` section 4): rays along
    /// `-s` from points `a v + b n + d s`, with `a = (i + 1/2) g_v`, `b = (k + 1/2) g_n`
    /// covering the projection of the mesh's bounding box padded by one step, and `d`
    /// beyond the bounding sphere. `None` when the grid is empty: an empty mesh, an
    /// elevation outside (0, 90] degrees, a non-positive `spec`, or above [`MAX_RAYS`].
    pub fn grid_rays(&self, look: Look, spec: &GridSpec) -> Option<GridRays> {
        let (g_v, g_n) = spec.steps(look.el_deg);
        let el_ok = look.el_deg > 0.0 && look.el_deg <= 90.0;
        if self.bvh.is_none() || !el_ok || !g_v.is_finite() || !g_n.is_finite() || g_v <= 0.0 || g_n <= 0.0 {
            return None;
        }
        let (s, v, n) = (look.s(), look.v(), look.n());
        let span = |axis: DVec3, g: f64| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in &self.corners {
                let x = p.dot(axis);
                lo = lo.min(x);
                hi = hi.max(x);
            }
            // Lattice points (k + 1/2) g, padded by one step on each side.
            let k0 = (lo / g - 0.5).floor() - 1.0;
            let k1 = (hi / g - 0.5).ceil() + 1.0;
            (k0, (k1 - k0 + 1.0).max(0.0))
        };
        let (iv0, nv) = span(v, g_v);
        let (in0, nn) = span(n, g_n);
        if nv.is_nan() || nn.is_nan() || nv * nn > MAX_RAYS as f64 {
            return None;
        }
        let back = self.centre.dot(s) + self.radius + 1.0;
        Some(GridRays {
            // `f32` coordinates and distances up to `back + radius` round by about
            // 6e-8 of that; the caster's hit test by a few times more.
            tie: 2e-6 * (back.abs() + self.radius).max(1.0),
            grid: OrthoGrid {
                s,
                v,
                n,
                g_v,
                g_n,
                v0: iv0,
                n0: in0,
                nv: nv as usize,
                nn: nn as usize,
            },
            back,
        })
    }

    fn empty_grid(look: Look, spec: &GridSpec) -> RayGrid {
        let (g_v, g_n) = spec.steps(look.el_deg);
        RayGrid {
            hits: Vec::new(),
            g_v,
            g_n,
            a_ray: g_v * g_n,
            rays: 0,
        }
    }

    /// Casts the ray grid of `spec` for `look` ([`Scene::grid_rays`]) and returns its
    /// first hits. The rays are parallel, so the nearest triangle per ray comes from a
    /// z-buffer ([`crate::raster`]) and its hit is computed exactly as the BVH caster
    /// computes it: the same [`Hit`] as [`Scene::cast_grid_bvh`] wherever both pick the
    /// same triangle (all rays but edge and depth ties). Grids above
    /// [`RASTER_MAX_CELLS`] cells are cast with the BVH.
    pub fn cast_grid(&self, look: Look, spec: &GridSpec) -> RayGrid {
        let Some(gr) = self.grid_rays(look, spec) else {
            return Self::empty_grid(look, spec);
        };
        if gr.grid.cells() > RASTER_MAX_CELLS {
            return self.cast_grid_bvh(look, spec);
        }
        let mut out = Self::empty_grid(look, spec);
        out.rays = gr.grid.cells();
        SCRATCH.with(|cell| {
            let (scratch, cells, dist) = &mut *cell.borrow_mut();
            rasterize_into(&self.raster, &gr.grid, gr.tie, scratch);
            // The covered cells, row by row (no division per cell for its lattice
            // indices).
            cells.clear();
            for (k, row) in scratch.ids.chunks_exact(gr.grid.nv.max(1)).enumerate() {
                for (i, &id) in row.iter().enumerate() {
                    if id != NO_TRIANGLE {
                        cells.push((id, i as u32, k as u32));
                    }
                }
            }
            out.hits.reserve_exact(cells.len());
            self.covered_hits(cells, scratch.depth(), &gr, dist, |_, h| out.hits.push(h));
            if scratch.bytes() + cells.capacity() * (std::mem::size_of::<Covered>() + 4) > SCRATCH_KEEP {
                *scratch = Scratch::default();
                *cells = Vec::new();
                *dist = Vec::new();
            }
        });
        out
    }

    /// As [`Scene::cast_grid`], one BVH traversal per ray (rows in parallel).
    pub fn cast_grid_bvh(&self, look: Look, spec: &GridSpec) -> RayGrid {
        let mut out = Self::empty_grid(look, spec);
        let Some(gr) = self.grid_rays(look, spec) else {
            return out;
        };
        let (s, dir) = (gr.grid.s, -gr.grid.s);
        let rows: Vec<Vec<Hit>> = (0..gr.grid.nn)
            .into_par_iter()
            .map(|k| {
                let mut row = Vec::new();
                for i in 0..gr.grid.nv {
                    if let Some(h) = self.trace(gr.origin(i, k), dir, s) {
                        row.push(h);
                    }
                }
                row
            })
            .collect();
        out.rays = gr.grid.cells();
        out.hits = rows.concat();
        out
    }

    /// Whether the z-buffer skips triangles facing away from the sensor (the mesh is
    /// closed and faces outward: [`RasterMesh::culls_back_faces`]).
    pub fn raster_culls_back_faces(&self) -> bool {
        self.raster.culls_back_faces()
    }

    /// How many cells of the grid of `spec` for `look` the z-buffer marks as ties
    /// ([`crate::raster::TIE`]), which [`Scene::cast_grid`] casts with the BVH.
    pub fn raster_ties(&self, look: Look, spec: &GridSpec) -> usize {
        self.grid_rays(look, spec).map_or(0, |gr| {
            rasterize(&self.raster, &gr.grid, gr.tie)
                .iter()
                .filter(|&&id| id & TIE != 0)
                .count()
        })
    }

    /// Every cell's first hit (`None` for a miss) of the grid of `spec` for `look`, row
    /// by row, by `caster`; empty when the grid is. For comparing the casters.
    pub fn cell_hits(&self, look: Look, spec: &GridSpec, caster: Caster) -> Vec<Option<Hit>> {
        let Some(gr) = self.grid_rays(look, spec) else {
            return Vec::new();
        };
        let (nv, s, dir) = (gr.grid.nv, gr.grid.s, -gr.grid.s);
        match caster {
            Caster::Bvh => (0..gr.grid.cells())
                .into_par_iter()
                .map(|c| self.trace(gr.origin(c % nv, c / nv), dir, s))
                .collect(),
            Caster::Raster => {
                let mut scratch = Scratch::default();
                rasterize_into(&self.raster, &gr.grid, gr.tie, &mut scratch);
                let ids = &scratch.ids;
                let (cells, at): (Vec<Covered>, Vec<usize>) = (ids.iter().enumerate())
                    .filter(|&(_, &id)| id != NO_TRIANGLE)
                    .map(|(c, &id)| ((id, (c % nv) as u32, (c / nv) as u32), c))
                    .unzip();
                let mut hits = vec![None; ids.len()];
                self.covered_hits(&cells, scratch.depth(), &gr, &mut Vec::new(), |j, h| {
                    hits[at[j]] = Some(h)
                });
                hits
            }
        }
    }
}

/// Covered cells whose distances [`Scene::cast_grid`] finds at once (one AVX2
/// register of `f32`, two SSE2 ones).
const HIT_LANES: usize = 8;

/// How many tie distances past a cell's z-buffer depth its ray's first BVH search
/// reaches ([`GridRays::t_max`]). Any number gives the same hits; one that covers the
/// rounding of the depth and of the `f32` ray spares most tie rays a second search.
const TIE_REACH: f64 = 4.0;

/// How many cells ahead [`Scene::cast_grid`] asks for the triangles it will test.
const HIT_AHEAD: usize = 2 * HIT_LANES;

/// `c - a b` as glam forms each component of `Vec3A::cross`: fused when glam is
/// compiled with FMA, else a rounded product subtracted.
#[inline(always)]
fn neg_mul_sub(a: f32, b: f32, c: f32) -> f32 {
    if cfg!(target_feature = "fma") {
        (-a).mul_add(b, c)
    } else {
        c - a * b
    }
}

/// obvhs' [`Triangle::intersect`] (Moeller-Trumbore, `f32`, no back-face cull) of
/// `L` rays along one direction `d` from origins `o[axis][lane]` to triangles with
/// corners `v[corner][axis][lane]`, accepting distances in `[tmin, tmax]`
/// (`f32::INFINITY` for a miss): the same IEEE operations in the same order as
/// glam's `Vec3A` arithmetic there (products rounded one by one, dot products summed
/// `x, y, z` in turn, cross products as [`neg_mul_sub`]), so every lane gives the bits
/// of the library's own test, and a loop over lanes the compiler can vectorise.
#[inline(always)]
fn intersect_lanes<const L: usize>(
    v: &[[[f32; L]; 3]; 3],
    o: &[[f32; L]; 3],
    d: [f32; 3],
    (tmin, tmax): (f32, f32),
) -> [f32; L] {
    let mut out = [f32::INFINITY; L];
    for l in 0..L {
        let p = |j: usize| [v[j][0][l], v[j][1][l], v[j][2][l]];
        let (v0, v1, v2) = (p(0), p(1), p(2));
        let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        // glam: (a.zxy() * b - b.zxy() * a).zxy().
        let cross = |a: [f32; 3], b: [f32; 3]| {
            [
                neg_mul_sub(b[1], a[2], a[1] * b[2]),
                neg_mul_sub(b[2], a[0], a[2] * b[0]),
                neg_mul_sub(b[0], a[1], a[0] * b[1]),
            ]
        };
        let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let e1 = sub(v0, v1);
        let e2 = sub(v2, v0);
        let n = cross(e1, e2);
        let c = sub(v0, [o[0][l], o[1][l], o[2][l]]);
        let r = cross(d, c);
        let inv_det = 1.0 / dot(n, d);
        let u = dot(r, e2) * inv_det;
        let w_v = dot(r, e1) * inv_det;
        let w = 1.0 - u - w_v;
        let hit = u.to_bits() | w_v.to_bits() | w.to_bits();
        let valid = inv_det != 0.0 && hit & 0x8000_0000 == 0;
        let t = dot(n, c) * inv_det;
        if valid && t >= tmin && t <= tmax {
            out[l] = t;
        }
    }
    out
}

/// Largest grid [`Scene::cast_grid`] rasterizes (its z-buffer takes 12 bytes a cell,
/// and its list of covered cells up to 12 more); larger grids go to the BVH.
pub const RASTER_MAX_CELLS: usize = 1 << 24;

/// A thread's z-buffer and covered-cell list are freed after use rather than kept when
/// they hold more than this many bytes.
const SCRATCH_KEEP: usize = 16 << 20;

/// A covered cell of the z-buffer: its triangle id (with the [`TIE`] bit) and lattice
/// indices `(i, k)`.
type Covered = (u32, u32, u32);

thread_local! {
    /// Per-thread z-buffer (triangle ids and depths) and its covered cells, reused
    /// across looks.
    static SCRATCH: std::cell::RefCell<(Scratch, Vec<Covered>, Vec<f32>)> = std::cell::RefCell::new(Default::default());
}

/// Which first-hit method [`Scene::cell_hits`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Caster {
    /// The z-buffer of [`crate::raster`] ([`Scene::cast_grid`]).
    Raster,
    /// One BVH traversal per ray ([`Scene::cast_grid_bvh`]).
    Bvh,
}

/// The rays of one orthographic grid ([`Scene::grid_rays`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridRays {
    /// The lattice: directions, spacings and size.
    pub grid: OrthoGrid,
    /// Every ray starts at `back` along `s`, beyond the mesh's bounding sphere.
    pub back: f64,
    /// Metres within which the `f32` caster may take either side of an edge or either
    /// of two depths: such rays are cast with the BVH ([`crate::raster::TIE`]).
    pub tie: f64,
}

impl GridRays {
    /// Origin of the ray of cell `(i, k)` (column `i`, row `k`); it travels along `-s`.
    pub fn origin(&self, i: usize, k: usize) -> DVec3 {
        self.grid.centre(i, k) + self.back * self.grid.s
    }

    /// Where the first BVH search of a cell's ray may stop ([`Scene::trace_before`]),
    /// from the cell's z-buffer `depth` (`p . s` of its triangle; `-inf` or `None`
    /// for none): that depth's distance along the ray, `back - depth`, and
    /// [`TIE_REACH`] tie distances more; infinite for no depth.
    fn t_max(&self, depth: Option<&f64>) -> f64 {
        depth.map_or(f64::INFINITY, |&d| self.back - d + TIE_REACH * self.tie)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tie's bounded first search ([`Scene::trace_before`]) gives the full search's
    /// hit whatever the bound: on every ray of IG and SAL grids of two built-ins from
    /// three looks, with the bound at the z-buffer's depth ([`GridRays::t_max`]), at
    /// the hit's own `f32` distance (which the cut search leaves out), one `f32` step
    /// either side of it, far short of it, and past surfaces behind it.
    #[test]
    fn a_bounded_first_search_finds_the_full_searchs_hit() {
        let (mut rays, mut ties, mut cut) = (0, 0, 0);
        for name in ["tacoma", "mpv"] {
            let mesh = crate::targets::builtin(name).unwrap();
            let sc = Scene::new(&mesh);
            assert!(sc.bvh.is_some(), "{name}: no BVH");
            for (az, el) in [(0.0, 17.0), (37.0, 15.0), (212.5, 17.0)] {
                for spec in [GridSpec::ig(), GridSpec::sal()] {
                    let gr = sc.grid_rays(Look::new(az, el), &spec).unwrap();
                    let mut scratch = Scratch::default();
                    rasterize_into(&sc.raster, &gr.grid, gr.tie, &mut scratch);
                    let (s, dir, nv) = (gr.grid.s, -gr.grid.s, gr.grid.nv);
                    for (c, &id) in scratch.ids.iter().enumerate() {
                        let origin = gr.origin(c % nv, c / nv);
                        let full = sc.trace(origin, dir, s);
                        let t = sc.nearest(origin, dir, f32::INFINITY).map(|h| h.t);
                        let mut bounds = vec![gr.t_max(scratch.depth().get(c)), 1.0];
                        if let Some(t) = t {
                            bounds.extend([t, t.next_up(), t.next_down(), 0.5 * t].map(f64::from));
                            // Past surfaces behind the first.
                            bounds.extend([0.25, 1.0, 3.0].map(|m| f64::from(t) + m));
                        }
                        for b in bounds {
                            let got = sc.trace_before(origin, dir, s, b);
                            assert_eq!(got, full, "{name} az {az} cell {c}: bound {b}, hit at {t:?}");
                            cut += usize::from(t.is_some_and(|t| f64::from(t) < b));
                        }
                        rays += 1;
                        ties += usize::from(id != NO_TRIANGLE && id & TIE != 0);
                    }
                }
            }
        }
        // The z-buffer's ties are among them, and most hits came from the cut search.
        assert!(ties > 200, "{ties} ties in {rays} rays");
        assert!(cut > rays / 4, "{cut} cut searches hit, of {rays} rays");
    }

    /// [`intersect_lanes`] gives the bits of obvhs' `Triangle::intersect`, lane for
    /// lane, on the baseline and the wide path: on random triangles, on rays through
    /// their edges and corners (where the signs of the barycentric weights decide), on
    /// degenerate and edge-on triangles, and on non-finite coordinates.
    #[test]
    fn lane_test_gives_the_casters_bits() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut unit = move || (next() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut hits, mut cases) = (0, 0);
        for trial in 0..4000 {
            let mut r = |scale: f64| (2.0 * unit() - 1.0) * scale;
            let mut unit = || 0.5 * (r(1.0) + 1.0);
            let d = if trial % 7 == 0 {
                Vec3A::new(0.0, -0.0, -1.0)
            } else {
                let mut x = || (2.0 * unit() - 1.0) as f32;
                Vec3A::new(x(), x(), x())
            };
            let mut v = [[[0f32; HIT_LANES]; 3]; 3];
            let mut o = [[0f32; HIT_LANES]; 3];
            let mut tris = [Triangle::default(); HIT_LANES];
            let mut origins = [Vec3A::ZERO; HIT_LANES];
            for l in 0..HIT_LANES {
                let mut c: [Vec3A; 3] = std::array::from_fn(|_| {
                    let mut x = || (10.0 * unit() - 5.0) as f32;
                    Vec3A::new(x(), x(), x())
                });
                match (trial + l) % 9 {
                    // A repeated corner, or three on a line.
                    0 => c[2] = c[0],
                    1 => c[2] = c[0] + (c[1] - c[0]) * 0.5,
                    // Edge-on to the ray.
                    2 => c[2] = c[0] + d * 2.0,
                    3 if trial % 11 == 0 => c[1].x = f32::NAN,
                    4 if trial % 13 == 0 => c[0].y = f32::INFINITY,
                    _ => {}
                }
                // The ray's point across: inside, on an edge, at a corner, or a
                // rounding step off an edge.
                let (a, b) = (unit() as f32, unit() as f32);
                let p = match (trial / 3 + l) % 4 {
                    0 => c[0] + (c[1] - c[0]) * a + (c[2] - c[0]) * (b * (1.0 - a)),
                    1 => c[1] + (c[2] - c[1]) * a,
                    2 => c[(l + trial) % 3],
                    _ => (c[2] + (c[0] - c[2]) * a) * (1.0 + f32::EPSILON * (b - 0.5)),
                };
                let origin = p - d * (6.0 * unit() as f32 + 1.0);
                for (j, cj) in c.iter().enumerate() {
                    (v[j][0][l], v[j][1][l], v[j][2][l]) = (cj.x, cj.y, cj.z);
                }
                (o[0][l], o[1][l], o[2][l]) = (origin.x, origin.y, origin.z);
                tris[l] = Triangle {
                    v0: c[0],
                    v1: c[1],
                    v2: c[2],
                };
                origins[l] = origin;
            }
            // The library's test reads the ray's origin, direction and bounds only
            // (`Ray::new` would refuse a non-finite origin in a debug build).
            let ray = |origin: Vec3A, tmin: f32, tmax: f32| Ray {
                origin,
                direction: d,
                inv_direction: d.recip(),
                tmin,
                tmax,
            };
            // Some batches bound the distances, at times exactly at lane 0's.
            let t0 = tris[0].intersect(&ray(origins[0], 0.0, f32::INFINITY));
            let (tmin, tmax) = match trial % 5 {
                0 => (0.5, 20.0),
                1 if t0.is_finite() => (0.0, t0),
                2 if t0.is_finite() => (t0, f32::INFINITY),
                _ => (0.0, f32::INFINITY),
            };
            let want: [f32; HIT_LANES] = std::array::from_fn(|l| tris[l].intersect(&ray(origins[l], tmin, tmax)));
            hits += want.iter().filter(|t| t.is_finite()).count();
            cases += HIT_LANES;
            let d3 = [d.x, d.y, d.z];
            let bits = |t: [f32; HIT_LANES]| t.map(f32::to_bits);
            let baseline = intersect_lanes(&v, &o, d3, (tmin, tmax));
            let wide = crate::wide::wide(
                #[inline(always)]
                || intersect_lanes(&v, &o, d3, (tmin, tmax)),
            );
            assert_eq!(bits(baseline), bits(want), "trial {trial}, baseline path");
            assert_eq!(bits(wide), bits(want), "trial {trial}, wide path");
        }
        // Both outcomes are well represented.
        assert!(hits > cases / 4 && hits < 3 * cases / 4, "{hits} hits of {cases}");
    }

    fn plate(z: f64) -> Mesh {
        Mesh {
            name: "plate".into(),
            vertices: vec![
                DVec3::new(-1.0, -1.0, z),
                DVec3::new(1.0, -1.0, z),
                DVec3::new(1.0, 1.0, z),
                DVec3::new(-1.0, 1.0, z),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            tri_group: vec![0, 0],
            groups: vec!["plate".into()],
        }
    }

    #[test]
    fn first_hit_point_normal_and_sign() {
        let sc = Scene::new(&plate(0.5));
        assert_eq!(sc.triangles(), 2);
        let h = sc
            .first_hit(DVec3::new(0.3, -0.2, 5.0), DVec3::new(0.0, 0.0, -2.0))
            .unwrap();
        assert!((h.point - DVec3::new(0.3, -0.2, 0.5)).length() < 1e-5, "{h:?}");
        assert!((h.normal - DVec3::Z).length() < 1e-12 && (h.cos_gamma - 1.0).abs() < 1e-12);
        let h = sc.first_hit(DVec3::new(0.3, -0.2, -5.0), DVec3::Z).unwrap();
        assert!((h.cos_gamma + 1.0).abs() < 1e-12, "back face is negative");
        assert!(sc.first_hit(DVec3::new(3.0, 0.0, 5.0), -DVec3::Z).is_none());
        assert!(sc.first_hit(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO).is_none());
    }

    #[test]
    fn grid_counts_rays_on_a_plate_by_projected_area() {
        let sc = Scene::new(&plate(0.0));
        let look = Look::new(30.0, 40.0);
        let g = sc.cast_grid(look, &GridSpec::ig());
        // A horizontal plate of area 4 is crossed by area cos(gamma) / A_ray rays.
        let expect = 4.0 * 40f64.to_radians().sin() / g.a_ray;
        let got = g.hits.len() as f64;
        assert!((got / expect - 1.0).abs() < 0.03, "{got} vs {expect}");
        assert!(g.rays > g.hits.len());
    }

    #[test]
    fn zero_and_negative_zero_direction_components_still_hit() {
        // -s at azimuth 0 has a -0.0 y component; straight down has two zeros.
        let sc = Scene::new(&plate(0.0));
        for look in [
            Look::new(0.0, 17.0),
            Look::new(90.0, 17.0),
            Look::new(180.0, 60.0),
            Look::new(0.0, 90.0),
        ] {
            let g = sc.cast_grid(look, &GridSpec::ig());
            let expect = 4.0 * look.el_deg.to_radians().sin() / g.a_ray;
            assert!(
                (g.hits.len() as f64 / expect - 1.0).abs() < 0.05,
                "{look:?}: {} vs {expect}",
                g.hits.len()
            );
        }
        let h = sc.first_hit(DVec3::new(0.1, 0.07, 5.0), DVec3::new(-0.0, -0.0, -1.0));
        assert!(h.is_some());
    }

    #[test]
    fn empty_mesh_and_bad_elevation_give_empty_grids() {
        let sc = Scene::new(&Mesh::default());
        assert_eq!(sc.triangles(), 0);
        assert!(sc.cast_grid(Look::new(0.0, 17.0), &GridSpec::ig()).hits.is_empty());
        let sc = Scene::new(&plate(0.0));
        assert_eq!(sc.cast_grid(Look::new(0.0, 0.0), &GridSpec::ig()).rays, 0);
    }
}
