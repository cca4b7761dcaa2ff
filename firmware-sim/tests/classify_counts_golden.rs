//! `firmware-sim classify` on `<u2` raw counts, and `--emit-golden`: a committed
//! golden image (case `nq8_15x15`) as `<u2` `.npy` must give the committed decision
//! and scores; the float path with gain 1 must give the same; the emitted case must
//! replay through the golden test's own code (`atr_model::golden`).

use std::path::{Path, PathBuf};
use std::process::Command;

use atr_model::golden::{self, ReplayError};
use host_gen::image::Image;
use host_gen::io::npy::{self, CountImage, Dtype};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("fs-counts-golden-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/golden")
}

fn classify(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .arg("classify")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Image 0 of the committed case and its committed lines for that image.
fn committed() -> (CountImage, Vec<String>) {
    let case = golden::Case::read(&golden_dir(), "nq8_15x15").unwrap();
    let lines = case
        .lines
        .iter()
        .map(|l| l.1.clone())
        .filter(|l| l.starts_with("image=0 "))
        .collect();
    let img = CountImage {
        rows: 15,
        cols: 15,
        data: case.images[0].clone(),
    };
    (img, lines)
}

#[test]
fn u2_counts_give_the_committed_decision_and_the_emitted_case_replays() {
    let (img, lines) = committed();
    let d = dir();
    let counts = d.join("case_a.npy");
    npy::write_counts(&counts, &img).unwrap();
    let pack = golden_dir().join("nq8_15x15.atrpack");
    let (p, c) = (pack.to_str().unwrap(), counts.to_str().unwrap());
    let want = lines
        .iter()
        .find(|l| l.starts_with("image=0 pose_mdeg=37250 mpm s=3 "))
        .unwrap();
    let emit = d.join("emitted");
    let args = [
        "--pack", p, "--image", c, "--pose", "37.25", "--algo", "mpm", "--shift", "3", "--json",
    ];
    let (ok, stdout, stderr) = classify(&[&args[..], &["--emit-golden", emit.to_str().unwrap()]].concat());
    assert!(ok, "{stderr}");
    // The JSON decision is the committed line's.
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let scores: Vec<String> = v["scores"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| format!("{}@{},{}", s["score"], s["shift"][0], s["shift"][1]))
        .collect();
    let right = format!("class={} bin={}", v["class_index"], v["bin"]);
    assert!(want.contains(&right), "{want} vs {right}");
    assert!(
        want.ends_with(&format!("scores= {}", scores.join(" "))),
        "{want} vs {scores:?}"
    );
    // The emitted expected line is the committed one, and the case replays.
    let text = std::fs::read_to_string(emit.join("case_a.expected.txt")).unwrap();
    assert_eq!(
        text.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>(),
        [want.as_str()]
    );
    assert_eq!(
        std::fs::read(emit.join("case_a.atrpack")).unwrap(),
        std::fs::read(&pack).unwrap()
    );
    assert_eq!(golden::replay_case(&emit, "case_a").unwrap(), 1);
    // A changed score does not replay (the replay can fail).
    let bad = d.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    for ext in ["atrpack", "images.u16le"] {
        std::fs::copy(emit.join(format!("case_a.{ext}")), bad.join(format!("case_a.{ext}"))).unwrap();
    }
    std::fs::write(bad.join("case_a.expected.txt"), text.replacen("@0,0", "@1,0", 1)).unwrap();
    assert!(matches!(
        golden::replay_case(&bad, "case_a"),
        Err(ReplayError::Differs(..))
    ));
}

#[test]
fn the_float_path_at_gain_1_equals_the_counts_and_gain_is_refused_for_counts() {
    let (img, _) = committed();
    let d = dir();
    let counts = d.join("c.npy");
    npy::write_counts(&counts, &img).unwrap();
    let float = d.join("f.npy");
    let amp = Image {
        rows: 15,
        cols: 15,
        data: img.data.iter().map(|&n| f64::from(n)).collect(),
    };
    npy::write(&float, &amp, Dtype::F32).unwrap();
    let pack = golden_dir().join("nq8_15x15.atrpack");
    let run = |image: &Path, extra: &[&str]| {
        let args = [
            "--pack",
            pack.to_str().unwrap(),
            "--image",
            image.to_str().unwrap(),
            "--pose",
            "-45",
            "--json",
        ];
        classify(&[&args[..], extra].concat())
    };
    let (ok, from_counts, e) = run(&counts, &[]);
    assert!(ok, "{e}");
    let (ok, from_float, e) = run(&float, &["--gain", "1"]);
    assert!(ok, "{e}");
    assert_eq!(from_counts, from_float);
    let (ok, _, e) = run(&counts, &["--gain", "2"]);
    assert!(!ok);
    assert!(
        e.contains("c.npy: <u2 raw counts are used as is; --gain applies to float amplitude images only"),
        "{e}"
    );
    // A dtype neither float nor u2 is refused naming the file and what is accepted.
    let mut bytes = npy::counts_to_bytes(&img);
    let at = bytes.windows(3).position(|w| w == b"<u2").unwrap();
    bytes[at + 1] = b'i';
    let i2 = d.join("i2.npy");
    std::fs::write(&i2, bytes).unwrap();
    let (ok, _, e) = run(&i2, &[]);
    assert!(!ok && e.contains("i2.npy: unsupported dtype '<i2'"), "{e}");
}
