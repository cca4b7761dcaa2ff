//! The study's experiments as eval plans (`DESIGN.md` sections 3 and 6; the study's
//! Sections 4.1.4-4.4). Each study has a default size that finishes in a few
//! minutes on 2 cores and `--full` for the study's factorial with its 10 runs; the
//! report states which size ran.

use std::collections::BTreeMap;

use host_gen::geometry::Plane;
use host_gen::ig::{IgParams, Point, Value};
use host_gen::sim::{Mode, SalParams};
use host_gen::source::{ImageSource, TargetModel};
use host_gen::train::{TrainSpec, pack_templates, train_from_set, training_set};

use crate::eval::{Cell, PackEntry, TestSet};

/// Options every study takes.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The study's full factorial and 10 runs instead of the default size.
    pub full: bool,
    /// Override the number of runs.
    pub runs: Option<usize>,
    /// Base seed.
    pub seed: u64,
    /// Show progress bars.
    pub progress: bool,
}

/// An eval plan: packs, test sets, cells, runs and a description of the size.
pub struct Plan {
    /// Template packs.
    pub packs: Vec<PackEntry>,
    /// Test sets.
    pub tests: Vec<TestSet>,
    /// Cells.
    pub cells: Vec<Cell>,
    /// Runs.
    pub runs: usize,
    /// The size that ran, for the report.
    pub size: String,
}

impl Plan {
    /// An empty plan of `runs` runs.
    fn empty(runs: usize) -> Self {
        Plan {
            packs: Vec::new(),
            tests: Vec::new(),
            cells: Vec::new(),
            runs,
            size: String::new(),
        }
    }

    /// Adds packs and returns their index range.
    fn add_packs(&mut self, packs: Vec<PackEntry>) -> std::ops::Range<usize> {
        let first = self.packs.len();
        self.packs.extend(packs);
        first..self.packs.len()
    }

    /// Adds a test set and the cells crossing it with `packs`, both algorithms and
    /// the pose-error bounds `errs`.
    fn add_test(&mut self, set: TestSet, packs: std::ops::Range<usize>, errs: &[f64]) {
        self.tests.push(set);
        let ti = self.tests.len() - 1;
        self.cells
            .extend(cross_cells(&self.packs, packs, &self.tests, ti, &ALGOS, errs, 0));
    }
}

/// `k=v` factor maps.
pub fn factors(kv: &[(&str, String)]) -> BTreeMap<String, String> {
    kv.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
}

/// Formats a number for a factor label without trailing zeros.
pub fn num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// A SAL (or SAR) source with `sa` looks and `qpe` radians.
pub fn sal_source(mode: Mode, sa: usize, qpe: f64) -> ImageSource {
    ImageSource::Simulated(SalParams {
        sa: sa.max(1),
        qpe,
        ..SalParams::for_mode(mode)
    })
}

/// The IG source (DESIGN defaults: amplitude, slant plane, hit point).
pub fn ig_source() -> ImageSource {
    ImageSource::Ig(IgParams::default())
}

/// The study's first IG (sum of fc of facet centres, ground plane).
pub fn ig_study_first() -> ImageSource {
    ImageSource::Ig(IgParams {
        value: Value::Sum,
        plane: Plane::Ground,
        point: Point::Center,
        ..IgParams::default()
    })
}

/// The study's slant-plane IG (sum of fc at hit points, slant plane).
pub fn ig_study_slant() -> ImageSource {
    ImageSource::Ig(IgParams {
        value: Value::Sum,
        ..IgParams::default()
    })
}

/// Trains one pack per (nQ, bin) from a single training set of `source`
/// (azimuths 0:2:358).
#[allow(clippy::too_many_arguments)]
pub fn build_packs(
    targets: &[TargetModel],
    source: &ImageSource,
    label: &str,
    nqs: &[u8],
    bins: &[f64],
    ndups: usize,
    seed: u64,
    progress: bool,
) -> Result<Vec<PackEntry>, String> {
    build_packs_step(targets, source, label, nqs, bins, ndups, seed, 2.0, progress)
}

