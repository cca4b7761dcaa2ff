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

/// Sum of the triangles' areas.
fn area(m: &mesh::Mesh) -> f64 {
    m.triangles
        .iter()
        .map(|&[a, b, c]| {
            let (a, b, c) = (m.vertices[a as usize], m.vertices[b as usize], m.vertices[c as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
        .sum()
}

#[test]
fn obj_text_as_editors_and_exporters_write_it() {
    let d = scratch("obj_text");
    let body = "v 9 9 9\nv 0 0 0\nv 4 0 0\nv 0 1 0\nv 0 0 1.5\nf 1 2 3\nf 1 2 4\n";
    let (plain, _) = load(&write(&d, "plain.obj", body.as_bytes())).unwrap();
    // A byte-order mark (Notepad, many Windows exporters) used to hide the first
    // vertex, so every face read the wrong corners.
    let bom = [b"\xef\xbb\xbf".as_slice(), body.as_bytes()].concat();
    let (m, r) = load(&write(&d, "bom.obj", &bom)).unwrap();
    assert_eq!(m.vertices, plain.vertices, "{r}");
    assert!((r.extents - DVec3::splat(9.0)).abs().max_element() < 1e-12, "{r}");
    // Classic Mac line ends, a comment after a statement, and a Latin-1 comment.
    let cr = body.replace('\n', "\r");
    assert_eq!(
        load(&write(&d, "cr.obj", cr.as_bytes())).unwrap().0.vertices,
        plain.vertices
    );
    let commented = body.replace("f 1 2 3", "f 1 2 3 # lid");
    let (m, _) = load(&write(&d, "comment.obj", commented.as_bytes())).unwrap();
    assert_eq!(m.triangles, plain.triangles);
    let latin1 = [b"# caf\xe9\n".as_slice(), body.as_bytes()].concat();
    assert_eq!(
        load(&write(&d, "latin1.obj", &latin1)).unwrap().0.triangles,
        plain.triangles
    );
    // `#` inside a word is part of a name, not a comment.
    let hashed = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\ng part#1\nf 1 2 3\ng part#2 # the lid\nf 2 4 3\n";
    let (m, _) = load(&write(&d, "hash.obj", hashed.as_bytes())).unwrap();
    assert_eq!(m.groups, ["part#1", "part#2"]);
    // A part placed a few of its sizes from the origin reads exactly as written (f32):
    // only a mesh far out (1000 sizes) is re-centred.
    let off = "v 10 0 0\nv 11.3 0 0\nv 10.1 1.7 0.3\nv 10.7 0.9 1.1\nf 1 2 3\nf 1 2 4\nf 2 3 4\n";
    let (raw, _) = mesh::load_raw(&write(&d, "off.obj", off.as_bytes())).unwrap();
    let want: Vec<DVec3> = [
        [10.0f32, 0.0, 0.0],
        [11.3, 0.0, 0.0],
        [10.1, 1.7, 0.3],
        [10.7, 0.9, 1.1],
    ]
    .iter()
    .map(|p| DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
    .collect();
    assert_eq!(raw.vertices, want);
    // A facet file without its extension whose part is named "v tail" is a facet file.
    let facet = "FACET FILE V3.0 (Units m)\n1\nv tail\n0\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n1\nskin\n1 3\n1 2 3 1 0\n";
    assert_eq!(load(&write(&d, "ftail", facet.as_bytes())).unwrap().1.triangles_in, 1);
    // The same OBJ with classic Mac line ends and no extension is found by its content.
    assert_eq!(
        load(&write(&d, "crobj", cr.as_bytes())).unwrap().0.vertices,
        plain.vertices
    );
    // An OBJ without its extension whose comment says "faceted" is still an OBJ.
    let sniffed = format!("# Faceted model from CAD\n{body}");
    assert_eq!(
        load(&write(&d, "car.mesh", sniffed.as_bytes())).unwrap().0.triangles,
        plain.triangles
    );
    // What tobj would reject without a line gets one here.
    for (text, want) in [
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt a b\nf 1 2 3\n",
            "line 4: texture coordinate \"a\" is not a number",
        ),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0\nf 1 2 3\n",
            "line 4: `vn` needs 3 numbers, found 2",
        ),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n",
            "line 4: face vertex \"1/1/1/1\" has more than three indices",
        ),
        (
            "v 0 0 1e39\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            "line 1: vertex coordinate 1e39 is beyond f32's range",
        ),
    ] {
        let e = err_of(&write(&d, "bad.obj", text.as_bytes()));
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn obj_faces_that_are_not_convex_keep_their_area() {
    let d = scratch("obj_concave");
    // A side panel with a wheel-arch notch (3 m^2), and a five-pointed star: a fan from
    // the first corner fills in 0.38 m^2 of the notch and most of the star's gaps.
    let notch = "v 0 0 0\nv 4 0 0\nv 4 0 1\nv 3 0 1\nv 3 0 0.5\nv 1 0 0.5\nv 1 0 1\nv 0 0 1\nf 1 2 3 4 5 6 7 8\n";
    let (m, r) = load(&write(&d, "notch.obj", notch.as_bytes())).unwrap();
    assert_eq!(r.triangles_in, 6, "{r}");
    assert!((area(&m) - 3.0).abs() < 1e-12, "area {}", area(&m));
    let star: String = (0..10)
        .map(|k| {
            let (rad, a) = (
                if k % 2 == 0 { 1.5 } else { 0.3 },
                std::f64::consts::PI * k as f64 / 5.0,
            );
            format!("v {} {} 0\n", rad * a.cos(), rad * a.sin())
        })
        .chain(["f 1 2 3 4 5 6 7 8 9 10\n".to_string()])
        .collect();
    let (m, _) = load(&write(&d, "star.obj", star.as_bytes())).unwrap();
    // Ten triangles (centre, tip, inner corner), each half of 1.5 x 0.3 x sin(36 deg)
    // (to the f32 that tobj stores).
    let want = 10.0 * 0.5 * 1.5 * 0.3 * (std::f64::consts::PI / 5.0).sin();
    assert!((area(&m) - want).abs() < 1e-6, "area {} want {want}", area(&m));
    // The winding (and so the outward normal) is kept: every triangle faces +z.
    for &[a, b, c] in &m.triangles {
        let (a, b, c) = (m.vertices[a as usize], m.vertices[b as usize], m.vertices[c as usize]);
        assert!((b - a).cross(c - a).z > 0.0);
    }
    // Repeated corners, and the notch 10^6 m from the origin (a tolerance relative to
    // the coordinates' size passed it as convex), keep their area too.
    let dup = "v 9 3 0\nv 6 3 0\nv 5 9 0\nv 1 7 0\nv 0 0 0\nf 1 2 3 3 4 4 5\n";
    let (m, _) = load(&write(&d, "dup.obj", dup.as_bytes())).unwrap();
    assert!((area(&m) - 37.0).abs() < 1e-9, "area {}", area(&m));
    let far: String = notch
        .lines()
        .map(|l| match l.split_whitespace().collect::<Vec<_>>().as_slice() {
            ["v", x, y, z] => {
                let p: Vec<f64> = [x, y, z].iter().map(|w| w.parse().unwrap()).collect();
                format!("v {} {} {}\n", p[0] + 500000.0, p[1] + 5400000.0, p[2])
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let (m, _) = load(&write(&d, "far_notch.obj", far.as_bytes())).unwrap();
    assert!((area(&m) - 3.0).abs() < 1e-6, "area {}", area(&m));
    // Collinear corners on a slanted edge (exactly so in these decimals) must not
    // give overlapping triangles.
    let slanted = "v 0 0 0\nv 1.879385 0.68404 0\nv 1.810981 0.871979 0\nv 1.059227 0.598363 0\n\
                   v 0.922419 0.97424 0\nv 0.546542 0.837432 0\nv 0.580744 0.743462 0\nv 0.68335 0.461555 0\n\
                   v -0.068404 0.187939 0\nf 1 2 3 4 5 6 7 8 9\n";
    let (m, _) = load(&write(&d, "slanted.obj", slanted.as_bytes())).unwrap();
    let vector: f64 = m
        .triangles
        .iter()
        .map(|&[a, b, c]| {
            let (a, b, c) = (m.vertices[a as usize], m.vertices[b as usize], m.vertices[c as usize]);
            0.5 * (b - a).cross(c - a).z
        })
        .sum();
    assert!(
        (area(&m) - vector.abs()).abs() < 1e-6 && (vector.abs() - 0.56).abs() < 1e-3,
        "{} {vector}",
        area(&m)
    );
    // A nearly convex 512-gon whose six decimals make some corners turn back by a hair
    // is still tobj's fan (a fan from its first corner covers it).
    let circle: String = (0..512)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 512.0;
            format!("v {:.6} {:.6} 0\n", 0.005 * a.cos(), 0.005 * a.sin())
        })
        .chain([format!(
            "f {}\n",
            (1..=512).map(|k| k.to_string()).collect::<Vec<_>>().join(" ")
        )])
        .collect();
    let (m, r) = load(&write(&d, "circle.obj", circle.as_bytes())).unwrap();
    assert_eq!(r.triangles_in, 510, "{r}");
    assert!(m.triangles.iter().all(|t| t.contains(&0)), "not the fan");
    // A convex face is tobj's fan, as before: corners (1 2 3), (1 3 4), (1 4 5).
    let convex = "v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\nf 1 2 3 4 5\n";
    let (m, _) = load(&write(&d, "convex.obj", convex.as_bytes())).unwrap();
    assert_eq!(m.triangles, [[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
}

#[test]
fn obj_far_from_the_origin_keeps_its_shape() {
    // A geo-referenced export: the same sedan 10^6 m east and north. tobj's f32 would
    // round its coordinates to 6 cm and drop a seventh of its triangles as degenerate.
    let Some(dir) = std::env::var_os("SALATR_MESHES").map(PathBuf::from) else {
        eprintln!("SALATR_MESHES not set: using a small fixture only");
        return;
    };
    let d = scratch("obj_far");
    let text = std::fs::read_to_string(dir.join("kenney_sedan.obj")).unwrap();
    let moved: String = text
        .lines()
        .map(|l| match l.split_whitespace().collect::<Vec<_>>().as_slice() {
            ["v", x, y, z, ..] => {
                let p: Vec<f64> = [x, y, z].iter().map(|w| w.parse().unwrap()).collect();
                format!("v {} {} {}\n", p[0] + 1e6, p[1], p[2] + 1e6)
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let opts = NormalizeOptions {
        units: Units::M,
        up: UpAxis::Y,
        forward: Forward::Z,
    };
    let (a, ra) = mesh::load_file(&dir.join("kenney_sedan.obj"), &opts).unwrap();
    let (b, rb) = mesh::load_file(&write(&d, "far.obj", moved.as_bytes()), &opts).unwrap();
    assert_eq!(ra.degenerate_dropped, rb.degenerate_dropped, "{ra}\n{rb}");
    assert_eq!(a.triangles, b.triangles);
    let worst = a
        .vertices
        .iter()
        .zip(&b.vertices)
        .map(|(p, q)| (*p - *q).abs().max_element())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "vertices moved by up to {worst} m");
}

#[test]
fn stl_with_several_solids_a_bom_or_a_tab_reads_them_all() {
    let d = scratch("stl_solids");
    let facet = |z: f64| {
        format!("facet normal 0 0 1\nouter loop\nvertex 0 0 {z}\nvertex 2 0 {z}\nvertex 2 1 {z}\nendloop\nendfacet\n")
    };
    let two = format!(
        "solid a\n{}endsolid a\nsolid\n{}{}endsolid\n",
        facet(0.0),
        facet(1.0),
        facet(2.0)
    );
    let (m, r) = load(&write(&d, "two.stl", two.as_bytes())).unwrap();
    assert_eq!(r.triangles_in, 3, "{r}");
    assert_eq!(m.groups, ["a", "two-2"]);
    assert_eq!(m.tri_group, [0, 1, 1]);
    // One solid keeps the group named after the file, whatever the separator.
    let one = format!("\u{feff}solid\tpart\n{}endsolid part\n", facet(0.0));
    let (m, r) = load(&write(&d, "one.stl", one.as_bytes())).unwrap();
    assert_eq!(
        (r.triangles_in, m.groups.as_slice()),
        (1, ["one".to_string()].as_slice())
    );
    // What exporters write after the last `endsolid` (a comment line, a DOS end-of-file
    // byte) is skipped, as stl_io skips it; a `solid` inside a solid is an error.
    let (_, r) = load(&write(
        &d,
        "tail.stl",
        format!("{two}exported by FooCAD\n\x1a").as_bytes(),
    ))
    .unwrap();
    assert_eq!(r.triangles_in, 3, "{r}");
    let nested = format!("solid a\nsolid b\n{}endsolid b\nendsolid a\n", facet(0.0));
    let e = err_of(&write(&d, "nested.stl", nested.as_bytes()));
    assert!(e.contains("line 2: `solid` inside solid \"a\""), "{e}");
    let e = err_of(&write(
        &d,
        "sw.stl",
        format!("solidworks export\n{}", &two[8..]).as_bytes(),
    ));
    assert!(e.contains("line 1: expected `solid NAME`, found \"solidworks\""), "{e}");
    // NUL padding after the facets of an ASCII file is binary data in a text file.
    let padded = [format!("solid a\n{}endsolid a\n", facet(0.0)).as_bytes(), &[0u8; 16]].concat();
    let e = err_of(&write(&d, "padded.stl", &padded));
    assert!(e.contains("line 10: binary data"), "{e}");
    // A binary file that starts its header with "solid" (SolidWorks) and is cut short.
    let mut bin = binary_stl(&tetra());
    bin[..5].copy_from_slice(b"solid");
    bin.truncate(bin.len() - 20);
    let e = err_of(&write(&d, "cut.stl", &bin));
    assert!(e.contains("binary STL") && e.contains("truncated?"), "{e}");
}

#[test]
fn size_limit_after_scale_and_over_every_vertex() {
    let d = scratch("size_limit");
    // The file is in mm but says nothing; scale=0.001 brings it within the limit.
    let big = "v 0 0 0\nv 4500 0 0\nv 4500 1800 0\nv 0 1800 1400\nf 1 2 3\nf 1 3 4\n";
    let p = write(&d, "mm.obj", big.as_bytes());
    let e = err_of(&p);
    assert!(e.contains("larger than 1000 m"), "{e}");
    let spec = mesh::spec::parse(&format!("car={},scale=0.001", p.display())).unwrap();
    let (_, r) = spec.load(&NormalizeOptions::default()).unwrap();
    assert!(
        (r.extents - DVec3::new(4.5, 1.8, 1.4)).abs().max_element() < 1e-9,
        "{r}"
    );
    // And a scale can still take a mesh beyond it.
    let spec = mesh::spec::parse(&format!("car={},scale=1", p.display())).unwrap();
    assert!(spec.load(&NormalizeOptions::default()).is_err());
    // A file in metres read as millimetres: too small for any vehicle, and said so.
    let small = "v 0 0 0\nv 4.5 0 0\nv 4.5 1.8 0\nv 0 1.8 1.4\nf 1 2 3\nf 1 3 4\n";
    let p = write(&d, "m.obj", small.as_bytes());
    let spec = mesh::spec::parse(&format!("car={},units=mm", p.display())).unwrap();
    let (_, r) = spec.load(&NormalizeOptions::default()).unwrap();
    let w = r.size_warning().expect("a 4.5 mm car is worth a warning");
    assert!(
        w.contains("0.005 m across after units mm") && w.contains("wrong units?"),
        "{w}"
    );
    assert_eq!(load(&p).unwrap().1.size_warning(), None);
    // The warning names where the units came from: the SPEC's key, a manifest's key,
    // or the --units flag (the SPEC then says nothing of units).
    assert!(
        w.contains("after units mm (from the mesh SPEC's units=): wrong units?"),
        "{w}"
    );
    let toml = write(&d, "classes.toml", b"[car]\nfile = \"m.obj\"\nunits = \"mm\"\n");
    let specs = mesh::spec::read_manifest(&toml).unwrap();
    let (_, r) = specs[0].load(&NormalizeOptions::default()).unwrap();
    let w = r.size_warning().unwrap();
    assert!(
        w.contains("after units mm (from the class manifest's units): wrong units?"),
        "{w}"
    );
    let flag = NormalizeOptions {
        units: Units::Mm,
        ..NormalizeOptions::default()
    };
    let spec = mesh::spec::parse(&format!("car={}", p.display())).unwrap();
    let (_, r) = spec.load(&flag).unwrap();
    let w = r.size_warning().unwrap();
    assert!(w.contains("after units mm (from --units): wrong units?"), "{w}");
    // A manifest table that leaves units out takes the flag's, and says so.
    let toml = write(&d, "flag.toml", b"[car]\nfile = \"m.obj\"\n");
    let (_, r) = mesh::spec::read_manifest(&toml).unwrap()[0].load(&flag).unwrap();
    assert!(r.size_warning().unwrap().contains("(from --units)"), "{r}");
    // One corrupted coordinate turns its triangles into needles: that is an error,
    // not two triangles dropped as degenerate and a plausible mesh left behind.
    let wild = "v 0 0 0\nv 4 0 0\nv 4 2 0\nv 0 2 1e10\nv 0 2 1\nf 1 2 3\nf 1 3 4\nf 1 3 5\n";
    let e = err_of(&write(&d, "wild.obj", wild.as_bytes()));
    assert!(e.contains("larger than 1000 m") && e.contains("stray vertex"), "{e}");
}

#[test]
fn the_report_hashes_the_bytes_it_parsed() {
    let d = scratch("hash");
    let p = write(&d, "t.obj", b"v 0 0 0\nv 4 0 0\nv 0 2 0\nf 1 2 3\n");
    let bytes = std::fs::read(&p).unwrap();
    let spec = mesh::spec::parse(&format!("t={}", p.display())).unwrap();
    let (_, r) = spec.load(&NormalizeOptions::default()).unwrap();
    assert_eq!(
        r.sha256.as_deref(),
        Some(host_gen::provenance::sha256_hex(&bytes).as_str())
    );
    // The file changing after the load does not change what the provenance records.
    std::fs::write(&p, b"v 0 0 0\nv 5 0 0\nv 0 2 0\nf 1 2 3\n").unwrap();
    let rec = host_gen::provenance::ClassRecord::from_spec(&spec, &r).unwrap();
    let host_gen::provenance::MeshOrigin::File { sha256, .. } = rec.mesh else {
        panic!("not a file record");
    };
    assert_eq!(sha256, host_gen::provenance::sha256_hex(&bytes));
}
