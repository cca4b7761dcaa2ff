//! Sharded runs merge into exactly the unsharded results, the same seed gives the
//! same bytes, and the thread count changes nothing.

use std::path::Path;

use atr_core::Algorithm;
use firmware_sim::eval::EvalJob;
use firmware_sim::factors::Factors;
use firmware_sim::job::{self, Job, Kind, Shard};
use firmware_sim::plan::{build_packs, cross_cells, ig_source, sal_source, test_set};
use host_gen::sim::Mode;
use host_gen::source::TargetModel;

fn targets() -> Vec<TargetModel> {
    ["avalon", "tacoma", "mpv"]
        .iter()
        .map(|n| TargetModel::new(n, &host_gen::targets::builtin(n).unwrap()))
        .collect()
}

#[test]
fn shards_merge_byte_identical_and_thread_count_free() {
    let t = targets();
    let packs = build_packs(&t, &ig_source(), "ig", &[4], &[40.0], 1, 1, false, None).unwrap();
    let mut test = test_set("sal", sal_source(Mode::Sal, 2, 0.0), Factors::default());
    test.az_step_deg = 40.0;
    let tests = vec![test];
    let cells = cross_cells(
        &packs,
        0..1,
        &tests,
        0,
        &[Algorithm::Qmse, Algorithm::Mpm],
        &[0.0, 6.0],
        1,
    );
    let job = EvalJob::new(Kind::Eval, &t, &[], &packs, tests, cells, 2, 7, "test").unwrap();
    let base = std::env::temp_dir().join(format!("fs-shard-{}", std::process::id()));
    let whole = job::run(&job, Shard::ALL, &base.join("whole"), false).unwrap().unwrap();
    assert_eq!(whole.meta.units, 3 * 9);
    // 27 units x 2 runs x 4 cells.
    assert_eq!(whole.csv.lines().count(), 1 + 27 * 2 * 4);
    let dirs: Vec<_> = (0..4).map(|i| base.join(format!("shard{i}"))).collect();
    for (i, d) in dirs.iter().enumerate() {
        assert!(
            job::run(&job, Shard { index: i, count: 4 }, d, false)
                .unwrap()
                .is_none()
        );
    }
    // Without one shard's folder the merge fails and names that shard (the array task
    // to run again).
    let three = [dirs[0].clone(), dirs[2].clone(), dirs[3].clone()];
    let e = job::merge(&three, &base.join("three")).unwrap_err().to_string();
    assert!(e.contains("no partial for shard 1 (1 of 4)"), "{e}");
    assert!(!base.join("three").exists());
    let merged = job::merge(&dirs, &base.join("merged")).unwrap();
    assert_eq!(merged.csv, whole.csv);
    // The reports written from them are identical too.
    firmware_sim::studies::report(&base.join("whole"), &whole, false).unwrap();
    firmware_sim::studies::report(&base.join("merged"), &merged, false).unwrap();
    for f in ["results.csv", "summary.csv", "confusion.csv", "report.md"] {
        assert_eq!(
            std::fs::read(base.join("whole").join(f)).unwrap(),
            std::fs::read(base.join("merged").join(f)).unwrap(),
            "{f} differs"
        );
    }
    // One thread and two threads: the same lines.
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let a = one.install(|| job::run_lines(&job, Shard::ALL, false)).unwrap();
    let b = two.install(|| job::run_lines(&job, Shard::ALL, false)).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        job::csv_text(&job.meta().header, &a, Path::new("results.csv")).unwrap(),
        whole.csv
    );
    std::fs::remove_dir_all(&base).unwrap();
}

