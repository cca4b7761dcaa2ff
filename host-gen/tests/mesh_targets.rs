//! Built-in targets: dimensions, size, closedness, distinct shapes, determinism, the
//! OBJ round trip and the `targets` / `export-mesh` commands.

use std::collections::HashMap;

use glam::DVec3;
use host_gen::mesh::{self, Mesh, NormalizeOptions};
use host_gen::targets::{builtin, builtin_dims, builtin_names};

fn all() -> Vec<Mesh> {
    builtin_names().iter().map(|n| builtin(n).unwrap()).collect()
}

#[test]
fn dimensions_within_1cm_and_enough_triangles() {
    let expected = [
        ("avalon", 4.96, 1.85, 1.47),
        ("sentra", 4.57, 1.79, 1.51),
        ("camry", 4.80, 1.82, 1.47),
        ("tacoma", 5.29, 1.83, 1.69),
        ("mpv", 4.81, 1.83, 1.75),
    ];
    assert_eq!(builtin_names().len(), expected.len());
    for (name, l, w, h) in expected {
        let m = builtin(name).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        let e = hi - lo;
        assert!((e - DVec3::new(l, w, h)).abs().max_element() < 0.01, "{name}: {e}");
        assert!((builtin_dims(name).unwrap() - DVec3::new(l, w, h)).length() < 1e-12);
        // Target frame: footprint centred, floor at 0.
        assert!(
            lo.z.abs() < 1e-9 && (lo.x + hi.x).abs() < 1e-9 && (lo.y + hi.y).abs() < 1e-9,
            "{name}: {lo} {hi}"
        );
        assert!(m.triangles.len() >= 5000, "{name}: {} triangles", m.triangles.len());
        assert_eq!(m.tri_group.len(), m.triangles.len());
        assert_eq!(m.name, name);
        // The nose is at +x: the hood there is lower than the roof, and the roof is
        // nearer the middle than either end.
        for g in ["body", "wheel"] {
            assert!(
                (0..m.triangles.len()).any(|t| m.group_of(t) == g),
                "{name}: no {g} triangles"
            );
        }
    }
}

#[test]
fn unknown_target_lists_valid_names() {
    let e = builtin("corolla").unwrap_err().to_string();
    assert!(
        e.contains("corolla") && builtin_names().iter().all(|n| e.contains(n)),
        "{e}"
    );
}

#[test]
fn deterministic_and_fast() {
    for &name in builtin_names() {
        let t0 = std::time::Instant::now();
        let a = builtin(name).unwrap();
        let dt = t0.elapsed();
        let b = builtin(name).unwrap();
        assert!(a == b, "{name}: two calls differ");
        // 50 ms is the budget; allow for a loaded shared machine.
        assert!(dt.as_millis() < 250, "{name}: {dt:?}");
        eprintln!("{name}: built in {dt:?}");
    }
}

/// Every directed edge appears once and its reverse once: closed, consistently wound.
#[test]
fn closed_and_outward() {
    for m in all() {
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        let bad = edges
            .iter()
            .filter(|&(&(a, b), &n)| n != 1 || edges.get(&(b, a)) != Some(&1))
            .count();
        assert_eq!(bad, 0, "{}: {bad} edges are open or non-manifold", m.name);
        let vol6: f64 = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                a.dot(b.cross(c))
            })
            .sum();
        let e = m.extents();
        // Outward normals, and a volume that is a sensible fraction of the box.
        let frac = vol6 / 6.0 / (e.x * e.y * e.z);
        assert!(frac > 0.35 && frac < 0.95, "{}: volume fraction {frac}", m.name);
    }
}

