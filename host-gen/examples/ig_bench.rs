//! Timing figures for the ray grids (z-buffer against BVH) and IG sweeps (study Table
//! 4.4 compares).
//!
//! `cargo run --release -p host-gen --example ig_bench [-- RUNS] [--json]` prints, per
//! built-in target: BVH build time, then for the z-buffer ([`Scene::cast_grid`]) and the
//! BVH ([`Scene::cast_grid_bvh`]) in the same run: the single-thread rate over the 180 IG
//! ray grids (el 17, az 0:2:358; grid cells, so rays that miss included) and the seconds
//! for a 180-look amplitude IG sweep on one thread and on all threads. Medians of RUNS
//! (default 5). Also the z-buffer's single-thread rate on the refine-2 SAL scatterer
//! grids, and the z-buffer sweep on all threads on the baseline instruction set
//! ([`host_gen::wide::time_both_paths`]: runs alternating with the default path) with
//! the ratio. `--json` prints one JSON object instead (`isa`: the default path's
//! instruction set), per target `rays_per_look`,
//! `cells_per_s_1t`, `sweep_1t_s`, `sweep_all_s`, `sal_cells_per_look`,
//! `sal_cells_per_s_1t`, `baseline_sweep_all_s`, `wide_sweep_all_s` (the same sweep, paired)
//! and the first four with a `bvh_` prefix
//! (`scripts/embree_bench.sh` sets Embree's rays per second beside them).

