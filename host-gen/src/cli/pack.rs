//! `host-gen pack`: train templates from built-in targets or meshes and write a
//! template pack (`DESIGN.md` section 8).
//!
//! ```text
//! host-gen pack --targets A,B,.. | --mesh SPEC .. | --classes F.toml  [--units U] [--up A] [--forward A]
//!               --source ig|ig-speckle|sal|sar --nq N --bin D
//!               [--ndups N] [--el 17] [--az-step 2] [--seed S] [--tau 20]
//!               [--algorithms qmse,mpm] [--sa N] [--qpe RAD] [--autofocus none|pga|pga-joint|pga-quadratic]
//!               [--speckle-model first-order|correlated] [--accept A|none] [--calibrate bin|class]
//!               [--calibrate-pose true|core] [--calib-dups N] [--json] --out F.atrpack
//! ```
//!
//! With `--accept A` (default 0.95) the pack gets rejection thresholds, calibrated
//! on held-apart looks ([`crate::train::held_apart_set`]: azimuths half a step off
//! the training grid, speckle seeds of their own) so that a share `A` of each
//! class's held-apart looks is accepted ([`atr_model::calibrate`]); they go into
//! the pack's threshold tables (pack format v2), where atr-core's
//! `Decision::accepted` reads them. `--accept none` builds a pack that never
//! rejects.

use std::path::PathBuf;

use super::CliError;
use super::error::check_extension;
use crate::cli::mesh_source::{ClassMeshes, MeshSource, load_class};
use crate::ig::IgParams;
use crate::provenance::{Build, ClassRecord, Provenance, SourceParams};
use crate::sim::{Autofocus, Mode, SalParams};
use crate::source::{IgSpeckleParams, ImageSource, SpeckleModel, TargetModel};
use crate::train::{
    TrainSpec, calibrate_pack, held_apart_set, pack_templates, pack_templates_with, train_expected_with_zeros,
    train_from_set, training_set, zero_images,
};
use atr_model::calibrate::{CalibrationPose, Granularity};

/// `--source`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceArg {
    /// IG images from the mesh (one ray per cell, cos gamma per hit).
    Ig,
    /// IG images with the sensor's speckle (SA looks, QPE blur; DESIGN 5a).
    IgSpeckle,
    /// Simulated SAL images (speckle, SA looks, QPE).
    Sal,
    /// Simulated SAR images (specular physical optics).
    Sar,
}

/// `--calibrate`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrateArg {
    /// Per class and pose bin (bin median plus the class's pooled quantile).
    Bin,
    /// Per class.
    Class,
}

impl From<CalibrateArg> for Granularity {
    fn from(a: CalibrateArg) -> Self {
        match a {
            CalibrateArg::Bin => Granularity::Bin,
            CalibrateArg::Class => Granularity::Class,
        }
    }
}

/// `--calibrate-pose`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibratePoseArg {
    /// The look's true pose.
    True,
    /// atr-core's own estimate from the image.
    Core,
}

impl From<CalibratePoseArg> for CalibrationPose {
    fn from(a: CalibratePoseArg) -> Self {
        match a {
            CalibratePoseArg::True => CalibrationPose::True,
            CalibratePoseArg::Core => CalibrationPose::Core,
        }
    }
}

/// `--accept`: `none` or a share in (0, 1].
pub fn parse_accept(s: &str) -> Result<Option<f64>, CliError> {
    if s == "none" {
        return Ok(None);
    }
    match s.parse::<f64>() {
        Ok(a) if a > 0.0 && a <= 1.0 => Ok(Some(a)),
        _ => Err(CliError::OutOfRange {
            flag: "--accept",
            value: s.to_string(),
            expected: "an acceptance share in (0, 1], or none",
        }),
    }
}

