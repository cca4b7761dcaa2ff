//! `host-gen ig` end to end: files written, values, and one-line errors.

mod common;

use std::path::{Path, PathBuf};

use host_gen::io::npy::read_amplitude_image;

fn tmp(name: &str) -> PathBuf {
    common::tmp("ig-cli", name)
}

/// The `error:` lines of a run's stderr (info lines may precede them).
fn errors(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.starts_with("error")).collect()
}

/// `host-gen ig ARGS`: (success, stderr).
fn host_gen(args: &[&str]) -> (bool, String) {
    let (ok, _, err) = common::host_gen(&[&["ig"], args].concat());
    (ok, err)
}

/// A flat rectangle `len` x 1 m as OBJ.
fn plate_obj(path: &Path, len: f64) {
    let h = len / 2.0;
    let text = format!(
        "v {} -0.5 0\nv {h} -0.5 0\nv {h} 0.5 0\nv {} 0.5 0\nf 1 2 3\nf 1 3 4\n",
        -h, -h
    );
    std::fs::write(path, text).unwrap();
}

#[test]
fn writes_a_valid_amplitude_npy_and_png() {
    let out = tmp("a.npy");
    let png = tmp("a.png");
    let (ok, err) = host_gen(&[
        "--target",
        "avalon",
        "--az",
        "40",
        "--el",
        "17",
        "--out",
        out.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let img = read_amplitude_image(&out).unwrap();
    assert_eq!((img.rows, img.cols), (51, 51));
    assert!(img.max() > 0.0);
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    // sum, ground plane, facet centres, one-sided: the study's first IG.
    let out2 = tmp("b.npy");
    let args = [
        "--target",
        "avalon",
        "--az",
        "40",
        "--el",
        "17",
        "--out",
        out2.to_str().unwrap(),
    ];
    let mut a = args.to_vec();
    a.extend([
        "--value",
        "sum",
        "--plane",
        "ground",
        "--point",
        "center",
        "--one-sided",
    ]);
    let (ok, err) = host_gen(&a);
    assert!(ok, "{err}");
    let s = read_amplitude_image(&out2).unwrap();
    assert!(s.sum() > 0.0 && s != img);
}

#[test]
fn a_too_large_mesh_fails_in_one_line_unless_allowed() {
    let obj = tmp("long.obj");
    plate_obj(&obj, 12.0);
    let out = tmp("long.npy");
    let base = [
        "--mesh",
        obj.to_str().unwrap(),
        "--az",
        "0",
        "--el",
        "17",
        "--out",
        out.to_str().unwrap(),
    ];
    let (ok, err) = host_gen(&base);
    assert!(!ok);
    let e = errors(&err);
    assert_eq!(e.len(), 1, "{err}");
    assert!(e[0].contains("does not fit") && e[0].contains("long.obj"), "{err}");
    assert!(!out.exists(), "no output on failure");
    let mut a = base.to_vec();
    a.push("--allow-outside");
    let (ok, err) = host_gen(&a);
    assert!(ok, "{err}");
    assert!(err.contains("outside the scene"), "{err}");
    assert!(read_amplitude_image(&out).unwrap().max() > 0.0);
}

#[test]
fn bad_arguments_are_one_line_errors() {
    let out = tmp("c.npy");
    let o = out.to_str().unwrap();
    for (args, want) in [
        (
            vec!["--target", "avalon", "--az", "0", "--el", "0", "--out", o],
            "elevation",
        ),
        (
            vec!["--target", "avalon", "--az", "0", "--el", "17", "--out", "/tmp/x.txt"],
            ".npy",
        ),
        (
            vec!["--mesh", "/nonexistent/car.obj", "--az", "0", "--el", "17", "--out", o],
            "/nonexistent/car.obj",
        ),
        (
            vec![
                "--target",
                "avalon",
                "--az",
                "0",
                "--el",
                "17",
                "--out",
                "/nonexistent-dir/x.npy",
            ],
            "/nonexistent-dir",
        ),
    ] {
        let (ok, err) = host_gen(&args);
        assert!(!ok, "{args:?}");
        let e = errors(&err);
        assert_eq!(e.len(), 1, "{err}");
        assert!(e[0].contains(want), "{args:?}: {err}");
    }
}

/// `--dtype f64` writes the image as computed, bit for bit (`host-gen ig` against
/// `ig_image`, `host-gen sal` against `Simulator::image`), and the default `f32` file
/// holds the same values rounded to `f32`; the headers say which.
#[test]
fn dtype_f64_keeps_every_bit_and_f32_rounds() {
    use host_gen::geometry::Look;
    use host_gen::ig::{IgParams, ig_image};
    use host_gen::sim::{SalParams, Simulator};
    let mesh = host_gen::targets::builtin("sentra").unwrap();
    let sim = Simulator::new(&mesh);
    let look = Look::new(50.0, 17.0);
    let ig = ig_image(sim.scene(), &mesh, look, &IgParams::default()).unwrap();
    let sal = sim
        .image(
            look,
            &SalParams {
                sa: 2,
                seed: 3,
                ..SalParams::sal()
            },
        )
        .unwrap();
    for (cmd, want, extra) in [("ig", &ig, &[][..]), ("sal", &sal, &["--sa", "2", "--seed", "3"][..])] {
        for dtype in ["f64", "f32"] {
            let out = tmp(&format!("{cmd}-{dtype}.npy"));
            let out_s = out.to_str().unwrap();
            let args = [
                &[
                    cmd, "--target", "sentra", "--az", "50", "--el", "17", "--out", out_s, "--dtype", dtype,
                ][..],
                extra,
            ]
            .concat();
            let (ok, _, err) = common::host_gen(&args);
            assert!(ok, "{cmd} --dtype {dtype}: {err}");
            let bytes = std::fs::read(&out).unwrap();
            let descr = if dtype == "f64" { "'<f8'" } else { "'<f4'" };
            assert!(
                String::from_utf8_lossy(&bytes[..128]).contains(descr),
                "{cmd} {dtype}: header"
            );
            let got = host_gen::io::npy::read(&out).unwrap();
            assert_eq!((got.rows, got.cols), (want.rows, want.cols));
            let round = |x: f64| if dtype == "f64" { x } else { x as f32 as f64 };
            let differ = got
                .data
                .iter()
                .zip(&want.data)
                .filter(|(g, w)| g.to_bits() != round(**w).to_bits())
                .count();
            assert_eq!(
                differ, 0,
                "{cmd} --dtype {dtype}: {differ} pixels differ from the library's image"
            );
            assert!(
                want.data.iter().any(|&w| round(w) != w) || dtype == "f64",
                "{cmd}: f32 should round something"
            );
        }
    }
}
