//! Where training and test images come from: a class's prepared mesh
//! ([`TargetModel`]), the kind of image formed of it ([`ImageSource`]: IG, IG with
//! the sensor's speckle, or a simulated SAL or SAR image), one look of it prepared
//! for many seeded draws ([`PreparedImage`]), and the azimuth grid looks are taken on
//! ([`azimuths`]). Training (the `train` module) and firmware-sim's tests share these.

use crate::error::Error;
use crate::geometry::{ImageGrid, Look};
use crate::ig::{IgParams, ig_image, ig_image_by_columns};
use crate::image::Image;
use crate::mesh::Mesh;
use crate::raycast::Scene;
use crate::sim::ig_speckle::PreparedIgSpeckle;
pub use crate::sim::ig_speckle::{IgSpeckleParams, SpeckleModel};
use crate::sim::{Mode, PreparedLook, SalParams, Simulator};

/// The kind of image formed of a target.
#[derive(Clone, Debug, PartialEq)]
pub enum ImageSource {
    /// IG images (deterministic; repeated copies are identical).
    Ig(IgParams),
    /// IG images with the sensor's statistics (`DESIGN.md` section 5a): the IG of
    /// `p.ig` (by default on the SAL scatterer grid, so its intensity is `E[SAL^2]`), QPE blur,
    /// then speckle of `sa` looks by the chosen model, a new draw per seed (training
    /// copies are seeded like SAL copies).
    IgSpeckle(IgSpeckleParams),
    /// Simulated images: SAL (diffuse, speckled) or SAR (specular physical optics),
    /// as `SalParams::mode` says. Copy `d` of look `k` of class `c` in a training set
    /// uses the speckle seed `train::image_seed(seed, c, k, d)`.
    Simulated(SalParams),
}

impl ImageSource {
    /// "ig", "ig-speckle", "sal" or "sar", for the pack header.
    pub fn name(&self) -> &'static str {
        match self {
            ImageSource::Ig(_) => "ig",
            ImageSource::IgSpeckle(_) => "ig-speckle",
            ImageSource::Simulated(p) => match p.mode {
                Mode::Sal => "sal",
                Mode::Sar => "sar",
            },
        }
    }

    /// The image grid the source forms images on.
    pub fn grid(&self) -> ImageGrid {
        match self {
            ImageSource::Ig(p) => p.grid,
            ImageSource::IgSpeckle(p) => p.ig.grid,
            ImageSource::Simulated(p) => p.grid,
        }
    }
}

/// One class: a name and its mesh, with what the sources need prepared once.
pub struct TargetModel {
    /// Class name.
    pub name: String,
    sim: Simulator,
}

