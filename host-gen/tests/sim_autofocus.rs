//! PGA through the simulator (`SalParams::autofocus`, issue 10): a vehicle's SAL image
//! blurred by a 2 pi QPE and autofocused per speckle look is close to the unblurred
//! image of the same speckle draw, far closer than the blurred one; `--autofocus pga`
//! in `host-gen sal` does the same; the default (none) leaves images unchanged.

use std::f64::consts::PI;
use std::process::Command;

use host_gen::geometry::Look;
use host_gen::io::npy::read_amplitude_image;
use host_gen::sim::{Autofocus, Image, SalParams, Simulator};

/// Pearson correlation of two images' intensities.
fn correlation(a: &Image, b: &Image) -> f64 {
    let x: Vec<f64> = a.data.iter().map(|v| v * v).collect();
    let y: Vec<f64> = b.data.iter().map(|v| v * v).collect();
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (p, q) in x.iter().zip(&y) {
        sxy += (p - mx) * (q - my);
        sxx += (p - mx) * (p - mx);
        syy += (q - my) * (q - my);
    }
    sxy / (sxx * syy).sqrt()
}

#[test]
fn pga_refocuses_a_vehicle_blurred_by_a_two_pi_qpe() {
    let sim = Simulator::new(&host_gen::targets::builtin("avalon").unwrap());
    for (az, sa, seed) in [(40.0, 1, 7), (130.0, 4, 8), (250.0, 1, 9)] {
        let look = Look::new(az, 15.0);
        let base = SalParams {
            sa,
            seed,
            ..SalParams::sal()
        };
        let focused = sim.image(look, &base).unwrap();
        let blurred = sim
            .image(
                look,
                &SalParams {
                    qpe: 2.0 * PI,
                    ..base.clone()
                },
            )
            .unwrap();
        let pga = SalParams {
            qpe: 2.0 * PI,
            autofocus: Autofocus::Pga,
            ..base.clone()
        };
        let refocused = sim.image(look, &pga).unwrap();
        // Autofocus on an unblurred history changes little.
        let still = sim
            .image(
                look,
                &SalParams {
                    autofocus: Autofocus::Pga,
                    ..base.clone()
                },
            )
            .unwrap();
        let (rb, rp, r0) = (
            correlation(&focused, &blurred),
            correlation(&focused, &refocused),
            correlation(&focused, &still),
        );
        eprintln!(
            "az {az} SA {sa}: intensity correlation with the QPE 0 image: QPE 2 pi {rb:.3}, with PGA {rp:.3}; QPE 0 with PGA {r0:.3}"
        );
        // Measured (avalon, el 15): blurred 0.40-0.57, refocused 0.93-1.00, focused
        // with PGA 0.94-1.00 (at SA 1 the speckle limits PGA's estimate a little).
        assert!(rb < 0.7, "az {az}: the 2 pi QPE should blur: {rb}");
        assert!(
            rp > 0.9 && rp > rb + 0.3,
            "az {az}: PGA should refocus: {rp} (blurred {rb})"
        );
        assert!(r0 > 0.9, "az {az}: PGA should not disturb a focused image much: {r0}");
        // Deterministic: same parameters, same bits.
        assert_eq!(sim.image(look, &pga).unwrap(), refocused);
    }
}

#[test]
fn sal_cli_autofocus_flag() {
    let d = std::env::temp_dir().join(format!("salatr-autofocus-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = d.join(name);
        let mut args = vec![
            "sal",
            "--target",
            "avalon",
            "--az",
            "40",
            "--el",
            "15",
            "--seed",
            "7",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_host-gen"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{err}");
        (read_amplitude_image(&out).unwrap(), err)
    };
    let (focused, _) = run("f.npy", &[]);
    let (none, _) = run("n.npy", &["--autofocus", "none"]);
    assert_eq!(focused, none);
    let (blurred, _) = run("b.npy", &["--qpe", "6.2832"]);
    let (pga, err) = run("p.npy", &["--qpe", "6.2832", "--autofocus", "pga"]);
    assert!(err.contains("autofocus Pga"), "{err}");
    assert!(correlation(&focused, &pga) > correlation(&focused, &blurred) + 0.3);
    let (quad, err) = run("q.npy", &["--qpe", "6.2832", "--autofocus", "pga-quadratic"]);
    assert!(err.contains("autofocus PgaQuadratic"), "{err}");
    assert!(correlation(&focused, &quad) > correlation(&focused, &blurred) + 0.3);
    let o = Command::new(env!("CARGO_BIN_EXE_host-gen"))
        .args([
            "sal",
            "--target",
            "avalon",
            "--az",
            "40",
            "--el",
            "15",
            "--autofocus",
            "full",
        ])
        .args(["--out", d.join("x.npy").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("full"));
}
