//! First hits of parallel rays by rasterization (issue 13): a z-buffer over the ray grid.
//!
//! Every IG and SAL ray grid is orthographic: rays along `-s` through the centres of a
//! regular lattice on the plane spanned by `v` and `n` ([`crate::raycast::Scene::cast_grid`]).
//! The first triangle such a ray meets is the one of largest depth `P . s` among the
//! triangles whose projection covers the lattice point, so the whole grid is found by
//! projecting every triangle once and keeping, per cell, the nearest: O(triangles +
//! covered cells) per look instead of one BVH traversal per ray.
//!
//! Coverage is watertight. Each triangle is projected in `f64` into lattice units (cell
//! `(i, k)` at `(i, k)`), oriented counter-clockwise (the caster is two-sided), and a
//! lattice point is inside when all three edge functions are positive or zero on an
//! owned edge (the top-left rule: an edge `a -> b` owns its points when
//! `b.y > a.y`, or `b.y == a.y` and `b.x < a.x`). The edge function of an edge is always
//! evaluated from its lexicographically smaller end, with the same operations, so the two
//! triangles sharing an edge see bit-identical values of opposite sign: a lattice point on
//! the shared edge is covered by exactly one of them, and no point falls between them.
//!
//! Depths are interpolated in `f64` from the edge functions (barycentric weights), so a
//! depth comparison only goes the other way than the ray caster's `f32` one where the two
//! depths agree to about `f32` precision. Exact depth ties keep the triangle drawn first.
//! Cells within a small distance of an edge, or with two depths that close, are marked
//! [`TIE`] so that the caller can settle them as the ray caster does.
//!
//! Triangles are drawn in clusters of [`CLUSTER`], nearest cluster first, and a cluster
//! whose bounding box lies more than the tie distance behind everything already drawn
//! where it could land is skipped (an occlusion cull: on a closed mesh about a third of
//! the clusters at the IG grid). On a closed, outward-facing mesh the triangles facing
//! away from the sensor are skipped too, and clusters whose normals all face away are
//! never sorted or read ([`RasterMesh::culls_back_faces`]).

use glam::DVec3;
use obvhs::triangle::Triangle;

use crate::num::{ROUNDER, TWO_52, f64_of_key, order_key};

/// The low 31 bits of a cell of [`rasterize`]'s output when no triangle covers it.
pub const NO_TRIANGLE: u32 = 0x7fff_ffff;

/// Bit set in a cell of [`rasterize`]'s output when the cell is a tie: its lattice point
/// lies within `tie` of an edge of a triangle (covering it or not), or two covering
/// triangles' depths there are within `tie` of the nearest one's. The `f32` ray caster
/// may answer such a ray either way; [`crate::raycast::Scene::cast_grid`] asks it.
pub const TIE: u32 = 0x8000_0000;

/// An orthographic ray grid: `nv` columns along `v` by `nn` rows along `n`; cell
/// `(i, k)` is the ray through `a v + b n`, `a = (v0 + i + 1/2) g_v`,
/// `b = (n0 + k + 1/2) g_n`, travelling along `-s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrthoGrid {
    /// Unit vector towards the sensor (rays travel along `-s`).
    pub s: DVec3,
    /// Unit column direction.
    pub v: DVec3,
    /// Unit row direction.
    pub n: DVec3,
    /// Column spacing, metres.
    pub g_v: f64,
    /// Row spacing, metres.
    pub g_n: f64,
    /// Lattice index of column 0 (an integer-valued `f64`).
    pub v0: f64,
    /// Lattice index of row 0 (an integer-valued `f64`).
    pub n0: f64,
    /// Number of columns.
    pub nv: usize,
    /// Number of rows.
    pub nn: usize,
}

impl OrthoGrid {
    /// The in-plane point `a v + b n` of cell `(i, k)` (the ray's origin is this point
    /// moved along `s`).
    pub fn centre(&self, i: usize, k: usize) -> DVec3 {
        let a = (self.v0 + i as f64 + 0.5) * self.g_v;
        let b = (self.n0 + k as f64 + 0.5) * self.g_n;
        a * self.v + b * self.n
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.nv * self.nn
    }
}

/// Triangles grouped into clusters of at most [`CLUSTER`], with their bounding boxes
/// and their corners lane by lane (structure of arrays). Every corner is projected by
/// the same operations from the same `f32` coordinates, so a vertex has the same bits
/// in every triangle it belongs to, which keeps shared edges watertight.
/// Triangle `t` (as [`rasterize`] reports it) is entry `t` of the list the mesh was
/// built from, whatever its cluster.
///
/// When the mesh is closed and outward-facing ([`RasterMesh::culls_back_faces`]), the
/// triangles facing away from the sensor are skipped, one by one and, through a cone
/// bounding each cluster's normals, a cluster at a time. Such a mesh is clustered by
/// the direction of its normals (8 x 8 cells of an octahedral map of the
/// sphere, consecutive in the list within a cell), so that narrow cones cull whole
/// clusters; other meshes in list order (a mesh in BVH order gives compact clusters).
/// Which cluster a triangle is drawn in changes only the order of drawing, which
/// decides nothing but tie marks ([`rasterize_into`]).
#[derive(Clone, Debug, Default)]
pub struct RasterMesh {
    /// Per slot (clusters' triangles in order): the triangle's index in the list the
    /// mesh was built from.
    ids: Vec<u32>,
    /// Cluster `c` holds slots `starts[c]..starts[c + 1]`.
    starts: Vec<u32>,
    /// Per cluster: its triangles' corners, lane by lane ([`Soup`]).
    soup: Vec<Soup>,
    /// Per cluster: centre and half extent of its triangles' bounding box.
    boxes: Vec<(DVec3, DVec3)>,
    /// Per cluster: a unit axis `a` and a bound `l` such that every triangle of the
    /// cluster faces away from a sensor at unit `s` with `a . s < l` (`l = -2` when no
    /// axis bounds them); empty unless back faces are culled.
    cones: Vec<(DVec3, f64)>,
}

/// A cluster's triangles as structure of arrays: `p[corner][axis][k]` is coordinate
/// `axis` of corner `corner` of the cluster's triangle `k`, as the `f32` it came in
/// (lanes past the cluster's triangles are NaN, which no test draws). The per-look pass
/// over a cluster projects every lane's corners and bounds them, two to four
/// triangles an instruction.
#[derive(Clone, Debug)]
struct Soup {
    p: [[[f32; CLUSTER]; 3]; 3],
}

/// Why back faces may be skipped. A ray of the grid starts outside the mesh, so on a
/// closed surface its first hit is where it enters a solid: through a triangle whose
/// outward normal faces the sensor. Where a back face could still be met first, at an
/// edge shared with a front face, the front face marks the cell a [`TIE`] and the ray
/// caster settles it. The cull is kept to meshes where this holds: every edge (by
/// vertices with the same `f32` coordinates) used once in each direction, and every
/// connected piece enclosing a positive volume (outward normals), by more than
/// [`MIN_RELATIVE_VOLUME`] of its bounding box (a flat double-sided sheet is closed too).
const MIN_RELATIVE_VOLUME: f64 = 1e-6;

/// A cluster whose normals' cone reaches within this of edge-on (as `a . s`) is
/// drawn: a margin for the rounding of the normals.
const CONE_MARGIN: f64 = 1e-6;

/// Triangles per cluster of a [`RasterMesh`]: a cluster wholly behind the z-buffer
/// filled so far is skipped.
pub const CLUSTER: usize = 32;

// A cluster's drawn flags are read eight to a `u64` in `rasterize_into`.
const _: () = assert!(CLUSTER <= 64 && CLUSTER.is_multiple_of(8));

/// Clusters whose projected box spans more lattice points than this are rasterized
/// without an occlusion test.
const CULL_MAX_CELLS: usize = 256;

/// Cells per axis of the octahedral map of normal directions that clusters a closed
/// mesh (with clusters drawn lane by lane, 6 to 10 cost the fewest instructions per
/// look, within 1% of each other; 4, 12 and 16 more).
const BINS: usize = 8;

