//! The CC0 Kenney meshes in `shared/meshes` (when that folder exists): real-world OBJ
//! files with six-number `v` lines, missing .mtl files, groups and degenerate faces.

use std::path::PathBuf;

use host_gen::mesh::{self, Forward, NormalizeOptions, UpAxis};

fn dir() -> Option<PathBuf> {
    // SALATR_MESHES names the folder for a checkout elsewhere (a git worktree).
    let d = std::env::var_os("SALATR_MESHES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/meshes")));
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

#[test]
fn default_orientation_warns_and_names_the_spec_keys_that_fix_it() {
    let Some(d) = dir() else { return };
    for file in [
        "kenney_sedan.obj",
        "kenney_truck.obj",
        "kenney_van.obj",
        "kenney_suv.obj",
    ] {
        let p = d.join(file);
        let (_, r) = mesh::load_file(&p, &NormalizeOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let w = r
            .orientation_warning()
            .unwrap_or_else(|| panic!("{file}: no warning for {r}"));
        assert!(
            w.contains(file)
                && w.contains("height")
                && w.contains("up=y,forward=z")
                && w.contains("--up y --forward z"),
            "{w}"
        );
        assert!(!w.contains('\n'), "{w}");
        // Read the right way, no warning; and a SPEC saying so reads the same mesh.
        let (m, r) = mesh::load_file(&p, &KENNEY).unwrap();
        assert_eq!(r.orientation_warning(), None, "{r}");
        let spec = mesh::spec::parse(&format!("van={},up=y,forward=z", p.display())).unwrap();
        let (m2, r2) = spec.load(&NormalizeOptions::default()).unwrap();
        assert_eq!((m2.vertices, r2.extents), (m.vertices.clone(), r.extents));
        // Only forward wrong (length across): the width check names forward.
        let (_, r) = mesh::load_file(
            &p,
            &NormalizeOptions {
                forward: Forward::X,
                ..KENNEY
            },
        )
        .unwrap();
        let w = r
            .orientation_warning()
            .unwrap_or_else(|| panic!("{file}: no warning for {r}"));
        assert!(w.contains("width") && w.contains("forward=z"), "{w}");
        // scale multiplies after the units, the frame's origin stays.
        let spec = mesh::spec::parse(&format!("van={},up=y,forward=z,scale=2", p.display())).unwrap();
        let (m3, r3) = spec.load(&NormalizeOptions::default()).unwrap();
        assert!((r3.scale - 2.0).abs() < 1e-12, "{r3}");
        let e = m3.extents();
        assert!((e.x - 2.0 * m.extents().x).abs() < 1e-9 && m3.bounds().unwrap().0.z.abs() < 1e-12);
    }
}

#[test]
fn pack_takes_specs_and_a_manifest_and_records_each_mesh() {
    let Some(d) = dir() else { return };
    let tmp = std::env::temp_dir().join(format!("hg-kenney-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    // A manifest beside copies of two meshes (relative `file`s), one SPEC, one default.
    for f in ["kenney_van.obj", "kenney_suv.obj"] {
        std::fs::copy(d.join(f), tmp.join(f)).unwrap();
    }
    let manifest = tmp.join("classes.toml");
    std::fs::write(
        &manifest,
        "[van]\nfile = \"kenney_van.obj\"\nup = \"y\"\nforward = \"z\"\n\n[suv]\nfile = \"kenney_suv.obj\"\nforward = \"z\"\nscale = 1.5\n",
    )
    .unwrap();
    let sedan = format!("sedan={},up=y,forward=z", d.join("kenney_sedan.obj").display());
    let out = tmp.join("k.atrpack");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_host-gen"))
        .args([
            "pack",
            "--source",
            "ig",
            "--nq",
            "4",
            "--bin",
            "90",
            "--az-step",
            "90",
            "--up",
            "y",
        ])
        .args([
            "--mesh",
            &sedan,
            "--classes",
            manifest.to_str().unwrap(),
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("mis-oriented"), "{stderr}");
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["classes"], serde_json::json!(["sedan", "van", "suv"]));
    let classes = &j["provenance"]["classes"];
    let sha = host_gen::provenance::sha256_file(&d.join("kenney_suv.obj")).unwrap();
    assert_eq!(classes[2]["sha256"], sha.as_str());
    // suv: up from --up (the manifest does not say), forward and scale from the manifest.
    assert_eq!(
        (classes[2]["up"].as_str(), classes[2]["forward"].as_str()),
        (Some("y"), Some("z"))
    );
    assert_eq!(classes[2]["scale"], 1.5);
    assert_eq!(j["provenance"]["source"]["source"], "ig");
    assert_eq!(j["provenance"]["source"]["az_step_deg"], 90.0);
    std::fs::remove_dir_all(&tmp).ok();
}
