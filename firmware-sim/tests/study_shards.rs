//! A study that trains its packs on the fly, run as shards the way
//! `scripts/slurm-study.sbatch` runs them (each shard its own `--out`), merges: every
//! shard trains byte-identical packs, so the packs' digests in the shards' `job.json`
//! agree. (Before, each pack recorded its shard's whole command line, and `merge`
//! refused the shards as different jobs.) With `--pack-cache`, the shards after the
//! first read the same packs instead of training them, and of shards that start at
//! once one trains while the others wait for it.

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

/// `firmware-sim study anova --runs 1 --out OUT --shard SHARD EXTRA`.
fn anova_args<'a>(out: &'a Path, shard: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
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
    a
}

/// Runs [`anova_args`]: its stderr.
fn anova(out: &Path, shard: &str, extra: &[&str]) -> String {
    let (ok, err) = fs(&anova_args(out, shard, extra));
    assert!(ok, "shard {shard} {extra:?}: {err}");
    err
}

#[test]
fn a_pack_training_study_runs_as_shards_and_merges_with_and_without_a_pack_cache() {
    let d = common::dir("study-shards");
    let cache = d.join("packs");
    let c = cache.to_str().unwrap();
    // Shard 0 of 2 trains its packs itself. Then two tasks start at once on an empty
    // cache, shard 1 of 2 and a shard of another split (a few units): one trains each
    // set of packs into the cache while the other waits on the set's lock, then reads
    // it. The same packs every time.
    let err = anova(&d.join("shard-0"), "0/2", &[]);
    assert!(!err.contains("pack cache"), "{err}");
    let exe = env!("CARGO_BIN_EXE_firmware-sim");
    let together: Vec<_> = [("shard-1", "1/2"), ("shard-1-other", "1/1000")]
        .map(|(out, shard)| {
            let out = d.join(out);
            std::process::Command::new(exe)
                .args(anova_args(&out, shard, &["--pack-cache", c]))
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .into_iter()
        .map(|child| {
            let out = child.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr).into_owned();
            assert!(out.status.success(), "{err}");
            err
        })
        .collect();
    // Per set of packs, one task trained it and the other read it.
    let said = |err: &str, what: &str| -> Vec<String> {
        err.lines()
            .filter(|l| l.contains(what))
            .filter_map(|l| Some(l.trim().strip_prefix("packs ")?.split(':').next()?.to_string()))
            .collect()
    };
    let (mut trained, mut read): (Vec<String>, Vec<String>) = (Vec::new(), Vec::new());
    for err in &together {
        trained.extend(said(err, "trained into the pack cache"));
        read.extend(said(err, "read from the pack cache"));
    }
    trained.sort();
    read.sort();
    assert!(!trained.is_empty(), "{together:#?}");
    assert_eq!(trained, read, "each set trained once and read once: {together:#?}");
    trained.dedup();
    assert_eq!(trained.len(), read.len(), "each set trained once: {together:#?}");
    let a = pack_digests(&d.join("shard-0/job.json"));
    assert!(!a.is_empty(), "the anova study trains packs");
    for s in ["shard-1", "shard-1-other"] {
        assert_eq!(pack_digests(&d.join(s).join("job.json")), a, "{s} has other packs");
    }
    let files: Vec<_> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "atrpack"))
        .collect();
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
