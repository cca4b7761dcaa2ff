//! `firmware-sim demo [--out DIR]`: the demo study ([`crate::studies::demo`]) with
//! its own defaults: IG, ig-speckle and SAL templates of the built-in targets
//! against simulated SAL images (SA 5) through the fixed-point core, side by side,
//! then the IG / SAL correlation.

use std::path::PathBuf;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::job::{Kind, RunInfo, Shard};
use crate::plan::{StudyOptions, builtin_targets};
use crate::studies::{self, demo};

/// Arguments of `firmware-sim demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Speckle looks averaged per SAL test image and per ig-speckle / SAL training image (5: a realistic sensor).
    #[arg(long, default_value_t = demo::DEFAULT_SA)]
    pub sa: usize,
    /// Seeded runs (at least 1).
    #[arg(long, default_value_t = demo::DEFAULT_RUNS, value_parser = super::at_least_one)]
    pub runs: usize,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Use an output directory that holds another job's outputs: remove them first.
    #[arg(long)]
    pub force: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let t0 = Instant::now();
    super::check_speckle_looks(args.sa)?;
    let targets = builtin_targets()?;
    let o = StudyOptions {
        full: false,
        runs: Some(args.runs),
        seed: args.seed,
        sa: Some(args.sa),
        progress: true,
        pack_cache: None,
    };
    let study = studies::get(Kind::Demo).ok_or_else(|| Error::Study("demo: not registered".into()))?;
    let params = serde_json::json!({ "study": "demo", "sa": args.sa, "runs": args.runs, "seed": args.seed });
    let classes = targets
        .iter()
        .map(|t| host_gen::provenance::ClassRecord::builtin(&t.name))
        .collect();
    let info = RunInfo::new(
        params.as_object().cloned().unwrap_or_default(),
        &[],
        classes,
        args.force,
    );
    studies::run(study, &targets, &o, Shard::ALL, &args.out, args.json, Some(&info))?;
    eprintln!("demo finished in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
