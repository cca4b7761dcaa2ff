//! `firmware-sim merge --out DIR PARTIAL..`: combine the shards of an eval or study
//! into exactly the results and report an unsharded run writes.

use std::path::PathBuf;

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
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), String> {
    let fin = crate::job::merge(&args.inputs, &args.out)?;
    crate::report::finish(&args.out, &fin, args.json)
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

/// Rewrites the report of a finished run from its results.csv and job.json.
pub fn report(args: &ReportArgs) -> Result<(), String> {
    let read = |f: &str| {
        let p = args.dir.join(f);
        std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))
    };
    let meta: crate::job::JobMeta = serde_json::from_str(&read("job.json")?)
        .map_err(|e| format!("{}: {e}", args.dir.join("job.json").display()))?;
    let fin = crate::job::Finished {
        meta,
        csv: read("results.csv")?,
    };
    crate::report::finish(&args.dir, &fin, args.json)
}
