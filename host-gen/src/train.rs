//! Training sets and template packs from meshes (`DESIGN.md` sections 6 and 8).
//!
//! For every class and every training azimuth (0:step:360 at the training
//! elevation) `n_dups` images are formed from the chosen source (IG, or simulated
//! SAL/SAR with a fresh speckle draw per copy), handed over as `u16` with the
//! sensor's peak gain ([`crate::sensor`]), aligned by their true pose and quantized
//! by atr-core's own fixed-point code ([`atr_model::train::Trainer`] with
//! [`FrontEnd::Fixed`]), so that training and test quantize bit for bit alike.
//! Means and penalties are computed in f64 and rounded into the pack's Q formats by
//! [`atr_model::pack_write`]. Images are formed in parallel and added to the trainer
//! in a fixed order: the pack's bytes do not depend on the thread count.

use atr_model::calibrate::{Calibration, CalibrationPose, Granularity, HeldApart, calibrate};
use atr_model::pack_write::{PackMeta, WriteReport, write_pack};
use atr_model::templates::{Templates, TrainConfig};
use atr_model::train::{DEFAULT_HEDGE, FrontEnd, Trainer, align_sources};
use rayon::prelude::*;

use crate::error::Error;
use crate::geometry::{ImageGrid, Look};
use crate::image::Image;
use crate::sensor::{Gain, to_u16};
use crate::sim::ig_speckle::{IgSpeckleError, level_probabilities};
use crate::sim::speckle::derive_seed;
use crate::source::{ImageSource, TargetModel, azimuths};

/// How to train.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainSpec {
    /// Quantization levels nQ.
    pub n_levels: u8,
    /// Pose-bin size, degrees.
    pub bin_deg: f64,
    /// Copies per training aspect.
    pub n_dups: usize,
    /// Training elevation, degrees.
    pub el_deg: f64,
    /// Training azimuth step, degrees (azimuths 0, step, ... below 360).
    pub az_step_deg: f64,
    /// Quantization floor, dB.
    pub tau_db: f64,
    /// Base seed for noisy sources.
    pub seed: u64,
    /// MPM hedge v.
    pub hedge: f64,
}

impl Default for TrainSpec {
    fn default() -> Self {
        Self {
            n_levels: 4,
            bin_deg: 10.0,
            n_dups: 1,
            el_deg: 17.0,
            az_step_deg: 2.0,
            tau_db: 20.0,
            seed: 0,
            hedge: DEFAULT_HEDGE,
        }
    }
}

impl TrainSpec {
    /// The training azimuths, degrees.
    pub fn azimuths(&self) -> Vec<f64> {
        azimuths(self.az_step_deg)
    }
}

/// The seed of copy `dup` of look `look` of class `class`.
pub fn image_seed(seed: u64, class: usize, look: usize, dup: usize) -> u64 {
    derive_seed(derive_seed(derive_seed(seed, class as u64), look as u64), dup as u64)
}

/// One training image: class index, true azimuth, `u16` pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainImage {
    /// Class index.
    pub class: usize,
    /// True azimuth, degrees (the pose it is aligned by).
    pub az_deg: f64,
    /// Sensor-gain `u16` pixels, row-major.
    pub pixels: Vec<u16>,
}

/// The training images of `targets` from `source`: every training azimuth of
/// `spec`, `n_dups` copies each (a new speckle draw per copy, seeded [`image_seed`],
/// for SAL and ig-speckle; IG and SAR copies are identical), in class-major, azimuth, copy order. Formed in parallel; the
/// result does not depend on the thread count. Independent of nQ and bin size, so
/// one set can train many packs.
pub fn training_set(
    targets: &[TargetModel],
    source: &ImageSource,
    spec: &TrainSpec,
    progress: bool,
) -> Result<Vec<TrainImage>, Error> {
    let dups = spec.n_dups.max(1);
    let seed_of = |c, k, d| image_seed(spec.seed, c, k, d);
    let looks = LookSet {
        el_deg: spec.el_deg,
        az: spec.azimuths(),
        dups,
        fixed_copies: dups,
    };
    image_set(targets, source, &looks, seed_of, "training images", progress)
}

