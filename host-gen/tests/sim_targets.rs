//! The default IG amplitude predicts SA = 80 SAL images of every built-in target
//! (`DESIGN.md` section 4: Pearson >= 0.97 on average over the 180 looks at el 17,
//! >= 0.95 at every look); the study's `--value sum` IG is reported beside it.
//!
//! The normal suite checks every 15th look (12 per target); the full 180-look check is
//! `cargo test --release -p host-gen --test sim_targets -- --ignored` (the figures
//! also come from `cargo run --release -p host-gen --example sal_bench -- --corr`).

mod sim_common;

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, Value, ig_image};
use host_gen::sim::speckle::derive_seed;
use host_gen::sim::{SalParams, Simulator};
use host_gen::targets::{builtin, builtin_names};
use rayon::prelude::*;
use sim_common::pearson;

fn check(step: usize) {
    let azimuths: Vec<f64> = (0..180).step_by(step).map(|k| 2.0 * k as f64).collect();
    assert!(!builtin_names().is_empty());
    for name in builtin_names() {
        let mesh = builtin(name).unwrap();
        let sim = Simulator::new(&mesh);
        let p = SalParams {
            sa: 80,
            ..SalParams::sal()
        };
        let sum = IgParams {
            value: Value::Sum,
            ..IgParams::default()
        };
        let r: Vec<(f64, f64, f64)> = azimuths
            .par_iter()
            .enumerate()
            .map(|(k, &az)| {
                let look = Look::new(az, 17.0);
                let pk = SalParams {
                    seed: derive_seed(2024, k as u64),
                    ..p.clone()
                };
                let sal = sim.image(look, &pk).unwrap();
                let amp = ig_image(sim.scene(), &mesh, look, &IgParams::default()).unwrap();
                let s = ig_image(sim.scene(), &mesh, look, &sum).unwrap();
                (az, pearson(&amp.data, &sal.data), pearson(&s.data, &sal.data))
            })
            .collect();
        let n = r.len() as f64;
        let mean = r.iter().map(|x| x.1).sum::<f64>() / n;
        let mean_sum = r.iter().map(|x| x.2).sum::<f64>() / n;
        let (worst_az, worst, _) = r
            .iter()
            .copied()
            .fold((0.0, 1.0, 0.0), |a, b| if b.1 < a.1 { b } else { a });
        eprintln!(
            "{name}: {} looks: IG amplitude vs SAL SA=80 mean {mean:.4}, min {worst:.4} (az {worst_az}); IG sum vs SAL mean {mean_sum:.4}",
            r.len()
        );
        assert!(mean >= 0.97, "{name}: mean Pearson {mean:.4} < 0.97");
        assert!(worst >= 0.95, "{name}: Pearson {worst:.4} < 0.95 at az {worst_az}");
        assert!(
            mean > mean_sum,
            "{name}: the amplitude IG should predict SAL better than the sum IG"
        );
    }
}

#[test]
fn ig_amplitude_predicts_sa80_sal_on_a_subset_of_looks() {
    check(15);
}

#[test]
#[ignore = "all 180 looks of every target: run in release with --ignored"]
fn ig_amplitude_predicts_sa80_sal_on_all_180_looks() {
    check(1);
}
