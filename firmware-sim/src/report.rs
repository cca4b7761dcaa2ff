//! Eval reports: per-cell macro F1 (mean and spread over runs), confusion
//! matrices, the factor ANOVA, plots and a Markdown summary, all computed from
//! `results.csv` and `job.json` alone, so a merged sharded run writes exactly the
//! report of an unsharded one.

use std::fmt::Write as _;
use std::path::Path;

use host_gen::io::atomic::write_atomic;
use serde::Serialize;

use crate::eval::{Decision, EvalSpec, decisions};
use crate::job::Finished;
use crate::stats::{Confusion, macro_f1, mean_std};

/// One cell's results.
#[derive(Clone, Debug, Serialize)]
pub struct CellSummary {
    /// Cell index.
    pub cell: usize,
    /// The cell's factors.
    pub factors: std::collections::BTreeMap<String, String>,
    /// Macro F1 of each run.
    pub f1_runs: Vec<f64>,
    /// Mean macro F1 over runs.
    pub f1_mean: f64,
    /// Sample standard deviation over runs.
    pub f1_std: f64,
    /// Confusion matrix summed over runs (rows true, columns declared).
    pub confusion: Vec<u64>,
}

/// Summaries of every cell.
pub fn summarize(spec: &EvalSpec, ds: &[Decision]) -> Result<Vec<CellSummary>, String> {
    let n = spec.classes.len();
    let mut per: Vec<Vec<Confusion>> = vec![vec![Confusion::new(n); spec.runs]; spec.cells.len()];
    for d in ds {
        let m = per
            .get_mut(d.cell)
            .and_then(|v| v.get_mut(d.run))
            .ok_or("decision outside the job's cells or runs")?;
        m.add(d.true_class, d.declared)?;
    }
    per.into_iter()
        .enumerate()
        .map(|(cell, runs)| {
            let f1_runs: Vec<f64> = runs.iter().map(macro_f1).collect();
            let (f1_mean, f1_std) = mean_std(&f1_runs);
            let mut total = Confusion::new(n);
            for r in &runs {
                total.merge(r)?;
            }
            Ok(CellSummary {
                cell,
                factors: spec.cells[cell].factors.clone(),
                f1_runs,
                f1_mean,
                f1_std,
                confusion: total.counts,
            })
        })
        .collect()
}

/// A confusion matrix as aligned text (rows true, columns declared).
pub fn confusion_text(classes: &[String], counts: &[u64]) -> String {
    let n = classes.len();
    let w = classes.iter().map(String::len).max().unwrap_or(4).max(6);
    let mut s = format!("{:>w$} |", "true\\decl");
    for c in classes {
        let _ = write!(s, " {c:>w$}");
    }
    s.push('\n');
    for (t, name) in classes.iter().enumerate() {
        let _ = write!(s, "{name:>w$} |");
        for d in 0..n {
            let _ = write!(s, " {:>w$}", counts.get(t * n + d).copied().unwrap_or(0));
        }
        s.push('\n');
    }
    s
}

/// The factor names that vary across `cells`, in a stable order.
pub fn varying_factors(summaries: &[CellSummary]) -> Vec<String> {
    let mut names: Vec<String> = summaries.iter().flat_map(|s| s.factors.keys().cloned()).collect();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .filter(|k| {
            let mut vals: Vec<&str> = summaries
                .iter()
                .map(|s| s.factors.get(k).map_or("", String::as_str))
                .collect();
            vals.sort_unstable();
            vals.dedup();
            vals.len() > 1
        })
        .collect()
}

/// The values of `keys` in `factors` ("" where absent), in `keys` order.
pub fn factor_values<'a>(factors: &'a std::collections::BTreeMap<String, String>, keys: &[String]) -> Vec<&'a str> {
    keys.iter().map(|k| factors.get(k).map_or("", String::as_str)).collect()
}

