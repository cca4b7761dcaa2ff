//! Where training and test images come from: a class's prepared mesh
//! ([`TargetModel`]), the kind of image formed of it ([`ImageSource`]: IG, or a
//! simulated SAL or SAR image), and the azimuth grid looks are taken on
//! ([`azimuths`]). Training (the `train` module) and firmware-sim's tests share these.

use crate::error::Error;
use crate::geometry::{ImageGrid, Look};
use crate::ig::{IgParams, ig_image};
use crate::image::Image;
use crate::mesh::Mesh;
use crate::raycast::Scene;
use crate::sim::{Mode, SalParams, Simulator};

/// The kind of image formed of a target.
#[derive(Clone, Debug, PartialEq)]
pub enum ImageSource {
    /// IG images (deterministic; repeated copies are identical).
    Ig(IgParams),
    /// Simulated images: SAL (diffuse, speckled) or SAR (specular physical optics),
    /// as `SalParams::mode` says. Copy `d` of look `k` of class `c` in a training set
    /// uses the speckle seed `train::image_seed(seed, c, k, d)`.
    Simulated(SalParams),
}

impl ImageSource {
    /// "ig", "sal" or "sar", for the pack header.
    pub fn name(&self) -> &'static str {
        match self {
            ImageSource::Ig(_) => "ig",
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

    /// One image of `look` from `source`, with speckle seed `seed` for SAL/SAR.
    /// Errors name the class ([`Error::Ig`], [`Error::Sim`]).
    pub fn image(&self, source: &ImageSource, look: Look, seed: u64) -> Result<Image, Error> {
        match source {
            ImageSource::Ig(p) => ig_image(self.scene(), self.mesh(), look, p).map_err(|source| Error::Ig {
                target: self.name.clone(),
                source,
            }),
            ImageSource::Simulated(p) => {
                let p = SalParams { seed, ..p.clone() };
                self.sim.image(look, &p).map_err(|source| Error::Sim {
                    target: self.name.clone(),
                    source,
                })
            }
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
        assert_eq!(ImageSource::Simulated(SalParams::sal()).name(), "sal");
        assert_eq!(ImageSource::Simulated(SalParams::sar()).name(), "sar");
    }
}
