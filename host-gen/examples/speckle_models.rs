//! How well each ig-speckle model (`host_gen::sim::ig_speckle`) reproduces the
//! statistics of SAL images: for the built-in targets at el 15 and a few azimuths, at
//! SA 1, 5, 20 and 80, the per-pixel mean intensity, the speckle contrast and the
//! neighbour intensity correlation (range and cross-range) of `N` seeded copies of
//! each model against `N` seeded SAL images of the same look.
//!
//! `cargo run --release -p host-gen --example speckle_models [N] [QPE] [AZ,AZ,..]` (N = 24,
//! QPE = 0 radians, azimuths 0,75,130). Statistics are over the pixels whose expected intensity is
//! within 20 dB of the image peak, pooled over targets and azimuths.

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, ig_image};
use host_gen::image::Image;
use host_gen::image::pearson;
use host_gen::sim::ig_speckle::{Correlated, CorrelatedOptions, first_order, qpe_blur};
use host_gen::sim::speckle::derive_seed;
use host_gen::sim::{SalParams, Simulator};
use host_gen::targets::{builtin, builtin_names};
use rayon::prelude::*;

/// Per-look statistics of `imgs` (amplitude) on `support`.
struct Stats {
    mean: Vec<f64>,
    contrast: f64,
    rho_r: f64,
    rho_c: f64,
}

fn stats(imgs: &[Image], support: &[usize], cols: usize) -> Stats {
    let npix = imgs[0].data.len();
    let n = imgs.len() as f64;
    let int: Vec<Vec<f64>> = imgs.iter().map(|i| i.data.iter().map(|a| a * a).collect()).collect();
    let mean: Vec<f64> = (0..npix).map(|k| int.iter().map(|v| v[k]).sum::<f64>() / n).collect();
    let var: Vec<f64> = (0..npix)
        .map(|k| int.iter().map(|v| (v[k] - mean[k]).powi(2)).sum::<f64>() / (n - 1.0))
        .collect();
    let contrast = support
        .iter()
        .map(|&k| var[k].sqrt() / mean[k].max(1e-300))
        .sum::<f64>()
        / support.len() as f64;
    let rho = |d: usize| {
        let (mut s, mut c) = (0.0, 0);
        for &k in support {
            let k2 = k + d;
            if k2 >= npix || (d == 1 && k2.is_multiple_of(cols)) || !support.contains(&k2) {
                continue;
            }
            let cov = int.iter().map(|v| (v[k] - mean[k]) * (v[k2] - mean[k2])).sum::<f64>() / (n - 1.0);
            s += cov / (var[k] * var[k2]).sqrt().max(1e-300);
            c += 1;
        }
        s / c.max(1) as f64
    };
    Stats {
        contrast,
        rho_r: rho(cols),
        rho_c: rho(1),
        mean,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(24);
    let qpe: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let azimuths: Vec<f64> = args
        .get(3)
        .map(|s| s.split(',').filter_map(|a| a.parse().ok()).collect())
        .unwrap_or_else(|| vec![0.0, 75.0, 130.0]);
    let sas = [1usize, 5, 20, 80];
    let models: Vec<(String, Option<usize>)> = std::iter::once(("first-order".to_string(), None))
        .chain(
            [0usize, 5, 30, 100]
                .iter()
                .map(|&k| (format!("correlated RL{k}"), Some(k))),
        )
        .collect();
    // rows[(sa, model)] = (mean-map Pearson, mean power ratio, contrast, rho_r, rho_c) summed.
    let mut acc = vec![[0.0f64; 5]; sas.len() * (models.len() + 1)];
    let mut looks = 0usize;
    let t0 = std::time::Instant::now();
    for name in builtin_names() {
        let mesh = builtin(name).expect("built-in target");
        let sim = Simulator::new(&mesh);
        for (ia, &az) in azimuths.iter().enumerate() {
            let look = Look::new(az, 15.0);
            let p = SalParams {
                qpe,
                ..SalParams::sal()
            };
            let igp = IgParams {
                spec: p.grid_spec(),
                ..IgParams::default()
            };
            let ig = ig_image(sim.scene(), &mesh, look, &igp).expect("IG image");
            let prep = sim.prepare(look, &p).expect("SAL look");
            let target = qpe_blur(&ig, qpe).expect("blur");
            let peak = target.max().powi(2);
            let support: Vec<usize> = (0..target.data.len())
                .filter(|&k| target.data[k].powi(2) > 0.01 * peak)
                .collect();
            let corr: Vec<Correlated> = models
                .iter()
                .filter_map(|m| m.1)
                .map(|k| Correlated::new(&ig, &CorrelatedOptions { qpe, rl_iterations: k }).expect("model"))
                .collect();
            looks += 1;
            for (is, &sa) in sas.iter().enumerate() {
                let base = derive_seed(derive_seed(7, ia as u64), sa as u64);
                let sal: Vec<Image> = (0..n)
                    .into_par_iter()
                    .map(|s| prep.image(sa, derive_seed(base, s as u64)))
                    .collect();
                let ref_stats = stats(&sal, &support, ig.cols);
                let mut sets: Vec<Vec<Image>> = vec![
                    (0..n)
                        .into_par_iter()
                        .map(|s| first_order(&target, sa, derive_seed(base ^ 1, s as u64)).expect("copy"))
                        .collect(),
                ];
                for c in &corr {
                    sets.push(c.copies(sa, n, base ^ 2).expect("copies"));
                }
                let row = |slot: &mut [f64; 5], st: &Stats| {
                    slot[0] += pearson(&st.mean, &ref_stats.mean);
                    slot[1] += st.mean.iter().sum::<f64>() / ref_stats.mean.iter().sum::<f64>();
                    slot[2] += st.contrast;
                    slot[3] += st.rho_r;
                    slot[4] += st.rho_c;
                };
                let w = models.len() + 1;
                row(&mut acc[is * w], &ref_stats);
                for (im, set) in sets.iter().enumerate() {
                    let st = stats(set, &support, ig.cols);
                    row(&mut acc[is * w + im + 1], &st);
                }
            }
        }
        eprintln!("{name}: done ({:.0} s)", t0.elapsed().as_secs_f64());
    }
    println!(
        "{} looks (built-in targets x az {azimuths:?}, el 15), QPE {qpe}, {n} images per model and look; pixels within 20 dB of the peak",
        looks
    );
    println!("| SA | model | mean-map r vs SAL | mean power / SAL | contrast | rho range | rho cross |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    let names: Vec<String> = std::iter::once("SAL (reference)".to_string())
        .chain(models.iter().map(|m| m.0.clone()))
        .collect();
    for (is, sa) in sas.iter().enumerate() {
        for (im, nm) in names.iter().enumerate() {
            let a = acc[is * names.len() + im];
            let l = looks as f64;
            println!(
                "| {sa} | {nm} | {:.4} | {:.3} | {:.3} | {:.3} | {:.3} |",
                a[0] / l,
                a[1] / l,
                a[2] / l,
                a[3] / l,
                a[4] / l
            );
        }
    }
    eprintln!("total {:.0} s", t0.elapsed().as_secs_f64());
}
