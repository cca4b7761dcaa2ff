//! Joint PGA over a SAL image's speckle looks (`Autofocus::PgaJoint`,
//! `Autofocus::PgaQuadratic`, issue 10): the QPE is the same in every look, so one
//! estimate from all of them. On a vehicle at SA 5 the quadratic joint estimate
//! matches an injected 2 pi QPE and leaves a focused image nearly alone (per-look
//! PGA's own estimate is off by ~0.8 rad RMS on single-look speckle); the image is
//! the same bits with 1 and 2 threads; with one look the joint estimate is per-look
//! PGA.

use std::f64::consts::PI;

use host_gen::geometry::Look;
use host_gen::sim::pga::{PgaOptions, detrend, detrended_rms, pga, pga_estimate};
use host_gen::sim::{Autofocus, JOINT_LOOKS, SalParams, Simulator};

fn avalon() -> Simulator {
    Simulator::new(&host_gen::targets::builtin("avalon").unwrap())
}

/// RMS (detrended) of the joint correction of `sa` looks minus the injected QPE.
fn joint_error(sim: &Simulator, az: f64, qpe: f64, sa: usize, seed: u64, af: Autofocus) -> f64 {
    let p = SalParams {
        sa,
        qpe,
        seed,
        autofocus: af,
        ..SalParams::sal()
    };
    let pl = sim.prepare(Look::new(az, 15.0), &p).unwrap();
    let est = pl.joint_correction(sa, seed).unwrap();
    let mut injected: Vec<f64> = (0..51).map(|m| pl.waveform().qpe_phase(m)).collect();
    detrend(&mut injected);
    detrended_rms(&est.iter().zip(&injected).map(|(a, b)| a - b).collect::<Vec<_>>())
}

#[test]
fn the_joint_quadratic_estimate_matches_the_qpe_on_a_vehicle() {
    let sim = avalon();
    let (mut e0s, mut e2s, mut f2s) = (Vec::new(), Vec::new(), Vec::new());
    for (k, az) in [0.0, 40.0, 95.0, 130.0, 200.0, 250.0, 310.0].into_iter().enumerate() {
        let seed = 20 + k as u64;
        let e0 = joint_error(&sim, az, 0.0, 5, seed, Autofocus::PgaQuadratic);
        let e2 = joint_error(&sim, az, 2.0 * PI, 5, seed, Autofocus::PgaQuadratic);
        let f2 = joint_error(&sim, az, 2.0 * PI, 5, seed, Autofocus::PgaJoint);
        eprintln!(
            "az {az}: SA 5 joint quadratic estimate vs injected: QPE 0 {e0:.3} rad RMS, QPE 2 pi {e2:.3}; joint free-form at 2 pi {f2:.3}"
        );
        e0s.push(e0);
        e2s.push(e2);
        f2s.push(f2);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "mean / max: QPE 0 {:.3} / {:.3}, QPE 2 pi {:.3} / {:.3}, free-form at 2 pi {:.3} / {:.3}",
        mean(&e0s),
        max(&e0s),
        mean(&e2s),
        max(&e2s),
        mean(&f2s),
        max(&f2s)
    );
    // Measured (avalon, el 15, these seeds): QPE 0 mean 0.10, max 0.41 rad (az 0,
    // nose-on); 2 pi mean 0.13, max 0.37; joint free-form at 2 pi mean 0.24, max
    // 0.59. A 2 pi QPE detrended is 1.87 rad RMS; per-look PGA's own error on these
    // histories is ~0.8 (`cargo run --release -p host-gen --example pga_modes`).
    assert!(
        mean(&e0s) < 0.2 && max(&e0s) < 0.5,
        "joint quadratic PGA on focused looks: {e0s:?} rad RMS"
    );
    assert!(
        mean(&e2s) < 0.2 && max(&e2s) < 0.5,
        "joint quadratic PGA at QPE 2 pi: {e2s:?} rad RMS"
    );
    assert!(mean(&e2s) < mean(&f2s), "quadratic {e2s:?} vs free-form {f2s:?}");
}

#[test]
fn joint_images_are_the_same_bits_with_one_and_two_threads() {
    let sim = avalon();
    let look = Look::new(130.0, 15.0);
    for af in [Autofocus::PgaJoint, Autofocus::PgaQuadratic] {
        let p = SalParams {
            sa: 9,
            qpe: 2.0 * PI,
            seed: 5,
            autofocus: af,
            ..SalParams::sal()
        };
        let run = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| sim.image(look, &p).unwrap())
        };
        let one = run(1);
        assert_eq!(one, run(2), "{af:?}");
        assert_eq!(one, sim.image(look, &p).unwrap(), "{af:?}");
        // The correction matters: the image differs from the uncorrected one.
        let plain = sim
            .image(
                look,
                &SalParams {
                    autofocus: Autofocus::None,
                    ..p.clone()
                },
            )
            .unwrap();
        assert_ne!(one, plain, "{af:?}");
    }
}

#[test]
fn one_look_joint_pga_is_per_look_pga() {
    let sim = avalon();
    let look = Look::new(40.0, 15.0);
    let p = |af| SalParams {
        sa: 1,
        qpe: PI,
        seed: 3,
        autofocus: af,
        ..SalParams::sal()
    };
    assert_eq!(
        sim.image(look, &p(Autofocus::PgaJoint)).unwrap(),
        sim.image(look, &p(Autofocus::Pga)).unwrap()
    );
    // And estimating from one history is `pga` on it.
    let pl = sim.prepare(look, &p(Autofocus::None)).unwrap();
    let h = pl.history(3, 0, true);
    let est = pga_estimate(std::slice::from_ref(&h), &PgaOptions::default()).unwrap();
    let mut h2 = h.clone();
    assert_eq!(pga(&mut h2, &PgaOptions::default()).unwrap(), est);
}

#[test]
fn the_joint_estimate_uses_at_most_joint_looks() {
    // Looks beyond JOINT_LOOKS are corrected but not estimated from: the correction
    // of JOINT_LOOKS + 3 looks is that of JOINT_LOOKS.
    let sim = avalon();
    let p = SalParams {
        qpe: PI,
        seed: 4,
        autofocus: Autofocus::PgaQuadratic,
        ..SalParams::sal()
    };
    let pl = sim.prepare(Look::new(95.0, 15.0), &p).unwrap();
    assert_eq!(
        pl.joint_correction(JOINT_LOOKS + 3, 4),
        pl.joint_correction(JOINT_LOOKS, 4)
    );
    assert_ne!(pl.joint_correction(2, 4), pl.joint_correction(3, 4));
    let none = sim.prepare(
        Look::new(95.0, 15.0),
        &SalParams {
            autofocus: Autofocus::Pga,
            ..p.clone()
        },
    );
    assert_eq!(none.unwrap().joint_correction(5, 4), None);
}
