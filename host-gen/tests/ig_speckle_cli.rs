//! The `ig-speckle` source end to end through the command line (issue 10): `host-gen
//! pack --source ig-speckle` builds a pack that `inspect` reports as "ig-speckle",
//! the same seed gives the same bytes whatever the thread count and another seed
//! other bytes; `host-gen ig --speckle-sa` writes a seeded speckled IG; bad values
//! fail in one line.

mod common;

use std::path::PathBuf;

use common::host_gen_threads;
use host_gen::io::npy::read_amplitude_image;

fn tmp(name: &str) -> PathBuf {
    common::tmp("ig-speckle-cli", name)
}

fn assert_one_error_line(stderr: &str, must: &[&str]) {
    let errs: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(errs.len(), 1, "expected one error line: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for m in must {
        assert!(errs[0].contains(m), "{m:?} not in {stderr}");
    }
}

/// A small ig-speckle pack (two classes, 30-degree azimuth step, 3 copies per look).
fn pack(out: &PathBuf, seed: &str, threads: usize, extra: &[&str]) -> Vec<u8> {
    let mut args = vec![
        "pack",
        "--targets",
        "avalon,camry",
        "--source",
        "ig-speckle",
        "--sa",
        "2",
        "--ndups",
        "3",
        "--nq",
        "4",
        "--bin",
        "30",
        "--az-step",
        "30",
        "--seed",
        seed,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (ok, _, err) = host_gen_threads(&args, threads);
    assert!(ok, "{err}");
    std::fs::read(out).unwrap()
}

#[test]
fn pack_is_seeded_thread_count_independent_and_says_its_source() {
    // The same command line (the provenance records it) with 1 and 2 threads.
    let a = pack(&tmp("a1.atrpack"), "5", 1, &[]);
    let b = pack(&tmp("a1.atrpack"), "5", 2, &[]);
    assert!(a == b, "1 and 2 threads gave different packs");
    let c = pack(&tmp("c.atrpack"), "6", 2, &[]);
    assert!(a != c, "seeds 5 and 6 gave the same pack");
    // The copies are random: a QPE-blurred, correlated-model pack differs too.
    let d = pack(
        &tmp("d.atrpack"),
        "5",
        2,
        &["--qpe", "3.14159", "--speckle-model", "correlated"],
    );
    assert!(a != d);
    let (ok, stdout, err) = host_gen_threads(&["inspect", tmp("a1.atrpack").to_str().unwrap(), "--json"], 2);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["source"], "ig-speckle", "{stdout}");
    // The source's parameters in the header and the provenance.
    assert_eq!(
        (&v["sa"], &v["seed"], &v["n_dups"]),
        (&2.into(), &5.into(), &3.into()),
        "{stdout}"
    );
    assert_eq!(v["qpe_rad"], 0.0, "{stdout}");
    assert_eq!(v["provenance"]["source"]["source"], "ig-speckle", "{stdout}");
    assert_eq!(v["provenance"]["command_line"][1], "pack", "{stdout}");
    let (ok, stdout, err) = host_gen_threads(&["inspect", tmp("d.atrpack").to_str().unwrap(), "--json"], 2);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["qpe_rad"].as_f64(), Some(3142.0 / 1000.0), "{stdout}");
    // The table is the result too: on stdout, nothing on stderr.
    let (ok, stdout, err) = host_gen_threads(&["inspect", tmp("a1.atrpack").to_str().unwrap()], 2);
    assert!(ok && err.is_empty(), "{err}");
    assert!(
        stdout.contains("valid template pack") && stdout.contains("ig-speckle"),
        "{stdout}"
    );
}

#[test]
fn expected_levels_pack_is_thread_count_independent_and_first_order_only() {
    let run = |name: &str, threads: usize, extra: &[&str]| {
        let out = tmp(name);
        let mut args = vec![
            "pack",
            "--targets",
            "avalon",
            "--sa",
            "3",
            "--ndups",
            "10",
            "--nq",
            "4",
            "--bin",
            "180",
            "--az-step",
            "120",
            "--out",
        ];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        let (ok, _, err) = host_gen_threads(&args, threads);
        (ok, err, std::fs::read(&out).unwrap_or_default())
    };
    let (ok, err, a) = run("e1.atrpack", 1, &["--source", "ig-speckle", "--expected-levels"]);
    assert!(ok, "{err}");
    let (ok, err, b) = run("e1.atrpack", 2, &["--source", "ig-speckle", "--expected-levels"]);
    assert!(ok, "{err}");
    assert!(a == b, "1 and 2 threads gave different expected-level packs");
    // The provenance records how the pack was trained; inspect shows it.
    let inspect = |json: bool| {
        let p = tmp("e1.atrpack");
        let mut args = vec!["inspect", p.to_str().unwrap()];
        if json {
            args.push("--json");
        }
        let (ok, stdout, err) = host_gen_threads(&args, 2);
        assert!(ok, "{err}");
        stdout
    };
    let v: serde_json::Value = serde_json::from_str(inspect(true).trim()).unwrap();
    assert_eq!(v["provenance"]["source"]["expected_levels"], true, "{v}");
    assert!(inspect(false).contains("\"expected_levels\":true"));
    let (ok, err, c) = run("e1.atrpack", 2, &["--source", "ig-speckle"]);
    assert!(ok, "{err}");
    assert!(a != c, "expected levels gave the Monte Carlo pack");
    let v: serde_json::Value = serde_json::from_str(inspect(true).trim()).unwrap();
    assert_eq!(v["provenance"]["source"]["expected_levels"], false, "{v}");
    for extra in [
        &[
            "--source",
            "ig-speckle",
            "--speckle-model",
            "correlated",
            "--expected-levels",
        ][..],
        &["--source", "sal", "--expected-levels"][..],
    ] {
        let (ok, err, _) = run("e2.atrpack", 2, extra);
        assert!(!ok);
        assert_one_error_line(&err, &["first-order"]);
    }
}

