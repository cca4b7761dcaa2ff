//! The no_std probe's embedded data and its expected output (`probe/data/`).
//!
//! This test rebuilds the probe's pack and image from seeded synthetic classes and
//! checks the committed files and the host's decisions against them byte for
//! byte. `.ci/run` runs the freestanding probe binary and compares its output with
//! `expected.txt`, so the host and the no_std build must print the same integers.
//! To regenerate after a deliberate change: `SALATR_BLESS=1 cargo test -p atr-model
//! --test probe_data`, then review `git diff probe/data/expected.txt`.

mod common;

use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto};
use atr_model::train::FrontEnd;
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../probe/data")
}

fn check_or_bless(name: &str, bytes: &[u8]) {
    let path = data_dir().join(name);
    if std::env::var_os("SALATR_BLESS").is_some() {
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

#[test]
fn probe_data_matches_the_host() {
    let cls = classes(3, 21, 2);
    let templates = train(&cls, &config(3, 4, 90.0), FrontEnd::Fixed, 6.0, 1, 0.3, 22);
    let pack = pack_bytes(&templates);
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let image = cls[1].image(125.0, 0.5, &mut rng);
    let image_bytes: Vec<u8> = image.iter().flat_map(|v| v.to_le_bytes()).collect();

    let view = Pack::from_bytes(&pack).unwrap();
    let mut scratch = Scratch::<{ ROWS * COLS }>::new();
    let mut text = String::new();
    for (algorithm, max_shift) in [
        (Algorithm::Qmse, 0u8),
        (Algorithm::Mpm, 0),
        (Algorithm::Qmse, 2),
        (Algorithm::Mpm, 2),
    ] {
        let d = classify(
            &view,
            &image,
            Pose::from_millidegrees(127_500),
            &Options { algorithm, max_shift },
            &mut scratch,
        )
        .unwrap();
        write!(
            text,
            "{algorithm} s={max_shift}: class={} bin={} scores=",
            d.class, d.bin
        )
        .unwrap();
        for s in d.scores() {
            write!(text, " {}@{},{}", s.score, s.shift.dr, s.shift.dc).unwrap();
        }
        text.push('\n');
        assert_eq!(d.class, 1, "{algorithm} s={max_shift}");
    }
    // The core's own pose (classify_auto, default refinement), shift radius 0.
    for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
        let opts = Options {
            algorithm,
            max_shift: 0,
        };
        let a = classify_auto(&view, &image, &opts, &AutoOptions::DEFAULT, &mut scratch).unwrap();
        let axis = a.axis.map(|x| x.mdeg);
        write!(
            text,
            "auto {algorithm} s=0: pose_mdeg={} axis_mdeg={} class={} bin={} scores=",
            a.pose.millidegrees(),
            axis.unwrap_or(u32::MAX),
            a.decision.class,
            a.decision.bin
        )
        .unwrap();
        for s in a.decision.scores() {
            write!(text, " {}@{},{}", s.score, s.shift.dr, s.shift.dc).unwrap();
        }
        text.push('\n');
    }
    check_or_bless("probe.atrpack", &pack);
    check_or_bless("probe_image.u16le", &image_bytes);
    check_or_bless("expected.txt", text.as_bytes());
}
