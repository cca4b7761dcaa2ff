//! Mesh loaders on small fixtures: OBJ, STL (ASCII and binary), facet; errors that
//! name the file and the line or face; units and axes.

use std::path::{Path, PathBuf};

use glam::DVec3;
use host_gen::mesh::{self, Forward, MeshError, NormalizeOptions, Units, UpAxis};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// A fresh scratch directory per test (tests run in parallel).
fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("salatr-mesh-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn load(p: &Path) -> Result<(mesh::Mesh, mesh::NormalizeReport), MeshError> {
    mesh::load_file(p, &NormalizeOptions::default())
}

fn err_of(p: &Path) -> String {
    match load(p) {
        Ok(_) => panic!("{} loaded but should fail", p.display()),
        Err(e) => {
            let s = e.to_string();
            assert!(!s.contains('\n'), "error is not one line: {s}");
            assert!(
                s.contains(&p.display().to_string()),
                "error does not name the file: {s}"
            );
            s
        }
    }
}

#[test]
fn obj_groups_materials_missing_mtl_colours_and_degenerates() {
    let p = data("groups.obj");
    let (m, r) = load(&p).unwrap();
    assert_eq!(r.triangles_in, 8, "{r}");
    assert_eq!(r.degenerate_dropped, 2, "{r}");
    assert_eq!(m.triangles.len(), 6);
    assert_eq!(m.groups, ["body/paint", "glass/glass", "wheel/glass"]);
    let per_group: Vec<usize> = (0..3)
        .map(|g| m.tri_group.iter().filter(|&&x| x == g).count())
        .collect();
    assert_eq!(per_group, [2, 2, 2]);
    // Vertex 7 was only used by the dropped sliver: it must not survive.
    assert_eq!(m.vertices.len(), 6);
    // Footprint centred, floor at z = 0.
    let (lo, hi) = m.bounds().unwrap();
    assert!((lo + hi).truncate().length() < 1e-9 && lo.z.abs() < 1e-12, "{lo} {hi}");
    assert!((r.extents - DVec3::new(2.0, 1.0, 1.0)).length() < 1e-6, "{}", r.extents);
}

