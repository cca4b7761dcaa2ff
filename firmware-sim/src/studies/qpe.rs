//! Quadratic phase error (the study's Figs 4.12-4.13, issue 10): SAL test images
//! with QPE 0, pi/2, pi and 2 pi, classified with
//! - plain templates: IG (`ig`), ig-speckle at QPE 0 (`ig-speckle`) and SAL at QPE 0
//!   (`sal`), K = 10 draws per look for the last two;
//! - QPE-aware templates: ig-speckle made for the test's QPE (`ig-speckle-qpe`: the
//!   expected intensity blurred by the QPE's point-spread function before speckle,
//!   DESIGN section 5a), against SAL templates trained at the test's QPE
//!   (`sal-qpe`, the reference);
//! - PGA-focused tests: the same SAL test images with phase-gradient autofocus on
//!   their phase history, classified with the plain templates: [`PGA_MODE`]
//!   (`sal-pga-quadratic`, one quadratic estimate from all speckle looks, with the
//!   sharpness guard), and per-look free-form PGA (`sal-pga`, plain SAL templates
//!   only) for comparison.
//!
//! The report adds two gap tables ([`super::gap`]): QPE-aware ig-speckle against
//! SAL-at-QPE templates (the figure: within 0.02 at QPE pi), and PGA-focused
//! tests against the unfocused tests at QPE 0 (within 0.03 at QPE 2 pi), each with
//! its plot of F1 against QPE.

use std::path::Path;

use host_gen::sim::{Autofocus, Mode, SalParams};
use host_gen::source::{ImageSource, SpeckleModel, TargetModel};

use super::gap::{Domain, GapSpec, GapSummary, write_gap};
use super::sources::{K_DRAWS, Size, cross, packs, push, tests};
use super::study::{Planned, Study};
use crate::error::Result;
use crate::factors::{Factor, num};
use crate::job::{Finished, Kind};
use crate::plan::{Plan, StudyOptions, ig_source, ig_speckle_source_model, sal_source};
use crate::report::{CellSummary, append_report, print_eval, write_eval_report};

/// Speckle looks of the default run's images (`--full`: 80).
pub const DEFAULT_SA: usize = 5;

/// The QPE-aware figure's tolerance (issue 10).
pub const AWARE_TOLERANCE: f64 = 0.02;
/// The PGA figure's tolerance (issue 10).
pub const PGA_TOLERANCE: f64 = 0.03;

/// The QPE study.
pub struct Qpe;

/// The autofocus of the PGA-focused tests the gap table measures: PGA estimated
/// jointly over the image's speckle looks with the quadratic model and the sharpness
/// guard (per-look free-form PGA costs 0.06-0.12 F1 on focused single-look speckle
/// histories; the joint quadratic estimate's error is 0.06 rad RMS at QPE 0, 0.14 at
/// 2 pi, where per-look PGA's is 0.8: `cargo run --release -p host-gen --example
/// pga_modes`).
pub const PGA_MODE: Autofocus = Autofocus::PgaQuadratic;

/// The per-look PGA tests kept for comparison (crossed with the plain SAL templates).
pub const PGA_PER_LOOK: Autofocus = Autofocus::Pga;

/// A SAL source at `sa` looks and QPE `qpe` with `autofocus`.
fn sal(sa: usize, qpe: f64, autofocus: Autofocus) -> ImageSource {
    match sal_source(Mode::Sal, sa, qpe) {
        ImageSource::Simulated(p) => ImageSource::Simulated(SalParams { autofocus, ..p }),
        other => other,
    }
}

/// The test label of SAL tests focused by `autofocus`: `sal-pga`, `sal-pga-quadratic`.
pub fn focused_label(autofocus: Autofocus) -> String {
    format!("sal-{}", host_gen::provenance::value_name(&autofocus))
}

impl Study for Qpe {
    fn kind(&self) -> Kind {
        Kind::Qpe
    }

