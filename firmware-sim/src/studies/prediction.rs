//! CAD-based performance prediction (the study's Section 4.3): train and test on
//! IG (the CAD domain) against train and test on SAL (the image domain). Besides the
//! eval report, the report pairs each image-domain cell with its CAD-domain cell
//! (same nQ, bin, algorithm and pose error) and gives the F1 absolute error, the
//! confusion-matrix mean absolute error and the Spearman correlation of each class
//! template's scores over the test samples. The CAD-templates study
//! ([`super::cad_templates`]) is the same comparison with IG -> SAL as the CAD domain.

use std::collections::BTreeMap;

use std::path::Path;

use host_gen::io::atomic::write_atomic;
use host_gen::sim::Mode;
use host_gen::source::TargetModel;
use serde::Serialize;

use super::study::{Planned, Study};
use crate::error::Result;
use crate::eval::{EvalRecord, EvalSpec};
use crate::factors::{Factor, Factors};
use crate::job::{Finished, Kind};
use crate::plan::{ALGOS, Plan, StudyOptions, build_packs, cross_cells, ig_source, sal_source, test_set};
use crate::report::{CellSummary, append_report, print_eval, write_eval_report};
use crate::stats::{Confusion, confusion_mae, mean_std, spearman};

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
        "Train and test on IG (CAD domain) against train and test on SAL (image domain)."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        Ok(Planned::Eval(domains_plan(t, o, CadTest::Ig)?))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        domains_report(out, fin, self.title(), self.notes(), CadTest::Ig, json)
    }
}

/// What the CAD domain (IG templates) is tested on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CadTest {
    /// IG test images (prediction: IG -> IG).
    Ig,
    /// SAL test images (CAD templates: IG -> SAL).
    Sal,
}

impl CadTest {
    fn label(self) -> &'static str {
        match self {
            CadTest::Ig => "ig",
            CadTest::Sal => "sal",
        }
    }
}

/// Train on IG or SAL, test on IG or SAL: the image domain SAL -> SAL against the
/// CAD domain IG -> `cad_test`.
pub fn domains_plan(t: &[TargetModel], o: &StudyOptions, cad_test: CadTest) -> Result<Plan> {
    let (nqs, bins, errs, sa): (&[u8], &[f64], &[f64], usize) = if o.full {
        (&[2, 4, 8], &[10.0, 20.0, 40.0], &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0], 80)
    } else {
        (&[2, 4, 8], &[10.0, 40.0], &[0.0, 4.0], 20)
    };
    let sal = sal_source(Mode::Sal, sa, 0.0);
    let mut packs = build_packs(t, &ig_source(), "ig", nqs, bins, 1, o.seed, o.progress)?;
    let n_ig = packs.len();
    packs.extend(build_packs(t, &sal, "sal", nqs, bins, 1, o.seed, o.progress)?);
    let sal_factors = Factors {
        sa: Some(sa),
        ..Factors::default()
    };
    let tests = vec![
        test_set("ig", ig_source(), Factors::default()),
        test_set("sal", sal, sal_factors),
    ];
    let mut cells = Vec::new();
    cells.extend(cross_cells(&packs, n_ig..packs.len(), &tests, 1, &ALGOS, errs, 0));
    let cad = match cad_test {
        CadTest::Ig => 0,
        CadTest::Sal => 1,
    };
    cells.extend(cross_cells(&packs, 0..n_ig, &tests, cad, &ALGOS, errs, 0));
    let size = if o.full {
        "full (nQ 2,4,8 x bin 10,20,40 x pose error 0:2:10, SA 80)"
    } else {
        "default (nQ 2,4,8 x bin 10,40 x pose error 0,4, SA 20)"
    };
    Ok(Plan {
        packs,
        tests,
        cells,
        runs: o.runs(2),
        seed: o.seed,
        size: size.into(),
        save_packs: false,
    })
}

/// The eval report, then the CAD-domain against image-domain section and
/// `domains.csv`.
pub fn domains_report(
    out: &Path,
    fin: &Finished,
    title: &str,
    notes: &str,
    cad_test: CadTest,
    json: bool,
) -> Result<()> {
    let r = write_eval_report(out, fin, title, notes)?;
    let pairs = pairs(&r.spec, &r.sums, &r.records, cad_test)?;
    let (md, csv, mae, rho) = tables(&r.spec.classes, &pairs);
    write_atomic(&out.join("domains.csv"), csv.as_bytes())?;
    append_report(out, &md)?;
    eprintln!("CAD vs image domain: mean F1 absolute error {mae:.4}, mean template-score Spearman {rho:.4}");
    let extra = serde_json::json!({ "f1_mean_abs_error": mae, "template_score_spearman": rho, "pairs": pairs });
    print_eval(out, fin.meta.kind, &r, Some(("domains", extra)), json);
    Ok(())
}

/// Scores per test sample (true class, azimuth in millidegrees, run).
type SampleScores = BTreeMap<(usize, i64, usize), Vec<i64>>;

/// One matched pair of cells: the same nQ, bin, algorithm and pose error, one in the
/// image domain (SAL templates, SAL tests) and one in the CAD domain.
#[derive(Clone, Debug, Serialize)]
pub struct DomainPair {
    /// The shared factors (algorithm, nq, bin, pose_error, shift).
    pub key: Factors,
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

fn key(f: &Factors) -> Factors {
    Factors {
        algorithm: f.algorithm,
        nq: f.nq,
        bin: f.bin,
        pose_error: f.pose_error,
        shift: f.shift,
        ..Factors::default()
    }
}

/// Pairs image-domain cells (train "sal", test "sal") with CAD-domain cells (train
/// "ig", test `cad_test`).
pub fn pairs(spec: &EvalSpec, sums: &[CellSummary], ds: &[EvalRecord], cad_test: CadTest) -> Result<Vec<DomainPair>> {
    let n = spec.classes.len();
    let is = |s: &CellSummary, train: &str, test: &str| {
        s.factors.train.as_deref() == Some(train) && s.factors.test.as_deref() == Some(test)
    };
    let cad_test = cad_test.label();
    // Scores per cell keyed by (true class, azimuth, run), in a fixed order.
    let mut scores: BTreeMap<usize, SampleScores> = BTreeMap::new();
    for d in ds {
        scores.entry(d.cell).or_default().insert(
            (d.true_class, (d.az_deg.0 * 1000.0).round() as i64, d.run),
            d.scores.0.clone(),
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
    let g = |p: &DomainPair, k: Factor| p.key.text(k);
    for p in pairs {
        let rho: Vec<String> = p.spearman.iter().map(|r| format!("{r:.4}")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} |\n",
            g(p, Factor::Algorithm),
            g(p, Factor::Nq),
            g(p, Factor::Bin),
            g(p, Factor::PoseError),
            p.f1_image,
            p.f1_cad,
            p.f1_abs_error,
            p.confusion_mae,
            rho.join(" | ")
        ));
        csv.push_str(&format!(
            "{},{},{},{},{:.6},{:.6},{:.6},{:.6},{}\n",
            g(p, Factor::Algorithm),
            g(p, Factor::Nq),
            g(p, Factor::Bin),
            g(p, Factor::PoseError),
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
