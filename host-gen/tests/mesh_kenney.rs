//! The CC0 Kenney meshes in `shared/meshes` (when that folder exists): real-world OBJ
//! files with six-number `v` lines, missing .mtl files, groups and degenerate faces.

use std::path::PathBuf;

use host_gen::mesh::{self, Forward, NormalizeOptions, UpAxis};

fn dir() -> Option<PathBuf> {
    let d = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/meshes"));
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipped: {} does not exist", d.display());
        None
    }
}

/// Y up, nose toward +z, units metres (the models are toy-sized: about 2.6 m long).
const KENNEY: NormalizeOptions = NormalizeOptions {
    units: mesh::Units::M,
    up: UpAxis::Y,
    forward: Forward::Z,
};

#[test]
fn kenney_meshes_load_cleanly_in_the_target_frame() {
    let Some(d) = dir() else { return };
    for (file, tris) in [
        ("kenney_sedan.obj", 2032),
        ("kenney_truck.obj", 2082),
        ("kenney_van.obj", 2082),
        ("kenney_suv.obj", 2474),
    ] {
        let p = d.join(file);
        let (m, r) = mesh::load_file(&p, &KENNEY).unwrap_or_else(|e| panic!("{e}"));
        eprintln!("{r}");
        assert_eq!(r.triangles_in, tris, "{file}");
        assert!(r.degenerate_dropped <= 10, "{file}: {r}");
        // Long axis forward, 1.5 units wide, the wheels on the floor.
        let e = r.extents;
        assert!(
            e.x > 2.4 && e.x < 3.0 && (e.y - 1.5).abs() < 0.01 && e.z > 1.2 && e.z < 1.4,
            "{file}: {e}"
        );
        assert!(m.groups.iter().any(|g| g.starts_with("body")), "{file}: {:?}", m.groups);
        // The front wheels are at +x and the left wheels at +y: the axes are right.
        for t in 0..m.triangles.len() {
            let g = m.group_of(t);
            let c = m.triangle(t).iter().sum::<glam::DVec3>() / 3.0;
            if g.starts_with("wheel-front") {
                assert!(c.x > 0.0, "{file}: front wheel at x {}", c.x);
            }
            if g.starts_with("wheel-back") {
                assert!(c.x < 0.0, "{file}: back wheel at x {}", c.x);
            }
            if g.starts_with("wheel-") && g.contains("-left") {
                assert!(c.y > 0.0, "{file}: left wheel at y {}", c.y);
            }
            if g.starts_with("wheel-") && g.contains("-right") {
                assert!(c.y < 0.0, "{file}: right wheel at y {}", c.y);
            }
        }
        mesh::check_fits_scene(&m, 5.1).unwrap();
    }
}