    fn title(&self) -> &'static str {
        "Quadratic phase error (study Figs 4.12-4.13)"
    }

    fn notes(&self) -> &'static str {
        "SAL test images with QPE, unfocused and PGA-focused; plain templates (IG, ig-speckle and SAL at QPE 0), QPE-aware ig-speckle templates and SAL templates trained at the test's QPE."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        let base = Size::of(o, &[(SpeckleModel::default(), usize::MAX)]);
        let sa = o.sa.unwrap_or(if o.full { 80 } else { DEFAULT_SA });
        let pi = std::f64::consts::PI;
        let size = Size {
            sas: vec![sa],
            qpes: vec![0.0, pi / 2.0, pi, 2.0 * pi],
            nqs: if o.full { vec![2, 4, 8, 16] } else { vec![2, 4, 8] },
            ..base
        };
        let mut plan = Plan::empty(size.runs, o.seed);
        let ig = plan.add_packs(packs(t, &ig_source(), "ig", "ig", 1, &size, o)?);
        let mut plain = None;
        let mut tests_at = Vec::new();
        for &q in &size.qpes {
            let tag = format!("qpe{}", num(q));
            let aware = plan.add_packs(packs(
                t,
                &ig_speckle_source_model(sa, q, SpeckleModel::default()),
                &format!("ig-speckle-{tag}"),
                "ig-speckle-qpe",
                K_DRAWS,
                &size,
                o,
            )?);
            let at_q = plan.add_packs(packs(
                t,
                &sal(sa, q, Autofocus::None),
                &format!("sal-{tag}"),
                "sal-qpe",
                K_DRAWS,
                &size,
                o,
            )?);
            if q == 0.0 {
                // The QPE-0 packs are also the plain templates every test is crossed with.
                let again = |r: std::ops::Range<usize>, train: &str| {
                    let mut v: Vec<_> = plan.packs[r].to_vec();
                    for p in &mut v {
                        p.label = p.label.replacen("-qpe0", "-plain", 1);
                        p.factors.train = Some(train.to_string());
                    }
                    v
                };
                let (a, b) = (again(aware.clone(), "ig-speckle"), again(at_q.clone(), "sal"));
                plain = Some((plan.add_packs(a), plan.add_packs(b)));
            }
            tests_at.push((q, tag, aware, at_q));
        }
        let Some((plain_speckle, plain_sal)) = plain else {
            return Err(crate::Error::Study("qpe: the plan has no QPE 0".into()));
        };
        for (q, tag, aware, at_q) in tests_at {
            let unfocused = push(
                &mut plan,
                tests(
                    &format!("sal-{tag}"),
                    "sal",
                    sal(sa, q, Autofocus::None),
                    Some(sa),
                    Some(q),
                    &size,
                ),
            );
            for r in [ig.clone(), plain_speckle.clone(), aware, plain_sal.clone(), at_q] {
                cross(&mut plan, r, unfocused, &size.errs);
            }
            for af in [PGA_MODE, PGA_PER_LOOK] {
                let label = focused_label(af);
                let focused = push(
                    &mut plan,
                    tests(
                        &format!("{label}-{tag}"),
                        &label,
                        sal(sa, q, af),
                        Some(sa),
                        Some(q),
                        &size,
                    ),
                );
                let templates = if af == PGA_MODE {
                    vec![ig.clone(), plain_speckle.clone(), plain_sal.clone()]
                } else {
                    vec![plain_sal.clone()]
                };
                for r in templates {
                    cross(&mut plan, r, focused, &size.errs);
                }
            }
        }
        plan.size = format!(
            "{}; unfocused and PGA-focused SAL tests ({}; {} for comparison)",
            size.describe(o.full),
            focused_label(PGA_MODE),
            focused_label(PGA_PER_LOOK)
        );
        Ok(Planned::Eval(plan))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        let r = write_eval_report(out, fin, self.title(), self.notes())?;
        let n = r.spec.classes.len();
        let aware = GapSpec {
            domains: vec![
                Domain::new("ig", "sal"),
                Domain::new("ig-speckle", "sal"),
                Domain::new("ig-speckle-qpe", "sal"),
                Domain::new("sal", "sal"),
                Domain::new("sal-qpe", "sal"),
            ],
            candidate: 2,
            reference: 4,
            tolerance: AWARE_TOLERANCE,
        };
        let (md, aware_rows, aware_sum) = write_gap(
            out,
            "gap_qpe_aware",
            "QPE-aware ig-speckle templates against SAL templates trained at the test's QPE",
            "F1 on SAL tests vs QPE",
            Factor::Qpe,
            &aware,
            &r.sums,
            n,
        )?;
        append_report(out, &md)?;
        let (best, per_look) = (focused_label(PGA_MODE), focused_label(PGA_PER_LOOK));
        let pga = GapSpec {
            domains: vec![
                Domain::new("ig", &best),
                Domain::new("ig-speckle", &best),
                Domain::new("sal", "sal"),
                Domain::new("sal", &per_look),
                Domain::new("sal", &best),
                Domain::new("sal", QPE0),
            ],
            candidate: 4,
            reference: 5,
            tolerance: PGA_TOLERANCE,
        };
        let (md, pga_rows, pga_sum) = write_gap(
            out,
            "gap_pga",
            &format!(
                "PGA-focused SAL tests ({best}: joint over the speckle looks, quadratic model, sharpness guard; {per_look}: per-look free-form PGA, for comparison) against unfocused SAL tests at QPE 0 (plain SAL templates)"
            ),
            "F1 vs QPE, PGA",
            Factor::Qpe,
            &pga,
            &with_qpe0_reference(&r.sums),
            n,
        )?;
        append_report(out, &md)?;
        headline("QPE-aware ig-speckle vs sal-qpe", &aware_sum, AWARE_TOLERANCE);
        headline(
            &format!("sal -> {best} vs sal -> sal at QPE 0"),
            &pga_sum,
            PGA_TOLERANCE,
        );
        let extra = serde_json::json!({ "qpe_aware": { "spec": aware, "rows": aware_rows, "summary": aware_sum },
            "pga": { "spec": pga, "rows": pga_rows, "summary": pga_sum } });
        print_eval(out, fin.meta.kind, &r, Some(("gaps", extra)), json)?;
        Ok(())
    }
}

