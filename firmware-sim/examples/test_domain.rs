//! Which test images are easier, and why (issue 10, the CAD-domain prediction gap):
//! SAL-trained and ig-speckle templates (K = 10 draws per training look, as in the
//! studies) tested on the same looks in three domains:
//!
//! - `sal`: SAL images, the studies' test seeds;
//! - `sal-mix`: SAL images whose every pixel is taken from one of MIX independent
//!   SAL draws of the same look, chosen at random per pixel: each pixel keeps SAL's
//!   exact statistics, neighbours become (nearly) independent, as in first-order
//!   ig-speckle images;
//! - `ig-speckle`: first-order ig-speckle images (the studies' default).
//!
//! Prints macro F1 per templates x test domain (mean over runs), the test-domain
//! effects `sal-mix - sal` and `ig-speckle - sal` per template source, and per
//! domain the mean image peak (intensity) relative to `sal` and the mean
//! horizontal-neighbour correlation of the intensity fluctuation about the look's
//! ig-speckle mean (the SAL-grid IG, `E[SAL^2]`), over pixels within 20 dB of that
//! mean's peak.
//!
//! `cargo run --release -p firmware-sim --example test_domain -- SA,SA NQ,NQ TRAIN_STEP TEST_STEP RUNS MIX SEED`
//! (defaults `1,5 2,4,8 4 4 2 8 1`: the default studies' azimuths and runs).

use std::collections::BTreeMap;

use atr_core::{Algorithm, Options, Pack, Pose, Scratch, classify};
use atr_model::units::PoseDegrees;
use firmware_sim::eval::{MAX_PIXELS, test_seed};
use firmware_sim::plan::{StudyOptions, ig_speckle_source, load_targets, sal_source};
use firmware_sim::stats::{Confusion, macro_f1, mean_std};
use firmware_sim::studies::sources::{K_DRAWS, Size, packs};
use host_gen::geometry::Look;
use host_gen::image::Image;
use host_gen::sensor::{Gain, to_u16};
use host_gen::sim::Mode;
use host_gen::sim::speckle::derive_seed;
use host_gen::source::azimuths;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

const DOMAINS: [&str; 3] = ["sal", "sal-mix", "ig-speckle"];
const TRAINS: [&str; 2] = ["sal", "ig-speckle"];
const ALGOS: [Algorithm; 2] = [Algorithm::Qmse, Algorithm::Mpm];
/// The studies' test elevation.
const TEST_EL: f64 = 15.0;

/// A decision: (pack view, algorithm, test domain, run, true class, declared class).
type Dec = (usize, usize, usize, usize, usize, usize);
/// One test look's decisions, and per image its (domain, peak, neighbour correlation).
type UnitResult = (Vec<Dec>, Vec<(usize, f64, f64)>);

/// Per pixel, the value of a randomly chosen draw of `draws`.
fn mix(draws: &[Image], seed: u64) -> Image {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = draws[0].clone();
    for (i, v) in out.data.iter_mut().enumerate() {
        *v = draws[rng.random_range(0..draws.len())].data[i];
    }
    out
}

