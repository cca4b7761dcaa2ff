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

/// A pack file gigabytes longer than the pack it starts with is refused in one line
/// (what it declares, what the file holds) before the rest is read: under a 1 GiB
/// address-space limit, so reading the 5 GiB file whole would fail to allocate. The
/// file is sparse (`set_len`): it costs no disk.
#[cfg(target_os = "linux")]
#[test]
fn a_huge_pack_file_is_refused_without_reading_it() {
    let d = dir();
    let good = std::fs::read(probe_pack()).unwrap();
    let big = d.join("huge.atrpack");
    let f = std::fs::File::create(&big).unwrap();
    std::io::Write::write_all(&mut &f, &good).unwrap();
    let size: u64 = 5 << 30;
    f.set_len(size).unwrap();
    drop(f);
    let out = Command::new("sh")
        .args(["-c", "ulimit -v 1048576 && exec \"$0\" \"$@\""])
        .arg(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(["classify", "--pack"])
        .arg(&big)
        .args(["--image", "unread.npy", "--pose", "127.5"])
        .output()
        .unwrap();
    std::fs::remove_file(&big).unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    one_error_line(
        &e,
        &[
            "huge.atrpack",
            &format!("pack declares {} bytes but {size} were given", good.len()),
        ],
    );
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

/// A finished eval run (2 classes x 4 looks, 4 cells, 1 run: 32 records) and its two
/// shards, made once per test process: `(run, shard 0, shard 1)`.
fn finished_run() -> &'static (PathBuf, PathBuf, PathBuf) {
    static RUN: std::sync::OnceLock<(PathBuf, PathBuf, PathBuf)> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let d = dir().join("finished");
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let pack = common::ig_pack(&d);
        let p = pack.to_str().unwrap();
        let eval = |out: &Path, shard: Option<&str>| {
            let o = out.to_str().unwrap();
            let mut args = vec![
                "eval",
                "--pack",
                p,
                "--test-source",
                "ig",
                "--runs",
                "1",
                "--az-step",
                "90",
                "--pose-error",
                "0,4",
                "--out",
                o,
            ];
            if let Some(s) = shard {
                args.extend(["--shard", s]);
            }
            let (ok, e) = common::fs(&args);
            assert!(ok, "{e}");
        };
        let (run, s0, s1) = (d.join("run"), d.join("s0"), d.join("s1"));
        eval(&run, None);
        eval(&s0, Some("0/2"));
        eval(&s1, Some("1/2"));
        (run, s0, s1)
    })
}

/// Copies the files of folder `from` into a fresh folder `to`.
fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Every file of `d` with its bytes, by name.
fn snapshot(d: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// `text` with line `n` (1-based) replaced by `f(line)`; `None` drops it.
fn edit_line(text: &str, n: usize, f: impl Fn(&str) -> Option<String>) -> String {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| if i + 1 == n { f(l) } else { Some(l.to_string()) })
        .map(|l| l + "\n")
        .collect()
}

/// Field `i` of a CSV line (no quoting in these runs) set to `v`.
fn set_field(line: &str, i: usize, v: &str) -> String {
    let mut f: Vec<&str> = line.split(',').collect();
    f[i] = v;
    f.join(",")
}

/// Column of the eval header `unit,cell,run,true_class,true_name,az_deg,est_pose_deg,
/// declared_class,declared_name,bin,zero_image,saturated,scores,shifts,accepted`.
fn col(name: &str) -> usize {
    let h = "unit,cell,run,true_class,true_name,az_deg,est_pose_deg,declared_class,declared_name,bin,zero_image,saturated,scores,shifts,accepted";
    h.split(',').position(|c| c == name).unwrap()
}

