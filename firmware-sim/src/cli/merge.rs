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
