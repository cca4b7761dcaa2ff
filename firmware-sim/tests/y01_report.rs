//! `--y01` is recorded in job.json: `report` and `merge` draw a run's F1 axes with
//! the y range the run was drawn with (the same SVG bytes), a job.json from before
//! the key reads as fitted axes, and shards that disagree on it do not merge.

use std::path::Path;

mod common;
use common::{fs, ig_pack};

/// `firmware-sim [--y01] eval` of a two-class IG pack at two pose-error bounds.
fn eval(pack: &Path, out: &Path, y01: bool, extra: &[&str]) {
    let mut a = vec![];
    if y01 {
        a.push("--y01");
    }
    a.extend([
        "eval",
        "--pack",
        pack.to_str().unwrap(),
        "--test-source",
        "ig",
        "--az-step",
        "45",
        "--runs",
        "1",
        "--pose-error",
        "0,30",
        "--out",
        out.to_str().unwrap(),
    ]);
    a.extend_from_slice(extra);
    let (ok, e) = fs(&a);
    assert!(ok, "{e}");
}

fn svg(d: &Path) -> String {
    std::fs::read_to_string(d.join("f1_vs_pose_error.svg")).unwrap()
}

fn job(d: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(d.join("job.json")).unwrap()).unwrap()
}

fn report(d: &Path, y01: bool) {
    let mut a = vec![];
    if y01 {
        a.push("--y01");
    }
    a.extend(["report", d.to_str().unwrap()]);
    let (ok, e) = fs(&a);
    assert!(ok, "{e}");
}

#[test]
fn report_and_merge_draw_with_the_recorded_y_range() {
    let d = common::dir("y01");
    let pack = ig_pack(&d);

    let (fit, full) = (d.join("fit"), d.join("full"));
    eval(&pack, &fit, false, &[]);
    eval(&pack, &full, true, &[]);
    assert_eq!(job(&fit)["y01"], false);
    assert_eq!(job(&full)["y01"], true);
    let (fit_svg, full_svg) = (svg(&fit), svg(&full));
    // The flag changes the figure (so the comparisons below can fail) ...
    assert_ne!(fit_svg, full_svg);
    // ... and report without it redraws each run as it was drawn.
    report(&full, false);
    assert_eq!(svg(&full), full_svg);
    report(&fit, false);
    assert_eq!(svg(&fit), fit_svg);
    // A job.json from before the key: fitted axes.
    let mut old = job(&full);
    old.as_object_mut().unwrap().remove("y01").unwrap();
    std::fs::write(full.join("job.json"), serde_json::to_string_pretty(&old).unwrap()).unwrap();
    report(&full, false);
    assert_eq!(svg(&full), fit_svg);
    // `--y01 report` turns it on and records it: the next report keeps it.
    report(&full, true);
    assert_eq!((svg(&full), &job(&full)["y01"]), (full_svg.clone(), &true.into()));
    report(&full, false);
    assert_eq!(svg(&full), full_svg);
    // A rerun of the same job with --y01 into a fitted run's folder is the same job.
    let rerun = d.join("rerun");
    eval(&pack, &rerun, false, &[]);
    eval(&pack, &rerun, true, &[]);
    assert_eq!(svg(&rerun), full_svg);

    // Shards run with --y01 merge (without the flag) into the --y01 figure.
    let (s0, s1) = (d.join("s0"), d.join("s1"));
    eval(&pack, &s0, true, &["--shard", "0/2"]);
    eval(&pack, &s1, true, &["--shard", "1/2"]);
    let merged = d.join("merged");
    let (ok, e) = fs(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        s0.to_str().unwrap(),
        s1.to_str().unwrap(),
    ]);
    assert!(ok, "{e}");
    assert_eq!((svg(&merged), &job(&merged)["y01"]), (full_svg.clone(), &true.into()));
    // Shards that disagree are refused, naming the key.
    let f1 = d.join("f1");
    eval(&pack, &f1, false, &["--shard", "1/2"]);
    let (ok, e) = fs(&[
        "merge",
        "--out",
        d.join("mixed").to_str().unwrap(),
        s0.to_str().unwrap(),
        f1.to_str().unwrap(),
    ]);
    assert!(
        !ok && e.contains("different job") && e.contains("y01: true vs false"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).ok();
}