impl RasterMesh {
    /// Indexes `tris`, merging vertices with the same `f32` coordinates (bit for bit).
    /// Triangle `t` of the result is `tris[t]`; at most [`NO_TRIANGLE`] of them are kept.
    pub fn new(tris: &[Triangle]) -> RasterMesh {
        let mut index = std::collections::HashMap::new();
        let mut verts = Vec::new();
        let mut out = Vec::with_capacity(tris.len());
        for tri in tris.iter().take(NO_TRIANGLE as usize) {
            out.push([tri.v0, tri.v1, tri.v2].map(|p| {
                let key = p.to_array().map(f32::to_bits);
                *index.entry(key).or_insert_with(|| {
                    verts.push(p.as_dvec3());
                    (verts.len() - 1) as u32
                })
            }));
        }
        let mut ix = Indexed { verts, tris: out };
        let mut mesh = RasterMesh {
            ids: (0..ix.tris.len() as u32).collect(),
            ..RasterMesh::default()
        };
        let closed = ix.is_closed_outward();
        if closed {
            // Clusters of like-facing triangles: by a bin of the normal's direction,
            // in the given order within a bin.
            let bin = |t: &[u32; 3]| {
                let n = ix.normal(t);
                let l = n.x.abs() + n.y.abs() + n.z.abs();
                if !(l > 0.0 && l.is_finite()) {
                    return 0usize;
                }
                let (mut x, mut y) = (n.x / l, n.y / l);
                if n.z < 0.0 {
                    (x, y) = ((1.0 - y.abs()) * x.signum(), (1.0 - x.abs()) * y.signum());
                }
                let q = |u: f64| (((u + 1.0) / 2.0 * BINS as f64) as usize).min(BINS - 1);
                1 + q(x) * BINS + q(y)
            };
            let keys: Vec<usize> = ix.tris.iter().map(bin).collect();
            let mut perm: Vec<u32> = (0..ix.tris.len() as u32).collect();
            perm.sort_by_key(|&t| keys[t as usize]);
            let mut starts = Vec::new();
            let mut prev = usize::MAX;
            let mut run = 0;
            for (slot, &t) in perm.iter().enumerate() {
                let k = keys[t as usize];
                if k != prev || run == CLUSTER {
                    starts.push(slot as u32);
                    prev = k;
                    run = 0;
                }
                run += 1;
            }
            starts.push(perm.len() as u32);
            ix.tris = perm.iter().map(|&t| ix.tris[t as usize]).collect();
            mesh.ids = perm;
            mesh.starts = starts;
        } else {
            mesh.starts = (0..ix.tris.len().div_ceil(CLUSTER))
                .map(|c| (c * CLUSTER) as u32)
                .chain([ix.tris.len() as u32])
                .collect();
        }
        let cluster = |c: usize| &ix.tris[mesh.starts[c] as usize..mesh.starts[c + 1] as usize];
        let n_clusters = mesh.starts.len() - 1;
        mesh.boxes = (0..n_clusters)
            .map(|c| {
                let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
                for &k in cluster(c).iter().flatten() {
                    lo = lo.min(ix.verts[k as usize]);
                    hi = hi.max(ix.verts[k as usize]);
                }
                ((lo + hi) / 2.0, (hi - lo) / 2.0)
            })
            .collect();
        mesh.soup = (0..n_clusters)
            .map(|c| {
                // Unused lanes are NaN.
                let mut l = Soup {
                    p: [[[f32::NAN; CLUSTER]; 3]; 3],
                };
                for (k, t) in cluster(c).iter().enumerate() {
                    for (j, &v) in t.iter().enumerate() {
                        let q = ix.verts[v as usize];
                        // Exact: the vertices came from `f32`.
                        l.p[j][0][k] = q.x as f32;
                        l.p[j][1][k] = q.y as f32;
                        l.p[j][2][k] = q.z as f32;
                    }
                }
                l
            })
            .collect();
        if closed {
            mesh.cones = (0..n_clusters).map(|c| ix.cone(cluster(c))).collect();
        }
        mesh
    }

    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.ids.len()
    }

    /// Whether triangles facing away from the sensor are skipped: the mesh is closed
    /// (every edge, by vertices with the same `f32` coordinates, used once in each
    /// direction) and each of its connected pieces encloses a positive volume (outward
    /// normals) by more than a millionth of its bounding box. A grid ray starts outside
    /// such a mesh, so its first hit is on a triangle facing the sensor.
    pub fn culls_back_faces(&self) -> bool {
        !self.cones.is_empty()
    }
}

/// A triangle list as shared vertices (merged by their `f32` bits) and corner indices:
/// what [`RasterMesh::new`] clusters and tests for closure, dropped once it is built.
struct Indexed {
    verts: Vec<DVec3>,
    tris: Vec<[u32; 3]>,
}

impl Indexed {
    /// Every directed edge once and its reverse once; each connected piece with a
    /// volume above [`MIN_RELATIVE_VOLUME`] of its bounding box.
    fn is_closed_outward(&self) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        // Each edge as `(lo, hi, lo is its start)`: closed when the sorted keys come in
        // pairs, one per direction, and no key appears twice.
        if self.verts.len() >= 1 << 31 {
            return false;
        }
        let mut edges: Vec<u64> = Vec::with_capacity(3 * self.tris.len());
        for t in &self.tris {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                if a == b {
                    return false;
                }
                let (lo, hi) = (u64::from(a.min(b)), u64::from(a.max(b)));
                edges.push(lo << 33 | hi << 1 | u64::from(a < b));
            }
        }
        edges.sort_unstable();
        let paired = edges
            .chunks(2)
            .all(|p| p.len() == 2 && p[0] >> 1 == p[1] >> 1 && p[0] & 1 == 0 && p[1] & 1 == 1);
        if !paired
            || edges
                .chunks(2)
                .zip(edges.chunks(2).skip(1))
                .any(|(p, q)| p[0] >> 1 == q[0] >> 1)
        {
            return false;
        }
        // Connected pieces (union-find over vertices), then each one's signed volume
        // about its own bounding box's centre.
        let mut parent: Vec<u32> = (0..self.verts.len() as u32).collect();
        fn root(parent: &mut [u32], mut v: u32) -> u32 {
            while parent[v as usize] != v {
                let up = parent[parent[v as usize] as usize];
                parent[v as usize] = up;
                v = up;
            }
            v
        }
        for t in &self.tris {
            for k in 1..3 {
                let (a, b) = (root(&mut parent, t[0]), root(&mut parent, t[k]));
                parent[a.max(b) as usize] = a.min(b);
            }
        }
        let n = self.verts.len();
        let (mut lo, mut hi) = (
            vec![DVec3::splat(f64::INFINITY); n],
            vec![DVec3::splat(f64::NEG_INFINITY); n],
        );
        for (v, &p) in self.verts.iter().enumerate() {
            let r = root(&mut parent, v as u32) as usize;
            lo[r] = lo[r].min(p);
            hi[r] = hi[r].max(p);
        }
        let mut volume = vec![0.0f64; n];
        for t in &self.tris {
            let r = root(&mut parent, t[0]) as usize;
            let c = (lo[r] + hi[r]) / 2.0;
            let [a, b, d] = t.map(|k| self.verts[k as usize] - c);
            volume[r] += a.dot(b.cross(d)) / 6.0;
        }
        (0..n).all(|r| {
            let size = hi[r] - lo[r];
            parent[r] as usize != r || volume[r] > MIN_RELATIVE_VOLUME * size.x * size.y * size.z
        })
    }

    /// Triangle `t`'s normal, unnormalised (outward on a closed outward mesh:
    /// counter-clockwise seen from outside).
    fn normal(&self, t: &[u32; 3]) -> DVec3 {
        let [a, b, d] = t.map(|k| self.verts[k as usize]);
        (b - a).cross(d - a)
    }

    /// The cone of a cluster's unit normals (outward: counter-clockwise seen from
    /// outside), as `(a, l)`: all its triangles face away from `s` when `a . s < l`.
    fn cone(&self, c: &[[u32; 3]]) -> (DVec3, f64) {
        let normals: Vec<DVec3> = c.iter().filter_map(|t| self.normal(t).try_normalize()).collect();
        let Some(axis) = normals.iter().sum::<DVec3>().try_normalize() else {
            return (DVec3::Z, -2.0);
        };
        let cos = normals.iter().map(|n| n.dot(axis)).fold(1.0f64, f64::min);
        if cos <= CONE_MARGIN {
            return (axis, -2.0);
        }
        // Every normal within angle t of the axis faces away once the axis is beyond
        // 90 degrees + t from s: a . s < cos(90 + t) = -sin t.
        (axis, -(1.0 - cos * cos).max(0.0).sqrt() - CONE_MARGIN)
    }
}

/// Reusable buffers of [`rasterize_into`]: the z-buffer and the cluster order.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// Per cell: the triangle index and [`TIE`] bit (the output).
    pub ids: Vec<u32>,
    depth: Vec<f64>,
    order: Vec<(u64, u32)>,
    nearest: Vec<(u64, u32)>,
    counts: Vec<u32>,
}

impl Scratch {
    /// Per cell: the depth `p . s` of the triangle in [`Scratch::ids`] (`-inf` for
    /// none), as the last [`rasterize_into`] left it.
    pub fn depth(&self) -> &[f64] {
        &self.depth
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.ids.capacity() * 4
            + self.depth.capacity() * 8
            + (self.order.capacity() + self.nearest.capacity()) * 16
            + self.counts.capacity() * 4
    }
}

