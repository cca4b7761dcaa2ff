//! The `host-gen` command line (`DESIGN.md` section 8). One module per subcommand;
//! `main.rs` only dispatches and prints a [`CliError`] as one line. Human text goes
//! to stderr, `--json` to stdout.

pub mod error;
pub mod export_mesh;
pub mod ig;
pub mod inspect;
pub mod mesh_source;
pub mod pack;
pub mod sal;
pub mod show;
pub mod targets;

pub use error::CliError;

use std::path::Path;

use crate::image::Image;
use crate::io::atomic::{check_target, write_atomic};
use crate::io::npy::{self, Dtype};
use crate::io::png::{PngScale, PngWriteError, png_bytes};

/// The output checks of `ig` and `sal`, run before any work: `--out` ends in `.npy`,
/// `--png` (if given) in `.png` and is another file, and both can be written
/// ([`check_target`]). A run refused here has replaced nothing.
pub(crate) fn check_image_outputs(out: &Path, png: Option<&Path>) -> Result<(), CliError> {
    if let Some(png) = png {
        error::check_distinct("--out", out, "--png", png)?;
    }
    error::check_extension("--out", out, ".npy", false)?;
    if let Some(png) = png {
        error::check_extension("--png", png, ".png", false)?;
    }
    check_target(out)?;
    if let Some(png) = png {
        check_target(png)?;
    }
    Ok(())
}

/// Writes `img` as `.npy` to `out` and, with `png`, as a greyscale preview (40 dB
/// below the maximum is black). The preview is drawn before either file is written,
/// so one that cannot be drawn replaces nothing.
pub(crate) fn write_image_outputs(out: &Path, png: Option<&Path>, img: &Image, dtype: Dtype) -> Result<(), CliError> {
    let preview = match png {
        Some(p) => Some((
            p,
            png_bytes(img, PngScale::default()).map_err(|source| PngWriteError::Draw {
                path: p.to_path_buf(),
                source,
            })?,
        )),
        None => None,
    };
    npy::write(out, img, dtype)?;
    if let Some((p, bytes)) = preview {
        write_atomic(p, &bytes).map_err(PngWriteError::Write)?;
    }
    Ok(())
}

/// Writes `text` and a newline to stdout, where a command's result goes
/// ([`crate::io::stdout_line`]); a failure is [`CliError::Stdout`], not the panic of
/// `println!`.
pub fn print_line(text: impl std::fmt::Display) -> Result<(), CliError> {
    crate::io::stdout_line(text).map_err(CliError::Stdout)
}
