//! SAL simulator figures: ms per image at SA = 1 and SA = 80 (single thread), the
//! 180-look sweep at SA = 1 on one thread and on all threads, the IG sweep beside it,
//! and the IG / SAL agreement per built-in target (`--corr`). Beside the SA = 1 image
//! (scatterers from the z-buffer, [`host_gen::raycast::Scene::cast_grid`]): the same
//! image with the scatterers ray cast by the BVH, and the refine-2 grid cast alone by
//! both, one thread.
//!
//! With the SA = 1 and SA = 80 images, the same images on the baseline instruction
//! set ([`host_gen::wide::time_both_paths`]: runs alternating with the default
//! path) and their ratio.
//!
//! `cargo run --release -p host-gen --example sal_bench [-- --corr] [--runs N] [--sar]`

use std::time::Instant;

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, Value, ig_image, ig_sweep};
use host_gen::image::pearson;
use host_gen::raycast::GridSpec;
use host_gen::sim::{PreparedLook, SalParams, Simulator, scatterers};
use host_gen::targets::{builtin, builtin_names};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    const USAGE: &str = "usage: sal_bench [--corr] [--runs N] [--sar]";
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return;
    }
    let fail = |msg: String| -> ! {
        eprintln!("sal_bench: {msg}\n{USAGE}");
        std::process::exit(2)
    };
    let mut runs = 3usize;
    let mut rest = args.iter().skip(1);
    while let Some(a) = rest.next() {
        match a.as_str() {
            "--corr" | "--sar" => {}
            "--runs" => match rest.next().map(|s| s.parse::<usize>()) {
                Some(Ok(n)) if n > 0 => runs = n,
                _ => fail("--runs: expected a positive whole number".into()),
            },
            _ => fail(format!("unknown argument {a:?}")),
        }
    }
    let azimuths: Vec<f64> = (0..180).map(|k| 2.0 * k as f64).collect();
    if args.iter().any(|a| a == "--corr") {
        correlations(&azimuths);
        return;
    }
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let all = rayon::ThreadPoolBuilder::new().build().expect("pool");
    println!(
        "threads: 1 and {}; instruction set {} (baseline: SSE2)",
        all.current_num_threads(),
        host_gen::wide::instruction_set()
    );
    let sar = args.iter().any(|a| a == "--sar");
    for name in builtin_names() {
        let mesh = builtin(name).expect("built-in target");
        let sim = Simulator::new(&mesh);
        let look = Look::new(30.0, 17.0);
        let p1 = SalParams::sal();
        let p80 = SalParams {
            sa: 80,
            ..SalParams::sal()
        };
        let n_scat = sim.scatterers(look, &p1).map(|s| s.0.len()).unwrap_or(0);
        let time = |f: &dyn Fn()| {
            median(
                (0..runs)
                    .map(|_| {
                        let t = Instant::now();
                        f();
                        t.elapsed().as_secs_f64()
                    })
                    .collect(),
            )
        };
        let t1 = one.install(|| time(&|| drop(sim.image(look, &p1).expect("image"))));
        let bvh_image = || {
            let g = sim.scene().cast_grid_bvh(look, &p1.grid_spec());
            let (sc, _) = scatterers::from_hits(&g.hits, g.a_ray, &mesh, look, &p1).expect("scatterers");
            drop(
                PreparedLook::new(&sc, look, &p1)
                    .expect("prepare")
                    .image(p1.sa, p1.seed),
            )
        };
        let t1_bvh = one.install(|| time(&bvh_image));
        let spec: GridSpec = p1.grid_spec();
        let cells = sim.scene().cast_grid(look, &spec).rays;
        let cast = one.install(|| time(&|| drop(sim.scene().cast_grid(look, &spec))));
        let cast_bvh = one.install(|| time(&|| drop(sim.scene().cast_grid_bvh(look, &spec))));
        println!(
            "{name:>10}: SA=1 image {:6.2} ms (BVH scatterers {:6.2} ms, x{:.2}) | refine-2 grid {cells} cells: raster {:6.2} ms = {:5.2} Mcells/s, BVH {:6.2} ms = {:5.2} Mrays/s (one thread, x{:.2})",
            t1 * 1e3,
            t1_bvh * 1e3,
            t1_bvh / t1,
            cast * 1e3,
            cells as f64 / cast / 1e6,
            cast_bvh * 1e3,
            cells as f64 / cast_bvh / 1e6,
            cast_bvh / cast
        );
        // The default and the baseline instruction set, run by run in turn.
        let paired = |f: &dyn Fn()| {
            let (a, b) = host_gen::wide::time_both_paths(runs, f);
            (median(a), median(b))
        };
        let (w1, b1) = one.install(|| paired(&|| drop(sim.image(look, &p1).expect("image"))));
        let (w80, b80) = one.install(|| paired(&|| drop(sim.image(look, &p80).expect("image"))));
        println!(
            "{name:>10}: instruction sets, one thread: SA=1 {:6.2} ms, baseline {:6.2} ms (x{:.3}) | SA=80 {:7.1} ms, baseline {:7.1} ms (x{:.3})",
            w1 * 1e3,
            b1 * 1e3,
            w1 / b1,
            w80 * 1e3,
            b80 * 1e3,
            w80 / b80
        );
        let t80 = one.install(|| time(&|| drop(sim.image(look, &p80).expect("image"))));
        let sweep1 = one.install(|| time(&|| drop(sim.sweep(17.0, &azimuths, &p1).expect("sweep"))));
        let sweep_all = all.install(|| time(&|| drop(sim.sweep(17.0, &azimuths, &p1).expect("sweep"))));
        let scene = sim.scene();
        let igp = IgParams::default();
        let ig1 = one.install(|| time(&|| drop(ig_sweep(scene, &mesh, 17.0, &azimuths, &igp, false).expect("ig"))));
        let ig_all = all.install(|| time(&|| drop(ig_sweep(scene, &mesh, 17.0, &azimuths, &igp, false).expect("ig"))));
        println!(
            "{name:>10}: {n_scat:>6} scatterers | SA=1 {:7.2} ms | SA=80 {:8.1} ms | sweep SA=1 1 thread {:6.2} s, all {:6.2} s | IG sweep 1 thread {:6.3} s, all {:6.3} s | IG/SAL sweep time {:.3} (1 thread), {:.3} (all)",
            t1 * 1e3,
            t80 * 1e3,
            sweep1,
            sweep_all,
            ig1,
            ig_all,
            ig1 / sweep1,
            ig_all / sweep_all
        );
        if sar {
            let ps = SalParams::sar();
            let ts = one.install(|| time(&|| drop(sim.image(look, &ps).expect("sar"))));
            let tsa = all.install(|| time(&|| drop(sim.image(look, &ps).expect("sar"))));
            println!(
                "{name:>10}: SAR image {:.1} ms (1 thread), {:.1} ms (all)",
                ts * 1e3,
                tsa * 1e3
            );
        }
    }
}