impl TargetModel {
    /// Prepares `mesh` (builds its BVH once) as class `name`.
    pub fn new(name: &str, mesh: &Mesh) -> Self {
        Self {
            name: name.to_string(),
            sim: Simulator::new(mesh),
        }
    }
    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        self.sim.mesh()
    }
    /// The ray-casting scene.
    pub fn scene(&self) -> &Scene {
        self.sim.scene()
    }
    /// The simulator.
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// One image of `look` from `source`, with speckle seed `seed` for SAL and
    /// ig-speckle (IG and SAR ignore it). Errors name the class ([`Error::Ig`],
    /// [`Error::IgSpeckle`], [`Error::Sim`]).
    pub fn image(&self, source: &ImageSource, look: Look, seed: u64) -> Result<Image, Error> {
        self.prepare(source, look)?.image(seed)
    }

    /// Prepares `look` from `source` for many seeded draws: what does not depend on
    /// the seed (the IG, the SAL scatterers and their geometry, the SAR image) is
    /// formed once. `prepare(s, l)?.image(seed)` is [`TargetModel::image`]`(s, l, seed)`
    /// bit for bit.
    pub fn prepare(&self, source: &ImageSource, look: Look) -> Result<PreparedImage, Error> {
        let ig_err = |source| Error::Ig {
            target: self.name.clone(),
            source,
        };
        let sim_err = |source| Error::Sim {
            target: self.name.clone(),
            source,
        };
        let kind = match source {
            ImageSource::Ig(p) => Prepared::Fixed(ig_image(self.scene(), self.mesh(), look, p).map_err(ig_err)?),
            ImageSource::IgSpeckle(p) => {
                p.validate().map_err(|source| Error::IgSpeckle {
                    target: self.name.clone(),
                    source,
                })?;
                // Column by column: the same image as `ig_image` to rounding, and cheap
                // on the SAL scatterer grid the source's IG uses by default.
                let ig = ig_image_by_columns(self.scene(), self.mesh(), look, &p.ig).map_err(ig_err)?;
                Prepared::IgSpeckle(Box::new(PreparedIgSpeckle::new(&ig, p).map_err(|source| {
                    Error::IgSpeckle {
                        target: self.name.clone(),
                        source,
                    }
                })?))
            }
            ImageSource::Simulated(p) => match p.mode {
                Mode::Sal => Prepared::Sal(Box::new(self.sim.prepare(look, p).map_err(sim_err)?), p.sa),
                Mode::Sar => Prepared::Fixed(self.sim.image(look, p).map_err(sim_err)?),
            },
        };
        Ok(PreparedImage {
            target: self.name.clone(),
            kind,
        })
    }
}

/// One look of one class from one source, prepared for many seeded draws
/// ([`TargetModel::prepare`]).
#[derive(Debug)]
pub struct PreparedImage {
    target: String,
    kind: Prepared,
}

#[derive(Debug)]
enum Prepared {
    /// IG or SAR: the same image whatever the seed.
    Fixed(Image),
    /// SAL geometry and its SA.
    Sal(Box<PreparedLook>, usize),
    /// An IG image prepared for speckle.
    IgSpeckle(Box<PreparedIgSpeckle>),
}

impl PreparedImage {
    /// Whether draws differ by seed (SAL, ig-speckle); IG and SAR images do not.
    pub fn is_random(&self) -> bool {
        !matches!(self.kind, Prepared::Fixed(_))
    }

    /// The prepared ig-speckle model, `None` for the other sources.
    pub fn ig_speckle(&self) -> Option<&PreparedIgSpeckle> {
        match &self.kind {
            Prepared::IgSpeckle(m) => Some(m),
            _ => None,
        }
    }

    /// The image of seed `seed` (a function of the seed only).
    pub fn image(&self, seed: u64) -> Result<Image, Error> {
        match &self.kind {
            Prepared::Fixed(img) => Ok(img.clone()),
            Prepared::Sal(pl, sa) => Ok(pl.image(*sa, seed)),
            Prepared::IgSpeckle(m) => m.image(seed).map_err(|source| Error::IgSpeckle {
                target: self.target.clone(),
                source,
            }),
        }
    }
}

/// Azimuths `0, step, 2 step, ...` below 360 degrees.
pub fn azimuths(step: f64) -> Vec<f64> {
    let n = (360.0 / step - 1e-9).ceil().max(1.0) as usize;
    (0..n).map(|k| k as f64 * step).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn azimuth_grid() {
        assert_eq!(azimuths(2.0).len(), 180);
        assert_eq!(azimuths(2.0)[179], 358.0);
        assert_eq!(azimuths(7.0).len(), 52);
        assert_eq!(azimuths(360.0), vec![0.0]);
    }

    #[test]
    fn names_say_the_mode() {
        assert_eq!(ImageSource::Ig(IgParams::default()).name(), "ig");
        assert_eq!(ImageSource::IgSpeckle(IgSpeckleParams::default()).name(), "ig-speckle");
        assert_eq!(ImageSource::Simulated(SalParams::sal()).name(), "sal");
        assert_eq!(ImageSource::Simulated(SalParams::sar()).name(), "sar");
    }
}