/// [`build_packs`] with training azimuths `0:az_step:360`.
#[allow(clippy::too_many_arguments)]
pub fn build_packs_step(
    targets: &[TargetModel],
    source: &ImageSource,
    label: &str,
    nqs: &[u8],
    bins: &[f64],
    ndups: usize,
    seed: u64,
    az_step: f64,
    progress: bool,
) -> Result<Vec<PackEntry>, String> {
    let base = TrainSpec {
        n_dups: ndups,
        seed,
        az_step_deg: az_step,
        ..TrainSpec::default()
    };
    let set = training_set(targets, source, &base, progress).map_err(|e| e.to_string())?;
    let names: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
    let mut out = Vec::new();
    for &nq in nqs {
        for &bin in bins {
            let spec = TrainSpec {
                n_levels: nq,
                bin_deg: bin,
                ..base.clone()
            };
            let t = train_from_set(&set, &names, &source.grid(), &spec).map_err(|e| e.to_string())?;
            let (bytes, rep) = pack_templates(&t, source, &spec, true, true).map_err(|e| e.to_string())?;
            if rep.saturated > 0 {
                eprintln!(
                    "warning: pack {label} nQ {nq} bin {bin}: {} MPM penalties saturated",
                    rep.saturated
                );
            }
            out.push(PackEntry {
                label: format!("{label}-nq{nq}-bin{}", num(bin)),
                factors: factors(&[
                    ("train", label.to_string()),
                    ("nq", nq.to_string()),
                    ("bin", num(bin)),
                    ("ndups", ndups.to_string()),
                ]),
                bytes,
            });
        }
    }
    Ok(out)
}

/// A test set at elevation 15 degrees, azimuths 0:2:358.
pub fn test_set(label: &str, source: ImageSource, extra: &[(&str, String)]) -> TestSet {
    let mut f = factors(extra);
    f.insert("test".into(), label.to_string());
    TestSet {
        label: label.to_string(),
        source,
        el_deg: 15.0,
        az_step_deg: 2.0,
        factors: f,
    }
}

/// Cells for every pack of `packs` (indices `pack_range`) x test `test` x algorithm x
/// pose error.
pub fn cross_cells(
    packs: &[PackEntry],
    pack_range: std::ops::Range<usize>,
    tests: &[TestSet],
    test: usize,
    algorithms: &[&str],
    pose_errors: &[f64],
    max_shift: u8,
) -> Vec<Cell> {
    let mut cells = Vec::new();
    for p in pack_range {
        for a in algorithms {
            for &e in pose_errors {
                let mut f = packs[p].factors.clone();
                f.extend(tests[test].factors.clone());
                f.insert("algorithm".into(), a.to_string());
                f.insert("pose_error".into(), num(e));
                f.insert("shift".into(), max_shift.to_string());
                cells.push(Cell {
                    pack: p,
                    test,
                    algorithm: a.to_string(),
                    max_shift,
                    pose_error: e,
                    factors: f,
                });
            }
        }
    }
    cells
}

fn runs(o: &StudyOptions, default: usize) -> usize {
    o.runs.unwrap_or(if o.full { 10 } else { default }).max(1)
}

const ALGOS: [&str; 2] = ["qmse", "mpm"];

