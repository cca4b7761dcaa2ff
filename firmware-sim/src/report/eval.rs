//! The eval report: `summary.csv`, `per_class.csv`, `summary.json`, `confusion.csv`,
//! the ANOVA (`anova.csv`, `anova.json`), plots and `report.md` of a finished
//! eval-style job, and its headline figures. Every CSV is written by the `csv` crate
//! ([`crate::record::csv_string`]), so class names with commas or quotes stay one field.

use std::fmt::Write as _;
use std::path::Path;

use host_gen::io::atomic::write_atomic;

use super::figures;
use super::reject::CellRejection;
use super::summary::{CellSummary, confusion_text, summarize, varying_factors};
use crate::error::{Error, Result};
use crate::eval::{EvalRecord, EvalSpec, PoseSource};
use crate::factors::Factor;
use crate::job::{Finished, Kind};
use crate::record::{check_name, csv_string};

/// Appends `md` to `out/report.md`.
pub fn append_report(out: &Path, md: &str) -> Result<()> {
    let path = out.join("report.md");
    let mut report = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
    report.push_str(md);
    Ok(write_atomic(&path, report.as_bytes())?)
}

/// How a cell's `confusion` reads in summary.json and `--json` output.
pub const CONFUSION_LAYOUT: &str =
    "confusion[t][d]: samples of true class classes[t] declared classes[d], summed over runs";

/// Writes `rows` under `header` to `path` as CSV (the `csv` crate quotes what needs it).
pub fn write_csv<H: AsRef<str>>(path: &Path, header: &[H], rows: &[Vec<String>]) -> Result<()> {
    let text = csv_string(header, rows).map_err(|e| Error::Csv {
        path: path.to_path_buf(),
        line: 0,
        what: e.to_string(),
    })?;
    Ok(write_atomic(path, text.as_bytes())?)
}

/// A finished eval-style job read back: its spec, its decisions and the cell summaries.
pub struct EvalReport {
    /// The job's spec.
    pub spec: EvalSpec,
    /// Every decision of `results.csv`.
    pub records: Vec<EvalRecord>,
    /// Per-cell summaries.
    pub sums: Vec<CellSummary>,
    /// Per cell with rejection thresholds: acceptance, rejection, ROC summary.
    pub rejection: Vec<CellRejection>,
}