/// `order` (`(order_key(-z), cluster)`, `z` a cluster's nearest depth) rearranged into
/// `out` nearest first, approximately: a counting sort into as many equal depth
/// intervals as there are clusters, mesh order within an interval (linear time, where
/// the exact sort was 1-2 % of an IG look). The order decides which clusters the depth
/// cull skips and which tie marks are left, never a hit (see [`rasterize_into`]), so
/// it need not be exact. Depths that are not all finite take the exact sort.
fn nearest_first(order: &[(u64, u32)], counts: &mut Vec<u32>, out: &mut Vec<(u64, u32)>) {
    out.clear();
    let z = |k: u64| -f64_of_key(k);
    let (mut lo, mut hi, mut finite) = (f64::INFINITY, f64::NEG_INFINITY, true);
    for &(k, _) in order {
        let d = z(k);
        (lo, hi, finite) = (min(lo, d), max(hi, d), finite & d.is_finite());
    }
    let n = order.len();
    let scale = n.saturating_sub(1) as f64 / (hi - lo);
    if n < 2 || !(finite && scale.is_finite()) {
        out.extend_from_slice(order);
        out.sort_unstable();
        return;
    }
    // Interval 0 holds the nearest (the largest z); the index is in 0..n.
    let bucket = |k: u64| (((hi - z(k)) * scale) as usize).min(n - 1);
    counts.clear();
    counts.resize(n + 1, 0);
    for &(k, _) in order {
        counts[bucket(k) + 1] += 1;
    }
    for b in 0..n {
        counts[b + 1] += counts[b];
    }
    out.resize(n, (0, 0));
    for &(k, c) in order {
        let b = bucket(k);
        out[counts[b] as usize] = (k, c);
        counts[b] += 1;
    }
}

/// One edge `a -> b` of a counter-clockwise projected triangle, ready for the
/// consistent evaluation of its edge function at lattice points.
#[derive(Clone, Copy)]
struct Edge {
    /// The lexicographically smaller end `p` and `d = q - p` to the other end `q`.
    px: f64,
    py: f64,
    dx: f64,
    dy: f64,
    /// +1 when `a` is the smaller end, -1 otherwise: `E_ab = sign E_pq`.
    sign: f64,
    /// The top-left rule: points with `E = 0` are inside.
    owns: bool,
}

impl Edge {
    #[inline(always)]
    fn new(a: (f64, f64), b: (f64, f64)) -> Edge {
        // Without branches (which end is first follows no pattern): bit selects.
        let a_first = (a.0 < b.0) | ((a.0 == b.0) & (a.1 < b.1));
        let pick = |x: f64, y: f64| select(a_first, x, y);
        let (px, py, qx, qy) = (pick(a.0, b.0), pick(a.1, b.1), pick(b.0, a.0), pick(b.1, a.1));
        Edge {
            px,
            py,
            dx: qx - px,
            dy: qy - py,
            sign: pick(1.0, -1.0),
            owns: (b.1 > a.1) | ((b.1 == a.1) & (b.0 < a.0)),
        }
    }

    /// The row part `sign dx (y - py)` and the signed slope `sign dy` of the edge function
    /// `E(x, y) = sign (dx (y - py) - dy (x - px))`, evaluated as the same operations
    /// whichever triangle the edge belongs to.
    #[inline(always)]
    fn eval(&self, row: f64, x: f64) -> f64 {
        self.sign * (row - self.dy * (x - self.px))
    }

    #[inline(always)]
    fn row(&self, y: f64) -> f64 {
        self.dx * (y - self.py)
    }

    #[inline(always)]
    fn inside(&self, e: f64) -> bool {
        e > 0.0 || (self.owns && e == 0.0)
    }
}

/// Per cell of `grid` (row by row along `n`, then along `v`), the index into `tris` of
/// the nearest triangle covering the cell's lattice point, or [`NO_TRIANGLE`], with the
/// [`TIE`] bit for a cell within `tie` metres of an edge or of a depth tie. Triangles
/// edge-on to the grid (zero projected area) and non-finite ones cover nothing.
/// The result is `scratch.ids`.
///
/// Clusters are drawn nearest first (by the nearest point of their boxes, to within
/// one of as many equal depth intervals as there are clusters), and a cluster whose
/// box is more than `tie` behind every lattice point it may reach is skipped: each of
/// its triangles would lose every cell to the triangle already there by more than
/// `tie`, so the ray caster could not choose it either. Which triangle a cell ends
/// with, and whether it is a tie, depends on the order only where a tie sends the cell
/// to the ray caster anyway; a tie mark a skipped triangle would have left next to its
/// edge is one the ray caster never needs.
pub fn rasterize_into(mesh: &RasterMesh, grid: &OrthoGrid, tie: f64, scratch: &mut Scratch) {
    // The wide build has SSE4.1's `roundpd`, so `f64::floor` is one instruction there;
    // the baseline build would call libm for it and keeps the inline [`floor`].
    if crate::wide::is_wide() {
        crate::wide::wide(
            #[inline(always)]
            || rasterize_body::<true>(mesh, grid, tie, scratch),
        );
    } else {
        rasterize_body::<false>(mesh, grid, tie, scratch);
    }
}

/// [`rasterize_into`]'s work, inlined into its wide dispatch; `NATIVE` as
/// [`floor_in`]'s.
#[inline(always)]
fn rasterize_body<const NATIVE: bool>(mesh: &RasterMesh, grid: &OrthoGrid, tie: f64, scratch: &mut Scratch) {
    let Scratch {
        ids,
        depth,
        order,
        nearest,
        counts,
    } = scratch;
    let cells = grid.cells();
    ids.clear();
    ids.resize(cells, NO_TRIANGLE);
    depth.clear();
    depth.resize(cells, f64::NEG_INFINITY);
    if cells == 0 {
        return;
    }
    let (xmax, ymax) = ((grid.nv - 1) as f64, (grid.nn - 1) as f64);
    // The tie distance in lattice units (the finer spacing, so never less than `tie`).
    let tie_lat = tie / grid.g_v.min(grid.g_n);
    // Corners in lattice units (cell (i, k) at (i, k)) and depth `z = p . s` (larger is
    // nearer the sensor).
    let (av, an) = (grid.v / grid.g_v, grid.n / grid.g_n);
    let (ov, on) = (grid.v0 + 0.5, grid.n0 + 0.5);
    let proj = Projection {
        av,
        an,
        ov,
        on,
        s: grid.s,
    };
    // Clusters nearest first, less those facing away (when back faces are culled);
    // within a depth interval of `nearest_first`, in mesh order.
    order.clear();
    let away = |c: usize| mesh.cones.get(c).is_some_and(|&(a, l)| a.dot(grid.s) < l);
    order.extend(
        mesh.boxes
            .iter()
            .enumerate()
            .filter(|&(c, _)| !away(c))
            .map(|(c, &(m, h))| (order_key(-(m.dot(grid.s) + h.dot(grid.s.abs()))), c as u32)),
    );
    nearest_first(order, counts, nearest);
    let (aav, aan) = (av.abs(), an.abs());
    let pad = 2.0 * tie_lat + 1e-9;
    // With back faces culled: a triangle faces the sensor when its projected area is
    // positive in a right-handed (v, n, s) frame (counter-clockwise seen from outside).
    let front = if mesh.cones.is_empty() {
        0.0
    } else if grid.v.cross(grid.n).dot(grid.s) > 0.0 {
        1.0
    } else {
        -1.0
    };
    // A cluster's footprints (lanes past the cluster's count are NaN, never drawn).
    let mut fp = Footprints::EMPTY;
    for &(key, c) in nearest.iter() {
        let c = c as usize;
        let Some(&(m, h)) = mesh.boxes.get(c) else { continue };
        // The lattice points the cluster's box may reach, grown by the tie distance.
        let (mx, my) = (m.dot(av) - ov, m.dot(an) - on);
        // (Twice the tie distance and a little more, against rounding of the box.)
        let (hx, hy) = (h.dot(aav) + pad, h.dot(aan) + pad);
        let (lo_x, hi_x, lo_y, hi_y) = (
            (mx - hx).max(0.0),
            (mx + hx).min(xmax),
            (my - hy).max(0.0),
            (my + hy).min(ymax),
        );
        if !(lo_x <= hi_x && lo_y <= hi_y) {
            continue;
        }
        let (i0, i1, k0, k1) = (ceil(lo_x), hi_x as usize, ceil(lo_y), hi_y as usize);
        if i0 > i1 || k0 > k1 {
            continue;
        }
        // Behind every reachable cell by more than `tie` (an empty cell has depth
        // -inf, so it is never behind): nothing of the cluster can be seen.
        let zmax = -f64_of_key(key);
        if (i1 - i0 + 1) * (k1 - k0 + 1) <= CULL_MAX_CELLS
            && (k0..k1 + 1).all(|k| {
                depth[k * grid.nv + i0..k * grid.nv + i1 + 1]
                    .iter()
                    .all(|&d| d > zmax + tie)
            })
        {
            continue;
        }
        let (Some(soup), Some(&first), Some(&last)) = (mesh.soup.get(c), mesh.starts.get(c), mesh.starts.get(c + 1))
        else {
            continue;
        };
        let (first, last) = (first as usize, last as usize);
        // Which triangles reach a lattice point, first for the whole cluster without a
        // branch (a third of them do, in no predictable pattern), two or four lanes at
        // a time ([`Footprints::fill`], which also drops those whose only lattice point
        // is outside them: [`Footprint::misses_its_point`]); then the drawn ones in order.
        fp.fill::<NATIVE>(soup, &proj, tie_lat, (xmax, ymax), front);
        // The drawn lanes in order, eight flags (bytes of 0 or 1) to a word.
        for (w, flags) in fp.drawn.chunks_exact(8).enumerate() {
            let mut bits = u64::from_le_bytes(std::array::from_fn(|b| u8::from(flags[b])));
            while bits != 0 {
                let b = bits.trailing_zeros() / 8;
                bits &= !(0xff << (8 * b));
                let k = 8 * w + b as usize;
                if k >= last - first {
                    break;
                }
                // Depths only for triangles that reach a lattice point.
                let mut f = fp.get(k);
                f.set_depths(soup, &proj, k);
                let t = mesh.ids.get(first + k).map_or(0, |&x| x as usize);
                draw(t, f, grid, tie, tie_lat, ids, depth);
            }
        }
    }
}