/// Appends `md` to `out/report.md`.
pub fn append_report(out: &Path, md: &str) -> Result<(), String> {
    let path = out.join("report.md");
    let mut report = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    report.push_str(md);
    write_atomic(&path, report.as_bytes()).map_err(|e| e.to_string())
}

/// Writes `summary.csv`, `summary.json`, `confusion.csv`, plots and `report.md`
/// for a finished eval-style job into `out`; returns the summaries.
pub fn write_eval_report(out: &Path, fin: &Finished, title: &str, notes: &str) -> Result<Vec<CellSummary>, String> {
    let spec: EvalSpec = serde_json::from_value(fin.meta.spec.clone()).map_err(|e| format!("job.json: {e}"))?;
    let ds = decisions(&fin.csv)?;
    let sums = summarize(&spec, &ds)?;
    let mut keys: Vec<String> = sums.iter().flat_map(|s| s.factors.keys().cloned()).collect();
    keys.sort();
    keys.dedup();
    let mut csv = format!("cell,{},f1_mean,f1_std,runs\n", keys.join(","));
    for s in &sums {
        let vals = factor_values(&s.factors, &keys);
        let _ = writeln!(
            csv,
            "{},{},{:.6},{:.6},{}",
            s.cell,
            vals.join(","),
            s.f1_mean,
            s.f1_std,
            s.f1_runs.len()
        );
    }
    write_atomic(&out.join("summary.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    let mut conf = String::from("cell,true_class,declared_class,count\n");
    for s in &sums {
        for (i, &c) in s.confusion.iter().enumerate() {
            let n = spec.classes.len();
            let _ = writeln!(conf, "{},{},{},{c}", s.cell, spec.classes[i / n], spec.classes[i % n]);
        }
    }
    write_atomic(&out.join("confusion.csv"), conf.as_bytes()).map_err(|e| e.to_string())?;
    let json = serde_json::json!({ "kind": fin.meta.kind, "classes": spec.classes, "runs": spec.runs, "seed": spec.seed,
        "size": spec.size, "cells": sums });
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&json)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    )
    .map_err(|e| e.to_string())?;

    let varying = varying_factors(&sums);
    let mut md = format!(
        "# {title}\n\n{notes}\n\nSize that ran: {}. Runs: {}, seed {}.\n\n",
        spec.size, spec.runs, spec.seed
    );
    let _ = writeln!(md, "| cell | {} | macro F1 (mean ± sd) |", varying.join(" | "));
    let _ = writeln!(md, "|---|{}---|", "---|".repeat(varying.len()));
    for s in &sums {
        let vals = factor_values(&s.factors, &varying);
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} ± {:.4} |",
            s.cell,
            vals.join(" | "),
            s.f1_mean,
            s.f1_std
        );
    }
    crate::figures::eval_figures(out, &spec, &sums, &varying, &mut md)?;
    if let Some(anova) = crate::figures::anova_section(&sums, &varying)? {
        md.push_str(&anova);
    }
    write_atomic(&out.join("report.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    Ok(sums)
}

fn title_of(kind: &str) -> (&'static str, &'static str) {
    match kind {
        "baseline" => (
            "Baseline: F1 against pose error, SAL and SAR (study Figs 4.2-4.3)",
            "Templates trained at 17 degrees, tested at 15 degrees; QMSE and MPM over nQ x bin size.",
        ),
        "speckle" => (
            "Speckle averaging (study Figs 4.8-4.10)",
            "Templates and test images at the same SA; F1 against pose error per SA.",
        ),
        "qpe" => (
            "Quadratic phase error (study Figs 4.12-4.13)",
            "Templates from clean SAL images; test images with QPE.",
        ),
        "prediction" => (
            "CAD-based performance prediction (study Section 4.3)",
            "Train and test on IG (CAD domain) against train and test on SAL (image domain).",
        ),
        "cad-templates" => (
            "CAD-based template formation (study Section 4.4)",
            "Train on IG and test on SAL, against train and test on SAL.",
        ),
        "anova" => (
            "Factor ANOVA (study Appendix A)",
            "A SAL factorial; per-run macro F1 is the response.",
        ),
        "demo" => (
            "salatr demo: IG templates, simulated SAL tests, fixed-point core",
            "Templates from IG images of the built-in targets; SAL test images; atr-core's fixed-point classifier.",
        ),
        _ => ("Evaluation", "The study's protocol on one pack."),
    }
}

/// Runs `shard` of `job` into `out`: a whole run writes its report (and prints its
/// headline figures); a shard writes its partial and says how to merge.
pub fn run_job(job: &dyn crate::job::Job, shard: crate::job::Shard, out: &Path, json: bool) -> Result<(), String> {
    match crate::job::run(job, shard, out, true)? {
        None => {
            eprintln!(
                "{}: wrote shard {}/{}; run `firmware-sim merge` when all shards are done",
                out.display(),
                shard.index,
                shard.count
            );
            Ok(())
        }
        Some(fin) => finish(out, &fin, json),
    }
}

/// Writes the report of any finished job into `out` and prints its headline
/// figures (stderr, or one JSON object on stdout with `json`).
pub fn finish(out: &Path, fin: &Finished, json: bool) -> Result<(), String> {
    match fin.meta.kind.as_str() {
        "correlation" => return crate::figures::correlation_report(out, fin, json),
        "timing" => return crate::figures::timing_report(out, fin, json),
        _ => {}
    }
    let (title, notes) = title_of(&fin.meta.kind);
    let spec: EvalSpec = serde_json::from_value(fin.meta.spec.clone()).map_err(|e| format!("job.json: {e}"))?;
    let sums = write_eval_report(out, fin, title, notes)?;
    let mut extra = serde_json::Value::Null;
    if fin.meta.kind == "prediction" || fin.meta.kind == "cad-templates" {
        let cad_test = if fin.meta.kind == "prediction" { "ig" } else { "sal" };
        let ds = decisions(&fin.csv)?;
        let pairs = crate::domains::pairs(&spec, &sums, &ds, cad_test)?;
        let (md, csv, mae, rho) = crate::domains::tables(&spec.classes, &pairs);
        write_atomic(&out.join("domains.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
        append_report(out, &md)?;
        eprintln!("CAD vs image domain: mean F1 absolute error {mae:.4}, mean template-score Spearman {rho:.4}");
        extra = serde_json::json!({ "f1_mean_abs_error": mae, "template_score_spearman": rho, "pairs": pairs });
    }
    if fin.meta.kind == "speckle" {
        let md = crate::figures::pixel_cv_section(out, &spec, &sums)?;
        append_report(out, &md)?;
    }
    let varying = varying_factors(&sums);
    for s in &sums {
        let vals: Vec<String> = varying
            .iter()
            .map(|k| format!("{k}={}", s.factors.get(k).map_or("", String::as_str)))
            .collect();
        eprintln!(
            "cell {:>3} {:<60} macro F1 {:.4} ± {:.4}",
            s.cell,
            vals.join(" "),
            s.f1_mean,
            s.f1_std
        );
    }
    if sums.len() <= 8 {
        for s in &sums {
            let vals: Vec<String> = varying
                .iter()
                .map(|k| format!("{k}={}", s.factors.get(k).map_or("", String::as_str)))
                .collect();
            eprintln!(
                "\nconfusion, cell {} {} (rows true, columns declared, {} runs):\n{}",
                s.cell,
                vals.join(" "),
                spec.runs,
                confusion_text(&spec.classes, &s.confusion)
            );
        }
    }
    eprintln!("report: {}", out.join("report.md").display());
    if json {
        let v = serde_json::json!({ "kind": fin.meta.kind, "classes": spec.classes, "runs": spec.runs, "cells": sums, "domains": extra,
            "out": out.display().to_string() });
        println!("{v}");
    }
    Ok(())
}
