//! `firmware-sim eval`: the study's protocol on one pack.
//!
//! ```text
//! firmware-sim eval --pack F --test-source sal|ig|ig-speckle|sar [--el 15] [--pose-error E[,E..]]
//!                   [--pose-source given|core] [--runs R] [--sa N] [--qpe Q] [--autofocus none|pga|pga-joint|pga-quadratic]
//!                   [--speckle-model first-order|correlated] [--seed S] [--algo qmse,mpm]
//!                   [--shift S] [--mesh SPEC ..] [--classes F.toml ..] [--units U] [--up A]
//!                   [--forward A] [--confuser SPEC[,SPEC..] ..] [--thresholds F | --no-reject]
//!                   [--out DIR] [--force] [--shard i/N] [--json]
//! ```
//!
//! Rejection: atr-core's own accept decision at the pack's thresholds (written by
//! `host-gen pack --accept`); `--thresholds F` replaces them by a host-side
//! thresholds file (`host_gen::io::thresholds`); `--no-reject` accepts every
//! decision. `--confuser` adds test images of meshes that are not in
//! the pack ([`crate::confuser`]), at the library's test source, SA, elevation and
//! azimuths; the report then gives in-library accuracy and acceptance, confuser
//! rejection and the ROC over a threshold scale ([`crate::report::reject`]).
//!
//! The test set's label (the `test` factor) is the source's name ("sal", "ig",
//! "ig-speckle", "sar"), with "-" and the autofocus ("-pga", "-pga-quadratic", ..)
//! appended for autofocused SAL tests.

use std::path::PathBuf;

use atr_core::{Algorithm, Pack};

use crate::error::{Error, Result};
use crate::eval::{PackEntry, PoseSource};
use crate::factors::Factors;
use crate::job::{Kind, RunInfo, Shard};
use crate::plan::{Plan, cross_cells, ig_source, ig_speckle_source_model, load_classes, sal_source_af, test_set};
use host_gen::cli::mesh_source::ClassMeshes;
use host_gen::sim::Autofocus;
use host_gen::source::SpeckleModel;

