//! CAD-based template formation (the study's Section 4.4, issue 10): templates from
//! three sources tested on SAL images: plain IG, ig-speckle (IG with the sensor's
//! speckle, K = 10 draws per training look; the source's default first-order model
//! as `ig-speckle` and the correlated one as `ig-speckle-corr`) and SAL with the
//! same 10 draws, at SA 1, 5, 20 and 80 ([`super::sources`]). The report adds the gap table
//! |F1(ig-speckle -> SAL) - F1(SAL -> SAL)| per SA, nQ and algorithm
//! ([`super::gap`]), its plot of F1 against SA per source, and the prediction
//! study's cell-by-cell comparison ([`super::prediction`]).

use std::path::Path;

use host_gen::source::{SpeckleModel, TargetModel};

use super::prediction::domains_report;
use super::sources::{CadTest, Size, plan};
use super::study::{Planned, Study};
use crate::error::Result;
use crate::job::{Finished, Kind};
use crate::plan::StudyOptions;

/// The speckle models compared and the largest SA each runs at by default: the
/// default (first-order) everywhere, the correlated one at SA 1 and 5 (it costs one
/// FFT per look and copy: at SA 5 its pack takes longer than SAL's).
pub const MODELS: [(SpeckleModel, usize); 2] = [(SpeckleModel::FirstOrder, usize::MAX), (SpeckleModel::Correlated, 5)];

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
        "Templates from IG, from ig-speckle (K = 10 draws per look) and from SAL (10 draws per look), all tested on SAL images at each SA."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        Ok(Planned::Eval(plan(t, o, &Size::of(o, &MODELS), CadTest::Sal)?))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        domains_report(out, fin, self.title(), self.notes(), CadTest::Sal, json)
    }
}