/// The edits of a results.csv (or a partial) that make it disagree with its job.json,
/// each with what the error must say.
fn bad_results(csv: &str) -> Vec<(&'static str, String, Vec<String>)> {
    let n = csv.lines().count();
    let last = csv.lines().last().unwrap().to_string();
    let field = |name: &str, v: &str| edit_line(csv, 2, |l| Some(set_field(l, col(name), v)));
    let s = |v: &[&str]| v.iter().map(|m| m.to_string()).collect::<Vec<String>>();
    vec![
        (
            "last line deleted",
            edit_line(csv, n, |_| None),
            s(&["no record of cell 3 run 0", "4 records, this one 3"]),
        ),
        (
            "a line twice",
            format!("{csv}{last}\n"),
            vec![
                format!("line {}", n + 1),
                "second record of cell 3 run 0".into(),
                format!("line {n})"),
            ],
        ),
        (
            "true_class 7",
            field("true_class", "7"),
            s(&["line 2", "true_class 7 outside the job's 2 classes and 0 confusers"]),
        ),
        (
            "unit 999",
            field("unit", "999"),
            s(&["line 2", "unit \"999\": not a unit of the job (0..8"]),
        ),
        (
            "one score",
            field("scores", "5"),
            s(&["line 2", "1 scores and 2 shifts, expected one per class (2)"]),
        ),
        (
            "accepted 2",
            field("accepted", "2"),
            s(&["line 2", "accepted 2: expected 0 or 1"]),
        ),
        (
            "bin 99",
            field("bin", "99"),
            s(&["line 2", "bin 99 outside the 4 pose bins"]),
        ),
        ("az NaN", field("az_deg", "NaN"), s(&["line 2", "az_deg NaN"])),
        (
            "true name",
            field("true_name", "tacoma"),
            s(&["line 2", "true_name \"tacoma\" is not the name of class 0"]),
        ),
        (
            "declared name",
            field("declared_name", "tacoma"),
            s(&["line 2", "declared_name \"tacoma\""]),
        ),
        (
            "declared 99",
            field("declared_class", "99"),
            s(&["line 2", "declared_class 99 outside the job's 2 classes"]),
        ),
        (
            "declared x",
            field("declared_class", "x"),
            s(&["line 2", "declared_class: bad value \"x\""]),
        ),
        (
            "cell 99",
            field("cell", "99"),
            s(&["line 2", "cell 99 outside the job's 4 cells"]),
        ),
        (
            "cut mid-line",
            csv[..csv.len() - 20].to_string(),
            vec![format!("line {n}"), "fields, the header has 15".into()],
        ),
    ]
}

#[test]
fn report_refuses_results_that_disagree_with_job_json_and_writes_nothing() {
    let (run, _, _) = finished_run();
    let csv = std::fs::read_to_string(run.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 4);
    let d = dir().join("report-bad");
    let header_only = csv.lines().next().unwrap().to_string() + "\n";
    let mut edits = bad_results(&csv);
    edits.push(("header only", header_only, vec!["unit 0 has no records".into()]));
    for (what, text, must) in edits {
        copy_dir(run, &d);
        std::fs::write(d.join("results.csv"), &text).unwrap();
        let before = snapshot(&d);
        let (ok, e) = common::fs(&["report", d.to_str().unwrap()]);
        assert!(!ok, "{what}: accepted");
        let mut must: Vec<&str> = must.iter().map(String::as_str).collect();
        must.push("results.csv");
        one_error_line(&e, &must);
        assert_eq!(snapshot(&d), before, "{what}: files changed");
    }
    // job.json edits: runs the results do not hold, no classes, too few classes.
    let job = std::fs::read_to_string(run.join("job.json")).unwrap();
    let spec_edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&job).unwrap();
        f(&mut v["spec"]);
        serde_json::to_string_pretty(&v).unwrap()
    };
    for (what, text, must) in [
        (
            "runs 3",
            spec_edit(&|s| s["runs"] = 3.into()),
            vec![
                "results.csv",
                "unit 0: no record of cell 0 run 1",
                "4 cells x 3 runs = 12 records",
            ],
        ),
        (
            "classes []",
            spec_edit(&|s| s["classes"] = serde_json::json!([])),
            vec!["job.json", "classes is empty"],
        ),
        (
            "one class",
            spec_edit(&|s| s["classes"] = serde_json::json!(["avalon"])),
            vec!["results.csv", "line 2", "expected one per class (1)"],
        ),
        (
            "two names alike",
            spec_edit(&|s| s["classes"] = serde_json::json!(["avalon", "avalon"])),
            vec!["job.json", "class 1 \"avalon\""],
        ),
    ] {
        copy_dir(run, &d);
        std::fs::write(d.join("job.json"), &text).unwrap();
        let before = snapshot(&d);
        let (ok, e) = common::fs(&["report", d.to_str().unwrap()]);
        assert!(!ok, "{what}: accepted");
        one_error_line(&e, &must);
        assert_eq!(snapshot(&d), before, "{what}: files changed");
    }
    // The run itself reports as before.
    copy_dir(run, &d);
    let (ok, e) = common::fs(&["report", d.to_str().unwrap()]);
    assert!(ok, "{e}");
}

