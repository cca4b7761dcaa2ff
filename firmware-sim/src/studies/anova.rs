//! The factorial behind the ANOVA (the study's Appendix A): SAL with nQ x bin x
//! nDups x pose error x SA x QPE; per-run macro F1 is the response. The report is
//! the eval report, whose ANOVA section ([`crate::report::figures::anova_section`]:
//! the tables in report.md, `anova.csv` and `anova.json`) is this study's result.

use host_gen::sim::Mode;
use host_gen::source::TargetModel;

use super::study::{Planned, Study};
use crate::error::Result;
use crate::factors::{Factors, num};
use crate::job::Kind;
use crate::plan::{Plan, StudyOptions, build_packs, sal_source, test_set};

/// The ANOVA study.
pub struct Anova;

impl Study for Anova {
    fn kind(&self) -> Kind {
        Kind::Anova
    }

    fn title(&self) -> &'static str {
        "Factor ANOVA (study Appendix A)"
    }

    fn notes(&self) -> &'static str {
        "A SAL factorial; per-run macro F1 is the response."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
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
        let mut plan = Plan::empty(o.runs(2), o.seed);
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
                    o.pack_cache.as_deref(),
                )?);
            }
            let range = first..plan.packs.len();
            for &q in &qpes {
                let factors = Factors {
                    sa: Some(sa),
                    qpe: Some(q),
                    ..Factors::default()
                };
                let set = test_set(
                    &format!("sal-sa{sa}-qpe{}", num(q)),
                    sal_source(Mode::Sal, sa, q),
                    factors,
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
        Ok(Planned::Eval(plan))
    }
}