#[test]
fn ig_speckle_sa_writes_a_seeded_speckled_image() {
    let run = |name: &str, extra: &[&str]| {
        let out = tmp(name);
        let mut args = vec![
            "ig",
            "--target",
            "avalon",
            "--az",
            "40",
            "--el",
            "17",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let (ok, _, err) = host_gen_threads(&args, 2);
        assert!(ok, "{err}");
        read_amplitude_image(&out).unwrap()
    };
    let plain = run("plain.npy", &[]);
    let s1 = run("s1.npy", &["--speckle-sa", "1", "--seed", "3"]);
    let s1b = run("s1b.npy", &["--speckle-sa", "1", "--seed", "3"]);
    let s2 = run("s2.npy", &["--speckle-sa", "1", "--seed", "4"]);
    assert_eq!(s1.data, s1b.data);
    assert_ne!(s1.data, s2.data);
    // Same support as the IG (speckle multiplies), but not the IG.
    assert_ne!(s1.data, plain.data);
    for (a, b) in plain.data.iter().zip(&s1.data) {
        assert_eq!(*a == 0.0, *b == 0.0);
    }
    // Unit-mean Gamma(1) intensity: over the lit pixels the mean of I / IG^2 is 1
    // within a few standard errors (1 / sqrt(n)).
    let ratios: Vec<f64> = plain
        .data
        .iter()
        .zip(&s1.data)
        .filter(|(a, _)| **a > 1e-3 * plain.max())
        .map(|(a, b)| (b / a).powi(2))
        .collect();
    let n = ratios.len() as f64;
    let mean = ratios.iter().sum::<f64>() / n;
    assert!(
        n > 200.0 && (mean - 1.0).abs() < 4.0 / n.sqrt(),
        "{n} pixels, mean {mean}"
    );
    // A QPE blurs in cross-range only: the power of each row is kept.
    let blurred = run("q.npy", &["--speckle-sa", "100000", "--seed", "3", "--qpe", "6.283"]);
    for i in 0..51 {
        let p0: f64 = (0..51).map(|j| plain.data[i * 51 + j].powi(2)).sum();
        let p1: f64 = (0..51).map(|j| blurred.data[i * 51 + j].powi(2)).sum();
        assert!(
            (p1 - p0).abs() <= 0.05 * p0.max(1e-6 * plain.max().powi(2)),
            "row {i}: {p0} vs {p1}"
        );
    }
}

#[test]
fn bad_values_fail_in_one_line() {
    let out = tmp("bad.atrpack");
    let o = out.to_str().unwrap();
    let base = [
        "pack",
        "--targets",
        "avalon",
        "--source",
        "ig-speckle",
        "--nq",
        "4",
        "--bin",
        "30",
        "--out",
        o,
    ];
    let with = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        host_gen_threads(&a, 2)
    };
    let (ok, _, err) = with(&["--sa", "0"]);
    assert!(!ok);
    assert_one_error_line(&err, &["--sa 0", "1..=100000"]);
    let (ok, _, err) = with(&["--qpe", "nan"]);
    assert!(!ok);
    assert_one_error_line(&err, &["--qpe NaN", "finite"]);
    let (ok, _, err) = with(&["--speckle-model", "second-order"]);
    assert!(!ok);
    assert_one_error_line(&err, &["second-order"]);
    assert!(!out.exists());
    let npy = tmp("bad.npy");
    let ig = |extra: &[&str]| {
        let mut args = vec![
            "ig",
            "--target",
            "avalon",
            "--az",
            "0",
            "--el",
            "17",
            "--out",
            npy.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        host_gen_threads(&args, 2)
    };
    let (ok, _, err) = ig(&["--speckle-sa", "0"]);
    assert!(!ok);
    assert_one_error_line(&err, &["--speckle-sa 0"]);
    // --seed without --speckle-sa is refused by the parser (it would do nothing).
    let (ok, _, err) = ig(&["--seed", "3"]);
    assert!(!ok, "{err}");
    assert!(!npy.exists());
}
