//! `host-gen inspect F.atrpack [--json] [--templates DIR]`: validate a pack with
//! atr-core's own checks and print its header; with `--templates`, draw every
//! template as PNG.

use std::path::{Path, PathBuf};

use atr_core::{Pack, PackView};

use super::CliError;
use crate::Error;
use crate::image::Image;
use crate::io::montage::{MontageOptions, MontageScale, MontageWriteError, Panel, write_montage};

/// Arguments of `host-gen inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The pack.
    #[arg(value_name = "F.atrpack")]
    pub pack: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write each class x bin template as PNG into DIR (created if missing):
    /// `CLASS_binNN_qmse.png` (QMSE mean level), `CLASS_binNN_mpm.png` (MPM most likely
    /// level), and `CLASS_templates.png`, all bins of a class in one montage.
    #[arg(long, value_name = "DIR")]
    pub templates: Option<PathBuf>,
}

/// Reads and validates a pack file; errors name the file.
/// No more is read than the length the pack declares ([`atr_model::pack_file::read`]).
pub fn read_pack(path: &std::path::Path) -> Result<Vec<u8>, Error> {
    use atr_model::pack_file::{PackFileError, read};
    read(path).map_err(|e| match e {
        PackFileError::Io(source) => Error::Io {
            path: path.to_path_buf(),
            source,
        },
        PackFileError::Pack(source) => Error::Pack {
            path: path.to_path_buf(),
            source,
        },
    })
}

/// The header as JSON.
pub fn header_json(view: &atr_core::PackView<'_>) -> serde_json::Value {
    let h = view.header();
    let algorithms: Vec<&str> = [(view.has_qmse(), "qmse"), (view.has_mpm(), "mpm")]
        .iter()
        .filter(|a| a.0)
        .map(|a| a.1)
        .collect();
    serde_json::json!({
        "format_version": atr_core::FORMAT_VERSION,
        "bytes": view.as_bytes().len(),
        "rows": h.rows,
        "cols": h.cols,
        "pitch_m": f64::from(h.pitch_um) / 1e6,
        "train_el_deg": f64::from(h.train_el_mdeg) / 1000.0,
        "az_step_deg": f64::from(h.az_step_mdeg) / 1000.0,
        "n_dups": h.n_dups,
        "sa": h.sa,
        "qpe_rad": f64::from(h.qpe_mrad) / 1000.0,
        "seed": h.seed,
        "nq": h.n_levels,
        "tau_db": f64::from(h.tau_cdb) / 100.0,
        "floor_q32": h.floor_q32,
        "bin_deg": f64::from(h.bin_mdeg) / 1000.0,
        "bins": h.n_bins,
        "classes": h.class_names.iter().collect::<Vec<_>>(),
        "algorithms": algorithms,
        "qmse_format": format!("U{}.{}", 16 - h.qmse_frac_bits, h.qmse_frac_bits),
        "mpm_format": format!("Q{}.{}", 15 - h.mpm_frac_bits, h.mpm_frac_bits),
        "index_width": h.index_width,
        "palette_rows": h.palette_rows,
        "foreground_pixels": (0..view.n_bins())
            .flat_map(|b| (0..view.n_classes()).map(move |c| (b, c)))
            .map(|(b, c)| view.foreground_pixels(b, c))
            .sum::<usize>(),
        "mpm_hedge": f64::from(h.mpm_hedge_e6) / 1e6,
        "accept": f64::from(h.accept_e6) / 1e6,
        "thresholds": thresholds(view),
        "source": h.source,
        "provenance": provenance_json(view.provenance()),
    })
}

/// How many templates have a rejection threshold, per algorithm held.
fn thresholds(view: &atr_core::PackView<'_>) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for algorithm in [atr_core::Algorithm::Qmse, atr_core::Algorithm::Mpm] {
        if view.has(algorithm) {
            let n = (0..view.n_bins())
                .flat_map(|b| (0..view.n_classes()).map(move |c| (b, c)))
                .filter(|&(b, c)| view.threshold(algorithm, b, c).is_some())
                .count();
            out.insert(algorithm.to_string(), serde_json::json!(n));
        }
    }
    serde_json::Value::Object(out)
}

/// The provenance text as JSON: parsed when it is JSON, else the text itself
/// (null when empty).
fn provenance_json(text: &str) -> serde_json::Value {
    if text.is_empty() {
        return serde_json::Value::Null;
    }
    serde_json::from_str(text).unwrap_or_else(|_| serde_json::Value::String(text.to_string()))
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    let bytes = read_pack(&args.pack)?;
    let view = Pack::from_bytes(&bytes).map_err(|source| Error::Pack {
        path: args.pack.clone(),
        source,
    })?;
    if let Some(dir) = &args.templates {
        let written = write_templates(&view, dir)?;
        eprintln!("{}: {} template PNGs and class montages", dir.display(), written.len());
    }
    let j = header_json(&view);
    if args.json {
        super::print_line(j)?;
    } else if let Some(obj) = j.as_object() {
        // The result goes to stdout (it is what the command is for); errors go to stderr.
        super::print_line(format_args!(
            "{}: valid template pack (CRC-32 checked)",
            args.pack.display()
        ))?;
        for (k, v) in obj {
            super::print_line(format_args!("  {k:<16} {v}"))?;
        }
    }
    Ok(())
}

