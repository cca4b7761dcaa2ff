//! Jobs, shards and merging: how every eval and study runs, whole or as a cluster
//! job array.
//!
//! A job is a list of independent *units* (one test look of one class, say). Each
//! unit produces CSV records whose first field is the unit index; all randomness of
//! a unit is seeded from the job's seed and the unit's own indices, never from the
//! order of execution. A run with `--shard i/N` (0-based `i`) computes the units
//! `u` with `u % N == i` and writes `partial-i-of-N.csv` and `job.json`;
//! `firmware-sim merge` checks that the partials come from the same job and cover
//! every unit exactly once, orders the records by unit and writes exactly the
//! `results.csv` (and so the report) an unsharded run writes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use host_gen::io::atomic::write_atomic;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which part of a job to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole job.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` (0 <= i < N).
    ///
    /// ```
    /// use firmware_sim::job::Shard;
    /// assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
    /// assert!(Shard::parse("4/4").is_err());
    /// ```
    pub fn parse(s: &str) -> Result<Shard, String> {
        let err = || format!("--shard {s}: expected i/N with 0 <= i < N (0-based, as SLURM_ARRAY_TASK_ID)");
        let (i, n) = s.split_once('/').ok_or_else(err)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| err())?,
            n.trim().parse().map_err(|_| err())?,
        );
        if count == 0 || index >= count {
            return Err(err());
        }
        Ok(Shard { index, count })
    }

    /// Whether this is the whole job.
    pub fn is_all(&self) -> bool {
        self.count == 1
    }

    /// The units of `total` this shard runs.
    pub fn units(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count).collect()
    }
}

/// A job's identity: what `merge` checks partials against and what the report is
/// written from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobMeta {
    /// "eval", "demo" or a study name.
    pub kind: String,
    /// Units in the whole job.
    pub units: usize,
    /// The CSV header of `results.csv` (first column "unit").
    pub header: Vec<String>,
    /// Everything the report needs: the job's parameters and cell descriptions.
    pub spec: serde_json::Value,
}

/// Something that runs unit by unit.
pub trait Job: Sync {
    /// The job's identity.
    fn meta(&self) -> JobMeta;
    /// The records of unit `u` (each without the leading unit field).
    fn run_unit(&self, u: usize) -> Result<Vec<Vec<String>>, String>;
    /// Whether units may run in parallel (a timing job measures one at a time).
    fn parallel(&self) -> bool {
        true
    }
}

/// Runs `shard` of `job` in parallel (the records come out in unit order, whatever
/// the thread count) and returns the CSV lines, each starting with its unit.
pub fn run_lines(job: &dyn Job, shard: Shard, progress: bool) -> Result<Vec<String>, String> {
    let meta = job.meta();
    let units = shard.units(meta.units);
    let bar = host_gen::io::progress::bar(progress, units.len() as u64, &meta.kind);
    let one = |&u: &usize| {
        let r = job.run_unit(u).map(|recs| {
            recs.into_iter()
                .map(|r| format!("{u},{}", r.join(",")))
                .collect::<Vec<_>>()
        });
        bar.inc(1);
        r
    };
    let out: Vec<Result<Vec<String>, String>> = if job.parallel() {
        units.par_iter().map(one).collect()
    } else {
        units.iter().map(one).collect()
    };
    bar.finish_and_clear();
    let mut lines = Vec::new();
    for r in out {
        lines.extend(r?);
    }
    Ok(lines)
}

