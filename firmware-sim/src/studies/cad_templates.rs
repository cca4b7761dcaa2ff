//! CAD-based template formation (the study's Section 4.4): train on IG and test on
//! SAL, against train and test on SAL. The plan and the domain comparison are the
//! prediction study's ([`super::prediction`]) with SAL as the CAD domain's test.

use std::path::Path;

use host_gen::source::TargetModel;

use super::prediction::{CadTest, domains_plan, domains_report};
use super::study::{Planned, Study};
use crate::error::Result;
use crate::job::{Finished, Kind};
use crate::plan::StudyOptions;

/// The CAD-templates study.
pub struct CadTemplates;

impl Study for CadTemplates {
    fn kind(&self) -> Kind {
        Kind::CadTemplates
    }

    fn title(&self) -> &'static str {
        "CAD-based template formation (study Section 4.4)"
    }

    fn notes(&self) -> &'static str {
        "Train on IG and test on SAL, against train and test on SAL."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        Ok(Planned::Eval(domains_plan(t, o, CadTest::Sal)?))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        domains_report(out, fin, self.title(), self.notes(), CadTest::Sal, json)
    }
}
