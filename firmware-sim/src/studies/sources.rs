//! The template-source comparison the CAD-templates, prediction and demo studies
//! share (issue 10): templates from plain IG, from `ig-speckle` (IG with the
//! sensor's speckle, K = [`K_DRAWS`] draws per training look, DESIGN section 5a) and
//! from SAL with the same number of draws, at several SA levels.
//!
//! Labels the cells carry (what [`super::gap`] matches on): training sources
//! `ig`, `ig-speckle` (the source's default speckle model; the other model, when it
//! is compared, `ig-speckle-fo` or `ig-speckle-corr`, [`ig_speckle_label`]), `sal`;
//! test sets `sal`, `ig-speckle`, `ig`. SA and QPE are factors of the test sets
//! (packs and tests at one SA share it), so a row of the gap table is one SA (and
//! QPE).

use std::ops::Range;

use host_gen::sim::Mode;
use host_gen::source::{ImageSource, SpeckleModel, TargetModel, azimuths};

use crate::error::Result;
use crate::eval::{PackEntry, TestSet};
use crate::factors::{Factors, num};
use crate::plan::{
    ALGOS, Plan, StudyOptions, build_packs_step, cross_cells, ig_source, ig_speckle_source_model as ig_speckle,
    sal_source, test_set,
};

/// Speckle draws per training look of the `ig-speckle` and `sal` templates.
pub const K_DRAWS: usize = 10;

/// The SA levels every template-source study sweeps.
pub const SAS: [usize; 4] = [1, 5, 20, 80];

/// The `train` (and test) label of `ig-speckle` images of `model`: `ig-speckle` for
/// the source's default model, `ig-speckle-fo` / `ig-speckle-corr` for another.
pub fn ig_speckle_label(model: SpeckleModel) -> &'static str {
    if model == SpeckleModel::default() {
        return "ig-speckle";
    }
    match model {
        SpeckleModel::FirstOrder => "ig-speckle-fo",
        SpeckleModel::Correlated => "ig-speckle-corr",
    }
}

/// The size of a template-source study.
#[derive(Clone, Debug, PartialEq)]
pub struct Size {
    /// SA levels.
    pub sas: Vec<usize>,
    /// QPE levels of the test images (and of the QPE-aware templates).
    pub qpes: Vec<f64>,
    /// Quantization levels.
    pub nqs: Vec<u8>,
    /// Pose-bin sizes, degrees.
    pub bins: Vec<f64>,
    /// Pose-error bounds, degrees.
    pub errs: Vec<f64>,
    /// Training azimuth step, degrees.
    pub train_az_step: f64,
    /// Test azimuth step, degrees.
    pub test_az_step: f64,
    /// Seeded runs.
    pub runs: usize,
    /// The `ig-speckle` models compared, each up to an SA (the correlated model
    /// costs one FFT per look and copy, more than SAL itself at high SA).
    pub models: Vec<(SpeckleModel, usize)>,
}

impl Size {
    /// The default size (minutes on 2 cores: training azimuths 0:4:356, test
    /// azimuths 0:4:356, 2 runs, nQ 2/4/8, bin 10, pose error 0) or, with `--full`,
    /// the full factorial: training and test azimuths 0:2:358, nQ 2/4/8, bins
    /// 10/20/40, pose errors 0:2:10 and QPE 0, pi/2, pi, 2 pi, 10 runs, every model
    /// at every SA. `models` are the speckle models and the largest SA each runs at
    /// by default.
    pub fn of(o: &StudyOptions, models: &[(SpeckleModel, usize)]) -> Size {
        let pi = std::f64::consts::PI;
        if o.full {
            Size {
                sas: SAS.to_vec(),
                qpes: vec![0.0, pi / 2.0, pi, 2.0 * pi],
                nqs: vec![2, 4, 8],
                bins: vec![10.0, 20.0, 40.0],
                errs: vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0],
                train_az_step: 2.0,
                test_az_step: 2.0,
                runs: o.runs(10),
                models: models.iter().map(|&(m, _)| (m, usize::MAX)).collect(),
            }
        } else {
            Size {
                sas: SAS.to_vec(),
                qpes: vec![0.0],
                nqs: vec![2, 4, 8],
                bins: vec![10.0],
                errs: vec![0.0],
                // The SAL packs with 10 draws dominate the cost (SA 80: 720k speckle
                // looks at 0:2:358); 0:4:356 halves it.
                train_az_step: 4.0,
                test_az_step: 4.0,
                runs: o.runs(2),
                models: models.to_vec(),
            }
        }
    }

    /// A default-shaped size for experiments (the `fidelity_quick` and `test_domain`
    /// examples): QPE 0, bin 10, pose error 0, no extra speckle models, over `sas` x
    /// `nqs` with the given azimuth steps and runs.
    pub fn quick(sas: Vec<usize>, nqs: Vec<u8>, train_az_step: f64, test_az_step: f64, runs: usize) -> Size {
        Size {
            sas,
            qpes: vec![0.0],
            nqs,
            bins: vec![10.0],
            errs: vec![0.0],
            train_az_step,
            test_az_step,
            runs,
            models: vec![],
        }
    }

    /// One line for the report.
    pub fn describe(&self, full: bool) -> String {
        let list = |v: Vec<String>| v.join(",");
        format!(
            "{} (SA {} x QPE {} x nQ {} x bin {} x pose error {}; templates from azimuths {} at el 17, K = {K_DRAWS} draws per look for ig-speckle and sal; speckle models {}; SAL/ig-speckle test images at el 15, azimuths {}, {} runs)",
            if full { "full" } else { "default" },
            list(self.sas.iter().map(|s| s.to_string()).collect()),
            list(self.qpes.iter().map(|&q| num(q)).collect()),
            list(self.nqs.iter().map(|s| s.to_string()).collect()),
            list(self.bins.iter().map(|&b| num(b)).collect()),
            list(self.errs.iter().map(|&e| num(e)).collect()),
            az_range(self.train_az_step),
            list(
                self.models
                    .iter()
                    .map(|&(m, max)| if max == usize::MAX {
                        ig_speckle_label(m).to_string()
                    } else {
                        format!("{} up to SA {max}", ig_speckle_label(m))
                    })
                    .collect()
            ),
            az_range(self.test_az_step),
            self.runs,
        )
    }
}

