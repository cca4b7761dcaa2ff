//! The z-buffer first hits ([`Scene::cast_grid`]) against one BVH traversal per ray
//! ([`Scene::cast_grid_bvh`]) on the built-in targets and the CC0 Kenney meshes (when
//! `shared/meshes` exists; the built-ins with back faces culled, the Kenney meshes are
//! open and drawn in full): per ray the same triangle and a bit-identical hit, except on
//! edge and depth ties (at most 0.1% of rays), and IG and SAL images whose Pearson
//! correlation with the ray-cast ones is at least 0.9999. The SAL images compared are
//! the coherent ones (unit speckle weights): speckle draws are indexed by scatterer, so
//! one scatterer more or less re-draws every later one's speckle and a speckled image
//! is either bit-identical (no ray differs) or a different speckle realisation.
//!
//! Slow in a debug build: `cargo test --release -p host-gen --test raster_agreement`.

mod sim_common;
use sim_common::{builtin_and_kenney_meshes as meshes, pearson};

use glam::DVec3;
use host_gen::geometry::Look;
use host_gen::ig::{IgParams, image_from_hits};
use host_gen::mesh::Mesh;
use host_gen::raycast::{Caster, GridRays, GridSpec, Hit, Scene};
use host_gen::sim::{PreparedLook, SalParams, image_from_scatterers, scatterers};

/// Within this distance (metres, in the plane across the rays) of a triangle's edge, or
/// this close in depth, a ray is an edge or depth tie: `f32` rounding of coordinates a
/// few metres across is about 2.4e-7 m.
const TIE_EPS: f64 = 1e-5;

fn looks() -> Vec<Look> {
    let mut v = Vec::new();
    for el in [17.0, 15.0] {
        for az in [0.0, 37.0, 90.0, 151.0, 212.5, 300.0] {
            v.push(Look::new(az, el));
        }
    }
    v
}

