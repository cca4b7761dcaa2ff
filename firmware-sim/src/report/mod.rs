//! Eval reports: per-cell macro F1 (mean and spread over runs), confusion
//! matrices, the factor ANOVA, plots and a Markdown summary, all computed from
//! `results.csv` and `job.json` alone, so a merged sharded run writes exactly the
//! report of an unsharded one.
//!
//! - [`summary`]: per-cell macro F1 and confusion matrices;
//! - [`figures`]: F1 against pose error, confusion heatmaps, the ANOVA section;
//! - [`reject`]: out-of-library rejection: acceptance, confuser rejection, ROC;
//! - [`eval`]: writing the report files and printing the headline figures.

pub mod eval;
pub mod figures;
pub mod reject;
pub mod summary;

pub use eval::{EVAL_NOTES, EVAL_TITLE, EvalReport, append_report, eval_report, print_eval, write_eval_report};
pub use summary::{CellSummary, confusion_text, summarize, varying_factors};