/// Class names with a comma and quotes go through results.csv quoted, merge reads the
/// partials back, and the report's CSV and JSON carry the names, per-class scores,
/// nested confusion matrices and typed factor values.
#[test]
fn awkward_class_names_round_trip_through_shards_merge_and_report() {
    let names = ["avalon, \"XLE\"", "mpv"];
    let t: Vec<TargetModel> = names
        .iter()
        .zip(["avalon", "mpv"])
        .map(|(n, b)| TargetModel::new(n, &host_gen::targets::builtin(b).unwrap()))
        .collect();
    let packs = build_packs(&t, &ig_source(), "ig", &[4], &[40.0], 1, 1, false, None).unwrap();
    let mut test = test_set("sal", sal_source(Mode::Sal, 2, 0.0), Factors::default());
    test.az_step_deg = 90.0;
    let tests = vec![test];
    let cells = cross_cells(&packs, 0..1, &tests, 0, &[Algorithm::Qmse], &[0.0, 6.0], 1);
    let job = EvalJob::new(Kind::Eval, &t, &[], &packs, tests, cells, 2, 7, "test").unwrap();
    let base = std::env::temp_dir().join(format!("fs-names-{}", std::process::id()));
    let whole = job::run(&job, Shard::ALL, &base.join("whole"), false).unwrap().unwrap();
    assert!(whole.csv.contains(",\"avalon, \"\"XLE\"\"\","), "{}", whole.csv);
    let dirs: Vec<_> = (0..2).map(|i| base.join(format!("shard{i}"))).collect();
    for (i, d) in dirs.iter().enumerate() {
        job::run(&job, Shard { index: i, count: 2 }, d, false).unwrap();
    }
    let merged = job::merge(&dirs, &base.join("merged")).unwrap();
    assert_eq!(merged.csv, whole.csv);
    let recs: Vec<(usize, firmware_sim::eval::EvalRecord)> = merged.records().unwrap();
    assert!(
        recs.iter()
            .all(|(_, r)| r.true_name == names[r.true_class] && r.declared_name == names[r.declared_class])
    );
    let out = base.join("merged");
    firmware_sim::studies::report(&out, &merged, false).unwrap();
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let (h, rows) = firmware_sim::record::read_csv(&read("confusion.csv")).unwrap();
    assert_eq!(h, ["cell", "true_class", "declared_class", "count"]);
    assert_eq!(rows[0].1[1], names[0]);
    let (h, rows) = firmware_sim::record::read_csv(&read("per_class.csv")).unwrap();
    assert_eq!(h[..2], ["cell", "algorithm"]);
    assert_eq!(
        h[h.len() - 6..],
        ["class", "support", "declared", "precision", "recall", "f1"]
    );
    let class = h.len() - 6;
    assert_eq!(rows.len(), 2 * 2);
    assert_eq!(
        (rows[0].1[class].as_str(), rows[1].1[class].as_str()),
        (names[0], names[1])
    );
    let j: serde_json::Value = serde_json::from_str(&read("summary.json")).unwrap();
    let c0 = &j["cells"][0];
    // Nested rows, true class first; each row sums to that class's support.
    let m = c0["confusion"].as_array().unwrap();
    assert_eq!(m.len(), 2);
    for (row, pc) in m.iter().zip(c0["per_class"].as_array().unwrap()) {
        let sum: u64 = row.as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(sum, pc["support"].as_u64().unwrap());
    }
    assert_eq!(c0["per_class"][0]["class"], names[0]);
    assert!(c0["per_class"][0]["f1"].is_f64() || c0["per_class"][0]["f1"].is_null());
    // Factor values keep their types: numbers are JSON numbers.
    assert!(j["cells"][1]["factors"]["pose_error"].is_number(), "{}", j["cells"][1]);
    assert_eq!(j["cells"][1]["factors"]["algorithm"], "qmse");
    // A name that would not read back, or would break the report's markdown tables,
    // is refused before any work.
    for (name, why) in [("tank\n", "control character"), ("tank|2", "markdown tables")] {
        let bad: Vec<TargetModel> = [name, "mpv"]
            .iter()
            .map(|n| TargetModel::new(n, &host_gen::targets::builtin("mpv").unwrap()))
            .collect();
        let e = match EvalJob::new(Kind::Eval, &bad, &[], &[], vec![], vec![], 1, 1, "x") {
            Err(e) => e.to_string(),
            Ok(_) => panic!("class name {name:?} was accepted"),
        };
        assert!(e.contains(why) && !e.contains('\n'), "{e}");
    }
    std::fs::remove_dir_all(&base).unwrap();
}
