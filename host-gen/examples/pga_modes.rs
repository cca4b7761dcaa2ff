//! How well each PGA variant (`host_gen::sim::pga`) estimates a QPE on the built-in
//! targets' SAL speckle histories, and what it does to an already focused image: for
//! each target at el 15 and azimuths 0:STEP:359, SA `sa` looks of one seed, the RMS
//! (detrended) of estimated minus injected phase error at QPE 0 and 2 pi, and the
//! intensity correlation of the autofocused image with the unblurred one.
//!
//! `cargo run --release -p host-gen --example pga_modes [SA] [STEP]` (SA 5, STEP 30).
//! Variants: per-look free-form PGA (each look's own estimate; the RMS is the mean
//! over looks), joint free-form, joint free-form with the sharpness guard, joint
//! quadratic, joint quadratic with the guard, per-look quadratic with the guard. The
//! estimate time is a ratio to per-look PGA's in the same run.

use std::f64::consts::PI;

use host_gen::geometry::Look;
use host_gen::image::pearson as correlation;
use host_gen::sim::pfa::Pfa;
use host_gen::sim::pga::{PgaOptions, PhaseModel, apply_correction, detrend, detrended_rms, pga_estimate};
use host_gen::sim::{SalParams, Simulator};
use host_gen::targets::{builtin, builtin_names};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sa: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let step: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(30);
    let variants: [(&str, bool, PhaseModel, bool); 6] = [
        ("per-look free", false, PhaseModel::Free, false),
        ("joint free", true, PhaseModel::Free, false),
        ("joint free guard", true, PhaseModel::Free, true),
        ("joint quad", true, PhaseModel::Quadratic, false),
        ("joint quad guard", true, PhaseModel::Quadratic, true),
        ("per-look quad guard", false, PhaseModel::Quadratic, true),
    ];
    let pfa = Pfa::new(51, 51);
    for qpe in [0.0, 2.0 * PI] {
        let mut err = vec![Vec::new(); variants.len()];
        let mut cor = vec![Vec::new(); variants.len()];
        let mut cor_none = Vec::new();
        let mut secs = vec![0.0f64; variants.len()];
        for name in builtin_names() {
            let sim = Simulator::new(&builtin(name).unwrap());
            for az in (0..360).step_by(step) {
                let look = Look::new(az as f64, 15.0);
                let seed = 11 + az as u64;
                let p0 = SalParams {
                    sa,
                    seed,
                    ..SalParams::sal()
                };
                let focused = sim.image(look, &p0).unwrap();
                let f2: Vec<f64> = focused.data.iter().map(|v| v * v).collect();
                let pl = sim.prepare(look, &SalParams { qpe, ..p0.clone() }).unwrap();
                let mut injected: Vec<f64> = (0..51).map(|m| pl.waveform().qpe_phase(m)).collect();
                detrend(&mut injected);
                let hs: Vec<_> = (0..sa as u64).map(|k| pl.history(seed, k, true)).collect();
                let intensity = |corrs: &[Vec<f64>]| -> Vec<f64> {
                    let mut acc = vec![0.0; 51 * 51];
                    for (h, c) in hs.iter().zip(corrs) {
                        let mut h = h.clone();
                        apply_correction(&mut h, c);
                        for (a, z) in acc.iter_mut().zip(pfa.form(&h)) {
                            *a += z.norm_sqr();
                        }
                    }
                    acc
                };
                cor_none.push(correlation(&f2, &intensity(&vec![vec![0.0; 51]; sa])));
                for (v, &(_, joint, model, guard)) in variants.iter().enumerate() {
                    let opts = PgaOptions {
                        model,
                        sharpness_guard: guard,
                        ..PgaOptions::default()
                    };
                    let t0 = std::time::Instant::now();
                    let corrs: Vec<Vec<f64>> = if joint {
                        vec![pga_estimate(&hs, &opts).unwrap().phase_error; sa]
                    } else {
                        hs.iter()
                            .map(|h| pga_estimate(std::slice::from_ref(h), &opts).unwrap().phase_error)
                            .collect()
                    };
                    secs[v] += t0.elapsed().as_secs_f64();
                    let e: f64 = corrs
                        .iter()
                        .map(|c| detrended_rms(&c.iter().zip(&injected).map(|(a, b)| a - b).collect::<Vec<_>>()))
                        .sum::<f64>()
                        / corrs.len() as f64;
                    err[v].push(e);
                    cor[v].push(correlation(&f2, &intensity(&corrs)));
                }
            }
        }
        let stat = |v: &[f64]| {
            let n = v.len() as f64;
            let m = v.iter().sum::<f64>() / n;
            let mx = v.iter().copied().fold(f64::MIN, f64::max);
            let mn = v.iter().copied().fold(f64::MAX, f64::min);
            (m, mn, mx)
        };
        let (m, mn, _) = stat(&cor_none);
        println!(
            "QPE {qpe:.3}, SA {sa}, {} looks: no autofocus: correlation mean {m:.3} min {mn:.3}",
            cor_none.len()
        );
        for (v, (name, ..)) in variants.iter().enumerate() {
            let (em, _, ex) = stat(&err[v]);
            let (cm, cmin, _) = stat(&cor[v]);
            println!(
                "  {name:22} phase error RMS mean {em:.3} max {ex:.3} rad; correlation mean {cm:.3} min {cmin:.3}; estimate time {:.2} x per-look",
                secs[v] / secs[0]
            );
        }
    }
}
