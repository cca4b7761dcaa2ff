//! host-gen: the offline half of salatr.
//!
//! CAD meshes in ([`mesh`], [`targets`]), BVH ray casting ([`raycast`]) and z-buffer
//! first hits of parallel rays ([`raster`]), IG images
//! ([`ig`]), simulated SAL/SAR images ([`sim`]), templates and template packs
//! ([`train`]). Frames, units and axes follow `DESIGN.md` section 2 ([`geometry`]).

pub mod cli;
pub mod fsutil;
pub mod geometry;
pub mod ig;
pub mod imageio;
pub mod mesh;
pub mod npy;
pub mod progress;
pub mod raster;
pub mod raycast;
pub mod sensor;
pub mod sim;
pub mod targets;
pub mod train;
