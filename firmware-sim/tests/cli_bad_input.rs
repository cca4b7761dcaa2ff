//! `firmware-sim classify` on bad and edge-case input: every failure exits non-zero
//! with one line naming the file and the problem; an all-zero image is valid input
//! that gets a decision and a warning. Also `--runs 0`, `demo --sa 0`, negative
//! values, `--confuser` specs and `merge` inputs that are not shards.

use std::path::{Path, PathBuf};
use std::process::Command;

use host_gen::image::Image;
use host_gen::io::npy::{self, Dtype};

mod common;

fn probe_pack() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../probe/data/probe.atrpack")
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("fs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn classify(pack: &Path, image: &Path, extra: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(["classify", "--pack"])
        .arg(pack)
        .arg("--image")
        .arg(image)
        .args(["--pose", "127.5"])
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn one_error_line(stderr: &str, must: &[&str]) {
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "expected one line, got: {stderr}");
    assert!(lines[0].starts_with("error: "), "{stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("RUST_BACKTRACE"),
        "{stderr}"
    );
    for m in must {
        assert!(lines[0].contains(m), "{m:?} not in {stderr}");
    }
}

fn image_from_probe() -> Image {
    let raw = std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../probe/data/probe_image.u16le")).unwrap();
    Image {
        rows: 51,
        cols: 51,
        data: raw
            .chunks_exact(2)
            .map(|b| f64::from(u16::from_le_bytes([b[0], b[1]])) / 1000.0)
            .collect(),
    }
}

#[test]
fn good_image_gets_the_probe_decision_in_json() {
    let d = dir();
    let p = d.join("good.npy");
    npy::write(&p, &image_from_probe(), Dtype::F32).unwrap();
    let (ok, stdout, stderr) = classify(&probe_pack(), &p, &["--json", "--algo", "mpm"]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    // The probe's expected output: class 1, bin 1 (probe/data/expected.txt).
    assert_eq!(v["class_index"], 1);
    assert_eq!(v["bin"], 1);
    assert_eq!(v["scores"].as_array().unwrap().len(), 3);
}

#[test]
fn all_zero_image_is_a_decision_and_a_warning() {
    let d = dir();
    let p = d.join("zero.npy");
    npy::write(&p, &Image::zeros(51, 51), Dtype::F64).unwrap();
    let (ok, stdout, stderr) = classify(&probe_pack(), &p, &["--json"]);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("warning") && stderr.contains("all zero"), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["zero_image"], true);
}

#[test]
fn bad_images_are_one_line_errors() {
    let d = dir();
    let shape = d.join("shape.npy");
    npy::write(&shape, &Image::zeros(50, 51), Dtype::F32).unwrap();
    let (ok, _, e) = classify(&probe_pack(), &shape, &[]);
    assert!(!ok);
    one_error_line(&e, &["shape.npy", "50 x 51", "51 x 51"]);

    let mut img = image_from_probe();
    img.data[7] = f64::NAN;
    let nan = d.join("nan.npy");
    std::fs::write(&nan, npy::to_bytes(&img, Dtype::F32)).unwrap();
    let (ok, _, e) = classify(&probe_pack(), &nan, &[]);
    assert!(!ok);
    one_error_line(&e, &["nan.npy"]);

    let mut img = image_from_probe();
    img.data[9] = f64::INFINITY;
    let inf = d.join("inf.npy");
    std::fs::write(&inf, npy::to_bytes(&img, Dtype::F64)).unwrap();
    let (ok, _, e) = classify(&probe_pack(), &inf, &[]);
    assert!(!ok);
    one_error_line(&e, &["inf.npy"]);

    let mut img = image_from_probe();
    img.data[3] = -1.0;
    let neg = d.join("neg.npy");
    std::fs::write(&neg, npy::to_bytes(&img, Dtype::F32)).unwrap();
    let (ok, _, e) = classify(&probe_pack(), &neg, &[]);
    assert!(!ok);
    one_error_line(&e, &["neg.npy", "negative"]);

    // An int16 array is the wrong dtype.
    let mut bytes = npy::to_bytes(&Image::zeros(51, 51), Dtype::F32);
    let at = bytes.windows(3).position(|w| w == b"<f4").unwrap();
    bytes[at..at + 3].copy_from_slice(b"<i2");
    let dtype = d.join("dtype.npy");
    std::fs::write(&dtype, &bytes).unwrap();
    let (ok, _, e) = classify(&probe_pack(), &dtype, &[]);
    assert!(!ok);
    one_error_line(&e, &["dtype.npy", "<i2"]);
}

