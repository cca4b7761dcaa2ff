//! Edge cases a sensor meets: blank and saturated frames, every nQ extreme, poses
//! that need wrapping, MPM pixels with sigma = 0, and the typed errors for wrong
//! sizes and options.

mod common;

use atr_core::{Algorithm, ClassifyError, Options, Pack, Pose, Scratch, classify};
use atr_model::train::{FrontEnd, Trainer};
use common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

const N: usize = ROWS * COLS;

fn pack(n_levels: u8) -> Vec<u8> {
    let cls = classes(3, 5, 2);
    pack_bytes(&train(
        &cls,
        &config(3, n_levels, 10.0),
        FrontEnd::Fixed,
        2.0,
        1,
        0.3,
        3,
    ))
}

fn pack4() -> &'static [u8] {
    static P: OnceLock<Vec<u8>> = OnceLock::new();
    P.get_or_init(|| pack(4))
}

fn run(
    bytes: &[u8],
    img: &[u16],
    pose_mdeg: i64,
    algorithm: Algorithm,
    max_shift: u8,
) -> Result<atr_core::Decision, ClassifyError> {
    let p = Pack::from_bytes(bytes).unwrap();
    let mut s = Scratch::<N>::new();
    classify(
        &p,
        img,
        Pose::from_millidegrees(pose_mdeg),
        &Options { algorithm, max_shift },
        &mut s,
    )
}

#[test]
fn all_zero_image_still_gets_a_decision() {
    for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
        let d = run(pack4(), &[0; N], 12_000, algorithm, 2).unwrap();
        assert!(d.zero_image());
        assert_eq!(d.bin, 1);
        assert_eq!(d.scores().len(), 3);
        // All level 1: the declared class has the lowest score, ties to the lowest index.
        let min = d.scores().iter().map(|s| s.score).min().unwrap();
        let first = d.scores().iter().position(|s| s.score == min).unwrap();
        assert_eq!(usize::from(d.class), first);
    }
}

#[test]
fn saturated_image_is_all_top_level() {
    let d = run(pack4(), &[u16::MAX; N], 0, Algorithm::Qmse, 0).unwrap();
    assert!(!d.zero_image());
    let p = Pack::from_bytes(pack4()).unwrap();
    let mut s = Scratch::<N>::new();
    classify(
        &p,
        &[u16::MAX; N],
        Pose::default(),
        &Options {
            algorithm: Algorithm::Mpm,
            max_shift: 0,
        },
        &mut s,
    )
    .unwrap();
    // Identity alignment at 0 degrees keeps every pixel, so every level is nQ.
    assert!(s.levels().iter().all(|&l| l == 4));
}

#[test]
fn nq_2_and_16_classify_their_own_training_images() {
    let cls = classes(3, 5, 2);
    for n_levels in [2u8, 16] {
        let b = pack(n_levels);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (k, c) in cls.iter().enumerate() {
            for az in [0.0, 90.0, 212.0] {
                let img = c.image(az, 0.05, &mut rng);
                for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
                    let d = run(&b, &img, (az * 1000.0) as i64, algorithm, 0).unwrap();
                    assert_eq!(usize::from(d.class), k, "nQ {n_levels} {algorithm} az {az}");
                }
            }
        }
    }
}

#[test]
fn poses_wrap() {
    let cls = classes(3, 5, 2);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let img = cls[1].image(355.0, 0.1, &mut rng);
    let a = run(pack4(), &img, 359_900, Algorithm::Mpm, 1).unwrap();
    let b = run(pack4(), &img, -100, Algorithm::Mpm, 1).unwrap();
    let c = run(pack4(), &img, 719_900, Algorithm::Mpm, 1).unwrap();
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert_eq!(a.bin, 35);
    let z = run(pack4(), &img, 0, Algorithm::Mpm, 0).unwrap();
    let full = run(pack4(), &img, 360_000, Algorithm::Mpm, 0).unwrap();
    assert_eq!((z, z.bin), (full, 0));
}