use std::time::Instant;

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, amplitude_by_columns, ig_sweep};
use host_gen::raycast::{GridSpec, RayGrid, Scene};
use rayon::prelude::*;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The figures of one caster on one target.
struct Figures {
    rate: f64,
    sweep_1t: f64,
    sweep_all: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    const USAGE: &str = "usage: ig_bench [RUNS] [--json]";
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return;
    }
    if let Some(bad) = args.iter().find(|a| *a != "--json" && a.parse::<usize>().is_err()) {
        eprintln!("ig_bench: unknown argument {bad:?}\n{USAGE}");
        std::process::exit(2);
    }
    let json = args.iter().any(|a| a == "--json");
    let runs: usize = args.iter().find_map(|s| s.parse().ok()).unwrap_or(5).max(1);
    let az: Vec<f64> = (0..180).map(|k| 2.0 * k as f64).collect();
    let el = 17.0;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let all = rayon::current_num_threads();
    if !json {
        println!(
            "IG bench: el {el}, {} looks, medians of {runs} runs, {all} threads available; raster = z-buffer, bvh = one traversal per ray; instruction set {} (base = baseline SSE2)",
            az.len(),
            host_gen::wide::instruction_set()
        );
        println!(
            "{:<8} {:>7} {:>9} {:>8} {:>8} {:>7} | {:>11} {:>10} {:>10} {:>11} | {:>11} {:>10} {:>10} | {:>6} {:>6} | {:>9} {:>6}",
            "target",
            "tris",
            "build ms",
            "hits/lk",
            "rays/lk",
            "ties/lk",
            "Mcells/s 1t",
            "sweep 1t s",
            "sweep all",
            "SAL Mcell/s",
            "bvh Mrays/s",
            "bvh 1t s",
            "bvh all",
            "x 1t",
            "x all",
            "base all",
            "x base"
        );
    }
    let mut objs = Vec::new();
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
        let p = IgParams::default();
        let (mut rays, mut hits) = (0, 0);
        let mut figures = |cast: &(dyn Fn(Look) -> RayGrid + Sync)| {
            // Ray grids alone, one thread.
            let mut rate = Vec::new();
            for _ in 0..runs {
                let t = Instant::now();
                let (r, h) = one.install(|| {
                    az.iter().fold((0, 0), |(r, h), &a| {
                        let g = cast(Look::new(a, el));
                        (r + g.rays, h + g.hits.len())
                    })
                });
                rate.push(r as f64 / t.elapsed().as_secs_f64());
                (rays, hits) = (r, h);
            }
            // The raster sweep is `ig_sweep` itself (`ig_image`: the z-buffer grid and
            // the column image); the BVH one forms the same images from `cast_grid_bvh`,
            // looks in parallel as `ig_sweep` does.
            let sweep = |pool: Option<&rayon::ThreadPool>| {
                let run = || {
                    az.par_iter()
                        .map(|&a| {
                            let look = Look::new(a, el);
                            let g = cast(look);
                            amplitude_by_columns(&g.hits, g.a_ray, &mesh, look, &p).map(|r| r.0)
                        })
                        .collect::<Result<Vec<_>, _>>()
                };
                let mut v = Vec::new();
                for _ in 0..runs {
                    let t = Instant::now();
                    let r = match pool {
                        Some(pl) => pl.install(run),
                        None => run(),
                    };
                    if let Err(e) = r {
                        eprintln!("{name}: {e}");
                    }
                    v.push(t.elapsed().as_secs_f64());
                }
                median(v)
            };
            Figures {
                rate: median(rate),
                sweep_1t: sweep(Some(&one)),
                sweep_all: sweep(None),
            }
        };
        let ras = figures(&|look| scene.cast_grid(look, &GridSpec::ig()));
        // The z-buffer on the SAL scatterer grids (refine 2), one thread.
        let mut sal_cells = 0;
        let sal_rate = median(
            (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    sal_cells = one.install(|| {
                        az.iter()
                            .map(|&a| scene.cast_grid(Look::new(a, el), &GridSpec::sal()).rays)
                            .sum::<usize>()
                    });
                    sal_cells as f64 / t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let bvh = figures(&|look| scene.cast_grid_bvh(look, &GridSpec::ig()));
        // The library's sweep on all threads, the default and the baseline instruction
        // set run by run in turn: (default, baseline) medians.
        let (wide_all, base_all) = {
            let (a, b) = host_gen::wide::time_both_paths(runs, || drop(ig_sweep(&scene, &mesh, el, &az, &p, false)));
            (median(a), median(b))
        };
        // The library's own sweep, to show it is the raster one.
        let lib_all = median(
            (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    let _ = ig_sweep(&scene, &mesh, el, &az, &p, false);
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let ties: usize = az
            .iter()
            .map(|&a| scene.raster_ties(Look::new(a, el), &GridSpec::ig()))
            .sum();
        let (rpl, hpl, tpl) = (rays / az.len(), hits / az.len(), ties as f64 / az.len() as f64);
        if json {
            objs.push(format!(
                "\"{name}\": {{\"triangles\": {}, \"rays_per_look\": {rpl}, \"hits_per_look\": {hpl}, \"ties_per_look\": {tpl:.1}, \
                 \"cells_per_s_1t\": {:.0}, \"sweep_1t_s\": {:.5}, \"sweep_all_s\": {:.5}, \"ig_sweep_all_s\": {lib_all:.5}, \
                 \"sal_cells_per_look\": {}, \"sal_cells_per_s_1t\": {sal_rate:.0}, \
                 \"baseline_sweep_all_s\": {base_all:.5}, \"wide_sweep_all_s\": {wide_all:.5}, \
                 \"bvh_rays_per_s_1t\": {:.0}, \"bvh_sweep_1t_s\": {:.5}, \"bvh_sweep_all_s\": {:.5}}}",
                scene.triangles(),
                ras.rate,
                ras.sweep_1t,
                ras.sweep_all,
                sal_cells / az.len(),
                bvh.rate,
                bvh.sweep_1t,
                bvh.sweep_all
            ));
        } else {
            println!(
                "{:<8} {:>7} {:>9.1} {:>8} {:>8} {:>7.1} | {:>11.2} {:>10.4} {:>10.4} {:>11.2} | {:>11.2} {:>10.4} {:>10.4} | {:>6.2} {:>6.2} | {:>9.4} {:>6.3}",
                name,
                scene.triangles(),
                median(build.clone()) * 1e3,
                hpl,
                rpl,
                tpl,
                ras.rate / 1e6,
                ras.sweep_1t,
                ras.sweep_all,
                sal_rate / 1e6,
                bvh.rate / 1e6,
                bvh.sweep_1t,
                bvh.sweep_all,
                bvh.sweep_1t / ras.sweep_1t,
                bvh.sweep_all / ras.sweep_all,
                base_all,
                wide_all / base_all
            );
        }
    }
    if json {
        println!(
            "{{\"el_deg\": {el}, \"looks\": {}, \"runs\": {runs}, \"threads\": {all}, \"isa\": \"{}\", \"targets\": {{{}}}}}",
            az.len(),
            host_gen::wide::instruction_set(),
            objs.join(", ")
        );
    }
}
