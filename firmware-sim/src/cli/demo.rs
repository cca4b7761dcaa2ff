//! `firmware-sim demo [--out DIR]`: the main job on the built-in targets.
//!
//! 1. Builds IG template packs from the five built-in targets (nQ 4 and nQ 2,
//!    10-degree bins, training elevation 17 degrees, azimuths 0:2:358).
//! 2. Simulates SAL test images at 15 degrees (SA looks, seeded speckle) for every
//!    azimuth 0:2:358, for R runs.
//! 3. Classifies every image through atr-core's fixed-point core (MPM at nQ 4, QMSE
//!    at nQ 4 and at nQ 2, the study's best settings) at pose errors 0 and 4
//!    degrees, and prints macro F1 and the confusion matrices.
//! 4. Measures the IG / SAL correlation (Pearson per look) of the test looks.
//! 5. Writes results.csv, summary.csv/json, plots and report.md into --out.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use host_gen::geometry::Look;
use host_gen::io::atomic::write_atomic;
use host_gen::sim::Mode;
use host_gen::source::azimuths;
use rayon::prelude::*;

use crate::eval::{EvalJob, PackEntry, test_seed};
use crate::job::{self, Shard};
use crate::stats::{mean_std, pearson};
use crate::studies::{build_packs, cross_cells, ig_source, sal_source, test_set};

