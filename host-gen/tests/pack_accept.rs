//! `host-gen pack --accept`: thresholds calibrated on held-apart looks go into the
//! pack (the same bytes for the same seed, whatever the thread count), per class or
//! per bin; `--accept none` builds a pack that never rejects; a stale thresholds
//! file beside the pack is removed; a bad target fails in one line.

mod common;

use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::tmp("pack-accept", name)
}

fn pack(out: &Path, threads: usize, extra: &[&str]) -> (bool, String, String) {
    let mut args = vec![
        "pack",
        "--targets",
        "avalon,camry",
        "--source",
        "ig-speckle",
        "--sa",
        "5",
        "--ndups",
        "2",
        "--nq",
        "4",
        "--bin",
        "30",
        "--az-step",
        "30",
        "--seed",
        "4",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    common::host_gen_threads(&args, threads)
}

#[test]
fn accept_writes_seeded_thresholds_into_the_pack() {
    use atr_core::{Algorithm, Pack};
    let (a, b) = (tmp("a.atrpack"), tmp("b.atrpack"));
    let (ok, stdout, err) = pack(&a, 1, &["--accept", "0.9", "--calibrate", "class"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("\"accept\":0.9"), "{stdout}");
    let bytes = std::fs::read(&a).unwrap();
    // The provenance text holds the command line: the same one on 2 threads.
    let (ok, _, err) = pack(&a, 2, &["--accept", "0.9", "--calibrate", "class"]);
    assert!(ok, "{err}");
    assert_eq!(bytes, std::fs::read(&a).unwrap());
    let view = Pack::from_bytes(&bytes).unwrap();
    // Per class: every bin of a class has the same threshold, and each class has one.
    for alg in [Algorithm::Qmse, Algorithm::Mpm] {
        for c in 0..2 {
            let t0 = view.threshold(alg, 0, c);
            assert!(t0.is_some(), "{alg} class {c}");
            assert!((1..12).all(|bin| view.threshold(alg, bin, c) == t0), "{alg} class {c}");
        }
    }
    // The default (per bin, 0.95) has other thresholds; a stale thresholds file
    // beside the pack is removed.
    let side = host_gen::io::thresholds::sidecar(&b);
    std::fs::write(&side, "{}").unwrap();
    let (ok, _, err) = pack(&b, 2, &[]);
    assert!(ok, "{err}");
    assert!(!side.exists());
    let other = std::fs::read(&b).unwrap();
    let view_b = Pack::from_bytes(&other).unwrap();
    assert!((0..12).any(|bin| view_b.threshold(Algorithm::Qmse, bin, 0) != view.threshold(Algorithm::Qmse, bin, 0)));
    // Without rejection: the pack never rejects.
    let (ok, stdout, err) = pack(&b, 2, &["--accept", "none"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("\"accept\":null"), "{stdout}");
    let none = std::fs::read(&b).unwrap();
    let view_n = Pack::from_bytes(&none).unwrap();
    assert!((0..12).all(|bin| view_n.threshold(Algorithm::Mpm, bin, 1).is_none()));
    let (ok, _, err) = pack(&b, 1, &["--accept", "1.5"]);
    assert!(!ok);
    let errs: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert!(errs.len() == 1 && errs[0].contains("--accept 1.5"), "{err}");
}