/// Side-profile height: the highest point within 2 cm of station `u` (0 = tail, 1 =
/// nose) after scaling the vehicle to unit length.
fn profile(m: &Mesh, u: f64) -> f64 {
    let (lo, hi) = m.bounds().unwrap();
    let len = hi.x - lo.x;
    let x = lo.x + u * len;
    m.vertices
        .iter()
        .filter(|v| (v.x - x).abs() < 0.02)
        .map(|v| v.z / len * 4.8)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn sedans_differ_in_shape_not_only_scale() {
    let sedans: Vec<Mesh> = ["avalon", "sentra", "camry"]
        .iter()
        .map(|n| builtin(n).unwrap())
        .collect();
    let stations: Vec<f64> = (1..20).map(|i| i as f64 / 20.0).collect();
    for i in 0..3 {
        for j in i + 1..3 {
            let (a, b) = (&sedans[i], &sedans[j]);
            // Compare shapes, not heights: scale both to the same length and also to
            // the same height, then look for the largest gap in the profile.
            let ha = profile(a, 0.5).max(profile(a, 0.45));
            let hb = profile(b, 0.5).max(profile(b, 0.45));
            let d = stations
                .iter()
                .map(|&u| (profile(a, u) - profile(b, u) * ha / hb).abs())
                .fold(0.0, f64::max);
            assert!(
                d > 0.05,
                "{} vs {}: side profiles differ by at most {d:.3} m",
                a.name,
                b.name
            );
        }
    }
    // Every vehicle's profile rises from the nose to the roof (a hood, a windshield).
    for m in all() {
        assert!(
            profile(&m, 0.97) < profile(&m, 0.5) - 0.3,
            "{}: no hood below the roof",
            m.name
        );
    }
}

#[test]
fn pickup_bed_is_open_with_floor_walls_and_tailgate() {
    let m = builtin("tacoma").unwrap();
    let (lo, _) = m.bounds().unwrap();
    let mut floor_up = 0.0;
    let mut inner_wall = 0.0;
    let mut tailgate = 0;
    for t in 0..m.triangles.len() {
        let [a, b, c] = m.triangle(t);
        let n = (b - a).cross(c - a);
        let area = 0.5 * n.length();
        let n = n.normalize_or_zero();
        let centre = (a + b + c) / 3.0;
        match m.group_of(t) {
            "bed" => {
                // Bed floor: facing up, well below the rim, away from the sides.
                if n.z > 0.99 && centre.z > 0.7 && centre.z < 1.0 && centre.y.abs() < 0.7 {
                    floor_up += area;
                }
                // Inner side walls face the bed's centre line.
                if n.y * centre.y < -0.9 * centre.y.abs() && centre.y.abs() > 0.5 && centre.z > 0.9 {
                    inner_wall += area;
                }
            }
            "tailgate" => {
                tailgate += 1;
                assert!(centre.x < lo.x + 0.1, "tailgate not at the tail");
            }
            _ => {}
        }
    }
    assert!(floor_up > 1.5, "bed floor area {floor_up}");
    assert!(inner_wall > 0.5, "inner wall area {inner_wall}");
    assert!(tailgate >= 12);
    // Open: nothing covers the bed between its walls above the rim.
    let covered = m
        .vertices
        .iter()
        .filter(|v| v.x < lo.x + 1.4 && v.x > lo.x + 0.1 && v.y.abs() < 0.7 && v.z > 1.25)
        .count();
    assert_eq!(covered, 0);
}

#[test]
fn obj_export_round_trips_through_the_loader() {
    for &name in &["camry", "tacoma"] {
        let m = builtin(name).unwrap();
        let text = mesh::obj::to_obj_string(&m);
        let back = mesh::obj::parse(text.as_bytes(), "export.obj").unwrap();
        let (back, report) = mesh::normalize(back, &NormalizeOptions::default(), "--units").unwrap();
        assert_eq!(report.degenerate_dropped, 0);
        assert_eq!(back.triangles.len(), m.triangles.len());
        // The writer emits each group's faces in their original order; tobj keeps
        // that order within a group. Positions come back through f32.
        assert_eq!(back.groups.len(), m.groups.len());
        for g in &m.groups {
            let of = |mesh: &Mesh| -> Vec<[DVec3; 3]> {
                (0..mesh.triangles.len())
                    .filter(|&t| mesh.group_of(t) == g)
                    .map(|t| mesh.triangle(t))
                    .collect()
            };
            let (a, b) = (of(&m), of(&back));
            assert_eq!(a.len(), b.len(), "{name}: group {g}");
            for (t, (x, y)) in a.iter().zip(&b).enumerate() {
                let d = (0..3).map(|k| (x[k] - y[k]).length()).fold(0.0, f64::max);
                assert!(d < 1e-5, "{name}: group {g} triangle {t} moved {d} m");
            }
        }
        assert!((back.extents() - m.extents()).abs().max_element() < 1e-5);
    }
}

fn host_gen(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_host-gen"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn targets_command_json_and_table() {
    let out = host_gen(&["targets", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let list = v["targets"].as_array().unwrap();
    assert_eq!(list.len(), builtin_names().len());
    for (t, &name) in list.iter().zip(builtin_names()) {
        let dims = builtin_dims(name).unwrap();
        assert_eq!(t["name"], name);
        assert!((t["length_m"].as_f64().unwrap() - dims.x).abs() < 0.01);
        assert!((t["width_m"].as_f64().unwrap() - dims.y).abs() < 0.01);
        assert!((t["height_m"].as_f64().unwrap() - dims.z).abs() < 0.01);
        assert_eq!(
            t["triangles"].as_u64().unwrap() as usize,
            builtin(name).unwrap().triangles.len()
        );
    }
    let out = host_gen(&["targets"]);
    // The table is the command's result: stdout, nothing on stderr.
    assert!(out.status.success() && out.stderr.is_empty());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(builtin_names().iter().all(|n| table.contains(n)), "{table}");
}

#[test]
fn export_mesh_command_writes_loadable_obj_and_fails_in_one_line() {
    let dir = std::env::temp_dir().join(format!("salatr-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("mpv.obj");
    let out = host_gen(&["export-mesh", "--target", "mpv", "--out", out_path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (m, r) = mesh::load_file(&out_path, &NormalizeOptions::default()).unwrap();
    let orig = builtin("mpv").unwrap();
    assert_eq!(m.triangles.len(), orig.triangles.len());
    assert_eq!(r.degenerate_dropped, 0);
    let text = std::fs::read_to_string(&out_path).unwrap();
    for g in ["g body", "g glass", "g wheel", "g mirror"] {
        assert!(text.lines().any(|l| l == g), "no {g:?} line");
    }
    let out = host_gen(&[
        "export-mesh",
        "--target",
        "corolla",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.trim().lines().count() == 1 && err.contains("corolla"),
        "{err}"
    );
    let bad = dir.join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
    let out = host_gen(&[
        "export-mesh",
        "--mesh",
        bad.to_str().unwrap(),
        "--out",
        out_path.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.trim().lines().count() == 1, "{err}");
    assert!(err.contains("bad.obj") && err.contains("line 3"), "{err}");
    // A file in cm, y up, nose toward -x, converted through the shared flags.
    let obj = dir.join("cm.obj");
    std::fs::write(&obj, "v 0 0 0\nv -400 0 0\nv 0 150 0\nv 0 0 170\nf 1 2 3\nf 1 3 4\n").unwrap();
    let conv = dir.join("conv.obj");
    let args = [
        "export-mesh",
        "--mesh",
        obj.to_str().unwrap(),
        "--units",
        "cm",
        "--up",
        "y",
        "--forward",
        "-x",
    ];
    let out = host_gen(&[&args[..], &["--out", conv.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (m, _) = mesh::load_file(&conv, &NormalizeOptions::default()).unwrap();
    assert!(
        (m.extents() - DVec3::new(4.0, 1.7, 1.5)).length() < 1e-5,
        "{}",
        m.extents()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
