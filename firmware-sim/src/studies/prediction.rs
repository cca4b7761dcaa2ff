//! CAD-based performance prediction (the study's Section 4.3, issue 10): does the
//! CAD domain predict the image domain? Three template sources, each trained and
//! tested on its own images: IG -> IG, ig-speckle -> ig-speckle (IG with the
//! sensor's speckle, K = 10 draws per training look, the source's default speckle
//! model) and SAL -> SAL with 10 draws, at SA 1, 5,
//! 20 and 80 ([`super::sources`]). The report adds the gap table
//! ([`super::gap`]: |F1(ig-speckle -> ig-speckle) - F1(SAL -> SAL)| and the
//! confusion matrices' mean absolute difference per SA), its plot against SA, and
//! cell by cell the Spearman correlation of each class template's scores. The
//! CAD-templates study ([`super::cad_templates`]) is the same comparison with every
//! source tested on SAL.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use host_gen::io::atomic::write_atomic;
use host_gen::source::{SpeckleModel, TargetModel};
use serde::Serialize;

use super::gap::{self, Domain, GapRow, GapSpec, write_gap};
use super::sources::{CadTest, Size, plan};
use super::study::{Planned, Study};
use crate::error::Result;
use crate::eval::EvalRecord;
use crate::factors::{Factor, Factors};
use crate::job::{Finished, Kind};
use crate::plan::StudyOptions;
use crate::report::{CellSummary, append_report, print_eval, write_eval_report};
use crate::stats::{mean_std, spearman};

/// The prediction study.
pub struct Prediction;

impl Study for Prediction {
    fn kind(&self) -> Kind {
        Kind::Prediction
    }

    fn title(&self) -> &'static str {
        "CAD-based performance prediction (study Section 4.3)"
    }

    fn notes(&self) -> &'static str {
        "Each template source trained and tested on its own images: IG -> IG, ig-speckle -> ig-speckle (K = 10 draws per look) and SAL -> SAL (10 draws per look), at each SA; the gap table says how well the CAD domain predicts the image domain."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        Ok(Planned::Eval(plan(t, o, &Size::of(o, &MODELS), CadTest::Own)?))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        domains_report(out, fin, self.title(), self.notes(), CadTest::Own, json)
    }
}

/// The `ig-speckle` model the prediction study uses: the source's default.
pub const MODELS: [(SpeckleModel, usize); 1] = [(SpeckleModel::FirstOrder, usize::MAX)];

/// The `ig-speckle` training labels a run may have, the default model's first.
const SPECKLE_TRAINS: [&str; 3] = ["ig-speckle", "ig-speckle-fo", "ig-speckle-corr"];

/// The gap-table domains of a finished three-source run: every source tested on SAL
/// (`cad = Sal`) or on its own domain (`cad = Own`), the candidate `candidate` (an
/// ig-speckle label) and the reference `sal -> sal`. Only the sources the run has
/// are listed.
pub fn gap_spec(sums: &[CellSummary], cad: CadTest, candidate: &str) -> GapSpec {
    let trains = ["ig", SPECKLE_TRAINS[0], SPECKLE_TRAINS[1], SPECKLE_TRAINS[2], "sal"];
    let domains: Vec<Domain> = trains
        .iter()
        .filter(|&&t| sums.iter().any(|s| s.factors.train.as_deref() == Some(t)))
        .map(|&t| match cad {
            CadTest::Sal => Domain::new(t, "sal"),
            CadTest::Own => Domain::new(t, t),
        })
        .collect();
    let at = |t: &str| domains.iter().position(|d| d.train == t).unwrap_or(0);
    GapSpec {
        candidate: at(candidate),
        reference: at("sal"),
        tolerance: GAP_TOLERANCE,
        domains,
    }
}

/// The figure: the gap a template source must stay within.
pub const GAP_TOLERANCE: f64 = 0.02;

