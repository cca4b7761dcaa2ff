//! The rejection section of an eval report: for each cell whose pack has
//! rejection thresholds, in-library accuracy and acceptance, confuser rejection,
//! and the ROC over a threshold scale `k` (`roc.csv`, `roc.png`).
//!
//! A decision declaring class `c` in bin `b` with score `s` is accepted at scale
//! `k` when `s <= scaled(t(b, c), k)` ([`atr_model::calibrate::scaled`]); `k = 1`
//! is the pack's own thresholds. The acceptance at `k = 1` is the job's own
//! `accepted` column; the sweep recomputes it from the recorded scores. Each
//! decision's *margin* `(s - t) / |t|` is the scale above 1 it needs to be
//! accepted (`k* = 1 + margin`), so the margins of in-library and confuser images
//! show where the two score distributions overlap.

use std::fmt::Write as _;
use std::path::Path;

use host_gen::io::atomic::write_atomic;
use serde::Serialize;

use crate::error::Result;
use crate::eval::{EvalRecord, EvalSpec};

/// Scales of the ROC sweep: 0 to 4 in steps of 0.01.
const SCALES: usize = 401;

/// A point of the ROC sweep: (threshold scale, in-library acceptance, confuser rejection).
pub type RocPoint = (f64, f64, f64);

/// One cell's rejection figures.
#[derive(Clone, Debug, Serialize)]
pub struct CellRejection {
    /// Cell index.
    pub cell: usize,
    /// The cell's label (its varying factors).
    pub label: String,
    /// In-library test decisions.
    pub in_library_images: usize,
    /// Share of in-library decisions naming the true class (accepted or not).
    pub in_library_accuracy: f64,
    /// Share of in-library decisions accepted.
    pub in_library_acceptance: f64,
    /// Share of accepted in-library decisions naming the true class.
    pub accepted_accuracy: f64,
    /// Confuser test decisions.
    pub confuser_images: usize,
    /// Share of confuser decisions rejected ("unknown").
    pub confuser_rejection: f64,
    /// Per run: (in-library acceptance, confuser rejection) at the pack's thresholds.
    pub per_run: Vec<(f64, f64)>,
    /// Per confuser: (name, share rejected).
    pub per_confuser: Vec<(String, f64)>,
    /// The smallest scale at which at least 95% of in-library decisions are accepted.
    pub scale_at_95: f64,
    /// Confuser rejection at that scale.
    pub rejection_at_95: f64,
    /// Margin quantiles (5, 25, 50, 75, 95 %) of in-library decisions.
    pub in_library_margin: [f64; 5],
    /// Margin quantiles of confuser decisions.
    pub confuser_margin: [f64; 5],
}

