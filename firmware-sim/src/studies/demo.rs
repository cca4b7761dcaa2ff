//! The demo: the main job on the built-in targets.
//!
//! 1. Builds template packs from the five built-in targets (nQ 4 and nQ 2,
//!    10-degree bins, training elevation 17 degrees, azimuths 0:2:358) from three
//!    sources: plain IG, ig-speckle (IG with the sensor's speckle at the test SA,
//!    K = 10 draws per look, DESIGN section 5a) and SAL with 10 draws per look, and
//!    writes them beside the results.
//! 2. Simulates SAL test images at 15 degrees (SA looks, 5 by default, seeded
//!    speckle) for every azimuth 0:2:358, for R runs.
//! 3. Classifies every image through atr-core's fixed-point core with each source's
//!    templates (MPM at nQ 4, QMSE at nQ 4 and at nQ 2, the study's best settings)
//!    at pose errors 0 and 4 degrees: the eval report (macro F1, confusion
//!    matrices) and the three sources side by side ([`super::gap`]).
//! 4. Measures the IG / SAL correlation (Pearson per look) of the test looks with
//!    the correlation study's code ([`super::correlation`]), on the same speckle as
//!    run 0 of the eval, so the report is rewritten identically from job.json.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use host_gen::geometry::Look;
use host_gen::io::atomic::write_atomic;
use host_gen::sim::Mode;
use host_gen::source::{TargetModel, azimuths};

use host_gen::source::SpeckleModel;

use super::correlation::{LookSeed, VARIANTS, form_images, pearsons, variant_source};
use super::gap::{Domain, GapSpec, write_gap};
use super::prediction::GAP_TOLERANCE;
use super::sources::K_DRAWS;
use super::study::{Planned, Study};
use crate::error::{Error, Result};
use crate::eval::test_seed;
use crate::factors::{Factor, Factors};
use crate::job::{Finished, Kind};
use crate::plan::{
    Plan, StudyOptions, build_packs, cross_cells, ig_source, ig_speckle_source_model, sal_source, test_set,
};
use crate::report::{append_report, print_eval, write_eval_report};
use crate::stats::mean_std;

use atr_core::Algorithm;

/// Speckle looks of the demo's SAL test images (and of its ig-speckle and SAL
/// templates) unless `--sa` says otherwise: a realistic sensor, where plain IG
/// templates fall short.
pub const DEFAULT_SA: usize = 5;
/// Pose-error bounds, degrees.
const ERRS: [f64; 2] = [0.0, 4.0];
/// Seeded runs unless `--runs` says otherwise.
pub const DEFAULT_RUNS: usize = 3;
/// Test elevation, degrees.
const EL: f64 = 15.0;

/// The demo.
pub struct Demo;

impl Study for Demo {
    fn kind(&self) -> Kind {
        Kind::Demo
    }