/// The eval report, then the gap table (`gap.csv`, `gap_ALGORITHM.png`), the
/// candidate against the reference cell by cell with template-score Spearman
/// (`domains.csv`), and the headline figures.
pub fn domains_report(out: &Path, fin: &Finished, title: &str, notes: &str, cad: CadTest, json: bool) -> Result<()> {
    let r = write_eval_report(out, fin, title, notes)?;
    let gs = gap_spec(&r.sums, cad, SPECKLE_TRAINS[0]);
    let n = r.spec.classes.len();
    let heading = match cad {
        CadTest::Sal => "Gap table: templates from each source tested on SAL",
        CadTest::Own => "Gap table: CAD-domain prediction (each source tested on its own images)",
    };
    let plot = match cad {
        CadTest::Sal => "F1 on SAL tests vs SA",
        CadTest::Own => "F1 on own images vs SA",
    };
    let (md, rows, summary) = write_gap(out, "gap", heading, plot, Factor::Sa, &gs, &r.sums, n)?;
    append_report(out, &md)?;
    // The other speckle model, where the run compares it: its own gap table.
    let mut others = serde_json::Map::new();
    for other in SPECKLE_TRAINS[1..]
        .iter()
        .filter(|&&t| r.sums.iter().any(|s| s.factors.train.as_deref() == Some(t)))
    {
        let go = gap_spec(&r.sums, cad, other);
        let title = format!("{heading}, candidate {}", go.domains[go.candidate].name());
        let (md, orows, osum) = write_gap(out, &format!("gap_{other}"), &title, plot, Factor::Sa, &go, &r.sums, n)?;
        append_report(out, &md)?;
        eprintln!(
            "{other}: gap <= {GAP_TOLERANCE} in {} of {} rows (largest {:.4})",
            osum.met, osum.rows, osum.max_gap
        );
        others.insert(
            other.to_string(),
            serde_json::json!({ "gap": orows, "gap_summary": osum }),
        );
    }
    let pairs = pairs(&r.records, &rows, &gs, n);
    let (md, csv, mae, rho) = tables(&r.spec.classes, &gs, &pairs);
    write_atomic(&out.join("domains.csv"), csv.as_bytes())?;
    append_report(out, &md)?;
    for row in &rows {
        if let (Some(g), Some(m)) = (row.gap, row.confusion_mae) {
            eprintln!(
                "gap {}: |F1({}) - F1({})| = {g:.4}, confusion MAE {m:.4}",
                row.key.label(&[
                    Factor::Algorithm,
                    Factor::Nq,
                    Factor::Bin,
                    Factor::PoseError,
                    Factor::Sa
                ]),
                gs.domains[gs.candidate].name(),
                gs.domains[gs.reference].name()
            );
        }
    }
    eprintln!(
        "gap <= {GAP_TOLERANCE} in {} of {} rows (largest {:.4}); mean F1 abs error {mae:.4}, mean template-score Spearman {rho:.4}",
        summary.met, summary.rows, summary.max_gap
    );
    let extra = serde_json::json!({ "gap_spec": gs, "gap": rows, "gap_summary": summary, "other_models": others,
        "f1_mean_abs_error": mae, "template_score_spearman": rho, "pairs": pairs });
    print_eval(out, fin.meta.kind, &r, Some(("domains", extra)), json)?;
    Ok(())
}

/// Scores per test sample (true class, azimuth in millidegrees, run).
type SampleScores = BTreeMap<(usize, i64, usize), Vec<i64>>;

/// One matched pair of cells: a gap-table row's reference (image-domain) cell and
/// its candidate (CAD-domain) cell.
#[derive(Clone, Debug, Serialize)]
pub struct DomainPair {
    /// The row's factors (algorithm, nq, bin, pose_error, sa, qpe).
    pub key: Factors,
    /// Image-domain (reference) cell.
    pub image_cell: usize,
    /// CAD-domain (candidate) cell.
    pub cad_cell: usize,
    /// Mean F1 in the image domain.
    pub f1_image: f64,
    /// Mean F1 in the CAD domain.
    pub f1_cad: f64,
    /// |F1 image - F1 CAD|.
    pub f1_abs_error: f64,
    /// Mean absolute difference of the row-normalised confusion matrices.
    pub confusion_mae: f64,
    /// Per class template: Spearman of its scores over the matched test samples.
    pub spearman: Vec<f64>,
}