/// A class name as a file-name part: ASCII letters, digits, `-`, `_`, `.` kept,
/// anything else `_`.
/// A class name as part of a file name: characters other than ASCII letters, digits
/// and `-_.` become `_`, and at most [`STEM_CHARS`] are kept (a file name has 255
/// bytes; the caller adds the class index when two stems collide).
fn file_part(name: &str) -> String {
    name.chars()
        .take(STEM_CHARS)
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The most characters of a class name in a template file's name or a panel's label.
const STEM_CHARS: usize = 64;

/// A class name for a label: control characters shown as `?`, and at most
/// [`STEM_CHARS`] characters (then `...`), so a crafted name cannot stretch a panel.
fn label_part(name: &str) -> String {
    let mut s: String = name
        .chars()
        .take(STEM_CHARS)
        .map(|c| if c.is_control() { '?' } else { c })
        .collect();
    if name.chars().nth(STEM_CHARS).is_some() {
        s.push_str("...");
    }
    s
}

/// The QMSE mean levels of template `(bin, class)` as an image (levels 1..=nQ,
/// fractional), or `None` without a QMSE table.
pub fn qmse_levels(view: &PackView<'_>, bin: usize, class: usize) -> Option<Image> {
    let one = f64::from(1u32 << view.header().qmse_frac_bits);
    let data = (0..view.pixels())
        .map(|p| view.qmse_mean(bin, class, p).map(|m| f64::from(m) / one))
        .collect::<Option<Vec<f64>>>()?;
    Some(Image {
        rows: view.rows(),
        cols: view.cols(),
        data,
    })
}

/// The MPM most likely level of each pixel of template `(bin, class)` (the level of
/// lowest penalty; the lowest such level on a tie), or `None` without MPM tables.
pub fn mpm_levels(view: &PackView<'_>, bin: usize, class: usize) -> Option<Image> {
    let n = usize::from(view.n_levels());
    let data = (0..view.pixels())
        .map(|p| {
            let row = view.mpm_penalties(bin, class, p)?;
            let (best, _) = row.iter().take(n).enumerate().min_by_key(|&(l, &v)| (v, l))?;
            Some(best as f64 + 1.0)
        })
        .collect::<Option<Vec<f64>>>()?;
    Some(Image {
        rows: view.rows(),
        cols: view.cols(),
        data,
    })
}

/// Writes every template of `view` as PNG into `dir` (see [`Args::templates`]);
/// returns the files written.
pub fn write_templates(view: &PackView<'_>, dir: &Path) -> Result<Vec<PathBuf>, Error> {
    std::fs::create_dir_all(dir).map_err(|source| Error::CreateFolder {
        path: dir.to_path_buf(),
        source,
    })?;
    let digits = view.n_bins().saturating_sub(1).to_string().len().max(2);
    let mut written = Vec::new();
    let mut stems: Vec<String> = Vec::new();
    let write = |path: PathBuf, panels: &[Panel], columns: usize| -> Result<PathBuf, Error> {
        let mut opts = MontageOptions {
            scale: MontageScale::Levels(view.n_levels()),
            upscale: 1,
            columns: Some(columns),
        };
        // A class of many bins (720 panels at `--bin 1`) gets a smaller upscale rather
        // than a montage over the PNG size limit, after its bins' files were written.
        opts.upscale = MontageOptions::fitting_upscale(panels, &opts);
        write_montage(&path, panels, &opts).map_err(|source| {
            Error::Montage(MontageWriteError {
                path: path.clone(),
                source,
            })
        })?;
        Ok(path)
    };
    for class in 0..view.n_classes() {
        let name = label_part(view.class_name(class).unwrap_or("?"));
        // Two names that only differ in replaced (or cut) characters get the class
        // index too.
        let mut stem = file_part(&name);
        if stems.contains(&stem) {
            stem = format!("{stem}_{class}");
        }
        stems.push(stem.clone());
        let (mut qmse, mut mpm) = (Vec::new(), Vec::new());
        for bin in 0..view.n_bins() {
            let kinds = [
                ("qmse", "QMSE mean level", qmse_levels(view, bin, class), &mut qmse),
                ("mpm", "MPM most likely level", mpm_levels(view, bin, class), &mut mpm),
            ];
            for (tag, what, image, row) in kinds {
                let Some(image) = image else { continue };
                let panel = Panel {
                    label: format!("{name} bin {bin:0digits$} {what}"),
                    image,
                };
                let file = dir.join(format!("{stem}_bin{bin:0digits$}_{tag}.png"));
                written.push(write(file, std::slice::from_ref(&panel), 1)?);
                row.push(Panel {
                    label: format!("bin {bin:0digits$} {tag}"),
                    ..panel
                });
            }
        }
        let columns = view.n_bins().clamp(1, 12);
        let all: Vec<Panel> = qmse.into_iter().chain(mpm).collect();
        if !all.is_empty() {
            written.push(write(dir.join(format!("{stem}_templates.png")), &all, columns)?);
        }
    }
    Ok(written)
}
