//! host-gen: the offline half of salatr.
//!
//! Layers, bottom up (a module only uses the ones above it in this list, and nothing
//! outside [`cli`] uses [`cli`]):
//!
//! - [`geometry`]: frames, units and axes of `DESIGN.md` section 2; [`image`]: the one
//!   image type; `num`: exact inline stand-ins for libm calls on hot paths.
//! - [`io`]: files: `.npy` images ([`io::npy`]), PNG previews ([`io::png`]), atomic
//!   writes ([`io::atomic`]), progress bars ([`io::progress`]).
//! - [`mesh`]: CAD meshes in (OBJ, STL, facet), normalised into the target frame, and
//!   mesh SPECs and class manifests ([`mesh::spec`]); [`targets`]: the built-in targets.
//! - [`raster`]: z-buffer first hits of parallel ray grids; [`raycast`]: BVH ray
//!   casting (grids through [`raster`], with the BVH for ties); [`ig`]: IG images; [`sim`]: simulated SAL/SAR
//!   images; [`sensor`]: the `u16` hand-over to atr-core.
//! - [`error`]: [`Error`], wrapping those modules' typed errors with the file or class
//!   they came from.
//! - [`source`]: what training and tests image (a class's prepared mesh, IG or
//!   simulated SAL/SAR, the azimuth grid); [`train`]: training sets, templates and
//!   template packs.
//! - [`provenance`]: what a pack or run was made from (build, command line, source
//!   parameters, each class's mesh SHA-256 and orientation), as JSON.
//! - [`cli`]: the `host-gen` subcommands (clap arguments and their `run`).

pub mod cli;
pub mod error;
pub mod geometry;
pub mod ig;
pub mod image;
pub mod io;
pub mod mesh;
mod num;
pub mod provenance;
pub mod raster;
pub mod raycast;
pub mod sensor;
pub mod sim;
pub mod source;
pub mod targets;
pub mod train;
pub mod wide;

pub use error::Error;