/// A triangle's projected corners, the lattice range its bounding box (grown by the
/// tie distance) spans in `f64` (`[x0, fx] x [y0, fy]`) and its projected area.
#[derive(Clone, Copy)]
struct Footprint {
    p: [(f64, f64, f64); 3],
    x0: f64,
    y0: f64,
    fx: f64,
    fy: f64,
    area: f64,
}

impl Footprint {
    /// The corners' depths, from lane `k` of `l`.
    #[inline(always)]
    fn set_depths(&mut self, l: &Soup, proj: &Projection, k: usize) {
        for (j, p) in self.p.iter_mut().enumerate() {
            p.2 = proj.z(l.corner(j, k));
        }
    }

    /// Whether the box holds one lattice point only, `(x0, y0)`, and it lies outside
    /// the triangle grown by the tie distance: [`draw`] would then leave every cell as
    /// it was (its point fails the `-near` test). Told from edge functions evaluated
    /// from the triangle's own corners, which differ from [`Edge::eval`]'s (from the
    /// smaller end) by rounding: a relative `1e-12` of the terms' bound is kept as a
    /// margin, thousands of times the worst rounding, so the answer only errs towards
    /// drawing. The terms' bound takes `reach`, at least the L1 distance from the point
    /// to any corner ([`Bound::reach`], one per triangle rather than one per edge).
    /// Without branches.
    #[inline(always)]
    fn misses_its_point(&self, tie_lat: f64, reach: f64) -> bool {
        let single = (self.x0 == self.fx) & (self.y0 == self.fy);
        let [p0, p1, p2] = self.p;
        let (x, y) = (self.x0, self.y0);
        // Counter-clockwise edge functions: the raw ones times the sign of the area.
        let sign = if self.area < 0.0 { -1.0 } else { 1.0 };
        let grow = tie_lat + 1e-12 * (4.0 + reach);
        let out = |a: (f64, f64, f64), b: (f64, f64, f64)| {
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let e = sign * (dx * (y - a.1) - dy * (x - a.0));
            e < -(grow * (dx.abs() + dy.abs()))
        };
        single & (out(p1, p2) | out(p2, p0) | out(p0, p1))
    }
}

/// The footprints of one cluster's triangles, lane by lane: the projected corners
/// `(px, py)` and the fields of their [`Footprint`]; `drawn` as [`Bound`]'s, less
/// the triangles that [`Footprint::misses_its_point`].
struct Footprints {
    px: [[f64; CLUSTER]; 3],
    py: [[f64; CLUSTER]; 3],
    x0: [f64; CLUSTER],
    y0: [f64; CLUSTER],
    fx: [f64; CLUSTER],
    fy: [f64; CLUSTER],
    area: [f64; CLUSTER],
    drawn: [bool; CLUSTER],
}

impl Footprints {
    const EMPTY: Footprints = Footprints {
        px: [[0.0; CLUSTER]; 3],
        py: [[0.0; CLUSTER]; 3],
        x0: [0.0; CLUSTER],
        y0: [0.0; CLUSTER],
        fx: [0.0; CLUSTER],
        fy: [0.0; CLUSTER],
        area: [0.0; CLUSTER],
        drawn: [false; CLUSTER],
    };

    /// Projects every lane of `l`'s corners, [`bound`]s it and tells whether it
    /// [`Footprint::misses_its_point`]. Without branches (unused lanes are NaN and
    /// never drawn; the footprints of lanes not drawn are formed too, and never read),
    /// so the loops run two (SSE2) or four (AVX2) lanes at a time.
    #[inline(always)]
    fn fill<const NATIVE: bool>(
        &mut self,
        l: &Soup,
        proj: &Projection,
        tie_lat: f64,
        (xmax, ymax): (f64, f64),
        front: f64,
    ) {
        for j in 0..3 {
            for k in 0..CLUSTER {
                let p = l.corner(j, k);
                self.px[j][k] = proj.x(p);
                self.py[j][k] = proj.y(p);
            }
        }
        for k in 0..CLUSTER {
            let p: [(f64, f64); 3] = std::array::from_fn(|j| (self.px[j][k], self.py[j][k]));
            let b = bound::<NATIVE>(p, tie_lat, (xmax, ymax), front);
            let f = b.footprint::<NATIVE>(std::array::from_fn(|j| (p[j].0, p[j].1, 0.0)));
            self.x0[k] = f.x0;
            self.y0[k] = f.y0;
            self.fx[k] = f.fx;
            self.fy[k] = f.fy;
            self.area[k] = f.area;
            self.drawn[k] = b.drawn & !f.misses_its_point(tie_lat, b.reach);
        }
    }

    /// Lane `k`'s [`Footprint`], its corners' depths 0 ([`Footprint::set_depths`]).
    #[inline(always)]
    fn get(&self, k: usize) -> Footprint {
        Footprint {
            p: std::array::from_fn(|j| (self.px[j][k], self.py[j][k], 0.0)),
            x0: self.x0[k],
            y0: self.y0[k],
            fx: self.fx[k],
            fy: self.fy[k],
            area: self.area[k],
        }
    }
}

/// The projection of a point `p` into lattice units and depth:
/// `(p . av - ov, p . an - on, p . s)`.
struct Projection {
    av: DVec3,
    an: DVec3,
    ov: f64,
    on: f64,
    s: DVec3,
}

impl Projection {
    #[inline(always)]
    fn x(&self, p: DVec3) -> f64 {
        p.dot(self.av) - self.ov
    }

    #[inline(always)]
    fn y(&self, p: DVec3) -> f64 {
        p.dot(self.an) - self.on
    }

    #[inline(always)]
    fn z(&self, p: DVec3) -> f64 {
        p.dot(self.s)
    }
}

impl Soup {
    /// Corner `j` of lane `k`, exactly (`f32` to `f64`).
    #[inline(always)]
    fn corner(&self, j: usize, k: usize) -> DVec3 {
        let [x, y, z] = &self.p[j];
        DVec3::new(f64::from(x[k]), f64::from(y[k]), f64::from(z[k]))
    }
}

/// What [`bound`] tells of one projected triangle.
#[derive(Clone, Copy, Debug)]
struct Bound {
    /// The low corner of the triangle's bounding box grown by the tie distance, clamped
    /// to the grid (`>= 0`).
    lo: (f64, f64),
    /// `floor` of the high corner, clamped to the grid's last lattice point.
    fx: f64,
    fy: f64,
    /// The projected area (twice the signed area).
    area: f64,
    /// At least the L1 distance from any corner to any lattice point of the box: its
    /// width and height, each grown by the tie distance.
    reach: f64,
    /// The box holds a lattice point, the area is finite and non-zero and, with `front`
    /// non-zero, the triangle faces the sensor.
    drawn: bool,
}

impl Bound {
    /// The [`Footprint`] of a drawn triangle of projected corners `p` (`p.2`, the
    /// depths, as given: [`Footprint::set_depths`] sets them once the triangle is known
    /// to reach a lattice point).
    #[inline(always)]
    fn footprint<const NATIVE: bool>(self, p: [(f64, f64, f64); 3]) -> Footprint {
        // When drawn, 0 <= lo <= floor(hi) <= max: ceil(lo) = -floor(-lo) is exact.
        Footprint {
            p,
            x0: -floor_in::<NATIVE>(-self.lo.0),
            y0: -floor_in::<NATIVE>(-self.lo.1),
            fx: self.fx,
            fy: self.fy,
            area: self.area,
        }
    }
}