/// The CSV text of a complete job.
pub fn csv_text(meta: &JobMeta, lines: &[String]) -> String {
    let mut s = meta.header.join(",");
    s.push('\n');
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

/// What a finished (or merged) job wrote.
#[derive(Debug)]
pub struct Finished {
    /// The job.
    pub meta: JobMeta,
    /// `results.csv` text.
    pub csv: String,
}

/// Runs `job` into `out`: the whole job writes `results.csv` and returns it for the
/// report; a shard writes its partial and `job.json` and returns `None`.
pub fn run(job: &dyn Job, shard: Shard, out: &Path, progress: bool) -> Result<Option<Finished>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let meta = job.meta();
    let lines = run_lines(job, shard, progress)?;
    let meta_json = serde_json::to_string_pretty(&meta).map_err(|e| e.to_string())?;
    write_atomic(&out.join("job.json"), meta_json.as_bytes()).map_err(|e| e.to_string())?;
    if shard.is_all() {
        let csv = csv_text(&meta, &lines);
        write_atomic(&out.join("results.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
        Ok(Some(Finished { meta, csv }))
    } else {
        let name = format!("partial-{}-of-{}.csv", shard.index, shard.count);
        write_atomic(&out.join(name), csv_text(&meta, &lines).as_bytes()).map_err(|e| e.to_string())?;
        Ok(None)
    }
}

/// Merges the partials found in `inputs` (directories or partial files) into `out`.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<Finished, String> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("partial-") && n.ends_with(".csv"))
                })
                .collect();
            v.sort();
            files.extend(v);
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err("merge: no partial-*.csv files found".into());
    }
    let mut meta: Option<JobMeta> = None;
    let mut by_unit: BTreeMap<usize, Vec<String>> = BTreeMap::new();
    let mut seen_from: BTreeMap<usize, PathBuf> = BTreeMap::new();
    for f in &files {
        let dir = f.parent().unwrap_or(Path::new("."));
        let mj = dir.join("job.json");
        let m: JobMeta = serde_json::from_slice(&std::fs::read(&mj).map_err(|e| format!("{}: {e}", mj.display()))?)
            .map_err(|e| format!("{}: not a job description: {e}", mj.display()))?;
        match &meta {
            None => meta = Some(m.clone()),
            Some(m0) if *m0 != m => {
                return Err(format!(
                    "{}: from a different job than {}",
                    f.display(),
                    files[0].display()
                ));
            }
            _ => {}
        }
        let text = std::fs::read_to_string(f).map_err(|e| format!("{}: {e}", f.display()))?;
        let mut lines = text.lines();
        if lines.next() != Some(m.header.join(",").as_str()) {
            return Err(format!("{}: header does not match job.json", f.display()));
        }
        let mut units_here: BTreeMap<usize, Vec<String>> = BTreeMap::new();
        for (n, l) in lines.enumerate() {
            let u: usize = l
                .split(',')
                .next()
                .and_then(|x| x.parse().ok())
                .filter(|&u| u < m.units)
                .ok_or_else(|| format!("{}: line {}: bad unit field", f.display(), n + 2))?;
            units_here.entry(u).or_default().push(l.to_string());
        }
        for (u, ls) in units_here {
            if let Some(prev) = seen_from.insert(u, f.clone()) {
                return Err(format!("unit {u} is in both {} and {}", prev.display(), f.display()));
            }
            by_unit.insert(u, ls);
        }
    }
    let meta = meta.ok_or("merge: nothing to merge")?;
    // A unit may legitimately have no records only if the job says so; here every
    // unit writes at least one record, so a missing unit is a missing shard.
    if let Some(missing) = (0..meta.units).find(|u| !by_unit.contains_key(u)) {
        return Err(format!(
            "merge: unit {missing} of {} is missing (a shard did not finish?)",
            meta.units
        ));
    }
    let lines: Vec<String> = by_unit.into_values().flatten().collect();
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let csv = csv_text(&meta, &lines);
    write_atomic(&out.join("results.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    let meta_json = serde_json::to_string_pretty(&meta).map_err(|e| e.to_string())?;
    write_atomic(&out.join("job.json"), meta_json.as_bytes()).map_err(|e| e.to_string())?;
    Ok(Finished { meta, csv })
}

/// Parses `results.csv` text into records (without the unit field) and unit indices.
pub fn records(csv: &str) -> Vec<(usize, Vec<String>)> {
    csv.lines()
        .skip(1)
        .filter_map(|l| {
            let mut it = l.split(',');
            let u = it.next()?.parse().ok()?;
            Some((u, it.map(str::to_string).collect()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Squares;
    impl Job for Squares {
        fn meta(&self) -> JobMeta {
            JobMeta {
                kind: "squares".into(),
                units: 10,
                header: vec!["unit".into(), "k".into(), "v".into()],
                spec: serde_json::json!({}),
            }
        }
        fn run_unit(&self, u: usize) -> Result<Vec<Vec<String>>, String> {
            Ok((0..u % 3 + 1)
                .map(|k| vec![k.to_string(), (u * u + k).to_string()])
                .collect())
        }
    }

    #[test]
    fn shards_merge_to_the_whole() {
        let base = std::env::temp_dir().join(format!("fs-job-{}", std::process::id()));
        let whole = run(&Squares, Shard::ALL, &base.join("whole"), false).unwrap().unwrap();
        let mut dirs = Vec::new();
        for i in 0..3 {
            let d = base.join(format!("s{i}"));
            assert!(
                run(&Squares, Shard { index: i, count: 3 }, &d, false)
                    .unwrap()
                    .is_none()
            );
            dirs.push(d);
        }
        let merged = merge(&dirs, &base.join("merged")).unwrap();
        assert_eq!(merged.csv, whole.csv);
        // A missing shard is an error, and so is a shard given twice.
        assert!(merge(&dirs[..2], &base.join("m2")).unwrap_err().contains("missing"));
        let twice = [
            dirs[0].clone(),
            dirs[0].join("partial-0-of-3.csv"),
            dirs[1].clone(),
            dirs[2].clone(),
        ];
        assert!(merge(&twice, &base.join("m3")).unwrap_err().contains("in both"));
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn shard_parsing() {
        assert_eq!(Shard::parse("0/1").unwrap(), Shard::ALL);
        assert!(Shard::parse("1/0").is_err() && Shard::parse("x").is_err() && Shard::parse("-1/2").is_err());
        assert_eq!(Shard { index: 1, count: 3 }.units(7), vec![1, 4]);
    }
}
