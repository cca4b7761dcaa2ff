//! `host-gen pack`: train templates from built-in targets or meshes and write a
//! template pack (`DESIGN.md` section 8).
//!
//! ```text
//! host-gen pack --targets A,B,.. | --mesh NAME=F ..  --source ig|ig-speckle|sal|sar --nq N --bin D
//!               [--ndups N] [--el 17] [--az-step 2] [--seed S] [--tau 20]
//!               [--algorithms qmse,mpm] [--sa N] [--qpe RAD] [--autofocus none|pga]
//!               [--speckle-model first-order|correlated] [--json] --out F.atrpack
//! ```

use std::path::PathBuf;

use super::CliError;
use super::error::check_extension;
use crate::cli::mesh_source::MeshSource;
use crate::ig::IgParams;
use crate::mesh::spec::MeshSpec;
use crate::mesh::{Forward, NormalizeOptions, Units, UpAxis};
use crate::sim::{Autofocus, Mode, SalParams};
use crate::source::{IgSpeckleParams, ImageSource, SpeckleModel, TargetModel};
use crate::train::{TrainSpec, pack_templates, train_expected, train_templates};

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

/// Arguments of `host-gen pack`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Built-in targets, comma-separated, in class order.
    #[arg(long, value_delimiter = ',', value_name = "A,B,..", required_unless_present = "mesh")]
    pub targets: Vec<String>,
    /// A class from a mesh file, `NAME=FILE`; repeat for more classes (after --targets).
    #[arg(long, value_name = "NAME=FILE")]
    pub mesh: Vec<String>,
    /// Units of the mesh files.
    #[arg(long, value_enum, default_value_t = Units::M)]
    pub units: Units,
    /// Which file axis points up.
    #[arg(long, value_enum, default_value_t = UpAxis::Z)]
    pub up: UpAxis,
    /// Which file axis points to the nose.
    #[arg(long, value_enum, default_value_t = Forward::X, allow_hyphen_values = true)]
    pub forward: Forward,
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

/// Loads the classes named by `--targets` and `--mesh NAME=FILE`.
pub fn load_targets(args: &Args) -> Result<Vec<TargetModel>, CliError> {
    let mut out = Vec::new();
    for name in &args.targets {
        let mesh = MeshSource::builtin(name).load_quiet()?.0;
        out.push(TargetModel::new(name, &mesh));
    }
    let opts = NormalizeOptions {
        units: args.units,
        up: args.up,
        forward: args.forward,
    };
    for arg in &args.mesh {
        let spec: MeshSpec = arg.parse()?;
        let mesh = MeshSource::file(&spec.path, opts).load()?;
        out.push(TargetModel::new(&spec.name, &mesh));
    }
    if out.is_empty() {
        return Err(CliError::NoClasses);
    }
    let mut names: Vec<&str> = out.iter().map(|t| t.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(CliError::DuplicateClass(w[0].to_string()));
    }
    Ok(out)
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
    check_extension("--out", &args.out, ".atrpack", false)?;
    let targets = load_targets(args)?;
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
    let t0 = std::time::Instant::now();
    let templates = if args.expected_levels {
        train_expected(&targets, &source, &spec, true)?
    } else {
        train_templates(&targets, &source, &spec, true)?
    };
    let names: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
    let command: Vec<String> = std::env::args().collect();
    let provenance = crate::provenance::pack_provenance(&command, &source, &spec, &names);
    let (bytes, report) = pack_templates(&templates, &source, &spec, qmse, mpm, &provenance)?;
    crate::io::atomic::write_atomic(&args.out, &bytes)?;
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
        });
        println!("{v}");
    }
    Ok(())
}
