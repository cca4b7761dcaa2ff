//! `firmware-sim classify`: one image through atr-core exactly as the sensor runs it.
//!
//! A float amplitude image (`<f4`, `<f8`) is handed over as `u16` with the sensor's
//! gain law (`host_gen::sensor::to_u16`: count = `round(a g)`, `g` the peak gain
//! `65535 / max` by default or `--gain G` counts per unit amplitude, saturating at
//! 65535, counted). A `<u2` image is raw sensor counts, already what that conversion
//! produces: it is used as is, with no gain (`--gain` is refused), so
//! `classify --image counts.npy` decides exactly as `classify --image amp.npy` does
//! when `counts = to_u16(amp, gain)`. Either way the counts go through
//! `atr_core::classify`, the API the no_std probe links.
//!
//! The decision is then judged against the pack's rejection threshold for (chosen
//! bin, declared class) (`atr_core::Decision::accepted`): the last text line is
//! `decision CLASS: accepted, best score S <= threshold T at bin B, class CLASS`,
//! `decision unknown: best score S > threshold T ...` when rejected, or
//! `... threshold MAX ...` when the pack never rejects there (no thresholds, or the
//! sentinel). `--json` carries the same as `decision` (the class name or
//! `"unknown"`), `accepted`, `best_score` and `threshold` (`null`: never reject).
//!
//! `--emit-golden DIR` also writes the run as a golden case (`atr_model::golden`, the
//! format `tests/golden/` replays): `DIR/NAME.atrpack` (the pack, byte for byte),
//! `DIR/NAME.images.u16le` (the counts classified), `DIR/NAME.expected.txt` (the
//! query and the decision with every class's score and shift), `NAME` the image's
//! file stem. The line is checked by replaying it before anything is written; replay
//! the directory with `SALATR_GOLDEN_DIR=DIR cargo test -p salatr-tests --test
//! golden_core emitted_golden_cases_replay`.

use std::path::PathBuf;

use std::path::Path;

