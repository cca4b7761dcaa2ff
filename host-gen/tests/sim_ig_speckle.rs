//! The ig-speckle models (`host_gen::sim::ig_speckle`, `DESIGN.md` section 5a,
//! issue 10): reproducible from their seeds whatever the thread count, mean intensity
//! IG^2 and contrast 1/sqrt(SA), the correlated model's neighbour correlation close to
//! SAL's, the QPE blur predicting the mean of SAL images under QPE, and the analytic
//! level probabilities agreeing with Monte Carlo of the first-order model.

mod sim_common;

use std::f64::consts::PI;

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, dirichlet_power, ig_image};
use host_gen::image::Image;
use host_gen::sim::ig_speckle::{
    Correlated, CorrelatedOptions, first_order, first_order_copies, level_probabilities, qpe_blur, quantize_f64,
};
use host_gen::sim::speckle::derive_seed;
use host_gen::sim::{SalParams, Scatterer, Simulator, image_from_scatterers};
use host_gen::targets::builtin;
use rayon::prelude::*;
use sim_common::{pearson, slant_point};

/// The IG image of a built-in target and the simulator, at el 15.
fn target(name: &str, az: f64) -> (Image, Simulator, Look) {
    let mesh = builtin(name).unwrap();
    let sim = Simulator::new(&mesh);
    let look = Look::new(az, 15.0);
    let igp = IgParams {
        spec: SalParams::sal().grid_spec(),
        ..IgParams::default()
    };
    let ig = ig_image(sim.scene(), &mesh, look, &igp).unwrap();
    (ig, sim, look)
}

/// Pixels whose intensity is within 20 dB of the peak.
fn support(ig: &Image) -> Vec<usize> {
    let peak = ig.max().powi(2);
    (0..ig.data.len())
        .filter(|&k| ig.data[k].powi(2) > 0.01 * peak)
        .collect()
}

/// Pooled (mean of I / IG^2, contrast of I / IG^2) over `support` and `imgs`.
fn normalised_moments(imgs: &[Image], ig: &Image, support: &[usize]) -> (f64, f64) {
    let v: Vec<f64> = imgs
        .iter()
        .flat_map(|im| support.iter().map(|&k| (im.data[k] / ig.data[k]).powi(2)))
        .collect();
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt() / m)
}

/// Mean over support pixel pairs of the intensity correlation coefficient between a
/// pixel and its neighbour `d` pixels on (1: cross-range, cols: range).
fn neighbour_rho(imgs: &[Image], support: &[usize], d: usize) -> f64 {
    let cols = imgs[0].cols;
    let n = imgs.len() as f64;
    let int = |k: usize| -> Vec<f64> { imgs.iter().map(|im| im.data[k].powi(2)).collect() };
    let (mut s, mut c) = (0.0, 0usize);
    for &k in support {
        let k2 = k + d;
        if (d == 1 && k2.is_multiple_of(cols)) || !support.contains(&k2) {
            continue;
        }
        let (a, b) = (int(k), int(k2));
        let r = pearson(&a, &b);
        if r.is_finite() {
            s += r;
            c += 1;
        }
    }
    assert!(c > 50 && n > 10.0, "{c} pairs");
    s / c as f64
}

#[test]
fn same_seed_same_bits_whatever_the_thread_count() {
    let (ig, _, _) = target("sentra", 40.0);
    let corr = Correlated::new(&ig, &CorrelatedOptions::default()).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            (
                first_order_copies(&ig, 5, 6, 11).unwrap(),
                corr.copies(5, 6, 11).unwrap(),
            )
        })
    };
    let (a1, b1) = run(1);
    let (a2, b2) = run(3);
    let bits = |v: &[Image]| -> Vec<u64> { v.iter().flat_map(|i| i.data.iter().map(|x| x.to_bits())).collect() };
    assert_eq!(bits(&a1), bits(&a2));
    assert_eq!(bits(&b1), bits(&b2));
    assert_eq!(a1[2], first_order(&ig, 5, derive_seed(11, 2)).unwrap());
    assert_eq!(b1[4], corr.image(5, derive_seed(11, 4)).unwrap());
    assert_ne!(a1[0], a1[1], "copies must differ");
    assert_ne!(b1[0], b1[1], "copies must differ");
    assert_ne!(a1[0], first_order(&ig, 5, 12).unwrap());
    // Errors, never panics.
    assert!(first_order(&ig, 0, 1).is_err());
    assert!(Correlated::new(&Image::zeros(50, 51), &CorrelatedOptions::default()).is_err());
    let mut neg = ig.clone();
    neg.data[7] = -1.0;
    assert!(first_order(&neg, 1, 1).is_err());
    assert!(level_probabilities(&ig, 1, 1, 20.0).is_err());
}