#[test]
fn merge_checks_every_partial_before_writing_anything() {
    let (run, s0, s1) = finished_run();
    let d = dir().join("merge-bad");
    let _ = std::fs::remove_dir_all(&d);
    let good = d.join("good");
    let (ok, e) = common::fs(&[
        "merge",
        "--out",
        good.to_str().unwrap(),
        s0.to_str().unwrap(),
        s1.to_str().unwrap(),
    ]);
    assert!(ok, "{e}");
    assert_eq!(
        std::fs::read(good.join("results.csv")).unwrap(),
        std::fs::read(run.join("results.csv")).unwrap()
    );
    let partial = std::fs::read_to_string(s1.join("partial-1-of-2.csv")).unwrap();
    let before = snapshot(&good);
    // Every edit that report refuses, merge refuses too, naming the partial; it
    // leaves the merged folder it would overwrite as it was, and makes no new one.
    for (what, text, must) in bad_results(&partial) {
        let bad = d.join("bad");
        copy_dir(s1, &bad);
        std::fs::write(bad.join("partial-1-of-2.csv"), &text).unwrap();
        let name = bad.join("partial-1-of-2.csv");
        let mut must: Vec<&str> = must.iter().map(String::as_str).collect();
        must.push(name.to_str().unwrap());
        for out in [&good, &d.join("new")] {
            let (ok, e) = common::fs(&[
                "merge",
                "--out",
                out.to_str().unwrap(),
                s0.to_str().unwrap(),
                bad.to_str().unwrap(),
            ]);
            assert!(!ok, "{what}: merged");
            one_error_line(&e, &must);
        }
        assert_eq!(snapshot(&good), before, "{what}: the merged folder changed");
        assert!(!d.join("new").exists(), "{what}: left a folder");
    }
}

