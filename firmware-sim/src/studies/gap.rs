//! The gap table the template-source studies share (issue 10): macro F1 of several
//! *domains* (a training source and a test set, `ig -> sal`, `ig-speckle -> sal`,
//! `sal -> sal`, ...) side by side, one row per combination of algorithm, nQ, bin,
//! pose error, SA and QPE, and how far a *candidate* domain is from the *reference*
//! one: `|F1(candidate) - F1(reference)|` and the mean absolute difference of their
//! row-normalised confusion matrices. Written as `NAME.csv`, a Markdown section and
//! a plot of F1 against SA (or QPE) per domain, one PNG per algorithm.
//!
//! A row is a reference cell. A domain's cell fills the row when its train and test
//! labels are the domain's and its algorithm, nQ, bin, pose error, SA and QPE equal
//! the row's; a factor the domain's cell does not have (IG -> IG has no SA) matches
//! every row, so an SA-independent domain repeats down the SA column.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use host_gen::io::atomic::write_atomic;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::factors::{Factor, Factors, num};
use crate::plot::StyledSeries;
use crate::report::CellSummary;
use crate::stats::{Confusion, confusion_mae};

/// A training source tested on a test set, as cells label them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Domain {
    /// The cells' `train` label.
    pub train: String,
    /// The cells' `test` label.
    pub test: String,
}

impl Domain {
    /// The domain `train -> test`.
    pub fn new(train: &str, test: &str) -> Self {
        Domain {
            train: train.into(),
            test: test.into(),
        }
    }

    /// `train -> test`, for tables and legends.
    pub fn name(&self) -> String {
        format!("{} -> {}", self.train, self.test)
    }

    /// `train_to_test`, for CSV headers.
    fn column(&self) -> String {
        format!("{}_to_{}", self.train, self.test)
    }

    fn holds(&self, f: &Factors) -> bool {
        f.train.as_deref() == Some(self.train.as_str()) && f.test.as_deref() == Some(self.test.as_str())
    }
}

/// Which domains a gap table compares.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GapSpec {
    /// The domains, in column order.
    pub domains: Vec<Domain>,
    /// Index of the candidate domain (the one whose gap is measured).
    pub candidate: usize,
    /// Index of the reference domain (the one every row comes from).
    pub reference: usize,
    /// The gap a row must not exceed to meet the figure.
    pub tolerance: f64,
}

/// One row of the gap table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GapRow {
    /// Algorithm, nQ, bin, pose error, SA and QPE of the row (those the reference
    /// cell has).
    pub key: Factors,
    /// Mean macro F1 of each domain (`None` where it has no matching cell).
    pub f1: Vec<Option<f64>>,
    /// Standard deviation of macro F1 over runs, per domain.
    pub f1_std: Vec<Option<f64>>,
    /// The cell of each domain that fills the row.
    pub cells: Vec<Option<usize>>,
    /// `|F1(candidate) - F1(reference)|`.
    pub gap: Option<f64>,
    /// Mean absolute difference of the candidate's and the reference's row-normalised
    /// confusion matrices.
    pub confusion_mae: Option<f64>,
}

impl GapRow {
    /// Whether the gap is within `tolerance` (`None` without a candidate cell).
    pub fn met(&self, tolerance: f64) -> Option<bool> {
        self.gap.map(|g| g <= tolerance + 1e-12)
    }
}

/// The factors a row is keyed by.
pub(crate) const KEYS: [Factor; 6] = [
    Factor::Algorithm,
    Factor::Nq,
    Factor::Bin,
    Factor::PoseError,
    Factor::Sa,
    Factor::Qpe,
];

fn row_key(f: &Factors) -> Factors {
    Factors {
        algorithm: f.algorithm,
        nq: f.nq,
        bin: f.bin,
        pose_error: f.pose_error,
        sa: f.sa,
        qpe: f.qpe,
        ..Factors::default()
    }
}

/// Whether a cell with factors `cell` fills the row `row`: every key factor the cell
/// has equals the row's.
fn fills(cell: &Factors, row: &Factors) -> bool {
    KEYS.iter().all(|&k| match cell.value(k) {
        None => true,
        v => v == row.value(k),
    })
}

