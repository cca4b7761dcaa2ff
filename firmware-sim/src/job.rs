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
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::record::{self, Record};

/// Which job wrote a run: `eval` or one of the studies. It is the job's identity in
/// `job.json`, and what `merge` and `report` resolve the report through.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// `firmware-sim eval`: the study's protocol on one pack.
    #[value(skip)]
    Eval,
    /// F1 against pose error for QMSE and MPM over nQ x bin size, SAL and SAR (Figs 4.2-4.3).
    Baseline,
    /// The speckle-averaging sweep (Figs 4.8-4.10).
    Speckle,
    /// The quadratic-phase-error sweep (Figs 4.12-4.13).
    Qpe,
    /// IG / SAL Pearson per look and rank-vector Spearman (Sections 4.2.3-4.2.5).
    Correlation,
    /// Train and test on IG against train and test on SAL (Section 4.3).
    Prediction,
    /// Train on IG, test on SAL, against train and test on SAL (Section 4.4).
    CadTemplates,
    /// IG against SAL collection time for a 180-look sweep (Table 4.4).
    Timing,
    /// The factor ANOVA of Appendix A over a SAL factorial.
    Anova,
    /// The main job: IG templates of the built-in targets against simulated SAL images.
    Demo,
}

impl Kind {
    /// The name written in job.json and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Eval => "eval",
            Kind::Baseline => "baseline",
            Kind::Speckle => "speckle",
            Kind::Qpe => "qpe",
            Kind::Correlation => "correlation",
            Kind::Prediction => "prediction",
            Kind::CadTemplates => "cad-templates",
            Kind::Timing => "timing",
            Kind::Anova => "anova",
            Kind::Demo => "demo",
        }
    }
}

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
    pub fn parse(s: &str) -> Result<Shard> {
        let err = || Error::BadShard(s.to_string());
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

    /// `--shard` if given, else the whole job.
    pub fn from_arg(arg: Option<&str>) -> Result<Shard> {
        arg.map(Shard::parse).transpose().map(|s| s.unwrap_or(Shard::ALL))
    }

    /// Whether this is the whole job.
    pub fn is_all(&self) -> bool {
        self.count == 1
    }

    /// The file a shard's records go to, `partial-i-of-N.csv` (`merge` reads it).
    pub fn partial_name(&self) -> String {
        format!("partial-{}-of-{}.csv", self.index, self.count)
    }

    /// The shard whose [`Shard::partial_name`] is `name`, if it is one (`i < N`).
    ///
    /// ```
    /// use firmware_sim::job::Shard;
    /// let s = Shard { index: 2, count: 4 };
    /// assert_eq!(Shard::from_partial_name(&s.partial_name()), Some(s));
    /// assert_eq!(Shard::from_partial_name("partial-4-of-4.csv"), None);
    /// ```
    pub fn from_partial_name(name: &str) -> Option<Shard> {
        let (i, n) = name
            .strip_prefix("partial-")?
            .strip_suffix(".csv")?
            .split_once("-of-")?;
        let (index, count) = (i.parse().ok()?, n.parse().ok()?);
        (index < count).then_some(Shard { index, count })
    }

    /// The units of `total` this shard runs.
    pub fn units(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count).collect()
    }
}

/// A run's provenance, written into `job.json` (key `run`) and `report.md`: the
/// build, the command line, the source parameters, the SHA-256 of every pack and
/// each test class's mesh. All but the command line (which holds `--shard`) is part
/// of the job's identity ([`JobMeta::identity`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The program that ran.
    pub build: host_gen::provenance::Build,
    /// The command line, argument by argument.
    pub command_line: Vec<String>,
    /// The command's parameters (source, elevation, SA, QPE, ...), by name.
    pub params: serde_json::Map<String, serde_json::Value>,
    /// Every pack used: label and SHA-256 of its bytes.
    pub packs: Vec<PackDigest>,
    /// Where each test class's mesh came from.
    pub classes: Vec<host_gen::provenance::ClassRecord>,
    /// `--force`: an output folder holding another job's files is emptied of them
    /// first instead of refused (not written).
    #[serde(skip)]
    pub force: bool,
}

/// A pack's label and the SHA-256 of its bytes.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PackDigest {
    /// The pack's label (file name or the label a study gave it).
    pub label: String,
    /// SHA-256 of the pack's bytes, lowercase hex.
    pub sha256: String,
}

