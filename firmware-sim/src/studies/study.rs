//! The trait every study implements, and what its plan is.

use std::path::Path;

use host_gen::source::TargetModel;

use crate::error::Result;
use crate::job::{AnyJob, Finished, JobMeta, Kind, UnitCheck};
use crate::plan::{Plan, StudyOptions};

/// What a study runs.
pub enum Planned<'a> {
    /// An eval job (packs x test sets x cells).
    Eval(Plan),
    /// A job of the study's own (its own records and spec).
    Job(Box<dyn AnyJob + 'a>),
}

/// One of the study's experiments.
pub trait Study: Sync {
    /// Its identity (in job.json and on the command line).
    fn kind(&self) -> Kind;
    /// Its name on the command line.
    fn name(&self) -> &'static str {
        self.kind().name()
    }
    /// The report's title.
    fn title(&self) -> &'static str;
    /// The report's one-paragraph description of what ran.
    fn notes(&self) -> &'static str;
    /// The job for `targets` under `o`.
    fn plan<'a>(&self, targets: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>>;
    /// The check of its records ([`UnitCheck`]) for the job `meta`, read from
    /// `job_json`: what `merge` checks each partial with and `report` results.csv,
    /// before writing anything. The default is the eval job's
    /// ([`crate::eval::EvalCheck`]).
    fn unit_check(&self, meta: &JobMeta, job_json: &Path) -> Result<Box<dyn UnitCheck>> {
        Ok(Box::new(crate::eval::EvalCheck::from_meta(meta, job_json)?))
    }
    /// Writes the report of a finished run into `out` and prints its headline
    /// figures (stderr, or one JSON object on stdout with `json`). The default is
    /// the eval report.
    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        crate::report::eval_report(out, fin, self.title(), self.notes(), json)
    }
}
