//! `firmware-sim merge --out DIR [--force] PARTIAL..`: combine the shards of an eval or study
//! into exactly the results and report an unsharded run writes; `firmware-sim
//! report DIR`: rewrite a finished run's report.

use std::path::PathBuf;

use crate::error::Result;
use crate::job::Finished;

/// Arguments of `firmware-sim merge`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory for the merged results and report.
    #[arg(long)]
    pub out: PathBuf,
    /// Shard output directories (or partial-*.csv files).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Use an output directory that holds another job's outputs: remove them first.
    #[arg(long)]
    pub force: bool,
}

/// Runs the command. The report is drawn with the shards' y range (job.json `y01`),
/// or 0-1 when `y01` (`firmware-sim --y01 merge`). Every partial is checked through
/// the job's study before anything is written ([`crate::studies::unit_check`]); a
/// merge that fails takes back the output folder it made.
pub fn run(args: &Args, y01: bool) -> Result<()> {
    let made = !args.out.exists();
    crate::job::merge_with(&args.inputs, &args.out, args.force, y01, &crate::studies::unit_check)
        .and_then(|fin| crate::studies::report(&args.out, &fin, args.json))
        .inspect_err(|e| {
            // A merge that wrote its report and only failed to print it stays.
            if made && args.out.is_dir() && !matches!(e, crate::error::Error::Stdout(_)) {
                let _ = std::fs::remove_dir_all(&args.out);
            }
        })
}

/// Arguments of `firmware-sim report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A finished run's directory (results.csv and job.json).
    pub dir: PathBuf,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Rewrites the report of a finished run from its results.csv and job.json, with
/// the y range the run was drawn with (job.json `y01`); `y01` (`firmware-sim --y01
/// report`) turns the 0-1 range on and records it in job.json.
pub fn report(args: &ReportArgs, y01: bool) -> Result<()> {
    let mut fin = Finished::read(&args.dir)?;
    // Checked before job.json is touched (`--y01`) or any report file written.
    fin.check(&*crate::studies::unit_check(&fin.meta, &args.dir.join("job.json"))?)?;
    if y01 {
        fin.record_y01()?;
    }
    crate::studies::report(&args.dir, &fin, args.json)
}
