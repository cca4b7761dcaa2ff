//! Test sources through the eval protocol (issue 10): an `ig-speckle` test set draws a
//! new speckle realisation per run (as SAL does) while IG gives the same frame every
//! run; `firmware-sim eval --test-source ig-speckle` runs and labels its test
//! "ig-speckle"; bad `--sa` fails in one line; a shard's `--json` names what it wrote.

use std::process::Command;

use atr_core::Algorithm;
use firmware_sim::eval::{EvalJob, EvalRecord};
use firmware_sim::factors::Factors;
use firmware_sim::job::{Job, Kind};
use firmware_sim::plan::{
    build_packs_step, cross_cells, ig_source, ig_speckle_source, load_targets, sal_source_af, test_set,
};
use host_gen::sim::{Autofocus, Mode};

fn targets() -> Vec<host_gen::source::TargetModel> {
    load_targets(&["avalon".to_string(), "camry".to_string()], &[]).unwrap()
}

/// The scores of unit 0 (class 0, azimuth 0) per run, for a test source.
fn scores_per_run(source: host_gen::source::ImageSource, runs: usize) -> Vec<Vec<i64>> {
    let t = targets();
    let packs = build_packs_step(&t, &ig_source(), "ig", &[4], &[30.0], 1, 0, 30.0, false, None).unwrap();
    let tests = vec![test_set("t", source, Factors::default())];
    let cells = cross_cells(&packs, 0..1, &tests, 0, &[Algorithm::Qmse], &[0.0], 0);
    let job = EvalJob::new(Kind::Eval, &t, &[], &packs, tests, cells, runs, 3, "tiny").unwrap();
    let recs: Vec<EvalRecord> = job.run_unit(0).unwrap();
    assert_eq!(recs.len(), runs);
    recs.iter().map(|r| r.scores.0.clone()).collect()
}

#[test]
fn random_sources_draw_per_run_and_ig_does_not() {
    let ig = scores_per_run(ig_source(), 3);
    assert!(ig.windows(2).all(|w| w[0] == w[1]), "{ig:?}");
    let sp = scores_per_run(ig_speckle_source(1, 0.0), 3);
    assert!(sp.windows(2).all(|w| w[0] != w[1]), "{sp:?}");
    // Deterministic per seed.
    assert_eq!(sp, scores_per_run(ig_speckle_source(1, 0.0), 3));
    // QPE-blurred speckle and autofocused SAL run too and draw per run.
    let q = scores_per_run(ig_speckle_source(1, std::f64::consts::PI), 2);
    assert_ne!(q[0], q[1]);
    let s = scores_per_run(
        sal_source_af(Mode::Sal, 1, 2.0 * std::f64::consts::PI, Autofocus::Pga),
        2,
    );
    assert_ne!(s[0], s[1]);
}

#[test]
fn eval_cli_runs_ig_speckle_tests() {
    let d = std::env::temp_dir().join(format!("fs-eval-sources-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let t = targets();
    let packs = build_packs_step(&t, &ig_source(), "ig", &[4], &[30.0], 1, 0, 30.0, false, None).unwrap();
    let pack = d.join("p.atrpack");
    std::fs::write(&pack, &packs[0].bytes).unwrap();
    // One output folder per test source: a folder holding another job's outputs is
    // refused (without --force).
    let run = |extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
            .arg("eval")
            .arg("--pack")
            .arg(&pack)
            .args(["--runs", "2", "--az-step", "90", "--json", "--out"])
            .arg(d.join(format!("out-{}", extra[1])))
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (ok, stdout, err) = run(&["--test-source", "ig-speckle", "--sa", "5", "--qpe", "1.5"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("ig-speckle"), "{stdout}");
    let (ok, stdout, err) = run(&["--test-source", "sal", "--sa", "1", "--autofocus", "pga"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("sal-pga"), "{stdout}");
    // The joint quadratic autofocus labels its tests by its name.
    let (ok, stdout, err) = run(&["--autofocus", "pga-quadratic", "--test-source", "sal", "--sa", "3"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("sal-pga-quadratic"), "{stdout}");
    // A shard's `--json` is one object too: what it wrote, for a script to collect.
    let (ok, stdout, err) = run(&["--test-source", "ig", "--shard", "1/2"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout:?}"));
    assert_eq!(v["shard"], serde_json::json!({ "index": 1, "count": 2 }));
    let partial = std::path::PathBuf::from(v["partial"].as_str().unwrap());
    assert!(
        partial.ends_with("out-ig/partial-1-of-2.csv") && partial.exists(),
        "{v}"
    );
    assert!(std::path::Path::new(v["job"].as_str().unwrap()).exists(), "{v}");
    let (ok, _, err) = run(&["--test-source", "ig-speckle", "--sa", "0"]);
    assert!(!ok);
    let errs: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(errs.len(), 1, "{err}");
    assert!(errs[0].contains("--sa 0"), "{err}");
}
