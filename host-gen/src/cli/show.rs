//! `host-gen show F.npy [F2.npy ..] --out F.png [--db RANGE] [--scale N] [--columns N]`:
//! images as one PNG, upscaled (nearest neighbour), each labelled with its file name
//! and peak, with a colour bar (linear, or dB over RANGE dB below each image's peak).
//! Reads `<f4`/`<f8` amplitude images and `<u2` raw sensor counts.

use std::path::PathBuf;

use super::CliError;
use super::error::check_extension;
use crate::io::montage::{MontageOptions, MontageWriteError, Panel, write_montage};
use crate::io::npy::read_any_image;
use crate::io::png::PngScale;

/// Arguments of `host-gen show`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Images (.npy: <f4/<f8 amplitude or <u2 counts); several make a labelled montage.
    #[arg(value_name = "F.npy", required = true)]
    pub images: Vec<PathBuf>,
    /// The PNG to write.
    #[arg(long, value_name = "F.png")]
    pub out: PathBuf,
    /// Grey levels in dB: RANGE dB of dynamic range below each image's peak (black
    /// below). Without it the scale is linear (fraction of each image's peak).
    #[arg(long, value_name = "RANGE")]
    pub db: Option<f64>,
    /// Nearest-neighbour upscale factor (default: the largest image about 256 pixels).
    #[arg(long, value_name = "N")]
    pub scale: Option<usize>,
    /// Images per row of the montage (default: ceil(sqrt(n))).
    #[arg(long, value_name = "N")]
    pub columns: Option<usize>,
}

/// The grey mapping of `--db`.
pub(crate) fn scale_of(db: Option<f64>) -> Result<PngScale, CliError> {
    match db {
        None => Ok(PngScale::Linear),
        Some(r) if r.is_finite() && r > 0.0 => Ok(PngScale::Db { floor_db: r }),
        Some(r) => Err(CliError::OutOfRange {
            flag: "--db",
            value: r.to_string(),
            expected: "a positive dynamic range in dB",
        }),
    }
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    check_extension("--out", &args.out, ".png", true)?;
    let scale = scale_of(args.db)?;
    if let Some(s) = args.scale.filter(|&s| s == 0 || s > 64) {
        return Err(CliError::OutOfRange {
            flag: "--scale",
            value: s.to_string(),
            expected: "1..=64",
        });
    }
    if args.columns == Some(0) {
        return Err(CliError::OutOfRange {
            flag: "--columns",
            value: "0".into(),
            expected: ">= 1",
        });
    }
    let mut panels = Vec::with_capacity(args.images.len());
    for path in &args.images {
        let img = read_any_image(path).map_err(crate::Error::Npy)?;
        let label = path
            .file_name()
            .map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
        panels.push(Panel {
            label,
            image: img.to_image(),
        });
    }
    let opts = MontageOptions {
        scale: scale.into(),
        upscale: args.scale.unwrap_or_else(|| MontageOptions::auto_upscale(&panels)),
        columns: args.columns,
    };
    write_montage(&args.out, &panels, &opts).map_err(|source| {
        crate::Error::Montage(MontageWriteError {
            path: args.out.clone(),
            source,
        })
    })?;
    eprintln!("{}: {} image(s), x{}", args.out.display(), panels.len(), opts.upscale);
    Ok(())
}