/// Peak intensity, and the horizontal-neighbour Pearson correlation of the
/// intensity fluctuation `I / mean - 1` over pixels whose `mean` is within 20 dB of
/// its peak (both neighbours).
fn peak_and_corr(img: &Image, mean: &[f64]) -> (f64, f64) {
    let peak = img.data.iter().fold(0.0_f64, |m, &a| m.max(a * a));
    let mpeak = mean.iter().fold(0.0_f64, |m, &v| m.max(v));
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for r in 0..img.rows {
        for c in 0..img.cols.saturating_sub(1) {
            let (i, j) = (r * img.cols + c, r * img.cols + c + 1);
            let (mi, mj) = (mean[i], mean[j]);
            if mi > 0.01 * mpeak && mj > 0.01 * mpeak {
                xs.push(img.data[i] * img.data[i] / mi - 1.0);
                ys.push(img.data[j] * img.data[j] / mj - 1.0);
            }
        }
    }
    (peak, firmware_sim::stats::pearson(&xs, &ys).unwrap_or(0.0))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let list = |i: usize, d: &str| -> Vec<String> {
        args.get(i)
            .map(String::as_str)
            .unwrap_or(d)
            .split(',')
            .map(String::from)
            .collect()
    };
    let num = |i: usize, d: f64| -> f64 { args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d) };
    let sas: Vec<usize> = list(1, "1,5").iter().map(|s| s.parse().expect("SA")).collect();
    let nqs: Vec<u8> = list(2, "2,4,8").iter().map(|s| s.parse().expect("nQ")).collect();
    let train_step = num(3, 4.0);
    let test_step = num(4, 4.0);
    let runs = num(5, 2.0) as usize;
    let n_mix = (num(6, 8.0) as usize).max(2);
    let seed = num(7, 1.0) as u64;
    let o = StudyOptions {
        full: false,
        runs: Some(runs),
        seed,
        sa: None,
        progress: false,
        pack_cache: None,
    };
    let size = Size::quick(sas.clone(), nqs.clone(), train_step, test_step, runs);
    let classes: Vec<String> = host_gen::targets::builtin_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let t = load_targets(&classes, &[]).expect("targets");
    let az = azimuths(test_step);
    println!(
        "templates from azimuths every {train_step} deg at el 17 (K = {K_DRAWS}); tests at el {TEST_EL}, every {test_step} deg, {runs} runs, MIX {n_mix}, seed {seed}"
    );
    for &sa in &sas {
        let sal_src = sal_source(Mode::Sal, sa, 0.0);
        let igs_src = ig_speckle_source(sa, 0.0);
        let sal_packs = packs(&t, &sal_src, &format!("sal-sa{sa}"), "sal", K_DRAWS, &size, &o).expect("packs");
        let igs_packs = packs(
            &t,
            &igs_src,
            &format!("ig-speckle-sa{sa}"),
            "ig-speckle",
            K_DRAWS,
            &size,
            &o,
        )
        .expect("packs");
        // (train, nq index, pack view)
        let views: Vec<(usize, usize, atr_core::PackView<'_>)> = [&sal_packs, &igs_packs]
            .iter()
            .enumerate()
            .flat_map(|(ti, ps)| {
                ps.iter()
                    .enumerate()
                    .map(move |(qi, p)| (ti, qi, Pack::from_bytes(&p.bytes).expect("pack")))
            })
            .collect();
        let t0 = std::time::Instant::now();
        let units: Vec<(usize, usize)> = (0..t.len()).flat_map(|c| (0..az.len()).map(move |k| (c, k))).collect();
        // Per unit: decisions (view, algo, domain, run, true, declared) and per
        // (domain, run) the peak and neighbour correlation.
        let results: Vec<UnitResult> = units
            .par_iter()
            .map(|&(c, k)| {
                let look = Look::new(az[k], TEST_EL);
                let sal = t[c].prepare(&sal_src, look).expect("sal");
                let igs = t[c].prepare(&igs_src, look).expect("ig-speckle");
                let mean = igs.ig_speckle().expect("ig-speckle model").expected_intensity();
                let mut scratch = Box::new(Scratch::<MAX_PIXELS>::new());
                let (mut decs, mut stats) = (Vec::new(), Vec::new());
                for run in 0..runs {
                    let s = test_seed(seed, c, k, run);
                    let first = sal.image(s).expect("sal image");
                    let mut draws = vec![first.clone()];
                    for j in 1..n_mix {
                        draws.push(sal.image(derive_seed(s, 0x5a1_0000 + j as u64)).expect("sal image"));
                    }
                    let imgs = [
                        first,
                        mix(&draws, derive_seed(s, 0x5a1_ffff)),
                        igs.image(s).expect("igs"),
                    ];
                    for (d, img) in imgs.iter().enumerate() {
                        let (p, r) = peak_and_corr(img, &mean);
                        stats.push((d, p, r));
                        let frame = to_u16(img, Gain::Peak);
                        let pose = Pose::from_degrees(az[k]).expect("pose");
                        for (vi, (_, _, v)) in views.iter().enumerate() {
                            for (ai, &a) in ALGOS.iter().enumerate() {
                                let opts = Options {
                                    algorithm: a,
                                    max_shift: 0,
                                };
                                let dec = classify(v, &frame.pixels, pose, &opts, &mut scratch).expect("classify");
                                decs.push((vi, ai, d, run, c, usize::from(dec.class)));
                            }
                        }
                    }
                }
                (decs, stats)
            })
            .collect();
        let mut conf: BTreeMap<(usize, usize, usize, usize), Confusion> = BTreeMap::new();
        let mut peaks = vec![Vec::new(); DOMAINS.len()];
        let mut corrs = vec![Vec::new(); DOMAINS.len()];
        for (decs, stats) in &results {
            for &(vi, ai, d, run, tc, dc) in decs {
                conf.entry((vi, ai, d, run))
                    .or_insert_with(|| Confusion::new(t.len()))
                    .add(tc, dc)
                    .expect("class");
            }
            for &(d, p, r) in stats {
                peaks[d].push(p);
                corrs[d].push(r);
            }
        }
        let f1 = |vi: usize, ai: usize, d: usize| -> f64 {
            (0..runs).map(|run| macro_f1(&conf[&(vi, ai, d, run)])).sum::<f64>() / runs as f64
        };
        println!("\nSA {sa} (tests in {:.1} s)", t0.elapsed().as_secs_f64());
        let sal_peak = mean_std(&peaks[0]).0;
        for (d, name) in DOMAINS.iter().enumerate() {
            println!(
                "  {name}: mean peak / sal's {:.4}, neighbour correlation {:.3}",
                mean_std(&peaks[d]).0 / sal_peak,
                mean_std(&corrs[d]).0
            );
        }
        println!("| algo | nQ | templates | F1 sal | sal-mix | ig-speckle | sal-mix - sal | ig-speckle - sal |");
        println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
        for (ai, a) in ALGOS.iter().enumerate() {
            for (qi, nq) in nqs.iter().enumerate() {
                for (ti, tr) in TRAINS.iter().enumerate() {
                    let Some(vi) = views.iter().position(|&(vt, vq, _)| vt == ti && vq == qi) else {
                        continue;
                    };
                    let f: Vec<f64> = (0..DOMAINS.len()).map(|d| f1(vi, ai, d)).collect();
                    println!(
                        "| {a} | {nq} | {tr} | {:.4} | {:.4} | {:.4} | {:+.4} | {:+.4} |",
                        f[0],
                        f[1],
                        f[2],
                        f[1] - f[0],
                        f[2] - f[0]
                    );
                }
            }
        }
    }
}