/// The test label of the QPE-0 reference rows of the PGA table.
const QPE0: &str = "sal-at-qpe0";

/// `sums` and, for every QPE the unfocused SAL tests have, a copy of each
/// `sal -> sal` cell at QPE 0 keyed to that QPE with test label [`QPE0`]: the PGA
/// table's reference (F1 without QPE), one row per QPE.
fn with_qpe0_reference(sums: &[CellSummary]) -> Vec<CellSummary> {
    let is_sal =
        |s: &CellSummary| s.factors.train.as_deref() == Some("sal") && s.factors.test.as_deref() == Some("sal");
    let mut qpes: Vec<f64> = sums
        .iter()
        .filter(|s| is_sal(s))
        .filter_map(|s| s.factors.qpe)
        .collect();
    qpes.sort_by(f64::total_cmp);
    qpes.dedup();
    let mut out = sums.to_vec();
    for s in sums.iter().filter(|s| is_sal(s) && s.factors.qpe == Some(0.0)) {
        for &q in &qpes {
            let mut c = s.clone();
            c.factors.qpe = Some(q);
            c.factors.test = Some(QPE0.into());
            out.push(c);
        }
    }
    out
}

fn headline(what: &str, s: &GapSummary, tol: f64) {
    eprintln!(
        "{what}: gap <= {tol} in {} of {} rows (largest {:.4}, mean confusion MAE {:.4})",
        s.met, s.rows, s.max_gap, s.mean_confusion_mae
    );
}