/// Sorts rows by algorithm, nQ, bin, pose error, QPE, then SA.
fn sort_rows(rows: &mut [GapRow]) {
    let o = |x: Option<f64>| x.unwrap_or(f64::NEG_INFINITY);
    rows.sort_by(|a, b| {
        let (a, b) = (&a.key, &b.key);
        a.algorithm
            .map(|x| x.to_string())
            .cmp(&b.algorithm.map(|x| x.to_string()))
            .then(a.nq.cmp(&b.nq))
            .then(o(a.bin).total_cmp(&o(b.bin)))
            .then(o(a.pose_error).total_cmp(&o(b.pose_error)))
            .then(o(a.qpe).total_cmp(&o(b.qpe)))
            .then(a.sa.cmp(&b.sa))
    });
}

/// The gap table of `sums` (over `n_classes` classes) under `spec`.
///
/// Errors if a domain index is out of range, two cells of one domain fill the same
/// row, or two confusion matrices differ in size.
pub fn gap_rows(sums: &[CellSummary], n_classes: usize, spec: &GapSpec) -> Result<Vec<GapRow>> {
    let (Some(reference), Some(_)) = (spec.domains.get(spec.reference), spec.domains.get(spec.candidate)) else {
        return Err(Error::Study(format!(
            "gap table: candidate {} or reference {} is not one of {} domains",
            spec.candidate,
            spec.reference,
            spec.domains.len()
        )));
    };
    let mut rows = Vec::new();
    for r in sums.iter().filter(|s| reference.holds(&s.factors)) {
        let key = row_key(&r.factors);
        let mut found: Vec<Option<&CellSummary>> = Vec::new();
        for d in &spec.domains {
            let mut m = sums.iter().filter(|s| d.holds(&s.factors) && fills(&s.factors, &key));
            let first = m.next();
            if let (Some(a), Some(b)) = (first, m.next()) {
                return Err(Error::Study(format!(
                    "gap table: cells {} and {} of {} both fill the row {}",
                    a.cell,
                    b.cell,
                    d.name(),
                    key.label(&KEYS)
                )));
            }
            found.push(first);
        }
        let f1: Vec<Option<f64>> = found.iter().map(|c| c.map(|c| c.f1_mean)).collect();
        let (cand, refc) = (found[spec.candidate], found[spec.reference]);
        let (gap, mae) = match (cand, refc) {
            (Some(c), Some(r)) => {
                let conf = |s: &CellSummary| Confusion {
                    n: n_classes,
                    counts: s.confusion.clone(),
                };
                (
                    Some((c.f1_mean - r.f1_mean).abs()),
                    Some(confusion_mae(&conf(c), &conf(r))?),
                )
            }
            _ => (None, None),
        };
        rows.push(GapRow {
            key,
            f1,
            f1_std: found.iter().map(|c| c.map(|c| c.f1_std)).collect(),
            cells: found.iter().map(|c| c.map(|c| c.cell)).collect(),
            gap,
            confusion_mae: mae,
        });
    }
    sort_rows(&mut rows);
    Ok(rows)
}

/// The key factors any row sets, in [`KEYS`] order.
fn row_factors(rows: &[GapRow]) -> Vec<Factor> {
    KEYS.into_iter()
        .filter(|&k| rows.iter().any(|r| r.key.value(k).is_some()))
        .collect()
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map(|v| format!("{v:.digits$}")).unwrap_or_default()
}

fn yes_no(x: Option<bool>) -> &'static str {
    match x {
        Some(true) => "yes",
        Some(false) => "no",
        None => "",
    }
}

/// The gap table as CSV: the key factors, `f1_TRAIN_to_TEST` per domain, `gap`,
/// `confusion_mae`, `met`.
pub fn gap_csv(spec: &GapSpec, rows: &[GapRow]) -> String {
    let keys = row_factors(rows);
    let mut head: Vec<String> = keys.iter().map(|k| k.name().to_string()).collect();
    head.extend(spec.domains.iter().map(|d| format!("f1_{}", d.column())));
    head.extend(["gap", "confusion_mae", "met"].map(String::from));
    let mut s = head.join(",");
    s.push('\n');
    for r in rows {
        let mut v: Vec<String> = keys.iter().map(|&k| r.key.text(k)).collect();
        v.extend(r.f1.iter().map(|&f| opt(f, 6)));
        v.push(opt(r.gap, 6));
        v.push(opt(r.confusion_mae, 6));
        v.push(yes_no(r.met(spec.tolerance)).into());
        s.push_str(&v.join(","));
        s.push('\n');
    }
    s
}