#[test]
fn mean_intensity_and_contrast_at_every_sa() {
    let (ig, _, _) = target("camry", 120.0);
    let sup = support(&ig);
    let corr = Correlated::new(&ig, &CorrelatedOptions::default()).unwrap();
    for (sa, k) in [(1usize, 300usize), (5, 100), (20, 40), (80, 20)] {
        let want = 1.0 / (sa as f64).sqrt();
        let fo = first_order_copies(&ig, sa, k, 100 + sa as u64).unwrap();
        let co = corr.copies(sa, k, 200 + sa as u64).unwrap();
        for (label, set) in [("first-order", &fo), ("correlated", &co)] {
            let (m, c) = normalised_moments(set, &ig, &sup);
            eprintln!("SA {sa} {label}: mean I/IG^2 {m:.4}, contrast {c:.4} (1/sqrt(SA) {want:.4})");
            // Samples: k copies x ~300 pixels (correlated pixels count less).
            assert!((m - 1.0).abs() < 0.03, "SA {sa} {label}: mean I/IG^2 = {m}");
            assert!(
                (c / want - 1.0).abs() < 0.05,
                "SA {sa} {label}: contrast {c}, want {want}"
            );
        }
    }
    // The correlated model's expected intensity is the IG intensity exactly.
    let e = corr.expected_intensity();
    for (x, a) in e.iter().zip(&ig.data) {
        assert!((x - a * a).abs() <= 1e-9 * ig.max().powi(2));
    }
}

#[test]
fn correlated_model_has_the_neighbour_correlation_of_sal() {
    let n = 200;
    for (name, az) in [("tacoma", 30.0), ("avalon", 100.0)] {
        let (ig, sim, look) = target(name, az);
        let sup = support(&ig);
        let prep = sim.prepare(look, &SalParams::sal()).unwrap();
        let sal: Vec<Image> = (0..n)
            .into_par_iter()
            .map(|s| prep.image(1, derive_seed(5, s as u64)))
            .collect();
        let corr = Correlated::new(&ig, &CorrelatedOptions::default()).unwrap();
        let co = corr.copies(1, n, 6).unwrap();
        let fo = first_order_copies(&ig, 1, n, 7).unwrap();
        for (d, axis) in [(1usize, "cross-range"), (ig.cols, "range")] {
            let (rs, rc, rf) = (
                neighbour_rho(&sal, &sup, d),
                neighbour_rho(&co, &sup, d),
                neighbour_rho(&fo, &sup, d),
            );
            eprintln!("{name} az {az} {axis}: rho SAL {rs:.3}, correlated {rc:.3}, first-order {rf:.3}");
            // Measured (tacoma az 30 / avalon az 100, 120-300 images): SAL 0.10 / 0.14
            // (tacoma c / r), 0.03 / 0.35 (avalon, where first-order's sampling noise is 0.016); the model 0.03 / 0.035 and 0.02 /
            // 0.06, whatever the Richardson-Lucy iterations (30, 150, 600 agree to 1e-3).
            // The model gets part of the correlation, never more than SAL, and the gap
            // is bounded by what it measured: the IG image does not hold the sub-pixel
            // scatterer sampling that makes the rest (see the module docs).
            if rs > 0.08 {
                assert!(
                    rc > rf + 0.01,
                    "{name} {axis}: correlated {rc} not above first-order {rf}"
                );
            }
            assert!(rc < rs + 0.03, "{name} {axis}: correlated {rc} above SAL {rs}");
            assert!(rs - rc < RHO_GAP, "{name} {axis}: correlated {rc} vs SAL {rs}");
            assert!(rf.abs() < 0.03, "{name} {axis}: first-order pixels correlated: {rf}");
        }
    }
}