/// Arguments of `host-gen pack`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Built-in targets, comma-separated, in class order.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "A,B,..",
        required_unless_present_any = ["mesh", "classes"]
    )]
    pub targets: Vec<String>,
    /// Classes from mesh files (after --targets, in order: --mesh, then --classes).
    #[command(flatten)]
    pub meshes: ClassMeshes,
    /// Training image source.
    #[arg(long, value_enum)]
    pub source: SourceArg,
    /// Quantization levels nQ (2..=16).
    #[arg(long, value_name = "N")]
    pub nq: u8,
    /// Pose-bin size, degrees.
    #[arg(long, value_name = "DEG")]
    pub bin: f64,
    /// Copies per training aspect (a new speckle draw per copy for sal and ig-speckle).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub ndups: usize,
    /// Training elevation, degrees.
    #[arg(long, default_value_t = 17.0, value_name = "DEG")]
    pub el: f64,
    /// Training azimuth step, degrees.
    #[arg(long = "az-step", default_value_t = 2.0, value_name = "DEG")]
    pub az_step: f64,
    /// Base seed for noisy sources.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Quantization floor, dB below the image maximum.
    #[arg(long, default_value_t = 20.0, value_name = "DB")]
    pub tau: f64,
    /// Algorithms to include.
    #[arg(long, value_delimiter = ',', default_value = "qmse,mpm", value_name = "qmse,mpm")]
    pub algorithms: Vec<String>,
    /// Speckle looks averaged per SAL or ig-speckle training image (1..=100000).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub sa: usize,
    /// Quadratic phase error of SAL training images (ig-speckle: the blur of the
    /// expected intensity), radians.
    #[arg(long, default_value_t = 0.0, value_name = "RAD", allow_hyphen_values = true)]
    pub qpe: f64,
    /// Autofocus of SAL training images.
    #[arg(long, value_enum, default_value_t)]
    pub autofocus: Autofocus,
    /// Speckle model of ig-speckle training images.
    #[arg(long = "speckle-model", value_enum, default_value_t)]
    pub speckle_model: SpeckleModel,
    /// Acceptance target of the rejection thresholds, in (0, 1], or `none` for a
    /// pack without rejection.
    #[arg(long, default_value = "0.95", value_name = "A|none")]
    pub accept: String,
    /// Thresholds per class and bin (`bin`) or per class (`class`).
    #[arg(long, value_enum, default_value_t = CalibrateArg::Bin)]
    pub calibrate: CalibrateArg,
    /// The pose held-apart looks are classified at: the true one, or the core's
    /// estimate (for a sensor that runs `--pose auto`).
    #[arg(long = "calibrate-pose", value_enum, default_value_t = CalibratePoseArg::True)]
    pub calibrate_pose: CalibratePoseArg,
    /// Copies per held-apart look (speckled sources; default: --ndups).
    #[arg(long = "calib-dups", value_name = "N")]
    pub calib_dups: Option<usize>,
    /// ig-speckle, first-order model only: train from the analytic expected level
    /// counts (Gamma(SA) CDF, floor conditioned on the image peak) instead of
    /// `--ndups` Monte Carlo draws; each look weighs as `--ndups` images.
    #[arg(long = "expected-levels")]
    pub expected_levels: bool,
    /// Print the pack summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Output pack.
    #[arg(long, value_name = "F.atrpack")]
    pub out: PathBuf,
}