/// Distance from `q` to the segment `a b`, all 2-D.
fn seg_dist(q: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((q.0 - a.0) * dx + (q.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((q.0 - a.0 - t * dx).powi(2) + (q.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// Whether the ray from `origin` along `-s` passes within [`TIE_EPS`] of an edge of
/// triangle `tri`, measured across the rays.
fn near_edge(mesh: &Mesh, tri: u32, origin: DVec3, gr: &GridRays) -> bool {
    let (v, n) = (gr.grid.v, gr.grid.n);
    let p = |x: DVec3| (x.dot(v), x.dot(n));
    let [a, b, c] = mesh.triangle(tri as usize).map(p);
    let q = p(origin);
    seg_dist(q, a, b).min(seg_dist(q, b, c)).min(seg_dist(q, c, a)) < TIE_EPS
}

fn is_tie(mesh: &Mesh, origin: DVec3, gr: &GridRays, bvh: Option<&Hit>, ras: Option<&Hit>) -> bool {
    let edge = |h: Option<&Hit>| h.is_some_and(|h| near_edge(mesh, h.tri, origin, gr));
    let depth = match (bvh, ras) {
        (Some(a), Some(b)) => (a.point - b.point).dot(gr.grid.s).abs() < TIE_EPS,
        _ => false,
    };
    edge(bvh) || edge(ras) || depth
}

#[test]
fn raster_and_bvh_agree_on_every_ray_but_edge_ties() {
    let (mut all_rays, mut all_diff) = (0usize, 0usize);
    for m in meshes() {
        let scene = Scene::new(&m);
        // The built-ins are closed and outward-facing: their back faces are skipped,
        // which the agreement below checks.
        let builtin = host_gen::targets::builtin_names().contains(&m.name.as_str());
        assert!(!builtin || scene.raster_culls_back_faces(), "{}", m.name);
        println!("{}: back faces culled: {}", m.name, scene.raster_culls_back_faces());
        let (mut rays, mut diff, mut same) = (0usize, 0usize, 0usize);
        // Differing rays: BVH hit / raster miss, the reverse, both hit within 1 mm, farther.
        let mut kinds = [0usize; 4];
        for look in looks() {
            for spec in [GridSpec::ig(), GridSpec::sal()] {
                let gr = scene.grid_rays(look, &spec).expect("a grid");
                let bvh = scene.cell_hits(look, &spec, Caster::Bvh);
                let ras = scene.cell_hits(look, &spec, Caster::Raster);
                assert_eq!(bvh.len(), gr.grid.cells());
                assert_eq!(ras.len(), bvh.len());
                rays += bvh.len();
                for (c, (b, r)) in bvh.iter().zip(&ras).enumerate() {
                    match (b, r) {
                        (None, None) => {}
                        (Some(b), Some(r)) if b.tri == r.tri => {
                            assert_eq!(b, r, "{}: {look:?} cell {c}: same triangle, different hit", m.name);
                            same += 1;
                        }
                        _ => {
                            let origin = gr.origin(c % gr.grid.nv, c / gr.grid.nv);
                            assert!(
                                is_tie(&m, origin, &gr, b.as_ref(), r.as_ref()),
                                "{}: {look:?} {spec:?} cell {c}: BVH {b:?} raster {r:?} is not an edge or depth tie",
                                m.name
                            );
                            diff += 1;
                            let kind = match (b, r) {
                                (Some(_), None) => 0,
                                (None, Some(_)) => 1,
                                (Some(b), Some(r)) if (b.point - r.point).length() < 1e-3 => 2,
                                _ => 3,
                            };
                            kinds[kind] += 1;
                            if std::env::var_os("RASTER_DEBUG").is_some() {
                                eprintln!(
                                    "{}: {look:?} refine {} cell {c}: BVH {b:?} raster {r:?}",
                                    m.name, spec.refine
                                );
                            }
                        }
                    }
                }
            }
        }
        eprintln!(
            "{}: {rays} rays, {same} same hits, {diff} edge/depth ties differ ({:.4}%): BVH-only {}, raster-only {}, \
             other triangle within 1 mm {}, farther {}",
            m.name,
            100.0 * diff as f64 / rays as f64,
            kinds[0],
            kinds[1],
            kinds[2],
            kinds[3]
        );
        assert!(same > 0, "{}: no hits at all", m.name);
        assert!(
            diff as f64 <= 1e-3 * rays as f64,
            "{}: {diff} of {rays} rays differ",
            m.name
        );
        all_rays += rays;
        all_diff += diff;
    }
    assert!(all_diff as f64 <= 1e-3 * all_rays as f64);
}

#[test]
fn ig_and_sal_images_from_raster_and_bvh_correlate() {
    let igp = IgParams::default();
    let salp = SalParams::sal();
    let mut worst = (1.0f64, 1.0f64);
    let (mut looks_n, mut speckle_same) = (0, 0);
    for m in meshes() {
        let scene = Scene::new(&m);
        for look in looks() {
            let a = scene.cast_grid(look, &igp.spec);
            let b = scene.cast_grid_bvh(look, &igp.spec);
            assert_eq!(a.rays, b.rays);
            let ia = image_from_hits(&a.hits, a.a_ray, &m, look, &igp).unwrap().0;
            let ib = image_from_hits(&b.hits, b.a_ray, &m, look, &igp).unwrap().0;
            let r_ig = pearson(&ia.data, &ib.data);
            let spec = salp.grid_spec();
            let a = scene.cast_grid(look, &spec);
            let b = scene.cast_grid_bvh(look, &spec);
            let sa = scatterers::from_hits(&a.hits, a.a_ray, &m, look, &salp).unwrap().0;
            let sb = scatterers::from_hits(&b.hits, b.a_ray, &m, look, &salp).unwrap().0;
            let coherent = |sc| {
                let z = PreparedLook::new(sc, look, &salp).unwrap().complex_look(0, 0, false);
                z.iter().map(|c| c.norm()).collect::<Vec<f64>>()
            };
            let r_sal = pearson(&coherent(&sa), &coherent(&sb));
            let ja = image_from_scatterers(&sa, look, &salp).unwrap();
            let jb = image_from_scatterers(&sb, look, &salp).unwrap();
            assert_eq!(
                ja == jb,
                sa == sb,
                "{}: {look:?}: the same scatterers give the same SAL image",
                m.name
            );
            speckle_same += usize::from(ja == jb);
            looks_n += 1;
            assert!(
                r_ig >= 0.9999 && r_sal >= 0.9999,
                "{}: {look:?}: IG {r_ig} SAL {r_sal}",
                m.name
            );
            worst = (worst.0.min(r_ig), worst.1.min(r_sal));
        }
    }
    eprintln!(
        "worst Pearson: IG {:.7}, coherent SAL {:.7}; speckled SA 1 SAL bit-identical in {speckle_same} of {looks_n} looks",
        worst.0, worst.1
    );
}
