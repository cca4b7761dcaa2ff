//! Rejection thresholds on seeded synthetic classes: calibration accepts its own
//! target share of held-apart looks, rejects a class the pack does not hold more
//! often than its own, and is refused for bad input.

mod common;

use atr_core::{Options, Pack, Pose, Scratch, classify};
use atr_model::calibrate::{CalibrateError, CalibrationPose, Granularity, HeldApart, calibrate};
use atr_model::train::FrontEnd;
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Looks at `az0 + k step` of every class, one noisy copy each.
fn looks(cls: &[Class], az0: f64, step: f64, seed: u64) -> Vec<(usize, f64, Vec<u16>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for (c, cl) in cls.iter().enumerate() {
        let mut az = az0;
        while az < 360.0 {
            out.push((c, az, cl.image(az, 0.5, &mut rng)));
            az += step;
        }
    }
    out
}

fn held<'a>(v: &'a [(usize, f64, Vec<u16>)]) -> Vec<HeldApart<'a>> {
    v.iter()
        .map(|(c, a, p)| HeldApart {
            class: *c,
            pose_deg: *a,
            pixels: p,
        })
        .collect()
}

#[test]
fn thresholds_accept_the_target_share_and_reject_an_outsider() {
    // Four classes; the pack holds the first three, the fourth is the outsider.
    let all = classes(4, 31, 3);
    let lib = &all[..3];
    let templates = train(lib, &config(3, 4, 30.0), FrontEnd::Fixed, 6.0, 2, 0.5, 32);
    let bytes = pack_bytes(&templates);
    let view = Pack::from_bytes(&bytes).unwrap();
    let cal_set = looks(lib, 3.0, 6.0, 33);
    let test_lib = looks(lib, 1.5, 6.0, 34);
    let test_out = looks(&all[3..], 1.5, 6.0, 35);
    for g in [Granularity::Class, Granularity::Bin] {
        let cal = calibrate(&view, &held(&cal_set), 0.9, g, CalibrationPose::True, 0).unwrap();
        assert_eq!(cal.looks_per_class, vec![60, 60, 60]);
        assert_eq!(cal.tables.len(), 2);
        for t in &cal.tables {
            let opts = Options {
                algorithm: t.algorithm,
                max_shift: 0,
            };
            let mut scratch = Scratch::<{ ROWS * COLS }>::new();
            let mut accepted = |set: &[(usize, f64, Vec<u16>)], own: bool| {
                let n = set
                    .iter()
                    .filter(|(c, az, px)| {
                        let d = classify(
                            &view,
                            px,
                            Pose::from_millidegrees((az * 1000.0) as i64),
                            &opts,
                            &mut scratch,
                        )
                        .unwrap();
                        let class = if own { *c } else { usize::from(d.class) };
                        t.accepts(usize::from(d.bin), class, d.scores()[class].score, 1.0)
                    })
                    .count();
                n as f64 / set.len() as f64
            };
            // On the calibration looks themselves the own-class share is at least the target.
            let own = accepted(&cal_set, true);
            assert!(own >= 0.9, "{g:?} {}: {own}", t.algorithm);
            let lib_acc = accepted(&test_lib, false);
            let out_acc = accepted(&test_out, false);
            assert!(
                lib_acc > out_acc + 0.2,
                "{g:?} {}: in-library {lib_acc}, outsider {out_acc}",
                t.algorithm
            );
            // Scaling the thresholds up accepts at least as many.
            let mut n = |k: f64| {
                cal_set
                    .iter()
                    .filter(|(c, az, px)| {
                        let d = classify(
                            &view,
                            px,
                            Pose::from_millidegrees((az * 1000.0) as i64),
                            &opts,
                            &mut scratch,
                        )
                        .unwrap();
                        t.accepts(usize::from(d.bin), *c, d.scores()[*c].score, k)
                    })
                    .count()
            };
            let (lo, mid, hi) = (n(0.5), n(1.0), n(2.0));
            assert!(lo <= mid && mid <= hi && lo < hi, "{lo} {mid} {hi}");
        }
        // Deterministic.
        assert_eq!(
            calibrate(&view, &held(&cal_set), 0.9, g, CalibrationPose::True, 0).unwrap(),
            cal
        );
    }
    assert_eq!(
        calibrate(&view, &held(&cal_set), 1.5, Granularity::Bin, CalibrationPose::True, 0).unwrap_err(),
        CalibrateError::Accept(1.5)
    );
    let only_two: Vec<_> = cal_set.iter().filter(|l| l.0 < 2).cloned().collect();
    assert_eq!(
        calibrate(
            &view,
            &held(&only_two),
            0.95,
            Granularity::Bin,
            CalibrationPose::True,
            0
        )
        .unwrap_err(),
        CalibrateError::NoLooks { class: 2 }
    );
}