#[test]
fn mpm_pixels_with_sigma_zero_cost_nothing() {
    // nQ = 2, two training images: pixel 0 is level 1 in one and level 2 in the
    // other (equal counts: sigma = 0); every other pixel is the same in both.
    let mut cfg = config(1, 2, 360.0);
    cfg.rows = 3;
    cfg.cols = 3;
    let mut t = Trainer::new(cfg, FrontEnd::Fixed).unwrap();
    t.add(0, 0.0, &[100, 100, 0, 0, 0, 0, 0, 0, 0]).unwrap();
    t.add(0, 0.0, &[0, 100, 0, 0, 0, 0, 0, 0, 0]).unwrap();
    let tm = t.finish().unwrap();
    assert_eq!(&tm.mpm_template(0, 0)[..2], &[0.0, 0.0]);
    let b = pack_bytes(&tm);
    let p = Pack::from_bytes(&b).unwrap();
    let mut s = Scratch::<9>::new();
    let o = Options {
        algorithm: Algorithm::Mpm,
        max_shift: 0,
    };
    let x = classify(&p, &[100, 100, 0, 0, 0, 0, 0, 0, 0], Pose::default(), &o, &mut s).unwrap();
    let y = classify(&p, &[0, 100, 0, 0, 0, 0, 0, 0, 0], Pose::default(), &o, &mut s).unwrap();
    assert_eq!(x.scores()[0].score, y.scores()[0].score);
}

#[test]
fn typed_errors() {
    let p = Pack::from_bytes(pack4()).unwrap();
    let mut s = Scratch::<N>::new();
    let o = Options {
        algorithm: Algorithm::Mpm,
        max_shift: 0,
    };
    assert_eq!(
        classify(&p, &[0; N - 1], Pose::default(), &o, &mut s).unwrap_err(),
        ClassifyError::ImageSize {
            expected: N,
            found: N - 1
        }
    );
    let mut small = Scratch::<100>::new();
    assert_eq!(
        classify(&p, &[0; N], Pose::default(), &o, &mut small).unwrap_err(),
        ClassifyError::ScratchTooSmall {
            needed: N,
            capacity: 100
        }
    );
    let o4 = Options {
        algorithm: Algorithm::Mpm,
        max_shift: 4,
    };
    assert_eq!(
        classify(&p, &[0; N], Pose::default(), &o4, &mut s).unwrap_err(),
        ClassifyError::ShiftTooLarge { requested: 4 }
    );
    // A QMSE-only pack refuses MPM.
    let cls = classes(2, 5, 2);
    let t = train(&cls, &config(2, 4, 40.0), FrontEnd::Fixed, 4.0, 1, 0.3, 3);
    let mut m = meta();
    m.mpm = false;
    let b = atr_model::pack_write::write_pack(&t, &m).unwrap().0;
    let q = Pack::from_bytes(&b).unwrap();
    assert_eq!(
        classify(&q, &[0; N], Pose::default(), &o, &mut s).unwrap_err(),
        ClassifyError::AlgorithmNotInPack {
            algorithm: Algorithm::Mpm
        }
    );
    assert!(Scratch::<N>::bytes() <= 16 * 1024);
}

#[test]
fn best_shift_recovers_a_displaced_image() {
    let cls = classes(3, 5, 2);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let img = cls[2].image(0.0, 0.0, &mut rng);
    // Move the image content down 2 rows and right 1 column.
    let mut moved = vec![0u16; N];
    for i in 2..ROWS {
        for j in 1..COLS {
            moved[i * COLS + j] = img[(i - 2) * COLS + j - 1];
        }
    }
    for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
        let d = run(pack4(), &moved, 0, algorithm, 3).unwrap();
        assert_eq!(d.class, 2);
        assert_eq!(d.scores()[2].shift, atr_core::Shift { dr: 2, dc: 1 }, "{algorithm}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Integer gains leave every level, so every score, unchanged.
    #[test]
    fn scores_invariant_to_integer_gain(seed in any::<u64>(), gain in 2u16..4, pose in -720_000i64..720_000) {
        let cls = classes(3, 5, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let img: Vec<u16> = cls[(seed % 3) as usize].image(seed as f64 % 360.0, 0.4, &mut rng).iter().map(|&v| v / 4).collect();
        let scaled: Vec<u16> = img.iter().map(|&v| v * gain).collect();
        for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
            let a = run(pack4(), &img, pose, algorithm, 1).unwrap();
            let b = run(pack4(), &scaled, pose, algorithm, 1).unwrap();
            prop_assert_eq!(a.scores(), b.scores());
        }
    }
}