/// The lattice range and area of the triangle of projected corners `p` (lattice
/// units), and whether it is drawn: its box holds a lattice point, its area is finite
/// and non-zero and, with `front` non-zero, it faces the sensor (`front * area > 0`).
/// Without branches, so that [`Footprints::fill`] runs two (SSE2) or four (AVX2)
/// triangles at a time.
#[inline(always)]
fn bound<const NATIVE: bool>(p: [(f64, f64); 3], tie_lat: f64, (xmax, ymax): (f64, f64), front: f64) -> Bound {
    let [p0, p1, p2] = p;
    // Most triangles are smaller than a cell: those around no lattice point are told in
    // `f64` compares only.
    let (min_x, max_x) = (min(min(p0.0, p1.0), p2.0), max(max(p0.0, p1.0), p2.0));
    let (min_y, max_y) = (min(min(p0.1, p1.1), p2.1), max(max(p0.1, p1.1), p2.1));
    let lo_x = max(min_x - tie_lat, 0.0);
    let hi_x = min(max_x + tie_lat, xmax);
    let lo_y = max(min_y - tie_lat, 0.0);
    let hi_y = min(max_y + tie_lat, ymax);
    // A lattice point of the box lies within `tie_lat` of the corners' range on
    // each axis (clamping only moves the box inwards).
    let reach = (max_x - min_x) + (max_y - min_y) + 2.0 * tie_lat;
    // A lattice point in [lo, hi] exists when floor(hi) >= lo. A NaN corner (an unused
    // lane) gives the whole grid here and fails the area test.
    let (fx, fy) = (floor_in::<NATIVE>(hi_x), floor_in::<NATIVE>(hi_y));
    let area = (p1.0 - p0.0) * (p2.1 - p0.1) - (p1.1 - p0.1) * (p2.0 - p0.0);
    // Finite (`area * 0` is NaN otherwise) and non-zero, as two float compares.
    let drawn = (fx >= lo_x) & (fy >= lo_y) & (area * 0.0 == 0.0) & (area != 0.0) & (front * area >= 0.0);
    Bound {
        lo: (lo_x, lo_y),
        fx,
        fy,
        area,
        reach,
        drawn,
    }
}

/// Draws triangle `t`, of footprint `f` ([`bound`] said it is drawn), into the
/// z-buffer. A triangle that [`Footprint::misses_its_point`] would leave every cell
/// as it was.
#[inline(always)]
fn draw(t: usize, f: Footprint, grid: &OrthoGrid, tie: f64, tie_lat: f64, ids: &mut [u32], depth: &mut [f64]) {
    let (cell, at) = Cell::new(t, f, tie, tie_lat);
    // A box of at most eight lattice points (seven in eight drawn triangles'): their
    // edge functions in lanes at once, without a branch, then only the points inside
    // the grown triangle ([`draw_block`]). [`draw_points`]'s loop costs a
    // hard-to-predict branch per point and per row.
    match at.nx * at.ny {
        ..=4 => draw_block::<4>(&cell, &at, grid.nv, ids, depth),
        5..=8 => draw_block::<8>(&cell, &at, grid.nv, ids, depth),
        _ => draw_points(&cell, &at, grid.nv, ids, depth),
    }
}

/// The lattice points of a triangle's box: `nx x ny` of them from `(x0, y0)`, the
/// first at cell `(i0, k0)`.
struct BoxAt {
    x0: f64,
    y0: f64,
    i0: usize,
    k0: usize,
    nx: usize,
    ny: usize,
}

/// [`draw`] point by point: the box's rows in turn, each point's edge functions, and
/// [`Cell::put`] for those inside the grown triangle.
#[inline(always)]
fn draw_points(cell: &Cell, at: &BoxAt, nv: usize, ids: &mut [u32], depth: &mut [f64]) {
    let (e, near) = (&cell.e, &cell.near);
    // Lattice coordinates counted in `f64` (exact integers) rather than converted per
    // point; half-open ranges (an inclusive one carries an exhaustion flag through
    // every iteration).
    let mut y = at.y0;
    for k in at.k0..at.k0 + at.ny {
        let r = [e[0].row(y), e[1].row(y), e[2].row(y)];
        y += 1.0;
        let base = k * nv;
        let mut x = at.x0 - 1.0;
        for i in at.i0..at.i0 + at.nx {
            x += 1.0;
            let w = [e[0].eval(r[0], x), e[1].eval(r[1], x), e[2].eval(r[2], x)];
            // Outside the triangle grown by the tie distance: nothing to do.
            if w[0] < -near[0] || w[1] < -near[1] || w[2] < -near[2] {
                continue;
            }
            cell.put(w, base + i, ids, depth);
        }
    }
}

/// What [`draw`] writes into a cell: triangle `t`'s edges `e` (counter-clockwise), their
/// tie distances `near` in edge-function units, the corners' depths over the area `z`,
/// and the depth tie `tie`.
struct Cell {
    t: u32,
    e: [Edge; 3],
    near: [f64; 3],
    z: [f64; 3],
    tie: f64,
}

impl Cell {
    /// Triangle `t` of footprint `f` ready to draw, and its box.
    #[inline(always)]
    fn new(t: usize, f: Footprint, tie: f64, tie_lat: f64) -> (Cell, BoxAt) {
        let Footprint {
            p: [p0, mut p1, mut p2],
            x0,
            y0,
            fx,
            fy,
            area,
        } = f;
        // The conversions of these integers are exact.
        let (i0, i1, k0, k1) = (index(x0), index(fx), index(y0), index(fy));
        if area < 0.0 {
            std::mem::swap(&mut p1, &mut p2);
        }
        // Edge k is opposite vertex k, so its edge function is vertex k's weight.
        let e = [
            Edge::new((p1.0, p1.1), (p2.0, p2.1)),
            Edge::new((p2.0, p2.1), (p0.0, p0.1)),
            Edge::new((p0.0, p0.1), (p1.0, p1.1)),
        ];
        // `|E| / |d|` is the distance to the edge's line, lattice units; `|dx| + |dy|`
        // bounds `|d|` from above (without a square root), so `near` errs towards ties.
        let near = e.map(|e| tie_lat * (e.dx.abs() + e.dy.abs()));
        let inv = 1.0 / area.abs();
        let cell = Cell {
            t: t as u32,
            e,
            near,
            z: [p0.2 * inv, p1.2 * inv, p2.2 * inv],
            tie,
        };
        let at = BoxAt {
            x0,
            y0,
            i0,
            k0,
            // (A drawn box holds a lattice point; an empty one draws nothing.)
            nx: (i1 + 1).saturating_sub(i0),
            ny: (k1 + 1).saturating_sub(k0),
        };
        (cell, at)
    }

    /// Cell `c`, whose lattice point has edge functions `w` and lies inside the
    /// triangle grown by the tie distance: a tie just outside an edge, else the
    /// triangle's depth there against the nearest so far.
    #[inline(always)]
    fn put(&self, w: [f64; 3], c: usize, ids: &mut [u32], depth: &mut [f64]) {
        let (e, near, tie) = (&self.e, &self.near, self.tie);
        let edge = w[0] < near[0] || w[1] < near[1] || w[2] < near[2];
        if !(e[0].inside(w[0]) && e[1].inside(w[1]) && e[2].inside(w[2])) {
            // Just outside an edge: the caster may still hit this triangle.
            ids[c] |= TIE;
            return;
        }
        let z = w[0] * self.z[0] + w[1] * self.z[1] + w[2] * self.z[2];
        let d = depth[c];
        // A tie mark stays: a nearer triangle just missed may still be hit.
        if z > d + tie {
            depth[c] = z;
            ids[c] = (ids[c] & TIE) | self.t | if edge { TIE } else { 0 };
        } else if z >= d - tie {
            // A depth tie with the nearest so far: keep the nearer, mark the cell.
            if z > d {
                depth[c] = z;
                ids[c] = self.t | TIE;
            }
            ids[c] |= TIE;
        }
    }
}

