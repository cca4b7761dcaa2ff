//! Study-specific figures and summaries built on [`crate::plot`] and
//! [`crate::anova`]: F1 against pose error, confusion matrices, ANOVA tables, IG /
//! SAL correlation per look and similarity matrices, and the timing table.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use atr_model::units::PoseDegrees;
use host_gen::io::atomic::write_atomic;

use crate::eval::EvalSpec;
use crate::job::{Finished, records};
use crate::report::CellSummary;
use crate::stats::mean_std;

fn label(f: &BTreeMap<String, String>, keys: &[String]) -> String {
    keys.iter()
        .map(|k| format!("{k}={}", f.get(k).map_or("", String::as_str)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Series of one plot panel: label -> (pose error, F1) points.
type Panel = BTreeMap<String, Vec<(f64, f64)>>;

/// F1-against-pose-error plots (one per algorithm, a series per combination of the
/// other varying factors) and confusion heatmaps; appends their links to `md`.
pub fn eval_figures(
    out: &Path,
    spec: &EvalSpec,
    sums: &[CellSummary],
    varying: &[String],
    md: &mut String,
) -> Result<(), String> {
    // One panel per algorithm and domain (modality, or train -> test), one series
    // per combination of the remaining varying factors, as the study's figures.
    // train/test labels that only restate another varying factor (the speckle
    // study's "sal-sa5" is its SA) are neither panels nor series.
    let restates_other = {
        let pair = |s: &CellSummary| (s.factors.get("train").cloned(), s.factors.get("test").cloned());
        varying
            .iter()
            .filter(|k| !["algorithm", "pose_error", "train", "test", "modality"].contains(&k.as_str()))
            .any(|k| {
                let mut fwd: BTreeMap<(Option<String>, Option<String>), Option<&String>> = BTreeMap::new();
                let mut back: BTreeMap<Option<&String>, (Option<String>, Option<String>)> = BTreeMap::new();
                sums.iter().all(|s| {
                    let (p, v) = (pair(s), s.factors.get(k));
                    v.is_some()
                        && *fwd.entry(p.clone()).or_insert(v) == v
                        && *back.entry(v).or_insert_with(|| p.clone()) == p
                })
            })
    };
    let domain: &[&str] = if varying.iter().any(|k| k == "modality") {
        &["modality"]
    } else if restates_other {
        &[]
    } else {
        &["train", "test"]
    };
    let panel_keys: Vec<String> = std::iter::once("algorithm")
        .chain(domain.iter().copied())
        .map(str::to_string)
        .filter(|k| k == "algorithm" || varying.contains(k))
        .collect();
    // Factors that only restate the domain (test = train = modality) are not series.
    let restated = ["modality", "train", "test"];
    let others: Vec<String> = varying
        .iter()
        .filter(|k| !panel_keys.contains(k) && !restated.contains(&k.as_str()) && *k != "pose_error")
        .cloned()
        .collect();
    if varying.iter().any(|k| k == "pose_error") {
        md.push_str("\n## F1 against pose error\n\n");
        let mut panels: BTreeMap<Vec<String>, Panel> = BTreeMap::new();
        for s in sums {
            let panel: Vec<String> = panel_keys
                .iter()
                .map(|k| s.factors.get(k).cloned().unwrap_or_default())
                .collect();
            let e: f64 = s.factors.get("pose_error").and_then(|v| v.parse().ok()).unwrap_or(0.0);
            panels
                .entry(panel)
                .or_default()
                .entry(label(&s.factors, &others))
                .or_default()
                .push((e, s.f1_mean));
        }
        for (panel, series) in panels {
            let name = panel.join(" ");
            let series: Vec<(String, Vec<(f64, f64)>)> = series
                .into_iter()
                .map(|(k, mut v)| {
                    v.sort_by(|x, y| x.0.total_cmp(&y.0));
                    (if k.is_empty() { name.clone() } else { k }, v)
                })
                .collect();
            let file = format!(
                "f1_vs_pose_error_{}.png",
                panel
                    .iter()
                    .filter(|p| !p.is_empty())
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("_")
            );
            let title = panel_keys
                .iter()
                .zip(&panel)
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ");
            crate::plot::line_chart(
                &out.join(&file),
                &format!("macro F1 against pose error: {title}"),
                "pose error bound (deg)",
                "macro F1",
                &series,
                Some((0.0, 1.0)),
            )?;
            let _ = writeln!(md, "![{title}]({file})\n");
        }
    }
    md.push_str("\n## Confusion matrices (rows true, columns declared, summed over runs)\n\n");
    for s in sums.iter().take(12) {
        let file = format!("confusion_cell{:03}.png", s.cell);
        let vals: Vec<f64> = s.confusion.iter().map(|&c| c as f64).collect();
        crate::plot::heatmap(
            &out.join(&file),
            &format!("cell {}: {}", s.cell, label(&s.factors, varying)),
            &spec.classes,
            &spec.classes,
            &vals,
            0,
        )?;
        let _ = writeln!(
            md,
            "- cell {} ({}): ![confusion]({file})",
            s.cell,
            label(&s.factors, varying)
        );
    }
    if sums.len() > 12 {
        let _ = writeln!(
            md,
            "\n(confusion images for the first 12 cells; every cell is in confusion.csv)"
        );
    }
    Ok(())
}

/// The ANOVA of per-run macro F1 over the varying factors, per algorithm (as the
/// study's Tables A.1-A.4). `None` when fewer than two factors vary.
pub fn anova_section(sums: &[CellSummary], varying: &[String]) -> Result<Option<String>, String> {
    let factors: Vec<String> = varying
        .iter()
        .filter(|k| *k != "algorithm" && *k != "test" && *k != "train")
        .cloned()
        .collect();
    if factors.is_empty() || sums.first().is_none_or(|s| s.f1_runs.len() < 2) {
        return Ok(None);
    }
    let mut md = String::from("\n## ANOVA of per-run macro F1\n\n");
    let mut algos: Vec<String> = sums
        .iter()
        .filter_map(|s| s.factors.get("algorithm").cloned())
        .collect();
    algos.sort();
    algos.dedup();
    for a in algos {
        let mut rows = Vec::new();
        for s in sums.iter().filter(|s| s.factors.get("algorithm") == Some(&a)) {
            let levels: Vec<String> = factors
                .iter()
                .map(|k| s.factors.get(k).cloned().unwrap_or_default())
                .collect();
            for &f in &s.f1_runs {
                rows.push((levels.clone(), f));
            }
        }
        let model = if factors.len() >= 2 {
            crate::anova::Model::TwoWay
        } else {
            crate::anova::Model::MainEffects
        };
        match crate::anova::anova(&factors, &rows, model) {
            Ok(t) => {
                let _ = writeln!(md, "### {}\n\n{}", a.to_uppercase(), crate::anova::to_markdown(&t));
            }
            Err(e) => {
                let _ = writeln!(md, "### {}\n\nANOVA not computed: {e}\n", a.to_uppercase());
            }
        }
    }
    Ok(Some(md))
}

/// The correlation study's report.
pub fn correlation_report(out: &Path, fin: &Finished, json: bool) -> Result<(), String> {
    let spec = &fin.meta.spec;
    let classes: Vec<String> = serde_json::from_value(spec["classes"].clone()).map_err(|e| format!("job.json: {e}"))?;
    let variants: Vec<String> =
        serde_json::from_value(spec["variants"].clone()).map_err(|e| format!("job.json: {e}"))?;
    let az: Vec<f64> = serde_json::from_value(spec["az_deg"].clone()).map_err(|e| format!("job.json: {e}"))?;
    let nv = variants.len();
    // per class, per variant: pearson and spearman per look
    let mut pear = vec![vec![Vec::new(); nv]; classes.len()];
    let mut spear = vec![vec![Vec::new(); nv]; classes.len()];
    let mut sim_sal: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    let mut sim_ig: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for (u, r) in records(&fin.csv) {
        let c: usize = r.get(1).and_then(|v| v.parse().ok()).ok_or("results.csv: bad class")?;
        let vals: Vec<f64> = r
            .get(3)
            .map(|v| v.split(' ').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_default();
        let k = u % az.len().max(1);
        match r.first().map(String::as_str) {
            Some("look") if vals.len() == 2 * nv => {
                for v in 0..nv {
                    pear[c][v].push((az[k], vals[v]));
                    spear[c][v].push((az[k], vals[nv + v]));
                }
            }
            Some("simrow-sal") => {
                sim_sal.insert((c, k), vals);
            }
            Some("simrow-ig") => {
                sim_ig.insert((c, k), vals);
            }
            _ => {}
        }
    }
    let mut md = format!(
        "# IG / SAL similarity (study Sections 4.2.3-4.2.5)\n\nSize that ran: {}. SAL images at SA {}, elevation {} degrees, {} looks per target.\n\n",
        spec["size"].as_str().unwrap_or(""),
        spec["sa"],
        spec["el_deg"],
        az.len()
    );
    md.push_str("## Pearson between IG and SAL images of the same look (Figs 4.24, 4.27)\n\n| target |");
    for v in &variants {
        let _ = write!(md, " {v} mean (min) |");
    }
    md.push_str(&format!("\n|---|{}\n", "---|".repeat(nv)));
    let mut csv = String::from("target,variant,pearson_mean,pearson_min,spearman_mean,spearman_min\n");
    let mut overall = vec![Vec::new(); nv];
    let mut overall_s = vec![Vec::new(); nv];
    for (c, name) in classes.iter().enumerate() {
        let _ = write!(md, "| {name} |");
        for v in 0..nv {
            let p: Vec<f64> = pear[c][v].iter().map(|x| x.1).collect();
            let s: Vec<f64> = spear[c][v].iter().map(|x| x.1).collect();
            overall[v].extend(&p);
            overall_s[v].extend(&s);
            let (pm, _) = mean_std(&p);
            let (sm, _) = mean_std(&s);
            let pmin = p.iter().copied().fold(f64::INFINITY, f64::min);
            let smin = s.iter().copied().fold(f64::INFINITY, f64::min);
            let _ = write!(md, " {pm:.4} ({pmin:.4}) |");
            let _ = writeln!(csv, "{name},{},{pm:.6},{pmin:.6},{sm:.6},{smin:.6}", variants[v]);
        }
        md.push('\n');
    }
    md.push_str("\n## Spearman between SAL and IG rank vectors (Figs 4.23, 4.26)\n\n| variant | Pearson mean | Spearman mean | Spearman min |\n|---|---|---|---|\n");
    let mut headline = serde_json::Map::new();
    for v in 0..nv {
        let (pm, _) = mean_std(&overall[v]);
        let (sm, _) = mean_std(&overall_s[v]);
        let smin = overall_s[v].iter().copied().fold(f64::INFINITY, f64::min);
        let _ = writeln!(md, "| {} | {pm:.4} | {sm:.4} | {smin:.4} |", variants[v]);
        headline.insert(
            variants[v].clone(),
            serde_json::json!({"pearson_mean": pm, "spearman_mean": sm, "spearman_min": smin}),
        );
        eprintln!(
            "{:<18} IG/SAL Pearson mean {pm:.4}, rank-vector Spearman mean {sm:.4}",
            variants[v]
        );
    }
    write_atomic(&out.join("correlation.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    md.push_str("\n## Figures\n\n");
    for (v, name) in variants.iter().enumerate().take(2) {
        let series: Vec<(String, Vec<(f64, f64)>)> = classes
            .iter()
            .enumerate()
            .map(|(c, n)| (n.clone(), pear[c][v].clone()))
            .collect();
        let file = format!("pearson_per_look_{name}.png");
        crate::plot::line_chart(
            &out.join(&file),
            &format!("Pearson(IG {name}, SAL) per look"),
            "azimuth (deg)",
            "Pearson",
            &series,
            Some((0.0, 1.0)),
        )?;
        let _ = writeln!(md, "![{name}]({file})\n");
    }
    // Similarity matrices of the first target against three targets (Fig 4.22).
    let n_az = az.len();
    for (domain, rows) in [("sal", &sim_sal), ("ig", &sim_ig)] {
        for other in [0usize, 2, 3].into_iter().filter(|&o| o < classes.len()) {
            let mut vals = Vec::with_capacity(n_az * n_az);
            for i in 0..n_az {
                let row = rows.get(&(0, i)).cloned().unwrap_or_default();
                for j in 0..n_az {
                    vals.push(row.get(other * n_az + j).copied().unwrap_or(0.0));
                }
            }
            let labels: Vec<String> = az.iter().map(|a| format!("{a:.0}")).collect();
            let file = format!("similarity_{domain}_{}_{}.png", classes[0], classes[other]);
            crate::plot::heatmap(
                &out.join(&file),
                &format!(
                    "{} similarity {} vs {}",
                    domain.to_uppercase(),
                    classes[0],
                    classes[other]
                ),
                &labels,
                &labels,
                &vals,
                2,
            )?;
            let _ = writeln!(md, "![{file}]({file})");
        }
    }
    write_atomic(&out.join("report.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    eprintln!("report: {}", out.join("report.md").display());
    if json {
        println!(
            "{}",
            serde_json::json!({"kind": "correlation", "variants": headline, "out": out.display().to_string()})
        );
    }
    Ok(())
}

/// The timing study's report, beside the study's Table 4.4.
pub fn timing_report(out: &Path, fin: &Finished, json: bool) -> Result<(), String> {
    let mut md = String::from(
        "# IG against SAL collection time, 180-look sweep (study Table 4.4)\n\nWall-clock medians on this machine; not reproducible bit for bit.\n\n| target | IG 1 thread (s) | IG all (s) | SAL SA=1 1 thread (s) | SAL all (s) | SAL/IG (1 thread) | study IG (s) | study SAL (s) | study SAL/IG |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut rows = Vec::new();
    for (_, r) in records(&fin.csv) {
        let f = |i: usize| r.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
        let name = r.first().cloned().unwrap_or_default();
        let (ig1, ign, sal1, saln) = (f(2), f(3), f(4), f(5));
        let study = crate::timing::STUDY_TABLE_4_4.iter().find(|s| s.0 == name);
        let (sig, ssal) = study.map_or((f64::NAN, f64::NAN), |s| (s.1, s.2));
        let _ = writeln!(
            md,
            "| {name} | {ig1:.3} | {ign:.3} | {sal1:.3} | {saln:.3} | {:.2} | {sig:.0} | {ssal:.0} | {:.2} |",
            sal1 / ig1,
            ssal / sig
        );
        eprintln!(
            "{name:<8} IG {ig1:.3} s / {ign:.3} s, SAL {sal1:.3} s / {saln:.3} s (1 thread / all); SAL/IG {:.2} (study {:.2})",
            sal1 / ig1,
            ssal / sig
        );
        rows.push(serde_json::json!({"target": name, "ig_1thread_s": ig1, "ig_all_s": ign, "sal_1thread_s": sal1, "sal_all_s": saln}));
    }
    write_atomic(&out.join("report.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    if json {
        println!("{}", serde_json::json!({"kind": "timing", "targets": rows}));
    }
    Ok(())
}

/// The speckle study's pixel statistics (the study's Fig 4.10): for each SA level and
/// nQ, the mean over on-target pixels of the coefficient of variation (sd / mean) of
/// a pixel's quantized level across 10 speckle realisations (aligned by the true
/// pose, quantized by atr-core). On-target pixels are those the IG image of the same
/// look puts above the quantization floor. The images are regenerated from the job's
/// seed, so a merged run writes the same section. (The study writes c_v as mean / sd;
/// this is its reciprocal, the usual definition, where lower means steadier.)
pub fn pixel_cv_section(out: &Path, spec: &EvalSpec, sums: &[CellSummary]) -> Result<String, String> {
    use host_gen::sensor::{Gain, to_u16};
    let mut sas: Vec<usize> = sums
        .iter()
        .filter_map(|s| s.factors.get("sa").and_then(|v| v.parse().ok()))
        .collect();
    sas.sort_unstable();
    sas.dedup();
    let targets = crate::cli::load_targets(&spec.classes, &[])?;
    let nqs = [2u8, 4, 8, 16];
    let looks = [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0];
    let trials = 10;
    let floor = atr_model::units::floor_ratio_q32(20.0);
    let mut csv = String::from("sa,nq,pixel_cv\n");
    let mut series: Vec<(String, Vec<(f64, f64)>)> = nqs.iter().map(|q| (format!("nQ={q}"), Vec::new())).collect();
    for &sa in &sas {
        let src = crate::studies::sal_source(host_gen::sim::Mode::Sal, sa, 0.0);
        let mut cv_sum = vec![0.0; nqs.len()];
        let mut n_px = 0usize;
        for (c, t) in targets.iter().enumerate() {
            for (k, &az) in looks.iter().enumerate() {
                let look = host_gen::geometry::Look::new(az, 15.0);
                let pose = atr_core::Pose::from_degrees(az).ok_or("pose")?;
                let align = |img: &host_gen::image::Image| {
                    let f = to_u16(img, Gain::Peak);
                    let mut a = vec![0u16; f.pixels.len()];
                    atr_core::align::align(&f.pixels, img.rows, img.cols, pose, &mut a);
                    a
                };
                let ig = align(
                    &t.image(&crate::studies::ig_source(), look, 0)
                        .map_err(|e| e.to_string())?,
                );
                let mut mask = vec![0u8; ig.len()];
                atr_core::quantize::quantize(&ig, 2, floor, &mut mask);
                let frames: Vec<Vec<u16>> = (0..trials)
                    .map(|r| {
                        t.image(&src, look, crate::eval::test_seed(spec.seed ^ 0xc0, c, k, r))
                            .map(|im| align(&im))
                    })
                    .collect::<Result<_, _>>()
                    .map_err(|e| e.to_string())?;
                for (qi, &nq) in nqs.iter().enumerate() {
                    let levels: Vec<Vec<u8>> = frames
                        .iter()
                        .map(|f| {
                            let mut l = vec![0u8; f.len()];
                            atr_core::quantize::quantize(f, nq, floor, &mut l);
                            l
                        })
                        .collect();
                    for p in (0..mask.len()).filter(|&p| mask[p] == 2) {
                        let v: Vec<f64> = levels.iter().map(|l| f64::from(l[p])).collect();
                        let (m, sd) = mean_std(&v);
                        cv_sum[qi] += if m > 0.0 { sd / m } else { 0.0 };
                        if qi == 0 {
                            n_px += 1;
                        }
                    }
                }
            }
        }
        for (qi, &nq) in nqs.iter().enumerate() {
            let cv = cv_sum[qi] / n_px.max(1) as f64;
            let _ = writeln!(csv, "{sa},{nq},{cv:.6}");
            series[qi].1.push((sa as f64, cv));
        }
    }
    write_atomic(&out.join("pixel_cv.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    crate::plot::line_chart(
        &out.join("pixel_cv.png"),
        "Pixel coefficient of variation of quantized levels (Fig 4.10)",
        "SA (looks averaged)",
        "mean sd/mean over on-target pixels",
        &series,
        None,
    )?;
    let mut md = String::from(
        "\n## Pixel variation against SA (Fig 4.10)\n\nMean coefficient of variation (sd / mean) of an on-target pixel's quantized level over 10 speckle realisations, 5 targets x 8 looks at el 15.\n\n| SA |",
    );
    for q in nqs {
        let _ = write!(md, " nQ {q} |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(nqs.len()));
    for (si, sa) in sas.iter().enumerate() {
        let _ = write!(md, "| {sa} |");
        for s in &series {
            let _ = write!(md, " {:.4} |", s.1[si].1);
        }
        md.push('\n');
    }
    md.push_str("\n![pixel cv](pixel_cv.png)\n");
    Ok(md)
}