impl RunInfo {
    /// This build of firmware-sim run with this process's command line, `params`,
    /// `packs` (label, bytes) and test `classes`.
    pub fn new(
        params: serde_json::Map<String, serde_json::Value>,
        packs: &[(String, &[u8])],
        classes: Vec<host_gen::provenance::ClassRecord>,
        force: bool,
    ) -> RunInfo {
        RunInfo {
            build: host_gen::provenance::Build::current("firmware-sim", env!("CARGO_PKG_VERSION")),
            command_line: host_gen::provenance::command_line(),
            params,
            packs: packs
                .iter()
                .map(|(label, bytes)| PackDigest {
                    label: label.clone(),
                    sha256: host_gen::provenance::sha256_hex(bytes),
                })
                .collect(),
            classes,
            force,
        }
    }

    /// The provenance section of `report.md`.
    pub fn markdown(&self) -> String {
        use std::fmt::Write as _;
        let mut md = String::from("\n## Provenance\n\n");
        let _ = writeln!(md, "- build: {}", self.build.describe());
        let _ = writeln!(md, "- command line: `{}`", self.command_line.join(" "));
        for (k, v) in &self.params {
            let _ = writeln!(md, "- {k}: {v}");
        }
        for p in &self.packs {
            let _ = writeln!(md, "- pack {}: SHA-256 {}", p.label, p.sha256);
        }
        for c in &self.classes {
            let text = match &c.mesh {
                host_gen::provenance::MeshOrigin::Builtin {
                    target,
                    generator_version,
                } => format!("built-in target {target} (generator version {generator_version})"),
                host_gen::provenance::MeshOrigin::File {
                    file,
                    sha256,
                    units,
                    up,
                    forward,
                    scale,
                } => format!("{file} (SHA-256 {sha256}; units={units}, up={up}, forward={forward}, scale={scale})"),
            };
            let _ = writeln!(md, "- class {}: {text}", c.name);
        }
        md
    }
}

/// A job's identity, as written to `job.json`: what `merge` checks partials against
/// and what the report is written from. `S` is the job's typed spec; `merge` and
/// `report` read it as a JSON value and each report parses its own spec type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobMeta<S = serde_json::Value> {
    /// Which job.
    pub kind: Kind,
    /// Units in the whole job.
    pub units: usize,
    /// The CSV header of `results.csv` (first column "unit", then the record's fields).
    pub header: Vec<String>,
    /// Everything the report needs: the job's parameters and cell descriptions.
    pub spec: S,
    /// The plots' F1 and Pearson axes span 0-1 (`firmware-sim --y01`) instead of
    /// fitting the data: recorded by the run, so that `merge` and `report` draw with
    /// the same y range ([`crate::studies::report`]). False in a job.json from before
    /// it was recorded. It changes no result, so it is not part of
    /// [`JobMeta::spec_identity`] (a rerun with `--y01` redraws the same job), but
    /// shards merged together must agree on it ([`JobMeta::identity`]).
    #[serde(default)]
    pub y01: bool,
    /// The run's provenance (absent in a job.json from before provenance, or from a
    /// job run through the library without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunInfo>,
}

impl<S> JobMeta<S> {
    /// The identity of a job of `kind` with `units` units writing records `R`.
    pub fn new<R: Record>(kind: Kind, units: usize, spec: S) -> Self {
        JobMeta {
            kind,
            units,
            header: header::<R>(),
            spec,
            y01: false,
            run: None,
        }
    }
}

impl<S: Serialize> JobMeta<S> {
    /// The job's identity as JSON: everything but the command line (the only part
    /// that differs between the shards of one job). `merge` compares it.
    pub fn identity(&self) -> serde_json::Value {
        self.identity_without(&["command_line"])
    }

    /// The job's spec as JSON: its identity without the build either, so that a
    /// rerun of the same job by a newer build counts as the same job (it writes the
    /// same files). [`claim_out_dir`] compares it.
    pub fn spec_identity(&self) -> serde_json::Value {
        let mut v = self.identity_without(&["command_line", "build"]);
        if let Some(top) = v.as_object_mut() {
            top.remove("y01");
        }
        v
    }

    /// The JSON of the job without the `run` keys `keys`.
    fn identity_without(&self, keys: &[&str]) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let Some(run) = v.get_mut("run").and_then(|r| r.as_object_mut()) {
            for k in keys {
                run.remove(*k);
            }
        }
        v
    }

    /// SHA-256 of [`JobMeta::identity`] (serde_json orders object keys, so the same
    /// job always has the same fingerprint).
    pub fn fingerprint(&self) -> String {
        host_gen::provenance::sha256_hex(self.identity().to_string().as_bytes())
    }
}

