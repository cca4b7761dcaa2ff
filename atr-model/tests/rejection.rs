//! Rejection thresholds: a pack with thresholds calls a decision unknown exactly
//! when the declared class scores above its (bin, class) threshold; the sentinel and
//! a pack without thresholds never reject; the scores do not depend on them.

mod common;

use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto};
use atr_model::pack_write::{PackMeta, Thresholds, WriteError, write_pack};
use atr_model::train::FrontEnd;
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const N: usize = ROWS * COLS;

#[test]
fn thresholds_reject_above_and_accept_at_the_boundary() {
    let cls = classes(3, 41, 2);
    let t = train(&cls, &config(3, 4, 30.0), FrontEnd::Fixed, 6.0, 1, 0.3, 42);
    let n_templates = t.n_bins * 3;
    let plain = write_pack(&t, &meta()).unwrap().0;
    let view = Pack::from_bytes(&plain).unwrap();
    assert_eq!(view.header().accept_e6, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let image = cls[2].image(100.0, 0.3, &mut rng);
    let pose = Pose::from_millidegrees(100_000);
    let mut scratch = Scratch::<N>::new();
    for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
        for max_shift in [0u8, 2] {
            let opts = Options { algorithm, max_shift };
            let d = classify(&view, &image, pose, &opts, &mut scratch).unwrap();
            assert_eq!((d.threshold, d.accepted()), (None, true), "no thresholds: never reject");
            let t_index = usize::from(d.bin) * 3 + usize::from(d.class);
            let best = d.best_score();
            assert_eq!(best, d.scores()[usize::from(d.class)].score);
            // Threshold at the score (accept), one below (reject), the sentinel (accept).
            for (delta, accepted, sentinel) in [(0i64, true, false), (-1, false, false), (0, true, true)] {
                let mut th = Thresholds {
                    accept_e6: 950_000,
                    qmse: vec![0; n_templates],
                    mpm: vec![0; n_templates],
                };
                match algorithm {
                    Algorithm::Qmse => th.qmse[t_index] = if sentinel { i64::MAX } else { best + delta },
                    Algorithm::Mpm => {
                        th.mpm[t_index] = if sentinel {
                            i32::MAX
                        } else {
                            i32::try_from(best + delta).unwrap()
                        }
                    }
                }
                let bytes = write_pack(
                    &t,
                    &PackMeta {
                        thresholds: Some(th),
                        ..meta()
                    },
                )
                .unwrap()
                .0;
                let v = Pack::from_bytes(&bytes).unwrap();
                assert_eq!(v.header().accept_e6, 950_000);
                let e = classify(&v, &image, pose, &opts, &mut scratch).unwrap();
                assert_eq!((e.class, e.bin, e.scores()), (d.class, d.bin, d.scores()));
                let want = (!sentinel).then_some(best + delta);
                assert_eq!(e.threshold, want, "{algorithm} s={max_shift}");
                assert_eq!(v.threshold(algorithm, usize::from(d.bin), usize::from(d.class)), want);
                assert_eq!(e.accepted(), accepted, "{algorithm} s={max_shift} delta {delta}");
                // Another template's threshold of 0 leaves this decision alone.
                let other = (usize::from(d.class) + 1) % 3;
                assert_eq!(v.threshold(algorithm, usize::from(d.bin), other), Some(0));
                // classify_auto judges at the bin it picked.
                let a = classify_auto(&v, &image, &opts, &AutoOptions::DEFAULT, &mut scratch).unwrap();
                let ad = a.decision;
                let th_auto = v.threshold(algorithm, usize::from(ad.bin), usize::from(ad.class));
                assert_eq!(ad.threshold, th_auto);
                assert_eq!(ad.accepted(), th_auto.is_none_or(|x| ad.best_score() <= x));
            }
        }
    }
}

#[test]
fn threshold_tables_of_the_wrong_length_are_refused() {
    let cls = classes(2, 5, 1);
    let t = train(&cls, &config(2, 4, 90.0), FrontEnd::Fixed, 30.0, 1, 0.3, 6);
    let th = Thresholds {
        accept_e6: 1,
        qmse: vec![1; 3],
        mpm: Vec::new(),
    };
    let e = write_pack(
        &t,
        &PackMeta {
            thresholds: Some(th),
            ..meta()
        },
    )
    .unwrap_err();
    assert_eq!(
        e,
        WriteError::Thresholds {
            algorithm: "QMSE",
            expected: 8,
            found: 3
        }
    );
}
