//! The eval report's figures built on [`crate::plot`] and [`crate::stats::anova`]:
//! F1 against pose error, confusion matrices and the factor ANOVA tables.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use atr_core::Algorithm;

use super::summary::CellSummary;
use crate::error::Result;
use crate::eval::EvalSpec;
use crate::factors::Factor;
use crate::stats::anova;

/// Series of one plot panel: label -> (pose error, F1) points.
type Panel = BTreeMap<String, Vec<(f64, f64)>>;

/// F1-against-pose-error plots (one per algorithm, a series per combination of the
/// other varying factors) and confusion heatmaps; appends their links to `md`.
pub fn eval_figures(
    out: &Path,
    spec: &EvalSpec,
    sums: &[CellSummary],
    varying: &[Factor],
    md: &mut String,
) -> Result<()> {
    // One panel per algorithm and domain (modality, or train -> test), one series
    // per combination of the remaining varying factors, as the study's figures.
    // train/test labels that only restate another varying factor (the speckle
    // study's "sal-sa5" is its SA) are neither panels nor series.
    let restates_other = {
        let pair = |s: &CellSummary| (s.factors.train.clone(), s.factors.test.clone());
        varying
            .iter()
            .filter(|k| {
                ![
                    Factor::Algorithm,
                    Factor::PoseError,
                    Factor::Train,
                    Factor::Test,
                    Factor::Modality,
                ]
                .contains(k)
            })
            .any(|&k| {
                type Pair = (Option<String>, Option<String>);
                let mut fwd: BTreeMap<Pair, Option<String>> = BTreeMap::new();
                let mut back: BTreeMap<Option<String>, Pair> = BTreeMap::new();
                sums.iter().all(|s| {
                    let (p, v) = (pair(s), s.factors.value(k));
                    v.is_some()
                        && *fwd.entry(p.clone()).or_insert_with(|| v.clone()) == v
                        && *back.entry(v).or_insert_with(|| p.clone()) == p
                })
            })
    };
    let domain: &[Factor] = if varying.contains(&Factor::Modality) {
        &[Factor::Modality]
    } else if restates_other {
        &[]
    } else {
        &[Factor::Train, Factor::Test]
    };
    let panel_keys: Vec<Factor> = std::iter::once(Factor::Algorithm)
        .chain(domain.iter().copied())
        .filter(|k| *k == Factor::Algorithm || varying.contains(k))
        .collect();
    // Factors that only restate the domain (test = train = modality) are not series.
    let restated = [Factor::Modality, Factor::Train, Factor::Test];
    let others: Vec<Factor> = varying
        .iter()
        .filter(|k| !panel_keys.contains(k) && !restated.contains(k) && **k != Factor::PoseError)
        .copied()
        .collect();
    if varying.contains(&Factor::PoseError) {
        md.push_str("\n## F1 against pose error\n\n");
        let mut panels: BTreeMap<Vec<String>, Panel> = BTreeMap::new();
        for s in sums {
            let panel: Vec<String> = panel_keys.iter().map(|&k| s.factors.text(k)).collect();
            let e = s.factors.pose_error.unwrap_or(0.0);
            panels
                .entry(panel)
                .or_default()
                .entry(s.factors.label(&others))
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
            &format!("cell {}: {}", s.cell, s.factors.label(varying)),
            &spec.classes,
            &spec.classes,
            &vals,
            0,
        )?;
        let _ = writeln!(
            md,
            "- cell {} ({}): ![confusion]({file})",
            s.cell,
            s.factors.label(varying)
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
/// study's Tables A.1-A.4). `None` when no factor but the algorithm and the domain
/// varies, or there are fewer than two runs.
pub fn anova_section(sums: &[CellSummary], varying: &[Factor]) -> Option<String> {
    let factors: Vec<Factor> = varying
        .iter()
        .filter(|k| ![Factor::Algorithm, Factor::Test, Factor::Train].contains(k))
        .copied()
        .collect();
    if factors.is_empty() || sums.first().is_none_or(|s| s.f1_runs.len() < 2) {
        return None;
    }
    let names: Vec<&str> = factors.iter().map(|k| k.name()).collect();
    let mut md = String::from("\n## ANOVA of per-run macro F1\n\n");
    let mut algos: Vec<Algorithm> = sums.iter().filter_map(|s| s.factors.algorithm).collect();
    algos.sort_by_key(|a| a.to_string());
    algos.dedup();
    for a in algos {
        let mut rows = Vec::new();
        for s in sums.iter().filter(|s| s.factors.algorithm == Some(a)) {
            let levels: Vec<String> = factors.iter().map(|&k| s.factors.text(k)).collect();
            for &f in &s.f1_runs {
                rows.push((levels.clone(), f));
            }
        }
        let model = if factors.len() >= 2 {
            anova::Model::TwoWay
        } else {
            anova::Model::MainEffects
        };
        let name = a.to_string().to_uppercase();
        match anova::anova(&names, &rows, model) {
            Ok(t) => {
                let _ = writeln!(md, "### {name}\n\n{}", anova::to_markdown(&t));
            }
            Err(e) => {
                let _ = writeln!(md, "### {name}\n\nANOVA not computed: {e}\n");
            }
        }
    }
    Some(md)
}
