//! `host-gen sal`: one simulated SAL (or SAR) image of a built-in target or a mesh
//! file, as an f32 (or, with `--dtype f64`, f64) `.npy` of linear amplitude, with an
//! optional PNG preview.
//!
//! ```text
//! host-gen sal (--target NAME | --mesh F [--units U] [--up A] [--forward A]) --az D --el D
//!              --out F.npy [--sa N] [--qpe RAD] [--seed S] [--mode sal|sar] [--png F.png]
//!              [--refine 2] [--one-sided] [--allow-outside] [--autofocus none|pga|pga-joint|pga-quadratic]
//!              [--dtype f32|f64]
//! ```
//!
//! The image is a function of the mesh, the look, the parameters and `--seed`: the
//! same command writes the same bytes.

use std::path::PathBuf;

use super::CliError;
use super::{check_image_outputs, write_image_outputs};
use crate::cli::mesh_source::MeshSource;
use crate::geometry::{ExtentPolicy, Look};
use crate::io::npy::Dtype;
use crate::sim::{Autofocus, Mode, PreparedLook, SalParams, SimError, Simulator};

/// Arguments of `host-gen sal`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where the mesh comes from.
    #[command(flatten)]
    pub source: MeshSource,
    /// Azimuth, degrees from +x counter-clockwise (0 looks at the nose).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub az: f64,
    /// Elevation, degrees above the ground, in (0, 90).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub el: f64,
    /// Output image, NumPy .npy (linear amplitude, shape (51, 51), row 0 nearest range).
    #[arg(long, value_name = "F.npy")]
    pub out: PathBuf,
    /// Sample type of --out: f32, or f64 (the image as computed, bit for bit).
    #[arg(long, value_enum, default_value_t)]
    pub dtype: Dtype,
    /// Speckle looks averaged in intensity (SAL).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub sa: usize,
    /// Peak quadratic phase error at the aperture edges, radians.
    #[arg(long, value_name = "RAD", default_value_t = 0.0, allow_hyphen_values = true)]
    pub qpe: f64,
    /// Speckle seed (the image is reproducible from it).
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// SAL (1.5 um, diffuse, speckled) or SAR (3 cm, specular physical optics, no speckle).
    #[arg(long, value_enum, default_value_t)]
    pub mode: Mode,
    /// Scatterer grid refinement over the IG ray grid, per direction.
    #[arg(long, value_name = "K", default_value_t = 2)]
    pub refine: usize,
    /// Back faces contribute nothing (they still occlude).
    #[arg(long)]
    pub one_sided: bool,
    /// Also write a greyscale PNG preview (40 dB below the maximum is black).
    #[arg(long, value_name = "F.png")]
    pub png: Option<PathBuf>,
    /// Drop and count points outside the 10.2 m scene instead of failing.
    #[arg(long)]
    pub allow_outside: bool,
    /// Autofocus of the speckle looks. phase histories before imaging (SAL): PGA per look
    /// (pga), or one estimate from all looks (pga-joint; pga-quadratic: quadratic model,
    /// sharpness guard).
    #[arg(long, value_enum, default_value_t)]
    pub autofocus: Autofocus,
}

impl Args {
    /// The simulation parameters these arguments select.
    pub fn params(&self) -> SalParams {
        SalParams {
            sa: self.sa,
            qpe: self.qpe,
            seed: self.seed,
            refine: self.refine,
            one_sided: self.one_sided,
            autofocus: self.autofocus,
            extent: if self.allow_outside {
                ExtentPolicy::Warn
            } else {
                ExtentPolicy::Error
            },
            ..SalParams::for_mode(self.mode)
        }
    }
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    check_image_outputs(&args.out, args.png.as_deref())?;
    let look = Look::new(args.az, args.el);
    let p = args.params();
    p.validate(look).map_err(|source| CliError::SimParams {
        command: "host-gen sal",
        source,
    })?;
    if p.mode == Mode::Sar && p.sa != 1 {
        eprintln!(
            "warning: --sa {}: SAR images have no speckle; the image is the same for any --sa",
            p.sa
        );
    }
    let mesh = args.source.load()?;
    let label = args.source.display_name();
    let t0 = std::time::Instant::now();
    let sim = Simulator::new(&mesh);
    let err = |source: SimError| {
        let outside = matches!(source, SimError::Extent(_));
        CliError::run_or_outside(
            outside,
            crate::Error::Sim {
                target: label.clone(),
                source,
            },
        )
    };
    // SAL: cast the scatterers once, report their extent, image them; SAR images the facets.
    let (img, scat) = if p.mode == Mode::Sal {
        let (s, rep) = sim.scatterers(look, &p).map_err(err)?;
        if rep.outside > 0 {
            eprintln!(
                "warning: {label}: {} of {} hits fall outside the scene (|r|, |c| < {:.2} m) and were dropped",
                rep.outside,
                rep.checked,
                p.grid.half_extent_r()
            );
        }
        let img = PreparedLook::new(&s, look, &p).map_err(err)?.image(p.sa, p.seed);
        (img, Some(s.len()))
    } else {
        (sim.image(look, &p).map_err(err)?, None)
    };
    if img.max() == 0.0 {
        eprintln!("warning: {label}: nothing of the target is lit; the image is all zero");
    }
    write_image_outputs(&args.out, args.png.as_deref(), &img, args.dtype)?;
    let what = match (p.mode, scat) {
        (Mode::Sal, Some(n)) => format!(
            "SAL, {n} scatterers, SA {}, QPE {} rad, autofocus {:?}, seed {}",
            p.sa, p.qpe, p.autofocus, p.seed
        ),
        _ => "SAR (physical optics, no speckle)".to_string(),
    };
    eprintln!(
        "{label}: az {} el {}: {what}, max {:.4e}, {:.1} ms -> {}",
        args.az,
        args.el,
        img.max(),
        t0.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}