/// Baseline (Figs 4.2-4.3): F1 against pose error for QMSE and MPM over nQ x bin
/// size, SAL and SAR, trained at 17 degrees and tested at 15 on benign conditions.
pub fn baseline(t: &[TargetModel], o: &StudyOptions) -> Result<Plan, String> {
    let (nqs, bins, errs, sa): (&[u8], &[f64], &[f64], usize) = if o.full {
        (
            &[2, 4, 8, 16],
            &[10.0, 20.0, 40.0],
            &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0],
            80,
        )
    } else {
        (&[2, 4, 8], &[10.0, 40.0], &[0.0, 4.0, 8.0], 20)
    };
    let mut plan = Plan::empty(runs(o, 2));
    for (mode, label) in [(Mode::Sal, "sal"), (Mode::Sar, "sar")] {
        let src = sal_source(mode, sa, 0.0);
        // SAR images cost ~0.3 s each (exact synthesis over a 4.3-degree aperture and
        // backprojection): the default size trains and tests every 4 degrees.
        let step = if o.full { 2.0 } else { 4.0 };
        let range = plan.add_packs(build_packs_step(
            t, &src, label, nqs, bins, 1, o.seed, step, o.progress,
        )?);
        let mut ts = test_set(label, src, &[("modality", label.to_string()), ("sa", sa.to_string())]);
        ts.az_step_deg = step;
        plan.add_test(ts, range, errs);
    }
    let size = if o.full {
        "full factorial (nQ 2,4,8,16 x bin 10,20,40 x pose error 0:2:10, SA 80)"
    } else {
        "default (nQ 2,4,8 x bin 10,40 x pose error 0,4,8, SA 20, train and test azimuths every 4 degrees)"
    };
    plan.size = size.into();
    Ok(plan)
}

/// Speckle (Figs 4.8-4.10): the SA sweep on SAL, templates from SAL at the same SA.
pub fn speckle(t: &[TargetModel], o: &StudyOptions) -> Result<Plan, String> {
    let (nqs, bins, errs, sas): (&[u8], &[f64], &[f64], &[usize]) = if o.full {
        (
            &[2, 4, 8, 16],
            &[10.0, 20.0, 40.0],
            &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0],
            &[1, 2, 5, 20, 40, 80],
        )
    } else {
        (&[2, 4], &[10.0], &[0.0, 4.0], &[1, 5, 20])
    };
    let mut plan = Plan::empty(runs(o, 2));
    for &sa in sas {
        let src = sal_source(Mode::Sal, sa, 0.0);
        let range = plan.add_packs(build_packs(
            t,
            &src,
            &format!("sal-sa{sa}"),
            nqs,
            bins,
            1,
            o.seed,
            o.progress,
        )?);
        plan.add_test(
            test_set(&format!("sal-sa{sa}"), src, &[("sa", sa.to_string())]),
            range,
            errs,
        );
    }
    let size = if o.full {
        "full (SA 1,2,5,20,40,80 x nQ 2,4,8,16 x bin 10,20,40 x pose error 0:2:10)"
    } else {
        "default (SA 1,5,20 x nQ 2,4 x bin 10 x pose error 0,4)"
    };
    plan.size = size.into();
    Ok(plan)
}

/// QPE (Figs 4.12-4.13): SAL test images with quadratic phase error, templates from
/// clean SAL images.
pub fn qpe(t: &[TargetModel], o: &StudyOptions) -> Result<Plan, String> {
    let pi = std::f64::consts::PI;
    let (nqs, bins, errs, qpes, sa): (&[u8], &[f64], &[f64], Vec<f64>, usize) = if o.full {
        (
            &[2, 4, 8, 16],
            &[10.0, 20.0, 40.0],
            &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0],
            vec![0.0, pi / 2.0, pi, 2.0 * pi],
            80,
        )
    } else {
        (&[2, 4, 8], &[10.0], &[0.0, 4.0], vec![0.0, pi / 2.0, pi, 2.0 * pi], 20)
    };
    let train = sal_source(Mode::Sal, sa, 0.0);
    let mut plan = Plan::empty(runs(o, 2));
    let range = plan.add_packs(build_packs(t, &train, "sal", nqs, bins, 1, o.seed, o.progress)?);
    for q in qpes {
        let set = test_set(
            &format!("sal-qpe{}", num(q)),
            sal_source(Mode::Sal, sa, q),
            &[("qpe", num(q)), ("sa", sa.to_string())],
        );
        plan.add_test(set, range.clone(), errs);
    }
    let size = if o.full {
        "full (QPE 0, pi/2, pi, 2 pi x nQ 2,4,8,16 x bin 10,20,40 x pose error 0:2:10, SA 80)"
    } else {
        "default (QPE 0, pi/2, pi, 2 pi x nQ 2,4,8 x bin 10 x pose error 0,4, SA 20)"
    };
    plan.size = size.into();
    Ok(plan)
}

