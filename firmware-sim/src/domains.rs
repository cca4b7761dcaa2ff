//! CAD-domain against image-domain comparisons (the study's Sections 4.3 and 4.4):
//! F1 absolute error, confusion-matrix mean absolute error and the Spearman
//! correlation of each class template's scores over the test samples.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::eval::{Decision, EvalSpec};
use crate::report::CellSummary;
use crate::stats::{Confusion, confusion_mae, mean_std, spearman};

/// Scores per test sample (true class, azimuth in millidegrees, run).
type SampleScores = BTreeMap<(usize, i64, usize), Vec<i64>>;

/// One matched pair of cells: the same nQ, bin, algorithm and pose error, one in the
/// image domain (SAL templates, SAL tests) and one in the CAD domain.
#[derive(Clone, Debug, Serialize)]
pub struct DomainPair {
    /// The shared factors.
    pub key: BTreeMap<String, String>,
    /// Image-domain cell.
    pub image_cell: usize,
    /// CAD-domain cell.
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

fn key(f: &BTreeMap<String, String>) -> BTreeMap<String, String> {
    ["algorithm", "nq", "bin", "pose_error", "shift"]
        .iter()
        .filter_map(|k| f.get(*k).map(|v| (k.to_string(), v.clone())))
        .collect()
}

/// Pairs image-domain cells (train "sal", test "sal") with CAD-domain cells (train
/// "ig", test `cad_test`).
pub fn pairs(
    spec: &EvalSpec,
    sums: &[CellSummary],
    ds: &[Decision],
    cad_test: &str,
) -> Result<Vec<DomainPair>, String> {
    let n = spec.classes.len();
    let is = |s: &CellSummary, train: &str, test: &str| {
        s.factors.get("train").map(String::as_str) == Some(train)
            && s.factors.get("test").map(String::as_str) == Some(test)
    };
    // Scores per cell keyed by (true class, azimuth, run), in a fixed order.
    let mut scores: BTreeMap<usize, SampleScores> = BTreeMap::new();
    for d in ds {
        scores.entry(d.cell).or_default().insert(
            (d.true_class, (d.az_deg * 1000.0).round() as i64, d.run),
            d.scores.clone(),
        );
    }
    let mut out = Vec::new();
    for img in sums.iter().filter(|s| is(s, "sal", "sal")) {
        let k = key(&img.factors);
        let Some(cad) = sums.iter().find(|s| is(s, "ig", cad_test) && key(&s.factors) == k) else {
            continue;
        };
        let (ci, cc) = (
            Confusion {
                n,
                counts: img.confusion.clone(),
            },
            Confusion {
                n,
                counts: cad.confusion.clone(),
            },
        );
        let (si, sc) = (scores.get(&img.cell), scores.get(&cad.cell));
        let mut rho = Vec::new();
        if let (Some(si), Some(sc)) = (si, sc) {
            for class in 0..n {
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for (sample, v) in si {
                    if let Some(w) = sc.get(sample) {
                        a.push(v[class] as f64);
                        b.push(w[class] as f64);
                    }
                }
                rho.push(spearman(&a, &b).unwrap_or(0.0));
            }
        }
        out.push(DomainPair {
            key: k,
            image_cell: img.cell,
            cad_cell: cad.cell,
            f1_image: img.f1_mean,
            f1_cad: cad.f1_mean,
            f1_abs_error: (img.f1_mean - cad.f1_mean).abs(),
            confusion_mae: confusion_mae(&ci, &cc)?,
            spearman: rho,
        });
    }
    Ok(out)
}

/// Markdown and CSV of the pairs; returns (markdown, csv, mean F1 abs error, mean Spearman).
pub fn tables(classes: &[String], pairs: &[DomainPair]) -> (String, String, f64, f64) {
    let mut md = String::from(
        "\n## CAD domain against image domain\n\n| algorithm | nQ | bin | pose error | F1 image | F1 CAD | abs error | confusion MAE |",
    );
    for c in classes {
        md.push_str(&format!(" rho {c} |"));
    }
    md.push('\n');
    md.push_str(&format!("|{}\n", "---|".repeat(8 + classes.len())));
    let mut csv = format!(
        "algorithm,nq,bin,pose_error,f1_image,f1_cad,f1_abs_error,confusion_mae,{}\n",
        classes
            .iter()
            .map(|c| format!("spearman_{c}"))
            .collect::<Vec<_>>()
            .join(",")
    );
    let g = |p: &DomainPair, k: &str| p.key.get(k).cloned().unwrap_or_default();
    for p in pairs {
        let rho: Vec<String> = p.spearman.iter().map(|r| format!("{r:.4}")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} |\n",
            g(p, "algorithm"),
            g(p, "nq"),
            g(p, "bin"),
            g(p, "pose_error"),
            p.f1_image,
            p.f1_cad,
            p.f1_abs_error,
            p.confusion_mae,
            rho.join(" | ")
        ));
        csv.push_str(&format!(
            "{},{},{},{},{:.6},{:.6},{:.6},{:.6},{}\n",
            g(p, "algorithm"),
            g(p, "nq"),
            g(p, "bin"),
            g(p, "pose_error"),
            p.f1_image,
            p.f1_cad,
            p.f1_abs_error,
            p.confusion_mae,
            rho.join(",")
        ));
    }
    let (mae, _) = mean_std(&pairs.iter().map(|p| p.f1_abs_error).collect::<Vec<_>>());
    let all_rho: Vec<f64> = pairs.iter().flat_map(|p| p.spearman.clone()).collect();
    let (rho, _) = mean_std(&all_rho);
    md.push_str(&format!(
        "\nMean F1 absolute error {mae:.4}; mean template-score Spearman {rho:.4} over {} cell pairs.\n",
        pairs.len()
    ));
    (md, csv, mae, rho)
}
