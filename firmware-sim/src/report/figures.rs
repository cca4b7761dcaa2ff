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
/// A panel's series in drawing order: (label, points sorted by pose error).
type Series = Vec<(String, Vec<(f64, f64)>)>;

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
        // One figure per domain, one panel per algorithm (QMSE and MPM side by side on
        // the same axes), one series per combination of the other factors.
        let domain_keys: Vec<Factor> = panel_keys.iter().copied().filter(|k| *k != Factor::Algorithm).collect();
        let mut figures: BTreeMap<Vec<String>, BTreeMap<String, Panel>> = BTreeMap::new();
        for s in sums {
            let fig: Vec<String> = domain_keys.iter().map(|&k| s.factors.text(k)).collect();
            let e = s.factors.pose_error.unwrap_or(0.0);
            figures
                .entry(fig)
                .or_default()
                .entry(s.factors.text(Factor::Algorithm))
                .or_default()
                .entry(s.factors.label(&others))
                .or_default()
                .push((e, s.f1_mean));
        }
        for (fig, algos) in figures {
            // QMSE first, as the study's figures.
            let mut algos: Vec<(String, Panel)> = algos.into_iter().collect();
            algos.sort_by_key(|(a, _)| (a != "qmse", a.clone()));
            let labels: Vec<String> = {
                let mut l: Vec<String> = algos.iter().flat_map(|(_, p)| p.keys().cloned()).collect();
                l.sort();
                l.dedup();
                l
            };
            let mut points: Vec<Series> = Vec::new();
            for (_, panel) in &algos {
                points.push(
                    panel
                        .iter()
                        .map(|(k, v)| {
                            let mut v = v.clone();
                            v.sort_by(|x, y| x.0.total_cmp(&y.0));
                            (k.clone(), v)
                        })
                        .collect(),
                );
            }
            let panels: Vec<crate::plot::LinePanel> = algos
                .iter()
                .map(|(a, _)| a)
                .zip(&points)
                .map(|(algo, series)| crate::plot::LinePanel {
                    title: algo.to_uppercase(),
                    series: series
                        .iter()
                        .map(|(label, pts)| crate::plot::StyledSeries {
                            label,
                            points: pts,
                            color: labels.iter().position(|l| l == label).unwrap_or(0),
                            dashed: false,
                        })
                        .collect(),
                })
                .collect();
            let stem: Vec<String> = fig.iter().filter(|p| !p.is_empty()).cloned().collect();
            let file = if stem.is_empty() {
                "f1_vs_pose_error.png".to_string()
            } else {
                format!("f1_vs_pose_error_{}.png", stem.join("_"))
            };
            let title = domain_keys
                .iter()
                .zip(&fig)
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ");
            let heading = if title.is_empty() {
                "macro F1 against pose error".to_string()
            } else {
                format!("macro F1 against pose error: {title}")
            };
            crate::plot::line_panels(
                &out.join(&file),
                &heading,
                "pose error bound (deg)",
                "macro F1",
                &panels,
                crate::plot::YRange::Unit,
            )?;
            let alt = if title.is_empty() {
                "F1 against pose error"
            } else {
                &title
            };
            let _ = writeln!(md, "![{alt}]({file})\n");
        }
    }
    md.push_str("\n## Confusion matrices (rows true, columns declared, summed over runs)\n\n");
    for s in sums.iter().take(12) {
        let file = format!("confusion_cell{:03}.png", s.cell);
        let vals: Vec<f64> = s.confusion.iter().map(|&c| c as f64).collect();
        crate::plot::heatmap(
            &out.join(&file),
            &format!(
                "cell {}: {} (macro F1 {:.3})",
                s.cell,
                s.factors.label(varying),
                s.f1_mean
            ),
            ("true class", "declared class"),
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

/// Why the ANOVA of per-run macro F1 cannot be computed at all, or `None` when it can
/// (each algorithm's table may still fail on its own, e.g. a factor with one level
/// among that algorithm's cells).
pub fn anova_blocker(sums: &[CellSummary], factors: &[Factor]) -> Option<String> {
    let runs = sums.first().map_or(0, |s| s.f1_runs.len());
    if factors.is_empty() {
        Some(
            "no factor other than the algorithm and the train/test domain takes two levels \
             (every factor has one level)"
                .into(),
        )
    } else if runs < 2 {
        Some(format!(
            "{runs} run per cell: the response has no replicates to estimate the error from \
             (use --runs 2 or more)"
        ))
    } else {
        None
    }
}

/// The ANOVA of per-run macro F1 over the varying factors, per algorithm (as the
/// study's Tables A.1-A.4): writes `anova.csv` (one row per algorithm and source)
/// and `anova.json` into `out` and returns the report section. When it cannot be
/// computed (one run, one level), the section, the CSV (header only) and the JSON
/// (`"not_computed"`) say why.
pub fn anova_section(out: &Path, sums: &[CellSummary], varying: &[Factor]) -> Result<String> {
    let factors: Vec<Factor> = varying
        .iter()
        .filter(|k| ![Factor::Algorithm, Factor::Test, Factor::Train].contains(k))
        .copied()
        .collect();
    let names: Vec<&str> = factors.iter().map(|k| k.name()).collect();
    let mut md = String::from("\n## ANOVA of per-run macro F1\n\n");
    let header: Vec<&str> = std::iter::once("algorithm").chain(anova::CSV_HEADER).collect();
    let mut csv_rows: Vec<Vec<String>> = Vec::new();
    let mut tables = Vec::new();
    let blocker = anova_blocker(sums, &factors);
    if let Some(why) = &blocker {
        let _ = writeln!(md, "ANOVA not computed: {why}.");
    } else {
        let model = if factors.len() >= 2 {
            anova::Model::TwoWay
        } else {
            anova::Model::MainEffects
        };
        let mut algos: Vec<Option<Algorithm>> = sums.iter().map(|s| s.factors.algorithm).collect();
        algos.sort_by_key(|a| a.map(|a| a.to_string()));
        algos.dedup();
        for a in algos {
            let mut rows = Vec::new();
            for s in sums.iter().filter(|s| s.factors.algorithm == a) {
                let levels: Vec<String> = factors.iter().map(|&k| s.factors.text(k)).collect();
                for &f in &s.f1_runs {
                    rows.push((levels.clone(), f));
                }
            }
            let (label, key) = match a {
                Some(a) => (a.to_string().to_uppercase(), a.to_string()),
                None => ("All cells".to_string(), String::new()),
            };
            match anova::anova(&names, &rows, model) {
                Ok(t) => {
                    let _ = writeln!(md, "### {label}\n\n{}", anova::to_markdown(&t));
                    csv_rows.extend(anova::csv_rows(&t).into_iter().map(|r| {
                        let mut row = vec![key.clone()];
                        row.extend(r);
                        row
                    }));
                    tables.push(serde_json::json!({ "algorithm": a, "table": t }));
                }
                Err(e) => {
                    let _ = writeln!(md, "### {label}\n\nANOVA not computed: {e}.\n");
                    tables.push(serde_json::json!({ "algorithm": a, "not_computed": e.to_string() }));
                }
            }
        }
    }
    super::eval::write_csv(&out.join("anova.csv"), &header, &csv_rows)?;
    let json = serde_json::json!({
        "response": "per-run macro F1",
        "factors": names,
        "model": if factors.len() >= 2 { "main effects and two-way interactions" } else { "main effects" },
        "not_computed": blocker,
        "tables": tables,
    });
    let path = out.join("anova.json");
    let text = serde_json::to_string_pretty(&json).map_err(|source| crate::error::Error::Json {
        path: path.clone(),
        source,
    })?;
    host_gen::io::atomic::write_atomic(&path, text.as_bytes())?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factors::Factors;

    fn cell(cell: usize, nq: u8, f1_runs: Vec<f64>) -> CellSummary {
        CellSummary {
            cell,
            factors: Factors {
                algorithm: Some(Algorithm::Qmse),
                nq: Some(nq),
                ..Factors::default()
            },
            f1_mean: f1_runs.iter().sum::<f64>() / f1_runs.len() as f64,
            f1_runs,
            f1_std: 0.0,
            per_class: Vec::new(),
            confusion: vec![1, 0, 0, 1],
        }
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("fs-anova-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn anova_says_why_it_cannot_be_computed() {
        // One run per cell: no replicates.
        let d = dir("one-run");
        let sums = [cell(0, 2, vec![0.5]), cell(1, 4, vec![0.7])];
        let md = anova_section(&d, &sums, &[Factor::Nq]).unwrap();
        assert!(md.contains("## ANOVA of per-run macro F1"), "{md}");
        assert!(md.contains("ANOVA not computed: 1 run per cell"), "{md}");
        assert!(md.contains("--runs 2"), "{md}");
        assert_eq!(
            std::fs::read_to_string(d.join("anova.csv")).unwrap(),
            "algorithm,source,sum_sq,df,mean_sq,f,p\n"
        );
        let j: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("anova.json")).unwrap()).unwrap();
        assert!(j["not_computed"].as_str().unwrap().contains("1 run per cell"), "{j}");
        // Nothing varies but the algorithm: one level of every factor.
        let md = anova_section(&d, &sums, &[Factor::Algorithm]).unwrap();
        assert!(
            md.contains("ANOVA not computed: no factor") && md.contains("one level"),
            "{md}"
        );
        // A factor with one level among one algorithm's cells: that table says so.
        let mut mpm = cell(2, 2, vec![0.4, 0.45]);
        mpm.factors.algorithm = Some(Algorithm::Mpm);
        let sums = [cell(0, 2, vec![0.5, 0.52]), cell(1, 4, vec![0.7, 0.66]), mpm];
        let md = anova_section(&d, &sums, &[Factor::Algorithm, Factor::Nq]).unwrap();
        assert!(md.contains("### QMSE\n\n| Source |"), "{md}");
        assert!(
            md.contains("### MPM\n\nANOVA not computed: anova: factor nq has 1 level(s)"),
            "{md}"
        );
        let csv = std::fs::read_to_string(d.join("anova.csv")).unwrap();
        assert!(csv.lines().nth(1).unwrap().starts_with("qmse,nq,"), "{csv}");
        let j: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("anova.json")).unwrap()).unwrap();
        assert!(j["not_computed"].is_null());
        // Algorithms in name order: MPM, then QMSE.
        assert!(j["tables"][0]["not_computed"].as_str().unwrap().contains("1 level"));
        assert_eq!(j["tables"][1]["algorithm"], "qmse");
        assert_eq!(j["tables"][1]["table"]["rows"][0]["df"], 1);
        assert_eq!(j["tables"][1]["table"]["method"], "balanced");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
