//! Quadratic phase error (the study's Figs 4.12-4.13): SAL test images with QPE,
//! templates from clean SAL images. The report is the eval report.

use host_gen::sim::Mode;
use host_gen::source::TargetModel;

use super::study::{Planned, Study};
use crate::error::Result;
use crate::factors::{Factors, num};
use crate::job::Kind;
use crate::plan::{Plan, StudyOptions, build_packs, sal_source, test_set};

/// The QPE study.
pub struct Qpe;

impl Study for Qpe {
    fn kind(&self) -> Kind {
        Kind::Qpe
    }

    fn title(&self) -> &'static str {
        "Quadratic phase error (study Figs 4.12-4.13)"
    }

    fn notes(&self) -> &'static str {
        "Templates from clean SAL images; test images with QPE."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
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
        let mut plan = Plan::empty(o.runs(2), o.seed);
        let range = plan.add_packs(build_packs(t, &train, "sal", nqs, bins, 1, o.seed, o.progress)?);
        for q in qpes {
            let factors = Factors {
                qpe: Some(q),
                sa: Some(sa),
                ..Factors::default()
            };
            let set = test_set(&format!("sal-qpe{}", num(q)), sal_source(Mode::Sal, sa, q), factors);
            plan.add_test(set, range.clone(), errs);
        }
        let size = if o.full {
            "full (QPE 0, pi/2, pi, 2 pi x nQ 2,4,8,16 x bin 10,20,40 x pose error 0:2:10, SA 80)"
        } else {
            "default (QPE 0, pi/2, pi, 2 pi x nQ 2,4,8 x bin 10 x pose error 0,4, SA 20)"
        };
        plan.size = size.into();
        Ok(Planned::Eval(plan))
    }
}