/// Which looks [`image_set`] forms: one elevation, its azimuths, `dups` speckle draws
/// per look for random sources and `fixed_copies` (identical) copies for the others.
struct LookSet {
    el_deg: f64,
    az: Vec<f64>,
    dups: usize,
    fixed_copies: usize,
}

/// The images of `looks` for every target, in class-major, azimuth, copy order, copy
/// `d` of look `k` of class `c` seeded `seed_of(c, k, d)`. What does not depend on
/// the seed (IG, SAL geometry, SAR image) is formed once per look. Formed in
/// parallel; the result does not depend on the thread count.
fn image_set(
    targets: &[TargetModel],
    source: &ImageSource,
    looks: &LookSet,
    seed_of: impl Fn(usize, usize, usize) -> u64 + Sync,
    label: &'static str,
    progress: bool,
) -> Result<Vec<TrainImage>, Error> {
    let az = &looks.az;
    let bar = crate::io::progress::bar(progress, (targets.len() * az.len()) as u64, label);
    let jobs: Vec<(usize, usize)> = (0..targets.len())
        .flat_map(|c| (0..az.len()).map(move |k| (c, k)))
        .collect();
    let images: Vec<Result<Vec<TrainImage>, Error>> = jobs
        .par_iter()
        .map(|&(c, k)| {
            let look = Look::new(az[k], looks.el_deg);
            let r = targets[c].prepare(source, look).and_then(|prep| {
                let one = |seed| {
                    Ok(TrainImage {
                        class: c,
                        az_deg: az[k],
                        pixels: to_u16(&prep.image(seed)?, Gain::Peak).pixels,
                    })
                };
                if prep.is_random() {
                    (0..looks.dups).map(|d| one(seed_of(c, k, d))).collect()
                } else {
                    Ok(vec![one(0)?; looks.fixed_copies])
                }
            });
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut out = Vec::with_capacity(jobs.len() * looks.dups.max(looks.fixed_copies));
    for r in images {
        out.extend(r?);
    }
    Ok(out)
}

/// The seed of copy `dup` of held-apart look `look` of class `class`: a family of its
/// own, disjoint from the training seeds ([`image_seed`]) and the test seeds.
pub fn held_apart_seed(seed: u64, class: usize, look: usize, dup: usize) -> u64 {
    image_seed(derive_seed(seed, 0xca1b_0a7e), class, look, dup)
}

/// The held-apart looks that calibrate rejection thresholds
/// ([`atr_model::calibrate`]): the training elevation, azimuths half a training
/// step off the training grid (`step/2 + k step`), `dups` copies each with speckle
/// seeded by [`held_apart_seed`]; no image of it trains a template and none is a
/// test look (tests use their own elevation and seeds). Same order and thread
/// independence as [`training_set`].
pub fn held_apart_set(
    targets: &[TargetModel],
    source: &ImageSource,
    spec: &TrainSpec,
    dups: usize,
    progress: bool,
) -> Result<Vec<TrainImage>, Error> {
    let half = spec.az_step_deg / 2.0;
    let looks = LookSet {
        el_deg: spec.el_deg,
        az: spec.azimuths().iter().map(|a| a + half).collect(),
        dups: dups.max(1),
        fixed_copies: 1,
    };
    let seed_of = |c, k, d| held_apart_seed(spec.seed, c, k, d);
    image_set(targets, source, &looks, seed_of, "held-apart looks", progress)
}

/// The trainer's configuration for `spec` on `grid` with these classes.
fn train_config(grid: &ImageGrid, spec: &TrainSpec, class_names: &[String]) -> TrainConfig {
    TrainConfig {
        rows: grid.rows,
        cols: grid.cols,
        n_levels: spec.n_levels,
        tau_db: spec.tau_db,
        bin_deg: spec.bin_deg,
        hedge: spec.hedge,
        class_names: class_names.to_vec(),
    }
}

/// Calibrates the rejection thresholds of the pack `bytes` on `set` (from
/// [`held_apart_set`]) at acceptance target `accept`, each look classified at `pose`.
pub fn calibrate_pack(
    bytes: &[u8],
    set: &[TrainImage],
    accept: f64,
    granularity: Granularity,
    pose: CalibrationPose,
) -> Result<Calibration, Error> {
    let view = atr_core::Pack::from_bytes(bytes).map_err(|source| Error::Pack {
        path: "(the pack being calibrated)".into(),
        source,
    })?;
    let looks: Vec<HeldApart<'_>> = set
        .iter()
        .map(|t| HeldApart {
            class: t.class,
            pose_deg: t.az_deg,
            pixels: &t.pixels,
        })
        .collect();
    calibrate(&view, &looks, accept, granularity, pose, 0).map_err(Error::Calibrate)
}

/// Trains templates with nQ and bin size from `spec` on a prepared training set.
pub fn train_from_set(
    set: &[TrainImage],
    class_names: &[String],
    grid: &ImageGrid,
    spec: &TrainSpec,
) -> Result<Templates, Error> {
    let cfg = train_config(grid, spec, class_names);
    let mut trainer = Trainer::new(cfg, FrontEnd::Fixed).map_err(|source| Error::Train { class: None, source })?;
    for t in set {
        trainer
            .add(t.class, t.az_deg, &t.pixels)
            .map_err(|source| Error::Train {
                class: class_names.get(t.class).cloned(),
                source,
            })?;
    }
    trainer.finish().map_err(|source| Error::Train { class: None, source })
}

/// A class some of whose training images are all zero: no ray hit the mesh, or
/// nothing of it was lit (a mesh in the wrong units, say). Such an image is valid
/// and trains a blank template (every pixel level 1), so it is a warning, not an
/// error ([`zero_images`], [`ZeroImages::warning`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ZeroImages {
    /// Class index.
    pub class: usize,
    /// The class's all-zero training images.
    pub zero: usize,
    /// The class's training images.
    pub images: usize,
    /// Pose bins whose every training image of the class is all zero.
    pub zero_bins: usize,
    /// Pose bins holding a training image of the class.
    pub bins: usize,
}

impl ZeroImages {
    /// The warning line (without `warning: `) for class `name` trained from `source`.
    pub fn warning(&self, name: &str, source: &ImageSource) -> String {
        let why = match source {
            ImageSource::Ig(_) | ImageSource::IgSpeckle(_) => "no ray hit the mesh",
            ImageSource::Simulated(_) => "nothing of the target is lit",
        };
        if self.zero == self.images {
            return format!("class {name}: every training image is all zero ({why}): is the mesh in the right units?");
        }
        let mut w = format!(
            "class {name}: {} of {} training images are all zero ({why})",
            self.zero, self.images
        );
        if self.zero_bins > 0 {
            let verb = if self.zero_bins == 1 { "holds" } else { "hold" };
            w.push_str(&format!(
                "; {} of {} pose bins {verb} no other (blank templates)",
                self.zero_bins, self.bins
            ));
        }
        w
    }
}

/// Whether an image decides nothing: no finite positive pixel (so its `u16` sensor
/// pixels are all 0, whatever the gain).
fn is_all_zero(img: &Image) -> bool {
    !img.data.iter().any(|&v| v.is_finite() && v > 0.0)
}

/// The classes of `set` (a [`training_set`] of `n_classes` classes) with all-zero
/// training images, in class order, their images binned as `spec`'s pose bins bin
/// them in training. Empty when every image has a lit pixel.
pub fn zero_images(set: &[TrainImage], n_classes: usize, spec: &TrainSpec) -> Vec<ZeroImages> {
    zero_report(
        set.iter()
            .map(|t| (t.class, t.az_deg, t.pixels.iter().all(|&p| p == 0))),
        n_classes,
        spec,
    )
}

/// [`zero_images`] of `(class, azimuth, all zero)` per training image.
fn zero_report(
    images: impl IntoIterator<Item = (usize, f64, bool)>,
    n_classes: usize,
    spec: &TrainSpec,
) -> Vec<ZeroImages> {
    use atr_model::units::PoseDegrees;
    // The trainer's own bins (the grid and class names do not enter them).
    let cfg = train_config(&ImageGrid::default(), spec, &[]);
    let (bin_mdeg, n_bins) = (cfg.bin_mdeg(), cfg.n_bins().max(1));
    // (zero, all) per class and bin.
    let mut counts = vec![(0usize, 0usize); n_classes * n_bins];
    for (class, az, zero) in images {
        let Some(pose) = atr_core::Pose::from_degrees(az) else {
            continue;
        };
        let bin = (pose.bin(bin_mdeg) as usize).min(n_bins - 1);
        if let Some(c) = counts.get_mut(class * n_bins + bin) {
            c.0 += usize::from(zero);
            c.1 += 1;
        }
    }
    counts
        .chunks(n_bins)
        .enumerate()
        .map(|(class, bins)| ZeroImages {
            class,
            zero: bins.iter().map(|b| b.0).sum(),
            images: bins.iter().map(|b| b.1).sum(),
            zero_bins: bins.iter().filter(|b| b.1 > 0 && b.0 == b.1).count(),
            bins: bins.iter().filter(|b| b.1 > 0).count(),
        })
        .filter(|z| z.zero > 0)
        .collect()
}

/// The per-pixel level probabilities (`[pixel][level - 1]`, row-major, nQ per pixel)
/// of first-order speckled copies (`sa` looks) of the amplitude image `amp` once
/// aligned by pose `az_deg` as [`Trainer::add`] aligns training images and quantized
/// with nQ `n_levels` and floor `tau_db`: [`level_probabilities`] of the source
/// pixels the alignment reads (each once: a pixel read twice is one random value), the
/// floor conditioned on their random maximum; pixels read outside the image are 0,
/// level 1. Continuous amplitudes: the `u16` rounding of the sensor gain is ignored.
pub fn aligned_level_probabilities(
    amp: &Image,
    sa: usize,
    n_levels: u8,
    tau_db: f64,
    az_deg: f64,
) -> Result<Vec<f64>, Error> {
    let train_err = |source| Error::Train { class: None, source };
    let map = align_sources(amp.rows, amp.cols, az_deg).map_err(train_err)?;
    // Source pixels read, ascending, and each one's place in that list.
    let mut used: Vec<usize> = map.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let nq = usize::from(n_levels);
    let mut out = vec![0.0; map.len() * nq];
    if used.is_empty() {
        out.iter_mut().step_by(nq).for_each(|v| *v = 1.0);
        return Ok(out);
    }
    let sub = Image {
        rows: 1,
        cols: used.len(),
        data: used.iter().map(|&k| amp.data.get(k).copied().unwrap_or(0.0)).collect(),
    };
    let lp = level_probabilities(&sub, sa, n_levels, tau_db).map_err(|source| Error::IgSpeckle {
        target: "aligned training image".to_string(),
        source,
    })?;
    for (row, src) in out.chunks_mut(nq).zip(&map) {
        match src.and_then(|k| used.binary_search(&k).ok()) {
            Some(u) => row.copy_from_slice(&lp.p[u * nq..(u + 1) * nq]),
            None => row[0] = 1.0,
        }
    }
    Ok(out)
}

/// Trains first-order ig-speckle templates from expected level counts instead of
/// Monte Carlo draws (`host-gen pack --expected-levels`): every training look
/// contributes [`aligned_level_probabilities`] of its (QPE-blurred) IG, weighted as
/// `spec.n_dups` images ([`Trainer::add_expected`]), so the MPM hedge has the weight
/// it has against `n_dups` draws. QMSE means are then exact expected levels too. No
/// seed enters; looks are formed in parallel and added in a fixed order, so the
/// result does not depend on the thread count. Errors unless `source` is ig-speckle
/// with the first-order model.
pub fn train_expected(
    targets: &[TargetModel],
    source: &ImageSource,
    spec: &TrainSpec,
    progress: bool,
) -> Result<Templates, Error> {
    train_expected_with_zeros(targets, source, spec, progress).map(|(t, _)| t)
}

/// [`train_expected`], and the classes with all-zero training looks ([`zero_images`];
/// one image per look: its expected amplitude).
pub fn train_expected_with_zeros(
    targets: &[TargetModel],
    source: &ImageSource,
    spec: &TrainSpec,
    progress: bool,
) -> Result<(Templates, Vec<ZeroImages>), Error> {
    let not_fo = |target: &str| Error::IgSpeckle {
        target: target.to_string(),
        source: IgSpeckleError::Params(
            "expected levels need --source ig-speckle with the first-order speckle model".to_string(),
        ),
    };
    if !matches!(source, ImageSource::IgSpeckle(p) if p.model == crate::source::SpeckleModel::FirstOrder) {
        return Err(not_fo("training set"));
    }
    let grid = source.grid();
    let names: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
    let cfg = train_config(&grid, spec, &names);
    let mut trainer = Trainer::new(cfg, FrontEnd::Fixed).map_err(|source| Error::Train { class: None, source })?;
    let az = spec.azimuths();
    let weight = u32::try_from(spec.n_dups.max(1)).unwrap_or(u32::MAX);
    let bar = crate::io::progress::bar(progress, (targets.len() * az.len()) as u64, "expected levels");
    let jobs: Vec<(usize, usize)> = (0..targets.len())
        .flat_map(|c| (0..az.len()).map(move |k| (c, k)))
        .collect();
    let probs: Vec<Result<(Vec<f64>, bool), Error>> = jobs
        .par_iter()
        .map(|&(c, k)| {
            let r = targets[c]
                .prepare(source, Look::new(az[k], spec.el_deg))
                .and_then(|prep| {
                    let m = prep.ig_speckle().ok_or_else(|| not_fo(&names[c]))?;
                    let amp = m.first_order_amplitude().ok_or_else(|| not_fo(&names[c]))?;
                    let p = aligned_level_probabilities(amp, m.sa(), spec.n_levels, spec.tau_db, az[k])?;
                    Ok((p, is_all_zero(amp)))
                });
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut zeros = Vec::with_capacity(jobs.len());
    for (&(c, k), r) in jobs.iter().zip(probs) {
        let (p, zero) = r?;
        zeros.push((c, az[k], zero));
        trainer
            .add_expected(c, az[k], &p, weight)
            .map_err(|source| Error::Train {
                class: names.get(c).cloned(),
                source,
            })?;
    }
    let templates = trainer
        .finish()
        .map_err(|source| Error::Train { class: None, source })?;
    Ok((templates, zero_report(zeros, targets.len(), spec)))
}

/// Trains templates for `targets` (class order = slice order).
pub fn train_templates(
    targets: &[TargetModel],
    source: &ImageSource,
    spec: &TrainSpec,
    progress: bool,
) -> Result<Templates, Error> {
    let set = training_set(targets, source, spec, progress)?;
    let names: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
    train_from_set(&set, &names, &source.grid(), spec)
}

/// Rounds `templates` into a pack whose provenance text is `provenance` (see
/// [`crate::provenance::pack_provenance`]).
pub fn pack_templates(
    templates: &Templates,
    source: &ImageSource,
    spec: &TrainSpec,
    qmse: bool,
    mpm: bool,
    provenance: &str,
) -> Result<(Vec<u8>, WriteReport), Error> {
    pack_templates_with(templates, source, spec, qmse, mpm, provenance, None)
}

/// [`pack_templates`] with rejection thresholds in the pack.
pub fn pack_templates_with(
    templates: &Templates,
    source: &ImageSource,
    spec: &TrainSpec,
    qmse: bool,
    mpm: bool,
    provenance: &str,
    thresholds: Option<atr_model::pack_write::Thresholds>,
) -> Result<(Vec<u8>, WriteReport), Error> {
    let pitch = source.grid().pitch;
    let (sa, qpe_rad, seed) = source_params(source, spec);
    let meta = PackMeta {
        pitch_m: pitch,
        train_el_deg: spec.el_deg,
        az_step_deg: spec.az_step_deg,
        n_dups: u16::try_from(spec.n_dups).unwrap_or(u16::MAX),
        sa,
        qpe_rad,
        seed,
        source: source.name().to_string(),
        qmse,
        mpm,
        thresholds,
        provenance: provenance.to_string(),
    };
    write_pack(templates, &meta).map_err(Error::PackWrite)
}

/// The pack header's source parameters of `source` trained with `spec`: speckle
/// looks, QPE in radians and the base seed; all 0 for IG, which has no speckle and
/// does not depend on the seed.
pub fn source_params(source: &ImageSource, spec: &TrainSpec) -> (u32, f64, u64) {
    let sa = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    match source {
        ImageSource::Ig(_) => (0, 0.0, 0),
        ImageSource::IgSpeckle(p) => (sa(p.sa), p.qpe, spec.seed),
        ImageSource::Simulated(p) => (sa(p.sa), p.qpe, spec.seed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_per_copy_and_class() {
        let a = image_seed(1, 0, 0, 0);
        assert_ne!(a, image_seed(1, 0, 0, 1));
        assert_ne!(a, image_seed(1, 1, 0, 0));
        assert_ne!(a, image_seed(1, 0, 1, 0));
        assert_eq!(a, image_seed(1, 0, 0, 0));
    }

    #[test]
    fn zero_images_count_per_class_and_pose_bin() {
        // Class 0: looks every 45 degrees, the ones at 0 and 180 all zero; class 1 all lit.
        let set: Vec<TrainImage> = (0..2)
            .flat_map(|class| {
                (0..8).map(move |k| TrainImage {
                    class,
                    az_deg: 45.0 * f64::from(k),
                    pixels: vec![u16::from(class == 1 || k % 4 != 0); 4],
                })
            })
            .collect();
        let spec = |bin_deg| TrainSpec {
            bin_deg,
            az_step_deg: 45.0,
            ..TrainSpec::default()
        };
        // 90-degree bins: each zero look shares its bin with a lit one.
        let z = zero_images(&set, 2, &spec(90.0));
        assert_eq!(
            z,
            vec![ZeroImages {
                class: 0,
                zero: 2,
                images: 8,
                zero_bins: 0,
                bins: 4
            }]
        );
        let src = ImageSource::Ig(crate::ig::IgParams::default());
        assert_eq!(
            z[0].warning("plate", &src),
            "class plate: 2 of 8 training images are all zero (no ray hit the mesh)"
        );
        // 45-degree bins: the zero looks are bins of their own.
        let z = zero_images(&set, 2, &spec(45.0));
        assert_eq!((z[0].zero_bins, z[0].bins), (2, 8));
        assert!(
            z[0].warning("plate", &src)
                .ends_with("; 2 of 8 pose bins hold no other (blank templates)")
        );
        // Every image zero.
        let dark: Vec<TrainImage> = set
            .iter()
            .map(|t| TrainImage {
                pixels: vec![0; 4],
                ..t.clone()
            })
            .collect();
        let z = zero_images(&dark, 2, &spec(90.0));
        assert_eq!(z.len(), 2);
        assert!(
            z[1].warning("van", &src)
                .starts_with("class van: every training image is all zero")
        );
        assert!(zero_images(&set[8..], 2, &spec(90.0)).is_empty());
    }
}