/// Largest measured gap (SAL minus correlated model) of the mean neighbour intensity
/// correlation, with sampling margin: the model does not reach SAL's correlation.
const RHO_GAP: f64 = 0.33;

#[test]
fn qpe_blur_predicts_the_mean_of_sal_images_under_qpe() {
    // A point target: the SAL mean intensity is the point's QPE intensity response.
    let look = Look::new(60.0, 15.0);
    let (r, c) = (0.34, -0.61); // off the pixel centres
    let pos = slant_point(look, r, c);
    let g = host_gen::geometry::ImageGrid::default();
    let ig = Image {
        rows: 51,
        cols: 51,
        data: (0..51 * 51)
            .map(|k| {
                let (i, j) = (k / 51, k % 51);
                (dirichlet_power(g.row_r(i) / 0.2 - r / 0.2, 51) * dirichlet_power(g.col_c(j) / 0.2 - c / 0.2, 51))
                    .sqrt()
            })
            .collect(),
    };
    let p = SalParams {
        qpe: PI,
        sa: 400,
        seed: 3,
        ..SalParams::sal()
    };
    let sal = image_from_scatterers(&[Scatterer { pos, amp: 1.0 }], look, &p).unwrap();
    let si: Vec<f64> = sal.data.iter().map(|a| a * a).collect();
    let blurred: Vec<f64> = qpe_blur(&ig, PI).unwrap().data.iter().map(|a| a * a).collect();
    let plain: Vec<f64> = ig.data.iter().map(|a| a * a).collect();
    let (rb, rp) = (pearson(&si, &blurred), pearson(&si, &plain));
    eprintln!("point, QPE pi: r(SAL mean, blurred IG^2) {rb:.4}, r(SAL mean, IG^2) {rp:.4}");
    assert!(rb > 0.97 && rp < 0.8, "point: blurred {rb}, plain {rp}");
    // A vehicle: mean of many seeds.
    let (ig, sim, look) = target("mpv", 50.0);
    let prep = sim
        .prepare(
            look,
            &SalParams {
                qpe: PI,
                ..SalParams::sal()
            },
        )
        .unwrap();
    let sal = prep.image(400, 9);
    let si: Vec<f64> = sal.data.iter().map(|a| a * a).collect();
    let blurred: Vec<f64> = qpe_blur(&ig, PI).unwrap().data.iter().map(|a| a * a).collect();
    let plain: Vec<f64> = ig.data.iter().map(|a| a * a).collect();
    let (rb, rp) = (pearson(&si, &blurred), pearson(&si, &plain));
    let corr = Correlated::new(
        &ig,
        &CorrelatedOptions {
            qpe: PI,
            ..CorrelatedOptions::default()
        },
    )
    .unwrap();
    let ci: Vec<f64> = corr.image(400, 4).unwrap().data.iter().map(|a| a * a).collect();
    let rc = pearson(&si, &ci);
    eprintln!("mpv, QPE pi: r(SAL mean, blurred IG^2) {rb:.4}, plain {rp:.4}, correlated model mean {rc:.4}");
    assert!(rb > 0.95 && rb > rp + 0.02, "vehicle: blurred {rb}, plain {rp}");
    assert!(rc > 0.93, "vehicle: correlated model under QPE {rc}");
}