/// Pearson correlation of the default IG amplitude (and of the study's `--value sum`
/// IG) with SA = 80 SAL images, every look at el 17.
fn correlations(azimuths: &[f64]) {
    for name in builtin_names() {
        let mesh = builtin(name).expect("built-in target");
        let sim = Simulator::new(&mesh);
        let p = SalParams {
            sa: 80,
            ..SalParams::sal()
        };
        let amp = IgParams::default();
        let sum = IgParams {
            value: Value::Sum,
            ..IgParams::default()
        };
        let rows: Vec<(f64, f64)> = {
            use rayon::prelude::*;
            azimuths
                .par_iter()
                .enumerate()
                .map(|(k, &az)| {
                    let look = Look::new(az, 17.0);
                    let pk = SalParams {
                        seed: host_gen::sim::speckle::derive_seed(7, k as u64),
                        ..p.clone()
                    };
                    let sal = sim.image(look, &pk).expect("sal");
                    let ia = ig_image(sim.scene(), &mesh, look, &amp).expect("ig");
                    let is = ig_image(sim.scene(), &mesh, look, &sum).expect("ig sum");
                    (pearson(&ia.data, &sal.data), pearson(&is.data, &sal.data))
                })
                .collect()
        };
        let mean = |f: fn(&(f64, f64)) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
        let min = |f: fn(&(f64, f64)) -> f64| rows.iter().map(f).fold(1.0, f64::min);
        println!(
            "{name:>10}: IG amplitude vs SAL SA=80: mean {:.4} min {:.4} | IG sum vs SAL: mean {:.4} min {:.4}",
            mean(|r| r.0),
            min(|r| r.0),
            mean(|r| r.1),
            min(|r| r.1)
        );
    }
}