use atr_core::{Algorithm, AutoOptions, Decision, Options, Pack, PackView, Pose, Scratch, classify, classify_auto};
use atr_model::golden::{self, Query};
use atr_model::units::PoseDegrees;
use host_gen::io::atomic::write_atomic;
use host_gen::io::npy::{AnyImage, read_any_image};
use host_gen::sensor::{Gain, SensorFrame, to_u16};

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
    /// Image, shape (rows, cols) of the pack: .npy <f4/<f8 linear amplitude (through
    /// the sensor gain), or <u2 raw sensor counts (used as is, no gain).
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
    /// Float images only.
    #[arg(long, value_name = "G")]
    pub gain: Option<f64>,
    /// Also write the run as a golden case in DIR (created if missing): NAME.atrpack,
    /// NAME.images.u16le, NAME.expected.txt, NAME the image's file stem.
    #[arg(long, value_name = "DIR")]
    pub emit_golden: Option<PathBuf>,
    /// With --emit-golden: overwrite the files of a golden case of the same name
    /// (refused without it).
    #[arg(long, requires = "emit_golden")]
    pub force: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let bytes = crate::eval::read_pack(&args.pack)?;
    let pack = Pack::from_bytes(&bytes).map_err(|source| Error::Pack {
        pack: args.pack.display().to_string(),
        source,
    })?;
    let label = args.pack.display().to_string();
    crate::eval::check_pack_names(&label, &pack)?;
    let algorithm = Algorithm::from(args.algo);
    let has = |a| match a {
        Algorithm::Qmse => pack.has_qmse(),
        Algorithm::Mpm => pack.has_mpm(),
    };
    if !has(algorithm) {
        let other: Vec<String> = [Algorithm::Qmse, Algorithm::Mpm]
            .into_iter()
            .filter(|&a| has(a))
            .map(|a| a.to_string())
            .collect();
        let hint = match other.first() {
            Some(a) => format!(" (it holds {}: give --algo {a})", other.join(", ")),
            None => String::new(),
        };
        return Err(Error::Usage(format!(
            "{label}: the pack holds no {algorithm} tables{hint}"
        )));
    }
    let img = read_any_image(&args.image)?;
    let (rows, cols) = img.shape();
    if (rows, cols) != (pack.rows(), pack.cols()) {
        return Err(Error::Usage(format!(
            "{}: image is {} x {}, the pack {} expects {} x {}",
            args.image.display(),
            rows,
            cols,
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
    let frame = match img {
        AnyImage::Amplitude(a) => amplitude_counts(&a, gain),
        AnyImage::Counts(c) => {
            if args.gain.is_some() {
                return Err(Error::Usage(format!(
                    "{}: <u2 raw counts are used as is; --gain applies to float amplitude images only",
                    args.image.display()
                )));
            }
            SensorFrame {
                pixels: c.data,
                saturated: 0,
                gain: 1.0,
            }
        }
    };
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
                // The core scores both ends and refines around each: the pose it
                // returns is one of those refined poses, not 0 or 180 as such.
                let auto = AutoOptions::DEFAULT;
                let span = f64::from(auto.steps.min(atr_core::pose_estimate::MAX_REFINE_STEPS))
                    * f64::from(auto.step_mdeg)
                    / 1000.0;
                eprintln!(
                    "warning: {}: no long axis above the floor; the pose was searched within {span} degrees \
                     of 0 and of 180 degrees, and is {:.3} degrees",
                    args.image.display(),
                    a.pose.degrees()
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
    if let Some(dir) = &args.emit_golden {
        emit_golden(dir, &args.image, &pack, &frame.pixels, &d, pose, &opts, args.force)?;
    }
    let name = |i: usize| pack.class_name(i).unwrap_or("?").to_string();
    let declared = name(usize::from(d.class));
    let verdict = if d.accepted() {
        declared.as_str()
    } else {
        crate::eval::REJECTED
    };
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
            "decision": verdict, "accepted": d.accepted(), "best_score": d.best_score(),
            "threshold": d.threshold,
        });
        crate::error::print_stdout(v)?;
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
        eprintln!("{}", acceptance_line(&d, &declared));
    }
    Ok(())
}

/// The counts of amplitude image `a` at `gain`: [`to_u16`], except an image whose
/// peak is so small (below ~3.6e-304) that the peak gain `65535 / max` overflows to
/// infinity, which `to_u16` would turn into an all-zero frame: it is scaled by its
/// peak first, `round(a / max * 65535)`. Every other image's counts are `to_u16`'s,
/// bit for bit.
fn amplitude_counts(a: &host_gen::image::Image, gain: Gain) -> SensorFrame {
    let full = f64::from(u16::MAX);
    let max = a.data.iter().copied().filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if gain != Gain::Peak || max <= 0.0 || (full / max).is_finite() {
        return to_u16(a, gain);
    }
    let pixels = a
        .data
        .iter()
        .map(|&v| {
            let c = v / max * full;
            if c.is_finite() && c > 0.0 {
                c.round().min(full) as u16
            } else {
                0
            }
        })
        .collect();
    SensorFrame {
        pixels,
        saturated: 0,
        gain: f64::INFINITY,
    }
}

/// The text output's last line: the decision after the pack's rejection test, the
/// declared class's (best) score and the pack's threshold for (bin, class).
fn acceptance_line(d: &Decision, declared: &str) -> String {
    let at = format!("bin {}, class {declared}", d.bin);
    match d.threshold {
        None => format!(
            "decision {declared}: accepted, best score {}, threshold MAX at {at} (this pack never rejects there)",
            d.best_score()
        ),
        Some(t) if d.accepted() => {
            format!(
                "decision {declared}: accepted, best score {} <= threshold {t} at {at}",
                d.best_score()
            )
        }
        Some(t) => format!(
            "decision unknown: best score {} > threshold {t} at {at} (the best class is rejected)",
            d.best_score()
        ),
    }
}

/// Writes the run as golden case `NAME` (the image's file stem) in `dir`, after
/// checking that the line replays to the same decision; a case whose files exist
/// already is refused, naming them, unless `force`.
#[allow(clippy::too_many_arguments)]
fn emit_golden(
    dir: &Path,
    image: &Path,
    pack: &PackView<'_>,
    counts: &[u16],
    d: &Decision,
    pose: Pose,
    opts: &Options,
    force: bool,
) -> Result<()> {
    let name = image
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty())
        .ok_or_else(|| Error::Usage(format!("{}: no file stem to name the golden case", image.display())))?;
    let query = Query {
        image: 0,
        pose_mdeg: i64::from(pose.millidegrees()),
        algorithm: opts.algorithm,
        max_shift: opts.max_shift,
    };
    let line = query.line(d);
    let images = vec![counts.to_vec()];
    let mut scratch = Box::new(Scratch::<MAX_PIXELS>::new());
    if query.run(pack, &images, &mut scratch).as_deref() != Some(line.as_str()) {
        return Err(Error::Usage(format!(
            "{}: the decision does not replay at pose {} mdeg; no golden case written",
            image.display(),
            query.pose_mdeg
        )));
    }
    let paths = golden::case_paths(dir, name);
    let existing: Vec<String> = paths
        .iter()
        .filter(|p| p.symlink_metadata().is_ok())
        .map(|p| p.display().to_string())
        .collect();
    if !existing.is_empty() && !force {
        return Err(Error::Usage(format!(
            "{}: golden case {name} exists ({}); nothing written (give --force to overwrite it)",
            dir.display(),
            existing.join(", ")
        )));
    }
    crate::job::create_out_dir(dir)?;
    let classes: Vec<&str> = (0..pack.n_classes())
        .map(|i| pack.class_name(i).unwrap_or("?"))
        .collect();
    let text = format!(
        "# golden case {name}: {}x{}, nQ={}, classes {} (firmware-sim classify --emit-golden from {}; \
         replay: SALATR_GOLDEN_DIR=DIR cargo test -p salatr-tests --test golden_core emitted_golden_cases_replay)\n{line}\n",
        pack.rows(),
        pack.cols(),
        pack.n_levels(),
        classes.join(","),
        image.display()
    );
    let [pack_p, img_p, exp_p] = paths;
    let write = |p: &Path, bytes: &[u8]| write_atomic(p, bytes).map_err(|e| Error::HostGen(e.into()));
    write(&pack_p, pack.as_bytes())?;
    write(&img_p, &golden::images_to_bytes(&images))?;
    write(&exp_p, text.as_bytes())?;
    eprintln!("{}: golden case {name} (pack, image, expected line)", dir.display());
    Ok(())
}
