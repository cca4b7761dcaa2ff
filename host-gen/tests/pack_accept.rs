//! `host-gen pack --accept`: thresholds calibrated on held-apart looks are written
//! beside the pack (the same bytes for the same seed, whatever the thread count;
//! the pack's own bytes do not depend on calibration), `--accept none` builds
//! without them and removes a stale file, and a bad target fails in one line.

use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("salatr-pack-accept-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn pack(out: &PathBuf, threads: usize, extra: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_host-gen"))
        .args([
            "pack",
            "--targets",
            "avalon,camry",
            "--source",
            "ig-speckle",
            "--sa",
            "5",
        ])
        .args([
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
        ])
        .arg(out)
        .args(extra)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn accept_writes_seeded_thresholds_beside_the_pack() {
    let (a, b) = (tmp("a.atrpack"), tmp("b.atrpack"));
    let side = |p: &PathBuf| host_gen::io::thresholds::sidecar(p);
    let (ok, stdout, err) = pack(&a, 1, &["--accept", "0.9", "--calibrate", "class"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("\"accept\":0.9"), "{stdout}");
    let (ok, _, err) = pack(&b, 2, &["--accept", "0.9", "--calibrate", "class"]);
    assert!(ok, "{err}");
    let bytes = std::fs::read(&a).unwrap();
    assert_eq!(bytes, std::fs::read(&b).unwrap());
    assert_eq!(std::fs::read(side(&a)).unwrap(), std::fs::read(side(&b)).unwrap());
    let cal = host_gen::io::thresholds::read(&side(&a), &bytes).unwrap();
    assert_eq!((cal.accept, cal.looks_per_class.clone()), (0.9, vec![24, 24]));
    // Per class: every bin of a class has the same threshold.
    for t in &cal.tables {
        assert_eq!(t.values.len(), 12 * 2);
        assert!(t.values.chunks(2).all(|bin| bin == &t.values[..2]), "{:?}", t.values);
    }
    // The default (per bin, 0.95) differs in its thresholds, not in the pack.
    let (ok, _, err) = pack(&b, 2, &[]);
    assert!(ok, "{err}");
    assert_eq!(bytes, std::fs::read(&b).unwrap());
    let cal_b = host_gen::io::thresholds::read(&side(&b), &bytes).unwrap();
    assert_ne!(cal_b.tables, cal.tables);
    // Without rejection: no thresholds file (a stale one is removed).
    let (ok, stdout, err) = pack(&b, 2, &["--accept", "none"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("\"accept\":null"), "{stdout}");
    assert!(!side(&b).exists());
    let (ok, _, err) = pack(&b, 1, &["--accept", "1.5"]);
    assert!(!ok);
    let errs: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert!(errs.len() == 1 && errs[0].contains("--accept 1.5"), "{err}");
}
