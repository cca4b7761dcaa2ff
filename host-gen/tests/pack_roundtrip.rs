//! A pack built by host-gen from the built-in targets round-trips through atr-core
//! and classifies its own training images (pose error 0): macro F1 >= 0.95 with MPM
//! at nQ = 4 and 10-degree bins. The same images come out of the same code, so this
//! checks the whole chain: IG, sensor gain, alignment, quantization, training,
//! rounding into Q formats, the pack bytes and the fixed-point scorer.

use atr_core::{Algorithm, Options, Pack, Pose, Scratch, classify};
use atr_model::units::PoseDegrees;
use host_gen::geometry::Look;
use host_gen::ig::IgParams;
use host_gen::sensor::{Gain, to_u16};
use host_gen::source::{ImageSource, TargetModel};
use host_gen::targets::{builtin, builtin_names};
use host_gen::train::{TrainSpec, pack_templates, train_templates};

fn macro_f1(pairs: &[(usize, usize)], n: usize) -> f64 {
    (0..n)
        .map(|c| {
            let tp = pairs.iter().filter(|&&(t, d)| t == c && d == c).count() as f64;
            let fp = pairs.iter().filter(|&&(t, d)| t != c && d == c).count() as f64;
            let fne = pairs.iter().filter(|&&(t, d)| t == c && d != c).count() as f64;
            if tp == 0.0 {
                0.0
            } else {
                2.0 * tp / (2.0 * tp + fp + fne)
            }
        })
        .sum::<f64>()
        / n as f64
}

#[test]
fn builtin_ig_pack_classifies_its_training_images() {
    let targets: Vec<TargetModel> = builtin_names()
        .iter()
        .map(|n| TargetModel::new(n, &builtin(n).unwrap()))
        .collect();
    let source = ImageSource::Ig(IgParams::default());
    let spec = TrainSpec::default();
    let templates = train_templates(&targets, &source, &spec, false).unwrap();
    let (bytes, report) = pack_templates(&templates, &source, &spec, true, true, "").unwrap();
    assert_eq!(report.saturated, 0);
    let pack = Pack::from_bytes(&bytes).unwrap();
    assert_eq!((pack.n_classes(), pack.n_bins(), pack.n_levels()), (5, 36, 4));
    assert!(bytes.len() <= 2 * 1024 * 1024, "pack is {} bytes", bytes.len());
    let mut scratch = Scratch::<2601>::new();
    for algorithm in [Algorithm::Mpm, Algorithm::Qmse] {
        let mut pairs = Vec::new();
        for (c, t) in targets.iter().enumerate() {
            for az in spec.azimuths() {
                let img = t.image(&source, Look::new(az, spec.el_deg), 0).unwrap();
                let frame = to_u16(&img, Gain::Peak);
                let pose = Pose::from_degrees(az).unwrap();
                let d = classify(
                    &pack,
                    &frame.pixels,
                    pose,
                    &Options {
                        algorithm,
                        max_shift: 0,
                    },
                    &mut scratch,
                )
                .unwrap();
                pairs.push((c, usize::from(d.class)));
            }
        }
        let f1 = macro_f1(&pairs, targets.len());
        eprintln!("{algorithm}: macro F1 on the training images {f1:.4}");
        if algorithm == Algorithm::Mpm {
            assert!(f1 >= 0.95, "MPM macro F1 {f1}");
        }
    }
}
