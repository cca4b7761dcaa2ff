//! The study's experiments, one module each, behind one trait ([`Study`]) and one
//! registry ([`STUDIES`]); `firmware-sim study NAME`, `demo`, `merge` and `report`
//! all resolve a study through [`get`] by its [`Kind`].
//!
//! A study owns its plan (which packs, test sets and cells, at the default size and
//! with `--full`), its records (eval decisions, or its own job's), its figures and
//! its report section. What they share sits below: the eval protocol
//! ([`crate::eval`]), plan building blocks ([`crate::plan`]), jobs and shards
//! ([`crate::job`]), the eval report ([`crate::report`]), [`crate::plot`] and
//! [`crate::stats`].

pub mod anova;
pub mod baseline;
pub mod cad_templates;
pub mod correlation;
pub mod demo;
pub mod gap;
pub mod prediction;
pub mod qpe;
pub mod sources;
pub mod speckle;
pub mod study;
pub mod timing;

pub use study::{Planned, Study};

use std::path::Path;

use host_gen::io::atomic::write_atomic;
use host_gen::source::TargetModel;

use crate::error::Result;
use crate::eval::EvalJob;
use crate::job::{self, Finished, Kind, RunInfo, Shard};
use crate::plan::{Plan, StudyOptions};

/// Every study, in the order of the study's chapters.
pub static STUDIES: [&dyn Study; 9] = [
    &baseline::Baseline,
    &speckle::Speckle,
    &qpe::Qpe,
    &correlation::Correlation,
    &prediction::Prediction,
    &cad_templates::CadTemplates,
    &timing::Timing,
    &anova::Anova,
    &demo::Demo,
];

/// The study of `kind` (`None` for [`Kind::Eval`], which is not a study).
pub fn get(kind: Kind) -> Option<&'static dyn Study> {
    STUDIES.iter().copied().find(|s| s.kind() == kind)
}

/// Runs `shard` of `study` on `targets` into `out`: a whole run writes its report,
/// a shard its partial (and says how to merge). `info` is recorded in job.json with
/// the SHA-256 of every pack the plan builds added.
#[allow(clippy::too_many_arguments)]
pub fn run(
    study: &dyn Study,
    targets: &[TargetModel],
    o: &StudyOptions,
    shard: Shard,
    out: &Path,
    json: bool,
    info: Option<&RunInfo>,
) -> Result<()> {
    let fin = match study.plan(targets, o)? {
        Planned::Eval(plan) => run_eval(study.kind(), targets, &plan, shard, out, info)?,
        Planned::Job(j) => j.run_into(shard, out, true, info)?,
    };
    finish(fin.as_ref(), shard, out, json)
}

/// Runs `shard` of the eval `plan` as a job of `kind` into `out`, recording `info`
/// with the SHA-256 of each of the plan's packs added.
pub fn run_eval(
    kind: Kind,
    targets: &[TargetModel],
    plan: &Plan,
    shard: Shard,
    out: &Path,
    info: Option<&RunInfo>,
) -> Result<Option<Finished>> {
    run_eval_with_confusers(kind, targets, &[], plan, shard, out, info)
}

/// [`run_eval`] with confuser test images (meshes not in the packs) after the
/// library's.
pub fn run_eval_with_confusers(
    kind: Kind,
    targets: &[TargetModel],
    confusers: &[TargetModel],
    plan: &Plan,
    shard: Shard,
    out: &Path,
    info: Option<&RunInfo>,
) -> Result<Option<Finished>> {
    let info = info.map(|i| {
        let mut i = i.clone();
        for p in &plan.packs {
            if !i.packs.iter().any(|d| d.label == p.label) {
                i.packs.push(job::PackDigest {
                    label: p.label.clone(),
                    sha256: host_gen::provenance::sha256_hex(&p.bytes),
                });
            }
        }
        i
    });
    if plan.save_packs {
        job::create_out_dir(out)?;
        for p in &plan.packs {
            write_atomic(&out.join(format!("{}.atrpack", p.label)), &p.bytes)?;
            eprintln!("  {}.atrpack: {} bytes", p.label, p.bytes.len());
        }
    }
    let job = EvalJob::new(
        kind,
        targets,
        confusers,
        &plan.packs,
        plan.tests.clone(),
        plan.cells.clone(),
        plan.runs,
        plan.seed,
        &plan.size,
    )?;
    job::run_with(&job, shard, out, true, info.as_ref())
}

/// After a run: the report of a whole run, or for a shard how to merge.
pub fn finish(fin: Option<&Finished>, shard: Shard, out: &Path, json: bool) -> Result<()> {
    match fin {
        None => {
            eprintln!(
                "{}: wrote shard {}/{}; run `firmware-sim merge` when all shards are done",
                out.display(),
                shard.index,
                shard.count
            );
            // `--json` prints one object on stdout for a shard too: what it wrote.
            if json {
                let v = serde_json::json!({
                    "shard": { "index": shard.index, "count": shard.count },
                    "partial": out.join(shard.partial_name()),
                    "job": out.join("job.json"),
                });
                crate::error::print_stdout(v)?;
            }
            Ok(())
        }
        Some(fin) => report(out, fin, json),
    }
}

/// The check of the records of the job `meta` (read from `job_json`), through its
/// study ([`Study::unit_check`]; an eval job's for `firmware-sim eval`).
pub fn unit_check(meta: &job::JobMeta, job_json: &Path) -> Result<Box<dyn job::UnitCheck>> {
    match get(meta.kind) {
        Some(study) => study.unit_check(meta, job_json),
        None => Ok(Box::new(crate::eval::EvalCheck::from_meta(meta, job_json)?)),
    }
}

/// Writes the report of any finished job into `out`, through its study (or the
/// plain eval report for `firmware-sim eval`), after checking its results.csv
/// against its job.json ([`unit_check`], [`Finished::check`]): a record missing,
/// repeated or out of range is an error naming the file and line, and no report
/// file is written.
/// A run with provenance (`job.json` key `run`) gets it appended to `report.md`.
/// The plots are drawn with the job's y range: this sets
/// [`crate::plot::set_unit_axes_full`] to [`crate::job::JobMeta::y01`].
pub fn report(out: &Path, fin: &Finished, json: bool) -> Result<()> {
    fin.check(&*unit_check(&fin.meta, &fin.dir.join("job.json"))?)?;
    crate::plot::set_unit_axes_full(fin.meta.y01);
    match get(fin.meta.kind) {
        Some(study) => study.report(out, fin, json)?,
        None => crate::report::eval_report(out, fin, crate::report::EVAL_TITLE, crate::report::EVAL_NOTES, json)?,
    }
    match &fin.meta.run {
        Some(info) if out.join("report.md").is_file() => crate::report::eval::append_report(out, &info.markdown()),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn every_study_kind_is_registered_once() {
        for &k in Kind::value_variants() {
            assert_eq!(STUDIES.iter().filter(|s| s.kind() == k).count(), 1, "{k:?}");
        }
        assert!(get(Kind::Eval).is_none());
        assert_eq!(STUDIES.len(), Kind::value_variants().len());
    }
}
