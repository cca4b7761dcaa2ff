//! A study that trains its packs on the fly, run as shards the way
//! `scripts/slurm-study.sbatch` runs them (each shard its own `--out`), merges: every
//! shard trains byte-identical packs, so the packs' digests in the shards' `job.json`
//! agree. (Before, each pack recorded its shard's whole command line, and `merge`
//! refused the shards as different jobs.)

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

#[test]
fn a_pack_training_study_runs_as_shards_and_merges() {
    let d = common::dir("study-shards");
    let shards: Vec<_> = (0..2).map(|i| d.join(format!("shard-{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        let shard = format!("{i}/2");
        let (ok, err) = fs(&[
            "study",
            "anova",
            "--runs",
            "1",
            "--out",
            s.to_str().unwrap(),
            "--shard",
            &shard,
        ]);
        assert!(ok, "shard {shard}: {err}");
    }
    let (a, b) = (
        pack_digests(&shards[0].join("job.json")),
        pack_digests(&shards[1].join("job.json")),
    );
    assert!(!a.is_empty(), "the anova study trains packs");
    assert_eq!(a, b, "the shards trained different packs");
    let merged = d.join("merged");
    let (ok, err) = fs(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        shards[0].to_str().unwrap(),
        shards[1].to_str().unwrap(),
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
    std::fs::remove_dir_all(&d).unwrap();
}