    fn title(&self) -> &'static str {
        "salatr demo: IG, ig-speckle and SAL templates, simulated SAL tests, fixed-point core"
    }

    fn notes(&self) -> &'static str {
        "Templates from IG images of the built-in targets, from IG with the sensor's speckle (ig-speckle, 10 draws per look) and from SAL images (10 draws per look); SAL test images; atr-core's fixed-point classifier."
    }

    fn plan<'a>(&self, targets: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        let sa = o.sa.unwrap_or(DEFAULT_SA);
        let runs = o.runs.unwrap_or(DEFAULT_RUNS).max(1);
        eprintln!(
            "demo: {} built-in targets: {}",
            targets.len(),
            targets.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")
        );
        let mut plan = Plan::empty(runs, o.seed);
        let sources = [
            ("ig", ig_source(), 1),
            (
                "ig-speckle",
                ig_speckle_source_model(sa, 0.0, SpeckleModel::default()),
                K_DRAWS,
            ),
            ("sal", sal_source(Mode::Sal, sa, 0.0), K_DRAWS),
        ];
        let mut ranges = Vec::new();
        for (k, (label, src, ndups)) in sources.iter().enumerate() {
            eprintln!(
                "step 1/4 ({}/3): {label} template packs (nQ 4 and 2, 10-degree bins, el 17, az 0:2:358, {ndups} per look)",
                k + 1
            );
            let t0 = Instant::now();
            ranges.push(plan.add_packs(build_packs(
                targets,
                src,
                label,
                &[4, 2],
                &[10.0],
                *ndups,
                o.seed,
                o.progress,
                o.pack_cache.as_deref(),
            )?));
            eprintln!("  {label} packs in {:.1} s", t0.elapsed().as_secs_f64());
        }
        let factors = Factors {
            sa: Some(sa),
            ..Factors::default()
        };
        plan.tests
            .push(test_set("sal", sal_source(Mode::Sal, sa, 0.0), factors));
        for r in ranges {
            // MPM and QMSE at nQ 4, QMSE at nQ 2 (the study's best settings).
            let cells = cross_cells(
                &plan.packs,
                r.start..r.start + 1,
                &plan.tests,
                0,
                &[Algorithm::Mpm, Algorithm::Qmse],
                &ERRS,
                0,
            );
            plan.cells.extend(cells);
            let cells = cross_cells(
                &plan.packs,
                r.start + 1..r.end,
                &plan.tests,
                0,
                &[Algorithm::Qmse],
                &ERRS,
                0,
            );
            plan.cells.extend(cells);
        }
        plan.size = format!(
            "5 targets x 180 looks x {runs} runs, SAL SA {sa} at el 15; IG, ig-speckle (K = {K_DRAWS}) and SAL ({K_DRAWS} draws) templates"
        );
        plan.save_packs = true;
        eprintln!(
            "step 2-3/4: {} SAL test images through the fixed-point core",
            targets.len() * azimuths(2.0).len() * runs
        );
        Ok(Planned::Eval(plan))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        let r = write_eval_report(out, fin, self.title(), self.notes())?;
        print_eval(out, fin.meta.kind, &r, None, false)?;
        let gs = GapSpec {
            domains: vec![
                Domain::new("ig", "sal"),
                Domain::new("ig-speckle", "sal"),
                Domain::new("sal", "sal"),
            ],
            candidate: 1,
            reference: 2,
            tolerance: GAP_TOLERANCE,
        };
        let (md, rows, _) = write_gap(
            out,
            "sources",
            "Templates side by side: IG, ig-speckle and SAL-trained, on the same SAL test images",
            "F1 on SAL tests",
            Factor::Sa,
            &gs,
            &r.sums,
            r.spec.classes.len(),
        )?;
        append_report(out, &md)?;
        eprintln!(
            "\nmacro F1 on SAL tests (templates: IG | ig-speckle | SAL, {K_DRAWS} draws per look for the last two):"
        );
        for row in &rows {
            let f: Vec<String> = row
                .f1
                .iter()
                .map(|f| f.map(|f| format!("{f:.4}")).unwrap_or_default())
                .collect();
            eprintln!(
                "  {:<34} {}",
                row.key.label(&[Factor::Algorithm, Factor::Nq, Factor::PoseError]),
                f.join(" | ")
            );
        }
        let sa =
            r.spec.cells.first().and_then(|c| c.factors.sa).ok_or_else(|| {
                Error::Study(format!("{}: demo cells name no SA", fin.dir.join("job.json").display()))
            })?;
        let targets = crate::plan::report_targets(fin, &r.spec.classes)?;
        let corr = correlation_section(out, &targets, sa, r.spec.seed)?;
        if json {
            let summary = serde_json::json!({ "kind": fin.meta.kind, "classes": r.spec.classes, "runs": r.spec.runs,
                "confusion_layout": crate::report::eval::CONFUSION_LAYOUT, "cells": r.sums,
                "out": out.display().to_string() });
            crate::error::print_stdout(
                serde_json::json!({ "summary": summary, "sources": rows, "ig_sal_pearson_mean": corr.0,
                "ig_sal_pearson_min": corr.1, "ig_sum_sal_pearson_mean": corr.2 }),
            )?;
        }
        Ok(())
    }
}

