//! The Cortex-M4F firmware's 5-class data and its expected output
//! (`firmware-qemu/data/`): a pack of five seeded synthetic classes (nQ 4, 90-degree
//! bins: a classification scores the five classes of one bin, as a 36-bin pack
//! would, in an eighth of the flash), rejection thresholds calibrated on held-apart
//! looks (`atr_model::calibrate`, accept 0.95, per bin), and two test images: one
//! of a library class and one of a sixth class the pack does not hold.
//!
//! The thresholds are in the pack (format v2); the accept bit is atr-core's
//! `Decision::accepted`. `.ci/run` diffs the firmware's output with
//! `reject5_expected.txt`. To regenerate after a deliberate
//! change: `SALATR_BLESS=1 cargo test -p atr-model --test firmware_data`.

mod common;

use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto};
use atr_model::calibrate::{CalibrationPose, Granularity, HeldApart, Thresholds, calibrate};
use atr_model::pack_write::{PackMeta, write_pack};
use atr_model::train::FrontEnd;
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../firmware-qemu/data")
}

fn check_or_bless(name: &str, bytes: &[u8]) {
    let path = data_dir().join(name);
    if std::env::var_os("SALATR_BLESS").is_some() {
        std::fs::create_dir_all(data_dir()).unwrap();
        std::fs::write(&path, bytes).unwrap();
        return;
    }
    let have = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e} (SALATR_BLESS=1 regenerates)", path.display()));
    assert!(
        have == bytes,
        "{} differs from what the code produces now; review, then SALATR_BLESS=1",
        path.display()
    );
}

/// Test images: (true class of the six, pose degrees).
const TESTS: [(usize, f64); 2] = [(2, 127.5), (5, 127.5)];

fn line(text: &mut String, head: &str, d: &atr_core::Decision, t: &Thresholds) {
    let class = usize::from(d.class);
    let accepted = d.accepted();
    // The core's decision is the host-side copy's.
    assert_eq!(
        accepted,
        t.accepts(usize::from(d.bin), class, d.scores()[class].score, 1.0)
    );
    write!(
        text,
        "{head} class={} bin={} accepted={} scores=",
        d.class,
        d.bin,
        u8::from(accepted)
    )
    .unwrap();
    for s in d.scores() {
        write!(text, " {}", s.score).unwrap();
    }
    text.push('\n');
}

#[test]
fn firmware_data_matches_the_host() {
    let all = classes(6, 41, 3);
    let lib = &all[..5];
    let mut cfg = config(5, 4, 90.0);
    cfg.class_names = ["avalon", "sentra", "camry", "tacoma", "mpv"]
        .map(String::from)
        .to_vec();
    let templates = train(lib, &cfg, FrontEnd::Fixed, 6.0, 2, 0.4, 42);
    let pack = pack_bytes(&templates);
    let view = Pack::from_bytes(&pack).unwrap();
    // Held-apart looks: half a training step off the grid, their own noise seed.
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let mut set = Vec::new();
    for (c, cl) in lib.iter().enumerate() {
        for k in 0..60 {
            let az = 3.0 + 6.0 * f64::from(k);
            set.push((c, az, cl.image(az, 0.4, &mut rng)));
        }
    }
    let looks: Vec<HeldApart> = set
        .iter()
        .map(|(c, az, px)| HeldApart {
            class: *c,
            pose_deg: *az,
            pixels: px,
        })
        .collect();
    let cal = calibrate(&view, &looks, 0.95, Granularity::Bin, CalibrationPose::True, 0).unwrap();
    // The pack the firmware embeds carries the thresholds (pack format v2).
    let meta = PackMeta {
        thresholds: Some(cal.pack_thresholds()),
        ..common::meta()
    };
    let pack = write_pack(&templates, &meta).unwrap().0;
    let view = Pack::from_bytes(&pack).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(44);
    let mut images = Vec::new();
    for &(c, pose) in &TESTS {
        images.push(all[c].image(pose - 2.5, 0.4, &mut rng));
    }
    let image_bytes: Vec<u8> = images.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();

    let mut scratch = Scratch::<{ ROWS * COLS }>::new();
    let mut text = String::new();
    let mut accepted = Vec::new();
    for (i, &(_, pose)) in TESTS.iter().enumerate() {
        for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
            let t = cal.table(algorithm).unwrap();
            let opts = Options {
                algorithm,
                max_shift: 0,
            };
            let p = Pose::from_millidegrees((pose * 1000.0) as i64);
            let d = classify(&view, &images[i], p, &opts, &mut scratch).unwrap();
            line(&mut text, &format!("reject5 image={i} given {algorithm}:"), &d, t);
            let c = usize::from(d.class);
            accepted.push(d.accepted());
            assert_eq!(d.accepted(), t.accepts(usize::from(d.bin), c, d.scores()[c].score, 1.0));
            let a = classify_auto(&view, &images[i], &opts, &AutoOptions::DEFAULT, &mut scratch).unwrap();
            line(
                &mut text,
                &format!(
                    "reject5 image={i} auto {algorithm}: pose_mdeg={}",
                    a.pose.millidegrees()
                ),
                &a.decision,
                t,
            );
        }
    }
    // The library image is accepted and the outsider rejected, by both algorithms.
    assert_eq!(accepted, [true, true, false, false], "{text}");
    check_or_bless("reject5.atrpack", &pack);
    check_or_bless("reject5_images.u16le", &image_bytes);
    check_or_bless("reject5_expected.txt", text.as_bytes());
}
