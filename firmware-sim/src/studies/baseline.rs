//! Baseline (the study's Figs 4.2-4.3): F1 against pose error for QMSE and MPM over
//! nQ x bin size, SAL and SAR, trained at 17 degrees and tested at 15 on benign
//! conditions. The report is the eval report (one panel per algorithm and modality).

use host_gen::sim::Mode;
use host_gen::source::TargetModel;

use super::study::{Planned, Study};
use crate::error::Result;
use crate::factors::Factors;
use crate::job::Kind;
use crate::plan::{Plan, StudyOptions, build_packs_step, sal_source, test_set};

/// The baseline study.
pub struct Baseline;

impl Study for Baseline {
    fn kind(&self) -> Kind {
        Kind::Baseline
    }

    fn title(&self) -> &'static str {
        "Baseline: F1 against pose error, SAL and SAR (study Figs 4.2-4.3)"
    }

    fn notes(&self) -> &'static str {
        "Templates trained at 17 degrees, tested at 15 degrees; QMSE and MPM over nQ x bin size."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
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
        let mut plan = Plan::empty(o.runs(2), o.seed);
        for (mode, label) in [(Mode::Sal, "sal"), (Mode::Sar, "sar")] {
            let src = sal_source(mode, sa, 0.0);
            // SAR images cost ~0.3 s each (exact synthesis over a 4.3-degree aperture and
            // backprojection): the default size trains and tests every 4 degrees.
            let step = if o.full { 2.0 } else { 4.0 };
            let range = plan.add_packs(build_packs_step(
                t,
                &src,
                label,
                nqs,
                bins,
                1,
                o.seed,
                step,
                o.progress,
                o.pack_cache.as_deref(),
            )?);
            let factors = Factors {
                modality: Some(label.to_string()),
                sa: Some(sa),
                ..Factors::default()
            };
            let mut ts = test_set(label, src, factors);
            ts.az_step_deg = step;
            plan.add_test(ts, range, errs);
        }
        let size = if o.full {
            "full factorial (nQ 2,4,8,16 x bin 10,20,40 x pose error 0:2:10, SA 80)"
        } else {
            "default (nQ 2,4,8 x bin 10,40 x pose error 0,4,8, SA 20, train and test azimuths every 4 degrees)"
        };
        plan.size = size.into();
        Ok(Planned::Eval(plan))
    }
}