#[test]
fn bad_packs_are_one_line_errors() {
    let d = dir();
    let img = d.join("img.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    let good = std::fs::read(probe_pack()).unwrap();
    let trunc = d.join("trunc.atrpack");
    std::fs::write(&trunc, &good[..good.len() / 3]).unwrap();
    let (ok, _, e) = classify(&trunc, &img, &[]);
    assert!(!ok);
    one_error_line(&e, &["trunc.atrpack", "truncated"]);

    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x04;
    let fl = d.join("flip.atrpack");
    std::fs::write(&fl, &flipped).unwrap();
    let (ok, _, e) = classify(&fl, &img, &[]);
    assert!(!ok);
    one_error_line(&e, &["flip.atrpack", "corrupted"]);

    let mut ver = good.clone();
    ver[4] = 9;
    atr_model::pack_write::reseal(&mut ver);
    let v = d.join("version.atrpack");
    std::fs::write(&v, &ver).unwrap();
    let (ok, _, e) = classify(&v, &img, &[]);
    assert!(!ok);
    one_error_line(&e, &["version.atrpack", "version 9"]);

    let (ok, _, e) = classify(&d.join("missing.atrpack"), &img, &[]);
    assert!(!ok);
    one_error_line(&e, &["missing.atrpack"]);
}

#[test]
fn zero_runs_is_an_error_not_one_run() {
    let d = dir();
    let out = d.join("zero-runs");
    let o = out.to_str().unwrap();
    let pack = probe_pack();
    let p = pack.to_str().unwrap();
    for args in [
        vec!["study", "anova", "--runs", "0", "--out", o],
        vec!["eval", "--pack", p, "--test-source", "ig", "--runs", "0", "--out", o],
        vec!["demo", "--runs", "0", "--out", o],
    ] {
        let (ok, e) = common::fs(&args);
        assert!(!ok, "{args:?}");
        // clap's error line, then its hint.
        let first = e.lines().next().unwrap_or("");
        assert!(
            first.starts_with("error: ") && first.contains("--runs") && first.contains("at least 1"),
            "{args:?}: {e}"
        );
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}

#[test]
fn merge_names_inputs_that_are_not_shards() {
    let d = dir().join("merge-inputs");
    std::fs::create_dir_all(d.join("empty")).unwrap();
    std::fs::write(d.join("notes.txt"), "not a shard").unwrap();
    let out = d.join("merged");
    let o = out.to_str().unwrap();
    let path = |f: &str| d.join(f).to_str().unwrap().to_string();
    for (input, why) in [
        (path("missing"), "No such file"),
        (path("empty"), "no partial-*.csv in it"),
        (path("notes.txt"), "not a shard's folder or partial-*.csv"),
    ] {
        let (ok, e) = common::fs(&["merge", "--out", o, &input]);
        assert!(!ok, "{input}");
        one_error_line(&e, &[&input, why]);
    }
    assert!(!out.exists());
}

#[test]
fn negative_values_confusers_and_sa_reach_their_own_checks() {
    let d = dir();
    let img = d.join("neg-img.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    // A negative number is the option's value, checked by the option.
    let (ok, _, e) = classify(&probe_pack(), &img, &["--gain", "-1"]);
    assert!(!ok);
    one_error_line(&e, &["--gain -1", "positive"]);
    let out = d.join("not-written");
    let o = out.to_str().unwrap();
    // A pack of built-in classes (the probe's classes are no built-in targets).
    let pack = common::ig_pack(&d);
    let p = pack.to_str().unwrap();
    for (args, must) in [
        (
            vec![
                "eval",
                "--pack",
                p,
                "--test-source",
                "ig",
                "--pose-error",
                "-5",
                "--out",
                o,
            ],
            vec!["--pose-error", ">= 0"],
        ),
        // The spec is named by the option it came from.
        (
            vec![
                "eval",
                "--pack",
                p,
                "--test-source",
                "ig",
                "--confuser",
                "van.obj",
                "--out",
                o,
            ],
            vec!["--confuser van.obj", "NAME=FILE"],
        ),
        // A bad look is met by the first image: the run takes back the folder it made.
        (
            vec!["eval", "--pack", p, "--test-source", "ig", "--el", "-5", "--out", o],
            vec!["el -5", "(0, 90]"],
        ),
        // SAR images are not autofocused: refused before any work.
        (
            vec![
                "eval",
                "--pack",
                p,
                "--test-source",
                "sar",
                "--autofocus",
                "pga",
                "--out",
                o,
            ],
            vec!["--autofocus pga", "SAL tests only"],
        ),
        // 0 looks was run as 1 and reported as 0.
        (vec!["demo", "--sa", "0", "--out", o], vec!["--sa 0", "1..=100000"]),
    ] {
        let (ok, e) = common::fs(&args);
        assert!(!ok, "{args:?}");
        one_error_line(&e, &must);
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}
