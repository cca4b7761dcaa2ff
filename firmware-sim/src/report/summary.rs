//! Per-cell summaries of an eval job's decisions: macro F1 over runs, per-class
//! precision, recall and F1, confusion matrices, and which factors vary.

use std::fmt::Write as _;

use serde::{Serialize, Serializer};

use crate::error::{Error, Result};
use crate::eval::{EvalRecord, EvalSpec};
use crate::factors::{Factor, Factors};
use crate::stats::{ClassScores, Confusion, macro_f1, mean_std};

/// One cell's results.
#[derive(Clone, Debug, Serialize)]
pub struct CellSummary {
    /// Cell index.
    pub cell: usize,
    /// The cell's factors.
    pub factors: Factors,
    /// Macro F1 of each run.
    pub f1_runs: Vec<f64>,
    /// Mean macro F1 over runs.
    pub f1_mean: f64,
    /// Sample standard deviation over runs.
    pub f1_std: f64,
    /// Precision, recall and F1 per class, from the confusion matrix summed over
    /// runs, in class order.
    pub per_class: Vec<ClassSummary>,
    /// Confusion matrix summed over runs (rows true, columns declared), row-major;
    /// in JSON a nested array, `confusion[true][declared]`.
    #[serde(serialize_with = "nested_rows")]
    pub confusion: Vec<u64>,
}

/// One class's scores in a cell, with its name.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassSummary {
    /// The class name.
    pub class: String,
    /// Its support, precision, recall and F1.
    #[serde(flatten)]
    pub scores: ClassScores,
}

/// A square row-major matrix as nested rows.
fn nested_rows<S: Serializer>(counts: &[u64], s: S) -> std::result::Result<S::Ok, S::Error> {
    let n = counts.len().isqrt();
    let rows: Vec<&[u64]> = if n == 0 { Vec::new() } else { counts.chunks(n).collect() };
    rows.serialize(s)
}

/// Summaries of every cell.
pub fn summarize(spec: &EvalSpec, ds: &[EvalRecord]) -> Result<Vec<CellSummary>> {
    let n = spec.classes.len();
    let mut per: Vec<Vec<Confusion>> = vec![vec![Confusion::new(n); spec.runs]; spec.cells.len()];
    for d in ds {
        let m = per.get_mut(d.cell).and_then(|v| v.get_mut(d.run)).ok_or_else(|| {
            Error::Study(format!(
                "results.csv: decision of cell {} run {} outside the job's cells or runs",
                d.cell, d.run
            ))
        })?;
        m.add(d.true_class, d.declared_class)?;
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
            let per_class = total
                .per_class()
                .into_iter()
                .zip(&spec.classes)
                .map(|(scores, class)| ClassSummary {
                    class: class.clone(),
                    scores,
                })
                .collect();
            Ok(CellSummary {
                cell,
                factors: spec.cells[cell].factors.clone(),
                f1_runs,
                f1_mean,
                f1_std,
                per_class,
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

/// The factors that vary across `summaries`, in [`Factor::ALL`] order.
pub fn varying_factors(summaries: &[CellSummary]) -> Vec<Factor> {
    Factor::ALL
        .into_iter()
        .filter(|&k| {
            let mut vals: Vec<String> = summaries.iter().map(|s| s.factors.text(k)).collect();
            vals.sort_unstable();
            vals.dedup();
            vals.len() > 1
        })
        .collect()
}