/// The pairs of the gap rows that have both a candidate and a reference cell, with
/// the Spearman correlation of each class template's scores over the test samples
/// (true class, azimuth, run) both cells scored.
pub fn pairs(ds: &[EvalRecord], rows: &[GapRow], gs: &GapSpec, n: usize) -> Vec<DomainPair> {
    // Scores per cell keyed by (true class, azimuth, run), in a fixed order.
    let mut scores: BTreeMap<usize, SampleScores> = BTreeMap::new();
    for d in ds {
        scores.entry(d.cell).or_default().insert(
            (d.true_class, (d.az_deg.0 * 1000.0).round() as i64, d.run),
            d.scores.0.clone(),
        );
    }
    let mut out = Vec::new();
    for row in rows {
        let (Some(img), Some(cad)) = (row.cells[gs.reference], row.cells[gs.candidate]) else {
            continue;
        };
        let (Some(fi), Some(fc), Some(mae)) = (row.f1[gs.reference], row.f1[gs.candidate], row.confusion_mae) else {
            continue;
        };
        let mut rho = Vec::new();
        if let (Some(si), Some(sc)) = (scores.get(&img), scores.get(&cad)) {
            for class in 0..n {
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for (sample, v) in si {
                    if let (Some(x), Some(y)) = (v.get(class), sc.get(sample).and_then(|w| w.get(class))) {
                        a.push(*x as f64);
                        b.push(*y as f64);
                    }
                }
                rho.push(spearman(&a, &b).unwrap_or(0.0));
            }
        }
        out.push(DomainPair {
            key: row.key.clone(),
            image_cell: img,
            cad_cell: cad,
            f1_image: fi,
            f1_cad: fc,
            f1_abs_error: (fi - fc).abs(),
            confusion_mae: mae,
            spearman: rho,
        });
    }
    out
}

/// Markdown and CSV of the pairs; returns (markdown, csv, mean F1 abs error, mean Spearman).
pub fn tables(classes: &[String], gs: &GapSpec, pairs: &[DomainPair]) -> (String, String, f64, f64) {
    let keys: Vec<Factor> = gap::KEYS
        .into_iter()
        .filter(|&k| pairs.iter().any(|p| p.key.value(k).is_some()))
        .collect();
    let (cad, img) = (gs.domains[gs.candidate].name(), gs.domains[gs.reference].name());
    let mut md = format!(
        "\n## CAD domain ({cad}) against image domain ({img})\n\nPer class template, rho is the Spearman correlation of its scores over the test samples both cells scored.\n\n|"
    );
    for k in &keys {
        let _ = write!(md, " {k} |");
    }
    md.push_str(" F1 image | F1 CAD | abs error | confusion MAE |");
    for c in classes {
        let _ = write!(md, " rho {c} |");
    }
    let _ = writeln!(md, "\n|{}", "---|".repeat(keys.len() + 4 + classes.len()));
    let mut csv = keys.iter().map(|k| k.name().to_string()).collect::<Vec<_>>();
    csv.extend(["f1_image", "f1_cad", "f1_abs_error", "confusion_mae"].map(String::from));
    csv.extend(classes.iter().map(|c| format!("spearman_{c}")));
    let mut csv = csv.join(",");
    csv.push('\n');
    for p in pairs {
        let vals: Vec<String> = keys.iter().map(|&k| p.key.text(k)).collect();
        let rho: Vec<String> = p.spearman.iter().map(|r| format!("{r:.4}")).collect();
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {} |",
            vals.join(" | "),
            p.f1_image,
            p.f1_cad,
            p.f1_abs_error,
            p.confusion_mae,
            rho.join(" | ")
        );
        let _ = writeln!(
            csv,
            "{},{:.6},{:.6},{:.6},{:.6},{}",
            vals.join(","),
            p.f1_image,
            p.f1_cad,
            p.f1_abs_error,
            p.confusion_mae,
            rho.join(",")
        );
    }
    let (mae, _) = mean_std(&pairs.iter().map(|p| p.f1_abs_error).collect::<Vec<_>>());
    let all_rho: Vec<f64> = pairs.iter().flat_map(|p| p.spearman.clone()).collect();
    let (rho, _) = mean_std(&all_rho);
    let _ = writeln!(
        md,
        "\nMean F1 absolute error {mae:.4}; mean template-score Spearman {rho:.4} over {} cell pairs.",
        pairs.len()
    );
    (md, csv, mae, rho)
}