/// What a gap table comes to: rows with a gap, rows within the tolerance, the
/// largest gap and the mean confusion MAE.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GapSummary {
    /// Rows with both a candidate and a reference cell.
    pub rows: usize,
    /// Of those, rows whose gap is within the tolerance.
    pub met: usize,
    /// The largest gap.
    pub max_gap: f64,
    /// The mean confusion MAE.
    pub mean_confusion_mae: f64,
}

/// The [`GapSummary`] of `rows` under `spec`.
pub fn gap_summary(spec: &GapSpec, rows: &[GapRow]) -> GapSummary {
    let gaps: Vec<(f64, f64)> = rows.iter().filter_map(|r| r.gap.zip(r.confusion_mae)).collect();
    let n = gaps.len();
    GapSummary {
        rows: n,
        met: rows.iter().filter(|r| r.met(spec.tolerance) == Some(true)).count(),
        max_gap: gaps.iter().map(|g| g.0).fold(0.0, f64::max),
        mean_confusion_mae: if n == 0 {
            0.0
        } else {
            gaps.iter().map(|g| g.1).sum::<f64>() / n as f64
        },
    }
}

/// The gap table as a Markdown section headed `title`, with its summary line.
pub fn gap_markdown(title: &str, spec: &GapSpec, rows: &[GapRow]) -> String {
    let keys = row_factors(rows);
    let (cand, refd) = (&spec.domains[spec.candidate], &spec.domains[spec.reference]);
    let mut md = format!(
        "\n## {title}\n\nMacro F1 (mean ± sd over runs) per domain (templates -> test images); gap = |F1({}) - F1({})|, confusion MAE = mean absolute difference of their row-normalised confusion matrices; met: gap <= {}.\n\n|",
        cand.name(),
        refd.name(),
        num(spec.tolerance)
    );
    for k in &keys {
        let _ = write!(md, " {k} |");
    }
    for d in &spec.domains {
        let _ = write!(md, " {} |", d.name());
    }
    md.push_str(" gap | confusion MAE | met |\n|");
    md.push_str(&"---|".repeat(keys.len() + spec.domains.len() + 3));
    md.push('\n');
    for r in rows {
        md.push('|');
        for &k in &keys {
            let _ = write!(md, " {} |", r.key.text(k));
        }
        for (f, s) in r.f1.iter().zip(&r.f1_std) {
            match (f, s) {
                (Some(f), Some(s)) => {
                    let _ = write!(md, " {f:.4} ± {s:.4} |");
                }
                _ => md.push_str(" |"),
            }
        }
        let _ = writeln!(
            md,
            " {} | {} | {} |",
            opt(r.gap, 4),
            opt(r.confusion_mae, 4),
            yes_no(r.met(spec.tolerance))
        );
    }
    let s = gap_summary(spec, rows);
    let _ = writeln!(
        md,
        "\nGap <= {} in {} of {} rows; largest gap {:.4}; mean confusion MAE {:.4}.",
        num(spec.tolerance),
        s.met,
        s.rows,
        s.max_gap,
        s.mean_confusion_mae
    );
    md
}

