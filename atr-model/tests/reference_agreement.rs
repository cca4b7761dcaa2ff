//! The fixed-point core against the float64 reference pipeline on structured
//! images: decisions agree on >= 99% and macro F1 differs by <= 0.01, for every nQ
//! and both algorithms, with rotation and pose error.

mod common;

use atr_core::{Algorithm, Options, Pack, Pose, Scratch, classify};
use atr_model::reference;
use atr_model::train::FrontEnd;
use atr_model::units::PoseDegrees;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn fixed_and_float_decisions_agree() {
    let cls = classes(5, 7, 1);
    let mut scratch = Scratch::<{ ROWS * COLS }>::new();
    let mut total = 0usize;
    let mut agree_total = 0usize;
    let mut hard = 0usize;
    for n_levels in [2u8, 4, 8, 16] {
        let cfg = config(cls.len(), n_levels, 10.0);
        let fixed = train(&cls, &cfg, FrontEnd::Fixed, 2.0, 1, 0.6, 11);
        let float = train(&cls, &cfg, FrontEnd::Float, 2.0, 1, 0.6, 11);
        let bytes = pack_bytes(&fixed);
        let pack = Pack::from_bytes(&bytes).unwrap();
        for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
            let mut rng = ChaCha8Rng::seed_from_u64(u64::from(n_levels) * 31 + algorithm as u64);
            let (mut fx, mut fl) = (Vec::new(), Vec::new());
            let mut agree = 0usize;
            let n_images = 60;
            for (k, class) in cls.iter().enumerate() {
                for _ in 0..n_images {
                    let az: f64 = rng.random_range(0.0..360.0);
                    let img = class.image(az, 0.9, &mut rng);
                    let est = az + rng.random_range(-4.0..4.0);
                    let pose = Pose::from_degrees(est).unwrap();
                    let max_shift = (rng.random::<u32>() % 2) as u8;
                    let opts = Options { algorithm, max_shift };
                    let d = classify(&pack, &img, pose, &opts, &mut scratch).unwrap();
                    let imgf: Vec<f64> = img.iter().map(|&v| f64::from(v)).collect();
                    let r = reference::classify(&float, &imgf, pose.degrees(), algorithm, max_shift);
                    assert_eq!(usize::from(d.bin), r.bin);
                    agree += usize::from(usize::from(d.class) == r.class);
                    fx.push((k, usize::from(d.class)));
                    fl.push((k, r.class));
                }
            }
            let n = cls.len() * n_images;
            let (f1x, f1f) = (macro_f1(&fx, cls.len()), macro_f1(&fl, cls.len()));
            eprintln!("nQ {n_levels} {algorithm}: agreement {agree}/{n}, F1 fixed {f1x:.4} float {f1f:.4}");
            assert!(
                agree as f64 >= 0.99 * n as f64,
                "nQ {n_levels} {algorithm}: {agree}/{n} agree"
            );
            assert!(
                (f1x - f1f).abs() <= 0.01,
                "nQ {n_levels} {algorithm}: F1 {f1x} vs {f1f}"
            );
            hard += usize::from(f1f < 0.98);
            total += n;
            agree_total += agree;
        }
    }
    eprintln!("overall agreement {agree_total}/{total}");
    // The task must not be trivial, or agreement proves nothing.
    assert!(hard >= 4, "only {hard} of 8 settings have float F1 below 0.98");
}