/// Where two JSON values differ, as `path: a vs b` lines (at most `max`).
pub fn json_differences(a: &serde_json::Value, b: &serde_json::Value, max: usize) -> Vec<String> {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, path: &str, out: &mut Vec<String>, max: usize) {
        use serde_json::Value;
        if out.len() >= max || a == b {
            return;
        }
        let join = |k: &str| {
            if path.is_empty() {
                k.to_string()
            } else {
                format!("{path}.{k}")
            }
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let n = Value::Null;
                    walk(x.get(k).unwrap_or(&n), y.get(k).unwrap_or(&n), &join(k), out, max);
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    walk(p, q, &join(&i.to_string()), out, max);
                }
            }
            _ => {
                let short = |v: &Value| {
                    let t = v.to_string();
                    if t.len() > 60 {
                        format!("{}..", &t[..t.floor_char_boundary(60)])
                    } else {
                        t
                    }
                };
                out.push(format!(
                    "{}: {} vs {}",
                    if path.is_empty() { "(root)" } else { path },
                    short(a),
                    short(b)
                ));
            }
        }
    }
    let mut out = Vec::new();
    walk(a, b, "", &mut out, max);
    out
}

/// The file extensions of the outputs a job writes into its folder (results, partials,
/// summaries, job.json, plots, report): what `--force` removes.
pub const OUTPUT_EXTENSIONS: [&str; 5] = ["csv", "json", "png", "svg", "md"];

/// Checks that `out` holds no other job's outputs: a `job.json` there must have the
/// spec of `meta` ([`JobMeta::spec_identity`]: a rerun of the same job, by this or
/// another build, or another shard of it, is fine and overwrites the same files),
/// and a folder with no `job.json` must be empty but for `*.atrpack` files (the
/// packs a study saves before its run): anything else there is not a run of this
/// job, and is named. With `force`, another job's outputs (the top-level `*.csv`,
/// `*.json`, `*.png`, `*.svg`, `*.md` files) are removed first, so that no stale plot
/// survives. `out` need not exist; a file at `out` is an error ([`check_out_dir`]).
pub fn claim_out_dir<S: Serialize>(out: &Path, meta: &JobMeta<S>, force: bool) -> Result<()> {
    check_out_dir(out)?;
    let path = out.join("job.json");
    let diff = match std::fs::read_to_string(&path) {
        Ok(text) => match serde_json::from_str::<JobMeta>(&text) {
            Ok(theirs) => json_differences(&theirs.spec_identity(), &meta.spec_identity(), 3),
            Err(e) => vec![format!("unreadable job.json ({e})")],
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let others = foreign_entries(out)?;
            if others.is_empty() {
                return Ok(());
            }
            vec![format!("no job.json, but {}", name_list(&others))]
        }
        Err(e) => vec![format!("unreadable job.json ({e})")],
    };
    if diff.is_empty() {
        return Ok(());
    }
    if !force {
        return Err(Error::Usage(format!(
            "{}: holds the outputs of another job ({}); use another --out, or --force to remove them",
            out.display(),
            diff.join("; ")
        )));
    }
    let entries = std::fs::read_dir(out).map_err(Error::io(out))?;
    let mut removed = 0;
    for e in entries.flatten() {
        let p = e.path();
        let ours = p
            .extension()
            .and_then(|x| x.to_str())
            .is_some_and(|x| OUTPUT_EXTENSIONS.contains(&x));
        if ours && p.is_file() {
            std::fs::remove_file(&p).map_err(Error::io(&p))?;
            removed += 1;
        }
    }
    eprintln!(
        "{}: --force: removed {removed} outputs of another job ({})",
        out.display(),
        diff.join("; ")
    );
    Ok(())
}

