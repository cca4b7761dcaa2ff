//! Structured synthetic data for atr-model's tests of atr-core: distinct blob-shaped classes,
//! rotated to any pose, with seeded multiplicative and additive noise.

#![allow(dead_code)]

use atr_model::pack_write::{PackMeta, write_pack};
use atr_model::templates::{Templates, TrainConfig};
use atr_model::train::{FrontEnd, Trainer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const ROWS: usize = 51;
pub const COLS: usize = 51;

/// One class: a few anisotropic Gaussian blobs in the aligned frame.
#[derive(Clone, Debug)]
pub struct Class {
    blobs: Vec<(f64, f64, f64, f64, f64)>, // di, dj, sigma_i, sigma_j, amplitude
}

fn blob(rng: &mut ChaCha8Rng) -> (f64, f64, f64, f64, f64) {
    (
        rng.random_range(-12.0..12.0),
        rng.random_range(-6.0..6.0),
        rng.random_range(1.0..4.0),
        rng.random_range(1.0..3.0),
        rng.random_range(0.3..1.0),
    )
}

/// `n` classes sharing a common body (like sedans sharing a shape) and differing
/// in `distinct` blobs each, so that noisy copies are sometimes confused.
pub fn classes(n: usize, seed: u64, distinct: usize) -> Vec<Class> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let common: Vec<_> = (0..3).map(|_| blob(&mut rng)).collect();
    (0..n)
        .map(|_| {
            let mut blobs = common.clone();
            blobs.extend((0..distinct).map(|_| {
                let mut b = blob(&mut rng);
                b.4 *= 0.5;
                b
            }));
            Class { blobs }
        })
        .collect()
}

impl Class {
    fn value(&self, di: f64, dj: f64) -> f64 {
        self.blobs
            .iter()
            .map(|&(bi, bj, si, sj, a)| a * (-0.5 * (((di - bi) / si).powi(2) + ((dj - bj) / sj).powi(2))).exp())
            .sum()
    }

    /// The class seen at `pose_deg`: aligning it by the same pose gives back the
    /// canonical pattern. `noise` scales a multiplicative (speckle-like) and an
    /// additive term.
    pub fn image(&self, pose_deg: f64, noise: f64, rng: &mut ChaCha8Rng) -> Vec<u16> {
        let (s, c) = pose_deg.to_radians().sin_cos();
        let mut img = vec![0u16; ROWS * COLS];
        for i in 0..ROWS {
            for j in 0..COLS {
                let (x, y) = (i as f64 - 25.0, j as f64 - 25.0);
                // Inverse of the alignment rotation.
                let (di, dj) = (x * c + y * s, -x * s + y * c);
                let mult = 1.0 + noise * (rng.random::<f64>() - 0.5) * 2.0;
                let add = noise * 0.08 * rng.random::<f64>();
                let v = (self.value(di, dj) * mult + add).max(0.0);
                img[i * COLS + j] = (v * 20_000.0).min(65_535.0) as u16;
            }
        }
        img
    }
}

pub fn config(n_classes: usize, n_levels: u8, bin_deg: f64) -> TrainConfig {
    TrainConfig {
        rows: ROWS,
        cols: COLS,
        n_levels,
        tau_db: 20.0,
        bin_deg,
        hedge: 0.01,
        class_names: (0..n_classes).map(|c| format!("class{c}")).collect(),
    }
}

/// Trains on poses 0:az_step:360 with `dups` noisy copies each.
pub fn train(
    cls: &[Class],
    cfg: &TrainConfig,
    front: FrontEnd,
    az_step: f64,
    dups: usize,
    noise: f64,
    seed: u64,
) -> Templates {
    let mut t = Trainer::new(cfg.clone(), front).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for (k, c) in cls.iter().enumerate() {
        let mut az = 0.0;
        while az < 360.0 {
            for _ in 0..dups {
                t.add(k, az, &c.image(az, noise, &mut rng)).unwrap();
            }
            az += az_step;
        }
    }
    t.finish().unwrap()
}

pub fn meta() -> PackMeta {
    PackMeta {
        pitch_m: 0.2,
        train_el_deg: 17.0,
        az_step_deg: 2.0,
        n_dups: 1,
        source: "test".into(),
        ..PackMeta::default()
    }
}

pub fn pack_bytes(t: &Templates) -> Vec<u8> {
    write_pack(t, &meta()).unwrap().0
}

/// Macro F1 over `n` classes from (true, declared) pairs.
pub fn macro_f1(pairs: &[(usize, usize)], n: usize) -> f64 {
    let mut f1 = 0.0;
    for c in 0..n {
        let tp = pairs.iter().filter(|&&(t, d)| t == c && d == c).count() as f64;
        let fp = pairs.iter().filter(|&&(t, d)| t != c && d == c).count() as f64;
        let fne = pairs.iter().filter(|&&(t, d)| t == c && d != c).count() as f64;
        f1 += if tp == 0.0 {
            0.0
        } else {
            2.0 * tp / (2.0 * tp + fp + fne)
        };
    }
    f1 / n as f64
}