/// Writes `summary.csv`, `summary.json`, `confusion.csv`, plots and `report.md`
/// for a finished eval-style job into `out`.
pub fn write_eval_report(out: &Path, fin: &Finished, title: &str, notes: &str) -> Result<EvalReport> {
    let spec: EvalSpec = fin.spec()?;
    let records: Vec<EvalRecord> = fin.records()?.into_iter().map(|(_, r)| r).collect();
    let sums = summarize(&spec, &records)?;
    let keys: Vec<Factor> = Factor::ALL
        .into_iter()
        .filter(|&k| sums.iter().any(|s| s.factors.value(k).is_some()))
        .collect();
    for c in &spec.classes {
        check_name(c).map_err(|e| Error::Study(format!("{}: {e}", fin.dir.join("job.json").display())))?;
    }
    let names: Vec<&str> = keys.iter().map(|k| k.name()).collect();
    let header: Vec<&str> = std::iter::once("cell")
        .chain(names.iter().copied())
        .chain(["f1_mean", "f1_std", "runs"])
        .collect();
    let rows: Vec<Vec<String>> = sums
        .iter()
        .map(|s| {
            std::iter::once(s.cell.to_string())
                .chain(keys.iter().map(|&k| s.factors.text(k)))
                .chain([
                    format!("{:.6}", s.f1_mean),
                    format!("{:.6}", s.f1_std),
                    s.f1_runs.len().to_string(),
                ])
                .collect()
        })
        .collect();
    write_csv(&out.join("summary.csv"), &header, &rows)?;
    // Per class: precision, recall and F1 from the confusion matrix summed over runs
    // (empty where undefined: precision of a class never declared, recall of a class
    // with no test sample).
    let header: Vec<&str> = std::iter::once("cell")
        .chain(names.iter().copied())
        .chain(["class", "support", "declared", "precision", "recall", "f1"])
        .collect();
    let opt = |v: Option<f64>| v.map(|v| format!("{v:.6}")).unwrap_or_default();
    let keys = &keys;
    let rows: Vec<Vec<String>> = sums
        .iter()
        .flat_map(|s| {
            s.per_class.iter().map(move |c| {
                std::iter::once(s.cell.to_string())
                    .chain(keys.iter().map(|&k| s.factors.text(k)))
                    .chain([
                        c.class.clone(),
                        c.scores.support.to_string(),
                        c.scores.declared.to_string(),
                        opt(c.scores.precision),
                        opt(c.scores.recall),
                        opt(c.scores.f1),
                    ])
                    .collect()
            })
        })
        .collect();
    write_csv(&out.join("per_class.csv"), &header, &rows)?;
    let n = spec.classes.len();
    let mut rows = Vec::new();
    for s in &sums {
        for (i, &c) in s.confusion.iter().enumerate() {
            rows.push(vec![
                s.cell.to_string(),
                spec.classes[i / n].clone(),
                spec.classes[i % n].clone(),
                c.to_string(),
            ]);
        }
    }
    write_csv(
        &out.join("confusion.csv"),
        &["cell", "true_class", "declared_class", "count"],
        &rows,
    )?;
    let json = serde_json::json!({ "kind": fin.meta.kind, "classes": spec.classes, "runs": spec.runs, "seed": spec.seed,
        "size": spec.size, "confusion_layout": CONFUSION_LAYOUT, "cells": sums });
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&json).map_err(|source| Error::Json {
        path: path.clone(),
        source,
    })?;
    write_atomic(&path, text.as_bytes())?;

    let varying = varying_factors(&sums);
    let mut md = format!(
        "# {title}\n\n{notes}\n\nSize that ran: {}. Runs: {}, seed {}.\n\n",
        spec.size, spec.runs, spec.seed
    );
    let names: Vec<&str> = varying.iter().map(|k| k.name()).collect();
    let _ = writeln!(md, "| cell | {} | macro F1 (mean ± sd) |", names.join(" | "));
    let _ = writeln!(md, "|---|{}---|", "---|".repeat(varying.len()));
    for s in &sums {
        let vals: Vec<String> = varying.iter().map(|&k| s.factors.text(k)).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} ± {:.4} |",
            s.cell,
            vals.join(" | "),
            s.f1_mean,
            s.f1_std
        );
    }
    if let Some(t) = pose_error_table(&spec, &records) {
        md.push_str(&t);
    }
    figures::eval_figures(out, &spec, &sums, &varying, &mut md)?;
    md.push_str(&figures::anova_section(out, &sums, &varying)?);
    let label = |c: usize| sums.get(c).map(|s| s.factors.label(&varying)).unwrap_or_default();
    let (reject_md, rejection) = super::reject::write_rejection(out, &spec, &records, &label)?;
    md.push_str(&reject_md);
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    Ok(EvalReport {
        spec,
        records,
        sums,
        rejection,
    })
}

/// Prints an eval report's headline figures (stderr: macro F1 per cell, the
/// confusion matrices of a small job), or with `json` one JSON object on stdout
/// holding the cells and `extra` under its name (`Err` when stdout cannot take it).
pub fn print_eval(
    out: &Path,
    kind: Kind,
    r: &EvalReport,
    extra: Option<(&str, serde_json::Value)>,
    json: bool,
) -> Result<()> {
    let (spec, sums) = (&r.spec, &r.sums);
    let varying = varying_factors(sums);
    for s in sums {
        eprintln!(
            "cell {:>3} {:<60} macro F1 {:.4} ± {:.4}",
            s.cell,
            s.factors.label(&varying),
            s.f1_mean,
            s.f1_std
        );
    }
    if sums.len() <= 8 {
        for s in sums {
            eprintln!(
                "\nconfusion, cell {} {} (rows true, columns declared, {} runs):\n{}",
                s.cell,
                s.factors.label(&varying),
                spec.runs,
                confusion_text(&spec.classes, &s.confusion)
            );
        }
    }
    if let Some(t) = pose_error_table(spec, &r.records) {
        eprintln!("{}", t.trim_end());
    }
    for c in &r.rejection {
        let confusers = if c.confuser_images == 0 {
            format!("no confusers; 95% acceptance at threshold scale {:.3}", c.scale_at_95)
        } else {
            format!(
                "confuser rejection {:.4} ({} images); at 95% acceptance (scale {:.3}): rejection {:.4}",
                c.confuser_rejection, c.confuser_images, c.scale_at_95, c.rejection_at_95
            )
        };
        eprintln!(
            "cell {:>3} {:<40} in-library accuracy {:.4}, acceptance {:.4}; {confusers}",
            c.cell, c.label, c.in_library_accuracy, c.in_library_acceptance,
        );
    }
    eprintln!("report: {}", out.join("report.md").display());
    if json {
        let mut v = serde_json::json!({ "kind": kind, "classes": spec.classes, "runs": spec.runs,
            "confusion_layout": CONFUSION_LAYOUT, "cells": sums, "out": out.display().to_string() });
        if let (false, Some(map)) = (r.rejection.is_empty(), v.as_object_mut()) {
            let acc: Vec<f64> = r.rejection.iter().map(|c| c.in_library_acceptance).collect();
            let rej: Vec<f64> = r.rejection.iter().map(|c| c.confuser_rejection).collect();
            map.insert("in_library_acceptance".into(), serde_json::json!(acc));
            map.insert("confuser_rejection".into(), serde_json::json!(rej));
            map.insert("rejection".into(), serde_json::json!(r.rejection));
        }
        if let (Some((name, value)), Some(map)) = (extra, v.as_object_mut()) {
            map.insert(name.to_string(), value);
        }
        crate::error::print_stdout(v)?;
    }
    Ok(())
}

