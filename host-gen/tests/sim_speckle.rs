//! Speckle statistics and reproducibility of simulated SAL images (`DESIGN.md`
//! section 5, imaging-notes section 3).

mod sim_common;

use host_gen::geometry::{ImageGrid, Look};
use host_gen::sim::{SalParams, Simulator};
use sim_common::plate;

/// Intensity contrast (std / mean) pooled over the plate's interior pixels and
/// `seeds` images of `sa` looks each.
fn plate_contrast(sim: &Simulator, look: Look, sa: usize, seeds: u64) -> f64 {
    let p = SalParams { sa, ..SalParams::sal() };
    let prep = sim.prepare(look, &p).unwrap();
    let g = ImageGrid::default();
    // Interior: pixel centres whose ground point lies 0.6 m inside the 4 m plate.
    let interior: Vec<usize> = (0..g.rows * g.cols)
        .filter(|&k| {
            let (r, c) = (g.row_r(k / g.cols), g.col_c(k % g.cols));
            // At az 0 a ground point (x, y, 0) has r = -x cos(th), c = y.
            let x = -r / look.el_deg.to_radians().cos();
            x.abs() < 1.4 && c.abs() < 1.4
        })
        .collect();
    assert!(interior.len() > 150, "{} interior pixels", interior.len());
    let mut v = Vec::new();
    for seed in 0..seeds {
        let img = prep.image(sa, 1000 + seed);
        v.extend(interior.iter().map(|&k| img.data[k] * img.data[k]));
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    var.sqrt() / mean
}

#[test]
fn single_and_multi_look_contrast_of_a_flat_plate() {
    // A 4 m horizontal plate, seen at el 17: lit at cos(gamma) = sin(17).
    let sim = Simulator::new(&plate(2.0, 0.0));
    let look = Look::new(0.0, 17.0);
    let c1 = plate_contrast(&sim, look, 1, 40);
    eprintln!("SA 1: contrast {c1:.3}");
    assert!(
        (c1 - 1.0).abs() < 0.10,
        "single-look intensity contrast {c1}, expected 1 within 10%"
    );
    for (sa, seeds) in [(2, 20), (5, 12), (20, 8), (80, 6)] {
        let c = plate_contrast(&sim, look, sa, seeds);
        let want = 1.0 / (sa as f64).sqrt();
        eprintln!("SA {sa}: contrast {c:.4}, 1/sqrt(n) = {want:.4}");
        assert!(
            (c / want - 1.0).abs() < 0.15,
            "SA {sa}: contrast {c}, expected {want} within 15%"
        );
    }
}

#[test]
fn mean_intensity_matches_the_ig_amplitude_squared() {
    // E[SAL^2] = IG amplitude^2 pixelwise: same scatterers, same fc, same PSF.
    let mesh = plate(2.0, 0.0);
    let sim = Simulator::new(&mesh);
    let look = Look::new(20.0, 17.0);
    let p = SalParams {
        sa: 400,
        seed: 5,
        ..SalParams::sal()
    };
    let sal = sim.image(look, &p).unwrap();
    let igp = host_gen::ig::IgParams {
        spec: p.grid_spec(),
        ..Default::default()
    };
    let ig = host_gen::ig::ig_image(sim.scene(), &mesh, look, &igp).unwrap();
    let peak = ig.max();
    let mut worst: f64 = 0.0;
    for (a, b) in sal.data.iter().zip(&ig.data) {
        if *b > 0.3 * peak {
            worst = worst.max((a * a / (b * b) - 1.0).abs());
        }
    }
    // 400 looks: relative std of a mean of exponential intensities is 0.05.
    assert!(worst < 0.25, "worst relative intensity deviation {worst}");
    let ratio = sal.power() / ig.power();
    assert!((ratio - 1.0).abs() < 0.02, "total power SAL / IG = {ratio}");
}

#[test]
fn same_seed_same_bits_and_thread_count_does_not_matter() {
    let sim = Simulator::new(&plate(2.0, 0.3));
    let look = Look::new(37.0, 17.0);
    let p = SalParams {
        sa: 9,
        seed: 42,
        qpe: 1.0,
        ..SalParams::sal()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| sim.image(look, &p).unwrap())
    };
    let a = run(1);
    let b = run(2);
    let c = run(3);
    assert_eq!(
        a.data.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.data.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a, c);
    assert_eq!(a, sim.image(look, &p).unwrap());
    let other = sim.image(look, &SalParams { seed: 43, ..p.clone() }).unwrap();
    assert_ne!(a, other, "a new seed must give new speckle");
    // The sweep too.
    let az = [0.0, 10.0, 20.0, 30.0, 40.0];
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let pool2 = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let s1 = pool1.install(|| sim.sweep(17.0, &az, &p).unwrap());
    let s2 = pool2.install(|| sim.sweep(17.0, &az, &p).unwrap());
    assert_eq!(s1, s2);
}

#[test]
fn a_target_outside_the_scene_is_an_error_not_a_wrap() {
    let sim = Simulator::new(&plate(4.5, 0.0));
    let e = sim.image(Look::new(45.0, 17.0), &SalParams::sal()).unwrap_err();
    assert!(e.to_string().contains("does not fit"), "{e}");
    let e = sim.image(Look::new(45.0, 17.0), &SalParams::sar()).unwrap_err();
    assert!(e.to_string().contains("does not fit"), "{e}");
    // Bad parameters are errors too, never panics.
    for bad in [
        SalParams {
            sa: 0,
            ..SalParams::sal()
        },
        SalParams {
            qpe: f64::NAN,
            ..SalParams::sal()
        },
        SalParams {
            refine: 0,
            ..SalParams::sal()
        },
        SalParams {
            lambda: -1.0,
            ..SalParams::sal()
        },
        SalParams {
            grid: ImageGrid {
                rows: 0,
                cols: 51,
                pitch: 0.2,
            },
            ..SalParams::sal()
        },
    ] {
        assert!(sim.image(Look::new(0.0, 17.0), &bad).is_err(), "{bad:?}");
    }
    assert!(sim.image(Look::new(0.0, 0.0), &SalParams::sal()).is_err());
    assert!(sim.image(Look::new(f64::NAN, 17.0), &SalParams::sal()).is_err());
}