/// Loads the classes named by `--targets`, `--mesh SPEC` and `--classes F.toml`,
/// with each class's provenance record.
pub fn load_targets(args: &Args) -> Result<(Vec<TargetModel>, Vec<ClassRecord>), CliError> {
    let mut out = Vec::new();
    let mut records = Vec::new();
    for name in &args.targets {
        let mesh = MeshSource::builtin(name).load_quiet()?.0;
        out.push(TargetModel::new(name, &mesh));
        records.push(ClassRecord::builtin(name));
    }
    let defaults = args.meshes.defaults();
    for spec in args.meshes.specs()? {
        let (mesh, record) = load_class(&spec, &defaults)?;
        out.push(TargetModel::new(&spec.name, &mesh));
        records.push(record);
    }
    if out.is_empty() {
        return Err(CliError::NoClasses);
    }
    let mut names: Vec<&str> = out.iter().map(|t| t.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(CliError::DuplicateClass(w[0].to_string()));
    }
    Ok((out, records))
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    let (mut qmse, mut mpm) = (false, false);
    for a in &args.algorithms {
        match a.as_str() {
            "qmse" => qmse = true,
            "mpm" => mpm = true,
            other => return Err(CliError::UnknownAlgorithm(other.to_string())),
        }
    }
    if !(2..=16).contains(&args.nq) {
        return Err(CliError::OutOfRange {
            flag: "--nq",
            value: args.nq.to_string(),
            expected: "2..=16",
        });
    }
    if !(args.bin > 0.0 && args.bin <= 360.0) {
        return Err(CliError::OutOfRange {
            flag: "--bin",
            value: args.bin.to_string(),
            expected: "a bin size in (0, 360] degrees",
        });
    }
    if !(args.az_step > 0.0 && args.az_step <= 360.0) {
        return Err(CliError::OutOfRange {
            flag: "--az-step",
            value: args.az_step.to_string(),
            expected: "(0, 360] degrees",
        });
    }
    if !(1..=100_000).contains(&args.sa) {
        return Err(CliError::OutOfRange {
            flag: "--sa",
            value: args.sa.to_string(),
            expected: "1..=100000 speckle looks",
        });
    }
    if !args.qpe.is_finite() {
        return Err(CliError::OutOfRange {
            flag: "--qpe",
            value: args.qpe.to_string(),
            expected: "a finite phase in radians",
        });
    }
    let accept = parse_accept(&args.accept)?;
    check_extension("--out", &args.out, ".atrpack", false)?;
    // Every path the run writes or removes is checked now, not after training.
    crate::io::atomic::check_target(&args.out)?;
    let side = crate::io::thresholds::sidecar(&args.out);
    if std::fs::symlink_metadata(&side).is_ok_and(|m| m.is_dir()) {
        return Err(CliError::SidecarFolder(side));
    }
    let (targets, classes) = load_targets(args)?;
    let source = match args.source {
        SourceArg::Ig => ImageSource::Ig(IgParams::default()),
        SourceArg::IgSpeckle => ImageSource::IgSpeckle(IgSpeckleParams {
            sa: args.sa,
            qpe: args.qpe,
            model: args.speckle_model,
            ..IgSpeckleParams::default()
        }),
        SourceArg::Sal | SourceArg::Sar => {
            let mode = if args.source == SourceArg::Sal {
                Mode::Sal
            } else {
                Mode::Sar
            };
            if mode == Mode::Sar && args.sa != 1 {
                eprintln!(
                    "warning: --sa {}: SAR images have no speckle; the templates are the same for any --sa",
                    args.sa
                );
            }
            ImageSource::Simulated(SalParams {
                sa: args.sa,
                qpe: args.qpe,
                autofocus: args.autofocus,
                ..SalParams::for_mode(mode)
            })
        }
    };
    let spec = TrainSpec {
        n_levels: args.nq,
        bin_deg: args.bin,
        n_dups: args.ndups.max(1),
        el_deg: args.el,
        az_step_deg: args.az_step,
        tau_db: args.tau,
        seed: args.seed,
        ..TrainSpec::default()
    };
    let provenance = Provenance {
        build: Build::current("host-gen", env!("CARGO_PKG_VERSION")),
        command_line: crate::provenance::command_line(),
        source: SourceParams {
            expected_levels: args.expected_levels,
            ..SourceParams::of(&source, &spec)
        },
        classes,
    };
    let t0 = std::time::Instant::now();
    let (templates, zeros) = if args.expected_levels {
        train_expected_with_zeros(&targets, &source, &spec, true)?
    } else {
        let set = training_set(&targets, &source, &spec, true)?;
        let names: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
        let templates = train_from_set(&set, &names, &source.grid(), &spec)?;
        (templates, zero_images(&set, targets.len(), &spec))
    };
    // An all-zero image is valid (it trains a blank template), but a class trained
    // from them is most likely a mesh in the wrong units or orientation.
    for z in &zeros {
        eprintln!("warning: {}", z.warning(&targets[z.class].name, &source));
    }
    let provenance = provenance.to_json();
    let (bytes, report) = pack_templates(&templates, &source, &spec, qmse, mpm, &provenance)?;
    // Calibrate on the pack without thresholds (the templates are the same), then
    // write it with them.
    let cal = match accept {
        Some(a) => {
            let set = held_apart_set(&targets, &source, &spec, args.calib_dups.unwrap_or(spec.n_dups), true)?;
            let cal = calibrate_pack(&bytes, &set, a, args.calibrate.into(), args.calibrate_pose.into())?;
            eprintln!(
                "thresholds ({}, accept {a}, {} pose) from {} held-apart looks",
                cal.granularity.name(),
                cal.pose.name(),
                set.len()
            );
            Some(cal)
        }
        None => None,
    };
    let bytes = match &cal {
        Some(c) => {
            pack_templates_with(
                &templates,
                &source,
                &spec,
                qmse,
                mpm,
                &provenance,
                Some(c.pack_thresholds()),
            )?
            .0
        }
        None => bytes,
    };
    crate::io::atomic::write_atomic(&args.out, &bytes)?;
    // Thresholds beside the pack are from a build before they went into it.
    if side.exists() {
        std::fs::remove_file(&side).map_err(|source| crate::Error::Remove {
            path: side.clone(),
            source,
        })?;
    }
    if report.saturated > 0 {
        eprintln!("warning: {} MPM penalties saturated at the i16 range", report.saturated);
    }
    eprintln!(
        "{}: {} classes x {} bins, nQ {}, {} source, {} bytes, palette {} rows (MPM Q{}.{}), {} foreground pixels, {:.1} s",
        args.out.display(),
        targets.len(),
        templates.n_bins,
        args.nq,
        source.name(),
        bytes.len(),
        report.palette_rows,
        15 - report.mpm_frac_bits,
        report.mpm_frac_bits,
        report.foreground_pixels,
        t0.elapsed().as_secs_f64()
    );
    if args.json {
        let v = serde_json::json!({
            "out": args.out.display().to_string(),
            "bytes": bytes.len(),
            "classes": targets.iter().map(|t| t.name.clone()).collect::<Vec<_>>(),
            "bins": templates.n_bins,
            "nq": args.nq,
            "source": source.name(),
            "palette_rows": report.palette_rows,
            "foreground_pixels": report.foreground_pixels,
            "mpm_frac_bits": report.mpm_frac_bits,
            "saturated": report.saturated,
            "accept": cal.as_ref().map(|c| c.accept),
            "thresholds": cal.is_some(),
            "provenance": serde_json::from_str::<serde_json::Value>(&provenance).unwrap_or_default(),
        });
        super::print_line(v)?;
    }
    Ok(())
}