/// The margin `(s - t) / |t|` of a record under `thresholds` (`[bin][class]`).
fn margin(r: &EvalRecord, thresholds: &[i64], n: usize) -> f64 {
    let d = r.declared_class;
    let s = r.scores.0.get(d).copied().unwrap_or(i64::MAX) as f64;
    let t = thresholds.get(usize::from(r.bin) * n + d).copied().unwrap_or(i64::MIN) as f64;
    if t == 0.0 {
        if s <= 0.0 { f64::NEG_INFINITY } else { f64::INFINITY }
    } else {
        (s - t) / t.abs()
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

fn share(n: usize, of: usize) -> f64 {
    if of == 0 { f64::NAN } else { n as f64 / of as f64 }
}

/// The rejection figures of every cell with thresholds, and its ROC points
/// `(scale, acceptance, rejection)`.
pub fn rejection(
    spec: &EvalSpec,
    records: &[EvalRecord],
    label: &dyn Fn(usize) -> String,
) -> Vec<(CellRejection, Vec<RocPoint>)> {
    let n = spec.classes.len();
    let mut out = Vec::new();
    for (ci, cell) in spec.cells.iter().enumerate() {
        let Some(thr) = &cell.thresholds else { continue };
        let recs: Vec<&EvalRecord> = records.iter().filter(|r| r.cell == ci).collect();
        let (lib, conf): (Vec<&EvalRecord>, Vec<&EvalRecord>) =
            recs.iter().partition(|r| !spec.is_confuser(r.true_class));
        let correct = lib.iter().filter(|r| r.declared_class == r.true_class).count();
        let accepted = lib.iter().filter(|r| r.accepted == 1).count();
        let acc_correct = lib
            .iter()
            .filter(|r| r.accepted == 1 && r.declared_class == r.true_class)
            .count();
        let rejected = conf.iter().filter(|r| r.accepted == 0).count();
        let per_confuser = spec
            .confusers
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let mine: Vec<_> = conf.iter().filter(|r| r.true_class == n + j).collect();
                (
                    name.clone(),
                    share(mine.iter().filter(|r| r.accepted == 0).count(), mine.len()),
                )
            })
            .collect();
        let per_run = (0..spec.runs)
            .map(|run| {
                let l: Vec<_> = lib.iter().filter(|r| r.run == run).collect();
                let c: Vec<_> = conf.iter().filter(|r| r.run == run).collect();
                (
                    share(l.iter().filter(|r| r.accepted == 1).count(), l.len()),
                    share(c.iter().filter(|r| r.accepted == 0).count(), c.len()),
                )
            })
            .collect();
        let mut ml: Vec<f64> = lib.iter().map(|r| margin(r, thr, n)).collect();
        let mut mc: Vec<f64> = conf.iter().map(|r| margin(r, thr, n)).collect();
        ml.sort_by(f64::total_cmp);
        mc.sort_by(f64::total_cmp);
        let qs = |v: &[f64]| [0.05, 0.25, 0.5, 0.75, 0.95].map(|q| quantile(v, q));
        // Accepted at scale k iff margin <= k - 1.
        let accepted_at = |v: &[f64], k: f64| v.partition_point(|&m| m <= k - 1.0);
        let roc: Vec<RocPoint> = (0..SCALES)
            .map(|i| {
                let k = i as f64 * 0.01;
                (
                    k,
                    share(accepted_at(&ml, k), ml.len()),
                    share(mc.len() - accepted_at(&mc, k), mc.len()),
                )
            })
            .collect();
        let scale_at_95 = 1.0 + quantile(&ml, 0.95);
        let rejection_at_95 = share(mc.len() - accepted_at(&mc, scale_at_95), mc.len());
        out.push((
            CellRejection {
                cell: ci,
                label: label(ci),
                in_library_images: lib.len(),
                in_library_accuracy: share(correct, lib.len()),
                in_library_acceptance: share(accepted, lib.len()),
                accepted_accuracy: share(acc_correct, accepted),
                confuser_images: conf.len(),
                confuser_rejection: share(rejected, conf.len()),
                per_run,
                per_confuser,
                scale_at_95,
                rejection_at_95,
                in_library_margin: qs(&ml),
                confuser_margin: qs(&mc),
            },
            roc,
        ));
    }
    out
}

