//! `firmware-sim study NAME --out DIR [--full] [--runs R] [--seed S] [--shard i/N] [--force]
//! [--mesh SPEC .. | --classes F.toml ..] [--units U] [--up A] [--forward A]`: one of the
//! study's experiments as a report (CSV, PNG plots, Markdown), on the built-in targets
//! or on the given meshes (the report reads them again from their recorded SPECs).

use std::path::PathBuf;

use crate::error::{Error, Result};
use crate::job::{Kind, RunInfo, Shard};
use crate::plan::{StudyOptions, builtin_targets, load_classes};
use crate::studies;
use host_gen::cli::mesh_source::ClassMeshes;

/// Arguments of `firmware-sim study`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which study.
    #[arg(value_enum)]
    pub name: Kind,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// The study's full factorial and 10 runs (hours on 2 cores; see --shard).
    #[arg(long)]
    pub full: bool,
    /// Override the number of seeded runs (at least 1).
    #[arg(long, value_parser = super::at_least_one)]
    pub runs: Option<usize>,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run shard i of N (0-based) and write a partial for `firmware-sim merge`.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// The study's classes from meshes instead of the built-in targets (SPECs, then
    /// manifests, in class order; default orientation --units/--up/--forward).
    #[command(flatten)]
    pub meshes: ClassMeshes,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Use an output directory that holds another job's outputs: remove them first.
    #[arg(long)]
    pub force: bool,
    /// Read the packs the study trains from this folder, and write those it lacks
    /// there: the shards of one job (given the same folder) then train them once. A
    /// pack is found again only by the same build, command (less --out, --shard and
    /// --pack-cache), source, training parameters and meshes.
    #[arg(long, value_name = "DIR")]
    pub pack_cache: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let shard = Shard::from_arg(args.shard.as_deref())?;
    let study = studies::get(args.name)
        .ok_or_else(|| Error::Usage(format!("{}: not a study (use `firmware-sim eval`)", args.name.name())))?;
    let (targets, classes) = if args.meshes.is_empty() {
        let t = builtin_targets()?;
        let c = t
            .iter()
            .map(|t| host_gen::provenance::ClassRecord::builtin(&t.name))
            .collect();
        (t, c)
    } else {
        let names: Vec<String> = args
            .meshes
            .specs()
            .map_err(host_gen::Error::from)?
            .into_iter()
            .map(|s| s.name)
            .collect();
        load_classes(&names, &args.meshes)?
    };
    let o = StudyOptions {
        full: args.full,
        runs: args.runs,
        seed: args.seed,
        sa: None,
        progress: true,
        pack_cache: args.pack_cache.clone(),
    };
    let params = serde_json::json!({
        "study": args.name.name(),
        "full": args.full,
        "runs": args.runs,
        "seed": args.seed,
    });
    let info = RunInfo::new(
        params.as_object().cloned().unwrap_or_default(),
        &[],
        classes,
        args.force,
    );
    studies::run(study, &targets, &o, shard, &args.out, args.json, Some(&info))
}