#[test]
fn eval_refuses_a_folder_holding_a_run_without_job_json() {
    let (run, _, _) = finished_run();
    let d = dir().join("no-job-json");
    copy_dir(run, &d);
    std::fs::remove_file(d.join("job.json")).unwrap();
    // A stale plot of an older, bigger run.
    std::fs::write(d.join("confusion_cell009.png"), b"stale").unwrap();
    let before = snapshot(&d);
    let pack = run.parent().unwrap().join("ig.atrpack");
    let args = |force: bool| {
        let mut a = vec![
            "eval",
            "--pack",
            pack.to_str().unwrap(),
            "--test-source",
            "ig",
            "--runs",
            "1",
            "--az-step",
            "90",
            "--pose-error",
            "0,4",
            "--out",
            d.to_str().unwrap(),
        ];
        if force {
            a.push("--force");
        }
        a.into_iter().map(str::to_string).collect::<Vec<_>>()
    };
    let a = args(false);
    let (ok, e) = common::fs(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!ok, "overwrote a folder with no job.json");
    one_error_line(
        &e,
        &[d.to_str().unwrap(), "no job.json", "\"confusion.csv\"", "--force"],
    );
    assert_eq!(snapshot(&d), before);
    // --force removes the old outputs first: no stale plot survives.
    let a = args(true);
    let (ok, e) = common::fs(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(ok, "{e}");
    assert!(!d.join("confusion_cell009.png").exists());
    assert_eq!(
        std::fs::read(d.join("results.csv")).unwrap(),
        std::fs::read(run.join("results.csv")).unwrap()
    );
}

#[test]
fn an_output_path_that_is_a_file_is_named_as_one() {
    let (run, s0, s1) = finished_run();
    let d = dir().join("out-is-file");
    std::fs::create_dir_all(&d).unwrap();
    let file = d.join("file");
    std::fs::write(&file, b"keep").unwrap();
    let f = file.to_str().unwrap();
    let pack = run.parent().unwrap().join("ig.atrpack");
    let p = pack.to_str().unwrap();
    let img = d.join("img.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    let (s0, s1) = (s0.to_str().unwrap(), s1.to_str().unwrap());
    for args in [
        vec![
            "eval",
            "--pack",
            p,
            "--test-source",
            "ig",
            "--az-step",
            "90",
            "--runs",
            "1",
            "--out",
            f,
        ],
        vec!["merge", "--out", f, s0, s1],
    ] {
        let (ok, e) = common::fs(&args);
        assert!(!ok, "{args:?}");
        one_error_line(&e, &[&format!("{f}: is a file, not a folder")]);
    }
    let probe = probe_pack();
    let (ok, _, e) = classify(&probe, &img, &["--emit-golden", f]);
    assert!(!ok);
    one_error_line(&e, &[&format!("{f}: is a file, not a folder")]);
    assert_eq!(std::fs::read(&file).unwrap(), b"keep");
}

#[test]
fn emit_golden_refuses_an_existing_case_unless_forced() {
    let d = dir().join("golden-twice");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let img = d.join("case.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    let cases = d.join("cases");
    let c = cases.to_str().unwrap();
    let (ok, _, e) = classify(&probe_pack(), &img, &["--emit-golden", c]);
    assert!(ok, "{e}");
    // Another pose would write another expected line under the same name.
    let run = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
            .args([
                "classify",
                "--pack",
                probe_pack().to_str().unwrap(),
                "--image",
                img.to_str().unwrap(),
            ])
            .args(["--pose", "10", "--emit-golden", c])
            .args(extra)
            .output()
            .unwrap();
        (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let before = snapshot(&cases);
    let (ok, e) = run(&[]);
    assert!(!ok, "overwrote the case");
    one_error_line(
        &e,
        &[
            "golden case case exists",
            "case.atrpack",
            "case.images.u16le",
            "case.expected.txt",
            "--force",
        ],
    );
    assert_eq!(snapshot(&cases), before);
    // One file left is enough to refuse, and is the one named.
    std::fs::remove_file(cases.join("case.atrpack")).unwrap();
    std::fs::remove_file(cases.join("case.images.u16le")).unwrap();
    let (ok, e) = run(&[]);
    assert!(!ok);
    one_error_line(&e, &["case.expected.txt"]);
    assert!(!e.contains("case.atrpack"), "{e}");
    let (ok, e) = run(&["--force"]);
    assert!(ok, "{e}");
    assert!(
        std::fs::read_to_string(cases.join("case.expected.txt")).unwrap()
            != String::from_utf8_lossy(&before["case.expected.txt"])
    );
    assert_eq!(snapshot(&cases).len(), 3);
}

/// Runs `firmware-sim ARGS` with stdout `out`: its exit code and stderr.
fn fs_to(args: &[&str], out: std::process::Stdio) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(args)
        .stdout(out)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_failed_stdout_write_is_an_error_not_a_panic() {
    let (run, _, _) = finished_run();
    let d = dir().join("stdout");
    std::fs::create_dir_all(&d).unwrap();
    let img = d.join("img.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    let rep = d.join("run");
    copy_dir(run, &rep);
    let probe = probe_pack();
    let classify = [
        "classify",
        "--pack",
        probe.to_str().unwrap(),
        "--image",
        img.to_str().unwrap(),
        "--pose",
        "127.5",
        "--json",
    ];
    let report = ["report", rep.to_str().unwrap(), "--json"];
    for args in [&classify[..], &report[..]] {
        // A full disk: one error line, exit 1.
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let (code, e) = fs_to(args, full.into());
        assert_eq!(code, Some(1), "{args:?}: {e}");
        let last = e.lines().last().unwrap_or("");
        assert!(last.starts_with("error: stdout: ") && last.contains("No space"), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        // A reader that is gone (`| head -1` done): no message, a failure code.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let (code, e) = fs_to(args, writer.into());
        assert_eq!(code, Some(141), "{args:?}: {e}");
        assert!(
            !e.contains("panicked") && !e.lines().any(|l| l.starts_with("error")),
            "{e}"
        );
    }
}

/// The probe pack rebuilt with the header `edit` made (CRC-valid), written to `d/NAME`.
fn crafted_pack(d: &Path, name: &str, edit: impl FnOnce(&mut atr_core::Header<'_>, &mut [&[u8]; 12])) -> PathBuf {
    let bytes = std::fs::read(probe_pack()).unwrap();
    let view = atr_core::Pack::from_bytes(&bytes).unwrap();
    let mut header = view.header().clone();
    let mut blobs = atr_model::pack_write::blobs_of(&bytes, &header);
    edit(&mut header, &mut blobs);
    let out = atr_model::pack_write::assemble(header, &blobs).unwrap();
    let path = d.join(name);
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn pack_class_names_are_checked_when_a_pack_is_loaded() {
    let d = dir().join("pack-names");
    std::fs::create_dir_all(&d).unwrap();
    let img = d.join("img.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    for (file, names, must) in [
        (
            "newline.atrpack",
            ["class0", "a\nerror: fake", "class2"],
            vec!["class 1", "control character"],
        ),
        (
            "ansi.atrpack",
            ["\u{1b}[31mred", "class1", "class2"],
            vec!["class 0", "control character"],
        ),
        (
            "nul.atrpack",
            ["class0", "class1", "a\0b"],
            vec!["class 2", "control character"],
        ),
        (
            "space.atrpack",
            ["class0 ", "class1", "class2"],
            vec!["class 0", "space"],
        ),
        ("pipe.atrpack", ["class0", "a|b", "class2"], vec!["class 1", "'|'"]),
        (
            "dup.atrpack",
            ["class0", "class1", "class0"],
            vec!["class 2", "name of class 0 too"],
        ),
        (
            "unknown.atrpack",
            ["class0", "unknown", "class2"],
            vec!["class 1", "verdict of a rejected decision"],
        ),
    ] {
        let pack = crafted_pack(&d, file, |h, _| {
            h.class_names.clear();
            for n in names {
                h.class_names.push(n).unwrap();
            }
        });
        let (ok, stdout, e) = classify(&pack, &img, &["--json"]);
        assert!(!ok && stdout.is_empty(), "{file}: {stdout}");
        let mut must = must;
        let p = pack.to_str().unwrap().to_string();
        must.push(&p);
        one_error_line(&e, &must);
        // eval loads packs the same way, before any work.
        let out = d.join("eval-out");
        let (ok, e) = common::fs(&[
            "eval",
            "--pack",
            &p,
            "--test-source",
            "ig",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!ok, "{file}");
        one_error_line(&e, &must);
        assert!(!out.exists());
    }
}

#[test]
fn an_algorithm_the_pack_lacks_is_named_with_the_pack() {
    let d = dir().join("pack-algo");
    std::fs::create_dir_all(&d).unwrap();
    let img = d.join("img.npy");
    npy::write(&img, &image_from_probe(), Dtype::F32).unwrap();
    let pack = crafted_pack(&d, "qmse_only.atrpack", |h, blobs| {
        h.algorithms = atr_core::pack::ALGO_QMSE;
        // The MPM blobs in `Header::blobs` order: mpm_palette, mpm_base, mpm_threshold.
        for i in [6, 8, 10] {
            blobs[i] = &[];
        }
    });
    let (ok, _, e) = classify(&pack, &img, &["--algo", "mpm"]);
    assert!(!ok);
    one_error_line(
        &e,
        &[
            pack.to_str().unwrap(),
            "holds no mpm tables",
            "it holds qmse: give --algo qmse",
        ],
    );
    assert!(!e.contains("img.npy"), "{e}");
    let (ok, _, e) = classify(&pack, &img, &["--algo", "qmse"]);
    assert!(ok, "{e}");
}

#[test]
fn the_no_axis_warning_gives_the_pose_that_is_reported() {
    let d = dir().join("no-axis");
    std::fs::create_dir_all(&d).unwrap();
    let img = d.join("zero.npy");
    npy::write(&img, &Image::zeros(51, 51), Dtype::F64).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args([
            "classify",
            "--pack",
            probe_pack().to_str().unwrap(),
            "--image",
            img.to_str().unwrap(),
        ])
        .args(["--pose", "auto", "--algo", "qmse", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pose = v["pose_deg"].as_f64().unwrap();
    assert!(v["axis_deg"].is_null());
    let warning = e
        .lines()
        .find(|l| l.contains("no long axis"))
        .unwrap_or_else(|| panic!("{e}"));
    // The warning's pose is the reported one, within the searched span of an end.
    assert!(warning.contains(&format!("is {pose:.3} degrees")), "{warning} / {pose}");
    assert!(warning.contains("within 10 degrees of 0 and of 180"), "{warning}");
    let off = (pose - 0.0).abs().min((pose - 180.0).abs()).min((pose - 360.0).abs());
    assert!(off <= 10.0, "{pose}");
}

#[test]
fn an_image_with_a_tiny_peak_is_not_taken_for_all_zero() {
    let d = dir().join("tiny-peak");
    std::fs::create_dir_all(&d).unwrap();
    let mut img = image_from_probe();
    // 2^-1016: the peak (~65) becomes ~1e-304, where 65535 / max overflows.
    let k = 2f64.powi(-1016);
    let peak = img.data.iter().copied().fold(0.0, f64::max) * k;
    assert!(peak > 0.0 && (65535.0 / peak).is_infinite(), "{peak}");
    for v in &mut img.data {
        *v *= k;
    }
    let p = d.join("tiny.npy");
    npy::write(&p, &img, Dtype::F64).unwrap();
    let (ok, stdout, e) = classify(&probe_pack(), &p, &["--json", "--algo", "mpm"]);
    assert!(ok, "{e}");
    assert!(!e.contains("all zero"), "{e}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["zero_image"], false);
    // The decision of the image at its own scale (probe/data/expected.txt).
    assert_eq!(v["class_index"], 1);
}