/// `--test-source`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TestSourceArg {
    /// Simulated SAL images.
    Sal,
    /// IG images.
    Ig,
    /// IG images with the sensor's speckle (SA looks, QPE blur; DESIGN 5a).
    IgSpeckle,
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
    /// Where the estimated pose comes from: the true pose + U(-e, e) (`given`), or
    /// atr-core's own estimate from the image (`core`; `--pose-error` is then unused).
    #[arg(long, value_enum, default_value = "given")]
    pub pose_source: PoseSource,
    /// Seeded runs (at least 1).
    #[arg(long, default_value_t = 10, value_parser = super::at_least_one)]
    pub runs: usize,
    /// Speckle looks averaged per SAL or ig-speckle test image (1..=100000).
    #[arg(long, default_value_t = 80)]
    pub sa: usize,
    /// Quadratic phase error of SAL test images (ig-speckle: the blur of the expected
    /// intensity), radians.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub qpe: f64,
    /// Autofocus of SAL test images: PGA per speckle look (pga), or one estimate from
    /// all looks of an image (pga-joint; pga-quadratic: quadratic model, sharpness guard).
    #[arg(long, value_enum, default_value_t)]
    pub autofocus: Autofocus,
    /// Speckle model of ig-speckle test images.
    #[arg(long = "speckle-model", value_enum, default_value_t)]
    pub speckle_model: SpeckleModel,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Algorithms (default: every one the pack holds).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub algo: Vec<super::classify::AlgoArg>,
    /// Registration search radius, pixels.
    #[arg(long, default_value_t = 0)]
    pub shift: u8,
    /// Test meshes of the pack's classes that are not built in (SPECs, manifests,
    /// default orientation).
    #[command(flatten)]
    pub meshes: ClassMeshes,
    /// Confuser meshes (not in the pack): `NAME=FILE[,up=..][,forward=..][,units=..][,scale=S]`,
    /// several per argument separated by commas; repeatable.
    #[arg(long, value_name = "SPEC[,SPEC..]")]
    pub confuser: Vec<String>,
    /// Host-side rejection thresholds replacing the pack's (a thresholds JSON file).
    #[arg(long, value_name = "F.json", conflicts_with = "no_reject")]
    pub thresholds: Option<PathBuf>,
    /// Accept every decision (ignore the pack's thresholds).
    #[arg(long)]
    pub no_reject: bool,
    /// Output directory (results.csv, summary, plots, report.md).
    #[arg(long, default_value = "eval-out")]
    pub out: PathBuf,
    /// Use an output directory that holds another job's outputs: remove them first.
    #[arg(long)]
    pub force: bool,
    /// Run even when a test mesh differs (SHA-256, units, axes, scale) from the mesh
    /// the pack records for its class.
    #[arg(long)]
    pub allow_mesh_mismatch: bool,
    /// Run shard i of N (0-based) and write a partial for `firmware-sim merge`.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let shard = Shard::from_arg(args.shard.as_deref())?;
    let bytes = crate::eval::read_pack(&args.pack)?;
    let view = Pack::from_bytes(&bytes).map_err(|source| Error::Pack {
        pack: args.pack.display().to_string(),
        source,
    })?;
    crate::eval::check_pack_names(&args.pack.display().to_string(), &view)?;
    let classes: Vec<String> = (0..view.n_classes())
        .filter_map(|i| view.class_name(i).map(str::to_string))
        .collect();
    let mut algos: Vec<Algorithm> = args.algo.iter().map(|&a| a.into()).collect();
    if algos.is_empty() {
        if view.has_qmse() {
            algos.push(Algorithm::Qmse);
        }
        if view.has_mpm() {
            algos.push(Algorithm::Mpm);
        }
    }
    if args.pose_error.iter().any(|e| !(e.is_finite() && *e >= 0.0)) {
        return Err(Error::Usage("--pose-error: bounds must be finite and >= 0".into()));
    }
    let h = view.header();
    let pack_factors = Factors {
        nq: Some(h.n_levels),
        bin: Some(f64::from(h.bin_mdeg) / 1000.0),
        train: Some(h.source.to_string()),
        ..Factors::default()
    };
    let thresholds = match (&args.thresholds, args.no_reject) {
        (Some(p), false) => {
            let cal = host_gen::io::thresholds::read(p, &bytes).map_err(|e| Error::Usage(e.to_string()))?;
            eprintln!(
                "rejection thresholds: {} ({}, accept {}, calibrated at the {} pose), not the pack's",
                p.display(),
                cal.granularity.name(),
                cal.accept,
                cal.pose.name()
            );
            Some(cal)
        }
        _ => None,
    };
    let packs = vec![PackEntry {
        label: args.pack.display().to_string(),
        factors: pack_factors,
        bytes: bytes.clone(),
        thresholds,
        no_reject: args.no_reject,
    }];
    super::check_speckle_looks(args.sa)?;
    // Before any work, as `--sa` (the simulator refuses it too, per image).
    if args.test_source == TestSourceArg::Sar && args.autofocus != Autofocus::None {
        return Err(Error::Usage(format!(
            "--autofocus {}: applies to SAL tests only (SAR images are formed by backprojection, without autofocus)",
            host_gen::provenance::value_name(&args.autofocus)
        )));
    }
    if !args.qpe.is_finite() {
        return Err(Error::Usage(format!(
            "--qpe {}: expected a finite phase in radians",
            args.qpe
        )));
    }
    let (targets, records) = load_classes(&classes, &args.meshes)?;
    let label_pack = args.pack.display().to_string();
    match host_gen::provenance::Provenance::from_json(view.provenance()) {
        Ok(p) => match crate::plan::check_test_meshes(&label_pack, &p.classes, &records) {
            Err(e) if args.allow_mesh_mismatch => eprintln!("warning: {e}"),
            r => r?,
        },
        Err(e) => eprintln!("note: {label_pack}: no provenance this build reads ({e}): test meshes not checked"),
    }
    let confusers = crate::confuser::load(&crate::confuser::parse(&args.confuser)?, &classes)?;
    let source = match args.test_source {
        TestSourceArg::Ig => ig_source(),
        TestSourceArg::IgSpeckle => ig_speckle_source_model(args.sa, args.qpe, args.speckle_model),
        TestSourceArg::Sal => sal_source_af(host_gen::sim::Mode::Sal, args.sa, args.qpe, args.autofocus),
        TestSourceArg::Sar => sal_source_af(host_gen::sim::Mode::Sar, 1, args.qpe, args.autofocus),
    };
    let mut label = source.name().to_string();
    if args.test_source == TestSourceArg::Sal && args.autofocus != Autofocus::None {
        label.push('-');
        label.push_str(&host_gen::provenance::value_name(&args.autofocus));
    }
    let test_factors = Factors {
        sa: Some(args.sa),
        qpe: Some(args.qpe),
        ..Factors::default()
    };
    let mut test = test_set(&label, source, test_factors);
    test.el_deg = args.el;
    test.az_step_deg = args.az_step;
    let tests = vec![test];
    // With the core's pose one cell per algorithm: the pose-error bounds do not apply.
    let errs: &[f64] = match args.pose_source {
        PoseSource::Given => &args.pose_error,
        PoseSource::Core => &[0.0],
    };
    let mut cells = cross_cells(&packs, 0..1, &tests, 0, &algos, errs, args.shift);
    for c in &mut cells {
        c.pose_source = args.pose_source;
        if args.pose_source == PoseSource::Core {
            c.factors.pose_error = None;
        }
    }
    let size = format!(
        "{} classes + {} confusers x {} looks x {} runs",
        classes.len(),
        confusers.len(),
        host_gen::source::azimuths(args.az_step).len(),
        args.runs
    );
    let plan = Plan {
        packs,
        tests,
        cells,
        runs: args.runs,
        seed: args.seed,
        size,
        save_packs: false,
    };
    let params = serde_json::json!({
        "test_source": label,
        "elevation_deg": args.el,
        "az_step_deg": args.az_step,
        "pose_error_deg": args.pose_error,
        "pose_source": args.pose_source,
        "runs": args.runs,
        "sa": args.sa,
        "qpe_rad": args.qpe,
        "autofocus": host_gen::provenance::value_name(&args.autofocus),
        "speckle_model": host_gen::provenance::value_name(&args.speckle_model),
        "seed": args.seed,
        "shift": args.shift,
    });
    let info = RunInfo::new(
        params.as_object().cloned().unwrap_or_default(),
        &[(args.pack.display().to_string(), &bytes)],
        records,
        args.force,
    );
    let fin = crate::studies::run_eval_with_confusers(
        Kind::Eval,
        &targets,
        &confusers,
        &plan,
        shard,
        &args.out,
        Some(&info),
    )?;
    crate::studies::finish(fin.as_ref(), shard, &args.out, args.json)
}
