//! Sharded runs merge into exactly the unsharded results, the same seed gives the
//! same bytes, and the thread count changes nothing.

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
    let packs = build_packs(&t, &ig_source(), "ig", &[4], &[40.0], 1, 1, false).unwrap();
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
    assert_eq!(job::csv_text(&job.meta().header, &a), whole.csv);
    std::fs::remove_dir_all(&base).unwrap();
}