/// Arguments of `firmware-sim demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Speckle looks averaged per SAL test image (80: the study's benign case).
    #[arg(long, default_value_t = 80)]
    pub sa: usize,
    /// Seeded runs.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), String> {
    let t0 = Instant::now();
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: cannot create: {e}", args.out.display()))?;
    let targets = super::builtin_targets()?;
    eprintln!(
        "demo: {} built-in targets: {}",
        targets.len(),
        targets.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")
    );
    eprintln!("step 1/4: IG template packs (nQ 4 and 2, 10-degree bins, el 17, az 0:2:358)");
    let packs: Vec<PackEntry> = build_packs(&targets, &ig_source(), "ig", &[4, 2], &[10.0], 1, args.seed, true)?;
    for p in &packs {
        write_atomic(&args.out.join(format!("{}.atrpack", p.label)), &p.bytes).map_err(|e| e.to_string())?;
        eprintln!("  {}.atrpack: {} bytes", p.label, p.bytes.len());
    }
    let sal = sal_source(Mode::Sal, args.sa, 0.0);
    let tests = vec![test_set("sal", sal.clone(), &[("sa", args.sa.to_string())])];
    let mut cells = cross_cells(&packs, 0..1, &tests, 0, &["mpm", "qmse"], &[0.0, 4.0], 0);
    cells.extend(cross_cells(&packs, 1..2, &tests, 0, &["qmse"], &[0.0, 4.0], 0));
    let size = format!(
        "5 targets x 180 looks x {} runs, SAL SA {} at el 15",
        args.runs, args.sa
    );
    let job = EvalJob::new("demo", &targets, &packs, tests, cells, args.runs, args.seed, &size)?;
    eprintln!(
        "step 2-3/4: {} SAL test images through the fixed-point core",
        5 * 180 * args.runs
    );
    let fin = job::run(&job, Shard::ALL, &args.out, true)?.ok_or("demo: no results")?;
    crate::report::finish(&args.out, &fin, false)?;

    eprintln!("step 4/4: IG / SAL correlation of the test looks (run 0)");
    let az = azimuths(4.0);
    let looks: Vec<(usize, usize)> = (0..targets.len())
        .flat_map(|c| (0..az.len()).map(move |k| (c, k)))
        .collect();
    let bar = host_gen::io::progress::bar(true, looks.len() as u64, "IG / SAL pairs");
    let corr: Vec<Result<(f64, f64), String>> = looks
        .par_iter()
        .map(|&(c, k)| {
            let look = Look::new(az[k], 15.0);
            // The same speckle as run 0 of the eval at this azimuth (eval look index 2k).
            let s = targets[c]
                .image(&sal, look, test_seed(args.seed, c, 2 * k, 0))
                .map_err(|e| e.to_string())?;
            let ig = targets[c].image(&ig_source(), look, 0).map_err(|e| e.to_string())?;
            let ig_sum = targets[c]
                .image(&crate::studies::ig_study_slant(), look, 0)
                .map_err(|e| e.to_string())?;
            bar.inc(1);
            Ok((
                pearson(&ig.data, &s.data).unwrap_or(0.0),
                pearson(&ig_sum.data, &s.data).unwrap_or(0.0),
            ))
        })
        .collect();
    bar.finish_and_clear();
    let mut csv = String::from("target,az_deg,pearson_ig_amplitude,pearson_ig_sum\n");
    let mut amp = vec![Vec::new(); targets.len()];
    let mut sum = vec![Vec::new(); targets.len()];
    for (r, &(c, k)) in corr.into_iter().zip(&looks) {
        let (a, s) = r?;
        amp[c].push((az[k], a));
        sum[c].push((az[k], s));
        let _ = writeln!(csv, "{},{:.1},{a:.6},{s:.6}", targets[c].name, az[k]);
    }
    write_atomic(&args.out.join("correlation.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    let series: Vec<(String, Vec<(f64, f64)>)> = targets
        .iter()
        .zip(&amp)
        .map(|(t, v)| (t.name.clone(), v.clone()))
        .collect();
    crate::plot::line_chart(
        &args.out.join("ig_sal_pearson.png"),
        &format!("Pearson(IG amplitude, SAL SA {}) per look, el 15", args.sa),
        "azimuth (deg)",
        "Pearson",
        &series,
        Some((0.0, 1.0)),
    )?;
    let all_amp: Vec<f64> = amp.iter().flatten().map(|x| x.1).collect();
    let all_sum: Vec<f64> = sum.iter().flatten().map(|x| x.1).collect();
    let (pa, _) = mean_std(&all_amp);
    let (ps, _) = mean_std(&all_sum);
    let min_a = all_amp.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!(
        "IG/SAL Pearson over {} looks: IG amplitude mean {pa:.4} (min {min_a:.4}); the study's sum-of-fc IG {ps:.4}",
        all_amp.len()
    );

    // A picture of what the core sees: IG, SAL and the quantized SAL image per target at az 30.
    let mut panels = Vec::new();
    for (c, t) in targets.iter().enumerate() {
        let look = Look::new(30.0, 15.0);
        let ig = t.image(&ig_source(), look, 0).map_err(|e| e.to_string())?;
        let s = t
            .image(&sal, look, test_seed(args.seed, c, 15, 0))
            .map_err(|e| e.to_string())?;
        panels.push((format!("{} IG", t.name), ig));
        panels.push((format!("{} SAL", t.name), s));
    }
    let refs: Vec<(String, usize, usize, &[f64])> = panels
        .iter()
        .map(|(n, im)| (n.clone(), im.rows, im.cols, im.data.as_slice()))
        .collect();
    crate::plot::image_grid(
        &args.out.join("images_az30.png"),
        "IG (left) and SAL (right) at az 30, el 15",
        &refs,
        4,
        crate::plot::ImageScale::Db { dynamic_range_db: 30.0 },
    )?;

    let md = format!(
        "\n## IG / SAL correlation\n\nPearson between the IG amplitude image and the SAL test image of the same look (el 15, az 0:4:356, run 0): mean {pa:.4}, min {min_a:.4}; the study's sum-of-fc IG: {ps:.4} (the study reports 0.92-0.99 after its slant-plane correction, Fig 4.27).\n\n![pearson](ig_sal_pearson.png)\n\n![images](images_az30.png)\n"
    );
    crate::report::append_report(&args.out, &md)?;
    let path = args.out.join("report.md");
    eprintln!(
        "demo finished in {:.1} s; report {}",
        t0.elapsed().as_secs_f64(),
        path.display()
    );
    if args.json {
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(args.out.join("summary.json")).map_err(|e| e.to_string())?)
                .map_err(|e| e.to_string())?;
        println!(
            "{}",
            serde_json::json!({"summary": summary, "ig_sal_pearson_mean": pa, "ig_sal_pearson_min": min_a, "ig_sum_sal_pearson_mean": ps})
        );
    }
    Ok(())
}
