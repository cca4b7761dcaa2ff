//! A study that trains its packs on the fly, run as shards the way
//! `scripts/slurm-study.sbatch` runs them (each shard its own `--out`), merges: every
//! shard trains byte-identical packs, so the packs' digests in the shards' `job.json`
//! agree. (Before, each pack recorded its shard's whole command line, and `merge`
//! refused the shards as different jobs.) With `--pack-cache`, the shards after the
//! first read the same packs instead of training them.

use std::path::Path;

mod common;
use common::fs;

/// The packs' digests (label, SHA-256) recorded in a run's `job.json`.
fn pack_digests(job_json: &std::path::Path) -> Vec<(String, String)> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(job_json).unwrap()).unwrap();
    v["run"]["packs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["label"].as_str().unwrap().to_string(),
                p["sha256"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Runs `firmware-sim study anova --runs 1 --out OUT --shard SHARD EXTRA`: its stderr.
fn anova(out: &Path, shard: &str, extra: &[&str]) -> String {
    let mut a = vec![
        "study",
        "anova",
        "--runs",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--shard",
        shard,
    ];
    a.extend_from_slice(extra);
    let (ok, err) = fs(&a);
    assert!(ok, "shard {shard} {extra:?}: {err}");
    err
}

#[test]
fn a_pack_training_study_runs_as_shards_and_merges_with_and_without_a_pack_cache() {
    let d = common::dir("study-shards");
    let cache = d.join("packs");
    let c = cache.to_str().unwrap();
    // Shard 0 of 2 trains its packs itself; a shard of another split (a few units)
    // trains them into the cache, then shard 1 of 2 reads them back: the same packs
    // every time.
    let err = anova(&d.join("shard-0"), "0/2", &[]);
    assert!(!err.contains("pack cache"), "{err}");
    let err = anova(&d.join("shard-1-trained"), "1/1000", &["--pack-cache", c]);
    assert!(err.contains("trained into the pack cache"), "{err}");
    let err = anova(&d.join("shard-1"), "1/2", &["--pack-cache", c]);
    assert!(
        err.contains("read from the pack cache") && !err.contains("trained into"),
        "{err}"
    );
    let a = pack_digests(&d.join("shard-0/job.json"));
    assert!(!a.is_empty(), "the anova study trains packs");
    for s in ["shard-1-trained", "shard-1"] {
        assert_eq!(pack_digests(&d.join(s).join("job.json")), a, "{s} has other packs");
    }
    let files: Vec<_> = std::fs::read_dir(&cache).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(files.len(), a.len(), "one cached file per pack: {files:?}");
    let merged = d.join("merged");
    let (ok, err) = fs(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        d.join("shard-0").to_str().unwrap(),
        d.join("shard-1").to_str().unwrap(),
    ]);
    assert!(ok, "merge: {err}");
    // Every unit of the whole job (the first column), in order.
    let csv = std::fs::read_to_string(merged.join("results.csv")).unwrap();
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("job.json")).unwrap()).unwrap();
    let units = job["units"].as_u64().unwrap() as usize;
    let mut seen: Vec<usize> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(seen.is_sorted(), "results.csv is in unit order");
    seen.dedup();
    assert_eq!(seen, (0..units).collect::<Vec<_>>());
    assert!(merged.join("report.md").exists());
    // A truncated cached pack is named, trained again and rewritten whole.
    let bad = &files[0];
    let whole = std::fs::read(bad).unwrap();
    std::fs::write(bad, &whole[..whole.len() / 2]).unwrap();
    let err = anova(&d.join("shard-again"), "0/1000", &["--pack-cache", c]);
    let name = bad.file_name().unwrap().to_str().unwrap();
    assert!(err.contains(name) && err.contains("training it again"), "{err}");
    assert_eq!(std::fs::read(bad).unwrap(), whole);
    assert_eq!(pack_digests(&d.join("shard-again/job.json")), a);
    std::fs::remove_dir_all(&d).unwrap();
}
