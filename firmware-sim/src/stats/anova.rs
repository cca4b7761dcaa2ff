//! Fixed-effects n-way ANOVA with main effects and two-way interactions, as in the
//! study's Appendix A tables (Tables A.1-A.4: Source, Sum Sq., d.f., Mean Sq., F, p-val).
//!
//! # Model
//! The model holds every main effect and (with [`Model::TwoWay`]) every two-way
//! interaction, in the order main effects by factor, then pairs `(i, j)`, `i < j`, in
//! factor order. Interactions of three or more factors are not in the model: their sums
//! of squares and degrees of freedom are pooled into Error (as the study's tables do:
//! there, Error d.f. = Total d.f. - the model's d.f.).
//!
//! # Sums of squares
//! - Balanced full factorial (every combination of levels has the same number of
//!   replicates r >= 1): the textbook formulas. With the grand mean m, marginal means
//!   m_a and two-way cell means m_ab, summed over all observations:
//!   SS_A = sum (m_a - m)^2, SS_AB = sum (m_ab - m_a - m_b + m)^2,
//!   SS_Total = sum (y - m)^2, SS_Error = SS_Total - all model terms.
//!   ([`SsMethod::Balanced`])
//! - Anything else (unequal replicates or empty cells): sequential (type I) sums of
//!   squares from a least-squares fit with sum-to-zero (effect) coding, terms entered in
//!   the model order above; a term's d.f. is the rank it adds (columns that are linear
//!   combinations of earlier ones, e.g. from empty cells, are dropped). For a balanced
//!   design this equals the textbook formulas. ([`SsMethod::SequentialTypeI`])
//!   Note: MATLAB's `anovan` defaults to type III, which differs from type I only for
//!   unbalanced data.
//!
//! # p-values
//! Upper tail of the F distribution, P(F(d1, d2) > f), from `statrs`'
//! `FisherSnedecor::sf` (its regularised incomplete beta). The numbers are checked
//! against statsmodels' `anova_lm` on a committed dataset
//! (`firmware-sim/tests/fixtures/anova/`, test `anova_statsmodels`).
//! F and p are `None` when the Error mean square is zero or Error has no d.f.
//!
//! # Output
//! [`to_markdown`] (the study's table layout), [`to_csv`] (full precision, through the
//! `csv` crate) and the table itself is `Serialize` (JSON, `null` for undefined values).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

use super::error::StatsError;

/// Which terms the model holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// Main effects only.
    MainEffects,
    /// Main effects and every two-way interaction (the study's tables).
    TwoWay,
}

/// How the sums of squares were computed (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SsMethod {
    /// Balanced full factorial: marginal and cell-mean formulas.
    Balanced,
    /// Sequential (type I) sums of squares from a least-squares fit.
    SequentialTypeI,
}

/// One row of an ANOVA table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnovaRow {
    /// Term name: a factor name, `"a*b"` for an interaction, `"Error"` or `"Total"`.
    pub source: String,
    /// Sum of squares.
    pub ss: f64,
    /// Degrees of freedom.
    pub df: usize,
    /// Mean square SS / d.f. (`None` for Total, or for 0 d.f.).
    pub ms: Option<f64>,
    /// F statistic against the Error mean square (`None` for Error and Total, or if
    /// undefined).
    pub f: Option<f64>,
    /// Upper-tail p-value of `f` (`None` whenever `f` is).
    pub p: Option<f64>,
}

/// An ANOVA table: the model's terms, then `Error`, then `Total`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnovaTable {
    /// Rows: model terms in model order, then Error, then Total.
    pub rows: Vec<AnovaRow>,
    /// How the sums of squares were computed.
    pub method: SsMethod,
    /// Number of observations.
    pub n_obs: usize,
}

impl AnovaTable {
    /// The row named `source` (e.g. `"nQ"`, `"nQ*binSize"`, `"Error"`).
    pub fn row(&self, source: &str) -> Option<&AnovaRow> {
        self.rows.iter().find(|r| r.source == source)
    }
}

/// Observations of a factorial experiment: each has one level per factor and a response.
///
/// Levels are labels (`"2"`, `"10"`, `"SAL"` ...); their order does not change the
/// table. Levels are indexed in order of first appearance.
#[derive(Debug, Clone)]
pub struct Design {
    names: Vec<String>,
    levels: Vec<Vec<String>>,
    index: Vec<BTreeMap<String, usize>>,
    obs: Vec<(Vec<usize>, f64)>,
}

impl Design {
    /// An empty design over factors named `names`.
    pub fn new<S: AsRef<str>>(names: &[S]) -> Self {
        let names: Vec<String> = names.iter().map(|s| s.as_ref().to_string()).collect();
        let k = names.len();
        Design {
            names,
            levels: vec![Vec::new(); k],
            index: vec![BTreeMap::new(); k],
            obs: Vec::new(),
        }
    }