/// The entries of `out` (sorted names) that are not `*.atrpack` files; none when
/// `out` does not exist.
fn foreign_entries(out: &Path) -> Result<Vec<String>> {
    let entries = match std::fs::read_dir(out) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(Error::io(out)(e)),
    };
    let mut names: Vec<String> = entries
        .flatten()
        .filter(|e| {
            let pack = e.path().extension().is_some_and(|x| x == "atrpack");
            !(pack && e.file_type().is_ok_and(|t| t.is_file()))
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    Ok(names)
}

/// `n entries (a, b, c, ..)`: at most 5 names.
fn name_list(names: &[String]) -> String {
    let mut shown: Vec<String> = names.iter().take(5).map(|n| format!("{n:?}")).collect();
    if names.len() > 5 {
        shown.push(format!("and {} more", names.len() - 5));
    }
    format!(
        "{} entr{} ({})",
        names.len(),
        if names.len() == 1 { "y" } else { "ies" },
        shown.join(", ")
    )
}

/// An output folder's first check: `out` is a folder or nothing yet, not a file
/// (which `create_dir_all` reports as "File exists").
pub fn check_out_dir(out: &Path) -> Result<()> {
    match std::fs::metadata(out) {
        Ok(m) if !m.is_dir() => Err(Error::Usage(format!("{}: is a file, not a folder", out.display()))),
        _ => Ok(()),
    }
}

/// Creates the output folder `out` (and its parents); a file at `out` is named as
/// one ([`check_out_dir`]).
pub fn create_out_dir(out: &Path) -> Result<()> {
    check_out_dir(out)?;
    std::fs::create_dir_all(out).map_err(Error::io(out))
}

impl JobMeta {
    /// The spec as the job's own type.
    pub fn spec<S: DeserializeOwned>(&self, path: &Path) -> Result<S> {
        serde_json::from_value(self.spec.clone()).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The CSV header of a job writing records `R`.
pub fn header<R: Record>() -> Vec<String> {
    std::iter::once("unit")
        .chain(R::FIELDS.iter().copied())
        .map(str::to_string)
        .collect()
}

/// Something that runs unit by unit.
pub trait Job: Sync {
    /// One CSV record.
    type Record: Record;
    /// The job's typed spec (written to job.json).
    type Spec: Serialize + DeserializeOwned;
    /// The job's identity.
    fn meta(&self) -> JobMeta<Self::Spec>;
    /// The records of unit `u`.
    fn run_unit(&self, u: usize) -> Result<Vec<Self::Record>>;
    /// Whether units may run in parallel (a timing job measures one at a time).
    fn parallel(&self) -> bool {
        true
    }
}

/// Any [`Job`], whatever its record and spec types: what a study hands the runner.
pub trait AnyJob: Sync {
    /// [`run_with`] of this job.
    fn run_into(&self, shard: Shard, out: &Path, progress: bool, info: Option<&RunInfo>) -> Result<Option<Finished>>;
}

impl<J: Job> AnyJob for J {
    fn run_into(&self, shard: Shard, out: &Path, progress: bool, info: Option<&RunInfo>) -> Result<Option<Finished>> {
        run_with(self, shard, out, progress, info)
    }
}

/// One row of `results.csv`: the unit, then the record's fields.
pub type Row = Vec<String>;

/// Runs `shard` of `job` in parallel (the records come out in unit order, whatever
/// the thread count) and returns the CSV rows, each starting with its unit.
pub fn run_lines<J: Job>(job: &J, shard: Shard, progress: bool) -> Result<Vec<Row>> {
    let meta = job.meta();
    let units = shard.units(meta.units);
    let bar = host_gen::io::progress::bar(progress, units.len() as u64, meta.kind.name());
    let one = |&u: &usize| {
        let r = job.run_unit(u).map(|recs| {
            recs.into_iter()
                .map(|r| std::iter::once(u.to_string()).chain(r.fields()).collect())
                .collect::<Vec<Row>>()
        });
        bar.inc(1);
        r
    };
    let out: Vec<Result<Vec<Row>>> = if job.parallel() {
        units.par_iter().map(one).collect()
    } else {
        units.iter().map(one).collect()
    };
    bar.finish_and_clear();
    let mut rows = Vec::new();
    for r in out {
        rows.extend(r?);
    }
    Ok(rows)
}

/// The CSV text of a complete job (written by the `csv` crate, see
/// [`record::csv_string`]); `path` names the file in an error.
pub fn csv_text(header: &[String], rows: &[Row], path: &Path) -> Result<String> {
    record::csv_string(header, rows).map_err(|e| Error::Csv {
        path: path.to_path_buf(),
        line: 0,
        what: e.to_string(),
    })
}

/// What a finished (or merged) job wrote.
#[derive(Debug)]
pub struct Finished {
    /// The job (its spec as JSON; see [`JobMeta::spec`]).
    pub meta: JobMeta,
    /// `results.csv` text.
    pub csv: String,
    /// Where it was written.
    pub dir: PathBuf,
}

impl Finished {
    /// Reads a finished run's `job.json` and `results.csv` from `dir`.
    pub fn read(dir: &Path) -> Result<Finished> {
        let read = |f: &str| {
            let p = dir.join(f);
            std::fs::read_to_string(&p).map_err(Error::io(&p))
        };
        let path = dir.join("job.json");
        let meta: JobMeta = serde_json::from_str(&read("job.json")?).map_err(|source| Error::Json { path, source })?;
        Ok(Finished {
            meta,
            csv: read("results.csv")?,
            dir: dir.to_path_buf(),
        })
    }

    /// The job's spec as its own type.
    pub fn spec<S: DeserializeOwned>(&self) -> Result<S> {
        self.meta.spec(&self.dir.join("job.json"))
    }

    /// Turns the plots' 0-1 y range on ([`JobMeta::y01`]; `firmware-sim --y01
    /// report`) and records it in the run's job.json, so that the next `report`
    /// draws the same; nothing is written when it was on already.
    pub fn record_y01(&mut self) -> Result<()> {
        if !self.meta.y01 {
            self.meta.y01 = true;
            write_json(&self.dir.join("job.json"), &self.meta)?;
        }
        Ok(())
    }

    /// Checks `results.csv` against job.json before a report is written from it:
    /// [`checked_units`] with `check`, and every unit of the job there.
    pub fn check(&self, check: &dyn UnitCheck) -> Result<()> {
        let path = self.dir.join("results.csv");
        let units = checked_units(&self.csv, &path, &self.meta, check)?;
        match (0..self.meta.units).find(|u| !units.contains_key(u)) {
            Some(u) => Err(Error::Csv {
                path,
                line: 0,
                what: format!(
                    "unit {u} has no records ({} of the job's {} units are there, job.json)",
                    units.len(),
                    self.meta.units
                ),
            }),
            None => Ok(()),
        }
    }

    /// The records of `results.csv` with their units.
    pub fn records<R: Record>(&self) -> Result<Vec<(usize, R)>> {
        records(&self.csv, &self.dir.join("results.csv"))
    }
}

fn write_json<S: Serialize>(path: &Path, v: &S) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|source| Error::Json {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(write_atomic(path, text.as_bytes())?)
}

/// Runs `job` into `out`: the whole job writes `results.csv` and returns it for the
/// report; a shard writes its partial and `job.json` and returns `None`.
pub fn run<J: Job>(job: &J, shard: Shard, out: &Path, progress: bool) -> Result<Option<Finished>> {
    run_with(job, shard, out, progress, None)
}

/// [`run`] recording `info` in `job.json` (and so in the report), and the plots' y
/// range ([`JobMeta::y01`]: the job's own, or [`crate::plot::unit_axes_full`]). `out`
/// must not hold another job's outputs ([`claim_out_dir`], `info.force`).
pub fn run_with<J: Job>(
    job: &J,
    shard: Shard,
    out: &Path,
    progress: bool,
    info: Option<&RunInfo>,
) -> Result<Option<Finished>> {
    // A run that fails before it writes anything (a bad look or source parameter met
    // by the first image) takes back the folder it made: no empty folder is left.
    let made = !out.exists();
    let typed = job.meta();
    // job.json is written from the JSON value, exactly as `merge` writes it back.
    let meta = JobMeta {
        kind: typed.kind,
        units: typed.units,
        header: typed.header,
        spec: serde_json::to_value(&typed.spec).map_err(|source| Error::Json {
            path: out.join("job.json"),
            source,
        })?,
        y01: typed.y01 || crate::plot::unit_axes_full(),
        run: info.cloned(),
    };
    claim_out_dir(out, &meta, info.is_some_and(|i| i.force))?;
    create_out_dir(out)?;
    let rows = run_lines(job, shard, progress).inspect_err(|_| {
        if made {
            // Only an empty folder goes (`remove_dir` leaves any other).
            let _ = std::fs::remove_dir(out);
        }
    })?;
    write_json(&out.join("job.json"), &meta)?;
    let name = if shard.is_all() {
        "results.csv".to_string()
    } else {
        shard.partial_name()
    };
    let csv = csv_text(&meta.header, &rows, &out.join(&name))?;
    if shard.is_all() {
        write_atomic(&out.join(name), csv.as_bytes())?;
        Ok(Some(Finished {
            meta,
            csv,
            dir: out.to_path_buf(),
        }))
    } else {
        write_atomic(&out.join(name), csv.as_bytes())?;
        Ok(None)
    }
}

/// Merges the partials found in `inputs` (directories or partial files) into `out`,
/// checking each unit's rows for their count only ([`AnyRows`]); `firmware-sim merge`
/// checks them through the job's study ([`merge_with`], `crate::studies::unit_check`).
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<Finished> {
    merge_with(inputs, out, false, false, &|_, _| Ok(Box::new(AnyRows)))
}

/// How a job's [`UnitCheck`] is made from its job.json (read from the path given).
pub type Checker<'a> = dyn Fn(&JobMeta, &Path) -> Result<Box<dyn UnitCheck>> + 'a;

/// [`merge`]; partials must share one job identity ([`JobMeta::identity`]: all but
/// the command line, so the plots' y range too), and an error names what differs.
/// Every partial is read and checked first ([`checked_units`] with the check `checker`
/// makes from the first job.json: a unit short of a record, a record twice, a field
/// out of range is named with its partial and line), and every unit must be in
/// exactly one of them: nothing is written before all of that holds. `out` must
/// not hold another job's outputs unless `force` ([`claim_out_dir`]); results.csv
/// and job.json are written atomically, and a folder the merge made is removed
/// again when writing them fails. `y01` turns the 0-1 y range ([`JobMeta::y01`]) on
/// for the merged job (`firmware-sim --y01 merge`); its job.json records it.
pub fn merge_with(inputs: &[PathBuf], out: &Path, force: bool, y01: bool, checker: &Checker) -> Result<Finished> {
    let mut files = Vec::new();
    for p in inputs {
        // An input that is not there, or a folder without a partial (a shard that did
        // not run, a mistyped folder), is named rather than missed.
        if std::fs::metadata(p).map_err(Error::io(p))?.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(Error::io(p))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| is_partial(f))
                .collect();
            if v.is_empty() {
                return Err(Error::Merge(format!(
                    "{}: no partial-*.csv in it (not a shard's folder, or its shard did not finish)",
                    p.display()
                )));
            }
            v.sort();
            files.extend(v);
        } else if is_partial(p) {
            files.push(p.clone());
        } else {
            return Err(Error::Merge(format!(
                "{}: not a shard's folder or partial-*.csv",
                p.display()
            )));
        }
    }
    let Some(first) = files.first().cloned() else {
        return Err(Error::Merge("merge: no partial-*.csv files found".into()));
    };
    let mut meta: Option<JobMeta> = None;
    let mut check: Option<Box<dyn UnitCheck>> = None;
    let mut by_unit: BTreeMap<usize, Vec<Row>> = BTreeMap::new();
    let mut seen_from: BTreeMap<usize, PathBuf> = BTreeMap::new();
    for f in &files {
        // A bare file name's folder is the current one.
        let dir = f
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let mj = dir.join("job.json");
        let text = std::fs::read(&mj).map_err(Error::io(&mj))?;
        let m: JobMeta = serde_json::from_slice(&text).map_err(|source| Error::Json {
            path: mj.clone(),
            source,
        })?;
        match &meta {
            None => {
                check = Some(checker(&m, &mj)?);
                meta = Some(m.clone());
            }
            Some(m0) => {
                let diff = json_differences(&m0.identity(), &m.identity(), 3);
                if !diff.is_empty() {
                    return Err(Error::Merge(format!(
                        "{}: from a different job than {}: {}",
                        f.display(),
                        first.display(),
                        diff.join("; ")
                    )));
                }
            }
        }
        let text = std::fs::read_to_string(f).map_err(Error::io(f))?;
        let check = check
            .as_deref()
            .ok_or_else(|| Error::Merge("merge: no job to check against".into()))?;
        for (u, ls) in checked_units(&text, f, &m, check)? {
            if let Some(prev) = seen_from.insert(u, f.clone()) {
                return Err(Error::Merge(format!(
                    "unit {u} is in both {} and {}",
                    prev.display(),
                    f.display()
                )));
            }
            by_unit.insert(u, ls);
        }
    }
    let mut meta = meta.ok_or_else(|| Error::Merge("merge: nothing to merge".into()))?;
    meta.y01 |= y01;
    // A unit may legitimately have no records only if the job says so; here every
    // unit writes at least one record, so a missing unit is a missing shard.
    if let Some(missing) = (0..meta.units).find(|u| !by_unit.contains_key(u)) {
        return Err(Error::Merge(format!(
            "merge: unit {missing} of {} is missing (a shard did not finish?){}",
            meta.units,
            missing_shards(&files)
        )));
    }
    let rows: Vec<Row> = by_unit.into_values().flatten().collect();
    claim_out_dir(out, &meta, force)?;
    let csv = csv_text(&meta.header, &rows, &out.join("results.csv"))?;
    let made = !out.exists();
    create_out_dir(out)?;
    let written = write_atomic(&out.join("results.csv"), csv.as_bytes())
        .map_err(Error::from)
        .and_then(|()| write_json(&out.join("job.json"), &meta));
    if let Err(e) = written {
        if made {
            let _ = std::fs::remove_dir_all(out);
        }
        return Err(e);
    }
    Ok(Finished {
        meta,
        csv,
        dir: out.to_path_buf(),
    })
}

/// What the records of one unit must be: `merge` checks each partial's units with
/// it, and `report` the units of results.csv, before anything is written
/// ([`checked_units`]). Any `Fn(unit, rows)` of the right type is one.
pub trait UnitCheck {
    /// Checks the rows of unit `u` (each with its 1-based line; the unit field
    /// first, then the record's). `Err` holds the line to blame (0: none) and what
    /// is wrong, without the unit (the caller prefixes it).
    fn check_unit(&self, u: usize, rows: &[record::CsvRow]) -> std::result::Result<(), (usize, String)>;
}

impl<F: Fn(usize, &[record::CsvRow]) -> std::result::Result<(), (usize, String)>> UnitCheck for F {
    fn check_unit(&self, u: usize, rows: &[record::CsvRow]) -> std::result::Result<(), (usize, String)> {
        self(u, rows)
    }
}

/// The check of a job with no rule for its units' records: any number of rows.
pub struct AnyRows;

impl UnitCheck for AnyRows {
    fn check_unit(&self, _: usize, _: &[record::CsvRow]) -> std::result::Result<(), (usize, String)> {
        Ok(())
    }
}

/// The check of a job whose every unit writes exactly `n` records `R`, each of
/// which must parse.
pub fn fixed_count<R: Record>(n: usize) -> impl UnitCheck {
    move |_: usize, rows: &[record::CsvRow]| {
        for (line, fields) in rows {
            let rest: Vec<&str> = fields.iter().skip(1).map(String::as_str).collect();
            R::parse_fields(&rest).map_err(|e| (*line, e.to_string()))?;
        }
        match rows.get(n) {
            Some((line, _)) => Err((*line, format!("a record too many: a unit holds {n} (a line repeated?)"))),
            None if rows.len() < n => Err((0, format!("{} records, a unit holds {n}", rows.len()))),
            None => Ok(()),
        }
    }
}

/// The rows of a results.csv or partial (`text`, read from `path`) of the job
/// `meta`, by unit: the header must be job.json's, every row's unit one of the
/// job's, and each unit's rows must pass `check`. Every error names `path` and the
/// line; nothing is written.
pub fn checked_units(
    text: &str,
    path: &Path,
    meta: &JobMeta,
    check: &dyn UnitCheck,
) -> Result<BTreeMap<usize, Vec<Row>>> {
    let bad = |line: usize, what: String| Error::Csv {
        path: path.to_path_buf(),
        line,
        what,
    };
    let (header, rows) = record::read_csv(text).map_err(|(line, e)| bad(line, e.to_string()))?;
    if header != meta.header {
        return Err(bad(
            1,
            format!("header does not match job.json's {:?}", meta.header.join(",")),
        ));
    }
    let mut by_unit: BTreeMap<usize, Vec<record::CsvRow>> = BTreeMap::new();
    for (line, row) in rows {
        let text = row.first().map_or("", String::as_str);
        let u = text.parse::<usize>().ok().filter(|&u| u < meta.units).ok_or_else(|| {
            bad(
                line,
                format!("unit {text:?}: not a unit of the job (0..{}, job.json)", meta.units),
            )
        })?;
        if row.len() != header.len() {
            return Err(bad(
                line,
                format!("unit {u}: {} fields, the header has {}", row.len(), header.len()),
            ));
        }
        by_unit.entry(u).or_default().push((line, row));
    }
    for (&u, rows) in &by_unit {
        check
            .check_unit(u, rows)
            .map_err(|(line, what)| bad(line, format!("unit {u}: {what}")))?;
    }
    Ok(by_unit
        .into_iter()
        .map(|(u, rows)| (u, rows.into_iter().map(|(_, r)| r).collect()))
        .collect())
}

/// Which shards of the job have no partial among `files`, when every partial is
/// named `partial-i-of-N.csv` with one `N`: "; no partial for shards 0, 3 (2 of 4)", so
/// that the array tasks to run again can be read off. Empty otherwise.
fn missing_shards(files: &[PathBuf]) -> String {
    let shard_of = |f: &PathBuf| Shard::from_partial_name(f.file_name()?.to_str()?);
    let Some(shards) = files.iter().map(shard_of).collect::<Option<Vec<_>>>() else {
        return String::new();
    };
    let Some(count) = shards.first().map(|s| s.count) else {
        return String::new();
    };
    if count > 1_000_000 || shards.iter().any(|s| s.count != count) {
        return String::new();
    }
    let mut have = vec![false; count];
    for s in &shards {
        have[s.index] = true;
    }
    let missing: Vec<usize> = (0..count).filter(|&i| !have[i]).collect();
    if missing.is_empty() {
        return String::new();
    }
    let mut listed: Vec<String> = missing.iter().take(20).map(usize::to_string).collect();
    if missing.len() > 20 {
        listed.push("...".into());
    }
    format!(
        "; no partial for shard{} {} ({} of {count})",
        if missing.len() == 1 { "" } else { "s" },
        listed.join(", "),
        missing.len()
    )
}

/// Whether `p` is named as a shard's partial, `partial-*.csv`.
fn is_partial(p: &Path) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with("partial-") && n.ends_with(".csv"))
}

