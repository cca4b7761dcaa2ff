//! `firmware-sim eval`: the study's protocol on one pack.
//!
//! ```text
//! firmware-sim eval --pack F --test-source sal|ig|sar [--el 15] [--pose-error E[,E..]] [--runs R]
//!                   [--sa N] [--qpe Q] [--seed S] [--algo qmse,mpm] [--shift S] [--mesh NAME=F ..]
//!                   [--out DIR] [--shard i/N] [--json]
//! ```

use std::path::PathBuf;

use atr_core::Pack;

use crate::eval::{EvalJob, PackEntry};
use crate::job::Shard;
use crate::studies::{cross_cells, factors, ig_source, num, sal_source, test_set};

/// `--test-source`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TestSourceArg {
    /// Simulated SAL images.
    Sal,
    /// IG images.
    Ig,
    /// Simulated SAR images.
    Sar,
}

/// Arguments of `firmware-sim eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Template pack.
    #[arg(long, value_name = "F.atrpack")]
    pub pack: PathBuf,
    /// Test image source.
    #[arg(long, value_enum)]
    pub test_source: TestSourceArg,
    /// Test elevation, degrees.
    #[arg(long, default_value_t = 15.0)]
    pub el: f64,
    /// Test azimuth step, degrees.
    #[arg(long = "az-step", default_value_t = 2.0)]
    pub az_step: f64,
    /// Pose-error bounds e (estimated pose = true + U(-e, e)), degrees; a list runs each.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub pose_error: Vec<f64>,
    /// Seeded runs.
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// Speckle looks averaged per SAL test image.
    #[arg(long, default_value_t = 80)]
    pub sa: usize,
    /// Quadratic phase error of SAL test images, radians.
    #[arg(long, default_value_t = 0.0)]
    pub qpe: f64,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Algorithms (default: every one the pack holds).
    #[arg(long, value_delimiter = ',')]
    pub algo: Vec<String>,
    /// Registration search radius, pixels.
    #[arg(long, default_value_t = 0)]
    pub shift: u8,
    /// Mesh for a class that is not built in, NAME=FILE.
    #[arg(long, value_name = "NAME=FILE")]
    pub mesh: Vec<String>,
    /// Output directory (results.csv, summary, plots, report.md).
    #[arg(long, default_value = "eval-out")]
    pub out: PathBuf,
    /// Run shard i of N (0-based) and write a partial for `firmware-sim merge`.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), String> {
    let shard = args
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()?
        .unwrap_or(Shard::ALL);
    let bytes = std::fs::read(&args.pack).map_err(|e| format!("{}: cannot read: {e}", args.pack.display()))?;
    let view = Pack::from_bytes(&bytes).map_err(|e| format!("{}: {e}", args.pack.display()))?;
    let classes: Vec<String> = (0..view.n_classes())
        .filter_map(|i| view.class_name(i).map(str::to_string))
        .collect();
    let mut algos: Vec<String> = args.algo.clone();
    if algos.is_empty() {
        if view.has_qmse() {
            algos.push("qmse".into());
        }
        if view.has_mpm() {
            algos.push("mpm".into());
        }
    }
    for a in &algos {
        if a != "qmse" && a != "mpm" {
            return Err(format!("--algo {a}: expected qmse or mpm"));
        }
    }
    if args.pose_error.iter().any(|e| !(e.is_finite() && *e >= 0.0)) {
        return Err("--pose-error: bounds must be finite and >= 0".into());
    }
    let h = view.header();
    let pack_factors = factors(&[
        ("nq", h.n_levels.to_string()),
        ("bin", num(f64::from(h.bin_mdeg) / 1000.0)),
        ("train", h.source.to_string()),
    ]);
    let packs = vec![PackEntry {
        label: args.pack.display().to_string(),
        factors: pack_factors,
        bytes: bytes.clone(),
    }];
    let targets = super::load_targets(&classes, &args.mesh)?;
    let source = match args.test_source {
        TestSourceArg::Ig => ig_source(),
        TestSourceArg::Sal => sal_source(host_gen::sim::Mode::Sal, args.sa, args.qpe),
        TestSourceArg::Sar => sal_source(host_gen::sim::Mode::Sar, 1, args.qpe),
    };
    let label = format!("{:?}", args.test_source).to_lowercase();
    let mut test = test_set(&label, source, &[("sa", args.sa.to_string()), ("qpe", num(args.qpe))]);
    test.el_deg = args.el;
    test.az_step_deg = args.az_step;
    let tests = vec![test];
    let algo_refs: Vec<&str> = algos.iter().map(String::as_str).collect();
    let cells = cross_cells(&packs, 0..1, &tests, 0, &algo_refs, &args.pose_error, args.shift);
    let size = format!(
        "{} classes x {} looks x {} runs",
        classes.len(),
        host_gen::source::azimuths(args.az_step).len(),
        args.runs
    );
    let job = EvalJob::new("eval", &targets, &packs, tests, cells, args.runs, args.seed, &size)?;
    crate::report::run_job(&job, shard, &args.out, args.json)
}
