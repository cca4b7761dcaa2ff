//! `host-gen show` and `host-gen inspect --templates` end to end: the PNGs written,
//! their sizes, and one-line errors naming the bad file.

use std::path::PathBuf;
use std::process::Command;

use host_gen::image::Image;
use host_gen::io::montage::{MontageOptions, Panel, layout};
use host_gen::io::npy::{self, CountImage, Dtype};
use host_gen::io::png::PngScale;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("salatr-show-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn host_gen(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_host-gen"))
        .args(args)
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let reader = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()))
        .read_info()
        .unwrap();
    let info = reader.info();
    (info.width, info.height)
}

fn ramp(rows: usize, cols: usize) -> Image {
    Image {
        rows,
        cols,
        data: (0..rows * cols).map(|k| k as f64 * 0.01).collect(),
    }
}

#[test]
fn show_draws_a_montage_of_the_stated_size_from_float_and_count_images() {
    let (a, b) = (tmp("a.npy"), tmp("b.npy"));
    npy::write(&a, &ramp(20, 30), Dtype::F32).unwrap();
    let counts = CountImage {
        rows: 20,
        cols: 30,
        data: (0..600).map(|k| (k * 100) as u16).collect(),
    };
    npy::write_counts(&b, &counts).unwrap();
    let out = tmp("m.png");
    let (ok, err) = host_gen(&[
        "show",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--db",
        "30",
        "--scale",
        "6",
    ]);
    assert!(ok, "{err}");
    let panels: Vec<Panel> = ["a.npy", "b.npy"]
        .iter()
        .map(|l| Panel {
            label: l.to_string(),
            image: ramp(20, 30),
        })
        .collect();
    let lay = layout(
        &panels,
        &MontageOptions {
            scale: PngScale::Db { floor_db: 30.0 }.into(),
            upscale: 6,
            columns: None,
        },
    )
    .unwrap();
    assert_eq!(lay.grid, (2, 1));
    assert_eq!(png_size(&out), (lay.width as u32, lay.height as u32));
    // Two 180-pixel-wide images side by side, plus margins and the colour bar.
    assert!(lay.width > 2 * 180 && lay.height > 120, "{lay:?}");
}

#[test]
fn show_names_the_bad_file_and_refuses_bad_options() {
    let good = tmp("good.npy");
    npy::write(&good, &ramp(4, 4), Dtype::F64).unwrap();
    let bad = tmp("bad.npy");
    std::fs::write(&bad, b"not an npy file").unwrap();
    let out = tmp("x.png");
    let (o, b, g) = (out.to_str().unwrap(), bad.to_str().unwrap(), good.to_str().unwrap());
    let (ok, err) = host_gen(&["show", g, b, "--out", o]);
    assert!(!ok);
    assert_eq!(
        err.trim(),
        format!("error: {b}: not a NumPy .npy file (bad magic; expected \\x93NUMPY)")
    );
    let mut neg = ramp(4, 4);
    neg.data[5] = -1.0;
    let negp = tmp("neg.npy");
    npy::write(&negp, &neg, Dtype::F64).unwrap();
    let (ok, err) = host_gen(&["show", negp.to_str().unwrap(), "--out", o]);
    assert!(!ok && err.contains("neg.npy: 1 negative pixel(s)"), "{err}");
    let (ok, err) = host_gen(&["show", g, "--out", o, "--db", "0"]);
    assert!(
        !ok && err.contains("--db 0: expected a positive dynamic range in dB"),
        "{err}"
    );
    let (ok, err) = host_gen(&["show", g, "--out", o, "--scale", "0"]);
    assert!(!ok && err.contains("--scale 0"), "{err}");
    let (ok, err) = host_gen(&["show", g, "--out", tmp("x.jpg").to_str().unwrap()]);
    assert!(!ok && err.contains("--out must end in .png"), "{err}");
    assert!(!out.exists());
}

#[test]
fn inspect_templates_writes_every_class_and_bin() {
    let pack = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/nq8_15x15.atrpack");
    let dir = tmp("templates");
    let (ok, err) = host_gen(&["inspect", pack.to_str().unwrap(), "--templates", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    // 2 classes x 6 bins x (qmse, mpm), plus one montage per class.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 2 * 6 * 2 + 2, "{names:?}");
    for c in ["class0", "class1"] {
        for b in 0..6 {
            for t in ["qmse", "mpm"] {
                assert!(names.contains(&format!("{c}_bin{b:02}_{t}.png")), "{c} {b} {t}");
            }
        }
    }
    // The class montage holds 6 bins per row, QMSE above MPM.
    let one = png_size(&dir.join("class0_bin03_qmse.png"));
    let all = png_size(&dir.join("class0_templates.png"));
    assert!(
        all.0 > 5 * one.0 / 2 && all.1 > one.1 && all.1 < 3 * one.1,
        "{one:?} {all:?}"
    );
}

#[test]
fn inspect_templates_of_a_class_with_a_long_name() {
    // host-gen accepts any length of class name; a file name holds 255 bytes, and the
    // label of a 20,000-character name took 18 s to lay out.
    let dir = tmp("long-name");
    std::fs::create_dir_all(&dir).unwrap();
    let mesh = dir.join("box.obj");
    std::fs::write(
        &mesh,
        "v -2 -1 0\nv 2 -1 0\nv 2 1 0\nv -2 1 0\nv -2 -1 1.5\nv 2 -1 1.5\nv 2 1 1.5\nv -2 1 1.5\n\
         f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n",
    )
    .unwrap();
    let long = "k".repeat(300);
    let pack = dir.join("long.atrpack");
    let spec = format!("{long}={}", mesh.display());
    let other = format!("short={}", mesh.display());
    let (ok, err) = host_gen(&[
        "pack",
        "--mesh",
        &spec,
        "--mesh",
        &other,
        "--source",
        "ig",
        "--nq",
        "4",
        "--bin",
        "90",
        "--az-step",
        "45",
        "--accept",
        "none",
        "--out",
        pack.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let out = dir.join("t");
    let (ok, err) = host_gen(&["inspect", pack.to_str().unwrap(), "--templates", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let stem = "k".repeat(64);
    assert!(out.join(format!("{stem}_bin03_qmse.png")).exists(), "{err}");
    assert!(out.join(format!("{stem}_templates.png")).exists());
    assert!(out.join("short_templates.png").exists());
}
