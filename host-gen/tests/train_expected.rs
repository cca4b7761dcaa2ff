//! Analytic expected-level training of ig-speckle templates
//! (`host_gen::train::train_expected`, `host-gen pack --expected-levels`): the
//! expected level counts of an aligned training look equal the mean counts of many
//! Monte Carlo draws put through the training front end (sensor gain, atr-core's
//! alignment and quantizer), and training is deterministic and independent of the
//! thread count.

use atr_core::pose::Pose;
use atr_model::PoseDegrees;
use host_gen::geometry::Look;
use host_gen::ig::{IgParams, ig_image};
use host_gen::sensor::{Gain, to_u16};
use host_gen::sim::SalParams;
use host_gen::sim::ig_speckle::first_order_copies;
use host_gen::source::{IgSpeckleParams, ImageSource, SpeckleModel, TargetModel};
use host_gen::targets::builtin;
use host_gen::train::{TrainSpec, aligned_level_probabilities, train_expected};

#[test]
fn expected_counts_are_the_mean_of_monte_carlo_draws() {
    let mesh = builtin("tacoma").unwrap();
    let t = TargetModel::new("tacoma", &mesh);
    let igp = IgParams {
        spec: SalParams::sal().grid_spec(),
        ..IgParams::default()
    };
    let ig = ig_image(t.scene(), &mesh, Look::new(70.0, 15.0), &igp).unwrap();
    let (rows, cols) = (ig.rows, ig.cols);
    let floor = atr_model::units::floor_ratio_q32(20.0);
    for (sa, nq, az) in [(1usize, 4u8, 37.0), (5, 4, 70.0), (5, 8, 200.0)] {
        let nql = usize::from(nq);
        let probs = aligned_level_probabilities(&ig, sa, nq, 20.0, az).unwrap();
        assert_eq!(probs.len(), rows * cols * nql);
        let k = 2000;
        let mut counts = vec![0u32; rows * cols * nql];
        let (mut aligned, mut levels) = (vec![0u16; rows * cols], vec![0u8; rows * cols]);
        for c in first_order_copies(&ig, sa, k, 7 + sa as u64).unwrap() {
            let px = to_u16(&c, Gain::Peak).pixels;
            atr_core::align::align(&px, rows, cols, Pose::from_degrees(az).unwrap(), &mut aligned);
            atr_core::quantize::quantize(&aligned, nq, floor, &mut levels);
            for (p, &l) in levels.iter().enumerate() {
                counts[p * nql + usize::from(l) - 1] += 1;
            }
        }
        let (mut worst, mut mean_err, mut support) = (0.0f64, 0.0f64, 0usize);
        for (p, row) in probs.chunks(nql).enumerate() {
            let s: f64 = row.iter().sum();
            assert!((s - 1.0).abs() < 1e-9, "pixel {p}: probabilities sum to {s}");
            let mut e_level = 0.0;
            let mut mc_level = 0.0;
            for (q, &pq) in row.iter().enumerate() {
                let f = f64::from(counts[p * nql + q]) / k as f64;
                let sd = (pq * (1.0 - pq) / k as f64).sqrt();
                worst = worst.max((f - pq).abs() / (sd + 2.0 / k as f64));
                e_level += (q as f64 + 1.0) * pq;
                mc_level += (q as f64 + 1.0) * f;
            }
            if row[0] < 0.999 {
                support += 1;
                mean_err = mean_err.max((e_level - mc_level).abs());
            }
        }
        eprintln!(
            "SA {sa} nQ {nq} az {az}: {support} pixels above level 1, worst z {worst:.2}, worst mean-level error {mean_err:.4}"
        );
        assert!(support > 50, "too few target pixels: {support}");
        // About rows*cols*nQ cells: 5 sd (+2 counts of slack for the u16 rounding).
        assert!(worst < 5.5, "SA {sa} nQ {nq}: worst z {worst}");
        assert!(mean_err < 0.2, "SA {sa} nQ {nq}: mean level off by {mean_err}");
    }
}

fn source(sa: usize, model: SpeckleModel) -> ImageSource {
    ImageSource::IgSpeckle(IgSpeckleParams {
        sa,
        model,
        ..IgSpeckleParams::default()
    })
}

#[test]
fn expected_training_is_deterministic_and_thread_count_independent() {
    let mesh = builtin("mpv").unwrap();
    let t = vec![TargetModel::new("mpv", &mesh)];
    let spec = TrainSpec {
        n_levels: 4,
        bin_deg: 180.0,
        az_step_deg: 120.0,
        n_dups: 10,
        ..TrainSpec::default()
    };
    let a = train_expected(&t, &source(5, SpeckleModel::FirstOrder), &spec, false).unwrap();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let b = one
        .install(|| train_expected(&t, &source(5, SpeckleModel::FirstOrder), &spec, false))
        .unwrap();
    assert_eq!(a, b);
    assert_eq!(a.n_images, vec![20, 10]);
    // A different SA gives different templates; the correlated model is refused.
    let c = train_expected(&t, &source(1, SpeckleModel::FirstOrder), &spec, false).unwrap();
    assert_ne!(a.qmse, c.qmse);
    let e = train_expected(&t, &source(5, SpeckleModel::Correlated), &spec, false).unwrap_err();
    assert!(e.to_string().contains("first-order"), "{e}");
    let e = train_expected(&t, &ImageSource::Ig(IgParams::default()), &spec, false).unwrap_err();
    assert!(e.to_string().contains("first-order"), "{e}");
}