/// Step 4: the IG / SAL Pearson of the test looks (every second eval azimuth, the
/// speckle of run 0), `correlation.csv`, its plot, a picture of the images at az 30
/// and the report section; returns (IG amplitude mean, its min, sum-of-fc IG mean).
fn correlation_section(out: &Path, targets: &[TargetModel], sa: usize, seed: u64) -> Result<(f64, f64, f64)> {
    eprintln!("step 4/4: IG / SAL correlation of the test looks (run 0)");
    let sal = sal_source(Mode::Sal, sa, 0.0);
    // DESIGN's IG (amplitude, the templates' source) and the study's sum-of-fc IG.
    let igs = [variant_source(&VARIANTS[0]), variant_source(&VARIANTS[1])];
    let az = azimuths(4.0);
    let looks: Vec<LookSeed> = (0..targets.len())
        .flat_map(|c| {
            // The same speckle as run 0 of the eval at this azimuth (eval look index 2k).
            az.iter().enumerate().map(move |(k, &a)| LookSeed {
                class: c,
                az_deg: a,
                seed: test_seed(seed, c, 2 * k, 0),
            })
        })
        .collect();
    let imgs = form_images(targets, &looks, EL, &sal, &igs, true, "IG / SAL pairs")?;
    let mut csv = String::from("target,az_deg,pearson_ig_amplitude,pearson_ig_sum\n");
    let mut amp = vec![Vec::new(); targets.len()];
    let mut sum = vec![Vec::new(); targets.len()];
    for ((s, ig), l) in imgs.iter().zip(&looks) {
        let p = pearsons(s, ig);
        let (a, b) = (p[0], p[1]);
        amp[l.class].push((l.az_deg, a));
        sum[l.class].push((l.az_deg, b));
        let _ = writeln!(csv, "{},{:.1},{a:.6},{b:.6}", targets[l.class].name, l.az_deg);
    }
    write_atomic(&out.join("correlation.csv"), csv.as_bytes())?;
    let series: Vec<(String, Vec<(f64, f64)>)> = targets
        .iter()
        .zip(&amp)
        .map(|(t, v)| (t.name.clone(), v.clone()))
        .collect();
    crate::plot::line_chart(
        &out.join("ig_sal_pearson.png"),
        &format!("Pearson(IG amplitude, SAL SA {sa}) per look, el 15"),
        "azimuth (deg)",
        "Pearson",
        &series,
        crate::plot::YRange::Unit,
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

    // A picture of what the core sees: IG and SAL per target at az 30.
    let mut panels = Vec::new();
    for (c, t) in targets.iter().enumerate() {
        let look = Look::new(30.0, EL);
        let ig = t.image(&ig_source(), look, 0)?;
        let s = t.image(&sal, look, test_seed(seed, c, 15, 0))?;
        panels.push((format!("{} IG", t.name), ig));
        panels.push((format!("{} SAL", t.name), s));
    }
    let refs: Vec<(String, usize, usize, &[f64])> = panels
        .iter()
        .map(|(n, im)| (n.clone(), im.rows, im.cols, im.data.as_slice()))
        .collect();
    crate::plot::image_grid(
        &out.join("images_az30.png"),
        "IG (left) and SAL (right) at az 30, el 15",
        &refs,
        4,
        crate::plot::ImageScale::Db { dynamic_range_db: 30.0 },
    )?;

    let md = format!(
        "\n## IG / SAL correlation\n\nPearson between the IG amplitude image and the SAL test image of the same look (el 15, az 0:4:356, run 0): mean {pa:.4}, min {min_a:.4}; the study's sum-of-fc IG: {ps:.4} (the study reports 0.92-0.99 after its slant-plane correction, Fig 4.27).\n\n![pearson](ig_sal_pearson.png)\n\n![images](images_az30.png)\n"
    );
    append_report(out, &md)?;
    eprintln!("report: {}", out.join("report.md").display());
    Ok((pa, min_a, ps))
}