/// Parses `results.csv` text (read from `path`, for messages) into records `R` and
/// their unit indices; the header must be `R`'s.
pub fn records<R: Record>(csv: &str, path: &Path) -> Result<Vec<(usize, R)>> {
    let bad = |line: usize, what: String| Error::Csv {
        path: path.to_path_buf(),
        line,
        what,
    };
    let (got, rows) = record::read_csv(csv).map_err(|(line, e)| bad(line, e.to_string()))?;
    let want = header::<R>();
    if got != want {
        return Err(bad(1, format!("header is not {:?}", want.join(","))));
    }
    rows.into_iter()
        .map(|(line, fields)| {
            let u = fields
                .first()
                .and_then(|f| f.parse().ok())
                .ok_or_else(|| bad(line, "bad unit field".into()))?;
            let rest: Vec<&str> = fields.iter().skip(1).map(String::as_str).collect();
            let r = R::parse_fields(&rest).map_err(|e| bad(line, e.to_string()))?;
            Ok((u, r))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::csv_record! {
        /// A test record.
        pub struct Sq {
            /// k
            pub k: usize,
            /// v
            pub v: usize,
        }
    }

    struct Squares;
    impl Job for Squares {
        type Record = Sq;
        type Spec = Vec<u32>;
        fn meta(&self) -> JobMeta<Vec<u32>> {
            JobMeta::new::<Sq>(Kind::Eval, 10, vec![1, 2])
        }
        fn run_unit(&self, u: usize) -> Result<Vec<Sq>> {
            Ok((0..u % 3 + 1).map(|k| Sq { k, v: u * u + k }).collect())
        }
    }

    #[test]
    fn shards_merge_to_the_whole() {
        let base = std::env::temp_dir().join(format!("fs-job-{}", std::process::id()));
        let whole = run(&Squares, Shard::ALL, &base.join("whole"), false).unwrap().unwrap();
        assert!(whole.csv.starts_with("unit,k,v\n0,0,0\n1,0,1\n1,1,2\n"));
        let recs: Vec<(usize, Sq)> = whole.records().unwrap();
        assert_eq!(recs[2], (1, Sq { k: 1, v: 2 }));
        assert_eq!(whole.spec::<Vec<u32>>().unwrap(), vec![1, 2]);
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
        assert!(
            merge(&dirs[..2], &base.join("m2"))
                .unwrap_err()
                .to_string()
                .contains("missing")
        );
        let twice = [
            dirs[0].clone(),
            dirs[0].join("partial-0-of-3.csv"),
            dirs[1].clone(),
            dirs[2].clone(),
        ];
        assert!(
            merge(&twice, &base.join("m3"))
                .unwrap_err()
                .to_string()
                .contains("in both")
        );
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn kind_names_agree_in_json_and_on_the_command_line() {
        use clap::ValueEnum;
        for &k in Kind::value_variants().iter().chain(&[Kind::Eval]) {
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()));
            if let Some(v) = k.to_possible_value() {
                assert_eq!(v.get_name(), k.name());
            }
        }
        assert!(Kind::from_str("eval", false).is_err());
    }

    #[test]
    fn shard_parsing() {
        assert_eq!(Shard::parse("0/1").unwrap(), Shard::ALL);
        assert!(Shard::parse("1/0").is_err() && Shard::parse("x").is_err() && Shard::parse("-1/2").is_err());
        assert_eq!(Shard { index: 1, count: 3 }.units(7), vec![1, 4]);
    }

    #[test]
    fn records_refuse_another_header_and_bad_fields() {
        let p = Path::new("r.csv");
        assert!(records::<Sq>("unit,k\n", p).unwrap_err().to_string().contains("header"));
        let e = records::<Sq>("unit,k,v\n0,1,x\n", p).unwrap_err().to_string();
        assert!(e.contains("r.csv: line 2: v: bad value"), "{e}");
    }
}