/// Prediction (Section 4.3) and CAD templates (Section 4.4): train on IG or SAL,
/// test on IG or SAL. `prediction` compares IG->IG with SAL->SAL; `cad-templates`
/// compares IG->SAL with SAL->SAL.
pub fn domains(t: &[TargetModel], o: &StudyOptions, cad_templates: bool) -> Result<Plan, String> {
    let (nqs, bins, errs, sa): (&[u8], &[f64], &[f64], usize) = if o.full {
        (&[2, 4, 8], &[10.0, 20.0, 40.0], &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0], 80)
    } else {
        (&[2, 4, 8], &[10.0, 40.0], &[0.0, 4.0], 20)
    };
    let sal = sal_source(Mode::Sal, sa, 0.0);
    let mut packs = build_packs(t, &ig_source(), "ig", nqs, bins, 1, o.seed, o.progress)?;
    let n_ig = packs.len();
    packs.extend(build_packs(t, &sal, "sal", nqs, bins, 1, o.seed, o.progress)?);
    let tests = vec![
        test_set("ig", ig_source(), &[]),
        test_set("sal", sal, &[("sa", sa.to_string())]),
    ];
    let mut cells = Vec::new();
    // The image domain: SAL -> SAL. The CAD domain: IG -> IG (prediction) or IG -> SAL (CAD templates).
    cells.extend(cross_cells(&packs, n_ig..packs.len(), &tests, 1, &ALGOS, errs, 0));
    let cad_test = if cad_templates { 1 } else { 0 };
    cells.extend(cross_cells(&packs, 0..n_ig, &tests, cad_test, &ALGOS, errs, 0));
    let size = if o.full {
        "full (nQ 2,4,8 x bin 10,20,40 x pose error 0:2:10, SA 80)"
    } else {
        "default (nQ 2,4,8 x bin 10,40 x pose error 0,4, SA 20)"
    };
    Ok(Plan {
        packs,
        tests,
        cells,
        runs: runs(o, 2),
        size: size.into(),
    })
}

/// The factorial behind the ANOVA (Appendix A): SAL with nQ x bin x nDups x pose
/// error x SA x QPE.
pub fn anova(t: &[TargetModel], o: &StudyOptions) -> Result<Plan, String> {
    let pi = std::f64::consts::PI;
    #[allow(clippy::type_complexity)]
    let (nqs, bins, dups, errs, sas, qpes): (&[u8], &[f64], &[usize], &[f64], &[usize], Vec<f64>) = if o.full {
        (
            &[2, 4, 8],
            &[10.0, 20.0, 40.0],
            &[1, 3, 5],
            &[0.0, 4.0, 8.0],
            &[1, 5, 20, 80],
            vec![0.0, pi / 2.0, pi, 2.0 * pi],
        )
    } else {
        (&[2, 4], &[10.0, 40.0], &[1], &[0.0, 6.0], &[5, 20], vec![0.0, pi])
    };
    let mut plan = Plan::empty(runs(o, 2));
    for &sa in sas {
        let src = sal_source(Mode::Sal, sa, 0.0);
        let first = plan.packs.len();
        for &d in dups {
            plan.add_packs(build_packs(
                t,
                &src,
                &format!("sal-sa{sa}"),
                nqs,
                bins,
                d,
                o.seed,
                o.progress,
            )?);
        }
        let range = first..plan.packs.len();
        for &q in &qpes {
            let set = test_set(
                &format!("sal-sa{sa}-qpe{}", num(q)),
                sal_source(Mode::Sal, sa, q),
                &[("sa", sa.to_string()), ("qpe", num(q))],
            );
            plan.add_test(set, range.clone(), errs);
        }
    }
    let size = if o.full {
        "full (SA 1,5,20,80 x QPE 0..2pi x nQ 2,4,8 x bin 10,20,40 x nDups 1,3,5 x pose error 0,4,8)"
    } else {
        "default (SA 5,20 x QPE 0,pi x nQ 2,4 x bin 10,40 x pose error 0,6)"
    };
    plan.size = size.into();
    Ok(plan)
}