/// [`draw`] for a box of at most `N` lattice points: lane `l` holds point `l % nx` of
/// row `l / nx` ([`block_offsets`]), every lane's edge functions are formed at once
/// (the same operations as [`draw_points`], so the same bits; `N` is four or eight
/// `f64` lanes, one or two AVX2 registers), and only the points inside the grown
/// triangle are put, as [`draw_points`] puts them.
#[inline(always)]
fn draw_block<const N: usize>(cell: &Cell, at: &BoxAt, nv: usize, ids: &mut [u32], depth: &mut [f64]) {
    let lanes = block_offsets::<N>(at.nx);
    let (e, near) = (&cell.e, &cell.near);
    let (mut xs, mut ys) = ([0.0; N], [0.0; N]);
    for l in 0..N {
        xs[l] = at.x0 + lanes.fx[l];
        ys[l] = at.y0 + lanes.fy[l];
    }
    let mut w = [[0.0; N]; 3];
    let mut out = [false; N];
    for j in 0..3 {
        for l in 0..N {
            w[j][l] = e[j].eval(e[j].row(ys[l]), xs[l]);
            out[l] |= w[j][l] < -near[j];
        }
    }
    let mut keep = 0u32;
    for (l, &o) in out.iter().enumerate() {
        keep |= u32::from(!o) << l;
    }
    keep &= (1 << (at.nx * at.ny).min(N)) - 1;
    let first = at.k0 * nv + at.i0;
    while keep != 0 {
        let l = keep.trailing_zeros() as usize;
        keep &= keep - 1;
        let c = first + usize::from(lanes.dy[l]) * nv + usize::from(lanes.dx[l]);
        cell.put([w[0][l], w[1][l], w[2][l]], c, ids, depth);
    }
}

/// Where lanes `0..N` of [`draw_block`] sit in a box `nx` (`1..=N`) points wide: row by
/// row, lanes past the box's points masked off by the caller.
#[derive(Clone, Copy)]
struct Lanes<const N: usize> {
    /// Offsets from the box's first point, in points: along a row and in rows.
    dx: [u8; N],
    dy: [u8; N],
    /// The same as `f64` to add to the first point's coordinates, a zero row offset
    /// as -0.0: `y0 + -0.0` is `y0` whatever the sign of a zero `y0`, as in
    /// [`draw_points`]' first row (`y0 + 0.0` turns a -0.0 into +0.0). Every
    /// coordinate is then the value [`draw_points`] counts to.
    fx: [f64; N],
    fy: [f64; N],
}

/// The [`Lanes`] of a box `nx` points wide.
#[inline(always)]
fn block_offsets<const N: usize>(nx: usize) -> Lanes<N> {
    const fn table<const N: usize>() -> [Lanes<N>; N] {
        let mut t = [Lanes {
            dx: [0; N],
            dy: [0; N],
            fx: [0.0; N],
            fy: [0.0; N],
        }; N];
        let mut w = 0;
        while w < N {
            let mut l = 0;
            while l < N {
                let (dx, dy) = (l % (w + 1), l / (w + 1));
                t[w].dx[l] = dx as u8;
                t[w].dy[l] = dy as u8;
                t[w].fx[l] = dx as f64;
                t[w].fy[l] = if dy == 0 { -0.0 } else { dy as f64 };
                l += 1;
            }
            w += 1;
        }
        t
    }
    let t: &[Lanes<N>; N] = &const { table::<N>() };
    t[nx.clamp(1, N) - 1]
}

/// `x` when `c`, else `y`, by masking their bits (no branch).
#[inline(always)]
fn select(c: bool, x: f64, y: f64) -> f64 {
    let m = u64::from(c).wrapping_neg();
    f64::from_bits((x.to_bits() & m) | (y.to_bits() & !m))
}

/// `ceil(x)` of a finite `x >= 0` below `usize::MAX` (without a libm call).
#[inline(always)]
fn ceil(x: f64) -> usize {
    let t = x as usize;
    t + usize::from((t as f64) < x)
}

/// `floor(x)` for `|x| < 2^51` (without a libm call or an integer conversion): adding
/// and removing `1.5 * 2^52` rounds to the nearest integer, exactly; a NaN stays NaN.
/// Beyond `2^51` the result is within one of `x`, which the bounds test tolerates
/// (such bounds are clamped to the grid first).
#[inline(always)]
fn floor(x: f64) -> f64 {
    let r = (x + ROUNDER) - ROUNDER;
    if r > x { r - 1.0 } else { r }
}

/// `floor(x)`: with `NATIVE`, [`f64::floor`] (one `roundpd` where the code is built
/// for SSE4.1 or later, a libm call otherwise) plus `0.0`, else the inline [`floor`].
/// The same bits for `|x| < 2^51` (the `+ 0.0` turns `floor(-0.0) = -0.0` into the
/// inline version's `+0.0`, so a box starting at column or row 0 has `x0` or `y0`
/// of `-0.0` on both paths), which holds wherever the value decides anything: a drawn
/// triangle's bounds lie on the grid (a lane not drawn is never read).
#[inline(always)]
fn floor_in<const NATIVE: bool>(x: f64) -> f64 {
    if NATIVE { x.floor() + 0.0 } else { floor(x) }
}

/// The integer `v` (`0 <= v < 2^52`, integer-valued) as an index: `v + 2^52` holds it
/// in its low mantissa bits, which spares the checked float-to-`usize` conversion.
#[inline(always)]
fn index(v: f64) -> usize {
    ((v + TWO_52).to_bits() & ((1 << 52) - 1)) as usize
}