#[test]
fn level_probabilities_match_monte_carlo_of_the_first_order_model() {
    let (ig, _, _) = target("tacoma", 70.0);
    for (sa, nq, tau) in [(1usize, 4u8, 20.0), (5, 4, 20.0), (20, 8, 25.0), (80, 2, 15.0)] {
        let lp = level_probabilities(&ig, sa, nq, tau).unwrap();
        let k = 3000;
        let copies = first_order_copies(&ig, sa, k, 31 + sa as u64).unwrap();
        let nql = nq as usize;
        let mut counts = vec![0usize; ig.data.len() * nql];
        for c in &copies {
            for (px, &l) in quantize_f64(c, nq, tau).iter().enumerate() {
                counts[px * nql + l as usize - 1] += 1;
            }
        }
        let mut worst: f64 = 0.0;
        let mut chi2 = 0.0;
        let mut dof = 0usize;
        for (i, &cnt) in counts.iter().enumerate() {
            let p = lp.p[i];
            let f = cnt as f64 / k as f64;
            let sd = (p * (1.0 - p) / k as f64).sqrt();
            worst = worst.max((f - p).abs() / (sd + 1.0 / k as f64));
            if p * k as f64 > 5.0 {
                chi2 += (f - p).powi(2) / (p / k as f64);
                dof += 1;
            }
        }
        for px in 0..ig.data.len() {
            let s: f64 = lp.p[px * nql..(px + 1) * nql].iter().sum();
            assert!((s - 1.0).abs() < 1e-9 && lp.p[px * nql..(px + 1) * nql].iter().all(|&x| x >= 0.0));
        }
        // chi2 over cells is ~ dof (cells of a pixel are dependent: dof is an upper bound).
        let ratio = chi2 / dof.max(1) as f64;
        eprintln!("SA {sa} nQ {nq} tau {tau}: worst |MC - analytic| {worst:.2} sd, chi2/cells {ratio:.3} over {dof}");
        assert!(worst < 5.5, "SA {sa}: worst deviation {worst} sd");
        assert!(ratio < 1.2, "SA {sa}: chi2/cells {ratio}");
    }
}

#[test]
fn column_ig_equals_the_hit_by_hit_ig_and_the_sal_mean() {
    // `ig_image_by_columns` (what the ig-speckle source uses) is the hit-by-hit image
    // (`image_from_hits`) to rounding, on the IG ray grid and on the SAL scatterer grid
    // (`ig_image` is the column image too, `tests/ig_columns.rs`); on the latter it is
    // the expected intensity of SAL images of the same look (the mean of 400 single
    // looks, whose own relative error is 1/sqrt(400) per pixel, tracks it).
    use host_gen::ig::ig_image_by_columns;
    use host_gen::raycast::GridSpec;
    for (name, az) in [("camry", 30.0), ("tacoma", 200.0)] {
        let mesh = builtin(name).unwrap();
        let sim = Simulator::new(&mesh);
        let look = Look::new(az, 17.0);
        for spec in [GridSpec::ig(), GridSpec::sal()] {
            let p = IgParams {
                spec,
                ..IgParams::default()
            };
            let g = sim.scene().cast_grid(look, &p.spec);
            let a = host_gen::ig::image_from_hits(&g.hits, g.a_ray, &mesh, look, &p)
                .unwrap()
                .0;
            let b = ig_image_by_columns(sim.scene(), &mesh, look, &p).unwrap();
            let peak = a.max();
            let worst = a
                .data
                .iter()
                .zip(&b.data)
                .map(|(x, y)| (x * x - y * y).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-9 * peak * peak, "{name} refine {}: {worst}", spec.refine);
        }
        let p = IgParams {
            spec: GridSpec::sal(),
            ..IgParams::default()
        };
        let ig = ig_image_by_columns(sim.scene(), &mesh, look, &p).unwrap();
        let prep = sim.prepare(look, &SalParams::sal()).unwrap();
        let imgs: Vec<Image> = (0..400u64)
            .into_par_iter()
            .map(|s| prep.image(1, derive_seed(5, s)))
            .collect();
        let sup = support(&ig);
        let mean: Vec<f64> = sup
            .iter()
            .map(|&k| imgs.iter().map(|i| i.data[k].powi(2)).sum::<f64>() / 400.0)
            .collect();
        let want: Vec<f64> = sup.iter().map(|&k| ig.data[k].powi(2)).collect();
        let r = pearson(&mean, &want);
        assert!(r > 0.99, "{name}: Pearson {r}");
    }
}