/// `0:STEP:LAST`, the azimuths of [`azimuths`]`(step)`.
fn az_range(step: f64) -> String {
    let last = azimuths(step).last().copied().unwrap_or(0.0);
    format!("0:{}:{}", num(step), num(last))
}

/// Trains the packs of `source` (every nQ x bin of `size`, `ndups` copies per look)
/// as `label` (unique: the pack labels) with `train` as their training-source factor.
pub fn packs(
    t: &[TargetModel],
    source: &ImageSource,
    label: &str,
    train: &str,
    ndups: usize,
    size: &Size,
    o: &StudyOptions,
) -> Result<Vec<PackEntry>> {
    let t0 = std::time::Instant::now();
    let mut v = build_packs_step(
        t,
        source,
        label,
        &size.nqs,
        &size.bins,
        ndups,
        o.seed,
        size.train_az_step,
        o.progress,
        o.pack_cache.as_deref(),
    )?;
    for p in &mut v {
        p.factors.train = Some(train.to_string());
    }
    eprintln!(
        "  packs {label}: {} ({} draws per look) in {:.1} s",
        v.len(),
        ndups,
        t0.elapsed().as_secs_f64()
    );
    Ok(v)
}

/// A test set labelled `label` (unique) whose `test` factor is `test`, at SA `sa` and
/// QPE `qpe` (the QPE factor only where the study varies it).
pub fn tests(
    label: &str,
    test: &str,
    source: ImageSource,
    sa: Option<usize>,
    qpe: Option<f64>,
    size: &Size,
) -> TestSet {
    let mut set = test_set(
        label,
        source,
        Factors {
            sa,
            qpe,
            ..Factors::default()
        },
    );
    set.factors.test = Some(test.to_string());
    set.az_step_deg = size.test_az_step;
    set
}

/// What the CAD-domain templates are tested on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CadTest {
    /// Each source tested on its own domain (prediction: IG -> IG,
    /// ig-speckle -> ig-speckle, SAL -> SAL).
    Own,
    /// Every source tested on SAL (CAD templates).
    Sal,
}

