//! What SAL images have that ig-speckle images lack (issue 10), measured on the
//! statistics that set the templates: the mean intensity image, the per-image peak
//! (which sets the quantization floor and boundaries) and the quantized levels.
//!
//! For the built-in targets at el 17 and a few azimuths: `E[SAL^2]` from `N` single
//! SAL looks against the IG intensity at the IG ray grid (refine 1, what the
//! ig-speckle source uses) and at the SAL scatterer grid (refine 2); then, at SA 1, 5,
//! 20 and 80, `N` SAL images against `N` copies of each model: the mean of
//! `max(image^2) / max(E[SAL^2])`, the fraction of support pixels above the 20 dB
//! floor, and the mean absolute difference of the nQ 4 mean-level map (the QMSE
//! template of one look) from SAL's.
//!
//! `cargo run --release -p host-gen --example sal_gap [N] [AZ,AZ,..]` (N = 100,
//! azimuths 0,75,130,200).

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, ig_image};
use host_gen::image::Image;
use host_gen::image::pearson;
use host_gen::raycast::GridSpec;
use host_gen::sim::ig_speckle::{Correlated, CorrelatedOptions, first_order, quantize_f64};
use host_gen::sim::speckle::derive_seed;
use host_gen::sim::{SalParams, Simulator};
use host_gen::targets::{builtin, builtin_names};
use rayon::prelude::*;