#[test]
fn obj_bad_inputs_name_file_and_line() {
    let d = scratch("objbad");
    let p = write(&d, "nan.obj", b"v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n");
    let e = err_of(&p);
    assert!(e.contains("line 3") && e.contains("NaN"), "{e}");
    let p = write(&d, "inf.obj", b"v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(err_of(&p).contains("line 2"));
    let p = write(&d, "range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\nf 1 2 9\n");
    let e = err_of(&p);
    assert!(
        e.contains("line 6") && e.contains("index 9") && e.contains("3 vertices"),
        "{e}"
    );
    let p = write(&d, "neg.obj", b"v 0 0 0\nv 1 0 0\nf -1 -2 -3\n");
    assert!(err_of(&p).contains("line 3"));
    let p = write(&d, "zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
    assert!(err_of(&p).contains("line 4"));
    let p = write(&d, "short.obj", b"v 0 0\n");
    assert!(err_of(&p).contains("line 1"));
    let p = write(&d, "flat.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n");
    let e = err_of(&p);
    assert!(e.contains("no triangles") && e.contains("2 degenerate"), "{e}");
    let p = write(&d, "empty.obj", b"# nothing\n");
    assert!(err_of(&p).contains("no triangles"));
    let p = write(&d, "garbage.obj", &[0x7f, b'E', b'L', b'F', 0, 1, 2, 0xff, 0xfe]);
    assert!(err_of(&p).contains("binary"));
    let p = d.join("missing.obj");
    assert!(err_of(&p).contains("cannot read"));
}

#[test]
fn obj_huge_coordinates_are_a_units_error() {
    let d = scratch("huge");
    let p = write(&d, "huge.obj", b"v 0 0 0\nv 2000 0 0\nv 0 1 0\nf 1 2 3\n");
    let e = err_of(&p);
    assert!(e.contains("larger than 1000 m") && e.contains("--units"), "{e}");
    // The same file in millimetres is 2 m long and fine.
    let opts = NormalizeOptions {
        units: Units::Mm,
        ..Default::default()
    };
    let (_, r) = mesh::load_file(&p, &opts).unwrap();
    assert!((r.extents.x - 2.0).abs() < 1e-9);
}

fn tetra() -> Vec<stl_io::Triangle> {
    let v = |x: f32, y: f32, z: f32| stl_io::Vector::new([x, y, z]);
    let p = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0), v(0.0, 0.0, 1.0)];
    [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
        .iter()
        .map(|&[a, b, c]| stl_io::Triangle {
            normal: v(0.0, 0.0, 0.0),
            vertices: [p[a], p[b], p[c]],
        })
        .collect()
}

fn binary_stl(tris: &[stl_io::Triangle]) -> Vec<u8> {
    let mut bytes = Vec::new();
    stl_io::write_stl(&mut bytes, tris.iter()).unwrap();
    bytes
}

fn ascii_stl(tris: &[stl_io::Triangle]) -> String {
    let mut s = String::from("solid tetra\n");
    for t in tris {
        s.push_str("  facet normal 0 0 0\n    outer loop\n");
        for v in &t.vertices {
            s.push_str(&format!("      vertex {} {} {}\n", v[0], v[1], v[2]));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str("endsolid tetra\n");
    s
}

#[test]
fn stl_binary_and_ascii_load_and_weld() {
    let d = scratch("stl");
    let bin = binary_stl(&tetra());
    for (name, bytes) in [
        ("t_bin.stl", bin.clone()),
        ("t_ascii.stl", ascii_stl(&tetra()).into_bytes()),
        // A binary file whose header starts "solid" (many exporters do this).
        ("t_solid_header.stl", {
            let mut b = bin.clone();
            b[..12].copy_from_slice(b"solid tetra ");
            b
        }),
        // No extension: sniffed by content.
        ("t_bin_noext", bin.clone()),
        (
            "t_ascii_bare_solid.stl",
            ascii_stl(&tetra()).replacen("solid tetra", "solid", 1).into_bytes(),
        ),
    ] {
        let p = write(&d, name, &bytes);
        let (m, r) = load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(m.triangles.len(), 4, "{name}");
        assert_eq!(m.vertices.len(), 4, "{name}: corners not welded");
        assert!((r.extents - DVec3::ONE).length() < 1e-6, "{name}: {}", r.extents);
    }
}

#[test]
fn stl_bad_inputs() {
    let d = scratch("stlbad");
    let mut t = tetra();
    t[2].vertices[1] = stl_io::Vector::new([f32::NAN, 0.0, 0.0]);
    let p = write(&d, "nan.stl", &binary_stl(&t));
    let e = err_of(&p);
    assert!(e.contains("triangle 3") && e.contains("NaN"), "{e}");
    let p = write(
        &d,
        "nan_ascii.stl",
        ascii_stl(&tetra())
            .replacen("vertex 1 0 0", "vertex 1 inf 0", 1)
            .as_bytes(),
    );
    let e = err_of(&p);
    assert!(e.contains("line ") && e.contains("NaN"), "{e}");
    // A header that claims far more triangles than the file holds must not allocate.
    let mut b = binary_stl(&tetra());
    b[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    let p = write(&d, "count.stl", &b);
    assert!(err_of(&p).contains("not an STL file"));
    let p = write(
        &d,
        "garbage.stl",
        &(0..500u32).map(|i| (i * 7919 % 251) as u8).collect::<Vec<_>>(),
    );
    assert!(err_of(&p).contains("not an STL file"));
    let p = write(&d, "tiny.stl", b"\x01\x02");
    assert!(err_of(&p).contains("not an STL file"));
}

#[test]
fn facet_both_count_variants_trailing_ints_parts_and_title_units() {
    let p = data("two_parts.facet");
    // --units says inches; the title says mm and wins.
    let opts = NormalizeOptions {
        units: Units::In,
        ..Default::default()
    };
    let (m, r) = mesh::load_file(&p, &opts).unwrap();
    assert_eq!(r.units, Units::Mm);
    assert_eq!(r.units_source, "file title");
    assert_eq!(r.triangles_in, 4);
    assert_eq!(r.degenerate_dropped, 1, "the facet 2 2 3 repeats an index");
    assert_eq!(m.groups, ["box_top", "fin"]);
    assert_eq!(m.tri_group, [0, 0, 1]);
    assert!((r.extents - DVec3::new(1.0, 0.5, 0.4)).length() < 1e-9, "{}", r.extents);
}

#[test]
fn facet_units_fall_back_to_the_option_and_errors_name_lines() {
    let d = scratch("facet");
    let text = std::fs::read_to_string(data("two_parts.facet")).unwrap();
    let p = write(&d, "nounits.facet", text.replacen("(Units mm)", "", 1).as_bytes());
    let opts = NormalizeOptions {
        units: Units::In,
        ..Default::default()
    };
    let (_, r) = mesh::load_file(&p, &opts).unwrap();
    assert_eq!((r.units, r.units_source), (Units::In, "--units"));
    assert!((r.extents.x - 25.4).abs() < 1e-9);
    assert_eq!(mesh::facet::units_from_title("FACET FILE Units in"), Some(Units::In));
    assert_eq!(mesh::facet::units_from_title("made in BRL-CAD"), None);
    assert_eq!(mesh::facet::units_from_title("FACET FILE (inches)"), Some(Units::In));

    // Facet line 26 refers to vertex 4 of a 3-vertex part.
    let p = write(
        &d,
        "range.facet",
        text.replacen("2 2 3 0 2 4", "2 4 3 0 2 4", 1).as_bytes(),
    );
    let e = err_of(&p);
    assert!(
        e.contains("line 26") && e.contains("\"fin\"") && e.contains("index 4"),
        "{e}"
    );
    let p = write(
        &d,
        "nan.facet",
        text.replacen("1000.0 0.0 400.0", "1000.0 NaN 400.0", 1).as_bytes(),
    );
    assert!(err_of(&p).contains("line 21"));
    let p = write(
        &d,
        "trunc.facet",
        text.lines().take(12).collect::<Vec<_>>().join("\n").as_bytes(),
    );
    assert!(err_of(&p).contains("file ends"));
    let p = write(&d, "word.facet", text.replacen("\n4\n", "\nfour\n", 1).as_bytes());
    assert!(err_of(&p).contains("line 5"));
}

/// A 300 x 180 x 150 cm box, nose toward file -x, up file +y (so file +z is left),
/// with a marker triangle at the nose's top left corner.
#[test]
fn units_up_forward_conversion() {
    let d = scratch("axes");
    let mut s = String::new();
    for &x in &[-200.0, 100.0] {
        for &y in &[5.0, 155.0] {
            for &z in &[0.0, 180.0] {
                s.push_str(&format!("v {x} {y} {z}\n"));
            }
        }
    }
    // 1-based: index = 1 + 4*(x hi) + 2*(y hi) + (z hi).
    for f in ["1 2 4 3", "5 7 8 6", "1 5 6 2", "3 4 8 7", "1 3 7 5", "2 6 8 4"] {
        s.push_str(&format!("f {f}\n"));
    }
    s.push_str("v -200 155 180\nv -190 155 180\nv -200 145 180\nf 9 10 11\n");
    let p = write(&d, "box.obj", s.as_bytes());
    let opts = NormalizeOptions {
        units: Units::Cm,
        up: UpAxis::Y,
        forward: Forward::NegX,
    };
    let (m, r) = mesh::load_file(&p, &opts).unwrap();
    assert!((r.extents - DVec3::new(3.0, 1.8, 1.5)).length() < 1e-9, "{}", r.extents);
    assert!((r.scale - 0.01).abs() < 1e-15);
    let marker = m.triangle(m.triangles.len() - 1);
    assert!(
        (marker[0] - DVec3::new(1.5, 0.9, 1.5)).length() < 1e-9,
        "marker at {}",
        marker[0]
    );
    assert!(
        (marker[1] - DVec3::new(1.4, 0.9, 1.5)).length() < 1e-9,
        "marker at {}",
        marker[1]
    );
    // Right-handed: the rotation keeps the winding's sense (signed volume > 0 stays > 0).
    let vol: f64 = m.triangles[..12]
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.vertices[i as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    let (file_mesh, _) = mesh::load_raw(&p).unwrap();
    let file_vol: f64 = file_mesh.triangles[..12]
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| file_mesh.vertices[i as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    assert!(vol.signum() == file_vol.signum() && vol.abs() > 0.0);

    // Forward along the up axis is no frame at all.
    let bad = NormalizeOptions {
        up: UpAxis::Y,
        forward: Forward::Y,
        ..Default::default()
    };
    let e = mesh::load_file(&p, &bad).unwrap_err().to_string();
    assert!(e.contains("box.obj") && e.contains("--forward y"), "{e}");
}

#[test]
fn scene_fit_check_names_file_and_extents() {
    let d = scratch("scene");
    let p = write(&d, "bus.obj", b"v 0 0 0\nv 12 0 0\nv 0 2.5 3\nf 1 2 3\n");
    let (m, _) = load(&p).unwrap();
    let e = mesh::check_fits_scene(&m, 5.1).unwrap_err().to_string();
    assert!(
        e.contains("bus.obj") && e.contains("12.00 x 2.50 x 3.00") && e.contains("10.2 m scene"),
        "{e}"
    );
    // 7.5 x 7 m: each side fits, the diagonal (10.26 m) does not.
    let p = write(&d, "square.obj", b"v 0 0 0\nv 7.5 0 0\nv 0 7 1\nf 1 2 3\n");
    let (m, _) = load(&p).unwrap();
    assert!(mesh::check_fits_scene(&m, 5.1).is_err());
    assert!(mesh::check_fits_scene(&m, 5.2).is_ok());
}