/// The three-source plan: for each SA (and QPE) of `size`, IG, ig-speckle (each of
/// `size.models`) and SAL templates with K draws, against SAL tests (`cad = Sal`) or
/// each against its own domain (`cad = Own`; IG -> IG once, it has no SA).
pub fn plan(t: &[TargetModel], o: &StudyOptions, size: &Size, cad: CadTest) -> Result<Plan> {
    let mut plan = Plan::empty(size.runs, o.seed);
    let with_qpe = size.qpes.len() > 1;
    let ig = plan.add_packs(packs(t, &ig_source(), "ig", "ig", 1, size, o)?);
    if cad == CadTest::Own {
        let set = tests("ig", "ig", ig_source(), None, None, size);
        plan.add_test(set, ig.clone(), &size.errs);
    }
    for &sa in &size.sas {
        for &q in &size.qpes {
            let tag = if with_qpe {
                format!("sa{sa}-qpe{}", num(q))
            } else {
                format!("sa{sa}")
            };
            let qf = with_qpe.then_some(q);
            let mut speckle: Vec<(Range<usize>, ImageSource)> = Vec::new();
            for &(m, max_sa) in &size.models {
                if sa > max_sa {
                    continue;
                }
                let src = ig_speckle(sa, q, m);
                let l = ig_speckle_label(m);
                speckle.push((
                    plan.add_packs(packs(t, &src, &format!("{l}-{tag}"), l, K_DRAWS, size, o)?),
                    src,
                ));
            }
            let sal_src = sal_source(Mode::Sal, sa, q);
            let sal = plan.add_packs(packs(t, &sal_src, &format!("sal-{tag}"), "sal", K_DRAWS, size, o)?);
            let set = tests(&format!("sal-{tag}"), "sal", sal_src, Some(sa), qf, size);
            match cad {
                CadTest::Sal => {
                    let ti = push(&mut plan, set);
                    cross(&mut plan, ig.clone(), ti, &size.errs);
                    for (r, _) in &speckle {
                        cross(&mut plan, r.clone(), ti, &size.errs);
                    }
                    cross(&mut plan, sal, ti, &size.errs);
                }
                CadTest::Own => {
                    plan.add_test(set, sal, &size.errs);
                    for (r, src) in speckle {
                        let label = ig_speckle_label_of(&src);
                        let own = tests(&format!("{label}-{tag}"), label, src, Some(sa), qf, size);
                        plan.add_test(own, r, &size.errs);
                    }
                }
            }
        }
    }
    plan.size = size.describe(o.full);
    Ok(plan)
}

fn ig_speckle_label_of(src: &ImageSource) -> &'static str {
    match src {
        ImageSource::IgSpeckle(p) => ig_speckle_label(p.model),
        _ => "ig-speckle",
    }
}

/// Adds test set `set` and returns its index.
pub fn push(plan: &mut Plan, set: TestSet) -> usize {
    plan.tests.push(set);
    plan.tests.len() - 1
}

/// Adds the cells crossing the packs `packs` with test `ti`, both algorithms and the
/// pose errors `errs`.
pub fn cross(plan: &mut Plan, packs: Range<usize>, ti: usize, errs: &[f64]) {
    let cells = cross_cells(&plan.packs, packs, &plan.tests, ti, &ALGOS, errs, 0);
    plan.cells.extend(cells);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(full: bool) -> StudyOptions {
        StudyOptions {
            full,
            runs: None,
            seed: 1,
            sa: None,
            progress: false,
            pack_cache: None,
        }
    }

    #[test]
    fn default_and_full_sizes() {
        let models = [(SpeckleModel::FirstOrder, usize::MAX), (SpeckleModel::Correlated, 5)];
        let d = Size::of(&opts(false), &models);
        assert_eq!(d.sas, [1, 5, 20, 80]);
        assert_eq!(
            (d.qpes.len(), d.nqs.as_slice(), d.bins.as_slice()),
            (1, &[2, 4, 8][..], &[10.0][..])
        );
        assert_eq!((d.train_az_step, d.test_az_step, d.runs), (4.0, 4.0, 2));
        assert_eq!(d.models, models);
        // The examples' quick size is the default study's shape without the extra models.
        assert_eq!(
            Size::quick(vec![1, 5, 20, 80], vec![2, 4, 8], 4.0, 4.0, 2),
            Size {
                models: vec![],
                ..d.clone()
            }
        );
        let f = Size::of(&opts(true), &models);
        let pi = std::f64::consts::PI;
        assert_eq!(f.qpes, [0.0, pi / 2.0, pi, 2.0 * pi]);
        assert_eq!(f.bins, [10.0, 20.0, 40.0]);
        assert_eq!(f.errs, [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!((f.train_az_step, f.test_az_step, f.runs), (2.0, 2.0, 10));
        assert!(f.models.iter().all(|m| m.1 == usize::MAX));
        assert!(
            d.describe(false)
                .starts_with("default (SA 1,5,20,80 x QPE 0 x nQ 2,4,8 x bin 10 x pose error 0;")
        );
        assert!(d.describe(false).contains("ig-speckle-corr up to SA 5"));
        assert!(d.describe(false).contains("templates from azimuths 0:4:356 at el 17"));
        assert!(
            f.describe(true)
                .contains("test images at el 15, azimuths 0:2:358, 10 runs")
        );
    }

    #[test]
    fn speckle_labels() {
        assert_eq!(ig_speckle_label(SpeckleModel::default()), "ig-speckle");
        assert_ne!(
            ig_speckle_label(SpeckleModel::FirstOrder),
            ig_speckle_label(SpeckleModel::Correlated)
        );
    }
}