/// (peak ratio, fraction of support above the floor, mean-level map, level histogram).
fn level_stats(imgs: &[Image], ref_peak: f64, support: &[usize], nq: u8) -> (f64, f64, Vec<f64>, Vec<f64>) {
    let n = imgs.len() as f64;
    let npix = imgs[0].data.len();
    let mut peak = 0.0;
    let mut above = 0.0;
    let mut mean = vec![0.0; npix];
    let mut hist = vec![0.0; nq as usize];
    for img in imgs {
        peak += img.max().powi(2) / ref_peak;
        let q = quantize_f64(img, nq, 20.0);
        for (m, &l) in mean.iter_mut().zip(&q) {
            *m += l as f64 / n;
        }
        for &k in support {
            if q[k] > 1 {
                above += 1.0;
            }
            hist[q[k] as usize - 1] += 1.0;
        }
    }
    let tot: f64 = hist.iter().sum();
    hist.iter_mut().for_each(|h| *h /= tot);
    (peak / n, above / (n * support.len() as f64), mean, hist)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let azimuths: Vec<f64> = args
        .get(2)
        .map(|s| s.split(',').filter_map(|a| a.parse().ok()).collect())
        .unwrap_or_else(|| vec![0.0, 75.0, 130.0, 200.0]);
    let sas = [1usize, 5, 20, 80];
    let names = ["SAL", "fo IG1", "fo IG2", "fo E[SAL]", "corr IG1", "corr IG2"];
    // acc[sa][model] = (peak ratio, above-floor fraction, mean-level MAD vs SAL, hist L1 vs SAL).
    let mut acc = vec![vec![[0.0f64; 4]; names.len()]; sas.len()];
    // Mean images: (r IG1, r IG2, power IG1/E, power IG2/E, peak IG1/E, peak IG2/E, r dB IG1, r dB IG2).
    let mut macc = [0.0f64; 8];
    let mut looks = 0usize;
    for name in builtin_names() {
        let mesh = builtin(name).expect("built-in target");
        let sim = Simulator::new(&mesh);
        for (ia, &az) in azimuths.iter().enumerate() {
            let look = Look::new(az, 17.0);
            let p = SalParams::sal();
            let ig1 = ig_image(sim.scene(), &mesh, look, &IgParams::default()).expect("IG");
            let ig2 = ig_image(
                sim.scene(),
                &mesh,
                look,
                &IgParams {
                    spec: GridSpec::sal(),
                    ..IgParams::default()
                },
            )
            .expect("IG");
            let prep = sim.prepare(look, &p).expect("SAL look");
            let base = derive_seed(11, (looks * 31 + ia) as u64);
            let singles: Vec<Image> = (0..n.max(200))
                .into_par_iter()
                .map(|s| prep.image(1, derive_seed(base, s as u64)))
                .collect();
            let npix = ig1.data.len();
            let e: Vec<f64> = (0..npix)
                .map(|k| singles.iter().map(|i| i.data[k].powi(2)).sum::<f64>() / singles.len() as f64)
                .collect();
            let i1: Vec<f64> = ig1.data.iter().map(|a| a * a).collect();
            let i2: Vec<f64> = ig2.data.iter().map(|a| a * a).collect();
            let epk = e.iter().cloned().fold(0.0, f64::max);
            let support: Vec<usize> = (0..npix).filter(|&k| e[k] > 0.01 * epk).collect();
            let db = |v: &[f64]| -> Vec<f64> {
                support
                    .iter()
                    .map(|&k| 10.0 * (v[k].max(1e-12 * epk)).log10())
                    .collect()
            };
            let sum = |v: &[f64]| v.iter().sum::<f64>();
            let pk = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
            macc[0] += pearson(&i1, &e);
            macc[1] += pearson(&i2, &e);
            macc[2] += sum(&i1) / sum(&e);
            macc[3] += sum(&i2) / sum(&e);
            macc[4] += pk(&i1) / epk;
            macc[5] += pk(&i2) / epk;
            macc[6] += pearson(&db(&i1), &db(&e));
            macc[7] += pearson(&db(&i2), &db(&e));
            let emean = Image {
                rows: ig1.rows,
                cols: ig1.cols,
                data: e.iter().map(|x| x.sqrt()).collect(),
            };
            let c1 = Correlated::new(&ig1, &CorrelatedOptions::default()).expect("model");
            let c2 = Correlated::new(&ig2, &CorrelatedOptions::default()).expect("model");
            for (is, &sa) in sas.iter().enumerate() {
                let b = derive_seed(base, 1000 + sa as u64);
                let sal: Vec<Image> = (0..n)
                    .into_par_iter()
                    .map(|s| prep.image(sa, derive_seed(b, s as u64)))
                    .collect();
                let fo = |img: &Image, salt: u64| -> Vec<Image> {
                    (0..n)
                        .into_par_iter()
                        .map(|s| first_order(img, sa, derive_seed(b ^ salt, s as u64)).expect("fo"))
                        .collect()
                };
                let sets = [
                    sal,
                    fo(&ig1, 1),
                    fo(&ig2, 2),
                    fo(&emean, 3),
                    c1.copies(sa, n, b ^ 4).expect("corr"),
                    c2.copies(sa, n, b ^ 5).expect("corr"),
                ];
                let stats: Vec<_> = sets.iter().map(|s| level_stats(s, epk, &support, 4)).collect();
                for (im, st) in stats.iter().enumerate() {
                    let mad =
                        support.iter().map(|&k| (st.2[k] - stats[0].2[k]).abs()).sum::<f64>() / support.len() as f64;
                    let hl1: f64 = st.3.iter().zip(&stats[0].3).map(|(a, b)| (a - b).abs()).sum();
                    let a = &mut acc[is][im];
                    a[0] += st.0;
                    a[1] += st.1;
                    a[2] += mad;
                    a[3] += hl1;
                }
            }
            looks += 1;
        }
        eprintln!("{name}: done");
    }
    let l = looks as f64;
    println!(
        "{looks} looks (built-in targets x az {azimuths:?}, el 17), {n} images per model; support: E[SAL^2] within 20 dB of its peak"
    );
    println!(
        "mean image vs E[SAL^2] ({} single looks): Pearson IG1 {:.4} IG2 {:.4}; dB Pearson IG1 {:.4} IG2 {:.4}; power IG1 {:.4} IG2 {:.4}; peak IG1 {:.4} IG2 {:.4}",
        n.max(200),
        macc[0] / l,
        macc[1] / l,
        macc[6] / l,
        macc[7] / l,
        macc[2] / l,
        macc[3] / l,
        macc[4] / l,
        macc[5] / l
    );
    println!(
        "| SA | model | E max I / max E[SAL^2] | above floor | nQ4 mean-level MAD vs SAL | level hist L1 vs SAL |"
    );
    println!("| --- | --- | --- | --- | --- | --- |");
    for (is, sa) in sas.iter().enumerate() {
        for (im, nm) in names.iter().enumerate() {
            let a = acc[is][im];
            println!(
                "| {sa} | {nm} | {:.3} | {:.3} | {:.4} | {:.4} |",
                a[0] / l,
                a[1] / l,
                a[2] / l,
                a[3] / l
            );
        }
    }
}
