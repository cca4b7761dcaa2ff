//! `firmware-sim study NAME --out DIR [--full] [--runs R] [--seed S] [--shard i/N]`:
//! one of the study's experiments as a report (CSV, PNG plots, Markdown).

use std::path::PathBuf;

use crate::correlation::CorrelationJob;
use crate::eval::EvalJob;
use crate::job::Shard;
use crate::studies::{self, StudyOptions};
use crate::timing::TimingJob;

/// The studies.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StudyName {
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
}

/// Arguments of `firmware-sim study`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which study.
    #[arg(value_enum)]
    pub name: StudyName,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// The study's full factorial and 10 runs (hours on 2 cores; see --shard).
    #[arg(long)]
    pub full: bool,
    /// Override the number of seeded runs.
    #[arg(long)]
    pub runs: Option<usize>,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run shard i of N (0-based) and write a partial for `firmware-sim merge`.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The kind string of a study, as written in job.json.
pub fn kind(name: StudyName) -> &'static str {
    match name {
        StudyName::Baseline => "baseline",
        StudyName::Speckle => "speckle",
        StudyName::Qpe => "qpe",
        StudyName::Correlation => "correlation",
        StudyName::Prediction => "prediction",
        StudyName::CadTemplates => "cad-templates",
        StudyName::Timing => "timing",
        StudyName::Anova => "anova",
    }
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), String> {
    let shard = args
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()?
        .unwrap_or(Shard::ALL);
    let targets = super::builtin_targets()?;
    let o = StudyOptions {
        full: args.full,
        runs: args.runs,
        seed: args.seed,
        progress: true,
    };
    let k = kind(args.name);
    match args.name {
        StudyName::Correlation => {
            let (sa, step, size) = if args.full {
                (80, 4.0, "full (SA 80, az 0:4:356, 5 targets)")
            } else {
                (20, 8.0, "default (SA 20, az 0:8:352, 5 targets)")
            };
            let job = CorrelationJob::new(&targets, 17.0, step, sa, args.seed, size, true)?;
            crate::report::run_job(&job, shard, &args.out, args.json)
        }
        StudyName::Timing => {
            let job = TimingJob::new(&targets, 17.0, 2.0, if args.full { 5 } else { 3 });
            crate::report::run_job(&job, shard, &args.out, args.json)
        }
        _ => {
            let plan = match args.name {
                StudyName::Baseline => studies::baseline(&targets, &o)?,
                StudyName::Speckle => studies::speckle(&targets, &o)?,
                StudyName::Qpe => studies::qpe(&targets, &o)?,
                StudyName::Prediction => studies::domains(&targets, &o, false)?,
                StudyName::CadTemplates => studies::domains(&targets, &o, true)?,
                _ => studies::anova(&targets, &o)?,
            };
            let job = EvalJob::new(
                k,
                &targets,
                &plan.packs,
                plan.tests,
                plan.cells,
                plan.runs,
                args.seed,
                &plan.size,
            )?;
            crate::report::run_job(&job, shard, &args.out, args.json)
        }
    }
}