/// Plots F1 against `x` (SA, on a log10 axis, or QPE) per domain, one PNG per
/// algorithm, `STEM_ALGORITHM.png` titled `title`, at nQ 4 (or the first nQ), the
/// first bin and the smallest pose error of the rows: one line per domain. Returns
/// the file names.
pub fn gap_plots(
    out: &Path,
    stem: &str,
    title: &str,
    x: Factor,
    spec: &GapSpec,
    rows: &[GapRow],
) -> Result<Vec<String>> {
    let first = |f: fn(&Factors) -> Option<f64>| {
        rows.iter()
            .filter_map(|r| f(&r.key))
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))))
    };
    let bin = rows.iter().find_map(|r| r.key.bin);
    let err = first(|k| k.pose_error);
    // One nQ per plot (4, the study's best, where the rows have it): one line per domain.
    let nq = if rows.iter().any(|r| r.key.nq == Some(4)) {
        Some(4)
    } else {
        rows.iter().find_map(|r| r.key.nq)
    };
    let xv = |k: &Factors| match x {
        Factor::Sa => k.sa.map(|s| (s as f64).log10()),
        Factor::Qpe => k.qpe,
        _ => None,
    };
    // algorithm -> (domain, nq) -> points
    type Series = BTreeMap<(usize, Option<u8>), Vec<(f64, f64)>>;
    let mut panels: BTreeMap<String, Series> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| r.key.bin == bin && r.key.pose_error == err && r.key.nq == nq)
    {
        let (Some(a), Some(xv)) = (r.key.algorithm, xv(&r.key)) else {
            continue;
        };
        for (d, f) in r.f1.iter().enumerate() {
            if let Some(f) = f {
                panels
                    .entry(a.to_string())
                    .or_default()
                    .entry((d, r.key.nq))
                    .or_default()
                    .push((xv, *f));
            }
        }
    }
    let x_label = match x {
        Factor::Sa => "log10 SA (SA 1 = 0, 5 = 0.70, 20 = 1.30, 80 = 1.90)",
        _ => "QPE (rad)",
    };
    let mut files = Vec::new();
    for (algo, series) in panels {
        let nqs: Vec<Option<u8>> = {
            let mut v: Vec<Option<u8>> = series.keys().map(|k| k.1).collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        // (legend label, points, colour, dashed)
        type Line = (String, Vec<(f64, f64)>, usize, bool);
        let labels: Vec<Line> = series
            .into_iter()
            .map(|((d, nq), mut pts)| {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let nq_label = nq.map(|q| format!(" nQ {q}")).unwrap_or_default();
                let dashed = nqs.first() != Some(&nq);
                (format!("{}{nq_label}", spec.domains[d].name()), pts, d, dashed)
            })
            .collect();
        let styled: Vec<StyledSeries> = labels
            .iter()
            .map(|(l, p, d, dashed)| StyledSeries {
                label: l,
                points: p,
                color: *d,
                dashed: *dashed,
            })
            .collect();
        let file = format!("{stem}_{algo}.png");
        let at = format!(
            "nQ {}, bin {}, pose error {}",
            nq.map(|q| q.to_string()).unwrap_or_default(),
            bin.map(num).unwrap_or_default(),
            err.map(num).unwrap_or_default()
        );
        crate::plot::line_chart_styled(
            &out.join(&file),
            &format!("{title}: {} ({at})", algo.to_uppercase()),
            x_label,
            "macro F1",
            &styled,
            crate::plot::YRange::Unit,
        )?;
        files.push(file);
    }
    Ok(files)
}

/// Writes the gap table `stem.csv`, its plots against `x` (titled `plot_title`) and
/// returns the Markdown section headed `title` (with the plots linked), the rows and
/// their summary.
#[allow(clippy::too_many_arguments)]
pub fn write_gap(
    out: &Path,
    stem: &str,
    title: &str,
    plot_title: &str,
    x: Factor,
    spec: &GapSpec,
    sums: &[CellSummary],
    n_classes: usize,
) -> Result<(String, Vec<GapRow>, GapSummary)> {
    let rows = gap_rows(sums, n_classes, spec)?;
    write_atomic(&out.join(format!("{stem}.csv")), gap_csv(spec, &rows).as_bytes())?;
    let mut md = gap_markdown(title, spec, &rows);
    for f in gap_plots(out, stem, plot_title, x, spec, &rows)? {
        let _ = writeln!(md, "\n![{f}]({f})");
    }
    let summary = gap_summary(spec, &rows);
    Ok((md, rows, summary))
}

#[cfg(test)]
mod tests {
    use super::*;
    use atr_core::Algorithm;

    fn cell(
        cell: usize,
        train: &str,
        test: &str,
        algo: Algorithm,
        sa: Option<usize>,
        f1: f64,
        diag: u64,
    ) -> CellSummary {
        CellSummary {
            cell,
            factors: Factors {
                algorithm: Some(algo),
                nq: Some(4),
                bin: Some(10.0),
                pose_error: Some(0.0),
                sa,
                train: Some(train.into()),
                test: Some(test.into()),
                ..Factors::default()
            },
            f1_runs: vec![f1, f1],
            f1_mean: f1,
            f1_std: 0.0,
            per_class: Vec::new(),
            // 2 classes, 10 samples per class, `diag` right.
            confusion: vec![diag, 10 - diag, 10 - diag, diag],
        }
    }

    fn spec() -> GapSpec {
        GapSpec {
            domains: vec![
                Domain::new("ig", "ig"),
                Domain::new("ig-speckle", "sal"),
                Domain::new("sal", "sal"),
            ],
            candidate: 1,
            reference: 2,
            tolerance: 0.02,
        }
    }