    /// Factor names.
    pub fn factor_names(&self) -> &[String] {
        &self.names
    }

    /// Level labels of factor `f`, in order of first appearance.
    pub fn levels(&self, f: usize) -> &[String] {
        self.levels.get(f).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Number of observations added.
    pub fn len(&self) -> usize {
        self.obs.len()
    }

    /// True if no observation has been added.
    pub fn is_empty(&self) -> bool {
        self.obs.is_empty()
    }

    /// Adds one observation: `levels[i]` is the level of factor `i`.
    ///
    /// Errors if the number of levels is not the number of factors or `response` is not
    /// finite.
    pub fn add<L: ToString>(&mut self, levels: &[L], response: f64) -> Result<(), StatsError> {
        if levels.len() != self.names.len() {
            return Err(format!(
                "anova: observation has {} levels for {} factors",
                levels.len(),
                self.names.len()
            )
            .into());
        }
        if !response.is_finite() {
            return Err(format!("anova: response {response} is not finite").into());
        }
        let mut idx = Vec::with_capacity(levels.len());
        for (f, l) in levels.iter().enumerate() {
            let label = l.to_string();
            let next = self.levels[f].len();
            let i = *self.index[f].entry(label.clone()).or_insert(next);
            if i == next {
                self.levels[f].push(label);
            }
            idx.push(i);
        }
        self.obs.push((idx, response));
        Ok(())
    }

    /// True if every combination of levels holds the same (non-zero) number of
    /// observations.
    pub fn is_balanced(&self) -> bool {
        let mut cells: BTreeMap<&[usize], usize> = BTreeMap::new();
        for (idx, _) in &self.obs {
            *cells.entry(idx.as_slice()).or_insert(0) += 1;
        }
        let full: Option<usize> = self.levels.iter().try_fold(1usize, |acc, l| acc.checked_mul(l.len()));
        let Some(full) = full else { return false };
        if cells.len() != full || full == 0 {
            return false;
        }
        let mut counts = cells.values();
        let first = counts.next().copied().unwrap_or(0);
        counts.all(|&c| c == first)
    }

    /// The ANOVA table of `model` (see the module docs for the method).
    ///
    /// Errors if there are no factors, fewer than two observations, or a factor has only
    /// one level.
    pub fn anova(&self, model: Model) -> Result<AnovaTable, StatsError> {
        let k = self.names.len();
        if k == 0 {
            return Err("anova: no factors".into());
        }
        if self.obs.len() < 2 {
            return Err("anova: fewer than two observations".into());
        }
        for (f, l) in self.levels.iter().enumerate() {
            if l.len() < 2 {
                return Err(format!("anova: factor {} has {} level(s); needs 2", self.names[f], l.len()).into());
            }
        }
        let terms = self.terms(model);
        let n = self.obs.len();
        let mean = self.obs.iter().map(|o| o.1).sum::<f64>() / n as f64;
        let ss_total: f64 = self.obs.iter().map(|o| (o.1 - mean) * (o.1 - mean)).sum();
        let (method, term_ss): (SsMethod, Vec<(f64, usize)>) = if self.is_balanced() {
            (SsMethod::Balanced, self.balanced_ss(&terms, mean))
        } else {
            (SsMethod::SequentialTypeI, self.sequential_ss(&terms, mean))
        };
        let model_df: usize = term_ss.iter().map(|t| t.1).sum();
        let model_ss: f64 = term_ss.iter().map(|t| t.0).sum();
        let df_total = n - 1;
        let df_error = df_total.saturating_sub(model_df);
        let ss_error = (ss_total - model_ss).max(0.0);
        let ms_error = if df_error > 0 {
            Some(ss_error / df_error as f64)
        } else {
            None
        };
        // An Error mean square that is only rounding noise relative to the total means a
        // perfect fit: F is undefined rather than astronomically large.
        let ms_error_usable = ms_error.filter(|&m| m > 1e-14 * (ss_total / df_total.max(1) as f64) && m > 0.0);

        let mut rows = Vec::with_capacity(terms.len() + 2);
        for (term, &(ss, df)) in terms.iter().zip(&term_ss) {
            let ms = if df > 0 { Some(ss / df as f64) } else { None };
            let f = match (ms, ms_error_usable) {
                (Some(ms), Some(mse)) => Some(ms / mse),
                _ => None,
            };
            let p = f.map(|f| f_upper_tail(f, df as f64, df_error as f64));
            rows.push(AnovaRow {
                source: self.term_name(term),
                ss,
                df,
                ms,
                f,
                p,
            });
        }
        rows.push(AnovaRow {
            source: "Error".into(),
            ss: ss_error,
            df: df_error,
            ms: ms_error,
            f: None,
            p: None,
        });
        rows.push(AnovaRow {
            source: "Total".into(),
            ss: ss_total,
            df: df_total,
            ms: None,
            f: None,
            p: None,
        });
        Ok(AnovaTable { rows, method, n_obs: n })
    }

    fn terms(&self, model: Model) -> Vec<Vec<usize>> {
        let k = self.names.len();
        let mut terms: Vec<Vec<usize>> = (0..k).map(|f| vec![f]).collect();
        if model == Model::TwoWay {
            for i in 0..k {
                for j in i + 1..k {
                    terms.push(vec![i, j]);
                }
            }
        }
        terms
    }

    fn term_name(&self, term: &[usize]) -> String {
        term.iter()
            .map(|&f| self.names[f].as_str())
            .collect::<Vec<_>>()
            .join("*")
    }

    /// Means of the response over each combination of levels of `factors`, keyed by the
    /// level indices.
    fn group_means(&self, factors: &[usize]) -> BTreeMap<Vec<usize>, f64> {
        let mut acc: BTreeMap<Vec<usize>, (f64, usize)> = BTreeMap::new();
        for (idx, y) in &self.obs {
            let key: Vec<usize> = factors.iter().map(|&f| idx[f]).collect();
            let e = acc.entry(key).or_insert((0.0, 0));
            e.0 += y;
            e.1 += 1;
        }
        acc.into_iter().map(|(k, (s, c))| (k, s / c as f64)).collect()
    }

    fn balanced_ss(&self, terms: &[Vec<usize>], mean: f64) -> Vec<(f64, usize)> {
        let k = self.names.len();
        let mains: Vec<BTreeMap<Vec<usize>, f64>> = (0..k).map(|f| self.group_means(&[f])).collect();
        terms
            .iter()
            .map(|term| match term.as_slice() {
                [a] => {
                    let ss = self
                        .obs
                        .iter()
                        .map(|(idx, _)| (mains[*a][&vec![idx[*a]]] - mean).powi(2))
                        .sum();
                    (ss, self.levels[*a].len() - 1)
                }
                [a, b] => {
                    let cells = self.group_means(&[*a, *b]);
                    let ss = self
                        .obs
                        .iter()
                        .map(|(idx, _)| {
                            let ab = cells[&vec![idx[*a], idx[*b]]];
                            (ab - mains[*a][&vec![idx[*a]]] - mains[*b][&vec![idx[*b]]] + mean).powi(2)
                        })
                        .sum();
                    (ss, (self.levels[*a].len() - 1) * (self.levels[*b].len() - 1))
                }
                _ => (0.0, 0),
            })
            .collect()
    }

    /// Effect-coded columns of `term` for one observation: main effect of a factor with
    /// L levels has L - 1 columns (level i < L-1 -> e_i, last level -> all -1); an
    /// interaction's columns are the products of its factors' columns.
    fn term_columns(&self, term: &[usize], idx: &[usize], out: &mut Vec<f64>) {
        let mut cols: Vec<f64> = vec![1.0];
        for &f in term {
            let l = self.levels[f].len();
            let lvl = idx[f];
            let code: Vec<f64> = (0..l - 1)
                .map(|c| {
                    if lvl == l - 1 {
                        -1.0
                    } else if lvl == c {
                        1.0
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut next = Vec::with_capacity(cols.len() * code.len());
            for a in &cols {
                for b in &code {
                    next.push(a * b);
                }
            }
            cols = next;
        }
        out.extend(cols);
    }

    /// Sequential sums of squares: the Cholesky factor of the Gram matrix of the
    /// (intercept, term columns...) design, in order; with z = L^-1 X'y, column j adds
    /// z_j^2 to the regression sum of squares. Columns dependent on earlier ones (pivot
    /// below tolerance) are skipped and add no d.f.
    fn sequential_ss(&self, terms: &[Vec<usize>], mean: f64) -> Vec<(f64, usize)> {
        let mut spans = Vec::with_capacity(terms.len());
        let mut p = 1; // intercept
        for term in terms {
            let w: usize = term.iter().map(|&f| self.levels[f].len() - 1).product();
            spans.push(p..p + w);
            p += w;
        }
        // Gram matrix G = X'X and X'y (response centred; the intercept column absorbs it).
        let mut g = vec![0.0f64; p * p];
        let mut xty = vec![0.0f64; p];
        let mut row = Vec::with_capacity(p);
        for (idx, y) in &self.obs {
            row.clear();
            row.push(1.0);
            for term in terms {
                self.term_columns(term, idx, &mut row);
            }
            let yc = y - mean;
            for i in 0..p {
                let ri = row[i];
                if ri == 0.0 {
                    continue;
                }
                xty[i] += ri * yc;
                for j in 0..=i {
                    g[i * p + j] += ri * row[j];
                }
            }
        }
        // Cholesky (lower), skipping dependent columns.
        let mut l = vec![0.0f64; p * p];
        let mut z = vec![0.0f64; p];
        let mut keep = vec![false; p];
        for j in 0..p {
            let mut d = g[j * p + j];
            for k in 0..j {
                if keep[k] {
                    d -= l[j * p + k] * l[j * p + k];
                }
            }
            let tol = 1e-9 * g[j * p + j].max(f64::MIN_POSITIVE);
            if d <= tol {
                continue;
            }
            keep[j] = true;
            let djj = d.sqrt();
            l[j * p + j] = djj;
            for i in j + 1..p {
                let mut s = g[i * p + j];
                for k in 0..j {
                    if keep[k] {
                        s -= l[i * p + k] * l[j * p + k];
                    }
                }
                l[i * p + j] = s / djj;
            }
            let mut s = xty[j];
            for k in 0..j {
                if keep[k] {
                    s -= l[j * p + k] * z[k];
                }
            }
            z[j] = s / djj;
        }
        spans
            .into_iter()
            .map(|span| {
                let ss = span.clone().filter(|&j| keep[j]).map(|j| z[j] * z[j]).sum();
                let df = span.filter(|&j| keep[j]).count();
                (ss, df)
            })
            .collect()
    }
}

/// ANOVA of `rows` (levels per factor, response) over factors `names`: a shorthand for
/// building a [`Design`] and calling [`Design::anova`].
pub fn anova<S: AsRef<str>, L: ToString>(
    names: &[S],
    rows: &[(Vec<L>, f64)],
    model: Model,
) -> Result<AnovaTable, StatsError> {
    let mut d = Design::new(names);
    for (levels, y) in rows {
        d.add(levels, *y)?;
    }
    d.anova(model)
}

/// Upper-tail probability P(F(d1, d2) > f) of the F distribution (`statrs`); 1 for
/// f <= 0, 0 for f = infinity, NaN for non-positive degrees of freedom or NaN f.
pub fn f_upper_tail(f: f64, d1: f64, d2: f64) -> f64 {
    if f.is_nan() {
        return f64::NAN;
    }
    match FisherSnedecor::new(d1, d2) {
        Ok(_) if f <= 0.0 => 1.0,
        Ok(_) if f.is_infinite() => 0.0,
        Ok(dist) => dist.sf(f).clamp(0.0, 1.0),
        Err(_) => f64::NAN,
    }
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(v) => format!("{v:.digits$}"),
        None => String::new(),
    }
}

fn fmt_p(p: Option<f64>) -> String {
    match p {
        Some(p) if p < 1e-4 => format!("{p:.3e}"),
        Some(p) => format!("{p:.4}"),
        None => String::new(),
    }
}

/// The CSV header of [`to_csv`] and [`csv_rows`].
pub const CSV_HEADER: [&str; 6] = ["source", "sum_sq", "df", "mean_sq", "f", "p"];

/// The table's rows as CSV fields under [`CSV_HEADER`]: full precision (Rust's
/// shortest round-trip formatting), empty fields for undefined values.
pub fn csv_rows(table: &AnovaTable) -> Vec<Vec<String>> {
    let opt = |v: Option<f64>| v.map(|v| format!("{v:e}")).unwrap_or_default();
    table
        .rows
        .iter()
        .map(|r| {
            vec![
                r.source.clone(),
                format!("{:e}", r.ss),
                r.df.to_string(),
                opt(r.ms),
                opt(r.f),
                opt(r.p),
            ]
        })
        .collect()
}

/// The table as CSV with header `source,sum_sq,df,mean_sq,f,p` ([`csv_rows`], written
/// by the `csv` crate, which quotes a source name holding a comma or a quote).
pub fn to_csv(table: &AnovaTable) -> Result<String, StatsError> {
    crate::record::csv_string(&CSV_HEADER, &csv_rows(table)).map_err(|e| StatsError::from(e.to_string()))
}

/// The table as a Markdown table in the layout of the study's Appendix A
/// (Source | Sum Sq. | d.f. | Mean Sq. | F | p-val), 4 decimals; p below 1e-4 in
/// scientific notation.
pub fn to_markdown(table: &AnovaTable) -> String {
    let mut out = String::from("| Source | Sum Sq. | d.f. | Mean Sq. | F | p-val |\n|---|---:|---:|---:|---:|---:|\n");
    for r in &table.rows {
        let _ = writeln!(
            out,
            "| {} | {:.4} | {} | {} | {} | {} |",
            r.source.replace('|', "\\|"),
            r.ss,
            r.df,
            fmt_opt(r.ms, 4),
            fmt_opt(r.f, 2),
            fmt_p(r.p)
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn f_distribution_tables() {
        // 5% critical values from standard F tables.
        for &(f, d1, d2) in &[
            (4.10, 2.0, 10.0),
            (4.35, 1.0, 20.0),
            (2.92, 3.0, 30.0),
            (2.53, 5.0, 30.0),
        ] {
            let p = f_upper_tail(f, d1, d2);
            assert!((p - 0.05).abs() < 0.001, "F({d1},{d2}) at {f}: p = {p}");
        }
        // More precise critical values: F_{0.05}(2,10) = 4.102821, F_{0.01}(4,20) = 4.430690,
        // F_{0.05}(1,20) = 4.351244, F_{0.05}(3,30) = 2.922277
        assert!(close(f_upper_tail(4.102_821, 2.0, 10.0), 0.05, 1e-5));
        assert!(close(f_upper_tail(4.430_690, 4.0, 20.0), 0.01, 1e-4));
        assert!(close(f_upper_tail(4.351_244, 1.0, 20.0), 0.05, 1e-5));
        assert!(close(f_upper_tail(2.922_277, 3.0, 30.0), 0.05, 1e-5));
        // Reference values from mpmath's regularised betainc at 30 digits, including
        // the d.f. of the study's Appendix A tables (p = 0.9995 and 0.0814 there).
        for &(f, d1, d2, p) in &[
            (4.10, 2.0, 10.0, 0.05007754848108386),
            (4.35, 1.0, 20.0, 0.05002973817542705),
            (2.92, 3.0, 30.0, 0.05012048322294659),
            (2.53, 5.0, 30.0, 0.05025328357307142),
            (0.13, 10.0, 2096.0, 0.9994309827400765),
            (1.87, 6.0, 38715.0, 0.0818405746709526),
            (3.68, 10.0, 38673.0, 6.161793549331102e-05),
            (7.5, 3.5, 12.25, 0.0033135119532101387),
            (0.5, 40.0, 7.0, 0.9208334893826696),
        ] {
            let got = f_upper_tail(f, d1, d2);
            assert!(close(got, p, 1e-10), "F({d1},{d2}) at {f}: {got} vs {p}");
        }
        // Closed forms: d1 = 2 -> (1 + 2f/d2)^(-d2/2).
        for &f in &[0.1f64, 1.0, 3.7, 25.0, 1000.0] {
            for &d2 in &[1.0f64, 4.0, 15.0, 2096.0] {
                let exact = (1.0 + 2.0 * f / d2).powf(-d2 / 2.0);
                assert!(close(f_upper_tail(f, 2.0, d2), exact, 1e-10), "f={f} d2={d2}");
            }
            // F(1, 1) = (t_1)^2, t_1 is Cauchy: P(|T| > sqrt f) = 1 - 2/pi atan(sqrt f)
            let cauchy = 1.0 - 2.0 / std::f64::consts::PI * f.sqrt().atan();
            assert!(close(f_upper_tail(f, 1.0, 1.0), cauchy, 1e-10), "f={f}");
        }
        assert_eq!(f_upper_tail(0.0, 3.0, 4.0), 1.0);
        assert_eq!(f_upper_tail(f64::INFINITY, 3.0, 4.0), 0.0);
        assert!(f_upper_tail(1.0, 0.0, 4.0).is_nan());
        // Monotone decreasing in f.
        let ps: Vec<f64> = (0..50).map(|i| f_upper_tail(i as f64 * 0.3, 5.0, 12.0)).collect();
        assert!(ps.windows(2).all(|w| w[1] <= w[0]));
    }

    #[test]
    fn one_way_textbook() {
        // Groups A: 6 8 4 5 3 4 (mean 5), B: 8 12 9 11 6 8 (9), C: 13 9 11 8 7 12 (10).
        // SSB = 84 (2 df), SSW = 68 (15 df), F = 42 / (68/15) = 9.2647, p = 0.0024.
        let data = [
            ("A", [6.0, 8.0, 4.0, 5.0, 3.0, 4.0]),
            ("B", [8.0, 12.0, 9.0, 11.0, 6.0, 8.0]),
            ("C", [13.0, 9.0, 11.0, 8.0, 7.0, 12.0]),
        ];
        let mut d = Design::new(&["group"]);
        for (g, ys) in &data {
            for &y in ys {
                d.add(&[g], y).unwrap();
            }
        }
        let t = d.anova(Model::TwoWay).unwrap();
        assert_eq!(t.method, SsMethod::Balanced);
        assert_eq!(t.rows.len(), 3);
        let g = t.row("group").unwrap();
        assert!(close(g.ss, 84.0, 1e-12));
        assert_eq!(g.df, 2);
        let e = t.row("Error").unwrap();
        assert!(close(e.ss, 68.0, 1e-12));
        assert_eq!(e.df, 15);
        assert!(close(g.f.unwrap(), 42.0 * 15.0 / 68.0, 1e-12));
        let p_exact = (1.0 + 2.0 * g.f.unwrap() / 15.0).powf(-7.5);
        assert!(close(g.p.unwrap(), p_exact, 1e-10));
        assert!((g.p.unwrap() - 0.0024).abs() < 0.0001);
        let total = t.row("Total").unwrap();
        assert!(close(total.ss, 152.0, 1e-12));
        assert_eq!(total.df, 17);
    }

    /// A deterministic pseudo-random response for building designs.
    fn noise(i: usize) -> f64 {
        let mut x = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03;
        x ^= x >> 31;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 29;
        (x % 10_000) as f64 / 10_000.0 - 0.5
    }

    /// Three factors (3 x 2 x 4 levels), `reps` replicates, with real main effects and an
    /// A*B interaction.
    fn three_factor_rows(reps: usize) -> Vec<(Vec<usize>, f64)> {
        let mut rows = Vec::new();
        let mut i = 0;
        for a in 0..3 {
            for b in 0..2 {
                for c in 0..4 {
                    for _ in 0..reps {
                        let y = 1.0 + 0.5 * a as f64 - 0.3 * b as f64
                            + 0.1 * (c as f64).powi(2)
                            + if a == 2 && b == 1 { 0.7 } else { 0.0 }
                            + noise(i);
                        rows.push((vec![a, b, c], y));
                        i += 1;
                    }
                }
            }
        }
        rows
    }

    /// Brute-force two-way SS for factors (fa, fb) straight from the definition over the
    /// level grid: r * n_other * sum_{ab} (m_ab - m_a - m_b + m)^2.
    fn brute_interaction(rows: &[(Vec<usize>, f64)], fa: usize, fb: usize) -> f64 {
        let mean_where = |pred: &dyn Fn(&Vec<usize>) -> bool| {
            let v: Vec<f64> = rows.iter().filter(|r| pred(&r.0)).map(|r| r.1).collect();
            (v.iter().sum::<f64>() / v.len() as f64, v.len())
        };
        let (m, _) = mean_where(&|_| true);
        let la = rows.iter().map(|r| r.0[fa]).max().unwrap() + 1;
        let lb = rows.iter().map(|r| r.0[fb]).max().unwrap() + 1;
        let mut ss = 0.0;
        for a in 0..la {
            for b in 0..lb {
                let (mab, nab) = mean_where(&|l| l[fa] == a && l[fb] == b);
                let (ma, _) = mean_where(&|l| l[fa] == a);
                let (mb, _) = mean_where(&|l| l[fb] == b);
                ss += nab as f64 * (mab - ma - mb + m).powi(2);
            }
        }
        ss
    }

    #[test]
    fn two_way_balanced_against_brute_force() {
        let rows = three_factor_rows(3);
        let t = anova(&["A", "B", "C"], &rows, Model::TwoWay).unwrap();
        assert_eq!(t.method, SsMethod::Balanced);
        let names: Vec<&str> = t.rows.iter().map(|r| r.source.as_str()).collect();
        assert_eq!(names, ["A", "B", "C", "A*B", "A*C", "B*C", "Error", "Total"]);
        let n = rows.len() as f64;
        let m = rows.iter().map(|r| r.1).sum::<f64>() / n;
        // Main effect: sum over levels of n_level (m_level - m)^2.
        for (f, name, levels) in [(0, "A", 3), (1, "B", 2), (2, "C", 4)] {
            let mut ss = 0.0;
            for l in 0..levels {
                let v: Vec<f64> = rows.iter().filter(|r| r.0[f] == l).map(|r| r.1).collect();
                let ml = v.iter().sum::<f64>() / v.len() as f64;
                ss += v.len() as f64 * (ml - m).powi(2);
            }
            let row = t.row(name).unwrap();
            assert!(close(row.ss, ss, 1e-12), "{name}");
            assert_eq!(row.df, levels - 1);
        }
        for (fa, fb, name, df) in [(0, 1, "A*B", 2), (0, 2, "A*C", 6), (1, 2, "B*C", 3)] {
            let row = t.row(name).unwrap();
            assert!(close(row.ss, brute_interaction(&rows, fa, fb), 1e-12), "{name}");
            assert_eq!(row.df, df);
        }
        // Error = within-cell SS + the pooled A*B*C interaction.
        let within: f64 = {
            let mut s = 0.0;
            for a in 0..3 {
                for b in 0..2 {
                    for c in 0..4 {
                        let v: Vec<f64> = rows.iter().filter(|r| r.0 == vec![a, b, c]).map(|r| r.1).collect();
                        let mc = v.iter().sum::<f64>() / v.len() as f64;
                        s += v.iter().map(|y| (y - mc).powi(2)).sum::<f64>();
                    }
                }
            }
            s
        };
        let total: f64 = rows.iter().map(|r| (r.1 - m).powi(2)).sum();
        let model: f64 = t.rows[..6].iter().map(|r| r.ss).sum();
        let err = t.row("Error").unwrap();
        assert!(close(err.ss, total - model, 1e-10));
        assert!(err.ss > within); // the three-way interaction is pooled in
        assert_eq!(err.df, 71 - (2 + 1 + 3 + 2 + 6 + 3));
        assert_eq!(t.row("Total").unwrap().df, 71);
        // The real effects are significant; F = MS / MSE.
        let a = t.row("A").unwrap();
        assert!(close(a.f.unwrap(), a.ms.unwrap() / err.ms.unwrap(), 1e-12));
        assert!(a.p.unwrap() < 1e-6);
        assert!(t.row("A*B").unwrap().p.unwrap() < 1e-3);
    }

    #[test]
    fn sequential_equals_balanced_on_balanced_data() {
        let rows = three_factor_rows(2);
        let mut d = Design::new(&["A", "B", "C"]);
        for (l, y) in &rows {
            d.add(l, *y).unwrap();
        }
        let terms = d.terms(Model::TwoWay);
        let n = rows.len() as f64;
        let m = rows.iter().map(|r| r.1).sum::<f64>() / n;
        let bal = d.balanced_ss(&terms, m);
        let seq = d.sequential_ss(&terms, m);
        for (b, s) in bal.iter().zip(&seq) {
            assert!(close(b.0, s.0, 1e-9), "{b:?} vs {s:?}");
            assert_eq!(b.1, s.1);
        }
    }

    #[test]
    fn unbalanced_uses_type_one() {
        // Two factors with unequal cell counts. Type I: SS_A = one-way SS of A;
        // SS_B|A = SS(A+B) - SS(A) computed here by hand via a reduced regression.
        let cells: [(usize, usize, &[f64]); 4] = [
            (0, 0, &[1.0, 2.0, 3.0]),
            (0, 1, &[4.0, 6.0]),
            (1, 0, &[2.0]),
            (1, 1, &[7.0, 8.0, 9.0, 8.5]),
        ];
        let mut rows = Vec::new();
        for (a, b, ys) in cells {
            for &y in ys {
                rows.push((vec![a, b], y));
            }
        }
        let t = anova(&["A", "B"], &rows, Model::TwoWay).unwrap();
        assert_eq!(t.method, SsMethod::SequentialTypeI);
        let n = rows.len() as f64;
        let m = rows.iter().map(|r| r.1).sum::<f64>() / n;
        let group_ss = |f: usize| {
            (0..2)
                .map(|l| {
                    let v: Vec<f64> = rows.iter().filter(|r| r.0[f] == l).map(|r| r.1).collect();
                    v.len() as f64 * (v.iter().sum::<f64>() / v.len() as f64 - m).powi(2)
                })
                .sum::<f64>()
        };
        let ss_a = group_ss(0);
        assert!(close(t.row("A").unwrap().ss, ss_a, 1e-10));
        // With two 2-level factors and all four cells filled, main + interaction = the
        // full cell-means model: SS_A + SS_B|A + SS_AB|A,B = between-cells SS.
        let between: f64 = cells
            .iter()
            .map(|(_, _, ys)| ys.len() as f64 * (ys.iter().sum::<f64>() / ys.len() as f64 - m).powi(2))
            .sum();
        let model: f64 = t.rows[..3].iter().map(|r| r.ss).sum();
        assert!(close(model, between, 1e-10));
        // Additive model SS_B|A: fit y = mu + alpha*a + beta*b by least squares directly.
        let (mut sxx, mut sxy) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
        for (l, y) in &rows {
            let x = [
                1.0,
                if l[0] == 0 { 1.0 } else { -1.0 },
                if l[1] == 0 { 1.0 } else { -1.0 },
            ];
            for i in 0..3 {
                sxy[i] += x[i] * y;
                for j in 0..3 {
                    sxx[i][j] += x[i] * x[j];
                }
            }
        }
        let beta = solve3(sxx, sxy);
        let rss_ab: f64 = rows
            .iter()
            .map(|(l, y)| {
                let x = [
                    1.0,
                    if l[0] == 0 { 1.0 } else { -1.0 },
                    if l[1] == 0 { 1.0 } else { -1.0 },
                ];
                (y - (beta[0] * x[0] + beta[1] * x[1] + beta[2] * x[2])).powi(2)
            })
            .sum();
        let total: f64 = rows.iter().map(|r| (r.1 - m).powi(2)).sum();
        assert!(close(t.row("B").unwrap().ss, total - ss_a - rss_ab, 1e-9));
        assert_eq!(t.row("Error").unwrap().df, 9 - 3);
    }

    fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> [f64; 3] {
        for k in 0..3 {
            let p = (k..3).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs())).unwrap();
            a.swap(k, p);
            b.swap(k, p);
            for i in k + 1..3 {
                let f = a[i][k] / a[k][k];
                let row_k = a[k];
                for (aij, akj) in a[i].iter_mut().zip(row_k).skip(k) {
                    *aij -= f * akj;
                }
                b[i] -= f * b[k];
            }
        }
        let mut x = [0.0; 3];
        for k in (0..3).rev() {
            x[k] = (b[k] - (k + 1..3).map(|j| a[k][j] * x[j]).sum::<f64>()) / a[k][k];
        }
        x
    }

    #[test]
    fn empty_cell_drops_rank() {
        // 2x3 design with cell (1,2) missing: the A*B interaction has 1 estimable d.f.
        // instead of 2.
        let mut rows = Vec::new();
        for a in 0..2usize {
            for b in 0..3usize {
                if a == 1 && b == 2 {
                    continue;
                }
                for r in 0..3 {
                    rows.push((vec![a, b], a as f64 + b as f64 * 0.5 + noise(a * 10 + b * 3 + r)));
                }
            }
        }
        let t = anova(&["A", "B"], &rows, Model::TwoWay).unwrap();
        assert_eq!(t.method, SsMethod::SequentialTypeI);
        assert_eq!(t.row("A").unwrap().df, 1);
        assert_eq!(t.row("B").unwrap().df, 2);
        assert_eq!(t.row("A*B").unwrap().df, 1);
        assert_eq!(t.row("Error").unwrap().df, 14 - 4);
        for r in &t.rows {
            assert!(r.ss.is_finite() && r.ss >= 0.0, "{r:?}");
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut d = Design::new(&["A", "B"]);
        assert!(d.add(&["x"], 1.0).is_err());
        assert!(d.add(&["x", "y"], f64::NAN).is_err());
        assert!(d.anova(Model::TwoWay).is_err());
        d.add(&["x", "y"], 1.0).unwrap();
        d.add(&["x", "z"], 2.0).unwrap();
        assert!(d.anova(Model::TwoWay).is_err(), "A has one level");
        assert!(Design::new::<&str>(&[]).anova(Model::MainEffects).is_err());
    }

    #[test]
    fn perfect_fit_has_no_f() {
        // Additive data with no noise: Error SS ~ 0 -> F and p undefined, no inf/NaN.
        let mut rows = Vec::new();
        for a in 0..3usize {
            for b in 0..2usize {
                for _ in 0..2 {
                    rows.push((vec![a, b], a as f64 + 10.0 * b as f64));
                }
            }
        }
        let t = anova(&["A", "B"], &rows, Model::TwoWay).unwrap();
        assert!(t.row("A").unwrap().f.is_none());
        assert!(t.row("A").unwrap().p.is_none());
        assert!(t.row("Error").unwrap().ss < 1e-20);
    }

    #[test]
    fn renders_csv_and_markdown() {
        let rows = three_factor_rows(2);
        let t = anova(&["nQ", "bin,size", "poseError"], &rows, Model::MainEffects).unwrap();
        let csv = to_csv(&t).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "source,sum_sq,df,mean_sq,f,p");
        assert_eq!(lines.len(), 1 + 3 + 2);
        assert!(lines[2].starts_with("\"bin,size\","));
        assert!(lines[5].starts_with("Total,") && lines[5].ends_with(",,,"));
        // CSV values round-trip.
        let ss: f64 = lines[1].split(',').nth(1).unwrap().parse().unwrap();
        assert_eq!(ss, t.rows[0].ss);
        let md = to_markdown(&t);
        assert!(md.starts_with("| Source | Sum Sq. | d.f. | Mean Sq. | F | p-val |"));
        assert_eq!(md.lines().count(), 2 + 5);
        assert!(md.contains("| Error |"));
        assert_eq!(to_markdown(&t), md, "deterministic");
    }
}