/// The smaller of `a` and `b` (either when one is NaN): one `minsd`, where
/// [`f64::min`]'s NaN rule costs several instructions.
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The larger of `a` and `b` (either when one is NaN), as [`min`].
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// As [`rasterize_into`], allocating its output.
pub fn rasterize(mesh: &RasterMesh, grid: &OrthoGrid, tie: f64) -> Vec<u32> {
    let mut scratch = Scratch::default();
    rasterize_into(mesh, grid, tie, &mut scratch);
    scratch.ids
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    fn tri(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> Triangle {
        Triangle {
            v0: Vec3A::from(a),
            v1: Vec3A::from(b),
            v2: Vec3A::from(c),
        }
    }

    /// Looking straight down: `s = z`, `v = y`, `n = -x` (a right-handed frame).
    fn down(nv: usize, nn: usize) -> OrthoGrid {
        OrthoGrid {
            s: DVec3::Z,
            v: DVec3::Y,
            n: -DVec3::X,
            g_v: 1.0,
            g_n: 1.0,
            v0: 0.0,
            n0: 0.0,
            nv,
            nn,
        }
    }

    /// A cube of `n x n` quads a face, pushed onto the unit sphere: closed, every
    /// triangle counter-clockwise seen from outside, normals varying within clusters.
    fn ball(n: i32) -> Vec<Triangle> {
        let faces: [([i32; 3], [i32; 3], [i32; 3]); 6] = [
            ([1, 0, 0], [0, 1, 0], [0, 0, 1]),
            ([-1, 0, 0], [0, 0, 1], [0, 1, 0]),
            ([0, 1, 0], [0, 0, 1], [1, 0, 0]),
            ([0, -1, 0], [1, 0, 0], [0, 0, 1]),
            ([0, 0, 1], [1, 0, 0], [0, 1, 0]),
            ([0, 0, -1], [0, 1, 0], [1, 0, 0]),
        ];
        let mut out = Vec::new();
        for (nrm, u, w) in faces {
            // Lattice points of the face, integers in [-n, n]: shared along cube edges.
            let at = |i: i32, j: i32| {
                let q: [i32; 3] = std::array::from_fn(|k| nrm[k] * n + u[k] * (2 * i - n) + w[k] * (2 * j - n));
                let v = DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64).normalize();
                [v.x as f32, v.y as f32, v.z as f32]
            };
            for i in 0..n {
                for j in 0..n {
                    let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                    out.push(tri(a, b, c));
                    out.push(tri(a, c, d));
                }
            }
        }
        out
    }

    #[test]
    fn only_closed_outward_meshes_cull_back_faces() {
        let t = ball(4);
        assert!(RasterMesh::new(&t).culls_back_faces());
        // Inside out, open, or a closed sheet of no volume: drawn in full.
        let flipped: Vec<Triangle> = t.iter().map(|x| tri(x.v0.into(), x.v2.into(), x.v1.into())).collect();
        assert!(!RasterMesh::new(&flipped).culls_back_faces());
        assert!(!RasterMesh::new(&t[1..]).culls_back_faces());
        let sheet = [t[0], tri(t[0].v0.into(), t[0].v2.into(), t[0].v1.into())];
        assert!(!RasterMesh::new(&sheet).culls_back_faces());
        // A second piece inside out, or one triangle twice.
        let mut two = t.clone();
        two.extend(
            flipped
                .iter()
                .map(|x| tri((x.v0 + 3.0).into(), (x.v1 + 3.0).into(), (x.v2 + 3.0).into())),
        );
        assert!(!RasterMesh::new(&two).culls_back_faces());
        let mut twice = t.clone();
        twice.push(t[5]);
        assert!(!RasterMesh::new(&twice).culls_back_faces());
        // Two outward pieces: culled.
        let mut pair = t.clone();
        pair.extend(
            t.iter()
                .map(|x| tri((x.v0 + 3.0).into(), (x.v1 + 3.0).into(), (x.v2 + 3.0).into())),
        );
        assert!(RasterMesh::new(&pair).culls_back_faces());
    }

    #[test]
    fn culled_clusters_face_away_and_culling_keeps_every_hit() {
        let t = ball(12);
        let culled = RasterMesh::new(&t);
        assert!(culled.culls_back_faces());
        // The clusters hold every triangle once, at most `CLUSTER` of them each.
        let mut ids = culled.ids.clone();
        ids.sort_unstable();
        assert!(ids.iter().copied().eq(0..t.len() as u32));
        assert!(
            culled
                .starts
                .windows(2)
                .all(|w| w[0] < w[1] && w[1] - w[0] <= CLUSTER as u32)
        );
        assert_eq!(culled.starts.last().copied(), Some(t.len() as u32));
        let mut full = culled.clone();
        full.cones.clear();
        let (mut skipped, mut differ) = (0, 0);
        for k in 0..40 {
            let (az, el) = (0.157 * k as f64, 0.7 * ((k % 9) as f64 / 9.0 - 0.5));
            let s = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let v = s.cross(DVec3::Z).normalize();
            // Both handednesses of (v, n, s).
            let n = if k % 2 == 0 { v.cross(s) } else { s.cross(v) };
            for (c, &(a, l)) in culled.cones.iter().enumerate() {
                if a.dot(s) < l {
                    skipped += 1;
                    let slots = culled.starts[c] as usize..culled.starts[c + 1] as usize;
                    for x in culled.ids[slots].iter().map(|&i| &t[i as usize]) {
                        let nrm = (x.v1 - x.v0).cross(x.v2 - x.v0).as_dvec3();
                        assert!(nrm.dot(s) < 0.0, "cluster {c} culled at {s:?}");
                    }
                }
            }
            let g = OrthoGrid {
                s,
                v,
                n,
                g_v: 0.03,
                g_n: 0.021,
                v0: -40.0,
                n0: -55.0,
                nv: 80,
                nn: 110,
            };
            let (a, b) = (rasterize(&culled, &g, 1e-6), rasterize(&full, &g, 1e-6));
            assert!(a.iter().any(|&id| id & !TIE != NO_TRIANGLE));
            for (c, (&x, &y)) in a.iter().zip(&b).enumerate() {
                // Where the culled z-buffer is sure, it names the full one's triangle.
                if x & TIE == 0 {
                    assert_eq!(x, y & !TIE, "look {k} cell {c}");
                }
                differ += usize::from(x != y);
            }
        }
        assert!(skipped > 0);
        // Only tie marks of hidden back faces' edges may differ.
        assert!(differ < 40 * 80 * 110 / 50, "{differ}");
    }

    #[test]
    fn a_triangle_said_to_miss_its_lattice_point_misses_it_exactly() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let (tie_lat, lim) = (1e-6, (4095.0, 4095.0));
        let (mut said, mut checked) = (0, 0);
        for k in 0..200_000 {
            // Small triangles about a lattice point far from the origin, some with an
            // edge through the point or within rounding of it.
            let c = (rng.random_range(100..4000) as f64, rng.random_range(100..4000) as f64);
            let mut v: [(f64, f64, f64); 3] = std::array::from_fn(|_| {
                (
                    c.0 + rng.random_range(-0.9..0.9),
                    c.1 + rng.random_range(-0.9..0.9),
                    0.0,
                )
            });
            if k % 2 == 0 {
                // Vertex 2 on the line from vertex 1 through the lattice point, nudged.
                let t = rng.random_range(-1.5..-0.2);
                let e = [0.0, 1e-15, -1e-13, 1e-9, -1e-7, 1e-6][k / 2 % 6];
                v[2] = (c.0 + t * (v[1].0 - c.0) + e, c.1 + t * (v[1].1 - c.1), 0.0);
            }
            let b = bound::<false>(v.map(|p| (p.0, p.1)), tie_lat, lim, 0.0);
            let f = b.footprint::<false>(v);
            if !b.drawn || f.x0 != f.fx || f.y0 != f.fy {
                continue;
            }
            checked += 1;
            if !f.misses_its_point(tie_lat, b.reach) {
                continue;
            }
            said += 1;
            // As `draw` orients and evaluates: some edge rejects the point.
            let [p0, mut p1, mut p2] = v;
            if f.area < 0.0 {
                std::mem::swap(&mut p1, &mut p2);
            }
            let e = [
                Edge::new((p1.0, p1.1), (p2.0, p2.1)),
                Edge::new((p2.0, p2.1), (p0.0, p0.1)),
                Edge::new((p0.0, p0.1), (p1.0, p1.1)),
            ];
            let out = e.iter().any(|e| {
                let near = tie_lat * (e.dx.abs() + e.dy.abs());
                e.eval(e.row(f.y0), f.x0) < -near
            });
            assert!(out, "triangle {v:?}");
        }
        assert!(said > 10_000 && checked > said, "{said} of {checked}");
    }

    #[test]
    fn drawing_small_boxes_at_once_puts_what_the_point_loop_puts() {
        // Triangles drawn over one z-buffer twice, by `draw` (which takes boxes of up
        // to eight lattice points in lanes) and by `draw_points` alone: after every
        // triangle its box's cells, and at the end every cell (nothing written outside
        // a box), hold the same triangle, tie mark and depth bit for bit. Random ones
        // of sizes up to three cells, slivers along either axis for every box shape of
        // up to eight points, some edges through lattice points, some sharing a depth
        // (ties); and a triangle whose box starts at row 0 with an edge along it at
        // depth -0 (its first row is `y0 = -0.0`: a lane that formed `+0.0` there
        // stored the other zero).
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        let grid = down(48, 40);
        let (tie, tie_lat) = (1e-3, 1e-3);
        let lim = ((grid.nv - 1) as f64, (grid.nn - 1) as f64);
        let cells = grid.cells();
        let (mut ids_a, mut depth_a) = (vec![NO_TRIANGLE; cells], vec![f64::NEG_INFINITY; cells]);
        let (mut ids_b, mut depth_b) = (ids_a.clone(), depth_a.clone());
        let mut shapes = std::collections::BTreeMap::<(usize, usize), usize>::new();
        let row0 = [(8.5, 0.0, -0.0), (4.5, 0.0, -0.0), (6.5, -2.0, 1.0)];
        for t in 0..60_001 {
            let v = if t == 0 {
                row0
            } else if t % 6 == 5 {
                // A sliver along x or y, its box 1 to 9 points long.
                let c = (rng.random_range(10.0..38.0), rng.random_range(10.0..30.0));
                let len = rng.random_range(0.5..9.5);
                let (w, z) = (rng.random_range(0.05..0.3), rng.random_range(0.0..1.0));
                let (a, b) = if t % 12 == 5 {
                    ((len, 0.0), (0.0, w))
                } else {
                    ((0.0, len), (w, 0.0))
                };
                [(c.0, c.1, z), (c.0 + a.0, c.1 + a.1, z), (c.0 + b.0, c.1 + b.1, z)]
            } else {
                let c = (rng.random_range(2.0..45.0), rng.random_range(2.0..37.0));
                let size: f64 = [0.6, 1.2, 2.0, 3.0][t % 4];
                let z = if t % 3 == 0 { 0.5 } else { rng.random_range(0.0..1.0) };
                let mut v: [(f64, f64, f64); 3] = std::array::from_fn(|_| {
                    (
                        c.0 + rng.random_range(-size..size),
                        c.1 + rng.random_range(-size..size),
                        z + rng.random_range(-1e-4..1e-4),
                    )
                });
                if t % 5 == 0 {
                    // An edge through a lattice point.
                    let (x, y) = (c.0.round(), c.1.round());
                    v[1] = (2.0 * x - v[0].0, 2.0 * y - v[0].1, v[1].2);
                }
                v
            };
            let b = bound::<false>(v.map(|p| (p.0, p.1)), tie_lat, lim, 0.0);
            if !b.drawn {
                continue;
            }
            let f = b.footprint::<false>(v);
            let (cell, at) = Cell::new(t, f, tie, tie_lat);
            *shapes.entry((at.nx, at.ny)).or_default() += 1;
            draw(t, f, &grid, tie, tie_lat, &mut ids_a, &mut depth_a);
            draw_points(&cell, &at, grid.nv, &mut ids_b, &mut depth_b);
            for k in at.k0..at.k0 + at.ny {
                for c in k * grid.nv + at.i0..k * grid.nv + at.i0 + at.nx {
                    assert!(
                        ids_a[c] == ids_b[c] && depth_a[c].to_bits() == depth_b[c].to_bits(),
                        "triangle {t} {v:?} ({} x {} box), cell {c}: {:#x} {:e} against {:#x} {:e}",
                        at.nx,
                        at.ny,
                        ids_a[c],
                        depth_a[c],
                        ids_b[c],
                        depth_b[c]
                    );
                }
            }
        }
        assert!(ids_a == ids_b, "triangles or tie marks differ");
        let bits = |d: &[f64]| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(bits(&depth_a) == bits(&depth_b), "depths differ");
        // The row-0 triangle (triangle 0) holds its cells at a zero depth (so the case
        // was met), and every box shape the lanes take was drawn, and larger ones too.
        assert!(
            (5..9).all(|i| depth_b[i] == 0.0 && ids_b[i] & !TIE == 0),
            "{:?} {:?}",
            &ids_b[5..9],
            &depth_b[5..9]
        );
        for nx in 1..=8usize {
            for ny in (1..=8usize).filter(|ny| nx * ny <= 8) {
                let n = shapes.get(&(nx, ny)).copied().unwrap_or(0);
                assert!(n >= 10, "{nx} x {ny} boxes: {n} ({shapes:?})");
            }
        }
        assert!(shapes.keys().filter(|(x, y)| x * y > 8).count() > 10, "{shapes:?}");
        let (drawn, ties) = (
            ids_a.iter().filter(|&&i| i & !TIE != NO_TRIANGLE).count(),
            ids_a.iter().filter(|&&i| i & TIE != 0).count(),
        );
        assert!(drawn > cells / 2 && ties > 100, "{drawn} drawn, {ties} ties of {cells}");
    }

    #[test]
    fn floor_and_index_without_conversions() {
        for x in [
            0.0,
            -0.0,
            0.5,
            1.0,
            1.5,
            2.5,
            3.0 - 1e-12,
            7.999_999,
            -0.25,
            -3.0,
            1e6 + 0.5,
            2.0f64.powi(40) + 1.0,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
            assert_eq!(-floor(-x), x.ceil(), "{x}");
            for y in [x, -x] {
                assert_eq!(floor_in::<true>(y).to_bits(), floor_in::<false>(y).to_bits(), "{y}");
            }
        }
        assert!(floor(f64::NAN).is_nan());
        for v in [0.0, -0.0, 1.0, 255.0, 16_777_216.0, 2.0f64.powi(40)] {
            assert_eq!(index(v), v as usize, "{v}");
        }
    }

    /// `nearest_first` is a permutation, nearest first to within one depth interval
    /// (`(hi - lo) / (n - 1)`), mesh order within an interval; depths that are not all
    /// finite get the exact order.
    #[test]
    fn clusters_come_nearest_first_to_within_one_interval() {
        let (mut counts, mut out) = (Vec::new(), Vec::new());
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for n in [0usize, 1, 2, 3, 17, 400] {
            let z: Vec<f64> = (0..n)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
                })
                .collect();
            let order: Vec<(u64, u32)> = z.iter().enumerate().map(|(c, &d)| (order_key(-d), c as u32)).collect();
            nearest_first(&order, &mut counts, &mut out);
            let mut seen: Vec<u32> = out.iter().map(|&(_, c)| c).collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..n as u32).collect::<Vec<_>>(), "a permutation, n {n}");
            if n < 2 {
                continue;
            }
            let (lo, hi) = (
                z.iter().copied().fold(f64::INFINITY, f64::min),
                z.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            );
            let width = (hi - lo) / (n - 1) as f64;
            for w in out.windows(2) {
                let (a, b) = (z[w[0].1 as usize], z[w[1].1 as usize]);
                assert!(a >= b - width * (1.0 + 1e-12), "n {n}: {a} before {b}");
                if a < b {
                    assert!(w[0].1 < w[1].1, "within an interval the mesh order");
                }
            }
        }
        // An infinite depth: the exact sort.
        let order = vec![
            (order_key(-1.0), 0),
            (order_key(f64::NEG_INFINITY), 1),
            (order_key(-2.0), 2),
        ];
        nearest_first(&order, &mut counts, &mut out);
        assert_eq!(out.iter().map(|&(_, c)| c).collect::<Vec<_>>(), [1, 2, 0]);
    }

    #[test]
    fn order_keys_sort_as_total_cmp_and_invert() {
        let xs = [f64::NEG_INFINITY, -3.5, -1e-300, -0.0, 0.0, 1e-300, 2.0, f64::INFINITY];
        for w in xs.windows(2) {
            assert!(order_key(w[0]) < order_key(w[1]), "{w:?}");
        }
        for x in xs {
            assert_eq!(f64_of_key(order_key(x)).to_bits(), x.to_bits());
        }
    }

    #[test]
    fn shared_edges_through_lattice_points_are_covered_exactly_once() {
        // A fan of triangles around (2, 2) in lattice coordinates, edges and the
        // centre on lattice points, in both windings: every covered point once.
        let g = down(6, 6);
        let to3 = |x: f64, y: f64| [-(y + 0.5) as f32, (x + 0.5) as f32, 0.0];
        let ring = [(0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0), (0.0, 2.0)];
        let c = (2.0, 2.0);
        let mut tris = Vec::new();
        for w in 0..ring.len() {
            let (a, b) = (ring[w], ring[(w + 1) % ring.len()]);
            if w % 2 == 0 {
                tris.push(tri(to3(c.0, c.1), to3(a.0, a.1), to3(b.0, b.1)));
            } else {
                tris.push(tri(to3(b.0, b.1), to3(a.0, a.1), to3(c.0, c.1)));
            }
        }
        let mut count = vec![0; g.cells()];
        for t in &tris {
            for (c, &id) in rasterize(&RasterMesh::new(std::slice::from_ref(t)), &g, 0.0)
                .iter()
                .enumerate()
            {
                count[c] += usize::from(id & !TIE != NO_TRIANGLE);
            }
        }
        // The square [0, 5]^2 has 6 x 6 lattice points; the fan covers it, each once
        // except the outer boundary's right/bottom halves (the top-left rule).
        assert!(count.iter().all(|&n| n <= 1), "{count:?}");
        let interior = (1..5).flat_map(|k| (1..5).map(move |i| k * 6 + i));
        assert!(interior.into_iter().all(|c| count[c] == 1), "{count:?}");
    }

    #[test]
    fn nearest_triangle_wins_and_edge_on_triangles_cover_nothing() {
        let g = down(4, 4);
        let far = tri([0.0, 0.0, 0.0], [-4.0, 0.0, 0.0], [0.0, 4.0, 0.0]);
        let near = tri([0.0, 0.0, 1.0], [0.0, 4.0, 1.0], [-4.0, 0.0, 1.0]);
        let edge_on = tri([0.0, 0.0, 2.0], [-4.0, 0.0, 2.0], [-4.0, 0.0, 3.0]);
        let ids: Vec<u32> = rasterize(&RasterMesh::new(&[far, near, edge_on]), &g, 1e-6)
            .iter()
            .map(|i| i & !TIE)
            .collect();
        assert!(ids.contains(&1));
        assert!(!ids.contains(&0) && !ids.contains(&2), "{ids:?}");
        let ids: Vec<u32> = rasterize(&RasterMesh::new(&[near, far]), &g, 1e-6)
            .iter()
            .map(|i| i & !TIE)
            .collect();
        assert!(!ids.contains(&1));
    }

    #[test]
    fn ties_are_marked_near_edges_and_equal_depths_only() {
        let g = down(4, 4);
        // Lattice points (i, k) at y = i + 0.5, x = -(k + 0.5); this triangle's legs
        // pass 0.25 from the nearest lattice points, its hypotenuse i + k = 3 through them.
        let a = tri([-0.25, 0.25, 0.0], [-3.75, 0.25, 0.0], [-0.25, 3.75, 0.0]);
        let ids = rasterize(&RasterMesh::new(&[a]), &g, 1e-3);
        for k in 0..4 {
            for i in 0..4 {
                let id = ids[k * 4 + i];
                if i + k != 3 {
                    assert_eq!(id & !TIE, if i + k < 3 { 0 } else { NO_TRIANGLE }, "({i}, {k})");
                }
                assert_eq!(id & TIE != 0, i + k == 3, "({i}, {k})");
            }
        }
        // The same triangle twice, 1e-4 apart in depth: a tie everywhere it covers.
        let mut b = a;
        for v in [&mut b.v0, &mut b.v1, &mut b.v2] {
            v.z = 1e-4;
        }
        let ids = rasterize(&RasterMesh::new(&[a, b]), &g, 1e-3);
        assert!(
            ids.iter().all(|&id| id & !TIE == NO_TRIANGLE || id == 1 | TIE),
            "{ids:?}"
        );
        let ids = rasterize(&RasterMesh::new(&[a, b]), &g, 1e-5);
        assert!(ids.iter().filter(|&&id| id == 1).count() == 6, "{ids:?}");
    }
}