/// Writes `rejection.csv`, `roc.csv` and `roc.png` into `out` and returns the
/// report section (empty when no cell has thresholds) and the figures.
pub fn write_rejection(
    out: &Path,
    spec: &EvalSpec,
    records: &[EvalRecord],
    label: &dyn Fn(usize) -> String,
) -> Result<(String, Vec<CellRejection>)> {
    let cells = rejection(spec, records, label);
    if cells.is_empty() {
        return Ok((String::new(), Vec::new()));
    }
    let mut csv = String::from(
        "cell,label,in_library_images,in_library_accuracy,in_library_acceptance,accepted_accuracy,\
         confuser_images,confuser_rejection,scale_at_95,rejection_at_95\n",
    );
    let mut roc_csv = String::from("cell,scale,in_library_acceptance,confuser_rejection\n");
    let mut series = Vec::new();
    let mut md = String::from(
        "\n## Out-of-library rejection\n\nA decision is accepted when the declared class's score is within its \
         threshold (the pack's, calibrated on held-apart looks); confusers are meshes outside the library. \
         \"at 95%\": the threshold scale at which 95% of in-library images are accepted, and the confuser \
         rejection there. Margin: `(score - threshold) / |threshold|` of the declared class (<= 0: accepted).\n\n\
         | cell | in-library accuracy | in-library acceptance | accuracy of accepted | confuser rejection | \
         scale at 95% | rejection at 95% | margin p50 / p95 in-library | margin p5 / p50 confusers |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for (c, roc) in &cells {
        let _ = writeln!(
            csv,
            "{},{},{},{:.6},{:.6},{:.6},{},{:.6},{:.4},{:.6}",
            c.cell,
            c.label,
            c.in_library_images,
            c.in_library_accuracy,
            c.in_library_acceptance,
            c.accepted_accuracy,
            c.confuser_images,
            c.confuser_rejection,
            c.scale_at_95,
            c.rejection_at_95
        );
        let _ = writeln!(
            md,
            "| {} {} | {:.4} | {:.4} | {:.4} | {} | {:.3} | {} | {:.3} / {:.3} | {} / {} |",
            c.cell,
            c.label,
            c.in_library_accuracy,
            c.in_library_acceptance,
            c.accepted_accuracy,
            or_dash(c.confuser_rejection, 4),
            c.scale_at_95,
            or_dash(c.rejection_at_95, 4),
            c.in_library_margin[2],
            c.in_library_margin[4],
            or_dash(c.confuser_margin[0], 3),
            or_dash(c.confuser_margin[2], 3)
        );
        for &(k, a, r) in roc {
            let _ = writeln!(roc_csv, "{},{k:.2},{a:.6},{r:.6}", c.cell);
        }
        series.push((
            format!("cell {} {}", c.cell, c.label),
            roc.iter().map(|&(_, a, r)| (r, a)).collect::<Vec<_>>(),
        ));
    }
    if cells.iter().all(|(c, _)| c.confuser_images == 0) {
        md.push_str("\nNo confuser images (give `--confuser SPEC`): the confuser columns are empty.\n");
    }
    if cells.iter().any(|(c, _)| c.per_run.len() > 1) {
        md.push_str("\nPer run, at the pack's thresholds (in-library acceptance / confuser rejection):\n\n| cell | runs |\n|---|---|\n");
        for (c, _) in &cells {
            let runs: Vec<String> = c
                .per_run
                .iter()
                .map(|&(a, r)| format!("{a:.4} / {}", or_dash(r, 4)))
                .collect();
            let _ = writeln!(md, "| {} | {} |", c.cell, runs.join("; "));
        }
    }
    if cells.iter().any(|(c, _)| !c.per_confuser.is_empty()) {
        md.push_str(
            "\nRejection per confuser at the pack's thresholds:\n\n| cell | confuser | rejected |\n|---|---|---|\n",
        );
        for (c, _) in &cells {
            for (name, r) in &c.per_confuser {
                let _ = writeln!(md, "| {} | {name} | {r:.4} |", c.cell);
            }
        }
    }
    write_atomic(&out.join("rejection.csv"), csv.as_bytes())?;
    write_atomic(&out.join("roc.csv"), roc_csv.as_bytes())?;
    if cells.iter().any(|(c, _)| c.confuser_images > 0) {
        crate::plot::line_chart(
            &out.join("roc.png"),
            "in-library acceptance against confuser rejection (threshold scale 0..4)",
            "confuser rejection",
            "in-library acceptance",
            &series,
            crate::plot::YRange::Fixed(0.0, 1.0),
        )?;
        md.push_str("\n![ROC](roc.png)\n\nROC points: `roc.csv`; per cell: `rejection.csv`.\n");
    }
    Ok((md, cells.into_iter().map(|(c, _)| c).collect()))
}

/// `x` to `prec` decimals, or a dash for a figure that does not exist (NaN: no
/// confuser images), where `{:.4}` would print "NaN" into a report table.
fn or_dash(x: f64, prec: usize) -> String {
    if x.is_nan() {
        "–".to_string()
    } else {
        format!("{x:.prec$}")
    }
}
