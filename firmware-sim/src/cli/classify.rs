//! `firmware-sim classify`: one image through atr-core exactly as the sensor runs it.
//!
//! The float amplitude image is handed over as `u16` with the sensor's gain law
//! (`host_gen::sensor`: peak gain by default, or `--gain G` counts per unit
//! amplitude with saturation at 65535, counted), then classified through
//! `atr_core::classify`, the API the no_std probe links.

use std::path::PathBuf;

use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto};
use atr_model::units::PoseDegrees;
use host_gen::io::npy::read_amplitude_image;
use host_gen::sensor::{Gain, to_u16};

use crate::error::{Error, Result};
use crate::eval::MAX_PIXELS;

/// `--algo`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlgoArg {
    /// Multinomial pattern matching.
    Mpm,
    /// Quantized mean square error.
    Qmse,
}

impl From<AlgoArg> for Algorithm {
    fn from(a: AlgoArg) -> Self {
        match a {
            AlgoArg::Mpm => Algorithm::Mpm,
            AlgoArg::Qmse => Algorithm::Qmse,
        }
    }
}

/// `--pose`: degrees, or `auto` for the core's own estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PoseArg {
    /// A given estimated pose, degrees (any finite value; wrapped).
    Degrees(f64),
    /// Estimate the pose from the image (`atr_core::classify_auto`).
    Auto,
}

impl std::str::FromStr for PoseArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(PoseArg::Auto);
        }
        match s.parse::<f64>() {
            Ok(d) if d.is_finite() => Ok(PoseArg::Degrees(d)),
            _ => Err(format!("{s:?}: expected degrees (a finite number) or \"auto\"")),
        }
    }
}

/// Arguments of `firmware-sim classify`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Template pack.
    #[arg(long, value_name = "F.atrpack")]
    pub pack: PathBuf,
    /// Linear-amplitude image, .npy f32/f64, shape (rows, cols) of the pack.
    #[arg(long, value_name = "F.npy")]
    pub image: PathBuf,
    /// Estimated pose (azimuth), degrees (any value, wrapped into [0, 360)), or `auto`:
    /// the core estimates it from the image (long axis, both ends scored).
    #[arg(long, value_name = "DEG|auto", allow_hyphen_values = true)]
    pub pose: PoseArg,
    /// Algorithm.
    #[arg(long, value_enum, default_value = "mpm")]
    pub algo: AlgoArg,
    /// Registration search radius, pixels (0..=3).
    #[arg(long, default_value_t = 0)]
    pub shift: u8,
    /// Fixed sensor gain, counts per unit amplitude (default: peak gain, max -> 65535).
    #[arg(long, value_name = "G")]
    pub gain: Option<f64>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let bytes = std::fs::read(&args.pack).map_err(Error::io(&args.pack))?;
    let pack = Pack::from_bytes(&bytes).map_err(|source| Error::Pack {
        pack: args.pack.display().to_string(),
        source,
    })?;
    let img = read_amplitude_image(&args.image)?;
    if (img.rows, img.cols) != (pack.rows(), pack.cols()) {
        return Err(Error::Usage(format!(
            "{}: image is {} x {}, the pack {} expects {} x {}",
            args.image.display(),
            img.rows,
            img.cols,
            args.pack.display(),
            pack.rows(),
            pack.cols()
        )));
    }
    if pack.pixels() > MAX_PIXELS {
        return Err(Error::Usage(format!(
            "{}: images of {} pixels exceed this build's scratch ({MAX_PIXELS})",
            args.pack.display(),
            pack.pixels()
        )));
    }
    let gain = match args.gain {
        None => Gain::Peak,
        Some(g) if g.is_finite() && g > 0.0 => Gain::Fixed(g),
        Some(g) => return Err(Error::Usage(format!("--gain {g}: expected a positive number"))),
    };
    let frame = to_u16(&img, gain);
    let mut scratch = Box::new(Scratch::<MAX_PIXELS>::new());
    let opts = Options {
        algorithm: args.algo.into(),
        max_shift: args.shift,
    };
    let failed = |source| Error::Classify {
        image: args.image.display().to_string(),
        source,
    };
    let (d, pose, axis) = match args.pose {
        PoseArg::Degrees(deg) => {
            let pose =
                Pose::from_degrees(deg).ok_or_else(|| Error::Usage(format!("--pose {deg}: not a finite angle")))?;
            (
                classify(&pack, &frame.pixels, pose, &opts, &mut scratch).map_err(failed)?,
                pose,
                None,
            )
        }
        PoseArg::Auto => {
            let a = classify_auto(&pack, &frame.pixels, &opts, &AutoOptions::DEFAULT, &mut scratch).map_err(failed)?;
            if a.axis.is_none() {
                eprintln!(
                    "warning: {}: no long axis above the floor; the pose candidates were 0 and 180 degrees",
                    args.image.display()
                );
            }
            (a.decision, a.pose, a.axis)
        }
    };
    let pose_source = match args.pose {
        PoseArg::Auto => "core",
        PoseArg::Degrees(_) => "given",
    };
    if frame.saturated > 0 {
        eprintln!(
            "warning: {}: {} pixels saturated at the sensor gain",
            args.image.display(),
            frame.saturated
        );
    }
    if d.zero_image() {
        eprintln!(
            "warning: {}: the aligned image is all zero; every pixel is level 1 (the decision carries no evidence)",
            args.image.display()
        );
    }
    let name = |i: usize| pack.class_name(i).unwrap_or("?").to_string();
    if args.json {
        let scores: Vec<serde_json::Value> = d
            .scores()
            .iter()
            .enumerate()
            .map(|(i, s)| serde_json::json!({"class": name(i), "score": s.score, "shift": [s.shift.dr, s.shift.dc]}))
            .collect();
        let v = serde_json::json!({
            "class": name(usize::from(d.class)), "class_index": d.class, "bin": d.bin, "algorithm": d.algorithm.to_string(),
            "pose_deg": pose.degrees(), "pose_source": pose_source,
            "axis_deg": axis.map(|a| f64::from(a.mdeg) / 1000.0),
            "elongation": axis.map(|a| f64::from(a.elongation_e3) / 1000.0),
            "scores": scores, "saturated": frame.saturated, "zero_image": d.zero_image(),
        });
        println!("{v}");
    } else {
        eprintln!(
            "declared {} (class {}), pose {:.3} deg ({pose_source}), pose bin {}, {}",
            name(usize::from(d.class)),
            d.class,
            pose.degrees(),
            d.bin,
            d.algorithm
        );
        for (i, s) in d.scores().iter().enumerate() {
            eprintln!(
                "  {:<12} score {:>14}  shift ({:+}, {:+})",
                name(i),
                s.score,
                s.shift.dr,
                s.shift.dc
            );
        }
    }
    Ok(())
}
