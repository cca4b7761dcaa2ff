//! Runs record their provenance, `merge` refuses partials of different jobs and
//! names what differs, and an output folder holding another job's outputs is refused
//! unless `--force`, which removes them first.

use std::path::{Path, PathBuf};

mod common;
use common::{fs, ig_pack};
use firmware_sim::plan::ig_source;

fn eval(pack: &Path, el: &str, out: &Path, extra: &[&str]) -> (bool, String) {
    let mut a = vec![
        "eval",
        "--pack",
        pack.to_str().unwrap(),
        "--test-source",
        "ig",
        "--az-step",
        "90",
        "--runs",
        "1",
        "--el",
        el,
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    fs(&a)
}

#[test]
fn merge_refuses_other_jobs_and_out_folders_are_claimed() {
    let d = common::dir("prov");
    let p = ig_pack(&d);
    let (a, b, b15) = (d.join("a"), d.join("b"), d.join("b15"));
    assert!(eval(&p, "15", &a, &["--shard", "0/2"]).0);
    assert!(eval(&p, "40", &b, &["--shard", "1/2"]).0);
    let merged = d.join("merged");
    let m = merged.to_str().unwrap();
    // Shards at el 15 and el 40 are two jobs: refused, naming the elevation.
    let (ok, e) = fs(&["merge", "--out", m, a.to_str().unwrap(), b.to_str().unwrap()]);
    assert!(
        !ok && e.contains("different job") && e.contains("elevation_deg: 15.0 vs 40.0"),
        "{e}"
    );
    assert!(!merged.join("results.csv").exists());
    // The same job's two shards merge; job.json and report.md carry the provenance.
    assert!(eval(&p, "15", &b15, &["--shard", "1/2"]).0);
    let (ok, e) = fs(&["merge", "--out", m, a.to_str().unwrap(), b15.to_str().unwrap()]);
    assert!(ok, "{e}");
    let job: serde_json::Value = serde_json::from_slice(&std::fs::read(merged.join("job.json")).unwrap()).unwrap();
    let sha = host_gen::provenance::sha256_file(&p).unwrap();
    assert_eq!(job["run"]["packs"][0]["sha256"], sha.as_str(), "{job}");
    assert_eq!(job["run"]["params"]["elevation_deg"], 15.0);
    assert_eq!(job["run"]["classes"][1]["origin"], "builtin");
    assert_eq!(job["run"]["build"]["tool"], "firmware-sim");
    assert!(job["run"]["command_line"].as_array().is_some_and(|c| c.len() > 4));
    let md = std::fs::read_to_string(merged.join("report.md")).unwrap();
    assert!(
        md.contains("## Provenance") && md.contains(&format!("SHA-256 {sha}")),
        "{md}"
    );
    assert!(
        md.contains("- elevation_deg: 15.0") && md.contains("class tacoma: built-in target tacoma"),
        "{md}"
    );

    // Another job (el 40) into that folder: refused, naming what differs.
    std::fs::write(merged.join("stale-plot.png"), b"old").unwrap();
    std::fs::write(merged.join("notes.txt"), b"mine").unwrap();
    let (ok, e) = eval(&p, "40", &merged, &[]);
    assert!(
        !ok && e.contains("another job") && e.contains("elevation_deg") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(merged.join("stale-plot.png").exists());
    // --force removes the other job's outputs (not other files) before running.
    let (ok, e) = eval(&p, "40", &merged, &["--force"]);
    assert!(ok, "{e}");
    assert!(!merged.join("stale-plot.png").exists() && merged.join("notes.txt").exists());
    let job: serde_json::Value = serde_json::from_slice(&std::fs::read(merged.join("job.json")).unwrap()).unwrap();
    assert_eq!(job["run"]["params"]["elevation_deg"], 40.0);
    // A rerun of the same job in the same folder is fine (and writes the same results).
    let before = std::fs::read(merged.join("results.csv")).unwrap();
    let (ok, e) = eval(&p, "40", &merged, &[]);
    assert!(ok, "{e}");
    assert_eq!(std::fs::read(merged.join("results.csv")).unwrap(), before);
    // merge into a folder of another job is refused too.
    let (ok, e) = fs(&["merge", "--out", m, a.to_str().unwrap(), b15.to_str().unwrap()]);
    assert!(!ok && e.contains("another job"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

/// The scenario: a pack trained on a CC0 mesh read up=y,forward=z; eval with
/// the default orientation is refused naming the class and the axes, with the same
/// SPEC it runs (SALATR_MESHES or ../shared/meshes; skipped without them).
#[test]
fn eval_refuses_test_meshes_read_differently_from_the_pack() {
    let meshes = std::env::var_os("SALATR_MESHES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/meshes")));
    if !meshes.join("kenney_van.obj").is_file() {
        eprintln!("skipped: no {}", meshes.display());
        return;
    }
    let d = std::env::temp_dir().join(format!("fs-prov-mismatch-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let van = meshes.join("kenney_van.obj");
    let spec = format!("van={},up=y,forward=z", van.display());
    let names = vec!["van".to_string(), "avalon".to_string()];
    let cm = host_gen::cli::mesh_source::ClassMeshes {
        mesh: vec![spec.clone()],
        ..Default::default()
    };
    let (targets, records) = firmware_sim::plan::load_classes(&names, &cm).unwrap();
    let source = ig_source();
    let ts = host_gen::train::TrainSpec {
        bin_deg: 90.0,
        az_step_deg: 90.0,
        ..Default::default()
    };
    let t = host_gen::train::train_templates(&targets, &source, &ts, false).unwrap();
    let prov = host_gen::provenance::pack_provenance(&["test".into()], &source, &ts, &records);
    let (bytes, _) = host_gen::train::pack_templates(&t, &source, &ts, true, true, &prov).unwrap();
    let pack = d.join("van.atrpack");
    std::fs::write(&pack, bytes).unwrap();
    let plain = format!("van={}", van.display());
    let (ok, e) = eval(&pack, "15", &d.join("a"), &["--mesh", &plain]);
    assert!(!ok, "{e}");
    let err: Vec<&str> = e.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(err.len(), 1, "{e}");
    assert!(
        err[0].contains("class van")
            && err[0].contains("up=y in the pack, up=z in the test")
            && err[0].contains("--allow-mesh-mismatch"),
        "{e}"
    );
    let (ok, e) = eval(&pack, "15", &d.join("b"), &["--mesh", &plain, "--allow-mesh-mismatch"]);
    assert!(ok && e.contains("warning: "), "{e}");
    let (ok, e) = eval(&pack, "15", &d.join("c"), &["--mesh", &spec]);
    assert!(ok, "{e}");
    std::fs::remove_dir_all(&d).ok();
}
