//! Timing figures for the BVH ray caster and IG sweeps (study Table 4.4 compares).
//!
//! `cargo run --release -p host-gen --example ig_bench [-- RUNS]` prints, per built-in
//! target: BVH build time, single-thread ray-casting rate over the 180 IG ray grids
//! (el 17, az 0:2:358; rays that miss included), and the seconds for a 180-look
//! amplitude IG sweep on one thread and on all threads. Medians of RUNS (default 5).

use std::time::Instant;

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, ig_sweep};
use host_gen::raycast::{GridSpec, Scene};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5).max(1);
    let az: Vec<f64> = (0..180).map(|k| 2.0 * k as f64).collect();
    let el = 17.0;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let all = rayon::current_num_threads();
    println!(
        "IG bench: el {el}, {} looks, medians of {runs} runs, {all} threads available",
        az.len()
    );
    println!(
        "{:<8} {:>7} {:>9} {:>8} {:>10} {:>10} {:>11} {:>11}",
        "target", "tris", "build ms", "hits/lk", "rays/lk", "Mrays/s 1t", "sweep 1t s", "sweep all s"
    );
    for &name in host_gen::targets::builtin_names() {
        let mesh = match host_gen::targets::builtin(name) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{name}: {e}");
                continue;
            }
        };
        let mut build = Vec::new();
        let mut scene = None;
        for _ in 0..runs {
            let t = Instant::now();
            scene = Some(Scene::new(&mesh));
            build.push(t.elapsed().as_secs_f64());
        }
        let Some(scene) = scene else { continue };
        // Ray casting alone, one thread.
        let (mut rate, mut rays, mut hits) = (Vec::new(), 0, 0);
        for _ in 0..runs {
            let t = Instant::now();
            let (r, h) = one.install(|| {
                az.iter().fold((0, 0), |(r, h), &a| {
                    let g = scene.cast_grid(Look::new(a, el), &GridSpec::ig());
                    (r + g.rays, h + g.hits.len())
                })
            });
            rate.push(r as f64 / t.elapsed().as_secs_f64());
            (rays, hits) = (r, h);
        }
        let p = IgParams::default();
        let sweep = |pool: Option<&rayon::ThreadPool>| {
            let mut v = Vec::new();
            for _ in 0..runs {
                let t = Instant::now();
                let r = match pool {
                    Some(pl) => pl.install(|| ig_sweep(&scene, &mesh, el, &az, &p, false)),
                    None => ig_sweep(&scene, &mesh, el, &az, &p, false),
                };
                if let Err(e) = r {
                    eprintln!("{name}: {e}");
                }
                v.push(t.elapsed().as_secs_f64());
            }
            median(v)
        };
        let (s1, sa) = (sweep(Some(&one)), sweep(None));
        println!(
            "{:<8} {:>7} {:>9.1} {:>8} {:>10} {:>10.2} {:>11.3} {:>11.3}",
            name,
            scene.triangles(),
            median(build) * 1e3,
            hits / az.len(),
            rays / az.len(),
            median(rate) / 1e6,
            s1,
            sa
        );
    }
}