/// The whole report of an eval-style job with no study-specific section.
pub fn eval_report(out: &Path, fin: &Finished, title: &str, notes: &str, json: bool) -> Result<()> {
    let r = write_eval_report(out, fin, title, notes)?;
    print_eval(out, fin.meta.kind, &r, None, json)
}

/// The title of `firmware-sim eval`'s report.
pub const EVAL_TITLE: &str = "Evaluation";
/// The description of `firmware-sim eval`'s report.
pub const EVAL_NOTES: &str = "The study's protocol on one pack.";

/// `|est - true|` wrapped into `[0, 180]` degrees.
pub fn wrapped_pose_error(est_deg: f64, true_deg: f64) -> f64 {
    let d = (est_deg - true_deg).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The `q`-quantile (0..=1) of sorted values, nearest rank.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// For the cells whose pose came from the core: the distribution of the pose error
/// `|estimated - true|` (wrapped, degrees) as a markdown table, or `None` when no
/// cell used the core's pose.
pub fn pose_error_table(spec: &EvalSpec, records: &[EvalRecord]) -> Option<String> {
    let core: Vec<usize> = (0..spec.cells.len())
        .filter(|&c| spec.cells[c].pose_source == PoseSource::Core)
        .collect();
    if core.is_empty() {
        return None;
    }
    let mut md = String::from(
        "\n## Pose error of the core's estimate\n\n`|estimated - true|` wrapped into [0, 180] degrees, over every \
         test image and run; \"flipped\": error above 90 degrees (the wrong end of the axis).\n\n\
         | cell | images | median | p90 | mean | within 5 deg | flipped |\n|---|---|---|---|---|---|---|\n",
    );
    for c in core {
        let mut e: Vec<f64> = records
            .iter()
            .filter(|r| r.cell == c)
            .map(|r| wrapped_pose_error(r.est_pose_deg.0, r.az_deg.0))
            .collect();
        e.sort_by(f64::total_cmp);
        let n = e.len().max(1) as f64;
        let share = |f: &dyn Fn(f64) -> bool| e.iter().filter(|&&x| f(x)).count() as f64 / n;
        let _ = writeln!(
            md,
            "| {c} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} |",
            e.len(),
            quantile(&e, 0.5),
            quantile(&e, 0.9),
            e.iter().sum::<f64>() / n,
            share(&|x| x <= 5.0),
            share(&|x| x > 90.0)
        );
    }
    Some(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_errors_wrap_and_quantiles_rank() {
        assert_eq!(wrapped_pose_error(359.0, 1.0), 2.0);
        assert_eq!(wrapped_pose_error(1.0, 359.0), 2.0);
        assert_eq!(wrapped_pose_error(190.0, 10.0), 180.0);
        assert_eq!(wrapped_pose_error(-725.0, 0.0), 5.0);
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(
            (quantile(&v, 0.5), quantile(&v, 0.9), quantile(&v, 1.0)),
            (5.0, 9.0, 10.0)
        );
        assert!(quantile(&[], 0.5).is_nan());
    }
}
