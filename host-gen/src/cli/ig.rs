//! `host-gen ig`: one IG image of a built-in target or a mesh file, as an f32 (or, with
//! `--dtype f64`, f64) `.npy` (linear amplitude for `--value amplitude`), with an
//! optional PNG preview.
//!
//! ```text
//! host-gen ig (--target NAME | --mesh F [--units U] [--up A] [--forward A]) --az D --el D
//!             --out F.npy [--value amplitude|sum] [--plane slant|ground] [--point hit|center]
//!             [--one-sided] [--png F.png] [--allow-outside] [--dtype f32|f64]
//!             [--speckle-sa N [--seed S] [--qpe RAD] [--speckle-model first-order|correlated]]
//! ```
//!
//! With `--speckle-sa` the image is the `ig-speckle` source's (`DESIGN.md` section
//! 5a): the IG blurred by the QPE's PSF, then speckled with N looks from `--seed`.

use std::path::PathBuf;

use super::CliError;
use super::{check_image_outputs, write_image_outputs};
use crate::cli::mesh_source::MeshSource;
use crate::geometry::{ExtentPolicy, Look, Plane};
use crate::ig::{IgError, IgParams, Point, Value, ig_image_report};
use crate::io::npy::Dtype;
use crate::raycast::Scene;
use crate::sim::ig_speckle::{IgSpeckleParams, SpeckleModel, ig_speckle};

/// `--value`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ValueArg {
    /// PSF-weighted amplitude, the SAL-equivalent IG.
    #[default]
    Amplitude,
    /// Sum of fc per pixel cell (the study's IG).
    Sum,
}

/// `--plane`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PlaneArg {
    /// Slant plane (layover included).
    #[default]
    Slant,
    /// The study's top-down ground plane.
    Ground,
}

/// `--point`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PointArg {
    /// The ray's hit point.
    #[default]
    Hit,
    /// The hit facet's centroid (the study's first IG).
    Center,
}

/// Arguments of `host-gen ig`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where the mesh comes from.
    #[command(flatten)]
    pub source: MeshSource,
    /// Azimuth, degrees from +x counter-clockwise (0 looks at the nose).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub az: f64,
    /// Elevation, degrees above the ground, in (0, 90].
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub el: f64,
    /// Output image, NumPy .npy (shape (51, 51), row 0 nearest range).
    #[arg(long, value_name = "F.npy")]
    pub out: PathBuf,
    /// Sample type of --out: f32, or f64 (the image as computed, bit for bit).
    #[arg(long, value_enum, default_value_t)]
    pub dtype: Dtype,
    /// Pixel value.
    #[arg(long, value_enum, default_value_t)]
    pub value: ValueArg,
    /// Image plane.
    #[arg(long, value_enum, default_value_t)]
    pub plane: PlaneArg,
    /// Imaged point of each hit facet.
    #[arg(long, value_enum, default_value_t)]
    pub point: PointArg,
    /// Back faces contribute nothing (they still occlude).
    #[arg(long)]
    pub one_sided: bool,
    /// Also write a greyscale PNG preview (40 dB below the maximum is black).
    #[arg(long, value_name = "F.png")]
    pub png: Option<PathBuf>,
    /// Drop and count points outside the 10.2 m scene instead of failing.
    #[arg(long)]
    pub allow_outside: bool,
    /// Speckle the IG with this many looks (the ig-speckle source; 1..=100000).
    #[arg(long = "speckle-sa", value_name = "N")]
    pub speckle_sa: Option<usize>,
    /// Speckle seed (with --speckle-sa).
    #[arg(long, value_name = "S", default_value_t = 0, requires = "speckle_sa")]
    pub seed: u64,
    /// Quadratic phase error whose PSF blurs the expected intensity, radians (with --speckle-sa).
    #[arg(
        long,
        value_name = "RAD",
        default_value_t = 0.0,
        allow_hyphen_values = true,
        requires = "speckle_sa"
    )]
    pub qpe: f64,
    /// Speckle model (with --speckle-sa).
    #[arg(long = "speckle-model", value_enum, default_value_t, requires = "speckle_sa")]
    pub speckle_model: SpeckleModel,
}

impl Args {
    /// The IG parameters these arguments select.
    pub fn params(&self) -> IgParams {
        IgParams {
            value: match self.value {
                ValueArg::Amplitude => Value::Amplitude,
                ValueArg::Sum => Value::Sum,
            },
            plane: match self.plane {
                PlaneArg::Slant => Plane::Slant,
                PlaneArg::Ground => Plane::Ground,
            },
            point: match self.point {
                PointArg::Hit => Point::Hit,
                PointArg::Center => Point::Center,
            },
            one_sided: self.one_sided,
            extent: if self.allow_outside {
                ExtentPolicy::Warn
            } else {
                ExtentPolicy::Error
            },
            ..IgParams::default()
        }
    }
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    check_image_outputs(&args.out, args.png.as_deref())?;
    let speckle = args.speckle_sa.map(|sa| IgSpeckleParams {
        sa,
        qpe: args.qpe,
        model: args.speckle_model,
        ig: args.params(),
    });
    if let Some(sp) = &speckle {
        if !(1..=100_000).contains(&sp.sa) {
            return Err(CliError::OutOfRange {
                flag: "--speckle-sa",
                value: sp.sa.to_string(),
                expected: "1..=100000 speckle looks",
            });
        }
        if !sp.qpe.is_finite() {
            return Err(CliError::OutOfRange {
                flag: "--qpe",
                value: sp.qpe.to_string(),
                expected: "a finite phase in radians",
            });
        }
    }
    let mesh = args.source.load()?;
    let label = args.source.display_name();
    let t0 = std::time::Instant::now();
    let scene = Scene::new(&mesh);
    let look = Look::new(args.az, args.el);
    let p = args.params();
    let out = ig_image_report(&scene, &mesh, look, &p).map_err(|source| {
        let outside = matches!(source, IgError::Extent(_));
        CliError::run_or_outside(
            outside,
            crate::Error::Ig {
                target: label.clone(),
                source,
            },
        )
    })?;
    if out.extent.outside > 0 {
        eprintln!(
            "warning: {label}: {} of {} imaged points fall outside the scene (|r|, |c| < {:.2} m) and were dropped",
            out.extent.outside,
            out.extent.checked,
            p.grid.half_extent_r()
        );
    }
    if out.hits == 0 {
        eprintln!("warning: {label}: no ray hit the mesh; the image is all zero");
    }
    let image = match &speckle {
        Some(sp) => ig_speckle(&out.image, sp, args.seed).map_err(|source| crate::Error::IgSpeckle {
            target: label.clone(),
            source,
        })?,
        None => out.image.clone(),
    };
    write_image_outputs(&args.out, args.png.as_deref(), &image, args.dtype)?;
    let what = match &speckle {
        Some(sp) => format!(
            ", ig-speckle {:?} SA {} QPE {} rad seed {}",
            sp.model, sp.sa, sp.qpe, args.seed
        ),
        None => String::new(),
    };
    eprintln!(
        "{label}: az {} el {}: {} triangles, {} rays, {} hits (A_ray {:.3e} m^2){what}, max {:.4e}, {:.1} ms -> {}",
        args.az,
        args.el,
        scene.triangles(),
        out.rays,
        out.hits,
        out.a_ray,
        image.max(),
        t0.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}