    #[test]
    fn rows_gaps_and_wildcards() {
        let q = Algorithm::Qmse;
        let sums = vec![
            cell(0, "sal", "sal", q, Some(5), 0.80, 8),
            cell(1, "ig-speckle", "sal", q, Some(5), 0.79, 8),
            cell(2, "sal", "sal", q, Some(1), 0.60, 6),
            cell(3, "ig-speckle", "sal", q, Some(1), 0.70, 7),
            // IG -> IG has no SA: it fills every SA row.
            cell(4, "ig", "ig", q, None, 1.0, 10),
            // Another algorithm with no candidate cell.
            cell(5, "sal", "sal", Algorithm::Mpm, Some(5), 0.5, 5),
        ];
        let s = spec();
        let rows = gap_rows(&sums, 2, &s).unwrap();
        assert_eq!(rows.len(), 3);
        // Sorted: mpm before qmse, then SA.
        assert_eq!(rows[0].key.algorithm, Some(Algorithm::Mpm));
        assert_eq!(rows[0].f1, vec![None, None, Some(0.5)]);
        assert_eq!(rows[0].gap, None);
        assert_eq!(rows[1].key.sa, Some(1));
        assert_eq!(rows[1].f1, vec![Some(1.0), Some(0.70), Some(0.60)]);
        assert_eq!(rows[1].cells, vec![Some(4), Some(3), Some(2)]);
        assert!((rows[1].gap.unwrap() - 0.10).abs() < 1e-12);
        // Row-normalised confusions [[.7,.3],[.3,.7]] vs [[.6,.4],[.4,.6]]: every entry differs by 0.1.
        assert!((rows[1].confusion_mae.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(rows[1].met(s.tolerance), Some(false));
        assert_eq!(rows[2].key.sa, Some(5));
        assert!((rows[2].gap.unwrap() - 0.01).abs() < 1e-12);
        assert_eq!(rows[2].confusion_mae, Some(0.0));
        assert_eq!(rows[2].met(s.tolerance), Some(true));

        let sum = gap_summary(&s, &rows);
        assert_eq!((sum.rows, sum.met), (2, 1));
        assert!((sum.max_gap - 0.10).abs() < 1e-12);
        assert!((sum.mean_confusion_mae - 0.05).abs() < 1e-12);

        let csv = gap_csv(&s, &rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "algorithm,nq,bin,pose_error,sa,f1_ig_to_ig,f1_ig-speckle_to_sal,f1_sal_to_sal,gap,confusion_mae,met"
        );
        assert_eq!(lines[1], "mpm,4,10,0,5,,,0.500000,,,");
        assert_eq!(
            lines[2],
            "qmse,4,10,0,1,1.000000,0.700000,0.600000,0.100000,0.100000,no"
        );
        assert_eq!(lines.len(), 4);
        let md = gap_markdown("Gap", &s, &rows);
        assert!(md.contains(
            "| qmse | 4 | 10 | 0 | 5 | 1.0000 ± 0.0000 | 0.7900 ± 0.0000 | 0.8000 ± 0.0000 | 0.0100 | 0.0000 | yes |"
        ));
        assert!(md.contains("Gap <= 0.02 in 1 of 2 rows; largest gap 0.1000"));
    }

    #[test]
    fn two_cells_filling_one_row_are_an_error() {
        let q = Algorithm::Qmse;
        let sums = vec![
            cell(0, "sal", "sal", q, Some(5), 0.8, 8),
            cell(1, "ig", "ig", q, None, 1.0, 10),
            cell(2, "ig", "ig", q, Some(5), 1.0, 10),
        ];
        assert!(gap_rows(&sums, 2, &spec()).is_err());
        let bad = GapSpec { candidate: 7, ..spec() };
        assert!(gap_rows(&sums[..1], 2, &bad).is_err());
    }

    #[test]
    fn plots_one_png_per_algorithm() {
        let dir = std::env::temp_dir().join(format!("salatr-gap-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let q = Algorithm::Qmse;
        let sums = vec![
            cell(0, "sal", "sal", q, Some(5), 0.80, 8),
            cell(1, "ig-speckle", "sal", q, Some(5), 0.79, 8),
            cell(2, "sal", "sal", q, Some(20), 0.90, 9),
            cell(3, "sal", "sal", Algorithm::Mpm, Some(20), 0.90, 9),
        ];
        let s = spec();
        let (md, rows, _) = write_gap(&dir, "gap", "Gap", "F1 against SA", Factor::Sa, &s, &sums, 2).unwrap();
        assert_eq!(rows.len(), 3);
        assert!(dir.join("gap.csv").is_file());
        assert!(dir.join("gap_qmse.png").is_file() && dir.join("gap_mpm.png").is_file());
        assert!(md.contains("![gap_qmse.png](gap_qmse.png)"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
